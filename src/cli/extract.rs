//! `pixytrack extract IMAGE... [--json]`: the Pixy2-like extractor alone, on any images.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use pixytrack::vision::{extract_sequence, format_features_text};

/// Arguments of `extract`.
#[derive(Debug, Args)]
pub struct ExtractArgs {
    /// Images (PNG, JPEG), treated as successive frames at the camera rate.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Set a line-tracking parameter: --set sensors.pixy.KEY=VALUE (also sensors.rate).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// One JSON object per image: {"main", "vectors", "intersections", ...}.
    #[arg(long)]
    pub json: bool,
}

/// Prints each image's features.
pub fn execute(a: &ExtractArgs) -> anyhow::Result<ExitCode> {
    for s in &a.set {
        let key = s.split('=').next().unwrap_or("");
        if !(key.starts_with("sensors.pixy.") || key == "sensors.rate") {
            anyhow::bail!(
                "--set {s}: extract takes only sensors.pixy.KEY=VALUE and sensors.rate=HZ"
            );
        }
    }
    let sc = pixytrack::config::Scenario::parse("", "--set", &a.set)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let feats = extract_sequence(&a.images, &sc.sensors.pixy, sc.sensors.rate)?;
    for (path, f) in a.images.iter().zip(&feats) {
        if a.json {
            println!("{}", serde_json::to_string(f)?);
        } else {
            println!("== {}", path.display());
            let text = format_features_text(f);
            print!("{text}");
            if !text.ends_with('\n') {
                println!();
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
