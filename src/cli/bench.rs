//! `pixytrack bench [SCENARIO]`: simulated seconds per wall second and time per stage.

use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use pixytrack::run::{run, RunOptions};

/// Arguments of `bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Scenario file (TOML) or built-in name; default: the built-in paper-fig5.
    pub scenario: Option<String>,
    /// Override a key: --set key.path=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Repetitions (the best is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
}

/// Runs the scenario in memory and prints the timings.
pub fn execute(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    let sc = super::load_scenario(a.scenario.as_deref(), &a.set)?;
    let opts = RunOptions {
        out_dir: None,
        plots: false,
        video: None,
    };
    let mut best: Option<(f64, pixytrack::run::RunReport)> = None;
    for _ in 0..a.repeat.max(1) {
        let t0 = Instant::now();
        let r = run(&sc, &opts, |_| {})?;
        let wall = t0.elapsed().as_secs_f64();
        if best.as_ref().is_none_or(|(b, _)| wall < *b) {
            best = Some((wall, r));
        }
    }
    let (wall, r) = best.expect("at least one repetition");
    let sim_s = sc.duration;
    println!(
        "{} (plant {}, sensors {}, dt {} s, control {} Hz)",
        sc.display_name(),
        sc.plant.model.as_str(),
        sc.sensors.model.as_str(),
        sc.plant.dt,
        sc.controller.rate
    );
    if let Some(ad) = &r.summary.adapter {
        println!("adapter: {ad}");
    }
    println!(
        "simulated {sim_s} s in {wall:.4} s wall: {:.0} simulated s per wall s",
        sim_s / wall
    );
    println!(
        "physics steps: {} ({:.0} steps/s)",
        r.summary.steps,
        r.summary.steps as f64 / wall
    );
    let per_tick = |x: f64| 1e6 * x / r.summary.ticks.max(1) as f64;
    println!("stage           total s   us per control tick");
    println!(
        "physics      {:>10.4}   {:>10.2}",
        r.times.physics,
        per_tick(r.times.physics)
    );
    println!(
        "sensing      {:>10.4}   {:>10.2}",
        r.times.sensing,
        per_tick(r.times.sensing)
    );
    println!(
        "control      {:>10.4}   {:>10.2}",
        r.times.control,
        per_tick(r.times.control)
    );
    let other = wall - r.times.physics - r.times.sensing - r.times.control;
    println!("other (log)  {:>10.4}   {:>10.2}", other, per_tick(other));
    Ok(ExitCode::SUCCESS)
}
