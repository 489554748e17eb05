//! `pixytrack check` refuses what `run` would refuse or run wrongly, each time in one line
//! that names the file, the key and what is allowed.

use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pixytrack"))
}

/// `pixytrack check ARGS...` run in `dir`.
fn check_in(dir: &Path, args: &[&str]) -> Output {
    bin()
        .current_dir(dir)
        .arg("check")
        .args(args)
        .output()
        .unwrap()
}

/// Asserts that `out` is a refusal of `key` in `file`: a failure exit and exactly one line
/// on stderr, `error: FILE: key `KEY`: ...` containing `allowed`. Returns the line.
fn refused(out: &Output, file: &str, key: &str, allowed: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "accepted; stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    let line = err.trim_end().to_string();
    let head = format!("error: {file}: key `{key}`: ");
    assert!(line.starts_with(&head), "expected `{head}...`, got: {line}");
    assert!(line.contains(allowed), "expected `{allowed}` in: {line}");
    line
}

/// `check` of the built-in paper-fig5 (camera sensing, rapier plant) with overrides.
fn check_fig5(sets: &[&str]) -> Output {
    let mut args = vec!["paper-fig5"];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    let dir = tempfile::tempdir().unwrap();
    check_in(dir.path(), &args)
}

/// Writes `text` to `dir/name` and checks it; returns the output and the file as named.
fn check_file(dir: &Path, name: &str, text: &str) -> (Output, String) {
    std::fs::write(dir.join(name), text).unwrap();
    (check_in(dir, &[name]), name.to_string())
}

#[test]
fn a_name_with_path_parts_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (out, file) = check_file(dir.path(), "up.toml", "name = \"../../etc/passwd\"\n");
    refused(&out, &file, "name", "without `/`");
    for name in ["\"/abs/path\"", "\"\"", "\"..\"", "\"tab\\there\""] {
        let set = format!("name={name}");
        refused(
            &check_fig5(&[&set]),
            "built-in paper-fig5",
            "name",
            "a name is a label",
        );
    }
    // The default name is the file's: `..toml` would name the folder `out/.`.
    let (out, file) = check_file(dir.path(), "..toml", "duration = 1\n");
    refused(&out, &file, "name", "defaults to the file name");
}

#[test]
fn a_floor_image_that_is_no_image_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = |image: &str| format!("[floor]\nimage = \"{image}\"\nscale = 0.01\n");
    let (out, file) = check_file(dir.path(), "missing.toml", &scenario("nowhere.png"));
    refused(
        &out,
        &file,
        "floor.image",
        "expected a PNG, JPEG or GIF file",
    );
    std::fs::create_dir(dir.path().join("pictures")).unwrap();
    let (out, file) = check_file(dir.path(), "folder.toml", &scenario("pictures"));
    refused(&out, &file, "floor.image", "is a folder");
    std::fs::write(dir.path().join("text.png"), "not a picture").unwrap();
    let (out, file) = check_file(dir.path(), "text.toml", &scenario("text.png"));
    refused(&out, &file, "floor.image", "is not a readable image");
    let (out, file) = check_file(dir.path(), "empty.toml", &scenario(""));
    refused(&out, &file, "floor.image", "is empty");
}

#[test]
fn a_floor_too_large_for_its_texture_is_refused() {
    for size in ["[40, 40]", "[1e9, 1e9]"] {
        let set = format!("floor.size={size}");
        refused(
            &check_fig5(&[&set]),
            "built-in paper-fig5",
            "floor.size",
            "x * y must be at most 268.4 m^2",
        );
    }
}

#[test]
fn a_track_radius_of_1e308_is_refused() {
    refused(
        &check_fig5(&["track.radius=1e308"]),
        "built-in paper-fig5",
        "track.radius",
        "at most 1e6 m",
    );
}

#[test]
fn a_start_heading_of_1e308_degrees_is_refused() {
    refused(
        &check_fig5(&["robot.start.theta_deg=1e308"]),
        "built-in paper-fig5",
        "robot.start.theta_deg",
        "within -360..360 degrees",
    );
}

#[test]
fn camera_views_too_large_for_a_texture_are_refused() {
    refused(
        &check_fig5(&["sensors.resolution=[8192, 8192]"]),
        "built-in paper-fig5",
        "sensors.resolution",
        "height at most 2730",
    );
}

#[test]
fn a_huge_glare_is_refused_without_a_debug_dump() {
    let dir = tempfile::tempdir().unwrap();
    let text = "[sensors]\nmodel = \"camera\"\n[[faults]]\nkind = \"glare\"\nradius = 1e308\n";
    let (out, file) = check_file(dir.path(), "glare.toml", text);
    let line = refused(&out, &file, "faults[0].radius", "at most 10 image widths");
    assert!(!line.contains('{'), "{line}");
}

#[test]
fn an_overview_too_large_for_mp4_is_refused_by_check_and_by_run() {
    let set = "render.overview_resolution=[8192, 8192]";
    refused(
        &check_fig5(&[set]),
        "built-in paper-fig5",
        "render.overview_resolution",
        "at most [3840, 1990]",
    );
    // `run` refuses it before it starts, with the same line.
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .current_dir(dir.path())
        .args(["run", "--set", set, "--set", "duration=0.1", "--out", "o"])
        .output()
        .unwrap();
    refused(
        &out,
        "built-in paper-fig5",
        "render.overview_resolution",
        "at most [3840, 1990]",
    );
    assert!(!dir.path().join("o").exists(), "run started");
}

#[test]
fn absurd_masses_are_refused_with_their_range() {
    refused(
        &check_fig5(&["chassis.mass=1e308"]),
        "built-in paper-fig5",
        "chassis.mass",
        "at most 3.4028235e38 kg",
    );
    refused(
        &check_fig5(&["chassis.mass=1e-300"]),
        "built-in paper-fig5",
        "chassis.mass",
        "must be more than 1.019 kg",
    );
}

#[test]
fn absurd_gains_are_refused_with_their_range() {
    refused(
        &check_fig5(&["controller.gains=[1e308, 1e308, 1e308]"]),
        "built-in paper-fig5",
        "controller.gains",
        "at most 1e6",
    );
}

#[test]
fn deeply_nested_toml_is_reported_in_a_short_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("a = {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
    let (out, _) = check_file(dir.path(), "nested.toml", &text);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: nested.toml: not a valid TOML file: TOML parse error at line 1"),
        "{err}"
    );
    assert!(err.len() < 300, "{} bytes", err.len());
}

#[test]
fn every_shipped_scenario_passes_check() {
    let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios")];
    let mut n = 0;
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                let out = check_in(&d, &[p.to_str().unwrap()]);
                let err = String::from_utf8_lossy(&out.stderr);
                assert!(out.status.success(), "{}: {err}", p.display());
                n += 1;
            }
        }
    }
    assert!(n >= 8, "{n} scenarios");
}

#[test]
fn an_unknown_camera_sampling_is_refused_with_the_values_allowed() {
    refused(
        &check_fig5(&["render.camera_sampling=gpu"]),
        "built-in paper-fig5",
        "render.camera_sampling",
        "expected `auto` or `pinhole`",
    );
    assert!(check_fig5(&["render.camera_sampling=pinhole"])
        .status
        .success());
}

#[test]
fn a_pixy_width_window_no_width_fits_is_refused() {
    for sets in [
        [
            "sensors.pixy.min_line_width=50",
            "sensors.pixy.max_line_width=20",
        ],
        [
            "sensors.pixy.min_line_width=20",
            "sensors.pixy.max_line_width=21",
        ],
    ] {
        refused(
            &check_fig5(&sets),
            "built-in paper-fig5",
            "sensors.pixy.max_line_width",
            "at least sensors.pixy.min_line_width + 2",
        );
    }
    // The narrowest window that keeps a width (21) passes.
    let out = check_fig5(&[
        "sensors.pixy.min_line_width=20",
        "sensors.pixy.max_line_width=22",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_pixy_edge_distance_outside_1_to_32_is_refused() {
    for d in ["0", "33", "4000000000"] {
        refused(
            &check_fig5(&[&format!("sensors.pixy.edge_distance={d}")]),
            "built-in paper-fig5",
            "sensors.pixy.edge_distance",
            "must be 1..32 samples",
        );
    }
    for d in ["1", "32"] {
        let out = check_fig5(&[&format!("sensors.pixy.edge_distance={d}")]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_start_off_the_floor_is_refused() {
    for sets in [
        ["robot.start.x=-0.5", "robot.start.y=1"],
        ["robot.start.x=1", "robot.start.y=1e9"],
    ] {
        refused(
            &check_fig5(&sets),
            "built-in paper-fig5",
            "robot.start",
            "is off the floor: it must lie within floor.size",
        );
    }
}

#[test]
fn a_circle_track_off_the_floor_is_refused() {
    refused(
        &check_fig5(&["track.center=[0.5, 0.5]"]),
        "built-in paper-fig5",
        "track.radius",
        "outside floor.size",
    );
    refused(
        &check_fig5(&["track.radius=1000"]),
        "built-in paper-fig5",
        "track.radius",
        "outside floor.size",
    );
}

#[test]
fn a_lens_the_chassis_tilt_brings_to_the_floor_is_refused() {
    // Issue 26 item 11: 0.01 m passed `check` and the run failed at the first pitch.
    let line = refused(
        &check_fig5(&["sensors.height=0.01"]),
        "built-in paper-fig5",
        "sensors.height",
        "a lens must stay above the floor while the chassis tilts",
    );
    assert!(line.contains("must be above 0.0"), "{line}");
    // The kinematic plant does not tilt: the same height is a valid scenario there.
    let out = check_fig5(&["sensors.height=0.01", "plant.model=\"kinematic\""]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_movable_obstacle_far_lighter_than_the_robot_is_refused() {
    let obstacle = |m: &str| {
        format!(
            "floor.obstacles=[{{shape = \"box\", center = [3.5, 3.5], size = [0.2, 0.2], \
             height = 0.1, fixed = false, mass = {m}}}]"
        )
    };
    for m in ["1e-20", "0.0199"] {
        refused(
            &check_fig5(&[&obstacle(m)]),
            "built-in paper-fig5",
            "floor.obstacles[0].mass",
            "must be at least 0.02 kg, 1/1000 of chassis.mass",
        );
    }
    let out = check_fig5(&[&obstacle("0.02")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Issue 26 item 9: inputs under the 4 MiB file cap that cost a run gigabytes are refused by
/// `check`, naming the file, the key and the limit: a route of 1.5 million entries (1.35 GB
/// in `run`) and 20,000 obstacles (1.6 GB with the video); the limits themselves pass.
#[test]
fn routes_and_obstacles_past_their_limits_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let route = vec!["0"; 1_500_000].join(",");
    let square = "[track]\nshape = \"path\"\npath = \"M 1 1 H 3 V 3 H 1 Z\"\nradius = 1.0\n";
    let (out, file) = check_file(d, "route.toml", &format!("{square}route = [{route}]\n"));
    refused(&out, &file, "track.route", "more than 500000 pieces");
    let route = vec!["0"; 125_000].join(",");
    let (out, _) = check_file(d, "route-ok.toml", &format!("{square}route = [{route}]\n"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let obstacles = |n: usize| {
        let mut t = String::from("[plant]\nmodel = \"rapier\"\n");
        for k in 0..n {
            let (x, y) = (
                0.02 + 0.02 * (k % 150) as f64,
                0.02 + 0.01 * (k / 150) as f64,
            );
            t.push_str(&format!(
                "[[floor.obstacles]]\nshape = \"cable\"\ncenter = [{x:.3}, {y:.3}]\n\
                 size = [0.005]\nheight = 0.003\n"
            ));
        }
        t
    };
    let (out, file) = check_file(d, "many.toml", &obstacles(20_000));
    let line = refused(
        &out,
        &file,
        "floor.obstacles",
        "at most 1000 solid obstacles",
    );
    assert!(line.contains("got 20000 and 0"), "{line}");
    // Floor objects with a height count too.
    let fault = "[[faults]]\nkind = \"floor_object\"\ncenter = [3.5, 3.5]\nsize = [0.1, 0.1]\n\
                 height = 0.01\n";
    let (out, file) = check_file(d, "plus.toml", &format!("{}{fault}", obstacles(1000)));
    refused(&out, &file, "floor.obstacles", "got 1000 and 1");
    let (out, _) = check_file(d, "ok.toml", &obstacles(1000));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
