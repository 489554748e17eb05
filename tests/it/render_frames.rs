//! Frame behaviour: determinism of the scene a run renders through (within and across
//! processes), overlays, floor sources and updates, and clean errors on bad input or a missing
//! adapter. Renderer-level checks take the scene's own cameras and renderer.

use std::path::Path;
use std::process::Command;

use crate::render_common::*;
use image::{Rgba, RgbaImage};
use pixytrack::render::{
    AdapterPreference, FloorImage, FloorSpec, GpuContext, Overlay, OverlayBlend, OverlayShape,
    OverviewCamera, PixyCamera, RenderError, Renderer, RobotDraw,
};
use pixytrack::run::{run, RunOptions};
use pixytrack::scene::Scene;

/// Environment variable telling a child copy of this test binary what to do.
const CHILD: &str = "PIXYTRACK_RENDER_TEST_CHILD";

/// Runs the ignored test `name` of this binary in a child process with `env` set.
fn run_child(name: &str, env: &[(&str, &str)]) -> std::process::Output {
    let exe = std::env::current_exe().unwrap();
    // Test names in the one integration binary carry their module: `render_frames::name`.
    let name = format!("render_frames::{name}");
    let mut cmd = Command::new(exe);
    cmd.args([
        "--exact",
        &name,
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ]);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

fn start_frames(s: &mut Scene) -> (Vec<RgbaImage>, RgbaImage) {
    let pixy = s.render_views(&start_pose(), 0.0, 0).unwrap().to_vec();
    let ov = s.render_overview(&start_pose(), 0.0).unwrap();
    (pixy, ov)
}

#[test]
fn frames_are_byte_identical_across_renders() {
    let mut s = scene();
    let (a_pixy, a_ov) = start_frames(&mut s);
    // Something else in between: state of the previous frame must not leak, nor that of an
    // overview of another size.
    let b = s.render_views(&rotated_pose(), 0.0, 1).unwrap();
    let follow = OverviewCamera::follow([320, 240]);
    let robot = RobotDraw {
        pose: rotated_pose(),
        footprints: cams(rotated_pose())
            .iter()
            .map(PixyCamera::footprint_corners)
            .collect(),
        ..RobotDraw::default()
    };
    let f1 = s.renderer_mut().render_overview(&follow, &robot).unwrap();
    let (a2_pixy, a2_ov) = start_frames(&mut s);
    let f2 = s.renderer_mut().render_overview(&follow, &robot).unwrap();
    assert!(a_pixy == a2_pixy, "Pixy2 views differ between two renders");
    assert!(a_ov == a2_ov, "overview differs between two renders");
    assert!(f1 == f2, "follow overview differs between two renders");
    assert!(
        a_pixy[1] != b[1],
        "different poses must give different views"
    );
}

#[test]
#[ignore = "run as a child process by frames_are_byte_identical_across_processes"]
fn child_dump_frames() {
    let Ok(out) = std::env::var(CHILD) else {
        return;
    };
    let (pixy, ov) = start_frames(&mut scene());
    let mut bytes = Vec::new();
    for img in pixy.iter().chain(std::iter::once(&ov)) {
        bytes.extend_from_slice(img.as_raw());
    }
    std::fs::write(out, bytes).unwrap();
}

#[test]
fn frames_are_byte_identical_across_processes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frames.raw");
    let out = run_child("child_dump_frames", &[(CHILD, path.to_str().unwrap())]);
    assert!(
        out.status.success(),
        "child failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs = std::fs::read(&path).unwrap();
    let (pixy, ov) = start_frames(&mut scene());
    let mut ours = Vec::new();
    for img in pixy.iter().chain(std::iter::once(&ov)) {
        ours.extend_from_slice(img.as_raw());
    }
    assert_eq!(theirs.len(), ours.len());
    assert!(theirs == ours, "frames differ between processes");
}

/// Signed distance (px) from `p` to the overlay's shape, negative inside.
fn shape_distance(shape: &OverlayShape, p: [f64; 2]) -> f64 {
    match *shape {
        OverlayShape::Disc { center, radius } => {
            (p[0] - center[0]).hypot(p[1] - center[1]) - radius
        }
        OverlayShape::Rect { min, max } => {
            let c = [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0];
            let h = [(max[0] - min[0]) / 2.0, (max[1] - min[1]) / 2.0];
            let q = [(p[0] - c[0]).abs() - h[0], (p[1] - c[1]).abs() - h[1]];
            q[0].max(0.0).hypot(q[1].max(0.0)) + q[0].max(q[1]).min(0.0)
        }
    }
}

#[test]
fn overlays_change_only_the_pixels_they_cover() {
    let base_cams = scene().cameras(&on_circle_pose(), 0.0);
    let mut with = base_cams.clone();
    // Camera 1: an opaque blob cut by the bottom edge (must not spill into camera 2's rows).
    with[0]
        .overlays
        .push(Overlay::blob([60.0, 200.0], 15.0, [200, 30, 30]));
    // Camera 2: an opaque band across rows 50..70, plus a half-transparent disc.
    with[1]
        .overlays
        .push(Overlay::band(50.0, 70.0, 316, [10, 10, 10]));
    with[1].overlays.push(Overlay {
        shape: OverlayShape::Disc {
            center: [250.0, 150.0],
            radius: 20.0,
        },
        rgb: [0, 0, 255],
        alpha: 0.5,
        feather: 4.0,
        blend: OverlayBlend::Over,
    });
    // Camera 3: a glare spot.
    with[2]
        .overlays
        .push(Overlay::glare([250.0, 60.0], 30.0, 0.8));

    let mut s = scene();
    let base = s.renderer_mut().render_pixy(&base_cams).unwrap();
    let over = s.renderer_mut().render_pixy(&with).unwrap();
    for k in 0..3 {
        let (b, o) = (&base[k], &over[k]);
        let mut changed_inside = 0;
        for y in 0..b.height() {
            for x in 0..b.width() {
                let p = [f64::from(x) + 0.5, f64::from(y) + 0.5];
                let ovs = &with[k].overlays;
                let touches =
                    |j: usize| shape_distance(&ovs[j].shape, p) < ovs[j].transition() / 2.0;
                let touched = (0..ovs.len()).any(touches);
                for (j, ov) in ovs.iter().enumerate() {
                    let core = shape_distance(&ov.shape, p) <= -ov.transition() / 2.0;
                    let covered_later = (j + 1..ovs.len()).any(touches);
                    if core && ov.alpha >= 1.0 && !covered_later {
                        let [cr, cg, cb] = ov.rgb;
                        assert_eq!(
                            o.get_pixel(x, y).0,
                            [cr, cg, cb, 255],
                            "camera {} pixel ({x}, {y}) inside an opaque overlay",
                            k + 1
                        );
                    }
                }
                if touched {
                    if o.get_pixel(x, y) != b.get_pixel(x, y) {
                        changed_inside += 1;
                    }
                } else {
                    assert_eq!(
                        o.get_pixel(x, y),
                        b.get_pixel(x, y),
                        "camera {} pixel ({x}, {y}) outside every overlay changed",
                        k + 1
                    );
                }
            }
        }
        assert!(
            changed_inside > 300,
            "camera {}: overlay drew only {changed_inside} px",
            k + 1
        );
    }
}

#[test]
fn glare_adds_light() {
    let base_cams = scene().cameras(&on_circle_pose(), 0.0);
    let mut with = base_cams.clone();
    // Camera 2 is centred on the line: light is added on paint and floor alike.
    with[1]
        .overlays
        .push(Overlay::glare([158.0, 104.0], 60.0, 0.1));
    with[2]
        .overlays
        .push(Overlay::glare([158.0, 104.0], 60.0, 1.0));
    let mut s = scene();
    let base = s.renderer_mut().render_pixy(&base_cams).unwrap();
    let over = s.renderer_mut().render_pixy(&with).unwrap();
    let smoothstep = |e0: f64, e1: f64, v: f64| {
        let t = ((v - e0) / (e1 - e0)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    for (x, y) in [(158u32, 104u32), (178, 104), (158, 90), (200, 150)] {
        // Coverage of the glare's soft disc (radius 60 px, transition 120 px) at the pixel.
        let d = (f64::from(x) + 0.5 - 158.0).hypot(f64::from(y) + 0.5 - 104.0) - 60.0;
        let want = 255.0 * 0.1 * (1.0 - smoothstep(-60.0, 60.0, d));
        let (b, o) = (base[1].get_pixel(x, y).0, over[1].get_pixel(x, y).0);
        for c in 0..3 {
            let added = f64::from(o[c]) - f64::from(b[c]);
            assert!(
                (added - want).abs() <= 1.0,
                "({x}, {y}) ch {c}: +{added}, want +{want:.2}"
            );
        }
    }
    // Full strength saturates to white on floor and paint alike.
    assert_eq!(over[2].get_pixel(158, 104).0, [255, 255, 255, 255]);
    assert_eq!(over[2].get_pixel(190, 104).0, [255, 255, 255, 255]);
}

#[test]
fn overlays_on_one_camera_leave_the_others_alone() {
    let base_cams = scene().cameras(&on_circle_pose(), 0.0);
    let mut with = base_cams.clone();
    // A large blob that would cover camera 2's rows if it were not clipped to camera 1.
    with[0]
        .overlays
        .push(Overlay::blob([158.0, 208.0], 150.0, [255, 0, 0]));
    let mut s = scene();
    let base = s.renderer_mut().render_pixy(&base_cams).unwrap();
    let over = s.renderer_mut().render_pixy(&with).unwrap();
    assert!(base[0] != over[0]);
    assert!(base[1] == over[1], "camera 2 changed");
    assert!(base[2] == over[2], "camera 3 changed");
}

#[test]
fn missing_floor_png_is_a_clean_error() {
    let err = FloorSpec::from_png("no/such/floor.png", 0.001).unwrap_err();
    assert!(matches!(err, RenderError::FloorImage { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("no/such/floor.png"), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");

    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"this is not a png").unwrap();
    let err = FloorSpec::from_png(&junk, 0.001).unwrap_err();
    assert!(matches!(err, RenderError::FloorImage { .. }), "{err:?}");

    let good = dir.path().join("good.png");
    RgbaImage::new(4, 4).save(&good).unwrap();
    assert!(matches!(
        FloorSpec::from_png(&good, 0.0),
        Err(RenderError::InvalidFloor(_))
    ));
}

#[test]
fn bad_camera_input_is_an_error_not_a_panic() {
    let mut s = scene();
    let r = s.renderer_mut();
    let mut c = cams(start_pose());
    c[1].resolution = [0, 208];
    let err = r.render_pixy(&c).unwrap_err();
    assert!(err.to_string().contains("camera 2"), "{err}");
    let mut c = cams(start_pose());
    c[2].yaw = f64::NAN;
    assert!(matches!(
        r.render_pixy(&c),
        Err(RenderError::InvalidInput(_))
    ));
    let mut c = cams(start_pose());
    c[0].resolution = [100_000, 208];
    assert!(r.render_pixy(&c).is_err());
    let robot = RobotDraw {
        chassis: [f64::INFINITY, 0.5, 0.1],
        ..RobotDraw::default()
    };
    assert!(r
        .render_overview(&OverviewCamera::default(), &robot)
        .is_err());
    // The renderer still works afterwards.
    assert!(r.render_pixy(&cams(start_pose())).is_ok());
}

#[test]
fn user_png_floor_is_north_up() {
    // 2 m x 1 m floor, 1 cm per pixel, quadrants NW red, NE green, SW blue, SE yellow.
    let img = RgbaImage::from_fn(200, 100, |x, y| {
        let (east, north) = (x >= 100, y < 50);
        Rgba(match (north, east) {
            (true, false) => [255, 0, 0, 255],
            (true, true) => [0, 255, 0, 255],
            (false, false) => [0, 0, 255, 255],
            (false, true) => [255, 255, 0, 255],
        })
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("quadrants.png");
    img.save(&path).unwrap();
    let spec = FloorSpec::from_png(&path, 0.01).unwrap();
    assert_eq!(spec.size, [2.0, 1.0]);
    let pref = test_preference();
    let mut r = Renderer::new(pref, &spec).unwrap();
    // Heading east at the middle: image top = east, image left = north.
    let cam = PixyCamera::new([1.0, 0.5, 0.45], 0.0);
    let views = r.render_pixy(&[cam.clone(), cam.clone(), cam]).unwrap();
    let v = &views[0];
    assert_eq!(
        v.get_pixel(40, 40).0,
        [0, 255, 0, 255],
        "top-left = north-east"
    );
    assert_eq!(
        v.get_pixel(276, 40).0,
        [255, 255, 0, 255],
        "top-right = south-east"
    );
    assert_eq!(
        v.get_pixel(40, 168).0,
        [255, 0, 0, 255],
        "bottom-left = north-west"
    );
    assert_eq!(
        v.get_pixel(276, 168).0,
        [0, 0, 255, 255],
        "bottom-right = south-west"
    );
    // Beyond the floor's edge: the background colour.
    let edge = PixyCamera::new([0.1, 0.5, 0.45], 0.0);
    let views = r.render_pixy(&[edge.clone(), edge.clone(), edge]).unwrap();
    let bg = pixytrack::render::DEFAULT_BACKGROUND_RGB;
    assert_eq!(views[0].get_pixel(158, 200).0, [bg[0], bg[1], bg[2], 255]);
}

/// The scenario's circle on its floor at 4 mm per texel (4 m: 1000 x 1000 texels, a mip
/// chain with odd sizes).
fn circle_floor_at_4_mm() -> FloorSpec {
    let (sc, track) = (scenario(), circle());
    FloorSpec::circle(
        sc.floor.size,
        track.center,
        track.radius,
        track.line_width,
        sc.floor.color,
        sc.floor.line_color,
        0.004,
    )
    .unwrap()
}

#[test]
fn painted_floor_region_update_matches_a_full_upload() {
    let (sc, track) = (scenario(), circle());
    let spec = circle_floor_at_4_mm();
    assert_eq!(spec.image.dimensions(), [1000, 1000]);
    let pref = test_preference();
    let mut r = Renderer::new(pref, &spec).unwrap();
    let c = cams(on_circle_pose());
    let before = r.render_pixy(&c).unwrap();

    // A gap of +-3 deg of arc under camera 2 (at polar angle -60 deg).
    let mut painted: FloorImage = spec.image.clone();
    let rect = painted.paint_ring_arc(
        track.center,
        track.radius,
        track.line_width + 0.01,
        (-63f64).to_radians(),
        (-57f64).to_radians(),
        sc.floor.color,
        1.0,
    );
    r.update_floor_region(&painted, rect).unwrap();
    let partial = r.render_pixy(&c).unwrap();
    r.set_floor(&FloorSpec::new(painted)).unwrap();
    let full = r.render_pixy(&c).unwrap();
    assert!(partial == full, "partial upload differs from a full upload");
    assert!(before[1] != partial[1]);

    let dark = |img: &RgbaImage, y: u32| {
        (0..img.width())
            .filter(|&x| img.get_pixel(x, y).0[0] < 120)
            .count()
    };
    assert!(dark(&before[1], 104) > 5);
    assert_eq!(dark(&partial[1], 104), 0, "the gap is under the lens");
    assert!(dark(&partial[1], 3) > 5, "the line resumes beyond the gap");
    // Cameras 1 and 3 (about 14 deg of arc ahead and behind) do not see the gap.
    assert!(before[0] == partial[0] && before[2] == partial[2]);
    assert!(r
        .update_floor_region(&FloorImage::filled([1.0, 1.0], 0.01, [0; 3]).unwrap(), rect)
        .is_err());
}

/// The overview of a camera that does not move starts from a copy of its floor drawn once:
/// the same bytes as a frame that draws its floor, at every pose, and after the floor, the
/// background or the camera changed (the copy is then redrawn).
#[test]
fn the_overview_from_its_floor_cache_is_the_overview_drawn_whole() {
    let (sc, track) = (scenario(), circle());
    let spec = circle_floor_at_4_mm();
    let pref = test_preference();
    let mut cached = Renderer::new(pref, &spec).unwrap();
    let mut whole = Renderer::new(pref, &spec).unwrap();
    whole.set_overview_floor_cache(false);
    let top = OverviewCamera::default();
    let oblique = OverviewCamera {
        placement: pixytrack::render::OverviewPlacement::Fixed {
            eye: [-1.0, -2.5, 2.0],
            target: [0.0, 0.0, 0.0],
            fov_y_deg: 60.0,
        },
        resolution: [320, 240],
        outline_px: 2.0,
    };
    let robot = |pose: pixytrack::geometry::Pose| RobotDraw {
        pose,
        footprints: cams(pose)
            .iter()
            .map(PixyCamera::footprint_corners)
            .collect(),
        ..RobotDraw::default()
    };
    let poses = [start_pose(), rotated_pose(), on_circle_pose(), start_pose()];
    let check = |cached: &mut Renderer, whole: &mut Renderer, what: &str| {
        let mut frames = Vec::new();
        for cam in [&top, &oblique] {
            for (k, &pose) in poses.iter().enumerate() {
                let a = cached.render_overview(cam, &robot(pose)).unwrap();
                let b = whole.render_overview(cam, &robot(pose)).unwrap();
                assert!(
                    a == b,
                    "{what}: {:?}, pose {k}: the cached floor's frame differs",
                    cam.placement
                );
                frames.push(a);
            }
        }
        frames
    };
    let before = check(&mut cached, &mut whole, "first frames");
    assert!(
        before[0] != before[1],
        "the robot moved between poses 0 and 1"
    );
    assert!(before[0] == before[3], "the same pose gives the same frame");

    // A gap painted into the line: the copy of the old floor must not be used.
    let mut painted: FloorImage = spec.image.clone();
    let rect = painted.paint_ring_arc(
        track.center,
        track.radius,
        track.line_width + 0.01,
        (-30f64).to_radians(),
        (30f64).to_radians(),
        sc.floor.color,
        1.0,
    );
    for r in [&mut cached, &mut whole] {
        r.update_floor_region(&painted, rect).unwrap();
    }
    let after = check(&mut cached, &mut whole, "painted floor");
    assert!(
        after[0] != before[0],
        "the painted gap shows in the overview"
    );

    // Another colour beyond the floor, and a new floor.
    for r in [&mut cached, &mut whole] {
        r.set_background([200, 40, 40]);
    }
    let red = check(&mut cached, &mut whole, "background");
    assert!(
        red[0] != after[0],
        "the background shows in the top-down margin"
    );
    for r in [&mut cached, &mut whole] {
        r.set_floor(&spec).unwrap();
    }
    check(&mut cached, &mut whole, "new floor");
}

#[test]
#[ignore = "run as a child process by no_adapter_is_one_clear_line"]
fn child_no_adapter() {
    if std::env::var(CHILD).as_deref() != Ok("no_adapter") {
        return;
    }
    let err = GpuContext::new(AdapterPreference::Lavapipe).unwrap_err();
    println!("MESSAGE: {err}");
    assert!(matches!(err, RenderError::NoAdapter { .. }), "{err:?}");
}

#[test]
fn no_adapter_is_one_clear_line() {
    // Hide every Vulkan driver from the loader in a child process.
    let missing = Path::new("/nonexistent/pixytrack-no-icd.json");
    let m = missing.to_str().unwrap();
    let out = run_child(
        "child_no_adapter",
        &[
            (CHILD, "no_adapter"),
            ("VK_ICD_FILENAMES", m),
            ("VK_DRIVER_FILES", m),
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "child failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .find_map(|l| l.find("MESSAGE: ").map(|i| &l[i + 9..]))
        .expect("the child printed the error");
    for pkg in [
        "mesa-vulkan-drivers",
        "libvulkan1",
        "libegl1",
        "libegl-mesa0",
        "libgl1-mesa-dri",
    ] {
        assert!(line.contains(pkg), "{line}");
    }
    assert!(line.contains("lavapipe"), "{line}");
}

#[test]
fn floor_larger_than_the_texture_limit_uses_a_coarser_level() {
    let spec = circle_floor_at_4_mm();
    let mut r = Renderer::new(test_preference(), &spec).unwrap();
    assert!((r.floor_texel_size() - 0.004).abs() < 1e-12);
    // 1000 texels do not fit in 512: level 1 (500 x 500, 8 mm texels) is used.
    r.set_floor_texture_limit(512, &spec).unwrap();
    assert!((r.floor_texel_size() - 0.008).abs() < 1e-12);
    let views = r.render_pixy(&cams(on_circle_pose())).unwrap();
    // Still a dark band through the middle of camera 2, centred within 1 px.
    let row: Vec<u32> = (0..316)
        .filter(|&x| views[1].get_pixel(x, 104).0[0] < 120)
        .collect();
    assert!(!row.is_empty());
    let centre = row.iter().map(|&x| f64::from(x) + 0.5).sum::<f64>() / row.len() as f64;
    assert!((centre - 158.0).abs() <= 1.0, "band centred at {centre}");
}

/// The backend a run reports in its summary, run in memory on `adapter`.
fn run_backend(adapter: AdapterPreference) -> String {
    let sc = golden_scenario_with(&["duration=0.1"]);
    let opts = RunOptions {
        adapter,
        ..RunOptions::in_memory()
    };
    let report = run(&sc, &opts, |_| {}).unwrap_or_else(|e| panic!("{e}"));
    report
        .summary
        .adapter
        .expect("camera sensing reports its adapter")["backend"]
        .as_str()
        .expect("a backend name")
        .to_string()
}

/// The backend `pixytrack run` reports with `args` and `PIXYTRACK_ADAPTER` set to `env`.
fn cli_backend(args: &[&str], env: Option<&str>) -> String {
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_pixytrack"));
    cmd.args([
        "run",
        "--set",
        "duration=0.1",
        "--no-video",
        "--no-plots",
        "-q",
    ])
    .args(args)
    .arg("--out")
    .arg(dir.path());
    match env {
        Some(v) => cmd.env(pixytrack::render::ADAPTER_ENV, v),
        None => cmd.env_remove(pixytrack::render::ADAPTER_ENV),
    };
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    let s: serde_json::Value = serde_json::from_str(&text).unwrap();
    s["adapter"]["backend"].as_str().unwrap().to_string()
}

#[test]
fn the_adapter_choice_travels_as_a_value() {
    // Only where both software adapters exist (Mesa's lavapipe and llvmpipe GL).
    if GpuContext::new(AdapterPreference::Lavapipe).is_err()
        || GpuContext::new(AdapterPreference::Gl).is_err()
    {
        crate::skip::cannot_run(
            "the_adapter_choice_travels_as_a_value",
            "Mesa's lavapipe (Vulkan) and llvmpipe (GL) are not both available",
        );
        return;
    }
    // Through the library: the run's options reach the scene of its camera sensing.
    assert_eq!(run_backend(AdapterPreference::Gl), "gl");
    assert_eq!(run_backend(AdapterPreference::Lavapipe), "vulkan");
    // Through the CLI: the flag, else the environment variable (read once there).
    assert_eq!(cli_backend(&["--adapter", "gl"], None), "gl");
    assert_eq!(cli_backend(&[], Some("gl")), "gl");
    assert_eq!(
        cli_backend(&["--adapter", "lavapipe"], Some("gl")),
        "vulkan"
    );
}
