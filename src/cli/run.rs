//! `pixytrack run [SCENARIO]`: one run into an output folder.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pixytrack::output::live::{self, LiveServer};
use pixytrack::run::{run_live, RunOptions};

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
    /// Serve the run live over the Foxglove WebSocket protocol (in the Foxglove app: Open
    /// connection, Foxglove WebSocket, ws://ADDR) with the topics of run.mcap; ADDR is
    /// HOST:PORT or a port, default 127.0.0.1:8765 (port 0: a free port, printed). Give ADDR
    /// with `=` (--live=0.0.0.0:8765). The stream is unauthenticated: an address other than
    /// loopback prints a warning. Without a client the run goes at full speed.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        require_equals = true,
        default_missing_value = live::DEFAULT_ADDR,
        value_parser = live::parse_addr
    )]
    pub live: Option<std::net::SocketAddr>,
    /// Pace the run to the wall clock (one simulated second per second), e.g. to watch it
    /// with --live; a run slower than real time is not slowed further.
    #[arg(long)]
    pub realtime: bool,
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
            live: None,
            realtime: false,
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

/// Holds a run to the wall clock: simulated time `t` is reached no earlier than `t - t0`
/// seconds after the first row (at `t0`); waits in steps of at most 50 ms and ends early on a
/// stop (Ctrl-C).
pub struct Pacer {
    start: Option<(Instant, f64)>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Pacer {
    /// A pacer that gives up waiting once `stop` is set.
    pub fn new(stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> Self {
        Self { start: None, stop }
    }

    /// Waits until the wall clock reaches simulated time `t` (s).
    pub fn wait_until(&mut self, t: f64) {
        let (wall0, t0) = *self.start.get_or_insert((Instant::now(), t));
        let ahead = t - t0;
        if !ahead.is_finite() || ahead <= 0.0 {
            return;
        }
        let due = wall0 + Duration::from_secs_f64(ahead);
        loop {
            let now = Instant::now();
            if now >= due || self.stop.load(std::sync::atomic::Ordering::Relaxed) {
                return;
            }
            std::thread::sleep((due - now).min(Duration::from_millis(50)));
        }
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
        stage_times: false,
    };
    // The server starts before the run is set up, so a taken address fails at once and a
    // viewer can connect while the cameras are made.
    let server = match a.live {
        Some(addr) => {
            let s = LiveServer::start(addr).context("starting the live view (--live)")?;
            if let Some(w) = live::unauthenticated_warning(s.addr()) {
                eprintln!("warning: {w}");
            }
            if !a.quiet {
                eprintln!(
                    "live view: {} (Foxglove: Open connection, Foxglove WebSocket)",
                    s.url()
                );
            }
            Some(s)
        }
        None => None,
    };
    let mut progress = Progress::new(sc.duration, !a.quiet);
    let mut pacer = a.realtime.then(|| Pacer::new(signals.stop.clone()));
    let result = run_live(&sc, &opts, server.as_ref(), |row| {
        progress.set(row.t);
        if let Some(p) = pacer.as_mut() {
            p.wait_until(row.t);
        }
    });
    if let Some(s) = server {
        s.shutdown();
    }
    let report = result.with_context(|| format!("running {}", sc.display_name()))?;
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

#[cfg(test)]
mod tests {
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cmd {
        #[command(flatten)]
        run: super::RunArgs,
    }

    fn parse(args: &[&str]) -> Result<super::RunArgs, clap::Error> {
        Cmd::try_parse_from(std::iter::once("run").chain(args.iter().copied())).map(|c| c.run)
    }

    /// `--live` alone is the default address and leaves the next word to the scenario; an
    /// address comes with `=`; a bad one names what is allowed.
    #[test]
    fn live_takes_an_address_only_after_equals() {
        let a = parse(&["--live", "paper-fig5"]).unwrap();
        assert_eq!(a.live.unwrap().to_string(), "127.0.0.1:8765");
        assert_eq!(a.scenario.as_deref(), Some("paper-fig5"));
        assert!(!a.realtime);
        let a = parse(&["--live=0.0.0.0:9000", "--realtime"]).unwrap();
        assert_eq!(a.live.unwrap().to_string(), "0.0.0.0:9000");
        assert!(a.realtime);
        assert_eq!(parse(&["--live=0"]).unwrap().live.unwrap().port(), 0);
        assert!(parse(&[]).unwrap().live.is_none());
        let e = parse(&["--live=example.org"]).unwrap_err().to_string();
        assert!(e.contains("--live") && e.contains("HOST:PORT"), "{e}");
    }

    /// The pacer holds simulated time to the wall clock from the first row on, and a stop
    /// ends its wait at once.
    #[test]
    fn pacer_waits_for_the_wall_clock_and_not_past_a_stop() {
        use std::sync::atomic::{AtomicBool, Ordering};
        use std::sync::Arc;
        use std::time::{Duration, Instant};
        let stop = Arc::new(AtomicBool::new(false));
        let mut p = super::Pacer::new(stop.clone());
        let t0 = Instant::now();
        p.wait_until(5.0);
        assert!(
            t0.elapsed() < Duration::from_millis(50),
            "the first row sets the clock"
        );
        p.wait_until(5.2);
        assert!(t0.elapsed() >= Duration::from_millis(200));
        stop.store(true, Ordering::Relaxed);
        let t1 = Instant::now();
        p.wait_until(100.0);
        assert!(t1.elapsed() < Duration::from_millis(100));
    }
}
