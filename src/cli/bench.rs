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
    if a.video {
        let _ = std::fs::remove_dir_all(&tmp);
    }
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
    println!("{:<20} {:>10}   {:>10}", "stage", "total s", "us / tick");
    let row = |name: &str, x: f64| println!("{name:<20} {x:>10.4}   {:>10.2}", per_tick(x));
    row("physics", r.times.physics);
    row("sensing", r.times.sensing);
    for (name, x) in &r.sensing_stages {
        row(&format!("  {name}"), *x);
    }
    row("control (SMC)", r.times.control);
    if a.video {
        row("video", r.video_time);
        println!("video frames: {}", r.video_frames);
    }
    let other = wall - r.times.physics - r.times.sensing - r.times.control - r.video_time;
    row("other (log, setup)", other);
    if let Some(kb) = peak_rss_kib() {
        println!("peak memory (resident): {:.1} MiB", kb as f64 / 1024.0);
    }
    Ok(ExitCode::SUCCESS)
}

/// The process's peak resident set size (`VmHWM`), KiB, where the system reports it.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
