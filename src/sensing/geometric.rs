//! `geometric` sensing: what three ideal Pixy2s would report, then the paper's estimator.
//!
//! Each camera looks straight down, so its image is a scaled, mirrored copy of its ground
//! footprint (w x l); the painted line's centreline is intersected with the footprint
//! rectangle in the sensor frame {Ci}, the arc that reaches lowest in the image is the one
//! the Pixy2 would pick as its main vector (tail A = its lower end, head B = the other end),
//! and C is the midpoint of A and B, as the camera reports it.
//!
//! On a `path` track the route (not every painted subpath) is what the ideal sensors see:
//! the stretch of it within [`PATH_VIEW_WINDOW`] of the robot's own place on the route
//! (followed from tick to tick, so a crossing or a fork never switches branches), sampled
//! every [`PATH_SAMPLE_STEP`] and clipped to each footprint with the crossing points found
//! by bisection. An ideal sensor that follows the route is an idealisation: forks are taken
//! as the route says, without barcodes or turn requests (those need `camera` sensing).

use super::{Reading, Sensing, SensingError};
use crate::config::Scenario;
use crate::estimate::{Estimator, Segment};
use crate::faults::FaultSet;
use crate::geometry::path::{Route, TRACK_WINDOW};
use crate::geometry::{Pose, SensorRig};
use crate::plant::PlantState;
use crate::vision::{Features, Vector};

/// Ideal Pixy2 segments fed to the paper's estimator.
#[derive(Debug, Clone)]
pub struct GeometricSensing {
    rig: SensorRig,
    center: [f64; 2],
    radius: f64,
    min_len: f64,
    estimator: Estimator,
    faults: FaultSet,
    /// A `path` track's route, and the robot's last distance along it (m).
    route: Option<(Route, std::cell::Cell<Option<f64>>)>,
}

/// How far along the route (m, both ways from the robot's nearest point) the ideal
/// sensors of a `path` track look.
pub const PATH_VIEW_WINDOW: f64 = 1.0;

/// Sampling step of the route for clipping it to a footprint, m.
pub const PATH_SAMPLE_STEP: f64 = 0.002;

impl GeometricSensing {
    /// Geometric sensing of a scenario's circle and rig.
    pub fn new(sc: &Scenario) -> Self {
        let rig = SensorRig::of(sc);
        Self {
            rig,
            center: sc.track.center,
            radius: sc.track.radius,
            min_len: sc.track.line_width,
            estimator: Estimator::of(sc),
            faults: FaultSet::new(sc),
            route: (sc.track.shape == crate::config::TrackShape::Path)
                .then(|| (crate::track::route_of(sc), std::cell::Cell::new(None))),
        }
    }

    /// The segments the three sensors see at a pose.
    pub fn segments(&self, pose: &Pose) -> [Option<Segment>; 3] {
        if let Some((route, hint)) = &self.route {
            let p = [pose.x, pose.y];
            let n = match hint.get() {
                Some(s) => route.nearest_near(p, s, TRACK_WINDOW),
                None => route.nearest(p),
            };
            hint.set(Some(n.s));
            return std::array::from_fn(|i| {
                visible_route_segment(route, n.s, pose, &self.rig, i, self.min_len)
            });
        }
        let c_r = pose.point_in_robot(self.center);
        std::array::from_fn(|i| {
            let c = self.rig.sensor_from_robot(i, c_r);
            visible_segment(c, self.radius, self.rig.footprint, self.min_len)
        })
    }
}

impl Sensing for GeometricSensing {
    fn sense(
        &mut self,
        t: f64,
        state: &PlantState,
        _chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        let mut segments = self.segments(&state.pose);
        // Of the faults, ideal sensors meet only a dead camera; visual faults need the
        // rendered-camera model.
        for (i, s) in segments.iter_mut().enumerate() {
            if self.faults.dead(i, t) {
                *s = None;
            }
        }
        let estimate = self.estimator.estimate(&segments, &state.odometry);
        let ms = (t * 1000.0).round().clamp(0.0, f64::from(u32::MAX)) as u32;
        let fp = self.rig.footprint;
        let features = std::array::from_fn(|i| ideal_features(segments[i].as_ref(), fp, ms));
        Ok(Reading {
            t,
            estimate,
            segments,
            features: Some(features),
        })
    }
}

/// What an ideal Pixy2 would report for a segment (m in {Ci}, footprint `fp` = [w, l] m):
/// one line, its tail and head rounded to the nearest grid cell (the inverse of the
/// calibration, `vision::calib::sensor_to_grid`), as the main vector and the only vector;
/// no intersections.
pub fn ideal_features(s: Option<&Segment>, fp: [f64; 2], timestamp_ms: u32) -> Features {
    let cell = |p: [f64; 2]| {
        let g = crate::vision::calib::sensor_to_grid(p[0], p[1], fp);
        let max = [
            (crate::pixy2::GRID_WIDTH - 1) as f64,
            (crate::pixy2::GRID_HEIGHT - 1) as f64,
        ];
        [
            g[0].round().clamp(0.0, max[0]) as u8,
            g[1].round().clamp(0.0, max[1]) as u8,
        ]
    };
    let main = s.map(|s| {
        let ([x0, y0], [x1, y1]) = (cell(s.a), cell(s.b));
        Vector {
            x0,
            y0,
            x1,
            y1,
            index: 1,
            flags: 0,
        }
    });
    Features {
        timestamp_ms,
        main,
        vectors: main.into_iter().collect(),
        intersections: Vec::new(),
        main_intersection: None,
        barcodes: Vec::new(),
    }
}

/// The stretch of `route` within [`PATH_VIEW_WINDOW`] of route distance `s` that sensor `i`
/// of `rig` sees from `pose`: of the pieces inside its footprint (chord at least `min_len`),
/// the one reaching lowest in the image, tail = its lower end, as for the circle.
pub fn visible_route_segment(
    route: &Route,
    s: f64,
    pose: &Pose,
    rig: &SensorRig,
    i: usize,
    min_len: f64,
) -> Option<Segment> {
    let [w, l] = rig.footprint;
    let to_sensor = |u: f64| rig.sensor_from_robot(i, pose.point_in_robot(route.at(u).0));
    let inside = |c: [f64; 2]| c[0] >= 0.0 && c[0] <= w && c[1] >= 0.0 && c[1] <= l;
    let (lo, hi) = if route.closed() {
        let half = PATH_VIEW_WINDOW.min(0.5 * route.length());
        (s - half, s + half)
    } else {
        (
            (s - PATH_VIEW_WINDOW).max(0.0),
            (s + PATH_VIEW_WINDOW).min(route.length()),
        )
    };
    let n = ((hi - lo) / PATH_SAMPLE_STEP).ceil().max(1.0) as usize;
    let at = |k: usize| lo + (hi - lo) * k as f64 / n as f64;
    // The crossing between an inside sample u_in and an outside one u_out, by bisection.
    let edge = |mut u_in: f64, mut u_out: f64| {
        for _ in 0..30 {
            let m = 0.5 * (u_in + u_out);
            if inside(to_sensor(m)) {
                u_in = m;
            } else {
                u_out = m;
            }
        }
        to_sensor(u_in)
    };
    let mut best: Option<Segment> = None;
    let mut best_low = f64::NEG_INFINITY;
    let mut run_start: Option<[f64; 2]> = None;
    let mut prev_in = false;
    for k in 0..=n {
        let u = at(k);
        let c = to_sensor(u);
        let now_in = inside(c);
        if now_in && !prev_in {
            run_start = Some(if k == 0 { c } else { edge(u, at(k - 1)) });
        }
        let closes = prev_in && (!now_in || k == n);
        if closes || (now_in && k == n && run_start.is_some()) {
            let end = if now_in { c } else { edge(at(k - 1), u) };
            if let Some(a) = run_start.take() {
                if (end[0] - a[0]).hypot(end[1] - a[1]) >= min_len {
                    let (tail, head) = if a[1] >= end[1] { (a, end) } else { (end, a) };
                    if tail[1] > best_low {
                        best_low = tail[1];
                        best = Some(Segment::from_ends(tail, head));
                    }
                }
            }
        }
        prev_in = now_in;
    }
    best
}

/// The arc of the circle (centre `c`, radius `r`, in {Ci}) inside the rectangle
/// [0, w] x [0, l] that reaches lowest in the image, as a segment (tail = lower end), or
/// `None` when no arc of chord at least `min_len` is inside.
pub fn visible_segment(c: [f64; 2], r: f64, fp: [f64; 2], min_len: f64) -> Option<Segment> {
    let [w, l] = fp;
    let inside = |p: [f64; 2]| {
        let eps = 1e-12;
        p[0] >= -eps && p[0] <= w + eps && p[1] >= -eps && p[1] <= l + eps
    };
    let at = |a: f64| [c[0] + r * a.cos(), c[1] + r * a.sin()];
    // Angles where the circle crosses the rectangle's edges.
    let mut angles: Vec<f64> = Vec::new();
    for (axis, value) in [(0usize, 0.0), (0, w), (1, 0.0), (1, l)] {
        let d = value - c[axis];
        if d.abs() > r {
            continue;
        }
        let base = if axis == 0 {
            (d / r).acos()
        } else {
            (d / r).asin()
        };
        let cands = if axis == 0 {
            [base, -base]
        } else {
            [base, std::f64::consts::PI - base]
        };
        for a in cands {
            if inside(at(a)) {
                angles.push(a.rem_euclid(std::f64::consts::TAU));
            }
        }
    }
    angles.sort_by(f64::total_cmp);
    angles.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    if angles.len() < 2 {
        return None;
    }
    let mut best: Option<Segment> = None;
    let mut best_low = f64::NEG_INFINITY;
    let n = angles.len();
    for k in 0..n {
        let a0 = angles[k];
        let mut a1 = angles[(k + 1) % n];
        if a1 <= a0 {
            a1 += std::f64::consts::TAU;
        }
        if !inside(at(0.5 * (a0 + a1))) {
            continue;
        }
        let (p0, p1) = (at(a0), at(a1));
        if (p1[0] - p0[0]).hypot(p1[1] - p0[1]) < min_len {
            continue;
        }
        let (tail, head) = if p0[1] >= p1[1] { (p0, p1) } else { (p1, p0) };
        if tail[1] > best_low {
            best_low = tail[1];
            best = Some(Segment::from_ends(tail, head));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::true_errors;

    #[test]
    fn vertical_line_through_the_middle() {
        // A huge circle approximates a vertical line x = 0.2 across a 0.5 x 0.3 footprint.
        let r = 1.0e4;
        let s = visible_segment([0.2 - r, 0.15], r, [0.5, 0.3], 0.01).unwrap();
        assert!(
            (s.a[0] - 0.2).abs() < 1e-5 && (s.a[1] - 0.3).abs() < 1e-5,
            "{s:?}"
        );
        assert!((s.b[0] - 0.2).abs() < 1e-5 && s.b[1].abs() < 1e-5, "{s:?}");
        assert!((s.c[1] - 0.15).abs() < 1e-5);
    }

    #[test]
    fn nothing_outside() {
        assert!(visible_segment([5.0, 5.0], 1.0, [0.5, 0.3], 0.01).is_none());
    }

    #[test]
    fn geometric_agrees_with_truth_on_the_circle() {
        let sc = Scenario::default();
        let mut g = GeometricSensing::new(&sc);
        // Robot on the circle, heading tangentially (counter-clockwise), at several angles.
        for k in 0..12 {
            let phi = k as f64 * 0.5;
            let pose = Pose::new(
                2.0 + phi.cos(),
                2.0 + phi.sin(),
                phi + std::f64::consts::FRAC_PI_2,
            );
            let st = PlantState {
                pose,
                odometry: pose,
                ..PlantState::default()
            };
            let r = g
                .sense(0.0, &st, &|_| crate::scene::flat_chassis(&pose))
                .unwrap();
            let (e_true, _) = true_errors(&pose, [2.0, 2.0], 1.0);
            assert_eq!(r.estimate.sensors_valid, 0b111);
            assert!(
                (r.estimate.e[0] - e_true[0]).abs() < 0.02,
                "{:?}",
                r.estimate.e
            );
            assert!(
                (r.estimate.e[1] - e_true[1]).abs() < 0.02,
                "{:?}",
                r.estimate.e
            );
            assert!(
                (r.estimate.e[2] - e_true[2]).abs() < 0.02,
                "{:?}",
                r.estimate.e
            );
        }
    }

    #[test]
    fn paper_estimator_is_biased_by_the_sagitta() {
        // Without the chord correction the fit through three chord midpoints is off by about
        // 3 cm in e2 on the circle (measured: -0.0278 m for the default rig); with it, exact.
        let mut sc = Scenario::default();
        let pose = Pose::new(2.0, 1.0, 0.0);
        let st = PlantState {
            pose,
            odometry: pose,
            ..PlantState::default()
        };
        sc.estimator.fit = crate::config::CircleFit::Paper;
        sc.estimator.chord_correction = false;
        let raw = GeometricSensing::new(&sc)
            .sense(0.0, &st, &|_| crate::scene::flat_chassis(&pose))
            .unwrap();
        sc.estimator.chord_correction = true;
        let fixed = GeometricSensing::new(&sc)
            .sense(0.0, &st, &|_| crate::scene::flat_chassis(&pose))
            .unwrap();
        assert!(
            raw.estimate.e[1] < -0.02 && raw.estimate.e[1] > -0.04,
            "{:?}",
            raw.estimate.e
        );
        assert!(fixed.estimate.e[1].abs() < 1e-9, "{:?}", fixed.estimate.e);
        assert!(fixed.estimate.e[0].abs() < 1e-9 && fixed.estimate.e[2].abs() < 1e-9);
    }
}
