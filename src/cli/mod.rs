//! Command-line interface: clap derive, one struct a subcommand.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod bench;
mod check;
mod compare;
mod extract;
mod render;
mod run;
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
    /// Run the Pixy2-like line extractor on images (rendered, or photos from a Pixy2).
    Extract(extract::ExtractArgs),
    /// Run a scenario with every sensing model and plant and compare the errors.
    Compare(compare::CompareArgs),
}

/// Parses the arguments and runs the command; errors are printed as one line.
pub fn main() -> ExitCode {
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
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The graphics adapter of a command: `--adapter` if given, else `PIXYTRACK_ADAPTER` (read
/// here, once per command), else auto. Passed on as a value; nothing else reads the variable.
pub fn adapter(flag: Option<&str>) -> anyhow::Result<pixytrack::render::AdapterPreference> {
    Ok(pixytrack::render::AdapterPreference::resolve(flag)?)
}

/// Loads the scenario named on the command line (a file or a built-in name; none = the
/// built-in `paper-fig5`) with `--set` overrides.
pub fn load_scenario(
    arg: Option<&str>,
    sets: &[String],
) -> anyhow::Result<pixytrack::config::Scenario> {
    let sc = match arg {
        None => pixytrack::config::Scenario::builtin("paper-fig5", sets),
        Some(a) => pixytrack::config::Scenario::load_or_builtin(a, sets),
    }
    // Then what the stages it selects need (the plant, the renderer for camera sensing).
    .and_then(|sc| pixytrack::check::scenario(&sc, &scenario_label(arg)).map(|()| sc));
    // The library's message already names the file, the key and what is allowed.
    sc.map_err(|e| anyhow::anyhow!("{e}"))
}

/// How messages name the scenario given on the command line (none: the built-in paper-fig5).
pub fn scenario_label(arg: Option<&str>) -> String {
    arg.map_or_else(
        || "built-in paper-fig5".to_string(),
        pixytrack::config::source_label,
    )
}
