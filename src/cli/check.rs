//! `pixytrack check SCENARIO`: validate only, as a default `run` (MP4 video) would.

use std::process::ExitCode;

use clap::Args;

/// Arguments of `check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Scenario file (TOML) or built-in name.
    pub scenario: String,
    /// Override a key: --set key.path=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Loads and validates; prints what would run.
pub fn execute(a: &CheckArgs) -> anyhow::Result<ExitCode> {
    let sc = super::load_scenario(Some(&a.scenario), &a.set)?;
    // `run` writes an MP4 video by default: check that it can.
    let label = super::scenario_label(Some(&a.scenario));
    pixytrack::check::video(&sc, &label, pixytrack::output::video::VideoFormat::Mp4)?;
    println!(
        "{}: ok ({} s, plant {}, sensors {}, gains {:?}, {} fault(s))",
        sc.display_name(),
        sc.duration,
        sc.plant.model.as_str(),
        sc.sensors.model.as_str(),
        sc.controller.gains,
        sc.faults.len()
    );
    Ok(ExitCode::SUCCESS)
}
