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
    /// Also write (and time) the video, into a temporary folder.
    #[arg(long)]
    pub video: bool,
    /// Graphics adapter: auto, hardware, lavapipe or gl.
    #[arg(long)]
    pub adapter: Option<String>,
    /// Print the figures as one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// One stage of the table: name, total wall time (s) and wall time per control tick (us).
#[derive(Debug, serde::Serialize)]
struct StageRow {
    stage: String,
    total_s: f64,
    us_per_tick: f64,
}

/// What `bench --json` prints.
#[derive(Debug, serde::Serialize)]
struct BenchReport {
    scenario: String,
    plant: String,
    sensors: String,
    camera: Option<serde_json::Value>,
    adapter: Option<serde_json::Value>,
    simulated_s: f64,
    /// Wall time of the rate's run.
    wall_s: f64,
    /// Wall time of the stage table's run (the same run, or one with the stage clocks: see
    /// [`TIMED_RATE_FROM_US`]).
    stages_wall_s: f64,
    simulated_s_per_wall_s: f64,
    steps: u64,
    ticks: usize,
    stages: Vec<StageRow>,
    peak_rss_mib: Option<f64>,
}

/// `x` with two decimals, and below 0.1 with as many as two significant digits need, so a
/// slow rate never prints as 0: 11402.346 -> "11402.35", 3.456 -> "3.46", 0.0647 -> "0.065".
pub fn two_significant(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x:.2}");
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = (1 - mag).max(2) as usize;
    format!("{x:.decimals$}")
}

/// Runs the scenario in memory and prints the timings.
pub fn execute(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    let adapter = super::adapter(a.adapter.as_deref())?;
    let sc = super::load_scenario(a.scenario.as_deref(), &a.set)?;
    let tmp = std::env::temp_dir().join(format!("pixytrack-bench-{}", std::process::id()));
    let opts = RunOptions {
        out_dir: a.video.then(|| tmp.clone()),
        plots: false,
        video: a
            .video
            .then_some(pixytrack::output::video::VideoFormat::Mp4),
        stop: None,
        adapter,
        keep_rows: false,
        stage_times: false,
    };
    // The best of `repeat` runs with the stage clocks: the stage table.
    let timed = RunOptions {
        stage_times: true,
        ..opts.clone()
    };
    let (stage_wall, r) = best_of(&sc, &timed, a.repeat)?;
    // The rate: of the same runs where a tick is slow enough that the clocks are lost in it,
    // else of as many runs without them (a run of the command line or a sweep reads no clock).
    let tick_us = 1e6 * stage_wall / r.summary.ticks.max(1) as f64;
    let untimed = tick_us < TIMED_RATE_FROM_US;
    let wall = if untimed {
        best_of(&sc, &opts, a.repeat)?.0
    } else {
        stage_wall
    };
    if a.video {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    let sim_s = sc.duration;
    let per_tick = |x: f64| 1e6 * x / r.summary.ticks.max(1) as f64;
    let mut stages = vec![("physics".to_string(), r.times.physics)];
    stages.push(("sensing".to_string(), r.times.sensing));
    for (name, x) in &r.sensing_stages {
        stages.push((format!("  {name}"), *x));
    }
    stages.push(("control (SMC)".to_string(), r.times.control));
    if a.video {
        stages.push(("video".to_string(), r.video_time));
    }
    let other = stage_wall - r.times.physics - r.times.sensing - r.times.control - r.video_time;
    stages.push(("other (log, setup)".to_string(), other));
    let peak = peak_rss_kib().map(|kb| kb as f64 / 1024.0);
    if a.json {
        let report = BenchReport {
            scenario: sc.display_name().to_string(),
            plant: sc.plant.model.as_str().to_string(),
            sensors: sc.sensors.model.as_str().to_string(),
            camera: r.summary.camera.clone(),
            adapter: r.summary.adapter.clone(),
            simulated_s: sim_s,
            wall_s: wall,
            stages_wall_s: stage_wall,
            simulated_s_per_wall_s: sim_s / wall,
            steps: r.summary.steps,
            ticks: r.summary.ticks,
            stages: stages
                .iter()
                .map(|(name, x)| StageRow {
                    stage: name.trim().to_string(),
                    total_s: *x,
                    us_per_tick: per_tick(*x),
                })
                .collect(),
            peak_rss_mib: peak,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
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
        "simulated {sim_s} s in {wall:.4} s wall: {} simulated s per wall s",
        two_significant(sim_s / wall)
    );
    println!(
        "physics steps: {} ({:.0} steps/s)",
        r.summary.steps,
        r.summary.steps as f64 / wall
    );
    if untimed {
        println!(
            "(the rate of runs without the stage clocks; the stages below are of runs with \
             them, {stage_wall:.4} s wall)"
        );
    }
    println!("{:<20} {:>10}   {:>10}", "stage", "total s", "us / tick");
    for (name, x) in &stages {
        println!("{name:<20} {x:>10.4}   {:>10.2}", per_tick(*x));
    }
    if a.video {
        println!("video frames: {}", r.video_frames);
    }
    if let Some(mib) = peak {
        println!("peak memory (resident): {mib:.1} MiB");
    }
    Ok(ExitCode::SUCCESS)
}

/// A tick that takes at least this long (wall, us) makes the stage clocks' four reads (about
/// 0.13 us on a 2-core VM) a thousandth of it or less, and the runs that timed the stages give
/// the rate too; a faster tick (the kinematic plant, truth or geometric sensing: 0.9 us) is
/// rated by runs without them.
const TIMED_RATE_FROM_US: f64 = 130.0;

/// The fastest of `repeat` (at least one) runs: its wall time (s) and report.
fn best_of(
    sc: &pixytrack::config::Scenario,
    opts: &RunOptions,
    repeat: u32,
) -> anyhow::Result<(f64, pixytrack::run::RunReport)> {
    let mut best: Option<(f64, pixytrack::run::RunReport)> = None;
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        let r = run(sc, opts, |_| {})?;
        let wall = t0.elapsed().as_secs_f64();
        if best.as_ref().is_none_or(|(b, _)| wall < *b) {
            best = Some((wall, r));
        }
    }
    Ok(best.expect("at least one repetition"))
}

/// The process's peak resident set size (`VmHWM`), KiB, where the system reports it.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::two_significant;

    #[test]
    fn rates_keep_two_significant_digits() {
        assert_eq!(two_significant(11402.346), "11402.35");
        assert_eq!(two_significant(3.456), "3.46");
        assert_eq!(two_significant(0.3), "0.30");
        assert_eq!(two_significant(0.0647), "0.065");
        assert_eq!(two_significant(0.00123), "0.0012");
    }
}
