//! `summary.json`: the figures of merit of one run.

use serde::Serialize;

use super::log::LogRow;

/// Settling band on |e1_true| and |e2_true|, m.
pub const SETTLE_BAND_M: f64 = 0.02;
/// Settling band on |e3_true|, rad.
pub const SETTLE_BAND_RAD: f64 = 0.02;
/// |slip| above this counts as slipping.
pub const SLIP_THRESHOLD: f64 = 0.05;

/// The summary of a run. Keys are a public contract: later versions add keys, never rename.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed of the run.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration: f64,
    /// Plant model.
    pub plant: String,
    /// Sensor model.
    pub sensors: String,
    /// Controller kind: `smc`, `pid` or `external`.
    pub controller: String,
    /// How the run ended: ok, lost, stalled, left_floor, diverged, controller_failed,
    /// interrupted.
    pub outcome: String,
    /// With `outcome = "controller_failed"`: why (reason, exit status, the offending line,
    /// the last lines of the program's stderr); else null.
    pub controller_failure: Option<crate::control::ControllerFailure>,
    /// First time after which |e1_true|, |e2_true| < 0.02 m and |e3_true| < 0.02 rad hold
    /// until the end, s; `null` if never.
    pub settle_time: Option<f64>,
    /// RMS of e1_true over the run, m.
    pub rms_e1: f64,
    /// RMS of e2_true over the run, m.
    pub rms_e2: f64,
    /// RMS of e3_true over the run, rad.
    pub rms_e3: f64,
    /// Max |e1_true|, m.
    pub max_abs_e1: f64,
    /// Max |e2_true|, m.
    pub max_abs_e2: f64,
    /// Max |e3_true|, rad.
    pub max_abs_e3: f64,
    /// Max |e2_true| from the settle time on, m; `null` if never settled.
    pub max_abs_e2_after_settle: Option<f64>,
    /// Distance of the robot centre from the circle at the end, m.
    pub final_radius_error: f64,
    /// RMS over the run of the robot centre's distance from the circle, m.
    pub rms_radius_error: f64,
    /// Errors (e1_true, e2_true, e3_true) at the end.
    pub final_errors: [f64; 3],
    /// Max |e_i - e_i_true| of the estimate over the run (m, m, rad).
    pub max_estimate_error: [f64; 3],
    /// Simulated time in which no sensor saw the line, s.
    pub time_line_lost: f64,
    /// Simulated time with the wheel command clamped, s.
    pub time_clamped: f64,
    /// Max |slip| of either wheel.
    pub max_slip: f64,
    /// Simulated time with |slip| > 0.05 on either wheel, s.
    pub time_slipping: f64,
    /// Max lateral slip speed of either wheel, m/s (sideways sliding, e.g. on a patch).
    pub max_lateral_slip: f64,
    /// Control ticks per estimator mode, `(mode, count)` in first-use order.
    pub estimate_modes: Vec<(String, usize)>,
    /// Warnings raised during the run (e.g. Assumption 1 not holding at t = 0).
    pub warnings: Vec<String>,
    /// Graphics adapter used (camera sensing only), else `null`.
    pub adapter: Option<serde_json::Value>,
    /// The effective camera model, `sensors.camera` with its preset applied (camera sensing
    /// only), else `null`.
    pub camera: Option<serde_json::Value>,
    /// pixytrack version.
    pub version: String,
    /// Control ticks logged.
    pub ticks: usize,
    /// Physics steps taken.
    pub steps: u64,
    /// Wall-clock time of the run, s.
    pub wall_time: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Motor model of the rapier plant: `ideal` or `dc`; `none` for the kinematic plant
    /// (its wheels follow their commands at once).
    pub motors: String,
    /// Simulated time with either wheel's `dc` driver saturated (duty beyond -1..1 or the
    /// current limit active), s; 0 with ideal motors.
    pub time_saturated: f64,
    /// Largest |winding current| of either `dc` motor at the control ticks, A; `null` with
    /// ideal motors.
    pub max_abs_current: Option<f64>,
    /// RMS over the ticks of the signed distance from the route (`cross_track`), m; for a
    /// circle the route is the circle itself, so this is `rms_radius_error`'s twin.
    pub rms_cross_track: f64,
    /// Max |cross_track| over the ticks, m.
    pub max_cross_track: f64,
    /// Distance gained along the route from the first tick to the last, m (negative when
    /// driving it backwards).
    pub progress: f64,
    /// Whole laps completed: floor(progress / route length) for a closed route; 1 once the
    /// end of an open route is reached, else 0.
    pub laps: u64,
    /// Mean time per completed lap, s: the time the last whole lap was completed, from the
    /// first tick, over `laps`; `null` before the first lap.
    pub time_per_lap: Option<f64>,
    /// Bytes of the controller program's output (`external`, `pixy2`) that did not go into
    /// `controller.log` because it reached `controller.log_limit` (the log's last line says
    /// the same); 0 when nothing was cut and for the built-in controllers.
    pub controller_log_dropped_bytes: u64,
}

/// Figures computed from the rows alone.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Metrics {
    /// See [`Summary::settle_time`].
    pub settle_time: Option<f64>,
    /// RMS of the true errors.
    pub rms: [f64; 3],
    /// Max |true error|.
    pub max_abs: [f64; 3],
    /// See [`Summary::max_abs_e2_after_settle`].
    pub max_abs_e2_after_settle: Option<f64>,
    /// Max |estimate - truth|.
    pub max_estimate_error: [f64; 3],
    /// Time with no sensor seeing the line, s.
    pub time_line_lost: f64,
    /// Time clamped, s.
    pub time_clamped: f64,
    /// Max |slip|.
    pub max_slip: f64,
    /// Time slipping, s.
    pub time_slipping: f64,
    /// Max lateral slip speed, m/s.
    pub max_lateral_slip: f64,
    /// Simulated time with either `dc` driver saturated, s.
    pub time_saturated: f64,
    /// Largest |current| of either `dc` motor, A (`None` without `dc` motors).
    pub max_abs_current: Option<f64>,
    /// Ticks per mode.
    pub modes: Vec<(String, usize)>,
    /// RMS over the ticks of the robot centre's distance from the circle, m (NaN without a
    /// circle).
    pub rms_radius_error: f64,
    /// See [`Summary::rms_cross_track`].
    pub rms_cross_track: f64,
    /// See [`Summary::max_cross_track`].
    pub max_cross_track: f64,
    /// See [`Summary::progress`].
    pub progress: f64,
    /// See [`Summary::laps`].
    pub laps: u64,
    /// See [`Summary::time_per_lap`].
    pub time_per_lap: Option<f64>,
}

/// Whether a row is inside the settling band.
fn settled(r: &LogRow) -> bool {
    r.e_true[0].abs() < SETTLE_BAND_M
        && r.e_true[1].abs() < SETTLE_BAND_M
        && r.e_true[2].abs() < SETTLE_BAND_RAD
}

impl Metrics {
    /// Computes the metrics of a run's rows (one per control tick, `period` s apart).
    pub fn of(rows: &[LogRow], period: f64) -> Self {
        let mut acc = MetricsAcc::new(period);
        for r in rows {
            acc.push(r);
        }
        acc.finish()
    }
}

/// [`Metrics`] computed online, one row at a time, in constant memory: the sums are added in
/// row order, so the result is bit-identical to [`Metrics::of`] on all the rows.
#[derive(Debug, Clone)]
pub struct MetricsAcc {
    period: f64,
    m: Metrics,
    rows: usize,
    /// Time of the row after the last row outside the settling band (`None` while the last
    /// row seen is outside it).
    settle_time: Option<f64>,
    /// Whether any row was outside the settling band.
    ever_unsettled: bool,
    /// Max |e2_true| over the rows from the settle time on.
    e2_after_settle: f64,
    /// Time of the first row.
    first_t: f64,
    /// The last row seen.
    last: Option<LogRow>,
    /// The circle (centre in {G}, radius, m) the radius error is measured against.
    circle: Option<([f64; 2], f64)>,
    /// The route's length (m) and whether it is closed, for progress and laps.
    route: Option<(f64, bool)>,
    /// Route distance of the last row, m.
    last_s: Option<f64>,
    /// Time at which the last whole lap was completed, s.
    lap_done_at: Option<f64>,
}

impl MetricsAcc {
    /// An empty accumulator for rows `period` s apart.
    pub fn new(period: f64) -> Self {
        Self {
            period,
            m: Metrics::default(),
            rows: 0,
            settle_time: None,
            ever_unsettled: false,
            e2_after_settle: 0.0,
            first_t: f64::NAN,
            last: None,
            circle: None,
            route: None,
            last_s: None,
            lap_done_at: None,
        }
    }

    /// The same accumulator, also counting progress and laps along a route of `length` m
    /// (`closed`: a loop).
    pub fn with_route(mut self, length: f64, closed: bool) -> Self {
        self.route = Some((length, closed));
        self
    }

    fn laps_at(&self, progress: f64) -> u64 {
        laps_along(self.route, progress)
    }
}

/// Whole laps in `progress` m along a route of (length m, closed); see [`Summary::laps`].
fn laps_along(route: Option<(f64, bool)>, progress: f64) -> u64 {
    {
        match route {
            Some((l, true)) if l > 0.0 && progress > 0.0 => (progress / l).floor() as u64,
            Some((l, false)) => u64::from(progress >= l - crate::geometry::path::JOIN_TOLERANCE),
            _ => 0,
        }
    }
}

impl MetricsAcc {
    /// An empty accumulator that also measures the distance from the circle of centre
    /// `center` ({G}, m) and radius `radius` (m).
    pub fn for_circle(period: f64, center: [f64; 2], radius: f64) -> Self {
        Self {
            circle: Some((center, radius)),
            ..Self::new(period)
        }
    }

    /// Adds one row.
    pub fn push(&mut self, r: &LogRow) {
        let m = &mut self.m;
        let period = self.period;
        for k in 0..3 {
            m.rms[k] += r.e_true[k] * r.e_true[k];
            m.max_abs[k] = m.max_abs[k].max(r.e_true[k].abs());
            m.max_estimate_error[k] = m.max_estimate_error[k].max((r.e[k] - r.e_true[k]).abs());
        }
        if let Some((c, radius)) = self.circle {
            let d = (r.x - c[0]).hypot(r.y - c[1]) - radius;
            m.rms_radius_error += d * d;
        }
        m.rms_cross_track += r.cross_track * r.cross_track;
        m.max_cross_track = m.max_cross_track.max(r.cross_track.abs());
        if let (Some((l, closed)), Some(s0)) = (self.route, self.last_s) {
            let mut ds = r.route_s - s0;
            if closed {
                if ds > 0.5 * l {
                    ds -= l;
                } else if ds < -0.5 * l {
                    ds += l;
                }
            }
            let before = laps_along(self.route, m.progress);
            m.progress += ds;
            if laps_along(self.route, m.progress) > before {
                self.lap_done_at = Some(r.t);
            }
        }
        self.last_s = Some(r.route_s);
        if r.sensors_valid == 0 {
            m.time_line_lost += period;
        }
        if r.clamped {
            m.time_clamped += period;
        }
        let slip = r.slip[0].abs().max(r.slip[1].abs());
        m.max_slip = m.max_slip.max(slip);
        if slip > SLIP_THRESHOLD {
            m.time_slipping += period;
        }
        m.max_lateral_slip = m
            .max_lateral_slip
            .max(r.lat_slip[0].abs())
            .max(r.lat_slip[1].abs());
        if r.saturated[0] || r.saturated[1] {
            m.time_saturated += period;
        }
        for i in r.current.iter().flatten() {
            m.max_abs_current = Some(m.max_abs_current.unwrap_or(0.0).max(i.abs()));
        }
        match m.modes.iter_mut().find(|(k, _)| k == r.estimate_mode) {
            Some((_, c)) => *c += 1,
            None => m.modes.push((r.estimate_mode.to_string(), 1)),
        }
        // The settle time is the time of the row one past the last row outside the band.
        if self.rows == 0 {
            self.first_t = r.t;
        }
        if settled(r) {
            if self.settle_time.is_none() && self.ever_unsettled {
                self.settle_time = Some(r.t);
                self.e2_after_settle = 0.0;
            }
            self.e2_after_settle = self.e2_after_settle.max(r.e_true[1].abs());
        } else {
            self.ever_unsettled = true;
            self.settle_time = None;
        }
        self.rows += 1;
        self.last = Some(r.clone());
    }

    /// Rows added so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The last row added.
    pub fn last(&self) -> Option<&LogRow> {
        self.last.as_ref()
    }

    /// The metrics of the rows added so far.
    pub fn finish(&self) -> Metrics {
        let mut m = self.m.clone();
        if self.rows == 0 {
            return Metrics::default();
        }
        let n = self.rows as f64;
        for k in 0..3 {
            m.rms[k] = (m.rms[k] / n).sqrt();
        }
        m.rms_cross_track = (m.rms_cross_track / n).sqrt();
        m.laps = self.laps_at(m.progress);
        m.time_per_lap = match (m.laps, self.lap_done_at) {
            (k, Some(t)) if k > 0 => Some((t - self.first_t) / k as f64),
            _ => None,
        };
        m.rms_radius_error = if self.circle.is_some() {
            (m.rms_radius_error / n).sqrt()
        } else {
            f64::NAN
        };
        let settle = if self.ever_unsettled {
            self.settle_time
        } else {
            Some(self.first_t)
        };
        if let Some(t) = settle {
            m.settle_time = Some(t);
            m.max_abs_e2_after_settle = Some(self.e2_after_settle);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, e: [f64; 3]) -> LogRow {
        LogRow {
            e,
            e_true: e,
            ..crate::output::log::test_row(t)
        }
    }

    #[test]
    fn settle_time_is_first_time_staying_in_band() {
        let rows = vec![
            row(0.0, [0.5, 0.0, 0.0]),
            row(1.0, [0.01, 0.0, 0.0]),
            row(2.0, [0.03, 0.0, 0.0]),
            row(3.0, [0.01, 0.015, 0.0]),
            row(4.0, [0.0, 0.01, 0.0]),
        ];
        let m = Metrics::of(&rows, 1.0);
        assert_eq!(m.settle_time, Some(3.0));
        assert_eq!(m.max_abs_e2_after_settle, Some(0.015));
        assert_eq!(m.max_abs[0], 0.5);
    }

    #[test]
    fn rms_radius_error_is_the_distance_from_the_circle() {
        // Centre (3, 4), R = 4: the origin is 1 m outside, (3, 1) is 1 m inside.
        let mut acc = MetricsAcc::for_circle(1.0, [3.0, 4.0], 4.0);
        acc.push(&row(0.0, [0.0; 3]));
        acc.push(&LogRow {
            x: 3.0,
            y: 1.0,
            ..row(1.0, [0.0; 3])
        });
        acc.push(&LogRow {
            x: 3.0,
            y: 8.0,
            ..row(2.0, [0.0; 3])
        });
        let m = acc.finish();
        assert!((m.rms_radius_error - (2.0f64 / 3.0).sqrt()).abs() < 1e-15);
        // Without a circle there is nothing to measure.
        assert!(Metrics::of(&[row(0.0, [0.0; 3])], 1.0)
            .rms_radius_error
            .is_nan());
    }

    /// The batch computation the online one replaced, kept as the oracle.
    fn batch_settle(rows: &[LogRow]) -> (Option<f64>, Option<f64>) {
        let idx = match rows.iter().rposition(|r| !settled(r)) {
            None => Some(0),
            Some(i) if i + 1 < rows.len() => Some(i + 1),
            Some(_) => None,
        };
        match idx {
            Some(i) => (
                Some(rows[i].t),
                Some(
                    rows[i..]
                        .iter()
                        .map(|r| r.e_true[1].abs())
                        .fold(0.0, f64::max),
                ),
            ),
            None => (None, None),
        }
    }

    #[test]
    fn online_settle_time_and_rms_equal_the_batch_ones() {
        // A deterministic walk in and out of the band, with NaNs.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..200 {
            let n = 1 + case % 37;
            let rows: Vec<LogRow> = (0..n)
                .map(|k| {
                    let mut e = [0.0; 3];
                    for x in &mut e {
                        let u = next();
                        *x = if u < 0.02 {
                            f64::NAN
                        } else {
                            (next() - 0.5) * 0.06 * u
                        };
                    }
                    row(k as f64 * 0.1, e)
                })
                .collect();
            let m = Metrics::of(&rows, 0.1);
            let (t, e2) = batch_settle(&rows);
            assert_eq!(
                m.settle_time.map(f64::to_bits),
                t.map(f64::to_bits),
                "{case}"
            );
            assert_eq!(
                m.max_abs_e2_after_settle.map(f64::to_bits),
                e2.map(f64::to_bits),
                "{case}"
            );
            for k in 0..3 {
                let sum: f64 = rows.iter().map(|r| r.e_true[k] * r.e_true[k]).sum();
                let rms = (sum / rows.len() as f64).sqrt();
                assert_eq!(m.rms[k].to_bits(), rms.to_bits(), "{case}");
            }
        }
    }

    #[test]
    fn never_settled_is_none() {
        let rows = vec![row(0.0, [0.0; 3]), row(1.0, [0.0, 0.0, 0.5])];
        let m = Metrics::of(&rows, 1.0);
        assert_eq!(m.settle_time, None);
        assert_eq!(m.max_abs_e2_after_settle, None);
        let rows = vec![row(0.0, [0.0; 3]), row(1.0, [0.0; 3])];
        assert_eq!(Metrics::of(&rows, 1.0).settle_time, Some(0.0));
    }
}
