//! Sweeps: a grid or a Monte Carlo set of runs over any scenario keys (the `--set` paths),
//! run in parallel, sharded across machines, merged back.
//!
//! Every run is reproducible from (sweep file, run index): its overrides come from the grid
//! position, or from a random stream seeded with (sweep seed, index), never from the order in
//! which runs happen to finish. `sweep.csv` holds one row per run, sorted by index, with no
//! wall-clock values, so a sweep run whole and the merge of its shards give the same bytes.
//!
//! Only a malformed sweep file stops a sweep, before any run starts. Whatever goes wrong with
//! one run (an override path its scenario does not have, a value out of range, a failure or
//! a panic while it runs) is that run's `error` row, and the other runs go on.
//!
//! Files: this one (the sweep file and its runs), `text.rs` (values and numbers as text),
//! `table.rs` (the columns of `sweep.csv`), `exec.rs` (running), `shard.rs` (result folders,
//! merge).

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Scenario};

mod exec;
pub mod severity;
mod shard;
mod table;
mod text;

pub use exec::{error_text, run_indices, run_one, Workers};
pub use shard::{finished_rows, merge, write_outputs, write_resumed, ShardInfo};
pub use table::{header as csv_header, Column, RunOutcome, RunRow, Table, COLUMNS};
pub use text::number as format_number;
use text::{toml_float, toml_value};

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
    /// The sweep file is too large, a device, or not text.
    #[error(transparent)]
    Input(crate::input::InputError),
    /// The sweep file is not valid.
    #[error("{file}: {msg}")]
    Invalid {
        /// The sweep file.
        file: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A run's scenario is not valid (that run's `error` row, never a stopped sweep).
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
    /// A `sweep.csv` that cannot be written or read back.
    #[error("{file}: not a sweep table")]
    Csv {
        /// The file.
        file: String,
        /// What the CSV reader or writer said.
        #[source]
        source: csv::Error,
    },
    /// The worker threads could not be started.
    #[error("cannot start {threads} worker threads")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// What the thread pool said.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
    /// A plot could not be drawn.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

/// The most runs a sweep may have.
pub const MAX_RUNS: usize = 10_000_000;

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
    #[serde(default, deserialize_with = "two_keys")]
    pub plot: Option<[String; 2]>,
    /// A swept key whose values are a fault's severity, listed mild to severe: the sweep
    /// also writes severity curves (success rate against it, the other keys pooled) and the
    /// severity at which the success rate falls below one half ([`severity`]). Grid only.
    pub severity: Option<String>,
    /// With `severity`: a swept key giving one curve per value (e.g. `estimator.heading`).
    pub group: Option<String>,
    /// The swept keys.
    #[serde(default, rename = "param")]
    pub params: Vec<Param>,
}

/// `plot = ["a", "b"]`: exactly two keys (a fixed-size array would take the first two of
/// three and drop the rest silently).
fn two_keys<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[String; 2]>, D::Error> {
    let keys: Vec<String> = Vec::deserialize(d)?;
    match <[String; 2]>::try_from(keys) {
        Ok(pair) => Ok(Some(pair)),
        Err(keys) => Err(serde::de::Error::invalid_length(
            keys.len(),
            &"two swept keys, the heatmaps' axes: plot = [\"a\", \"b\"]",
        )),
    }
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
    /// Reads and validates a sweep file. Its runs' scenarios are built as each run starts: a
    /// run that cannot be made is an `error` row, not a refused sweep.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        // Capped as scenario files are: a device or a huge file is refused, never read whole.
        let text = crate::input::read_to_string_capped(
            path,
            crate::input::MAX_SCENARIO_BYTES,
            "a sweep file",
        )
        .map_err(|e| match e {
            crate::input::InputError::Io { source, .. } => io_err(path, source),
            other => SweepError::Input(other),
        })?;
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
        for (i, p) in file.params.iter().enumerate() {
            if let Some(j) = file.params[..i].iter().position(|q| q.key == p.key) {
                return Err(invalid(format!(
                    "param[{i}] ({}): the key is already swept by param[{j}]; give each key \
                     once, with all its values in one [[param]]",
                    p.key
                )));
            }
        }
        if let Some(keys) = &file.plot {
            for k in keys {
                if !file.params.iter().any(|p| &p.key == k) {
                    return Err(invalid(format!("key `plot`: `{k}` is not a swept key")));
                }
            }
        }
        for (name, key) in [("severity", &file.severity), ("group", &file.group)] {
            if let Some(k) = key {
                if !file.params.iter().any(|p| &p.key == k) {
                    return Err(invalid(format!("key `{name}`: `{k}` is not a swept key")));
                }
            }
        }
        if let (Some(g), Some(sev)) = (&file.group, &file.severity) {
            if g == sev {
                return Err(invalid(format!(
                    "key `group`: `{g}` is the severity key too; group by another swept key \
                     (one severity curve per value of it)"
                )));
            }
        }
        if file.group.is_some() && file.severity.is_none() {
            return Err(invalid(
                "key `group`: only with `severity` (one severity curve per group value)".into(),
            ));
        }
        if file.severity.is_some() && file.mode == SweepMode::Random {
            return Err(invalid(
                "key `severity`: severity curves need mode = \"grid\" (values listed mild to severe)"
                    .into(),
            ));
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
        if total > MAX_RUNS {
            return Err(invalid(format!("{total} runs is more than 10^7")));
        }
        for s in &file.set {
            if s.split_once('=').is_none_or(|(k, _)| k.trim().is_empty()) {
                return Err(invalid(format!(
                    "key `set`: `{s}` is not key.path=value, e.g. \"duration=30\""
                )));
            }
        }
        let sweep = Self {
            file,
            path: path.to_path_buf(),
            fingerprint: fingerprint(text),
            total,
        };
        // The scenario must exist; whether each run's overrides fit it and give valid values
        // is that run's business: a run that cannot be made is an `error` row, never a
        // stopped sweep.
        if let Some(msg) = sweep.missing_scenario() {
            return Err(invalid(format!("key `scenario`: {msg}")));
        }
        Ok(sweep)
    }

    /// Why the sweep's `scenario` names neither a file nor a built-in scenario, if it does not.
    fn missing_scenario(&self) -> Option<String> {
        let arg = &self.file.scenario;
        if self.scenario_file().exists() || Path::new(arg).exists() {
            return None;
        }
        match Scenario::builtin(arg, &[]) {
            Err(e @ ConfigError::UnknownBuiltin(_)) => Some(format!(
                "no file {} (paths are relative to the sweep file) and {e}",
                self.scenario_file().display()
            )),
            _ => None,
        }
    }

    /// The sweep's `scenario` as a path relative to the sweep file.
    fn scenario_file(&self) -> PathBuf {
        let base = self.path.parent().unwrap_or(Path::new("."));
        base.join(&self.file.scenario)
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
        let arg = &self.file.scenario;
        let candidate = self.scenario_file();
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
        (Some(v), _) => toml_value(&v[i]),
        (None, Some([a, b, n])) => {
            let x = if n <= 1.0 {
                a
            } else {
                a + (b - a) * i as f64 / (n - 1.0)
            };
            toml_float(x)
        }
        _ => String::new(),
    }
}

fn draw(p: &Param, rng: &mut ChaCha8Rng) -> String {
    if let Some(v) = &p.values {
        return toml_value(&v[rng.gen_range(0..v.len())]);
    }
    if let Some([a, b]) = p.uniform {
        return toml_float(if a == b { a } else { rng.gen_range(a..b) });
    }
    if let Some([m, s]) = p.normal {
        let n = Normal::new(m, s).unwrap_or_else(|_| Normal::new(m, 0.0).expect("sd 0"));
        return toml_float(n.sample(rng));
    }
    String::new()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::RunOptions;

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
            "scenario = \"nowhere.toml\"\n[[param]]\nkey = \"track.radius\"\nvalues = [1.0]\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("key `scenario`") && e.to_string().contains("nowhere.toml"),
            "{e}"
        );
        let e = Sweep::parse(
            "scenario = \"paper-fig5\"\nset = [\"duration\"]\n[[param]]\nkey = \"floor.mu\"\nvalues = [0.1]\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("key `set`: `duration`"), "{e}");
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
    fn a_key_swept_twice_a_group_equal_to_severity_and_three_plot_keys_are_refused() {
        let two = "[[param]]\nkey = \"floor.mu\"\nvalues = [0.1, 0.2]\n\
                   [[param]]\nkey = \"robot.start.x\"\nvalues = [1.9]\n";
        for (text, want) in [
            (
                format!("scenario = \"paper-fig5\"\n{two}[[param]]\nkey = \"floor.mu\"\nvalues = [0.3]\n"),
                "param[2] (floor.mu): the key is already swept by param[0]",
            ),
            (
                format!("scenario = \"paper-fig5\"\nseverity = \"floor.mu\"\ngroup = \"floor.mu\"\n{two}"),
                "key `group`: `floor.mu` is the severity key too",
            ),
            (
                format!("scenario = \"paper-fig5\"\nplot = [\"floor.mu\", \"robot.start.x\", \"floor.mu\"]\n{two}"),
                "key `plot`: invalid length 3, expected two swept keys",
            ),
            (
                format!("scenario = \"paper-fig5\"\nplot = [\"floor.mu\"]\n{two}"),
                "key `plot`: invalid length 1",
            ),
        ] {
            let e = Sweep::parse(&text, Path::new("s.toml")).unwrap_err().to_string();
            assert!(e.starts_with("s.toml: ") && e.contains(want), "{e}");
        }
        let ok = sweep(&format!(
            "scenario = \"paper-fig5\"\nplot = [\"robot.start.x\", \"floor.mu\"]\n{two}"
        ));
        assert_eq!(
            ok.file.plot,
            Some(["robot.start.x".to_string(), "floor.mu".to_string()])
        );
    }

    #[test]
    fn a_sweep_file_over_the_size_cap_is_refused_unread() {
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.toml");
        let line = "# padding\n".repeat(1000);
        let text = line.repeat((crate::input::MAX_SCENARIO_BYTES as usize) / line.len() + 1);
        std::fs::write(&big, text).unwrap();
        let e = Sweep::load(&big).unwrap_err();
        assert!(matches!(e, SweepError::Input(_)), "{e:?}");
        assert!(e.to_string().contains("the limit for a sweep file"), "{e}");
    }

    #[test]
    fn a_run_that_cannot_be_made_is_an_error_row() {
        // Neither a value out of range nor an override path missing from the scenario stops
        // the sweep: each is that run's row, and the other runs go on.
        let quick =
            "set = [\"duration=0.2\", \"sensors.model=truth\", \"plant.model=kinematic\"]\n";
        let s = sweep(&format!(
            "scenario = \"paper-fig5\"\n{quick}[[param]]\nkey = \"track.radius\"\nvalues = [1.0, -1.0]\n"
        ));
        let ok = run_one(&s, 0, &RunOptions::in_memory());
        assert_eq!(
            ok.outcome,
            RunOutcome::Ended(crate::sim::Outcome::Ok),
            "{ok:?}"
        );
        let bad = run_one(&s, 1, &RunOptions::in_memory());
        assert_eq!(bad.outcome, RunOutcome::Error);
        assert!(
            bad.error.starts_with("run 1: ") && bad.error.contains("track.radius"),
            "{}",
            bad.error
        );
        let s = sweep(&format!(
            "scenario = \"paper-fig5\"\n{quick}[[param]]\nkey = \"floor.zones[0].mu\"\nvalues = [0.3]\n"
        ));
        let missing = run_one(&s, 0, &RunOptions::in_memory());
        assert_eq!(missing.outcome, RunOutcome::Error);
        assert!(missing.error.contains("floor.zones"), "{}", missing.error);
    }

    #[test]
    fn swept_values_keep_huge_floats_short() {
        let s = sweep(
            "scenario = \"paper-fig5\"\n[[param]]\nkey = \"controller.gains\"\nvalues = [[1e308, 0.2, 1.0]]\n\
             [[param]]\nkey = \"robot.start.x\"\nvalues = [1.9]\n",
        );
        let v = s.spec(0).values;
        assert_eq!(v, vec!["[1e308, 0.2, 1.0]", "1.9"]);
        let back: toml::Table = format!("v = {}", v[0]).parse().unwrap();
        assert_eq!(back["v"][0].as_float(), Some(1e308));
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
}
