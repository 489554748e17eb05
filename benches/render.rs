//! Renderer speed: the three Pixy2 views (render + one readback) and one overview frame.
//! The adapter comes from PIXYTRACK_ADAPTER (auto, hardware, lavapipe, gl) and is printed.

// criterion_group! defines an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use pixytrack::render::{
    pixy_rig, AdapterPreference, FloorSpec, OverviewCamera, Renderer, RobotDraw,
};

/// A pose on the paper circle at polar angle `phi` (rad), heading counter-clockwise.
fn pose(phi: f64) -> [f64; 3] {
    [
        2.0 + phi.cos(),
        2.0 + phi.sin(),
        phi + std::f64::consts::FRAC_PI_2,
    ]
}

fn bench(c: &mut Criterion) {
    let made =
        AdapterPreference::from_env().and_then(|pref| Renderer::new(pref, &FloorSpec::paper()));
    let mut r = match made {
        Ok(r) => r,
        Err(e) => {
            eprintln!("render bench skipped: {e}");
            return;
        }
    };
    let adapter = r.adapter_info().to_string();
    eprintln!("render bench adapter: {adapter}");

    // A new pose every frame, as in a run (1/60 s at 1 rad/s).
    let mut k = 0u64;
    let mut next = || {
        k += 1;
        pose(k as f64 / 60.0)
    };
    // Warm up pipelines and targets outside the measurement.
    let p = next();
    let cams = pixy_rig(p, 0.25, 1.0, 0.45);
    r.render_pixy(&cams).unwrap();
    let ov = OverviewCamera::default();
    r.render_overview(&ov, &RobotDraw::with_cameras(p, &cams))
        .unwrap();

    let mut g = c.benchmark_group("render");
    g.bench_function("pixy2_x3_316x208_render_readback", |b| {
        b.iter(|| {
            let cams = pixy_rig(next(), 0.25, 1.0, 0.45);
            r.render_pixy(&cams).unwrap()
        })
    });
    g.bench_function("overview_640x480_render_readback", |b| {
        b.iter(|| {
            let p = next();
            let cams = pixy_rig(p, 0.25, 1.0, 0.45);
            r.render_overview(&ov, &RobotDraw::with_cameras(p, &cams))
                .unwrap()
        })
    });
    g.finish();
    eprintln!("render bench adapter: {adapter}");
}

criterion_group!(benches, bench);
criterion_main!(benches);
