//! Command-line interface: clap derive, one struct a subcommand.

use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};

mod bench;
mod check;
mod compare;
mod extract;
mod render;
mod run;
mod schema;
mod sweep;

/// pixytrack: a 3D simulator of a differential-drive robot that tracks a circular line with
/// three Pixy2 cameras and a sliding-mode controller.
#[derive(Debug, Parser)]
#[command(name = "pixytrack", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario and write log.csv, summary.json and plots/ into a folder.
    Run(run::RunArgs),
    /// Validate a scenario file without running it.
    Check(check::CheckArgs),
    /// Measure simulated seconds per wall second and the time per stage.
    Bench(bench::BenchArgs),
    /// Run a grid or Monte Carlo sweep over scenario keys (or merge shards of one).
    Sweep(sweep::SweepArgs),
    /// Write the three Pixy2 views and the overview at a time of a scenario's run.
    Render(render::RenderArgs),
    /// Check (or update) rendered frames against golden images, for CI.
    Frames(render::FramesArgs),
    /// Run the Pixy2 line program on images (rendered, or frames saved from a Pixy2).
    Extract(extract::ExtractArgs),
    /// Run a scenario with every sensing model and plant and compare the errors.
    Compare(compare::CompareArgs),
    /// List every scenario key: its path, default and allowed values.
    Schema(schema::SchemaArgs),
    /// Check that a command line parses (used by the documentation's tests); prints nothing
    /// and exits 0 if it does, else prints clap's message and exits 2.
    #[command(hide = true)]
    ParseArgs(schema::ParseArgs),
}

/// Parses the arguments and runs the command; errors are printed as one line.
pub fn main() -> ExitCode {
    quiet_xdg_runtime_dir();
    let cli = Cli::parse();
    let result = match cli.command {
        None => run::execute(&run::RunArgs::default()),
        Some(Command::Run(a)) => run::execute(&a),
        Some(Command::Check(a)) => check::execute(&a),
        Some(Command::Bench(a)) => bench::execute(&a),
        Some(Command::Sweep(a)) => sweep::execute(&a),
        Some(Command::Render(a)) => render::execute_render(&a),
        Some(Command::Frames(a)) => render::execute_frames(&a),
        Some(Command::Extract(a)) => extract::execute(&a),
        Some(Command::Compare(a)) => compare::execute(&a),
        Some(Command::Schema(a)) => schema::execute(&a),
        Some(Command::ParseArgs(a)) => Ok(schema::parse_args(&a)),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// Mesa's device-select Vulkan layer (`VkLayer_MESA_device_select`, an implicit layer that
/// every Vulkan instance loads) connects to a Wayland display while enumerating devices, and
/// libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice
/// per instance on a headless machine. Neither wgpu nor Vulkan lets a process turn an implicit
/// layer off except through environment variables, so the command points `XDG_RUNTIME_DIR`
/// at a private (0700) folder of this user under the temporary directory. An absolute value
/// already set is left alone (libwayland takes no other).
///
/// This is the process's own environment, set first thing in `main`, before any thread
/// exists (the library never changes its host's environment; its tests get the variable from
/// `.cargo/config.toml`).
fn quiet_xdg_runtime_dir() {
    let set = std::env::var_os("XDG_RUNTIME_DIR");
    if set.is_some_and(|v| std::path::Path::new(&v).is_absolute()) {
        return;
    }
    #[cfg(unix)]
    if let Some(dir) = private_runtime_dir() {
        std::env::set_var("XDG_RUNTIME_DIR", dir);
    }
}

/// `TMP/pixytrack-runtime-UID`, created 0700 if missing; used only if it is a real folder
/// owned by this user with mode 0700. One folder per user, reused by every process.
#[cfg(unix)]
fn private_runtime_dir() -> Option<std::path::PathBuf> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    // The owner of /proc/self is this process's user (Linux); elsewhere give up quietly.
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = std::env::temp_dir().join(format!("pixytrack-runtime-{uid}"));
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(_) => return None,
    }
    let meta = std::fs::symlink_metadata(&dir).ok()?;
    (meta.is_dir() && meta.uid() == uid && meta.mode() & 0o777 == 0o700).then_some(dir)
}

/// The graphics adapter of a command: `--adapter` if given, else `PIXYTRACK_ADAPTER` (read
/// here, once per command), else auto. Passed on as a value; nothing else reads the variable.
pub fn adapter(flag: Option<&str>) -> anyhow::Result<pixytrack::render::AdapterPreference> {
    Ok(pixytrack::render::AdapterPreference::resolve(flag)?)
}

/// An error and its causes as one line: `context: error: cause`. A cause whose text the
/// message already holds (many errors print their source) is not repeated, and line breaks
/// inside a message become spaces.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Which signal asked a run to stop (0 = none yet), and the flag the run polls.
pub struct StopSignals {
    /// Set by SIGINT (Ctrl-C) or SIGTERM.
    pub stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// The number of the signal that arrived last.
    pub signal: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl StopSignals {
    /// Makes SIGINT and SIGTERM end a run cleanly (its outputs are written); a second one
    /// ends the process at once.
    pub fn install() -> anyhow::Result<Self> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        use signal_hook::flag;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let signal = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag as the previous signal left it.
            flag::register_conditional_default(sig, stop.clone())
                .and_then(|_| flag::register(sig, stop.clone()))
                .and_then(|_| flag::register_usize(sig, signal.clone(), sig as usize))
                .context("installing the signal handlers")?;
        }
        Ok(Self { stop, signal })
    }

    /// The exit status for a run stopped by a signal: 128 + its number (130 for SIGINT,
    /// 143 for SIGTERM), as a shell reports a process the signal killed.
    pub fn exit_code(&self) -> ExitCode {
        match self.signal.load(std::sync::atomic::Ordering::SeqCst) {
            0 => ExitCode::from(130),
            s => ExitCode::from((128 + s).min(255) as u8),
        }
    }
}

/// Loads the scenario named on the command line (a file or a built-in name; none = the
/// built-in `paper-fig5`) with `--set` overrides.
pub fn load_scenario(
    arg: Option<&str>,
    sets: &[String],
) -> anyhow::Result<pixytrack::config::Scenario> {
    let sc = match arg {
        None => pixytrack::config::Scenario::builtin("paper-fig5", sets)?,
        Some(a) => {
            // A device or a huge file is refused before the loader reads it.
            pixytrack::input::check_scenario_file(std::path::Path::new(a))?;
            pixytrack::config::Scenario::load_or_builtin(a, sets)?
        }
    };
    // Then what the stages it selects need (the plant, the renderer for camera sensing).
    pixytrack::check::scenario(&sc, &scenario_label(arg))?;
    // The library's message already names the file, the key and what is allowed.
    Ok(sc)
}

/// How messages name the scenario given on the command line (none: the built-in paper-fig5).
pub fn scenario_label(arg: Option<&str>) -> String {
    arg.map_or_else(
        || "built-in paper-fig5".to_string(),
        pixytrack::config::source_label,
    )
}
