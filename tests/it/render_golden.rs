//! Golden frames of the paper-fig5 set-up: the three Pixy2 views and the overview for a few
//! fixed poses, rendered through the scene a run uses (`Scene::render_views`,
//! `Scene::render_overview`), compared with `tests/golden/*.png` under `Tolerance::default()`
//! (4/255 per channel on at most 0.2 % of the pixels). Regenerate with `UPDATE_GOLDEN=1 cargo
//! test --release --test render_golden`; a missing golden fails.

use std::path::{Path, PathBuf};

use crate::render_common::*;
use image::RgbaImage;
use pixytrack::geometry::Pose;
use pixytrack::render::golden::{self, GoldenMode, Status, Tolerance};
use pixytrack::render::{AdapterPreference, GpuContext, Overlay};
use pixytrack::scene::Scene;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("golden")
}

/// Named frames: NAME-pixy1..3 and NAME-overview for each pose, one follow view, and the
/// three views with lens-fault overlays. `scene` has the top-down overview, `follow` the
/// follow overview.
fn frames(scene: &mut Scene, follow: &mut Scene) -> Vec<(String, RgbaImage)> {
    let poses = [
        ("start", start_pose()),
        ("oncircle", on_circle_pose()),
        ("rotated", rotated_pose()),
    ];
    let mut out = Vec::new();
    for (name, pose) in poses {
        let views = scene.render_views(&pose, 0.0, 0).unwrap();
        for (k, v) in views.into_iter().enumerate() {
            out.push((format!("{name}-pixy{}", k + 1), v));
        }
        let ov = scene.render_overview(&pose, 0.0).unwrap();
        out.push((format!("{name}-overview"), ov));
    }
    let f = follow.render_overview(&on_circle_pose(), 0.0).unwrap();
    out.push(("oncircle-follow".to_string(), f));
    // Overlays of the renderer's own (a run makes them from lens faults, whose colours are
    // fixed): a blob on camera 1, a band on camera 2, glare on camera 3, on the scene's cameras.
    let mut c = scene.cameras(&on_circle_pose(), 0.0);
    c[0].overlays
        .push(Overlay::blob([100.0, 80.0], 30.0, [30, 25, 20]));
    c[1].overlays
        .push(Overlay::band(90.0, 120.0, 316, [15, 15, 15]));
    c[2].overlays
        .push(Overlay::glare([170.0, 100.0], 50.0, 0.7));
    let views = scene.renderer_mut().render_pixy(&c).unwrap();
    for (k, v) in views.into_iter().enumerate() {
        out.push((format!("overlays-pixy{}", k + 1), v));
    }
    out
}

#[test]
fn golden_frames_match() {
    let named = frames(&mut scene(), &mut follow_scene());
    let set: Vec<(&str, &RgbaImage)> = named.iter().map(|(n, i)| (n.as_str(), i)).collect();
    let mode = GoldenMode::from_env();
    let outcomes = golden::check_set(&set, &golden_dir(), &Tolerance::default(), mode).unwrap();
    assert_eq!(outcomes.len(), 16);
    let mut failed = Vec::new();
    for o in &outcomes {
        eprintln!("{}", o.summary());
        if !o.passed() {
            failed.push(o.summary());
        }
    }
    assert!(
        failed.is_empty(),
        "golden frames differ on {}:\n{}",
        scene().adapter(),
        failed.join("\n")
    );
}

/// The GPU raster's views (`render.camera_sampling = "pinhole"`) against the same goldens: on
/// a CPU adapter `golden_frames_match` checks the views drawn from the floor on the CPU, so
/// the raster is checked here (on a hardware adapter both are the raster).
#[test]
fn raster_views_match_the_goldens() {
    let mut s = Scene::new(
        &golden_scenario_with(&["render.camera_sampling=pinhole"]),
        test_preference(),
    )
    .unwrap();
    assert!(!s.samples_floor());
    let mut failed = Vec::new();
    for (name, pose) in [
        ("start", start_pose()),
        ("oncircle", on_circle_pose()),
        ("rotated", rotated_pose()),
    ] {
        for (k, v) in s.render_views(&pose, 0.0, 0).unwrap().iter().enumerate() {
            let path = golden_dir().join(format!("{name}-pixy{}.png", k + 1));
            let o = golden::compare(v, &path, &Tolerance::default()).unwrap();
            eprintln!("raster {}", o.summary());
            if !o.passed() {
                failed.push(o.summary());
            }
        }
    }
    assert!(
        failed.is_empty(),
        "raster views differ on {}:\n{}",
        s.adapter(),
        failed.join("\n")
    );
}

#[test]
fn tolerance_catches_a_one_pixel_shift() {
    // A robot one Pixy2 pixel (1.6 mm) to the side must fail against the unshifted frame;
    // the same frame must pass. Checked in a temporary folder, not against the goldens.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ref.png");
    let pose = on_circle_pose();
    let r = rig();
    let px = r.footprint[0] / f64::from(r.resolution[0]);
    let shifted = Pose::new(
        pose.x + px * pose.theta.sin(),
        pose.y - px * pose.theta.cos(),
        pose.theta,
    );
    let mut s = scene();
    let a = s.render_views(&pose, 0.0, 0).unwrap();
    let b = s.render_views(&shifted, 0.0, 0).unwrap();
    golden::update(&a[1], &path).unwrap();
    let same = golden::compare(&a[1], &path, &Tolerance::default()).unwrap();
    assert_eq!(same.status, Status::Pass);
    assert_eq!(same.max_diff, 0);
    let off = golden::compare(&b[1], &path, &Tolerance::default()).unwrap();
    eprintln!("one-pixel shift: {}", off.summary());
    assert_eq!(off.status, Status::Fail, "{}", off.summary());
    assert!(dir.path().join("ref-actual.png").exists());
    assert!(dir.path().join("ref-diff.png").exists());
}

#[test]
fn software_vulkan_and_gl_agree_within_tolerance() {
    // Only where both software adapters exist (Mesa's lavapipe and llvmpipe GL).
    if GpuContext::new(AdapterPreference::Lavapipe).is_err()
        || GpuContext::new(AdapterPreference::Gl).is_err()
    {
        crate::skip::cannot_run(
            "software_vulkan_and_gl_agree_within_tolerance",
            "Mesa's lavapipe (Vulkan) and llvmpipe (GL) are not both available",
        );
        return;
    }
    // The raster on both (on a CPU adapter `auto` would draw the Pixy2 views from the floor
    // on the CPU, the same bytes on both adapters).
    let open = |sets: &[&str], pref| {
        let mut all = vec!["render.camera_sampling=pinhole"];
        all.extend_from_slice(sets);
        Scene::new(&golden_scenario_with(&all), pref).unwrap()
    };
    let mut vk = open(&[], AdapterPreference::Lavapipe);
    let mut vk_follow = open(&["render.overview=follow"], AdapterPreference::Lavapipe);
    let mut gl = open(&[], AdapterPreference::Gl);
    let mut gl_follow = open(&["render.overview=follow"], AdapterPreference::Gl);
    let a = frames(&mut vk, &mut vk_follow);
    let b = frames(&mut gl, &mut gl_follow);
    let dir = tempfile::tempdir().unwrap();
    for ((name, va), (_, vb)) in a.iter().zip(b.iter()) {
        let path = dir.path().join(format!("{name}.png"));
        golden::update(va, &path).unwrap();
        let o = golden::compare(vb, &path, &Tolerance::default()).unwrap();
        eprintln!("vulkan vs gl {}", o.summary());
        assert!(o.passed(), "{}", o.summary());
    }
}
