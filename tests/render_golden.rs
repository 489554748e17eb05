//! Golden frames of the paper-fig5 set-up: the three Pixy2 views and the overview for a few
//! fixed poses, compared with `tests/golden/*.png` under `Tolerance::default()` (4/255 per
//! channel on at most 0.2 % of the pixels). Regenerate with `UPDATE_GOLDEN=1 cargo test
//! --release --test render_golden`; a missing golden fails.

mod render_common;

use std::path::{Path, PathBuf};

use image::RgbaImage;
use pixytrack::render::golden::{self, GoldenMode, Status, Tolerance};
use pixytrack::render::{
    AdapterPreference, FloorSpec, GpuContext, Overlay, OverviewCamera, Renderer, RobotDraw,
};
use render_common::*;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("golden")
}

/// Named frames: NAME-pixy1..3 and NAME-overview for each pose, one follow view, and the
/// three views with lens-fault overlays.
fn frames(r: &mut Renderer) -> Vec<(String, RgbaImage)> {
    let poses = [
        ("start", start_pose()),
        ("oncircle", on_circle_pose()),
        ("rotated", rotated_pose()),
    ];
    let mut out = Vec::new();
    for (name, pose) in poses {
        let c = cams(pose);
        let views = r.render_pixy(&c).unwrap();
        for (k, v) in views.into_iter().enumerate() {
            out.push((format!("{name}-pixy{}", k + 1), v));
        }
        let robot = RobotDraw::with_cameras(pose, &c);
        let ov = r
            .render_overview(&OverviewCamera::default(), &robot)
            .unwrap();
        out.push((format!("{name}-overview"), ov));
    }
    let c = cams(on_circle_pose());
    let robot = RobotDraw::with_cameras(on_circle_pose(), &c);
    let follow = r
        .render_overview(&OverviewCamera::follow([640, 480]), &robot)
        .unwrap();
    out.push(("oncircle-follow".to_string(), follow));
    // Lens faults: a blob on camera 1, a band on camera 2, glare on camera 3.
    let mut c = cams(on_circle_pose());
    c[0].overlays
        .push(Overlay::blob([100.0, 80.0], 30.0, [30, 25, 20]));
    c[1].overlays
        .push(Overlay::band(90.0, 120.0, 316, [15, 15, 15]));
    c[2].overlays
        .push(Overlay::glare([170.0, 100.0], 50.0, 0.7));
    for (k, v) in r.render_pixy(&c).unwrap().into_iter().enumerate() {
        out.push((format!("overlays-pixy{}", k + 1), v));
    }
    out
}

#[test]
fn golden_frames_match() {
    let mut r = renderer();
    let named = frames(&mut r);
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
        r.adapter_info(),
        failed.join("\n")
    );
}

#[test]
fn tolerance_catches_a_one_pixel_shift() {
    // A robot 1.6 mm (one Pixy2 pixel) to the side must fail against the unshifted frame;
    // the same frame must pass. Checked in a temporary folder, not against the goldens.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ref.png");
    let pose = on_circle_pose();
    let px = 2.0 * HEIGHT * 30f64.to_radians().tan() / 316.0;
    let shifted = [
        pose[0] + px * pose[2].sin(),
        pose[1] - px * pose[2].cos(),
        pose[2],
    ];
    let mut r = renderer();
    let a = r.render_pixy(&cams(pose)).unwrap();
    let b = r.render_pixy(&cams(shifted)).unwrap();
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
    let (Ok(vk), Ok(gl)) = (
        GpuContext::new(AdapterPreference::Lavapipe),
        GpuContext::new(AdapterPreference::Gl),
    ) else {
        eprintln!("skipped: lavapipe and GL are not both available");
        return;
    };
    let floor = FloorSpec::paper();
    let mut rv = Renderer::with_context(vk, &floor).unwrap();
    let mut rg = Renderer::with_context(gl, &floor).unwrap();
    let a = frames(&mut rv);
    let b = frames(&mut rg);
    let dir = tempfile::tempdir().unwrap();
    for ((name, va), (_, vb)) in a.iter().zip(b.iter()) {
        let path = dir.path().join(format!("{name}.png"));
        golden::update(va, &path).unwrap();
        let o = golden::compare(vb, &path, &Tolerance::default()).unwrap();
        eprintln!("vulkan vs gl {}", o.summary());
        assert!(o.passed(), "{}", o.summary());
    }
}
