//! `log.csv`: one row per control update, SI units, angles in rad.
//!
//! The first line is the header. Numbers are written in Rust's shortest round-trip form, so
//! a value read back is bit-identical and the same run gives a byte-identical file. Missing
//! values (a sensor that sees nothing, a fit that was not made) are empty cells. Rows are
//! written whole, so a run that is interrupted leaves a readable file.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::estimate::Segment;

/// One control tick. Index 0 of wheel pairs is the right wheel, 1 the left.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogRow {
    /// Simulated time, s.
    pub t: f64,
    /// Ground-truth robot centre in {G}, m, and heading, rad.
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// See `x`.
    pub theta: f64,
    /// Ground-truth tracking point O_cam = (0, R) in {R}, in {G}, m.
    pub x_cam: f64,
    /// See `x_cam`.
    pub y_cam: f64,
    /// Errors the controller used (estimated), m, m, rad.
    pub e: [f64; 3],
    /// Errors from the ground-truth pose, m, m, rad.
    pub e_true: [f64; 3],
    /// Sliding variables of eq (14).
    pub s: [f64; 3],
    /// SMC output: linear velocity, m/s.
    pub v: f64,
    /// SMC output: angular velocity, rad/s.
    pub w: f64,
    /// Commanded wheel speeds after the limit (right, left), rad/s.
    pub w_cmd: [f64; 2],
    /// Whether the command was clamped to the wheel-speed limit.
    pub clamped: bool,
    /// Measured wheel speeds (right, left), rad/s.
    pub w_meas: [f64; 2],
    /// Ground-truth forward speed, m/s.
    pub v_true: f64,
    /// Ground-truth yaw rate, rad/s.
    pub w_true: f64,
    /// Longitudinal slip ratio (right, left).
    pub slip: [f64; 2],
    /// Lateral slip speed (right, left), m/s.
    pub lat_slip: [f64; 2],
    /// Friction coefficient under each wheel (right, left).
    pub mu: [f64; 2],
    /// Encoder counts (right, left).
    pub encoder: [i64; 2],
    /// Dead-reckoned pose: x, y in m, theta in rad.
    pub odo: [f64; 3],
    /// Estimated circle centre in {R}, m.
    pub center_r: [f64; 2],
    /// Radius of the three-point fit, m.
    pub radius_fit: Option<f64>,
    /// Bit i set when sensor i + 1 saw the line.
    pub sensors_valid: u8,
    /// Estimator case: truth, three, two, one, hold.
    pub estimate_mode: &'static str,
    /// Per sensor: tail A -> (x0, y0), head B -> (x1, y1) in {Ci}, m.
    pub segments: [Option<Segment>; 3],
}

/// Column names, in file order.
pub fn columns() -> Vec<String> {
    let mut c: Vec<String> = [
        "t",
        "x",
        "y",
        "theta",
        "x_cam",
        "y_cam",
        "e1",
        "e2",
        "e3",
        "e1_true",
        "e2_true",
        "e3_true",
        "s1",
        "s2",
        "s3",
        "v",
        "w",
        "w_right",
        "w_left",
        "clamped",
        "w_right_meas",
        "w_left_meas",
        "v_true",
        "w_true",
        "slip_right",
        "slip_left",
        "lat_slip_right",
        "lat_slip_left",
        "mu_right",
        "mu_left",
        "enc_right",
        "enc_left",
        "x_odo",
        "y_odo",
        "theta_odo",
        "x_line",
        "y_line",
        "radius_fit",
        "sensors_valid",
        "estimate_mode",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for i in 1..=3 {
        for k in ["x0", "y0", "x1", "y1", "valid"] {
            c.push(format!("c{i}_{k}"));
        }
    }
    c
}

impl LogRow {
    /// Appends the row as one CSV line (with the newline).
    pub fn write_csv(&self, out: &mut String) {
        let mut f = |x: f64| {
            let _ = write!(out, "{x},");
        };
        for x in [self.t, self.x, self.y, self.theta, self.x_cam, self.y_cam] {
            f(x);
        }
        for x in self.e.iter().chain(&self.e_true).chain(&self.s) {
            f(*x);
        }
        for x in [self.v, self.w, self.w_cmd[0], self.w_cmd[1]] {
            f(x);
        }
        let _ = write!(out, "{},", u8::from(self.clamped));
        let mut f = |x: f64| {
            let _ = write!(out, "{x},");
        };
        for x in [
            self.w_meas[0],
            self.w_meas[1],
            self.v_true,
            self.w_true,
            self.slip[0],
            self.slip[1],
            self.lat_slip[0],
            self.lat_slip[1],
            self.mu[0],
            self.mu[1],
        ] {
            f(x);
        }
        let _ = write!(out, "{},{},", self.encoder[0], self.encoder[1]);
        for x in self.odo.iter().chain(&self.center_r) {
            let _ = write!(out, "{x},");
        }
        match self.radius_fit {
            Some(r) => {
                let _ = write!(out, "{r},");
            }
            None => out.push(','),
        }
        let _ = write!(out, "{},{}", self.sensors_valid, self.estimate_mode);
        for s in &self.segments {
            match s {
                Some(s) => {
                    let _ = write!(out, ",{},{},{},{},1", s.a[0], s.a[1], s.b[0], s.b[1]);
                }
                None => out.push_str(",,,,,0"),
            }
        }
        out.push('\n');
    }
}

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

/// Streams rows to `log.csv`, flushing about once a simulated second.
pub struct CsvLog {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    line: String,
    rows: usize,
}

impl CsvLog {
    /// Creates the file and writes the header.
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        let file = std::fs::File::create(path).map_err(|e| OutputError::io(path, e))?;
        let mut out = std::io::BufWriter::with_capacity(1 << 16, file);
        let header = columns().join(",") + "\n";
        out.write_all(header.as_bytes())
            .map_err(|e| OutputError::io(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            line: String::with_capacity(512),
            rows: 0,
        })
    }

    /// Appends one row.
    pub fn push(&mut self, row: &LogRow) -> Result<(), OutputError> {
        self.line.clear();
        row.write_csv(&mut self.line);
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|e| OutputError::io(&self.path, e))?;
        self.rows += 1;
        if self.rows % 60 == 0 {
            self.out
                .flush()
                .map_err(|e| OutputError::io(&self.path, e))?;
        }
        Ok(())
    }

    /// Flushes and closes the file.
    pub fn finish(mut self) -> Result<(), OutputError> {
        self.out.flush().map_err(|e| OutputError::io(&self.path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_has_one_value_per_column() {
        let row = LogRow {
            t: 0.5,
            x: 1.0,
            y: 2.0,
            theta: 0.1,
            x_cam: 0.0,
            y_cam: 0.0,
            e: [0.1, 0.2, 0.3],
            e_true: [0.1, 0.2, 0.3],
            s: [0.0; 3],
            v: 1.0,
            w: 1.0,
            w_cmd: [1.0, 2.0],
            clamped: true,
            w_meas: [1.0, 2.0],
            v_true: 1.0,
            w_true: 1.0,
            slip: [0.0; 2],
            lat_slip: [0.0; 2],
            mu: [0.8; 2],
            encoder: [3, -4],
            odo: [1.0, 2.0, 0.1],
            center_r: [0.0, 1.0],
            radius_fit: None,
            sensors_valid: 5,
            estimate_mode: "two",
            segments: [
                Some(Segment::from_ends([0.1, 0.3], [0.2, 0.0])),
                None,
                Some(Segment::from_ends([0.1, 0.3], [0.2, 0.0])),
            ],
        };
        let mut s = String::new();
        row.write_csv(&mut s);
        assert!(s.ends_with('\n'));
        let cells: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(cells.len(), columns().len(), "{s}");
        let idx = |name: &str| columns().iter().position(|c| c == name).unwrap();
        assert_eq!(cells[idx("clamped")], "1");
        assert_eq!(cells[idx("enc_left")], "-4");
        assert_eq!(cells[idx("radius_fit")], "");
        assert_eq!(cells[idx("c2_valid")], "0");
        assert_eq!(cells[idx("c3_y0")], "0.3");
        assert_eq!(cells[idx("estimate_mode")], "two");
    }
}
