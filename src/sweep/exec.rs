//! Running a sweep's runs: one at a time ([`run_one`], which never fails) and in parallel on a
//! pool of at most one worker thread per run ([`run_indices`]). Each run opens and closes its
//! own GPU device: keeping one device per worker thread crashed the software Vulkan driver in
//! about one sweep in twelve under load, so it was taken out again.

use std::num::NonZeroUsize;
use std::panic::{catch_unwind, AssertUnwindSafe};

use rayon::prelude::*;

use super::table::{RunOutcome, RunRow};
use super::{Sweep, SweepError};
use crate::run::{run, RunOptions};

/// How many worker threads a sweep runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Workers {
    /// Threads to start: at least 1, at most the number of runs.
    pub threads: usize,
    /// The number of threads asked for, when it was more than the runs and was capped.
    pub capped_from: Option<usize>,
}

impl Workers {
    /// Workers for `runs` runs: `requested` threads (`None`: one per core), never more than
    /// the runs (a thread with no run to do is only a cost), at least one.
    pub fn for_runs(requested: Option<NonZeroUsize>, runs: usize) -> Self {
        let want = requested.map_or_else(
            || std::thread::available_parallelism().map_or(1, NonZeroUsize::get),
            NonZeroUsize::get,
        );
        let threads = want.min(runs).max(1);
        Workers {
            threads,
            capped_from: requested.map(NonZeroUsize::get).filter(|&n| n > threads),
        }
    }
}

/// An error and its causes as one line: each cause is added (after `: `) unless the text
/// already holds it, so messages that embed their cause are not repeated.
pub fn error_text(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let t = c.to_string();
        if !text.contains(&t) {
            text.push_str(": ");
            text.push_str(&t);
        }
        cause = c.source();
    }
    text
}

/// The text of a caught panic's payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_string())
}

/// Whether `opts` carries a stop flag that is set.
fn stop_requested(opts: &RunOptions) -> bool {
    opts.stop
        .as_ref()
        .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
}

/// Runs one sweep index with `opts` (in memory). Never fails: a run whose scenario cannot be made (an override path
/// that does not exist in it, a value out of range) or that fails or panics while running is
/// an `error` row with the message. A run that `opts.stop` cut short (or that a set stop
/// keeps from starting) is an `interrupted` row, with no metrics.
pub fn run_one(sweep: &Sweep, index: usize, opts: &RunOptions) -> RunRow {
    let spec = sweep.spec(index);
    if stop_requested(opts) {
        return RunRow::interrupted(index, spec.values);
    }
    let attempt = catch_unwind(AssertUnwindSafe(|| -> Result<RunRow, String> {
        let sc = sweep.scenario(index).map_err(|e| error_text(&e))?;
        let r = match run(&sc, opts, |_| {}) {
            Ok(r) => r.summary,
            // A failure that the stop caused is no finished run either.
            Err(e) if stop_requested(opts) || crate::stop::is_stop(&e) => {
                return Ok(RunRow::interrupted(index, spec.values.clone()));
            }
            Err(e) => return Err(error_text(&e)),
        };
        let outcome = RunOutcome::from_name(&r.outcome)
            .ok_or_else(|| format!("the run ended with an unknown outcome `{}`", r.outcome))?;
        if outcome == RunOutcome::Interrupted {
            return Ok(RunRow::interrupted(index, spec.values.clone()));
        }
        Ok(RunRow {
            index,
            values: spec.values.clone(),
            success: outcome == RunOutcome::Ended(crate::sim::Outcome::Ok)
                && r.final_radius_error <= sweep.file.success_radius,
            outcome,
            settle_time: r.settle_time,
            rms: [r.rms_e1, r.rms_e2, r.rms_e3],
            max_abs_e2: r.max_abs_e2,
            final_radius_error: r.final_radius_error,
            rms_radius_error: r.rms_radius_error,
            time_line_lost: r.time_line_lost,
            max_slip: r.max_slip,
            time_slipping: r.time_slipping,
            error: String::new(),
        })
    }));
    match attempt {
        Ok(Ok(row)) => row,
        Ok(Err(msg)) => RunRow::error(index, spec.values, msg),
        Err(payload) => RunRow::error(
            index,
            spec.values,
            format!("run {index}: panicked: {}", panic_text(payload.as_ref())),
        ),
    }
}

/// Runs the given indices in parallel on `workers` threads with `opts`; `tick` is called as each run
/// ends. The rows come back sorted by index; a failed run is an `error` row. Once
/// `opts.stop` is set, the running runs end as `interrupted` and the runs not started yet
/// are `interrupted` rows at once.
pub fn run_indices(
    sweep: &Sweep,
    indices: &[usize],
    workers: &Workers,
    opts: &RunOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<RunRow>, SweepError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers.threads)
        .build()
        .map_err(|source| SweepError::Threads {
            threads: workers.threads,
            source,
        })?;
    let mut rows: Vec<RunRow> = pool.install(|| {
        indices
            .par_iter()
            .map(|&i| {
                let r = run_one(sweep, i, opts);
                tick();
                r
            })
            .collect()
    });
    rows.sort_by_key(|r| r.index);
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workers_are_capped_at_the_runs() {
        let n = NonZeroUsize::new;
        assert_eq!(
            Workers::for_runs(n(10_000), 12),
            Workers {
                threads: 12,
                capped_from: Some(10_000)
            }
        );
        assert_eq!(
            Workers::for_runs(n(3), 12),
            Workers {
                threads: 3,
                capped_from: None
            }
        );
        assert_eq!(Workers::for_runs(n(12), 12).capped_from, None);
        // An empty shard still gets one (idle) thread, and no note for the default.
        assert_eq!(Workers::for_runs(n(4), 0).threads, 1);
        let d = Workers::for_runs(None, 1);
        assert_eq!((d.threads, d.capped_from), (1, None));
    }

    #[derive(Debug, thiserror::Error)]
    #[error("outer: {0}")]
    struct Embeds(#[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("outer")]
    struct Hides(#[source] std::io::Error);

    #[test]
    fn error_text_names_each_cause_once() {
        let io = || std::io::Error::other("disk full");
        assert_eq!(error_text(&Embeds(io())), "outer: disk full");
        assert_eq!(error_text(&Hides(io())), "outer: disk full");
    }
}
