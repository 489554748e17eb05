//! `pixytrack run [SCENARIO]`: one run into an output folder.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pixytrack::run::{run, RunOptions};

/// Arguments of `run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario file (TOML) or built-in name; default: the built-in paper-fig5.
    pub scenario: Option<String>,
    /// Output folder; default: out/<scenario name>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a key: --set key.path=value (repeatable), e.g. --set controller.gains=[0.05,0.2,1].
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Do not draw plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Do not write a video.
    #[arg(long)]
    pub no_video: bool,
    /// Video format: mp4 (H.264) or gif.
    #[arg(long, default_value = "mp4")]
    pub video_format: String,
    /// Graphics adapter: auto, hardware, lavapipe or gl (default: $PIXYTRACK_ADAPTER, else auto).
    #[arg(long)]
    pub adapter: Option<String>,
    /// Also write run.mcap (for Foxglove and Rerun); the same as `[output] mcap = true`.
    #[arg(long)]
    pub mcap: bool,
    /// Exit with status 4 unless the robot's outcome is `ok` (for CI jobs that gate on the
    /// robot); a failed controller still exits 3, a signal 130 or 143.
    #[arg(long)]
    pub require_ok: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Exit status of a run whose controller program failed (`controller_failed`): the user's
/// program, not the robot.
pub const EXIT_CONTROLLER_FAILED: u8 = 3;

/// Exit status of a run with `--require-ok` whose outcome is not `ok`.
pub const EXIT_NOT_OK: u8 = 4;

impl Default for RunArgs {
    /// What `pixytrack` with no subcommand runs: the built-in paper-fig5 with every output.
    fn default() -> Self {
        Self {
            scenario: None,
            out: None,
            set: Vec::new(),
            no_plots: false,
            no_video: false,
            video_format: "mp4".to_string(),
            adapter: None,
            mcap: false,
            require_ok: false,
            quiet: false,
        }
    }
}

/// A progress bar that appears only on a terminal and only once a run has taken a second.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
    enabled: bool,
}

impl Progress {
    /// A bar over `total` simulated seconds.
    pub fn new(total: f64, enabled: bool) -> Self {
        let bar = ProgressBar::with_draw_target(
            Some((total * 1000.0).round() as u64),
            ProgressDrawTarget::hidden(),
        );
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {msg} (eta {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self {
            bar,
            start: Instant::now(),
            shown: false,
            enabled: enabled && std::io::stderr().is_terminal(),
        }
    }

    /// Moves the bar to simulated time `t` (s).
    pub fn set(&mut self, t: f64) {
        if self.enabled && !self.shown && self.start.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        if self.shown {
            self.bar.set_position((t * 1000.0).round() as u64);
            self.bar.set_message(format!("t = {t:.2} s"));
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// Runs the scenario and reports where the outputs are.
pub fn execute(a: &RunArgs) -> anyhow::Result<ExitCode> {
    // Ctrl-C (SIGINT) and SIGTERM end the run cleanly, also while it is set up: summary,
    // plots and the video so far are written; a second signal ends the process at once.
    let signals = super::StopSignals::install()?;
    let adapter = super::adapter(a.adapter.as_deref())?;
    let mut sc = super::load_scenario(a.scenario.as_deref(), &a.set)?;
    sc.output.mcap |= a.mcap;
    let video = if a.no_video {
        None
    } else {
        Some(
            a.video_format
                .parse::<pixytrack::output::video::VideoFormat>()?,
        )
    };
    if let Some(format) = video {
        let label = super::scenario_label(a.scenario.as_deref());
        pixytrack::check::video(&sc, &label, format)?;
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(sc.display_name()));
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        plots: !a.no_plots,
        video,
        stop: Some(signals.stop.clone()),
        adapter,
        keep_rows: false,
    };
    let mut progress = Progress::new(sc.duration, !a.quiet);
    let report = run(&sc, &opts, |row| progress.set(row.t))
        .with_context(|| format!("running {}", sc.display_name()))?;
    progress.finish();
    let s = &report.summary;
    if !a.quiet {
        for w in &s.warnings {
            eprintln!("warning: {w}");
        }
        let settle = s
            .settle_time
            .map_or("never".to_string(), |t| format!("{t:.2} s"));
        println!(
            "{}: outcome {}, settle {}, final radius error {:.4} m, rms e = ({:.4}, {:.4}, {:.4}), \
             {:.2}x real time",
            s.scenario,
            s.outcome,
            settle,
            s.final_radius_error,
            s.rms_e1,
            s.rms_e2,
            s.rms_e3,
            s.real_time_factor
        );
        if let Some(ad) = &s.adapter {
            println!(
                "adapter: {} ({}, {})",
                ad["name"].as_str().unwrap_or("?"),
                ad["backend"].as_str().unwrap_or("?"),
                ad["driver"].as_str().unwrap_or("?")
            );
        }
        println!("outputs in {}", out.display());
    }
    Ok(exit_status(&s.outcome, a.require_ok, &signals))
}

/// The exit status of a run that ended with `outcome`: 0 for every outcome the robot made
/// (`ok`, `lost`, `stalled`, `stuck`, `left_floor`, `diverged`), 3 for `controller_failed`,
/// 130 or 143 for `interrupted` (the conventional status of a process stopped by SIGINT or
/// SIGTERM); with `require_ok`, 4 for a robot outcome but `ok`.
fn exit_status(outcome: &str, require_ok: bool, signals: &super::StopSignals) -> ExitCode {
    match outcome {
        "ok" => ExitCode::SUCCESS,
        "interrupted" => signals.exit_code(),
        "controller_failed" => ExitCode::from(EXIT_CONTROLLER_FAILED),
        _ if require_ok => ExitCode::from(EXIT_NOT_OK),
        _ => ExitCode::SUCCESS,
    }
}
