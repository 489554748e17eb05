//! `pixytrack check SCENARIO`: validate only.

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
