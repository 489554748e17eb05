//! `pixytrack sweep SWEEP.toml [--shard I/N]` and `pixytrack sweep merge DIR...`.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pixytrack::sweep::{self, Shard, ShardInfo, Sweep};

/// Arguments of `sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepCommand>,
    /// The sweep file (TOML).
    sweep: Option<PathBuf>,
    /// Run only shard I of N (runs I, I+N, I+2N, ...): for batch schedulers.
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Output folder; default: out/sweep-<file stem> (with -shard-I-of-N for a shard).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Parallel runs; default: all cores.
    #[arg(long, short)]
    jobs: Option<usize>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Debug, Subcommand)]
enum SweepCommand {
    /// Join the result folders of a sharded sweep into one sweep.csv and plots.
    Merge(MergeArgs),
}

/// Arguments of `sweep merge`.
#[derive(Debug, Args)]
struct MergeArgs {
    /// The shards' output folders.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder for the merged result.
    #[arg(long, default_value = "out/sweep-merged")]
    out: PathBuf,
}

/// Runs or merges a sweep.
pub fn execute(a: &SweepArgs) -> anyhow::Result<ExitCode> {
    if let Some(SweepCommand::Merge(m)) = &a.merge {
        let n = sweep::merge(&m.dirs, &m.out)?;
        println!("merged {n} runs into {}", m.out.join("sweep.csv").display());
        return Ok(ExitCode::SUCCESS);
    }
    let path = a
        .sweep
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("name a sweep file: pixytrack sweep SWEEP.toml"))?;
    let sw = Sweep::load(path)?;
    let shard = a.shard.unwrap_or(Shard { index: 0, count: 1 });
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    let out = a.out.clone().unwrap_or_else(|| {
        let mut n = format!("sweep-{stem}");
        if shard.count > 1 {
            n.push_str(&format!("-shard-{}-of-{}", shard.index, shard.count));
        }
        PathBuf::from("out").join(n)
    });
    let indices = sw.indices(shard);
    let bar = ProgressBar::with_draw_target(
        Some(indices.len() as u64),
        if a.quiet || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    let opts = pixytrack::run::RunOptions {
        adapter: super::adapter(None)?,
        ..pixytrack::run::RunOptions::in_memory()
    };
    let rows = pool.install(|| sweep::run_indices(&sw, &indices, &opts, &|| bar.inc(1)));
    bar.finish_and_clear();
    let info = ShardInfo {
        fingerprint: sw.fingerprint.clone(),
        total: sw.total,
        shard: shard.index,
        shards: shard.count,
        keys: sw.file.params.iter().map(|p| p.key.clone()).collect(),
        plot: sw.file.plot.clone(),
    };
    sweep::write_outputs(&out, &info, &sweep::csv_header(&sw.file.params), &rows)?;
    if !a.quiet {
        let ok = rows.iter().filter(|r| r.success).count();
        let errors = rows.iter().filter(|r| r.outcome == "error").count();
        println!(
            "{} runs ({} of {} in this shard): {} succeeded, {} errors; results in {}",
            rows.len(),
            rows.len(),
            sw.total,
            ok,
            errors,
            out.join("sweep.csv").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
