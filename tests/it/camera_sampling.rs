//! The sensor models' two sample sources against each other: `render.camera_sampling =
//! "auto"` samples the floor picture straight through each sub-exposure's floor homography
//! (no pass-1 raster when nothing but the floor is in view), `"pinhole"` renders a pass-1
//! pinhole view on the GPU and resamples it (the frames of earlier versions, byte for byte).
//! The two are different filters of the same floor, so they agree within a tolerance, and
//! the line program must read the same main vector from both.

use crate::render_common::*;
use nalgebra::Isometry3;
use pixytrack::config::Scenario;
use pixytrack::geometry::{Circle, Pose};
use pixytrack::scene::{flat_chassis, Scene};
use pixytrack::vision::{Extractor, WorkingImage};

fn scenario(sets: &[&str]) -> Scenario {
    let mut all = vec!["sensors.camera.model=pixy2".to_string()];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scenario::builtin("paper-fig5", &all).unwrap_or_else(|e| panic!("{e}"))
}

fn open(sc: &Scenario) -> Scene {
    Scene::new(sc, test_preference()).unwrap_or_else(|e| panic!("{e}"))
}

/// The chassis on the circle at `w` rad/s (the paper's reference speed), started at
/// `phase` (rad) and `offset` (m) outside the line, heading along it.
fn circling(c: Circle, w: f64, phase: f64, offset: f64) -> impl Fn(f64) -> Isometry3<f64> {
    move |t: f64| {
        let phi = phase + w * t;
        let r = c.radius + offset;
        flat_chassis(&Pose::new(
            c.center[0] + r * phi.cos(),
            c.center[1] + r * phi.sin(),
            phi + std::f64::consts::FRAC_PI_2,
        ))
    }
}

/// Differences between two working images: (largest, mean, fraction beyond the golden
/// frames' threshold of 4).
fn diff(a: &[u8], b: &[u8]) -> (u8, f64, f64) {
    let mut max = 0u8;
    let mut sum = 0u64;
    let mut beyond = 0usize;
    for (x, y) in a.iter().zip(b) {
        let d = x.abs_diff(*y);
        max = max.max(d);
        sum += u64::from(d);
        beyond += usize::from(d > 4);
    }
    (
        max,
        sum as f64 / a.len() as f64,
        beyond as f64 / a.len() as f64,
    )
}

/// 4 s of paper-fig5 (240 frames, the three cameras, blur, rolling shutter, noise) through
/// both sources: working images within tolerance and the line program's main vector equal in
/// at least 99 % of the camera frames.
#[test]
fn floor_sampling_agrees_with_the_pinhole_pass_over_a_4s_sequence() {
    let floor = scenario(&[]);
    let pinhole = scenario(&["render.camera_sampling=pinhole"]);
    let mut a = open(&floor);
    let mut b = open(&pinhole);
    assert!(
        a.samples_floor(),
        "auto samples the floor without obstacles"
    );
    assert!(!b.samples_floor(), "pinhole never does");
    let c = Circle::from_track(&floor.track);
    let motion = circling(c, 1.0, -1.0, 0.01);
    let mut ex_a: Vec<Extractor> = (0..3)
        .map(|_| Extractor::new(floor.sensors.pixy.clone()))
        .collect();
    let mut ex_b: Vec<Extractor> = (0..3)
        .map(|_| Extractor::new(floor.sensors.pixy.clone()))
        .collect();
    let (mut worst, mut mean_sum, mut beyond_sum) = (0u8, 0.0, 0.0);
    let (mut same, mut total, mut seen) = (0usize, 0usize, 0usize);
    let frames = 240u64;
    for k in 1..=frames {
        let t = k as f64 / 60.0;
        let fa = a.render_working(&motion, t, k).unwrap();
        let fb = b.render_working(&motion, t, k).unwrap();
        let (wa, wb) = (
            fa.working.expect("fast path"),
            fb.working.expect("fast path"),
        );
        for i in 0..3 {
            let (max, mean, beyond) = diff(&wa[i], &wb[i]);
            worst = worst.max(max);
            mean_sum += mean;
            beyond_sum += beyond;
            let ms = (t * 1000.0).round() as u32;
            let ia = WorkingImage::from_working_pixels(wa[i].clone()).unwrap();
            let ib = WorkingImage::from_working_pixels(wb[i].clone()).unwrap();
            let va = ex_a[i].process(&ia, ms).main;
            let vb = ex_b[i].process(&ib, ms).main;
            total += 1;
            seen += usize::from(va.is_some());
            same += usize::from(va == vb);
        }
    }
    let n = (3 * frames) as f64;
    let (mean, beyond) = (mean_sum / n, beyond_sum / n);
    let agree = same as f64 / total as f64;
    eprintln!(
        "floor vs pinhole over {frames} frames x 3 cameras: max diff {worst}/255, mean {mean:.3}, \
         {:.3} % beyond 4; main vectors equal in {same} of {total} ({:.2} %), {seen} with a line",
        100.0 * beyond,
        100.0 * agree
    );
    assert!(
        seen as f64 > 0.9 * n,
        "the line is in view: {seen} of {total}"
    );
    assert!(mean < 1.5, "mean difference {mean}");
    assert!(
        beyond < 0.02,
        "{} % of samples differ by more than 4",
        100.0 * beyond
    );
    assert!(
        agree >= 0.99,
        "main vectors equal in {:.2} %",
        100.0 * agree
    );
}

/// With an obstacle in the scene the floor is not all there is to see: `auto` keeps the
/// pass-1 raster.
#[test]
fn obstacles_keep_the_pinhole_pass() {
    let text = format!(
        "{}\n[[floor.obstacles]]\nshape = \"cable\"\ncenter = [3.5, 3.5]\nsize = [0.5]\nheight = 0.01\n",
        include_str!("../../assets/scenarios/paper-fig5.toml")
    );
    let sc = Scenario::parse(
        &text,
        "obstacle.toml",
        &[
            "sensors.camera.model=pixy2".into(),
            "plant.model=rapier".into(),
        ],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(!open(&sc).samples_floor());
    let ideal = Scenario::parse(
        &text,
        "obstacle.toml",
        &["sensors.camera.model=ideal".into()],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(!open(&ideal).samples_floor());
    // Without obstacles the ideal pinhole draws from the floor where the adapter is a CPU.
    let plain = open(&scenario(&["sensors.camera.model=ideal"]));
    assert_eq!(plain.samples_floor(), plain.adapter().device_type == "Cpu");
    assert!(!open(&scenario(&[
        "sensors.camera.model=ideal",
        "render.camera_sampling=pinhole"
    ]))
    .samples_floor());
}

/// Pixels of two RGBA views differing in some channel by more than the golden threshold (4),
/// the largest channel difference and the mean channel difference.
fn rgba_diff(a: &image::RgbaImage, b: &image::RgbaImage) -> (usize, u8, f64) {
    assert_eq!(a.dimensions(), b.dimensions());
    let (mut beyond, mut max, mut sum) = (0usize, 0u8, 0u64);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let d =
            p.0.iter()
                .zip(q.0)
                .map(|(x, y)| x.abs_diff(y))
                .max()
                .unwrap_or(0);
        beyond += usize::from(d > 4);
        max = max.max(d);
        sum +=
            p.0.iter()
                .zip(q.0)
                .map(|(x, y)| u64::from(x.abs_diff(y)))
                .sum::<u64>();
    }
    (beyond, max, sum as f64 / (4 * a.len() / 4) as f64)
}

/// The ideal pinhole's views drawn from the floor on the CPU (`auto` on a CPU adapter)
/// against the GPU raster (`pinhole`): on the golden set-up's poses (and a tilted chassis)
/// within the golden tolerance, and over 4 s of paper-fig5 (240 frames, the three cameras)
/// within it in every frame, with the line program's main vector equal in at least 99 % of
/// the camera frames.
#[test]
fn ideal_views_from_the_floor_agree_with_the_raster() {
    let mut a = open(&golden_scenario_with(&[]));
    let mut b = open(&golden_scenario_with(&["render.camera_sampling=pinhole"]));
    if !a.samples_floor() {
        // A hardware adapter: `auto` is the raster itself.
        eprintln!("ideal views: {} keeps the raster", a.adapter());
        assert_ne!(a.adapter().device_type, "Cpu");
        return;
    }
    assert!(!b.samples_floor());
    let limit = |img: &image::RgbaImage| (0.002 * f64::from(img.width() * img.height())) as usize;
    let tilted = {
        let flat = flat_chassis(&on_circle_pose());
        let tilt = nalgebra::UnitQuaternion::from_euler_angles(0.02, -0.015, 0.0);
        Isometry3::from_parts(flat.translation, flat.rotation * tilt)
    };
    let mut views = Vec::new();
    for pose in [
        start_pose(),
        on_circle_pose(),
        rotated_pose(),
        left_5cm_pose(),
    ] {
        views.push((
            a.render_views(&pose, 0.0, 0).unwrap(),
            b.render_views(&pose, 0.0, 0).unwrap(),
        ));
    }
    views.push((
        a.render_frame(&|_| tilted, 0.0, 0).unwrap().video,
        b.render_frame(&|_| tilted, 0.0, 0).unwrap().video,
    ));
    for (k, (va, vb)) in views.iter().enumerate() {
        for i in 0..3 {
            let (beyond, max, mean) = rgba_diff(&va[i], &vb[i]);
            eprintln!(
                "ideal pose {k} camera {}: max {max}/255, mean {mean:.4}, {beyond} px beyond 4",
                i + 1
            );
            assert!(
                beyond <= limit(&va[i]),
                "pose {k} camera {}: {beyond} px beyond 4",
                i + 1
            );
        }
    }

    let sc = scenario(&["sensors.camera.model=ideal"]);
    let mut a = open(&sc);
    let mut b = open(&scenario(&[
        "sensors.camera.model=ideal",
        "render.camera_sampling=pinhole",
    ]));
    assert!(a.samples_floor() && !b.samples_floor());
    let c = Circle::from_track(&sc.track);
    let motion = circling(c, 1.0, -1.0, 0.01);
    let new = || -> Vec<Extractor> {
        (0..3)
            .map(|_| Extractor::new(sc.sensors.pixy.clone()))
            .collect()
    };
    let (mut ex_a, mut ex_b) = (new(), new());
    let (mut worst, mut mean_sum, mut beyond_max) = (0u8, 0.0, 0usize);
    let (mut same, mut total, mut seen) = (0usize, 0usize, 0usize);
    let frames = 240u64;
    for k in 1..=frames {
        let t = k as f64 / 60.0;
        let fa = a.render_frame(&motion, t, k).unwrap().video;
        let fb = b.render_frame(&motion, t, k).unwrap().video;
        for i in 0..3 {
            let (beyond, max, mean) = rgba_diff(&fa[i], &fb[i]);
            worst = worst.max(max);
            mean_sum += mean;
            beyond_max = beyond_max.max(beyond);
            assert!(
                beyond <= limit(&fa[i]),
                "frame {k} camera {}: {beyond} px beyond 4",
                i + 1
            );
            let ms = (t * 1000.0).round() as u32;
            let img = |v: &image::RgbaImage| {
                WorkingImage::from_rgba(v.width(), v.height(), v.as_raw()).unwrap()
            };
            let va = ex_a[i].process(&img(&fa[i]), ms).main;
            let vb = ex_b[i].process(&img(&fb[i]), ms).main;
            total += 1;
            seen += usize::from(va.is_some());
            same += usize::from(va == vb);
        }
    }
    let n = (3 * frames) as f64;
    let agree = same as f64 / total as f64;
    eprintln!(
        "ideal floor vs raster over {frames} frames x 3 cameras: max diff {worst}/255, mean {:.4}, \
         at most {beyond_max} px of a view beyond 4; main vectors equal in {same} of {total} \
         ({:.2} %), {seen} with a line",
        mean_sum / n,
        100.0 * agree
    );
    assert!(
        seen as f64 > 0.9 * n,
        "the line is in view: {seen} of {total}"
    );
    assert!(
        agree >= 0.99,
        "main vectors equal in {:.2} %",
        100.0 * agree
    );
}

/// A floor fault that paints the floor reaches the floor source: the line gap's frames match
/// a fresh scene whose floor holds the gap from the start, in both sources.
#[test]
fn floor_faults_reach_the_floor_source() {
    let c = Circle::from_track(&scenario(&[]).track);
    let gap = "[[faults]]\nkind = \"line_gap\"\nfrom = 0.5\nat_deg = -57.0\nlength = 0.3\n";
    let always = "[[faults]]\nkind = \"line_gap\"\nat_deg = -57.0\nlength = 0.3\n";
    let with = |faults: &str| {
        let text = format!(
            "{}\n{faults}",
            include_str!("../../assets/scenarios/paper-fig5.toml")
        );
        Scenario::parse(&text, "gap.toml", &["sensors.camera.model=pixy2".into()])
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let mut late = open(&with(gap));
    let mut early = open(&with(always));
    assert!(late.samples_floor());
    let at = circling(c, 0.0, (-60f64).to_radians(), 0.0);
    let before = late.render_working(&at, 0.1, 1).unwrap().working.unwrap();
    let after = late.render_working(&at, 1.0, 2).unwrap().working.unwrap();
    let fresh = early.render_working(&at, 1.0, 2).unwrap().working.unwrap();
    assert_eq!(after, fresh, "the painted gap is in the floor source");
    let (max, _, _) = diff(&before[0], &after[0]);
    assert!(
        max > 50,
        "the gap changes what camera 1 sees (max diff {max})"
    );
}

/// A scene told that no full frame will be asked for makes the sub-exposure poses of only the
/// rows the working images read: the working images keep their bytes (motion blur, rolling
/// shutter, noise and a camera-noise fault in play), and the full frame is dropped, not made.
#[test]
fn frames_without_their_full_frame_keep_the_working_images() {
    use pixytrack::scene::FullFrame;
    let text = format!(
        "{}\n[[faults]]\nkind = \"camera_noise\"\nsigma = 6.0\nsensor = 2\n",
        include_str!("../../assets/scenarios/paper-fig5.toml")
    );
    let sc = Scenario::parse(&text, "noise.toml", &["sensors.camera.model=pixy2".into()])
        .unwrap_or_else(|e| panic!("{e}"));
    let (mut keeps, mut drops) = (open(&sc), open(&sc));
    drops.set_full_frames(false);
    let c = Circle::from_track(&sc.track);
    let motion = circling(c, 1.5, 0.3, -0.02);
    for k in 0..12u64 {
        let t = 0.2 + k as f64 / 60.0;
        let a = keeps.render_working(&motion, t, k).unwrap();
        let b = drops.render_working(&motion, t, k).unwrap();
        assert!(matches!(a.full, FullFrame::Deferred(_)), "frame {k}");
        assert!(matches!(b.full, FullFrame::Dropped), "frame {k}");
        let (wa, wb) = (a.working.expect("working"), b.working.expect("working"));
        for i in 0..3 {
            assert!(wa[i] == wb[i], "frame {k}, camera {}", i + 1);
        }
        // The working images move from frame to frame (the test sees real frames).
        assert!(wa[0].iter().any(|&v| v != wa[0][0]), "frame {k}");
    }
}

/// A run that keeps no frames (no video, no `run.mcap`) senses exactly as one that keeps them:
/// the same log, while its camera sensing has no full frame to give.
#[test]
fn a_run_that_keeps_no_frames_logs_as_one_that_does() {
    use pixytrack::run::{run, RunOptions};
    let sc = scenario(&["duration=1.5", "plant.model=rapier"]);
    let rows = RunOptions {
        adapter: test_preference(),
        ..RunOptions::with_rows()
    };
    let lean = run(&sc, &rows, |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut with_mcap = sc.clone();
    with_mcap.output.mcap = true;
    let opts = RunOptions {
        out_dir: Some(dir.path().join("run")),
        plots: false,
        video: None,
        ..rows.clone()
    };
    let kept = run(&with_mcap, &opts, |_| {}).unwrap();
    assert!(kept.mcap.is_some(), "the second run wrote run.mcap");
    assert_eq!(lean.rows.len(), kept.rows.len());
    assert!(lean.rows.len() > 80);
    for (a, b) in lean.rows.iter().zip(&kept.rows) {
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "t = {}", a.t);
    }
}

/// A frame whose full frame is not made yet is handed out as a pending frame that another
/// thread makes (a run's video makes its camera views beside the simulation): it gives the
/// bytes the frame made on demand has (raw frames, views, features), with motion blur, the
/// rolling shutter, noise and a camera-noise fault in play; once the frame is made, none is
/// pending.
#[test]
fn a_pending_frame_made_on_another_thread_is_the_frame_made_on_demand() {
    use pixytrack::sim::Simulation;
    let text = format!(
        "{}\n[[faults]]\nkind = \"camera_noise\"\nsigma = 6.0\nsensor = 2\n",
        include_str!("../../assets/scenarios/paper-fig5.toml")
    );
    let sets = ["sensors.camera.model=pixy2".into(), "duration=0.5".into()];
    let sc = Scenario::parse(&text, "noise.toml", &sets).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(&sc, test_preference()).unwrap_or_else(|e| panic!("{e}"));
    let mut frames = 0;
    while sim.next_row().unwrap().is_some() {
        let Some(job) = sim.sensing().pending_frame() else {
            panic!("a frame at t = {} is pending", sim.time());
        };
        let t = job.t();
        let made = std::thread::spawn(move || job.make()).join().unwrap();
        let here = sim.sensing().camera_frame().expect("a camera frame");
        assert_eq!(made.t, t);
        assert!(made == *here, "frame at t = {t}");
        assert!(made.raw.is_some(), "the sensor model's raw frames");
        assert!(
            made.images[1]
                .pixels()
                .any(|p| p != made.images[1].get_pixel(0, 0)),
            "a real picture at t = {t}"
        );
        assert!(
            sim.sensing().pending_frame().is_none(),
            "made, so not pending (t = {t})"
        );
        frames += 1;
    }
    assert!(frames >= 25, "{frames} frames");
}

/// A run's video is the same bytes whether its camera views are made beside the simulation
/// (no `run.mcap`: every frame is pending when the video takes it) or on the simulation's
/// thread (with `run.mcap`, whose tap makes every frame first): the views come to the
/// encoder in order and as the frame made on demand has them.
#[test]
fn a_video_with_views_made_beside_the_simulation_is_the_same_bytes() {
    use pixytrack::output::video::VideoFormat;
    use pixytrack::run::{run, RunOptions};
    let sc = scenario(&["duration=1.0", "plant.model=rapier"]);
    let dir = tempfile::tempdir().unwrap();
    let video_of = |sc: &Scenario, name: &str| {
        let opts = RunOptions {
            out_dir: Some(dir.path().join(name)),
            plots: false,
            video: Some(VideoFormat::Mp4),
            adapter: test_preference(),
            ..RunOptions::in_memory()
        };
        let report = run(sc, &opts, |_| {}).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(report.summary.outcome, "ok", "{name}");
        std::fs::read(dir.path().join(name).join("video.mp4")).unwrap()
    };
    let beside = video_of(&sc, "beside");
    let mut with_mcap = sc.clone();
    with_mcap.output.mcap = true;
    let on_thread = video_of(&with_mcap, "on-thread");
    assert!(
        beside.len() > 10_000,
        "a real video: {} bytes",
        beside.len()
    );
    assert!(
        beside == on_thread,
        "{} against {} bytes",
        beside.len(),
        on_thread.len()
    );
}
