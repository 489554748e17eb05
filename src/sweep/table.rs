//! `sweep.csv`: the one table of its columns, its rows, and reading it back.
//!
//! A row is `run`, then one column per swept key (in parameter order), then the metric
//! columns of [`COLUMNS`]. Every metric column is defined once there: its name and how a
//! [`RunRow`] writes it; reading a file back looks columns up by name.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::text::number;
use super::SweepError;
use crate::output::heatmap::HeatmapRun;
use crate::sim::Outcome;

/// How one run of a sweep ended: the `outcome` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunOutcome {
    /// The simulation ran; this is how it ended (`ok`, `lost`, `left_floor`, ...).
    Ended(Outcome),
    /// The run was stopped on request before its end (`interrupted`).
    Interrupted,
    /// The run could not be made or failed (`error`); the row's `error` column says why.
    Error,
}

impl RunOutcome {
    /// The name written to `sweep.csv`: the simulation outcome's name, `interrupted` or
    /// `error`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ended(o) => o.as_str(),
            Self::Interrupted => "interrupted",
            Self::Error => "error",
        }
    }

    /// The outcome of a name as [`name`](Self::name) (or a run summary) writes it.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "interrupted" => Some(Self::Interrupted),
            "error" => Some(Self::Error),
            _ => {
                let de = serde::de::value::StrDeserializer::<serde::de::value::Error>::new(name);
                Outcome::deserialize(de).ok().map(Self::Ended)
            }
        }
    }
}

impl std::fmt::Display for RunOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for RunOutcome {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// The outcome metrics of one run: one row of `sweep.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    /// Run index.
    pub index: usize,
    /// Swept values, in parameter order, as TOML text.
    pub values: Vec<String>,
    /// How the run ended.
    pub outcome: RunOutcome,
    /// Outcome ok and final radius error within the sweep's success radius.
    pub success: bool,
    /// Settle time, s (empty if never).
    pub settle_time: Option<f64>,
    /// RMS of the true errors e1 (m), e2 (m), e3 (rad).
    pub rms: [f64; 3],
    /// Max |e2_true|, m.
    pub max_abs_e2: f64,
    /// Final radius error, m.
    pub final_radius_error: f64,
    /// RMS distance of the robot centre from the circle over the run, m.
    pub rms_radius_error: f64,
    /// Time with no sensor seeing the line, s.
    pub time_line_lost: f64,
    /// Max |slip| (dimensionless slip ratio).
    pub max_slip: f64,
    /// Time slipping, s.
    pub time_slipping: f64,
    /// The error message of an `error` row, else empty.
    pub error: String,
}

impl RunRow {
    /// The row of a run that could not be made or failed: outcome `error`, metrics NaN
    /// (empty cells).
    pub fn error(index: usize, values: Vec<String>, message: String) -> Self {
        RunRow {
            index,
            values,
            outcome: RunOutcome::Error,
            success: false,
            settle_time: None,
            rms: [f64::NAN; 3],
            max_abs_e2: f64::NAN,
            final_radius_error: f64::NAN,
            rms_radius_error: f64::NAN,
            time_line_lost: f64::NAN,
            max_slip: f64::NAN,
            time_slipping: f64::NAN,
            error: message,
        }
    }

    /// The row of a run that a stop (SIGINT, SIGTERM) cut short or that never started:
    /// outcome `interrupted`, metrics NaN (empty cells), not a success. `sweep --resume` runs it again.
    pub fn interrupted(index: usize, values: Vec<String>) -> Self {
        RunRow {
            outcome: RunOutcome::Interrupted,
            error: String::new(),
            ..Self::error(index, values, String::new())
        }
    }

    /// The row's cells: `run`, the swept values, then one cell per [`COLUMNS`] entry.
    pub fn cells(&self) -> Vec<String> {
        let mut c = Vec::with_capacity(1 + self.values.len() + COLUMNS.len());
        c.push(self.index.to_string());
        c.extend(self.values.iter().cloned());
        c.extend(COLUMNS.iter().map(|col| (col.cell)(self)));
        c
    }
}

/// A metric cell: the number as [`number`] writes it, or an empty cell where the run has no
/// finite value (where its `summary.json` says `null`, and in `error` and `interrupted`
/// rows), as `log.csv` writes a missing value.
pub fn metric(x: f64) -> String {
    if x.is_finite() {
        number(x)
    } else {
        String::new()
    }
}

/// One metric column of `sweep.csv`: its name and how a row writes its cell.
pub struct Column {
    /// The header name.
    pub name: &'static str,
    /// The cell of a row.
    pub cell: fn(&RunRow) -> String,
}

/// The metric columns of `sweep.csv`, in order, after `run` and the swept keys. Numbers are
/// written by `metric`: empty where there is no finite value.
pub const COLUMNS: [Column; 13] = [
    Column {
        name: "outcome",
        cell: |r| r.outcome.name().to_string(),
    },
    Column {
        name: "success",
        cell: |r| u8::from(r.success).to_string(),
    },
    Column {
        name: "settle_time",
        cell: |r| r.settle_time.map(metric).unwrap_or_default(),
    },
    Column {
        name: "rms_e1",
        cell: |r| metric(r.rms[0]),
    },
    Column {
        name: "rms_e2",
        cell: |r| metric(r.rms[1]),
    },
    Column {
        name: "rms_e3",
        cell: |r| metric(r.rms[2]),
    },
    Column {
        name: "max_abs_e2",
        cell: |r| metric(r.max_abs_e2),
    },
    Column {
        name: "final_radius_error",
        cell: |r| metric(r.final_radius_error),
    },
    Column {
        name: "time_line_lost",
        cell: |r| metric(r.time_line_lost),
    },
    Column {
        name: "max_slip",
        cell: |r| metric(r.max_slip),
    },
    Column {
        name: "time_slipping",
        cell: |r| metric(r.time_slipping),
    },
    Column {
        name: "rms_radius_error",
        cell: |r| metric(r.rms_radius_error),
    },
    Column {
        name: "error",
        cell: |r| r.error.clone(),
    },
];

/// The header of `sweep.csv` for the swept `keys`.
pub fn header(keys: &[String]) -> Vec<String> {
    let mut h = vec!["run".to_string()];
    h.extend(keys.iter().cloned());
    h.extend(COLUMNS.iter().map(|c| c.name.to_string()));
    h
}

/// A whole `sweep.csv` in memory: the header and the rows' cells, sorted by run index.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// `(run index, cells)` of every row.
    pub rows: Vec<(usize, Vec<String>)>,
}

impl Table {
    /// The table of `rows` for the swept `keys`.
    pub fn of_rows(keys: &[String], rows: &[RunRow]) -> Self {
        Table {
            header: header(keys),
            rows: rows.iter().map(|r| (r.index, r.cells())).collect(),
        }
    }

    /// The CSV text (fields quoted only where they must be; `\n` after every line).
    pub fn to_csv(&self, file: &Path) -> Result<Vec<u8>, SweepError> {
        let csv_err = |source| SweepError::Csv {
            file: file.display().to_string(),
            source,
        };
        let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
        w.write_record(&self.header).map_err(csv_err)?;
        for (_, cells) in &self.rows {
            w.write_record(cells).map_err(csv_err)?;
        }
        w.into_inner()
            .map_err(|e| csv_err(csv::Error::from(e.into_error())))
    }

    /// Reads CSV text written by [`to_csv`](Self::to_csv); `file` names it in messages.
    pub fn from_csv(text: &[u8], file: &Path) -> Result<Self, SweepError> {
        let name = file.display().to_string();
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text);
        let mut records = r.records();
        let header: Vec<String> = match records.next() {
            Some(h) => h
                .map_err(|source| SweepError::Csv {
                    file: name.clone(),
                    source,
                })?
                .iter()
                .map(str::to_string)
                .collect(),
            None => return Err(SweepError::Merge(format!("{name}: empty"))),
        };
        let mut rows = Vec::new();
        for rec in records {
            let rec = rec.map_err(|source| SweepError::Csv {
                file: name.clone(),
                source,
            })?;
            let line = rec.position().map_or(0, csv::Position::line);
            let index: usize = rec.get(0).and_then(|s| s.parse().ok()).ok_or_else(|| {
                SweepError::Merge(format!(
                    "{name}: line {line}: the first cell is not a run index"
                ))
            })?;
            rows.push((index, rec.iter().map(str::to_string).collect()));
        }
        Ok(Table { header, rows })
    }

    /// The runs as the heatmaps see them, over the swept keys in columns `1 + ia` and
    /// `1 + ib`.
    pub fn heatmap_runs(&self, ia: usize, ib: usize) -> Vec<HeatmapRun> {
        let col = |name: &str| self.header.iter().position(|h| h == name);
        let (success, settle) = (col("success"), col("settle_time"));
        let cell = |cells: &[String], i: Option<usize>| {
            i.and_then(|i| cells.get(i)).cloned().unwrap_or_default()
        };
        self.rows
            .iter()
            .map(|(_, c)| HeatmapRun {
                a: cell(c, Some(1 + ia)),
                b: cell(c, Some(1 + ib)),
                success: cell(c, success) == "1",
                settle_time: cell(c, settle).parse().ok(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(index: usize) -> RunRow {
        RunRow {
            index,
            values: vec!["0.1".into(), "[4.0, 4.0]".into()],
            outcome: RunOutcome::Ended(Outcome::LeftFloor),
            success: false,
            settle_time: Some(1.25),
            rms: [0.5, 0.25, 1e-7],
            max_abs_e2: 1e308,
            final_radius_error: 0.125,
            rms_radius_error: 0.0625,
            time_line_lost: 0.0,
            max_slip: 0.0,
            time_slipping: 0.0,
            error: String::new(),
        }
    }

    #[test]
    fn one_table_writes_header_and_rows() {
        let keys = vec!["controller.gains[0]".to_string(), "floor.size".to_string()];
        let mut e = RunRow::error(1, vec!["0.2".into(), "[2.0, 1.0]".into()], String::new());
        e.error = "run 1: bad, \"really\"\nbad".into();
        let t = Table::of_rows(&keys, &[row(0), e]);
        let text = String::from_utf8(t.to_csv(Path::new("s.csv")).unwrap()).unwrap();
        assert_eq!(
            text,
            "run,controller.gains[0],floor.size,outcome,success,settle_time,rms_e1,rms_e2,\
             rms_e3,max_abs_e2,final_radius_error,time_line_lost,max_slip,time_slipping,\
             rms_radius_error,error\n\
             0,0.1,\"[4.0, 4.0]\",left_floor,0,1.25,0.5,0.25,0.0000001,1e308,0.125,0,0,0,0.0625,\n\
             1,0.2,\"[2.0, 1.0]\",error,0,,,,,,,,,,,\
             \"run 1: bad, \"\"really\"\"\nbad\"\n"
        );
        // Reading it back gives the same cells, multi-line fields included.
        let back = Table::from_csv(text.as_bytes(), Path::new("s.csv")).unwrap();
        assert_eq!(back, t);
        let h = back.heatmap_runs(0, 1);
        assert_eq!(h[0].a, "0.1");
        assert_eq!(h[0].b, "[4.0, 4.0]");
        assert_eq!(h[0].settle_time, Some(1.25));
        assert!(!h[1].success && h[1].settle_time.is_none());
    }

    #[test]
    fn rows_that_are_not_runs_are_refused() {
        let e = Table::from_csv(b"run,a\nx,1\n", Path::new("s.csv")).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = Table::from_csv(b"run,a\n1,2,3\n", Path::new("s.csv")).unwrap_err();
        assert!(e.to_string().contains("s.csv"), "{e}");
        assert!(Table::from_csv(b"", Path::new("s.csv")).is_err());
    }

    #[test]
    fn outcomes_round_trip_through_their_names() {
        for o in [
            RunOutcome::Ended(Outcome::Ok),
            RunOutcome::Ended(Outcome::Lost),
            RunOutcome::Ended(Outcome::LeftFloor),
            RunOutcome::Ended(Outcome::Diverged),
            RunOutcome::Interrupted,
            RunOutcome::Error,
        ] {
            assert_eq!(RunOutcome::from_name(o.name()), Some(o));
            assert_eq!(serde_json::to_string(&o).unwrap(), format!("\"{o}\""));
        }
        assert_eq!(
            RunOutcome::from_name("left_floor").map(RunOutcome::name),
            Some("left_floor")
        );
        assert_eq!(RunOutcome::from_name("sideways"), None);
    }
}
