//! Sweeps: a grid or a Monte Carlo set of runs over any scenario keys (the `--set` paths),
//! run in parallel, sharded across machines, merged back.
//!
//! Every run is reproducible from (sweep file, run index): its overrides come from the grid
//! position, or from a random stream seeded with (sweep seed, index), never from the order in
//! which runs happen to finish. `sweep.csv` holds one row per run, sorted by index, with no
//! wall-clock values, so a sweep run whole and the merge of its shards give the same bytes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Scenario};
use crate::run::{run, RunOptions};

/// Failures of a sweep (bad sweep files, shards that do not fit together, I/O).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file or folder.
        file: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The sweep file is not valid.
    #[error("{file}: {msg}")]
    Invalid {
        /// The sweep file.
        file: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A run's scenario is not valid.
    #[error("run {index}: {source}")]
    Scenario {
        /// Run index.
        index: usize,
        /// The scenario error (file, key, allowed values).
        #[source]
        source: ConfigError,
    },
    /// Shards that cannot be merged.
    #[error("merge: {0}")]
    Merge(String),
    /// A plot could not be drawn.
    #[error(transparent)]
    Output(#[from] crate::output::log::OutputError),
}

fn io_err(p: &Path, source: std::io::Error) -> SweepError {
    SweepError::Io {
        file: p.display().to_string(),
        source,
    }
}

/// How runs are generated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepMode {
    /// Cartesian product of every parameter's values (the first parameter varies slowest).
    Grid,
    /// `runs` independent random draws.
    Random,
}

/// One swept key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    /// A `--set` path, e.g. `controller.gains[0]` or `robot.start.x`.
    pub key: String,
    /// Explicit values (grid), or values drawn with equal probability (random).
    pub values: Option<Vec<toml::Value>>,
    /// Grid: `[start, end, count]`, evenly spaced, ends included.
    pub linspace: Option<[f64; 3]>,
    /// Random: uniform draw in `[low, high)`.
    pub uniform: Option<[f64; 2]>,
    /// Random: normal draw `[mean, standard deviation]`.
    pub normal: Option<[f64; 2]>,
}

/// A sweep file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Scenario: a built-in name or a file path (relative to the sweep file).
    pub scenario: String,
    /// Overrides applied to every run before the swept ones.
    #[serde(default)]
    pub set: Vec<String>,
    /// `grid` or `random`.
    #[serde(default = "default_mode")]
    pub mode: SweepMode,
    /// Number of runs (random mode).
    pub runs: Option<usize>,
    /// Seed of the random draws.
    #[serde(default)]
    pub seed: u64,
    /// Give run i the scenario seed + i (independent noise per run).
    #[serde(default)]
    pub seed_per_run: bool,
    /// A run succeeds when its outcome is `ok` and it ends within this distance of the
    /// circle, m.
    #[serde(default = "default_success_radius")]
    pub success_radius: f64,
    /// Two parameter keys for the heatmaps (default: the first two parameters).
    pub plot: Option<[String; 2]>,
    /// The swept keys.
    #[serde(default, rename = "param")]
    pub params: Vec<Param>,
}

fn default_mode() -> SweepMode {
    SweepMode::Grid
}

fn default_success_radius() -> f64 {
    0.05
}

/// A loaded sweep: the file, where it lives, and its runs.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The parsed file.
    pub file: SweepFile,
    /// Where it was read from (messages, relative scenario paths).
    pub path: PathBuf,
    /// A fingerprint of the file's text, so shards of different sweeps are not merged.
    pub fingerprint: String,
    /// Total number of runs.
    pub total: usize,
}

/// One run of a sweep: its index and the values of the swept keys.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Run index, 0-based.
    pub index: usize,
    /// Value of each swept key, in parameter order, as TOML text.
    pub values: Vec<String>,
}

/// A shard selector `I/N`: runs I, I + N, I + 2N, ...
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Shard index, 0-based.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected I/N, e.g. 0/4"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: I must be an integer"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: N must be an integer"))?;
        if count == 0 || index >= count {
            return Err(format!("`{s}`: need 0 <= I < N"));
        }
        Ok(Self { index, count })
    }
}

/// FNV-1a of the text, hex.
fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

impl Sweep {
    /// Reads and validates a sweep file, including every run's scenario.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses sweep text (`path` names it and anchors relative scenario paths).
    pub fn parse(text: &str, path: &Path) -> Result<Self, SweepError> {
        let file_s = path.display().to_string();
        let invalid = |msg: String| SweepError::Invalid {
            file: file_s.clone(),
            msg,
        };
        let file: SweepFile = {
            let de = toml::de::Deserializer::new(text);
            serde_path_to_error::deserialize(de).map_err(|e| {
                let key = e.path().to_string();
                invalid(format!("key `{key}`: {}", e.into_inner().message().trim()))
            })?
        };
        if file.params.is_empty() {
            return Err(invalid("add at least one [[param]] with a key".into()));
        }
        if !(file.success_radius.is_finite() && file.success_radius > 0.0) {
            return Err(invalid(
                "key `success_radius`: must be a finite number > 0".into(),
            ));
        }
        for (i, p) in file.params.iter().enumerate() {
            let given = [
                p.values.is_some(),
                p.linspace.is_some(),
                p.uniform.is_some(),
                p.normal.is_some(),
            ]
            .iter()
            .filter(|b| **b)
            .count();
            let k = format!("param[{i}] ({})", p.key);
            if given != 1 {
                return Err(invalid(format!(
                    "{k}: give exactly one of values, linspace (grid), uniform, normal (random)"
                )));
            }
            match file.mode {
                SweepMode::Grid if p.uniform.is_some() || p.normal.is_some() => {
                    return Err(invalid(format!(
                        "{k}: uniform/normal draws need mode = \"random\"; a grid takes values or linspace"
                    )))
                }
                SweepMode::Random if p.linspace.is_some() => {
                    return Err(invalid(format!(
                        "{k}: linspace is for mode = \"grid\"; a random sweep takes values, uniform or normal"
                    )))
                }
                _ => {}
            }
            if let Some(v) = &p.values {
                if v.is_empty() {
                    return Err(invalid(format!("{k}: values is empty")));
                }
            }
            if let Some([a, b, n]) = p.linspace {
                if !(a.is_finite() && b.is_finite() && n >= 1.0 && n.fract() == 0.0 && n <= 1e6) {
                    return Err(invalid(format!(
                        "{k}: linspace = [start, end, count] with finite ends and an integer count >= 1"
                    )));
                }
            }
            if let Some([a, b]) = p.uniform {
                if !(a.is_finite() && b.is_finite() && a <= b) {
                    return Err(invalid(format!(
                        "{k}: uniform = [low, high] with low <= high"
                    )));
                }
            }
            if let Some([m, s]) = p.normal {
                if !(m.is_finite() && s.is_finite() && s >= 0.0) {
                    return Err(invalid(format!("{k}: normal = [mean, sd] with sd >= 0")));
                }
            }
        }
        if let Some(keys) = &file.plot {
            for k in keys {
                if !file.params.iter().any(|p| &p.key == k) {
                    return Err(invalid(format!("key `plot`: `{k}` is not a swept key")));
                }
            }
        }
        let total = match file.mode {
            SweepMode::Grid => {
                if file.runs.is_some() {
                    return Err(invalid(
                        "key `runs`: a grid's size is the product of its parameters' counts".into(),
                    ));
                }
                file.params.iter().map(grid_count).product()
            }
            SweepMode::Random => file
                .runs
                .filter(|n| *n > 0)
                .ok_or_else(|| invalid("key `runs`: a random sweep needs runs >= 1".into()))?,
        };
        if total > 10_000_000 {
            return Err(invalid(format!("{total} runs is more than 10^7")));
        }
        let sweep = Self {
            file,
            path: path.to_path_buf(),
            fingerprint: fingerprint(text),
            total,
        };
        // Fail fast on a bad value: build the first and last runs' scenarios now, and each
        // run's again before it starts.
        for i in [0, total - 1] {
            sweep.scenario(i)?;
        }
        Ok(sweep)
    }

    /// The values of the swept keys for run `index`.
    pub fn spec(&self, index: usize) -> RunSpec {
        let f = &self.file;
        let values = match f.mode {
            SweepMode::Grid => {
                let mut rem = index;
                let mut out = vec![String::new(); f.params.len()];
                for (k, p) in f.params.iter().enumerate().rev() {
                    let n = grid_count(p);
                    out[k] = grid_value(p, rem % n);
                    rem /= n;
                }
                out
            }
            SweepMode::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(f.seed);
                rng.set_stream(index as u64 + 1);
                f.params.iter().map(|p| draw(p, &mut rng)).collect()
            }
        };
        RunSpec { index, values }
    }

    /// The scenario of run `index`.
    pub fn scenario(&self, index: usize) -> Result<Scenario, SweepError> {
        let spec = self.spec(index);
        let mut sets = self.file.set.clone();
        for (p, v) in self.file.params.iter().zip(&spec.values) {
            sets.push(format!("{}={v}", p.key));
        }
        let base = self.path.parent().unwrap_or(Path::new("."));
        let arg = &self.file.scenario;
        let candidate = base.join(arg);
        let mut sc = if candidate.exists() {
            Scenario::load(&candidate, &sets)
        } else {
            Scenario::load_or_builtin(arg, &sets)
        }
        .map_err(|source| SweepError::Scenario { index, source })?;
        if self.file.seed_per_run {
            sc.seed = sc.seed.wrapping_add(index as u64);
        }
        Ok(sc)
    }

    /// The run indices of a shard.
    pub fn indices(&self, shard: Shard) -> Vec<usize> {
        (shard.index..self.total).step_by(shard.count).collect()
    }
}

fn grid_count(p: &Param) -> usize {
    match (&p.values, p.linspace) {
        (Some(v), _) => v.len(),
        (None, Some([_, _, n])) => n as usize,
        _ => 1,
    }
}

fn grid_value(p: &Param, i: usize) -> String {
    match (&p.values, p.linspace) {
        (Some(v), _) => value_text(&v[i]),
        (None, Some([a, b, n])) => {
            let x = if n <= 1.0 {
                a
            } else {
                a + (b - a) * i as f64 / (n - 1.0)
            };
            fmt_f64(x)
        }
        _ => String::new(),
    }
}

fn draw(p: &Param, rng: &mut ChaCha8Rng) -> String {
    if let Some(v) = &p.values {
        return value_text(&v[rng.gen_range(0..v.len())]);
    }
    if let Some([a, b]) = p.uniform {
        return fmt_f64(if a == b { a } else { rng.gen_range(a..b) });
    }
    if let Some([m, s]) = p.normal {
        let n = Normal::new(m, s).unwrap_or_else(|_| Normal::new(m, 0.0).expect("sd 0"));
        return fmt_f64(n.sample(rng));
    }
    String::new()
}

/// A float as TOML text (always with a decimal point or exponent).
fn fmt_f64(x: f64) -> String {
    let s = format!("{x}");
    if s.contains(['.', 'e', 'E', 'n', 'i']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML value as it would be typed after `--set key=`.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => fmt_f64(*x),
        other => other.to_string(),
    }
}

/// The outcome metrics of one run: one row of `sweep.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    /// Run index.
    pub index: usize,
    /// Swept values, in parameter order.
    pub values: Vec<String>,
    /// `ok`, `lost`, `left_floor`, `diverged`, or `error` (the run could not be made).
    pub outcome: String,
    /// Outcome ok and final radius error within the sweep's success radius.
    pub success: bool,
    /// Settle time, s (empty if never).
    pub settle_time: Option<f64>,
    /// RMS of the true errors.
    pub rms: [f64; 3],
    /// Max |e2_true|, m.
    pub max_abs_e2: f64,
    /// Final radius error, m.
    pub final_radius_error: f64,
    /// Time with no sensor seeing the line, s.
    pub time_line_lost: f64,
    /// Max |slip|.
    pub max_slip: f64,
    /// Time slipping, s.
    pub time_slipping: f64,
    /// The error message of an `error` row, else empty.
    pub error: String,
}

/// Column names of `sweep.csv` for a sweep's parameters.
pub fn csv_header(params: &[Param]) -> String {
    let mut h = vec!["run".to_string()];
    h.extend(params.iter().map(|p| p.key.clone()));
    h.extend(
        [
            "outcome",
            "success",
            "settle_time",
            "rms_e1",
            "rms_e2",
            "rms_e3",
            "max_abs_e2",
            "final_radius_error",
            "time_line_lost",
            "max_slip",
            "time_slipping",
            "error",
        ]
        .map(String::from),
    );
    h.iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(",") + "\n"
}

/// Quotes a CSV field when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl RunRow {
    /// The row as one CSV line.
    pub fn csv_line(&self) -> String {
        let mut s = self.index.to_string();
        for v in &self.values {
            s.push(',');
            s.push_str(&csv_field(v));
        }
        let _ = write!(
            s,
            ",{},{},{},{},{},{},{},{},{},{},{},{}",
            self.outcome,
            u8::from(self.success),
            self.settle_time.map(|t| t.to_string()).unwrap_or_default(),
            self.rms[0],
            self.rms[1],
            self.rms[2],
            self.max_abs_e2,
            self.final_radius_error,
            self.time_line_lost,
            self.max_slip,
            self.time_slipping,
            csv_field(&self.error)
        );
        s.push('\n');
        s
    }
}

/// Runs one sweep index with `opts` (in memory; never fails: a failure is an `error` row).
pub fn run_one(sweep: &Sweep, index: usize, opts: &RunOptions) -> RunRow {
    let spec = sweep.spec(index);
    let error_row = |msg: String| RunRow {
        index,
        values: spec.values.clone(),
        outcome: "error".into(),
        success: false,
        settle_time: None,
        rms: [f64::NAN; 3],
        max_abs_e2: f64::NAN,
        final_radius_error: f64::NAN,
        time_line_lost: f64::NAN,
        max_slip: f64::NAN,
        time_slipping: f64::NAN,
        error: msg,
    };
    let sc = match sweep.scenario(index) {
        Ok(sc) => sc,
        Err(e) => return error_row(e.to_string()),
    };
    match run(&sc, opts, |_| {}) {
        Ok(r) => {
            let s = r.summary;
            RunRow {
                index,
                values: spec.values,
                success: s.outcome == "ok" && s.final_radius_error <= sweep.file.success_radius,
                outcome: s.outcome,
                settle_time: s.settle_time,
                rms: [s.rms_e1, s.rms_e2, s.rms_e3],
                max_abs_e2: s.max_abs_e2,
                final_radius_error: s.final_radius_error,
                time_line_lost: s.time_line_lost,
                max_slip: s.max_slip,
                time_slipping: s.time_slipping,
                error: String::new(),
            }
        }
        Err(e) => error_row(e.to_string()),
    }
}

/// Runs the given indices in parallel (rayon) with `opts`; `tick` is called as each run ends.
pub fn run_indices(
    sweep: &Sweep,
    indices: &[usize],
    opts: &RunOptions,
    tick: &(dyn Fn() + Sync),
) -> Vec<RunRow> {
    let mut rows: Vec<RunRow> = indices
        .par_iter()
        .map(|&i| {
            let r = run_one(sweep, i, opts);
            tick();
            r
        })
        .collect();
    rows.sort_by_key(|r| r.index);
    rows
}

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
}

/// Writes `sweep.csv` (+ `sweep.json`) into `dir`, and the heatmaps when the rows cover the
/// whole sweep.
pub fn write_outputs(
    dir: &Path,
    info: &ShardInfo,
    header: &str,
    rows: &[RunRow],
) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let mut text = header.to_string();
    for r in rows {
        text.push_str(&r.csv_line());
    }
    let csv = dir.join("sweep.csv");
    std::fs::write(&csv, text).map_err(|e| io_err(&csv, e))?;
    let js = dir.join("sweep.json");
    let j = serde_json::to_string_pretty(info).unwrap_or_default() + "\n";
    std::fs::write(&js, j).map_err(|e| io_err(&js, e))?;
    if rows.len() == info.total {
        let axes = info.plot.clone().or_else(|| match info.keys.as_slice() {
            [a, b, ..] => Some([a.clone(), b.clone()]),
            [a] => Some([a.clone(), a.clone()]),
            [] => None,
        });
        if let Some([a, b]) = axes {
            let ia = info.keys.iter().position(|k| *k == a).unwrap_or(0);
            let ib = info.keys.iter().position(|k| *k == b).unwrap_or(0);
            crate::output::heatmap::write_heatmaps(&dir.join("plots"), rows, ia, ib, &a, &b)?;
        }
    }
    Ok(())
}

/// One shard read back: its info, the CSV header line and `(run index, CSV line)` rows.
type ShardData = (ShardInfo, String, Vec<(usize, String)>);

/// Reads back a shard folder's rows (the CSV text lines after the header) and info.
fn read_shard(dir: &Path) -> Result<ShardData, SweepError> {
    let js = dir.join("sweep.json");
    let info: ShardInfo =
        serde_json::from_str(&std::fs::read_to_string(&js).map_err(|e| io_err(&js, e))?)
            .map_err(|e| SweepError::Merge(format!("{}: {e}", js.display())))?;
    let csv = dir.join("sweep.csv");
    let text = std::fs::read_to_string(&csv).map_err(|e| io_err(&csv, e))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .ok_or_else(|| SweepError::Merge(format!("{}: empty", csv.display())))?
        .to_string();
    let mut rows = Vec::new();
    for l in lines {
        let idx: usize = l
            .split(',')
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| SweepError::Merge(format!("{}: bad row `{l}`", csv.display())))?;
        rows.push((idx, format!("{l}\n")));
    }
    Ok((info, header + "\n", rows))
}

/// Parses the rows of a merged CSV back into `RunRow`s (for the heatmaps).
fn parse_rows(lines: &[(usize, String)], nkeys: usize) -> Vec<RunRow> {
    lines
        .iter()
        .map(|(i, l)| {
            let cells = split_csv(l.trim_end());
            let g = |k: usize| cells.get(1 + nkeys + k).cloned().unwrap_or_default();
            let f = |k: usize| g(k).parse::<f64>().unwrap_or(f64::NAN);
            RunRow {
                index: *i,
                values: cells[1..(1 + nkeys).min(cells.len())].to_vec(),
                outcome: g(0),
                success: g(1) == "1",
                settle_time: g(2).parse().ok(),
                rms: [f(3), f(4), f(5)],
                max_abs_e2: f(6),
                final_radius_error: f(7),
                time_line_lost: f(8),
                max_slip: f(9),
                time_slipping: f(10),
                error: g(11),
            }
        })
        .collect()
}

/// Splits one CSV line with quoted fields.
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Joins shard folders into one `sweep.csv` (+ plots) in `out`, identical to a whole run.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<usize, SweepError> {
    if dirs.is_empty() {
        return Err(SweepError::Merge("name at least one shard folder".into()));
    }
    let mut first: Option<(ShardInfo, String)> = None;
    let mut all: Vec<(usize, String)> = Vec::new();
    for d in dirs {
        let (info, header, rows) = read_shard(d)?;
        if let Some((f, h)) = &first {
            if f.fingerprint != info.fingerprint || *h != header {
                return Err(SweepError::Merge(format!(
                    "{} is a shard of a different sweep file",
                    d.display()
                )));
            }
        } else {
            first = Some((info, header));
        }
        all.extend(rows);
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
    let rows = parse_rows(&all, info.keys.len());
    let whole = ShardInfo {
        shard: 0,
        shards: 1,
        ..info
    };
    write_outputs(out, &whole, &header, &rows)?;
    // Write the CSV exactly as the shards had it (the parse above is for plots only).
    let mut text = header;
    for (_, l) in &all {
        text.push_str(l);
    }
    let csv = out.join("sweep.csv");
    std::fs::write(&csv, text).map_err(|e| io_err(&csv, e))?;
    Ok(all.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Sweep {
        Sweep::parse(text, Path::new("s.toml")).unwrap()
    }

    #[test]
    fn grid_is_a_cartesian_product_first_slowest() {
        let s = sweep(
            "scenario = \"paper-fig5\"\n[[param]]\nkey = \"controller.gains[0]\"\nvalues = [0.01, 0.05]\n\
             [[param]]\nkey = \"robot.start.x\"\nlinspace = [1.6, 2.0, 3]\n",
        );
        assert_eq!(s.total, 6);
        assert_eq!(s.spec(0).values, vec!["0.01", "1.6"]);
        assert_eq!(s.spec(1).values, vec!["0.01", "1.8"]);
        assert_eq!(s.spec(5).values, vec!["0.05", "2.0"]);
        let sc = s.scenario(5).unwrap();
        assert_eq!(sc.controller.gains[0], 0.05);
        assert_eq!(sc.robot.start.x, 2.0);
    }

    #[test]
    fn random_runs_depend_only_on_their_index() {
        let s = sweep(
            "scenario = \"paper-fig5\"\nmode = \"random\"\nruns = 5\nseed = 3\n\
             [[param]]\nkey = \"floor.mu\"\nuniform = [0.1, 0.8]\n",
        );
        let a = s.spec(3);
        let b = s.spec(3);
        assert_eq!(a, b);
        assert_ne!(s.spec(2), a);
        let x: f64 = a.values[0].parse().unwrap();
        assert!((0.1..0.8).contains(&x));
    }

    #[test]
    fn bad_sweeps_are_explained() {
        let e = Sweep::parse("scenario = \"paper-fig5\"\n", Path::new("s.toml")).unwrap_err();
        assert!(e.to_string().contains("at least one [[param]]"), "{e}");
        let e = Sweep::parse(
            "scenario = \"paper-fig5\"\n[[param]]\nkey = \"track.radius\"\nvalues = [-1.0]\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("run 0") && e.to_string().contains("track.radius"),
            "{e}"
        );
        let e = Sweep::parse(
            "scenario = \"paper-fig5\"\n[[param]]\nkey = \"floor.mu\"\nuniform = [0.1, 0.2]\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("need mode = \"random\""), "{e}");
        let e = Sweep::parse(
            "scenario = \"paper-fig5\"\nrunz = 3\n[[param]]\nkey = \"floor.mu\"\nvalues = [0.1]\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("unknown field `runz`"), "{e}");
    }

    #[test]
    fn shards_partition_the_runs() {
        let s = sweep(
            "scenario = \"paper-fig5\"\n[[param]]\nkey = \"robot.start.x\"\nlinspace = [1.6, 2.0, 10]\n",
        );
        let mut all: Vec<usize> = (0..3)
            .flat_map(|i| s.indices(Shard { index: i, count: 3 }))
            .collect();
        all.sort();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert!("3/3".parse::<Shard>().is_err());
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
    }

    #[test]
    fn csv_quotes_arrays() {
        assert_eq!(csv_field("[0.01, 0.5]"), "\"[0.01, 0.5]\"");
        assert_eq!(
            split_csv("1,\"[0.01, 0.5]\",ok"),
            vec!["1", "[0.01, 0.5]", "ok"]
        );
    }
}
