//! The closed loop, in memory: simulated seconds per wall second.
//!
//! `cargo bench --bench pipeline`; the CLI's `pixytrack bench` prints the same with the time
//! per stage.

// criterion_group! defines an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions};

fn kinematic_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("closed_loop_20s");
    // One element = one simulated second.
    g.throughput(Throughput::Elements(20));
    for sensors in ["truth", "geometric"] {
        let sc = Scenario::builtin(
            "paper-fig5",
            &[
                format!("sensors.model={sensors}"),
                "plant.model=kinematic".into(),
            ],
        )
        .expect("built-in scenario");
        let opts = RunOptions::in_memory();
        g.bench_function(format!("kinematic_{sensors}"), |b| {
            b.iter(|| run(&sc, &opts, |_| {}).expect("run"))
        });
    }
    g.finish();
}

criterion_group!(benches, kinematic_loop);
criterion_main!(benches);
