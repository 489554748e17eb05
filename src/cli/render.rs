//! `pixytrack render SCENARIO --at T` and `pixytrack frames check|update SCENARIO --golden DIR`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use pixytrack::render::golden::{self, GoldenMode, Tolerance};
use pixytrack::run::render_frames;

/// Arguments of `render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Scenario file (TOML) or built-in name.
    pub scenario: String,
    /// Simulated time of the pose to render, s (0 = the start pose).
    #[arg(long, default_value_t = 0.0)]
    pub at: f64,
    /// Output folder; default: out/<scenario>-frames.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a key: --set key.path=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Graphics adapter: auto, hardware, lavapipe or gl.
    #[arg(long)]
    pub adapter: Option<String>,
}

/// Writes pixy1.png, pixy2.png, pixy3.png and overview.png for the pose at `--at`.
pub fn execute_render(a: &RenderArgs) -> anyhow::Result<ExitCode> {
    let adapter = super::adapter(a.adapter.as_deref())?;
    let sc = super::load_scenario(Some(&a.scenario), &a.set)?;
    if !(a.at.is_finite() && a.at >= 0.0 && a.at <= sc.duration) {
        anyhow::bail!(
            "--at {}: must be within 0..{} s (the scenario's duration)",
            a.at,
            sc.duration
        );
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-frames", sc.display_name())));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let frames = render_frames(&sc, &[a.at], adapter)?;
    for (name, img) in frames {
        let short = name.split_once('-').map_or(name.as_str(), |(_, s)| s);
        let p = out.join(format!("{short}.png"));
        img.save(&p)
            .with_context(|| format!("writing {}", p.display()))?;
        println!("{}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `frames`.
#[derive(Debug, Args)]
pub struct FramesArgs {
    #[command(subcommand)]
    cmd: FramesCommand,
}

#[derive(Debug, Subcommand)]
enum FramesCommand {
    /// Compare rendered frames with golden images (exit 1 and -actual/-diff images on mismatch).
    Check(FrameSet),
    /// Rewrite the golden images from the current render.
    Update(FrameSet),
}

#[derive(Debug, Args)]
struct FrameSet {
    /// Scenario file (TOML) or built-in name.
    scenario: String,
    /// Folder of golden PNGs.
    #[arg(long)]
    golden: PathBuf,
    /// Simulated times to render, s (repeatable or comma-separated); default 0.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0])]
    at: Vec<f64>,
    /// Per-channel difference (0..255) that still counts as equal.
    #[arg(long, default_value_t = Tolerance::default().channel_threshold)]
    threshold: u8,
    /// Fraction of pixels allowed above the threshold.
    #[arg(long, default_value_t = Tolerance::default().max_fraction)]
    max_fraction: f64,
    /// Override a key: --set key.path=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Graphics adapter: auto, hardware, lavapipe or gl.
    #[arg(long)]
    adapter: Option<String>,
}

/// Checks or updates a scenario's golden frames.
pub fn execute_frames(a: &FramesArgs) -> anyhow::Result<ExitCode> {
    let (set, mode) = match &a.cmd {
        FramesCommand::Check(s) => (s, GoldenMode::Check),
        FramesCommand::Update(s) => (s, GoldenMode::Update),
    };
    let adapter = super::adapter(set.adapter.as_deref())?;
    let sc = super::load_scenario(Some(&set.scenario), &set.set)?;
    for t in &set.at {
        if !(t.is_finite() && *t >= 0.0 && *t <= sc.duration) {
            anyhow::bail!("--at {t}: must be within 0..{} s", sc.duration);
        }
    }
    if !(0.0..=1.0).contains(&set.max_fraction) {
        anyhow::bail!("--max-fraction {}: must be within 0..1", set.max_fraction);
    }
    if mode == GoldenMode::Check && !set.golden.is_dir() {
        anyhow::bail!(
            "--golden {}: no such folder of golden images; write them first with \
             `pixytrack frames update {} --golden {}`",
            set.golden.display(),
            set.scenario,
            set.golden.display()
        );
    }
    if mode == GoldenMode::Update {
        std::fs::create_dir_all(&set.golden)
            .with_context(|| format!("creating {}", set.golden.display()))?;
    }
    let frames = render_frames(&sc, &set.at, adapter)?;
    let refs: Vec<(&str, &image::RgbaImage)> =
        frames.iter().map(|(n, i)| (n.as_str(), i)).collect();
    let tol = Tolerance {
        channel_threshold: set.threshold,
        max_fraction: set.max_fraction,
    };
    let outcomes = golden::check_set(&refs, &set.golden, &tol, mode)?;
    let mut failed = 0;
    for o in &outcomes {
        println!("{}", o.summary());
        if !o.passed() {
            failed += 1;
        }
    }
    if failed > 0 {
        eprintln!(
            "{failed} of {} frames differ from {} (see the -actual.png and -diff.png files there)",
            outcomes.len(),
            set.golden.display()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
