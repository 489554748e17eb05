//! A sweep's result folder (`sweep.csv`, `sweep.json`, heatmaps) and the merge of shards.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::table::{RunRow, Table};
use super::{io_err, SweepError};

/// What a shard folder records about itself (`sweep.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// Fingerprint of the sweep file.
    pub fingerprint: String,
    /// Total runs of the whole sweep.
    pub total: usize,
    /// This shard's index.
    pub shard: usize,
    /// Number of shards.
    pub shards: usize,
    /// The swept keys, in order.
    pub keys: Vec<String>,
    /// Heatmap axes.
    pub plot: Option<[String; 2]>,
    /// The severity key of severity curves, if any.
    #[serde(default)]
    pub severity: Option<String>,
    /// The group key of severity curves, if any.
    #[serde(default)]
    pub group: Option<String>,
    /// Rows of `sweep.csv` whose outcome is `interrupted`: runs that a signal cut short or
    /// kept from starting (`sweep --resume` makes them). Left out of the file when 0 (a
    /// sweep that ran to its end); [`write_outputs`] counts it from the rows.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub interrupted: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Writes `sweep.csv` (+ `sweep.json`) of `rows` into `dir`, and the heatmaps when the rows
/// cover the whole sweep (drawn from the runs that finished: `interrupted` rows are left
/// out of them).
pub fn write_outputs(dir: &Path, info: &ShardInfo, rows: &[RunRow]) -> Result<(), SweepError> {
    write_table(dir, info, &Table::of_rows(&info.keys, rows))
}

/// [`write_outputs`] of a resumed sweep: the rows `earlier` kept from the folder's earlier
/// pass (see [`finished_rows`]) and the `rows` made now, in run order. The files are the
/// same bytes as those of a sweep that was never interrupted.
pub fn write_resumed(
    dir: &Path,
    info: &ShardInfo,
    earlier: Table,
    rows: &[RunRow],
) -> Result<(), SweepError> {
    let mut table = Table::of_rows(&info.keys, rows);
    table.rows.extend(earlier.rows);
    table.rows.sort_by_key(|r| r.0);
    write_table(dir, info, &table)
}

/// The rows that `sweep --resume` keeps from an earlier pass of the same sweep (and shard)
/// in `dir`: every row whose run finished (any outcome but `interrupted`, `error` rows
/// included). A folder without `sweep.json` holds no earlier pass (every run is made); one
/// of another sweep file, shard or set of keys is refused, naming what differs.
pub fn finished_rows(dir: &Path, info: &ShardInfo) -> Result<Table, SweepError> {
    let header = super::table::header(&info.keys);
    let empty = Table {
        header: header.clone(),
        rows: Vec::new(),
    };
    if !dir.join("sweep.json").exists() {
        return Ok(empty);
    }
    let (old, table) = read_shard(dir)?;
    let differs = |what: &str, was: String, now: String| {
        SweepError::Merge(format!(
            "cannot resume {}: it holds {what} {was}, this sweep has {now} (give the same \
             sweep file and --shard, or another --out)",
            dir.display()
        ))
    };
    if old.fingerprint != info.fingerprint {
        return Err(differs(
            "the results of another sweep file: fingerprint",
            old.fingerprint,
            info.fingerprint.clone(),
        ));
    }
    if (old.shard, old.shards) != (info.shard, info.shards) {
        return Err(differs(
            "shard",
            format!("{}/{}", old.shard, old.shards),
            format!("{}/{}", info.shard, info.shards),
        ));
    }
    if table.header != header {
        return Err(differs(
            "the columns",
            table.header.join(","),
            header.join(","),
        ));
    }
    let outcome = header.iter().position(|h| h == "outcome");
    let mut rows: Vec<(usize, Vec<String>)> = table
        .rows
        .into_iter()
        .filter(|(i, cells)| {
            *i < info.total
                && i % info.shards == info.shard
                && outcome.and_then(|k| cells.get(k)).map(String::as_str) != Some("interrupted")
        })
        .collect();
    rows.sort_by_key(|r| r.0);
    rows.dedup_by_key(|r| r.0);
    Ok(Table { header, rows })
}

fn write_table(dir: &Path, info: &ShardInfo, table: &Table) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let outcome = table.header.iter().position(|h| h == "outcome");
    let is_interrupted = |cells: &[String]| {
        outcome.and_then(|k| cells.get(k)).map(String::as_str) == Some("interrupted")
    };
    let info = &ShardInfo {
        interrupted: table.rows.iter().filter(|(_, c)| is_interrupted(c)).count(),
        ..info.clone()
    };
    let csv = dir.join("sweep.csv");
    let text = table.to_csv(&csv)?;
    std::fs::write(&csv, text).map_err(|e| io_err(&csv, e))?;
    let js = dir.join("sweep.json");
    let j = serde_json::to_string_pretty(info).unwrap_or_default() + "\n";
    std::fs::write(&js, j).map_err(|e| io_err(&js, e))?;
    // The plots are drawn from the runs that finished.
    let finished = Table {
        header: table.header.clone(),
        rows: table
            .rows
            .iter()
            .filter(|(_, c)| !is_interrupted(c))
            .cloned()
            .collect(),
    };
    let table = &finished;
    if table.rows.len() + info.interrupted == info.total && !table.rows.is_empty() {
        let axes = info.plot.clone().or_else(|| match info.keys.as_slice() {
            [a, b, ..] => Some([a.clone(), b.clone()]),
            [a] => Some([a.clone(), a.clone()]),
            [] => None,
        });
        if let Some([a, b]) = axes {
            let ia = info.keys.iter().position(|k| *k == a).unwrap_or(0);
            let ib = info.keys.iter().position(|k| *k == b).unwrap_or(0);
            crate::output::heatmap::write_heatmaps(
                &dir.join("plots"),
                &table.heatmap_runs(ia, ib),
                &a,
                &b,
            )?;
        }
        if let Some(sev) = &info.severity {
            super::severity::write(dir, table, &info.keys, sev, info.group.as_deref())?;
        }
    }
    Ok(())
}

/// Reads back a shard folder's info and table, and checks that they fit together (a
/// `sweep.json` edited by hand is refused, naming the key, not merged into nonsense).
fn read_shard(dir: &Path) -> Result<(ShardInfo, Table), SweepError> {
    let js = dir.join("sweep.json");
    let info: ShardInfo =
        serde_json::from_str(&std::fs::read_to_string(&js).map_err(|e| io_err(&js, e))?)
            .map_err(|e| SweepError::Merge(format!("{}: {e}", js.display())))?;
    let csv = dir.join("sweep.csv");
    let text = std::fs::read(&csv).map_err(|e| io_err(&csv, e))?;
    let table = Table::from_csv(&text, &csv)?;
    let bad =
        |key: &str, msg: String| SweepError::Merge(format!("{}: key `{key}`: {msg}", js.display()));
    if info.total == 0 || info.total > super::MAX_RUNS {
        return Err(bad(
            "total",
            format!("{} is not a number of runs (1 to 10^7)", info.total),
        ));
    }
    if info.shards == 0 || info.shard >= info.shards {
        return Err(bad(
            "shard",
            format!(
                "shard {} of {} shards: need 0 <= shard < shards",
                info.shard, info.shards
            ),
        ));
    }
    if table.header != super::table::header(&info.keys) {
        return Err(bad(
            "keys",
            format!(
                "{:?} are not the swept columns of {}",
                info.keys,
                csv.display()
            ),
        ));
    }
    let named = info
        .plot
        .iter()
        .flatten()
        .map(|k| ("plot", k))
        .chain(info.severity.iter().map(|k| ("severity", k)))
        .chain(info.group.iter().map(|k| ("group", k)));
    for (key, k) in named {
        if !info.keys.contains(k) {
            return Err(bad(key, format!("`{k}` is not a swept key")));
        }
    }
    let outcome = table.header.iter().position(|h| h == "outcome");
    let interrupted = table
        .rows
        .iter()
        .filter(|(_, c)| outcome.and_then(|k| c.get(k)).map(String::as_str) == Some("interrupted"))
        .count();
    if interrupted != info.interrupted {
        return Err(bad(
            "interrupted",
            format!(
                "{} runs, but {} holds {interrupted} interrupted rows",
                info.interrupted,
                csv.file_name().map_or(csv.display().to_string(), |f| f
                    .to_string_lossy()
                    .into_owned())
            ),
        ));
    }
    for (i, _) in &table.rows {
        if *i >= info.total {
            return Err(SweepError::Merge(format!(
                "{}: run {i} is out of range: the sweep has {} runs (0 to {})",
                csv.display(),
                info.total,
                info.total - 1
            )));
        }
        if i % info.shards != info.shard {
            return Err(SweepError::Merge(format!(
                "{}: run {i} is not a run of shard {}/{} (its runs are {}, {}, ...)",
                csv.display(),
                info.shard,
                info.shards,
                info.shard,
                info.shard + info.shards
            )));
        }
    }
    Ok((info, table))
}

/// Joins shard folders into one `sweep.csv` (+ plots) in `out`, identical to a whole run.
/// Returns the number of runs.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<usize, SweepError> {
    if dirs.is_empty() {
        return Err(SweepError::Merge("name at least one shard folder".into()));
    }
    let mut first: Option<(ShardInfo, Vec<String>)> = None;
    let mut all = Vec::new();
    for d in dirs {
        let (info, table) = read_shard(d)?;
        if let Some((f, h)) = &first {
            if f.fingerprint != info.fingerprint || *h != table.header {
                return Err(SweepError::Merge(format!(
                    "{} is a shard of a different sweep file",
                    d.display()
                )));
            }
            let same = (f.total, &f.plot, &f.severity, &f.group)
                == (info.total, &info.plot, &info.severity, &info.group);
            if !same {
                return Err(SweepError::Merge(format!(
                    "{}/sweep.json does not agree with {}/sweep.json (total, plot, severity, \
                     group) though both name the same sweep file",
                    d.display(),
                    dirs[0].display()
                )));
            }
        } else {
            first = Some((info, table.header));
        }
        all.extend(table.rows);
    }
    let (info, header) = first.expect("one shard");
    all.sort_by_key(|r| r.0);
    for w in all.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(SweepError::Merge(format!(
                "run {} appears twice (the same shard given twice?)",
                w[0].0
            )));
        }
    }
    // Every row is in range (checked per shard) and appears once, so the runs missing are
    // the total less the rows.
    let missing: Vec<usize> = {
        let have: std::collections::BTreeSet<usize> = all.iter().map(|r| r.0).collect();
        (0..info.total)
            .filter(|i| !have.contains(i))
            .take(10)
            .collect()
    };
    if !missing.is_empty() {
        return Err(SweepError::Merge(format!(
            "{} of {} runs are missing (first: {:?}); give every shard's folder",
            info.total - all.len(),
            info.total,
            missing
        )));
    }
    let n = all.len();
    let whole = ShardInfo {
        shard: 0,
        shards: 1,
        ..info
    };
    write_table(out, &whole, &Table { header, rows: all })?;
    Ok(n)
}
