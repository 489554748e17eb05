//! Shared by the `render_*` integration tests: one renderer per test binary (tests in a
//! binary run on parallel threads and take turns), and the poses of the paper's set-up.
#![allow(dead_code)]

use std::sync::{LazyLock, Mutex, MutexGuard};

use pixytrack::render::{pixy_rig, AdapterPreference, FloorSpec, PixyCamera, Renderer};

/// Paper track: circle centre (m), radius (m), line width (m).
pub const CENTER: [f64; 2] = [2.0, 2.0];
pub const RADIUS: f64 = 1.0;
pub const LINE_WIDTH: f64 = 0.02;
/// Lens spacing d (m) and height h (m).
pub const SPACING: f64 = 0.25;
pub const HEIGHT: f64 = 0.45;

/// The adapter the tests use: PIXYTRACK_ADAPTER if set, else lavapipe (the goldens were made
/// on it and CI has no GPU), else whatever `auto` finds.
pub fn test_preference() -> AdapterPreference {
    match std::env::var(pixytrack::render::ADAPTER_ENV) {
        Ok(v) if !v.trim().is_empty() => v.parse().expect("PIXYTRACK_ADAPTER is valid"),
        _ => {
            if pixytrack::render::GpuContext::new(AdapterPreference::Lavapipe).is_ok() {
                AdapterPreference::Lavapipe
            } else {
                eprintln!("lavapipe not found; render tests use adapter auto");
                AdapterPreference::Auto
            }
        }
    }
}

static RENDERER: LazyLock<Mutex<Renderer>> = LazyLock::new(|| {
    let r = Renderer::new(test_preference(), &FloorSpec::paper()).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("render tests on {}", r.adapter_info());
    Mutex::new(r)
});

/// The shared renderer with the paper floor, on [`test_preference`].
pub fn renderer() -> MutexGuard<'static, Renderer> {
    RENDERER.lock().unwrap_or_else(|p| p.into_inner())
}

/// Paper fig. 5 start pose: x = 1.8 m, y = 0.8 m, theta = 1 deg.
pub fn start_pose() -> [f64; 3] {
    [1.8, 0.8, 1f64.to_radians()]
}

/// On the circle at polar angle -60 deg about its centre, heading tangentially
/// counter-clockwise (theta = 30 deg).
pub fn on_circle_pose() -> [f64; 3] {
    let phi = (-60f64).to_radians();
    [
        CENTER[0] + RADIUS * phi.cos(),
        CENTER[1] + RADIUS * phi.sin(),
        phi + std::f64::consts::FRAC_PI_2,
    ]
}

/// The on-circle pose moved 5 cm to the robot's left (towards the centre).
pub fn left_5cm_pose() -> [f64; 3] {
    let [x, y, th] = on_circle_pose();
    [x - 0.05 * th.sin(), y + 0.05 * th.cos(), th]
}

/// The on-circle pose turned 20 deg counter-clockwise.
pub fn rotated_pose() -> [f64; 3] {
    let [x, y, th] = on_circle_pose();
    [x, y, th + 20f64.to_radians()]
}

/// The three Pixy2 cameras of Assumption 3 at `pose`.
pub fn cams(pose: [f64; 3]) -> [PixyCamera; 3] {
    pixy_rig(pose, SPACING, RADIUS, HEIGHT)
}
