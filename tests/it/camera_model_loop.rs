//! The closed loop with the Pixy2 camera model (`sensors.camera.model = "pixy2"`, the default)
//! beside the ideal pinhole, on paper-fig5 and paper-inside (rapier plant, as shipped, but
//! shortened to 10 s and 12 s: the Pixy2 model renders about 20 times slower than the ideal
//! camera on a software adapter): outcome, final distance from the circle and settle time. The
//! full 20 s runs are in the book (docs/src/camera-model.md).

use pixytrack::config::Scenario;
use pixytrack::output::summary::Summary;
use pixytrack::run::{run, RunOptions};

fn summary(name: &str, model: &str, duration: f64) -> Summary {
    let sc = Scenario::builtin(
        name,
        &[
            format!("sensors.camera.model={model}"),
            format!("duration={duration}"),
        ],
    )
    .unwrap();
    run(&sc, &RunOptions::in_memory(), |_| {}).unwrap().summary
}

fn report(name: &str, ideal: &Summary, pixy2: &Summary) {
    for (m, s) in [("ideal", ideal), ("pixy2", pixy2)] {
        eprintln!(
            "{name} {m}: {} final {:.4} m settle {:?} s rms e2 {:.4} m max est err {:.4?} real time x{:.2}",
            s.outcome,
            s.final_radius_error,
            s.settle_time,
            s.rms_e2,
            s.max_estimate_error,
            s.real_time_factor
        );
    }
}

/// paper-fig5 (start 20 cm outside), 10 s: both cameras track; the Pixy2 model ends within
/// 1 cm of the ideal camera's distance from the circle (measured over 20 s: at 10 s 3.16 vs
/// 3.30 cm, at 20 s 2.38 vs 2.52 cm).
#[test]
fn paper_fig5_with_the_pixy2_camera_tracks_like_the_ideal_one() {
    let ideal = summary("paper-fig5", "ideal", 10.0);
    let pixy2 = summary("paper-fig5", "pixy2", 10.0);
    report("paper-fig5", &ideal, &pixy2);
    assert_eq!(ideal.outcome, "ok");
    assert_eq!(pixy2.outcome, "ok");
    assert!(
        (pixy2.final_radius_error - ideal.final_radius_error).abs() < 0.01,
        "{} vs {}",
        pixy2.final_radius_error,
        ideal.final_radius_error
    );
    assert!(
        pixy2.max_estimate_error[1] < 0.03,
        "{:?}",
        pixy2.max_estimate_error
    );
}

/// paper-inside (start 80 cm from the centre, k = (0.3, 1, 1)), 12 s: both settle, the Pixy2
/// model within a second of the ideal camera (ideal: 9.45 s over 20 s), and both end within
/// 1 cm of the circle.
#[test]
fn paper_inside_with_the_pixy2_camera_settles_like_the_ideal_one() {
    let ideal = summary("paper-inside", "ideal", 12.0);
    let pixy2 = summary("paper-inside", "pixy2", 12.0);
    report("paper-inside", &ideal, &pixy2);
    assert_eq!(pixy2.outcome, "ok");
    let (a, b) = (ideal.settle_time.unwrap(), pixy2.settle_time.unwrap());
    assert!((a - b).abs() < 1.0, "settle {b} vs {a}");
    assert!(pixy2.final_radius_error < 0.01 && ideal.final_radius_error < 0.01);
}
