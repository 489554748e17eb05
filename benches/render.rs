//! Renderer speed through the scene a run uses: the three Pixy2 views of paper-fig5 (render +
//! one readback + the pixel-fault pass) and one overview frame. The adapter comes from
//! PIXYTRACK_ADAPTER (auto, hardware, lavapipe, gl) and is printed.

// criterion_group! defines an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use pixytrack::config::Scenario;
use pixytrack::geometry::{Circle, Pose};
use pixytrack::render::AdapterPreference;
use pixytrack::scene::Scene;

/// A pose on the track at polar angle `phi` (rad), heading counter-clockwise.
fn pose(c: &Circle, phi: f64) -> Pose {
    Pose::new(
        c.center[0] + c.radius * phi.cos(),
        c.center[1] + c.radius * phi.sin(),
        phi + std::f64::consts::FRAC_PI_2,
    )
}

/// The scene of `sc` on the adapter the environment names, or `None` (with the reason
/// printed) where there is none: the `what` benches are then skipped.
fn open_scene(sc: &Scenario, what: &str) -> Option<Scene> {
    match AdapterPreference::from_env().and_then(|pref| Scene::new(sc, pref)) {
        Ok(s) => Some(s),
        Err(e) => {
            eprintln!("{what} bench skipped: {e}");
            None
        }
    }
}

fn bench(c: &mut Criterion) {
    let sc = Scenario::builtin("paper-fig5", &[]).expect("built-in scenario");
    let Some(mut scene) = open_scene(&sc, "render") else {
        return;
    };
    let adapter = scene.adapter().to_string();
    eprintln!("render bench adapter: {adapter}");
    let circle = Circle::from_track(&sc.track);

    // A new pose every frame, as in a run (1/60 s at 1 rad/s).
    let mut k = 0u64;
    let mut next = || {
        k += 1;
        (pose(&circle, k as f64 / 60.0), k)
    };
    // Warm up pipelines and targets outside the measurement.
    let (p, f) = next();
    scene.render_views(&p, 0.0, f).unwrap();
    scene.render_overview(&p, 0.0).unwrap();

    let mut g = c.benchmark_group("render");
    g.bench_function("pixy2_x3_316x208_render_readback", |b| {
        b.iter(|| {
            let (p, f) = next();
            scene.render_views(&p, 0.0, f).unwrap()
        })
    });
    g.bench_function("overview_640x480_render_readback", |b| {
        b.iter(|| {
            let (p, _) = next();
            scene.render_overview(&p, 0.0).unwrap()
        })
    });
    g.finish();
    ideal(c);
    pixy2(c);
    eprintln!("render bench adapter: {adapter}");
}

/// The ideal pinhole's three views (`sensors.camera.model = "ideal"`): drawn by the GPU
/// raster (`render.camera_sampling = "pinhole"`), and as `auto` draws them on this adapter
/// (from the tiled floor on the CPU where the adapter is a CPU one, else the raster).
fn ideal(c: &mut Criterion) {
    let mut g = c.benchmark_group("render");
    for sampling in ["pinhole", "auto"] {
        let sets = [
            "sensors.camera.model=ideal".to_string(),
            format!("render.camera_sampling={sampling}"),
        ];
        let sc = Scenario::builtin("paper-fig5", &sets).expect("built-in scenario");
        let Some(mut scene) = open_scene(&sc, "ideal render") else {
            return;
        };
        let circle = Circle::from_track(&sc.track);
        let mut k = 0u64;
        let from = if scene.samples_floor() {
            "floor"
        } else {
            "raster"
        };
        // The first frame makes the floor's coarser level (or uploads the texture).
        scene.render_views(&pose(&circle, 0.0), 0.0, 0).unwrap();
        g.bench_function(format!("ideal_x3_{sampling}_{from}"), |b| {
            b.iter(|| {
                k += 1;
                scene
                    .render_views(&pose(&circle, k as f64 / 60.0), 0.0, k)
                    .unwrap()
            })
        });
    }
    g.finish();
}

/// The Pixy2 camera model (the default): one frame of the three cameras of a robot driving
/// the circle at 0.5 m/s (motion blur, rolling shutter, noise), as the line programs take it
/// (only the samples the grabbers read) and in full (raw frames and video views).
fn pixy2(c: &mut Criterion) {
    let sc = Scenario::builtin("paper-fig5", &["sensors.camera.model=pixy2".into()])
        .expect("built-in scenario");
    let Some(mut scene) = open_scene(&sc, "pixy2 render") else {
        return;
    };
    let circle = Circle::from_track(&sc.track);
    let omega = 0.5 / circle.radius;
    let mut k = 0u64;
    let mut g = c.benchmark_group("render");
    for full in [false, true] {
        let name = if full {
            "pixy2_x3_full_frame"
        } else {
            "pixy2_x3_working_image"
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                let t = k as f64 / 60.0;
                let at = |s: f64| pixytrack::scene::flat_chassis(&pose(&circle, omega * s));
                if full {
                    scene.render_frame(&at, t, k).map(|_| ()).unwrap()
                } else {
                    scene.render_working(&at, t, k).map(|_| ()).unwrap()
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
