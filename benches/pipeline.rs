//! The closed loop, in memory: simulated seconds per wall second.
//!
//! `cargo bench --bench pipeline`; the CLI's `pixytrack bench` prints the same with the time
//! per stage and the peak memory.
//!
//! `one_hour` runs an hour of simulated time with the kinematic plant and ideal sensing: a run
//! holds nothing that grows with its duration (rows stream to the log, the plots take a
//! thinned trace). The full pipeline's hour (rapier plant, rendered cameras) takes minutes
//! to hours of wall time on a software renderer, too long for this harness; its peak memory
//! is measured with
//! `/usr/bin/time -v pixytrack run --set duration=3600 --no-video --out DIR`.

// criterion_group! defines an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions};

fn kinematic(sensors: &str, duration: f64) -> Scenario {
    Scenario::builtin(
        "paper-fig5",
        &[
            format!("sensors.model={sensors}"),
            "plant.model=kinematic".into(),
            format!("duration={duration}"),
        ],
    )
    .expect("built-in scenario")
}

fn kinematic_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("closed_loop_20s");
    // One element = one simulated second.
    g.throughput(Throughput::Elements(20));
    for sensors in ["truth", "geometric"] {
        let sc = kinematic(sensors, 20.0);
        let opts = RunOptions::in_memory();
        g.bench_function(format!("kinematic_{sensors}"), |b| {
            b.iter(|| run(&sc, &opts, |_| {}).expect("run"))
        });
    }
    g.finish();
}

/// The two stages of a kinematic tick that dominated it: the ideal sensors' arc (three a
/// tick) and the SMC of eqs (14)-(18), at paper-fig5's scale.
fn kinematic_stages(c: &mut Criterion) {
    use pixytrack::config::Switching;
    use pixytrack::control::{smc, SmcParams};
    use pixytrack::sensing::geometric::visible_segment;
    let mut g = c.benchmark_group("kinematic_stages");
    // A 1 m circle crossing a 12 x 8 cm footprint from bottom to top.
    let (c0, r, fp) = ([-0.94, 0.03], 1.0, [0.12, 0.08]);
    g.bench_function("visible_segment", |b| {
        b.iter(|| visible_segment(std::hint::black_box(c0), r, fp, 0.005))
    });
    let p = SmcParams {
        k: [0.01, 0.5, 1.0],
        w_ref: 1.0,
        radius: 1.0,
        switching: Switching::Sat,
    };
    g.bench_function("smc", |b| {
        b.iter(|| smc(std::hint::black_box([0.05, -0.02, 0.1]), &p))
    });
    g.finish();
}

fn one_hour(c: &mut Criterion) {
    let mut g = c.benchmark_group("one_hour");
    // About 2 s a run here: ten of them.
    g.sample_size(10);
    g.measurement_time(std::time::Duration::from_secs(30));
    g.throughput(Throughput::Elements(3600));
    let sc = kinematic("truth", 3600.0);
    // With every output but the video, into a temporary folder: the log streams to disk.
    let dir = tempfile::tempdir().expect("temporary folder");
    let opts = RunOptions {
        out_dir: Some(dir.path().join("out")),
        plots: true,
        ..RunOptions::in_memory()
    };
    g.bench_function("kinematic_truth_3600s", |b| {
        b.iter(|| {
            let r = run(&sc, &opts, |_| {}).expect("run");
            assert!(
                r.rows.is_empty()
                    && r.trace.len() <= pixytrack::output::plots::Trace::DEFAULT_CAP + 1
            );
            r
        })
    });
    g.finish();
}

/// The full pipeline (rapier plant, three rendered cameras, extractor, SMC) of paper-fig5 for
/// 2 simulated seconds, with the Pixy2 camera model (the default) and the ideal pinhole.
fn full_pipeline(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_pipeline_2s");
    g.sample_size(10);
    g.measurement_time(std::time::Duration::from_secs(20));
    g.throughput(Throughput::Elements(2));
    for model in ["pixy2", "ideal"] {
        let sc = Scenario::builtin(
            "paper-fig5",
            &[format!("sensors.camera.model={model}"), "duration=2".into()],
        )
        .expect("built-in scenario");
        let opts = RunOptions::in_memory();
        // Without a GPU adapter the rendered run cannot start: skip it.
        if let Err(e) = run(&sc, &opts, |_| {}) {
            eprintln!("full pipeline bench ({model}) skipped: {e}");
            continue;
        }
        g.bench_function(format!("camera_{model}"), |b| {
            b.iter(|| run(&sc, &opts, |_| {}).expect("run"))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    kinematic_loop,
    kinematic_stages,
    one_hour,
    full_pipeline
);
criterion_main!(benches);
