//! Tracks of any shape: the shipped paths load, match their pictures, are painted where the
//! route runs, the circle given as a path gives the circle's own true errors, and each shipped
//! track is lapped by the PID baseline (the paper's SMC is run on each and its numbers
//! recorded, whatever they are), and on the demo-fork course a floor barcode read by a Pixy2
//! program selects the route's branch at the fork.

use std::path::PathBuf;

use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions, RunReport};

/// The shipped path tracks (scenario stem = track picture stem).
pub const TRACKS: [&str; 3] = ["oval", "s-curve", "figure-eight"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn load(name: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let file = root().join(format!("assets/scenarios/tracks/{name}.toml"));
    Scenario::load(&file, &sets).unwrap_or_else(|e| panic!("{e}"))
}

fn run_rows(sc: &Scenario) -> RunReport {
    let opts = RunOptions {
        keep_rows: true,
        stage_times: false,
        ..RunOptions::in_memory()
    };
    run(sc, &opts, |_| {}).unwrap()
}

/// Fast closed loops: ideal Pixy2s that follow the route on the kinematic plant.
const FAST: [&str; 2] = ["sensors.model=geometric", "plant.model=kinematic"];

#[test]
fn shipped_tracks_match_their_pictures_and_fit_their_floors() {
    for name in TRACKS {
        let sc = load(name, &[]);
        let svg =
            std::fs::read_to_string(root().join(format!("assets/tracks/{name}.svg"))).unwrap();
        let d = svg
            .split(" d=\"")
            .nth(1)
            .and_then(|s| s.split('"').next())
            .unwrap();
        assert_eq!(
            d, sc.track.path,
            "{name}: the picture's path is the scenario's"
        );
        let route = sc.track.route().unwrap();
        assert!(route.closed() && route.length() > 5.0, "{name}");
        // The start is on the route, heading along it.
        let n = route.nearest([sc.robot.start.x, sc.robot.start.y]);
        assert!(n.cross_track.abs() < 1e-6, "{name}: start {n:?}");
        let dh = pixytrack::geometry::wrap_angle(n.heading - sc.start_theta());
        assert!(dh.abs() < 1e-6, "{name}: start heading off by {dh}");
        // Every piece lies on the floor with a robot's width to spare.
        for p in route.pieces() {
            let (lo, hi) = p.bbox();
            for k in 0..2 {
                assert!(
                    lo[k] >= 0.5 && hi[k] <= sc.floor.size[k] - 0.5,
                    "{name}: {p:?}"
                );
            }
        }
    }
}

#[test]
fn the_floor_is_painted_along_the_route() {
    let sc = load("figure-eight", &[]);
    let img = pixytrack::scene::base_floor(&sc).unwrap();
    let s = img.metres_per_texel;
    let [_, rows] = img.dimensions();
    let texel = |p: [f64; 2]| {
        let i = (p[0] / s) as u32;
        let j = rows - 1 - (p[1] / s) as u32;
        img.rgba.get_pixel(i, j).0[0]
    };
    let route = sc.track.route().unwrap();
    let (line, floor) = (sc.floor.line_color[0], sc.floor.color[0]);
    let mut k = 0.0;
    while k < route.length() {
        let (p, h, _) = route.at(k);
        assert_eq!(texel(p), line, "no paint on the route at s = {k}");
        // 3 cm to the side (beyond the 1 cm half width) is floor, except near the crossing.
        let side = [p[0] - 0.03 * h.sin(), p[1] + 0.03 * h.cos()];
        if (side[0] - 2.5).hypot(side[1] - 2.0) > 0.1 {
            assert_eq!(texel(side), floor, "paint off the route at s = {k}");
        }
        k += 0.05;
    }
}

/// Issue 26 item 9: a path of 200,000 segments (the circle of paper-fig5 as a polygon, a
/// 3 MB file) is painted along its route and nowhere else, and a camera run on it sets up
/// and runs to its end (the painting took 60 s of CPU and ignored signals before it was
/// done in blocks; now it takes a second or two).
#[test]
fn a_path_of_200k_segments_is_painted_and_run() {
    let n = 200_000;
    let q = |k: usize| {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        // On a 0.1 um grid, so that the relative moves are exact decimals.
        [
            ((2.0 + a.cos()) * 1e7).round() as i64,
            ((2.0 + a.sin()) * 1e7).round() as i64,
        ]
    };
    let mut path = String::from("M 3 2");
    for k in 1..n {
        let (a, b) = (q(k - 1), q(k));
        path.push_str(&format!(" l{}e-7 {}e-7", b[0] - a[0], b[1] - a[1]));
    }
    path.push_str(" Z");
    let text = format!(
        "duration = 0.05\n[track]\nshape = \"path\"\npath = \"{path}\"\n\
         [sensors]\nmodel = \"camera\"\n[sensors.camera]\nmodel = \"ideal\"\n\
         [plant]\nmodel = \"kinematic\"\n"
    );
    assert!(text.len() < 4 << 20, "under the file cap: {}", text.len());
    let sc = Scenario::parse(&text, "big.toml", &[]).unwrap_or_else(|e| panic!("{e}"));
    let route = sc.track.route().unwrap();
    assert_eq!(route.pieces().len(), n);
    let img = pixytrack::scene::base_floor(&sc).unwrap();
    let s = img.metres_per_texel;
    let [_, rows] = img.dimensions();
    let texel = |p: [f64; 2]| {
        img.rgba
            .get_pixel((p[0] / s) as u32, rows - 1 - (p[1] / s) as u32)
            .0
    };
    let (line, floor) = (sc.floor.line_color, sc.floor.color);
    let mut k = 0.0;
    while k < route.length() {
        let (p, h, _) = route.at(k);
        assert_eq!(texel(p)[..3], line, "no paint on the route at s = {k}");
        for side in [0.03, -0.03] {
            let q = [p[0] - side * h.sin(), p[1] + side * h.cos()];
            assert_eq!(texel(q)[..3], floor, "paint off the route at s = {k}");
        }
        k += 0.01;
    }
    let r = run_rows(&sc);
    assert_eq!(r.summary.outcome, "ok", "{:?}", r.summary);
    assert!(!r.rows.is_empty());
    assert_eq!(r.summary.ticks, r.rows.len());
}

#[test]
fn the_circle_as_a_path_gives_the_circles_true_errors() {
    // paper-fig5 on truth sensing and the kinematic plant, then the same with its circle
    // written as two SVG arcs: the true errors agree to 1e-9 at every tick, and the new
    // columns of the circle run measure the circle itself.
    let sets = |extra: &[&str]| {
        let mut s: Vec<String> = [
            "sensors.model=truth",
            "plant.model=kinematic",
            "duration=12",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        s.extend(extra.iter().map(|s| s.to_string()));
        s
    };
    let circle = Scenario::builtin("paper-fig5", &sets(&[])).unwrap();
    let path = Scenario::builtin(
        "paper-fig5",
        &sets(&[
            "track.shape=\"path\"",
            "track.path=\"M 2 1 A 1 1 0 0 1 2 3 A 1 1 0 0 1 2 1 Z\"",
        ]),
    )
    .unwrap();
    let a = run_rows(&circle);
    let b = run_rows(&path);
    assert_eq!(a.rows.len(), b.rows.len());
    assert!(a.rows.len() > 400);
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.rows.iter().zip(&b.rows) {
        for k in 0..3 {
            worst = worst.max((ra.e_true[k] - rb.e_true[k]).abs());
            assert!(
                (ra.e_true[k] - rb.e_true[k]).abs() < 1e-9,
                "t = {}: e{}_true {} vs {}",
                ra.t,
                k + 1,
                ra.e_true[k],
                rb.e_true[k]
            );
            assert!((ra.x - rb.x).abs() < 1e-9 && (ra.theta - rb.theta).abs() < 1e-9);
        }
        // Against the circle: cross_track is minus the radial error, heading error e3.
        let radial = (ra.x - 2.0).hypot(ra.y - 2.0) - 1.0;
        assert!((ra.cross_track + radial).abs() < 1e-12, "t = {}", ra.t);
        assert!(
            (ra.heading_error - ra.e_true[2]).abs() < 1e-12,
            "t = {}",
            ra.t
        );
        assert!((ra.curvature - 1.0).abs() < 1e-12);
        assert!((ra.cross_track - rb.cross_track).abs() < 1e-9);
        assert!((ra.route_s - rb.route_s).abs() < 1e-9, "t = {}", ra.t);
    }
    eprintln!("circle vs path: largest |e_true difference| {worst:e}");
    let (sa, sb) = (&a.summary, &b.summary);
    assert!((sa.rms_cross_track - sa.rms_radius_error).abs() < 1e-12);
    assert!((sa.progress - sb.progress).abs() < 1e-6);
    // 12 s at up to 1 m/s on a 2 pi m circle: one whole lap, not two.
    assert_eq!((sa.laps, sb.laps), (1, 1), "progress {}", sa.progress);
    assert!(sa.progress > std::f64::consts::TAU && sa.progress < 12.0);
    let per_lap = sa.time_per_lap.unwrap();
    assert!(per_lap > 6.0 && per_lap < 12.0, "{per_lap}");
    assert_eq!(sa.time_per_lap, sb.time_per_lap);
}

/// Runs the shipped track with `controller.kind` and the fast models for two laps' worth
/// of time at the PID's speed; returns the summary.
fn lap(name: &str, kind: &str, duration: &str) -> pixytrack::output::summary::Summary {
    let k = format!("controller.kind=\"{kind}\"");
    let d = format!("duration={duration}");
    let sc = load(name, &[FAST[0], FAST[1], &k, &d]);
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    let s = r.summary;
    eprintln!(
        "{name} {kind}: outcome {} laps {} progress {:.3} m rms cross-track {:.4} m max {:.4} m time per lap {:?}",
        s.outcome, s.laps, s.progress, s.rms_cross_track, s.max_cross_track, s.time_per_lap
    );
    s
}

#[test]
fn the_pid_laps_every_shipped_track() {
    for name in TRACKS {
        let route = load(name, &[]).track.route().unwrap();
        // One lap at 0.5 m/s, with 20 % to spare.
        let t = 1.2 * route.length() / 0.5;
        let s = lap(name, "pid", &format!("{t:.1}"));
        assert_eq!(s.outcome, "ok", "{name}: {:?}", s.warnings);
        assert!(
            s.laps >= 1,
            "{name}: {} m of {} m",
            s.progress,
            route.length()
        );
        assert!(
            s.max_cross_track < 0.05,
            "{name}: {} m off the route",
            s.max_cross_track
        );
        assert!(s.rms_cross_track < 0.02, "{name}");
    }
}

#[test]
fn the_smc_is_tried_on_every_shipped_track() {
    // The paper's SMC assumes a circle of radius R (track.radius): what it does on these
    // tracks is recorded, not required. The run must finish and measure itself.
    for name in TRACKS {
        let s = lap(name, "smc", "15");
        assert_eq!(s.controller, "smc");
        assert!(s.rms_cross_track.is_finite() && s.max_cross_track >= s.rms_cross_track);
        assert!(s.progress.is_finite());
    }
}

#[test]
fn frames_check_passes_on_the_figure_eight_goldens() {
    // Goldens of a path scenario (made by `frames update` with these arguments, reviewed by
    // eye: the figure eight with its crossing painted once, the crossing in camera 2 at
    // t = 0 and the robot on the right loop at t = 4 s).
    use pixytrack::render::{AdapterPreference, GpuContext};
    if GpuContext::new(AdapterPreference::Auto).is_err() {
        crate::skip::cannot_run(
            "frames_check_passes_on_the_figure_eight_goldens",
            "no graphics adapter (Mesa's lavapipe) to render with",
        );
        return;
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["frames", "check"])
        .arg(root().join("assets/scenarios/tracks/figure-eight.toml"))
        .arg("--golden")
        .arg(root().join("tests/golden/tracks"))
        .args([
            "--set",
            "sensors.model=geometric",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.camera.model=ideal",
            "--at",
            "0,4",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.matches(": Pass").count(), 8, "{stdout}");
}

/// Runs the demo-fork course (rendered ideal cameras, the shipped Python program over the
/// Pixy2 protocol, kinematic plant) into `dir`; returns the summary and `controller.log`.
fn demo_fork(
    sets: &[&str],
    dir: &std::path::Path,
) -> (pixytrack::output::summary::Summary, String) {
    let sc = load("demo-fork", sets);
    let opts = RunOptions {
        out_dir: Some(dir.to_path_buf()),
        plots: false,
        video: None,
        ..RunOptions::in_memory()
    };
    let s = run(&sc, &opts, |_| {}).unwrap().summary;
    let clog = std::fs::read_to_string(dir.join("controller.log")).unwrap_or_default();
    eprintln!(
        "demo-fork {sets:?}: outcome {} laps {} progress {:.3} m rms cross-track {:.4} m max {:.4} m time per lap {:?}\n{clog}",
        s.outcome, s.laps, s.progress, s.rms_cross_track, s.max_cross_track, s.time_per_lap
    );
    (s, clog)
}

#[test]
fn the_demo_fork_barcode_selects_the_routes_branch() {
    let have_python = std::process::Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have_python {
        crate::skip::cannot_run(
            "the_demo_fork_barcode_selects_the_routes_branch",
            "python3 is not installed",
        );
        return;
    }
    let sc = load("demo-fork", &[]);
    let svg = std::fs::read_to_string(root().join("assets/tracks/demo-fork.svg")).unwrap();
    assert!(svg.contains(&format!(" d=\"{}\"", sc.track.path)));
    let route = sc.track.route().unwrap();
    let n = route.nearest([sc.robot.start.x, sc.robot.start.y]);
    assert!(n.cross_track.abs() < 1e-6, "start {n:?}");
    // The barcode is beside the line (0.12 m to the right), before the fork at (2.2, 1.2).
    let b = &sc.floor.barcodes[0];
    let nb = route.nearest(b.center);
    assert!((nb.cross_track + 0.12).abs() < 1e-9, "{nb:?}");

    let dir = tempfile::tempdir().unwrap();
    // The program reads the code and asks for the left turn: a lap on the route's branch.
    let (s, clog) = demo_fork(&[], &dir.path().join("barcodes"));
    assert_eq!(s.outcome, "ok", "{clog}");
    assert!(
        clog.contains("barcode 1: next turn 90 deg"),
        "the barcode was not read: {clog}"
    );
    assert!(s.laps >= 1, "laps {} progress {:.3} m", s.laps, s.progress);
    // The branches are 0.4 m apart: a robot on the straight branch would be 0.4 m off.
    assert!(
        s.max_cross_track < 0.1,
        "max cross-track {}",
        s.max_cross_track
    );

    // The control: the plain line follower ignores the code; the line program's default
    // turn (straight ahead) takes the straight branch, 0.4 m off the route.
    let plain = root().join("python/line_follow.py").display().to_string();
    let cmd = format!(
        "controller.command={}",
        serde_json::to_string(&[
            "python3",
            &plain,
            "--speed",
            "0.5",
            "--intersection-speed",
            "0.3"
        ])
        .unwrap()
    );
    let (c, _) = demo_fork(&["duration=12", &cmd], &dir.path().join("plain"));
    assert!(
        c.max_cross_track > 0.3,
        "without the barcode the robot still took the left branch: max cross-track {}",
        c.max_cross_track
    );
}
