//! The fast sensing path of the sensor models: `Scene::render_working` computes only the
//! sensor samples the grabbers read and makes the raw frames and video views on demand. Its
//! working images must be byte-identical to capturing the full raw frame
//! (`WorkingImage::from_bayer` of `Scene::render_frame`), and its deferred full frame must be
//! the full frame itself, with motion blur, the rolling shutter, noise, the lamp, lens
//! overlays (occlusion, glare), the faulted gain, noise and light level, and auto exposure;
//! from the floor source (the default) and from the pass-1 pinhole raster.

use crate::render_common::*;
use nalgebra::Isometry3;
use pixytrack::config::Scenario;
use pixytrack::geometry::Pose;
use pixytrack::scene::{flat_chassis, FullFrame, Scene};
use pixytrack::vision::WorkingImage;

/// The Pixy2 preset on paper-fig5, with `faults` (TOML tables) and `sets` on top.
fn scenario(faults: &str, sets: &[&str]) -> Scenario {
    let text = format!(
        "{}\n{faults}",
        include_str!("../../assets/scenarios/paper-fig5.toml")
    );
    let mut all = vec!["sensors.camera.model=pixy2".to_string()];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scenario::parse(&text, "test.toml", &all).unwrap_or_else(|e| panic!("{e}"))
}

fn open(sc: &Scenario) -> Scene {
    Scene::new(sc, test_preference()).unwrap_or_else(|e| panic!("{e}"))
}

/// A chassis driving the circle at 0.5 m/s while turning at 1.5 rad/s from `start` at
/// t = 1 s (blur and rolling-shutter skew in every camera).
fn driving(start: Pose) -> impl Fn(f64) -> Isometry3<f64> {
    move |t: f64| {
        let dt = t - 1.0;
        let th = start.theta + 1.5 * dt;
        flat_chassis(&Pose::new(
            start.x + 0.5 * dt * start.theta.cos(),
            start.y + 0.5 * dt * start.theta.sin(),
            th,
        ))
    }
}

/// Renders `frames` frames of the same motion through both paths of two scenes of `sc` and
/// checks the working images and full frames byte for byte; returns how many frames took
/// the fast path.
fn compare(sc: &Scenario, frames: u64) -> usize {
    let mut full = open(sc);
    let mut fast = open(sc);
    let mut fast_frames = 0;
    for k in 0..frames {
        let start = Pose::new(
            on_circle_pose().x + 0.01 * k as f64,
            on_circle_pose().y,
            on_circle_pose().theta + 0.2 * k as f64,
        );
        let motion = driving(start);
        let t = 1.0 + k as f64 / 60.0;
        let reference = full.render_frame(&motion, t, k).unwrap();
        let got = fast.render_working(&motion, t, k).unwrap();
        let raw = reference.raw.as_ref().expect("sensor model");
        let made = match (&got.working, &got.full) {
            (Some(w), FullFrame::Deferred(d)) => {
                fast_frames += 1;
                for i in 0..3 {
                    let want = WorkingImage::from_bayer(632, 416, &raw[i]).unwrap();
                    let n = want
                        .pixels()
                        .iter()
                        .zip(&w[i])
                        .filter(|(a, b)| a != b)
                        .count();
                    assert_eq!(n, 0, "frame {k} camera {i}: {n} working pixels differ");
                    assert_eq!(want.pixels(), &w[i][..]);
                }
                d.frame()
            }
            (None, FullFrame::Ready(f)) => f.clone(),
            (w, f) => panic!("frame {k}: working {} with {f:?}", w.is_some()),
        };
        assert!(made == reference, "frame {k}: the full frames differ");
    }
    fast_frames
}

#[test]
fn working_images_match_the_full_frame_with_blur_shutter_and_noise() {
    let sc = scenario("", &[]);
    let p = sc.sensors.camera.effective();
    assert!(p.motion_blur && p.rolling_shutter_ms > 0.0 && p.noise[0] > 0.0);
    assert_eq!(compare(&sc, 4), 4);
    // The same through the pass-1 pinhole raster.
    let sc = scenario("", &["render.camera_sampling=pinhole"]);
    assert!(!open(&sc).samples_floor());
    assert_eq!(compare(&sc, 4), 4);
}

#[test]
fn working_images_match_with_overlays_lamp_and_long_exposure() {
    let faults = "[[faults]]\nkind = \"lens_occlusion\"\nsensor = 2\ncoverage = 0.3\n\
                  [[faults]]\nkind = \"glare\"\nsensor = 3\nradius = 0.15\n\
                  [[faults]]\nkind = \"lens_occlusion\"\nsensor = 1\ncoverage = 0.2\nshape = \"band\"\n";
    let sc = scenario(
        faults,
        &[
            "sensors.camera.lamp=true",
            "sensors.camera.exposure_ms=16",
            "sensors.camera.rolling_shutter_ms=30",
        ],
    );
    assert_eq!(compare(&sc, 3), 3);
}

#[test]
fn working_images_match_with_faulted_noise_gain_and_light() {
    // Gain and noise act sample by sample: the fast path, its samples equal to the raw
    // frame's after the effects, and the deferred full frame with them.
    let faults =
        "[[faults]]\nkind = \"camera_noise\"\nsensor = \"all\"\nsigma = 12.0\ngain = 1.3\n\
                  [[faults]]\nkind = \"camera_noise\"\nsensor = 2\nsigma = 5.0\n\
                  [[faults]]\nkind = \"light_level\"\nlevel = 0.4\n";
    assert_eq!(compare(&scenario(faults, &[]), 3), 3);
    // A faulted motion blur averages rows the working image does not hold: the full path.
    let blur = "[[faults]]\nkind = \"camera_noise\"\nsensor = 1\nsigma = 2.0\nblur = 6.0\n";
    assert_eq!(compare(&scenario(blur, &[]), 2), 0);
}

#[test]
fn auto_exposure_takes_the_full_frame_and_stays_identical() {
    // Auto exposure needs the mean of every sample: the full path, frame after frame, with
    // the same exposures as `render_frame`.
    let sc = scenario("", &["sensors.camera.auto_exposure=true"]);
    assert_eq!(compare(&sc, 4), 0);
}
