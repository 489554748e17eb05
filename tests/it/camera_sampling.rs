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
    assert!(!open(&scenario(&["sensors.camera.model=ideal"])).samples_floor());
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
