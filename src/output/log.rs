//! `log.csv`: one row per control update, SI units, angles in rad.
//!
//! The first line is the header. Numbers are written in Rust's shortest round-trip form, so
//! a value read back is bit-identical and the same run gives a byte-identical file (with an
//! exponent for huge and tiny magnitudes, see [`CsvNum`]). Missing
//! values (a sensor that sees nothing, a fit that was not made) are empty cells. Rows are
//! written whole, so a run that is interrupted leaves a readable file.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use serde::Serialize;

use super::{CsvNum, OutputError};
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
    /// Ground-truth height of the 3D robot frame above its rest height, m (0 for the
    /// kinematic plant; see `PlantState::chassis`).
    pub z: f64,
    /// Ground-truth chassis roll about x_R, rad (positive: left side up).
    pub roll: f64,
    /// Ground-truth chassis pitch about y_R, rad (positive: nose down).
    pub pitch: f64,
    /// `dc` motors: PWM duty of each driver (right, left), -1..1; empty otherwise.
    pub duty: [Option<f64>; 2],
    /// `dc` motors: winding current (right, left), A; empty otherwise.
    pub current: [Option<f64>; 2],
    /// `dc` motors: torque on each wheel (right, left), N m; empty otherwise.
    pub torque: [Option<f64>; 2],
    /// `dc` motors: whether each driver is saturated (duty or current limit).
    pub saturated: [bool; 2],
    /// The yaw-rate gyro's reading, rad/s.
    pub gyro: f64,
    /// Distance along the route of the nearest route point, m (column `s`; the circle's
    /// route starts at its lowest point, see `geometry::path::Route::circle`).
    pub route_s: f64,
    /// Signed distance of the robot centre from the route, m, positive to the left of the
    /// direction of travel.
    pub cross_track: f64,
    /// The route's direction at the nearest point minus the heading, rad, in (-pi, pi].
    pub heading_error: f64,
    /// The route's curvature at the nearest point, 1/m (positive turning left).
    pub curvature: f64,
    /// The controller's extra values, in the order of its columns `ext_<name>` (after every
    /// built-in column; NaN is an empty cell).
    pub ext: Vec<f64>,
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
    // Appended later: the chassis' 3D attitude.
    c.extend(["z", "roll", "pitch"].map(String::from));
    // Then the motors' drivers and the gyro.
    c.extend(
        [
            "duty_right",
            "duty_left",
            "current_right",
            "current_left",
            "torque_right",
            "torque_left",
            "saturated_right",
            "saturated_left",
            "gyro",
        ]
        .map(String::from),
    );
    // Then the errors against the route (any track shape).
    c.extend(["s", "cross_track", "heading_error", "curvature"].map(String::from));
    c
}

impl LogRow {
    /// Appends the row as one CSV line (with the newline).
    pub fn write_csv(&self, out: &mut String) {
        let mut f = |x: f64| {
            let _ = write!(out, "{},", CsvNum(x));
        };
        for x in [self.t, self.x, self.y, self.theta, self.x_cam, self.y_cam] {
            f(x);
        }
        for x in self.e.iter().chain(&self.e_true) {
            f(*x);
        }
        // Controllers without sliding variables leave s empty.
        for x in self.s {
            if x.is_nan() {
                out.push(',');
            } else {
                let _ = write!(out, "{},", CsvNum(x));
            }
        }
        let mut f = |x: f64| {
            let _ = write!(out, "{},", CsvNum(x));
        };
        for x in [self.v, self.w, self.w_cmd[0], self.w_cmd[1]] {
            f(x);
        }
        let _ = write!(out, "{},", u8::from(self.clamped));
        let mut f = |x: f64| {
            let _ = write!(out, "{},", CsvNum(x));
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
            let _ = write!(out, "{},", CsvNum(*x));
        }
        match self.radius_fit {
            Some(r) => {
                let _ = write!(out, "{},", CsvNum(r));
            }
            None => out.push(','),
        }
        let _ = write!(out, "{},{}", self.sensors_valid, self.estimate_mode);
        for s in &self.segments {
            match s {
                Some(s) => {
                    let _ = write!(
                        out,
                        ",{},{},{},{},1",
                        CsvNum(s.a[0]),
                        CsvNum(s.a[1]),
                        CsvNum(s.b[0]),
                        CsvNum(s.b[1])
                    );
                }
                None => out.push_str(",,,,,0"),
            }
        }
        for x in [self.z, self.roll, self.pitch] {
            let _ = write!(out, ",{}", CsvNum(x));
        }
        for x in self.duty.iter().chain(&self.current).chain(&self.torque) {
            match x {
                Some(x) => {
                    let _ = write!(out, ",{}", CsvNum(*x));
                }
                None => out.push(','),
            }
        }
        let _ = write!(
            out,
            ",{},{},{}",
            u8::from(self.saturated[0]),
            u8::from(self.saturated[1]),
            CsvNum(self.gyro)
        );
        for x in [
            self.route_s,
            self.cross_track,
            self.heading_error,
            self.curvature,
        ] {
            let _ = write!(out, ",{}", CsvNum(x));
        }
        for x in &self.ext {
            if x.is_nan() {
                out.push(',');
            } else {
                let _ = write!(out, ",{}", CsvNum(*x));
            }
        }
        out.push('\n');
    }
}

/// Streams rows to `log.csv` as they are made: rows go through a buffer that is flushed at
/// least once a simulated second (and when it fills), so a run never holds its log in memory
/// and a killed run leaves every second written before it.
pub struct CsvLog {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    /// Extra columns (`ext_<name>`), set before the first row; the header is written with
    /// the first row (or at the end).
    ext: Vec<String>,
    header_written: bool,
    line: String,
    /// Simulated time at or after which the next row flushes the buffer, s.
    next_flush: f64,
}

impl CsvLog {
    /// Creates the file; the header is written with the first row.
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        let file = std::fs::File::create(path).map_err(|e| OutputError::io(path, e))?;
        let out = std::io::BufWriter::with_capacity(1 << 16, file);
        Ok(Self {
            path: path.to_path_buf(),
            out,
            ext: Vec::new(),
            header_written: false,
            line: String::with_capacity(512),
            next_flush: 1.0,
        })
    }

    /// Names the controller's extra columns (written as `ext_<name>` after the built-in
    /// ones); only before the first row.
    pub fn set_ext_columns(&mut self, names: &[String]) {
        if !self.header_written {
            self.ext = names.to_vec();
        }
    }

    fn write_header(&mut self) -> Result<(), OutputError> {
        if self.header_written {
            return Ok(());
        }
        self.header_written = true;
        let mut cols = columns();
        cols.extend(self.ext.iter().map(|n| format!("ext_{n}")));
        let header = cols.join(",") + "\n";
        self.out
            .write_all(header.as_bytes())
            .map_err(|e| OutputError::io(&self.path, e))?;
        // The header reaches the disk at once, so even a run killed in its first second
        // leaves a file with its columns.
        self.out.flush().map_err(|e| OutputError::io(&self.path, e))
    }

    /// Appends one row; flushes when the row reaches the next whole simulated second.
    pub fn push(&mut self, row: &LogRow) -> Result<(), OutputError> {
        self.write_header()?;
        self.line.clear();
        row.write_csv(&mut self.line);
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|e| OutputError::io(&self.path, e))?;
        // A NaN time flushes too.
        if row.t >= self.next_flush || row.t.is_nan() {
            self.out
                .flush()
                .map_err(|e| OutputError::io(&self.path, e))?;
            self.next_flush = if row.t.is_finite() {
                row.t.floor() + 1.0
            } else {
                f64::INFINITY
            };
        }
        Ok(())
    }

    /// Flushes and closes the file.
    pub fn finish(mut self) -> Result<(), OutputError> {
        self.write_header()?;
        self.out.flush().map_err(|e| OutputError::io(&self.path, e))
    }
}

/// A row at time `t` (s) of a robot at rest at the origin, all three sensors valid, for the
/// unit tests of the output stages.
#[cfg(test)]
pub(crate) fn test_row(t: f64) -> LogRow {
    LogRow {
        t,
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        x_cam: 0.0,
        y_cam: 0.0,
        e: [0.0; 3],
        e_true: [0.0; 3],
        s: [0.0; 3],
        v: 0.0,
        w: 0.0,
        w_cmd: [0.0; 2],
        clamped: false,
        w_meas: [0.0; 2],
        v_true: 0.0,
        w_true: 0.0,
        slip: [0.0; 2],
        lat_slip: [0.0; 2],
        mu: [0.8; 2],
        encoder: [0; 2],
        odo: [0.0; 3],
        center_r: [0.0; 2],
        radius_fit: None,
        sensors_valid: 7,
        estimate_mode: "truth",
        segments: [None, None, None],
        z: 0.0,
        roll: 0.0,
        pitch: 0.0,
        duty: [None; 2],
        current: [None; 2],
        torque: [None; 2],
        saturated: [false; 2],
        gyro: 0.0,
        route_s: 0.0,
        cross_track: 0.0,
        heading_error: 0.0,
        curvature: 0.0,
        ext: Vec::new(),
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
            z: 0.001,
            roll: -0.02,
            pitch: 0.03,
            duty: [Some(0.5), Some(-1.0)],
            current: [Some(2.0), None],
            torque: [Some(1.5), Some(-0.25)],
            saturated: [false, true],
            gyro: 0.125,
            route_s: 1.5,
            cross_track: -0.25,
            heading_error: 0.0625,
            curvature: 2.0,
            ext: Vec::new(),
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
        assert_eq!(cells[idx("z")], "0.001");
        assert_eq!(cells[idx("roll")], "-0.02");
        assert_eq!(cells[idx("pitch")], "0.03");
        assert_eq!(cells[idx("duty_left")], "-1");
        assert_eq!(cells[idx("current_left")], "");
        assert_eq!(cells[idx("torque_left")], "-0.25");
        assert_eq!(cells[idx("saturated_right")], "0");
        assert_eq!(cells[idx("saturated_left")], "1");
        assert_eq!(cells[idx("s")], "1.5");
        assert_eq!(cells[idx("cross_track")], "-0.25");
        assert_eq!(cells[idx("heading_error")], "0.0625");
        assert_eq!(cells[idx("curvature")], "2");
        // The route columns come after every earlier column (appended, never reordered).
        assert_eq!(idx("s"), idx("gyro") + 1);
        assert_eq!(cells[idx("gyro")], "0.125");
        // Huge values are written with an exponent, not as 309 digits.
        let mut big = row.clone();
        big.v = 1e308;
        big.w = -2.5e-300;
        let mut s = String::new();
        big.write_csv(&mut s);
        let cells: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(cells[idx("v")], "1e308");
        assert_eq!(cells[idx("w")], "-2.5e-300");
        assert!(s.len() < 460, "{s}");
    }

    #[test]
    fn the_log_is_flushed_every_simulated_second() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.csv");
        let mut log = CsvLog::create(&path).unwrap();
        let row = test_row;
        let lines = || std::fs::read_to_string(&path).unwrap().lines().count();
        // A 2 Hz log: the row at t = 1 s flushes the three rows so far.
        for k in 0..3 {
            log.push(&row(k as f64 * 0.5)).unwrap();
        }
        assert_eq!(lines(), 4);
        log.push(&row(1.5)).unwrap();
        assert_eq!(lines(), 4);
        log.push(&row(2.0)).unwrap();
        assert_eq!(lines(), 6);
        log.finish().unwrap();
    }
}
