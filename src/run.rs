//! One run of a scenario into an output folder: `log.csv`, `summary.json`, `plots/`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::config::Scenario;
use crate::output::log::{CsvLog, LogRow, OutputError};
use crate::output::plots;
use crate::output::summary::{Metrics, Summary};
use crate::sim::{SimError, Simulation, StageTimes};
use crate::track::Circle;

/// Failures of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Setting up or stepping the simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// What to write.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder; `None` = keep everything in memory (tests, benchmarks, sweeps).
    pub out_dir: Option<PathBuf>,
    /// Draw `plots/*.png`.
    pub plots: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            out_dir: None,
            plots: true,
        }
    }
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Every log row.
    pub rows: Vec<LogRow>,
    /// The summary (also written as `summary.json`).
    pub summary: Summary,
    /// Wall time per stage.
    pub times: StageTimes,
}

/// Builds the summary of a finished simulation.
pub fn summarize(sim: &Simulation, rows: &[LogRow], wall_time: f64) -> Summary {
    let sc = sim.scenario();
    let m = Metrics::of(rows, 1.0 / sc.controller.rate);
    let circle = Circle::from_track(&sc.track);
    let last = rows.last();
    let final_radius_error = last.map_or(f64::NAN, |r| circle.radial_error([r.x, r.y]).abs());
    let sim_time = sim.time().min(sc.duration);
    let mut warnings = sim.warnings().to_vec();
    if sim.outcome() == crate::sim::Outcome::Lost {
        warnings.push(format!(
            "the line was lost: no sensor saw it during the last {} s or more",
            crate::sim::LOST_AFTER
        ));
    }
    Summary {
        scenario: sc.display_name().to_string(),
        seed: sc.seed,
        duration: sc.duration,
        plant: sc.plant.model.as_str().to_string(),
        sensors: sc.sensors.model.as_str().to_string(),
        outcome: sim.outcome().as_str().to_string(),
        settle_time: m.settle_time,
        rms_e1: m.rms[0],
        rms_e2: m.rms[1],
        rms_e3: m.rms[2],
        max_abs_e1: m.max_abs[0],
        max_abs_e2: m.max_abs[1],
        max_abs_e3: m.max_abs[2],
        max_abs_e2_after_settle: m.max_abs_e2_after_settle,
        final_radius_error,
        final_errors: last.map_or([f64::NAN; 3], |r| r.e_true),
        max_estimate_error: m.max_estimate_error,
        time_line_lost: m.time_line_lost,
        time_clamped: m.time_clamped,
        max_slip: m.max_slip,
        time_slipping: m.time_slipping,
        estimate_modes: m.modes,
        warnings,
        adapter: sim.sensing().adapter(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        ticks: rows.len(),
        steps: sim.steps(),
        wall_time,
        real_time_factor: if wall_time > 0.0 {
            sim_time / wall_time
        } else {
            f64::INFINITY
        },
    }
}

/// Writes `summary.json` into `dir`.
pub fn write_summary(dir: &Path, s: &Summary) -> Result<(), OutputError> {
    let path = dir.join("summary.json");
    let mut text = serde_json::to_string_pretty(s).map_err(|e| OutputError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    std::fs::write(&path, text).map_err(|e| OutputError::io(&path, e))
}

/// Runs a scenario to its end. `on_row` sees each row as it is made (progress bars).
pub fn run(
    sc: &Scenario,
    opts: &RunOptions,
    mut on_row: impl FnMut(&LogRow),
) -> Result<RunReport, RunError> {
    let start = Instant::now();
    let mut sim = Simulation::new(sc)?;
    let mut log = match &opts.out_dir {
        Some(d) => {
            std::fs::create_dir_all(d).map_err(|e| OutputError::io(d, e))?;
            Some(CsvLog::create(&d.join("log.csv"))?)
        }
        None => None,
    };
    let mut rows = Vec::with_capacity((sc.duration * sc.controller.rate) as usize + 2);
    while let Some(row) = sim.next_row()? {
        if let Some(l) = log.as_mut() {
            l.push(&row)?;
        }
        on_row(&row);
        rows.push(row);
    }
    if let Some(l) = log {
        l.finish()?;
    }
    let wall = start.elapsed().as_secs_f64();
    let summary = summarize(&sim, &rows, wall);
    if let Some(d) = &opts.out_dir {
        write_summary(d, &summary)?;
        if opts.plots {
            plots::write_all(
                &d.join("plots"),
                &rows,
                sc.track.center,
                sc.track.radius,
                sc.display_name(),
            )?;
        }
    }
    Ok(RunReport {
        rows,
        summary,
        times: sim.times.clone(),
    })
}
