//! `pixytrack sweep SWEEP.toml [--shard I/N]` and `pixytrack sweep merge DIR...`.

use std::io::IsTerminal;
use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pixytrack::sweep::{self, RunOutcome, Shard, ShardInfo, Sweep, Workers};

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
    /// Parallel runs (at least 1; never more than the runs); default: all cores.
    #[arg(long, short, value_parser = parse_jobs)]
    jobs: Option<NonZeroUsize>,
    /// Make only the runs that the output folder's earlier pass of this sweep (and shard)
    /// does not hold or holds as `interrupted`; the folder ends as an uninterrupted sweep
    /// would leave it.
    #[arg(long)]
    resume: bool,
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

/// `--jobs N`: a whole number of at least 1.
fn parse_jobs(s: &str) -> Result<NonZeroUsize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("need at least 1 parallel run (leave --jobs out to use all cores)".into()),
        Ok(n) => Ok(NonZeroUsize::new(n).expect("n > 0")),
        Err(_) => Err(format!(
            "`{s}` is not a whole number of parallel runs, e.g. --jobs 4"
        )),
    }
}

/// Exit status of a sweep none of whose runs could be made (every row an `error`).
const NO_RUN_MADE: u8 = 2;

/// Runs or merges a sweep.
///
/// Exit status: 0 when at least one run was made (whatever its outcome), 2 when none could
/// be; after SIGINT or SIGTERM 130 or 143, with every finished run's row written and the
/// others `interrupted` (a second signal ends the process at once).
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
    let info = ShardInfo {
        fingerprint: sw.fingerprint.clone(),
        total: sw.total,
        shard: shard.index,
        shards: shard.count,
        keys: sw.file.params.iter().map(|p| p.key.clone()).collect(),
        plot: sw.file.plot.clone(),
        severity: sw.file.severity.clone(),
        group: sw.file.group.clone(),
        interrupted: 0,
    };
    let earlier = if a.resume {
        Some(sweep::finished_rows(&out, &info)?)
    } else {
        None
    };
    let mut indices = sw.indices(shard);
    if let Some(e) = &earlier {
        let done: std::collections::BTreeSet<usize> = e.rows.iter().map(|r| r.0).collect();
        indices.retain(|i| !done.contains(i));
        if !a.quiet {
            eprintln!(
                "resuming {}: {} runs finished before, {} to make",
                out.display(),
                done.len(),
                indices.len()
            );
        }
    }
    // SIGINT and SIGTERM (a batch scheduler's pre-emption) end the running runs as
    // `interrupted`; the sweep then writes what it has. Installed also when SIGINT was
    // inherited as ignored (a background job): the handler replaces the inherited state.
    let signals = super::StopSignals::install()?;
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
    let workers = Workers::for_runs(a.jobs, indices.len());
    if let (Some(n), false) = (workers.capped_from, a.quiet) {
        eprintln!(
            "note: --jobs {n} capped at {}: no more worker threads than runs ({} to do)",
            workers.threads,
            indices.len()
        );
    }
    let opts = pixytrack::run::RunOptions {
        adapter: super::adapter(None)?,
        stop: Some(signals.stop.clone()),
        ..pixytrack::run::RunOptions::in_memory()
    };
    let rows = sweep::run_indices(&sw, &indices, &workers, &opts, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let kept = earlier.as_ref().map_or(0, |e| e.rows.len());
    let kept_made = earlier.as_ref().map_or(0, |e| {
        let outcome = e.header.iter().position(|h| h == "outcome");
        e.rows
            .iter()
            .filter(|(_, c)| outcome.and_then(|k| c.get(k)).map(String::as_str) != Some("error"))
            .count()
    });
    match earlier {
        Some(e) => sweep::write_resumed(&out, &info, e, &rows)?,
        None => sweep::write_outputs(&out, &info, &rows)?,
    }
    let interrupted = rows
        .iter()
        .filter(|r| r.outcome == RunOutcome::Interrupted)
        .count();
    let failed: Vec<_> = rows
        .iter()
        .filter(|r| r.outcome == RunOutcome::Error)
        .collect();
    if let Some(first) = failed.first() {
        eprintln!(
            "{} of {} runs could not be made or failed (see the error column); first: {}",
            failed.len(),
            rows.len(),
            first.error
        );
    }
    if !a.quiet {
        let ok = rows.iter().filter(|r| r.success).count();
        let errors = failed.len();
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
    if interrupted > 0 || signals.stop.load(std::sync::atomic::Ordering::SeqCst) {
        eprintln!(
            "interrupted: {interrupted} runs not finished (marked `interrupted` in {}); \
             make them with: pixytrack sweep {}{} --out {} --resume",
            out.join("sweep.csv").display(),
            path.display(),
            if shard.count > 1 {
                format!(" --shard {}/{}", shard.index, shard.count)
            } else {
                String::new()
            },
            out.display()
        );
        return Ok(signals.exit_code());
    }
    let made = kept_made + rows.len() - failed.len();
    if made == 0 {
        if kept + rows.len() == 0 {
            eprintln!(
                "no run could be made: shard {}/{} of a sweep of {} runs has none",
                shard.index, shard.count, sw.total
            );
        } else {
            eprintln!(
                "no run could be made ({} runs, every one an error)",
                kept + rows.len()
            );
        }
        return Ok(ExitCode::from(NO_RUN_MADE));
    }
    Ok(ExitCode::SUCCESS)
}
