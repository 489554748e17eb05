//! Faults change what they should and nothing else; faulted runs are reproducible; the
//! paper's claim that the robot completes its task when one sensor fails.

use image::RgbaImage;
use pixytrack::config::Scenario;
use pixytrack::geometry::Pose;
use pixytrack::render::golden::{self, GoldenMode, Tolerance};
use pixytrack::render::AdapterPreference;
use pixytrack::run::{run, RunOptions};
use pixytrack::scene::Scene;

fn scenario(faults: &str, sets_in: &[&str]) -> Scenario {
    let text = format!(
        "{}\n{faults}",
        include_str!("../../assets/scenarios/paper-fig5.toml")
    );
    // The ideal pinhole: these tests are about the faults, and the fault goldens were made
    // with it.
    let mut sets: Vec<String> = vec!["sensors.camera.model=ideal".to_string()];
    sets.extend(sets_in.iter().map(|s| s.to_string()));
    Scenario::parse(&text, "test.toml", &sets).unwrap()
}

/// The robot on the circle at angle `deg`, heading along it (counter-clockwise).
fn on_circle(deg: f64) -> Pose {
    let a = deg.to_radians();
    Pose::new(
        2.0 + a.cos(),
        2.0 + a.sin(),
        a + std::f64::consts::FRAC_PI_2,
    )
}

fn views(sc: &Scenario, pose: &Pose, t: f64) -> [RgbaImage; 3] {
    Scene::new(sc, AdapterPreference::from_env().unwrap())
        .unwrap()
        .render_views(pose, t, 0)
        .unwrap()
}

fn differing(a: &RgbaImage, b: &RgbaImage) -> usize {
    a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
}

fn dark(img: &RgbaImage) -> usize {
    img.pixels().filter(|p| p.0[1] < 100).count()
}

#[test]
fn lens_occlusion_and_glare_touch_only_their_camera() {
    let pose = on_circle(-60.0);
    let clean = views(&scenario("", &[]), &pose, 0.0);
    for fault in [
        "[[faults]]\nkind = \"lens_occlusion\"\nsensor = 2\ncoverage = 0.3\n",
        "[[faults]]\nkind = \"glare\"\nsensor = 2\nradius = 0.15\n",
    ] {
        let v = views(&scenario(fault, &[]), &pose, 0.0);
        assert_eq!(differing(&v[0], &clean[0]), 0, "{fault}");
        assert_eq!(differing(&v[2], &clean[2]), 0, "{fault}");
        let n = differing(&v[1], &clean[1]);
        let total = (v[1].width() * v[1].height()) as usize;
        assert!(n > total / 20, "{fault}: only {n} pixels changed");
    }
    // An occlusion covering 30 % of the image changes about 30 % of it.
    let v = views(
        &scenario(
            "[[faults]]\nkind = \"lens_occlusion\"\nsensor = 2\ncoverage = 0.3\n",
            &[],
        ),
        &pose,
        0.0,
    );
    let frac = differing(&v[1], &clean[1]) as f64 / (316.0 * 208.0);
    assert!((frac - 0.3).abs() < 0.03, "{frac}");
}

#[test]
fn line_gap_removes_the_line_at_its_arc_only() {
    // Gap of 0.3 m centred at 90 degrees; sensor 2 looks at 90 degrees, sensor 1 is 0.25 m
    // further along (inside the gap's end), and at -90 degrees nothing changes.
    let fault = "[[faults]]\nkind = \"line_gap\"\nat_deg = 90.0\nlength = 0.3\n";
    let gap = scenario(fault, &[]);
    let clean = scenario("", &[]);
    let at_gap = on_circle(90.0);
    let g = views(&gap, &at_gap, 0.0);
    let c = views(&clean, &at_gap, 0.0);
    assert!(dark(&c[1]) > 2000, "the clean view shows the line");
    // In sensor 2's view (0.33 m of line) the 0.3 m gap leaves only the two ends.
    assert!(
        dark(&g[1]) < dark(&c[1]) / 5,
        "{} vs {}",
        dark(&g[1]),
        dark(&c[1])
    );
    let elsewhere = on_circle(-90.0);
    let g = views(&gap, &elsewhere, 0.0);
    let c = views(&clean, &elsewhere, 0.0);
    for i in 0..3 {
        assert_eq!(differing(&g[i], &c[i]), 0, "sensor {}", i + 1);
    }
    // Outside its time window the gap is not drawn.
    let windowed = scenario(&format!("{fault}from = 5.0\n"), &[]);
    let w = views(&windowed, &at_gap, 1.0);
    let c = views(&clean, &at_gap, 1.0);
    assert_eq!(differing(&w[1], &c[1]), 0);
}

/// One scene through a gap's window and out of it, with a fade overlapping it: each floor
/// fault is painted and repainted by uploading only the region it touches, and the views
/// equal those of fresh scenes (painted from scratch) at every stage.
#[test]
fn floor_faults_starting_and_ending_in_one_scene_match_fresh_scenes() {
    let gap =
        "[[faults]]\nkind = \"line_gap\"\nat_deg = 90.0\nlength = 0.3\nfrom = 1.0\nto = 2.0\n";
    let fade = "[[faults]]\nkind = \"line_fade\"\nat_deg = 95.0\nlength = 0.4\ncontrast = 0.3\nfrom = 1.5\nto = 3.0\n";
    let sc = scenario(&format!("{gap}{fade}"), &[]);
    let pose = on_circle(90.0);
    let mut scene = Scene::new(&sc, AdapterPreference::from_env().unwrap()).unwrap();
    let clean = views(&scenario("", &[]), &pose, 0.0);
    let only_gap = views(&scenario(gap, &[]), &pose, 1.2);
    let both = views(&scenario(&format!("{gap}{fade}"), &[]), &pose, 1.7);
    let only_fade = views(&scenario(fade, &[]), &pose, 2.5);
    assert!(differing(&only_gap[1], &clean[1]) > 1000, "the gap shows");
    assert!(differing(&both[1], &only_gap[1]) > 100, "the fade shows");
    for (t, want, what) in [
        (0.5, &clean, "before"),
        (1.2, &only_gap, "gap"),
        (1.7, &both, "gap and fade"),
        (2.5, &only_fade, "fade after the gap"),
        (3.5, &clean, "after both"),
    ] {
        let got = scene.render_views(&pose, t, 0).unwrap();
        for i in 0..3 {
            assert_eq!(differing(&got[i], &want[i]), 0, "{what}: sensor {}", i + 1);
        }
    }
}

/// With the sensor models sampling the floor on the CPU (the default camera), the floor
/// texture waits for the first render that samples it: the camera frames never upload it,
/// floor faults painted before the upload (started and ended) are in the texture when it
/// comes, and the overviews equal those of a scene whose texture was there from the start
/// and took the faults as region updates.
#[test]
fn floor_faults_painted_before_the_lazy_upload_are_in_the_texture() {
    let text = format!(
        "{}\n[[faults]]\nkind = \"line_gap\"\nat_deg = 90.0\nlength = 1.0\nfrom = 1.0\nto = 2.0\n",
        include_str!("../../assets/scenarios/paper-fig5.toml")
    );
    let sc = Scenario::parse(&text, "test.toml", &[]).unwrap();
    let pref = AdapterPreference::from_env().unwrap();
    // The robot across the circle from the gap (its body would hide the gap in the
    // overview, 8.75 mm per pixel).
    let pose = on_circle(-90.0);
    // Uploaded at once, then updated when the gap starts and ends.
    let mut early = Scene::new(&sc, pref).unwrap();
    assert!(
        early.samples_floor(),
        "the default camera samples the floor"
    );
    assert!(!early.renderer_mut().floor_uploaded());
    let clean = early.render_overview(&pose, 0.5).unwrap();
    assert!(early.renderer_mut().floor_uploaded());
    let gap = early.render_overview(&pose, 1.5).unwrap();
    let after = early.render_overview(&pose, 2.5).unwrap();
    let shown = differing(&gap, &clean);
    assert!(shown > 100, "the gap shows in the overview: {shown} pixels");
    assert_eq!(
        differing(&after, &clean),
        0,
        "the line is back after the gap"
    );
    // Uploaded at the first overview, after the camera frames painted the gap in.
    let chassis = pixytrack::scene::flat_chassis(&pose);
    let at = |_: f64| chassis;
    let mut late = Scene::new(&sc, pref).unwrap();
    late.render_frame(&at, 1.5, 0).unwrap();
    assert!(
        !late.renderer_mut().floor_uploaded(),
        "camera frames do not upload it"
    );
    assert_eq!(
        differing(&late.render_overview(&pose, 1.5).unwrap(), &gap),
        0
    );
    // Painted in and out before the upload.
    let mut later = Scene::new(&sc, pref).unwrap();
    later.render_frame(&at, 1.5, 0).unwrap();
    later.render_frame(&at, 2.5, 1).unwrap();
    assert!(!later.renderer_mut().floor_uploaded());
    assert_eq!(
        differing(&later.render_overview(&pose, 2.5).unwrap(), &clean),
        0
    );
    assert_eq!(
        differing(&later.render_overview(&pose, 1.5).unwrap(), &gap),
        0
    );
}

#[test]
fn fade_object_light_and_noise() {
    let pose = on_circle(200.0);
    let clean = views(&scenario("", &[]), &pose, 0.0);
    let fade = views(
        &scenario(
            "[[faults]]\nkind = \"line_fade\"\nat_deg = 200.0\nlength = 0.5\ncontrast = 0.3\n",
            &[],
        ),
        &pose,
        0.0,
    );
    // The line is still there, but lighter: its darkest pixel is near floor + 0.3 (line - floor).
    let min_g = |img: &RgbaImage| img.pixels().map(|p| p.0[1]).min().unwrap();
    let floor = 200.0;
    let line = 30.0;
    let want = floor + 0.3 * (line - floor);
    assert!(f64::from(min_g(&clean[1])) < 40.0);
    assert!(
        (f64::from(min_g(&fade[1])) - want).abs() < 8.0,
        "{}",
        min_g(&fade[1])
    );
    // Light level scales every camera's pixels.
    let dim = views(
        &scenario("[[faults]]\nkind = \"light_level\"\nlevel = 0.5\n", &[]),
        &pose,
        0.0,
    );
    for i in 0..3 {
        let p = clean[i].get_pixel(5, 5).0[1];
        let q = dim[i].get_pixel(5, 5).0[1];
        assert_eq!(q, ((f64::from(p) * 0.5).round()) as u8);
    }
    // A floor object darkens the floor under it only.
    let obj = views(
        &scenario(
            "[[faults]]\nkind = \"floor_object\"\ncenter = [1.0, 1.6]\nsize = [0.1, 0.1]\n",
            &[],
        ),
        &pose,
        0.0,
    );
    let changed: usize = (0..3).map(|i| differing(&obj[i], &clean[i])).sum();
    let px_per_m: f64 = 316.0 / 0.5196;
    let expect = (0.1 * px_per_m).powi(2);
    assert!(
        (changed as f64) > 0.5 * expect && (changed as f64) < 2.5 * expect,
        "{changed} vs {expect}"
    );
    // Noise on sensor 3 only.
    let noisy = views(
        &scenario(
            "[[faults]]\nkind = \"camera_noise\"\nsensor = 3\nsigma = 8.0\n",
            &[],
        ),
        &pose,
        0.0,
    );
    assert_eq!(differing(&noisy[0], &clean[0]), 0);
    assert_eq!(differing(&noisy[1], &clean[1]), 0);
    assert!(differing(&noisy[2], &clean[2]) > 316 * 208 / 2);
}

#[test]
fn golden_frames_of_an_occluded_and_a_faded_view() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let occ = views(
        &scenario("[[faults]]\nkind = \"lens_occlusion\"\nsensor = 2\ncoverage = 0.3\nposition = [0.35, 0.5]\n", &[]),
        &on_circle(-60.0),
        0.0,
    );
    let fade = views(
        &scenario(
            "[[faults]]\nkind = \"line_fade\"\nat_deg = 200.0\nlength = 0.5\ncontrast = 0.3\n",
            &[],
        ),
        &on_circle(200.0),
        0.0,
    );
    let set = [
        ("fault-occlusion-pixy2", &occ[1]),
        ("fault-fade-pixy2", &fade[1]),
    ];
    let out = golden::check_set(&set, &dir, &Tolerance::default(), GoldenMode::from_env()).unwrap();
    for o in &out {
        assert!(o.passed(), "{}", o.summary());
    }
}

fn run_rows(sc: &Scenario) -> pixytrack::run::RunReport {
    run(sc, &RunOptions::with_rows(), |_| {}).unwrap()
}

#[test]
fn camera_dead_empties_only_its_sensor_inside_its_window() {
    let sc = scenario(
        "[[faults]]\nkind = \"camera_dead\"\nsensor = 1\nfrom = 2.0\nto = 4.0\n",
        &["sensors.model=camera", "duration=6"],
    );
    let r = run_rows(&sc);
    let lat = 1.0 / 60.0;
    for row in &r.rows {
        let s1 = row.sensors_valid & 1 != 0;
        // Inside the window (shifted by the frame of latency) sensor 1 reports nothing.
        if row.t >= 2.0 + lat + 1e-9 && row.t < 4.0 + lat - 1e-9 {
            assert!(!s1, "t = {}", row.t);
        }
        // Sensors 2 and 3 are untouched (after their own start-up frames).
        if row.t > 0.1 {
            assert_eq!(row.sensors_valid & 0b110, 0b110, "t = {}", row.t);
        }
        // Outside it, sensor 1 is back once the Pixy2 filter has seen two frames.
        if (row.t > 0.1 && row.t < 2.0) || row.t > 4.0 + 3.0 * lat {
            assert!(s1, "t = {}", row.t);
        }
    }
}

/// The paper: "once a sensor is not reliable ... the mobile robot still can complete its
/// task". Each camera dead for 5 s (4 s to 9 s): the estimator runs on two sensors, returns
/// to three after the window, and the run ends within 1.5 cm of the fault-free run's
/// distance from the circle (measured: 2.58, 2.54, 2.56 cm vs 2.57 cm without the fault).
#[test]
fn each_camera_dead_for_five_seconds_recovers() {
    let clean = run_rows(&scenario("", &["sensors.model=camera"]));
    for k in 1..=3 {
        let f = format!("[[faults]]\nkind = \"camera_dead\"\nsensor = {k}\nfrom = 4.0\nto = 9.0\n");
        let r = run_rows(&scenario(&f, &["sensors.model=camera"]));
        let s = &r.summary;
        assert_eq!(s.outcome, "ok");
        let modes_after: Vec<&str> = r
            .rows
            .iter()
            .filter(|x| x.t > 9.2)
            .map(|x| x.estimate_mode)
            .collect();
        assert!(
            modes_after.iter().all(|m| *m == "three"),
            "sensor {k}: {modes_after:?}"
        );
        let two = s
            .estimate_modes
            .iter()
            .find(|(m, _)| m == "two")
            .map_or(0, |x| x.1);
        assert!(
            (290..=310).contains(&two),
            "sensor {k}: {two} ticks on two sensors"
        );
        let d = (s.final_radius_error - clean.summary.final_radius_error).abs();
        assert!(
            d < 0.015,
            "sensor {k}: {} vs {}",
            s.final_radius_error,
            clean.summary.final_radius_error
        );
        assert!(
            s.max_estimate_error[1] < 0.02,
            "sensor {k}: {:?}",
            s.max_estimate_error
        );
    }
}

#[test]
fn noisy_runs_are_reproducible_from_their_seed() {
    let f = "[[faults]]\nkind = \"camera_noise\"\nsigma = 8.0\n";
    let a = run_rows(&scenario(f, &["sensors.model=camera", "duration=2"]));
    let b = run_rows(&scenario(f, &["sensors.model=camera", "duration=2"]));
    let c = run_rows(&scenario(
        f,
        &["sensors.model=camera", "duration=2", "seed=7"],
    ));
    assert_eq!(a.rows, b.rows);
    assert_ne!(a.rows, c.rows, "a different seed gives different noise");
}
