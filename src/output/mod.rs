//! Run outputs: log rows (CSV), summary (JSON), plots (PNG), video (MP4/GIF), the run as MCAP
//! (`run.mcap`) and its live view (`live`), and the output folder that holds one run (lock,
//! staging, replacing an earlier run).

use std::path::Path;

pub mod compose;
pub mod draw;
pub mod folder;
pub mod heatmap;
pub mod live;
pub mod log;
pub mod mcap;
pub mod plots;
pub mod summary;
pub mod video;

/// Errors writing outputs.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("plot {path}: {msg}")]
    Plot {
        /// The file.
        path: String,
        /// What went wrong.
        msg: String,
    },
    /// The live view could not be served (the address is in use, not this machine's, or a
    /// channel could not be made).
    #[error("live view on {addr}: {source}")]
    Live {
        /// The address (or the topic of the channel that failed).
        addr: String,
        /// What went wrong.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Another run holds the output folder.
    #[error(
        "{folder} is in use by another run ({holder}); wait for it to end or choose another \
         output folder"
    )]
    Busy {
        /// The output folder.
        folder: String,
        /// What the other run wrote into the lock file (process id, start time, command).
        holder: String,
    },
    /// A symbolic link where a run writes or locks a file or folder inside its output folder
    /// (it would make the run write outside the folder): refused, never followed.
    #[error(
        "{path} is a symbolic link where the run writes; a run does not follow links inside \
         its output folder: remove the link or choose another output folder"
    )]
    Link {
        /// The link.
        path: String,
    },
    /// Something of the wrong kind where a run writes (a folder where its file goes, a file
    /// where its folder goes); refused before any earlier file is replaced.
    #[error(
        "{path} is {found} where the run writes {wanted}; remove it or choose another output \
         folder (the earlier run's files are left as they were)"
    )]
    InTheWay {
        /// The path.
        path: String,
        /// What is there (`a folder`, `a file`).
        found: &'static str,
        /// What the run needs there.
        wanted: &'static str,
    },
}

impl OutputError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

/// Magnitudes from which a number in a CSV file is written with an exponent (`1e16`,
/// `-2.5e300`): below, Rust's plain shortest round-trip form is used, so ordinary values are
/// written exactly as before.
pub const CSV_EXP_ABOVE: f64 = 1e16;

/// Nonzero magnitudes below which a number in a CSV file is written with an exponent
/// (`1e-300`, `5e-324`) instead of hundreds of leading zeros.
pub const CSV_EXP_BELOW: f64 = 1e-30;

/// A number as written in CSV files (`log.csv`, `sweep.csv`): Rust's shortest round-trip
/// form, so a value read back is bit-identical; with an exponent (`1e308`, `1e-300`) when its
/// magnitude is at least [`CSV_EXP_ABOVE`] or below [`CSV_EXP_BELOW`] (the plain form of
/// `1e308` has 309 digits). `NaN`, `inf` and `-inf` are written as such.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsvNum(pub f64);

impl std::fmt::Display for CsvNum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a.is_finite() && a != 0.0 && !(CSV_EXP_BELOW..CSV_EXP_ABOVE).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::CsvNum;

    #[test]
    fn csv_numbers_are_short_and_round_trip() {
        let s = |x: f64| CsvNum(x).to_string();
        // Ordinary values are written as Rust's Display writes them.
        for x in [
            0.0,
            -0.0,
            1.0,
            0.5,
            -3.25,
            1e-7,
            0.1 + 0.2,
            123456.789,
            1e15,
            9.99e15,
            1e-29,
        ] {
            assert_eq!(s(x), format!("{x}"));
        }
        assert_eq!(s(1e308), "1e308");
        assert_eq!(s(-2.5e300), "-2.5e300");
        assert_eq!(s(1e16), "1e16");
        assert_eq!(s(1e-300), "1e-300");
        assert_eq!(s(f64::MIN_POSITIVE / 4.0), "5.562684646268003e-309");
        assert_eq!(s(f64::NAN), "NaN");
        assert_eq!(s(f64::NEG_INFINITY), "-inf");
        for x in [1e308, f64::MAX, 5e-324, 1.2345678901234567e-200, 7e17] {
            assert_eq!(s(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
            assert!(s(x).len() <= 24, "{}", s(x));
        }
    }
}
