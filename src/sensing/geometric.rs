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
///
/// The crossings of the circle with the rectangle's edges are at the angles acos(d / r)
/// (vertical edges) and asin(d / r) (horizontal edges), the points at `c + r (cos a, sin a)`.
/// Most candidate crossings lie on an edge's line outside the rectangle; each is first
/// placed with the circle's equation (a square root, no trigonometry) and the exact point is
/// computed only where that places it within [`CROSSING_MARGIN`] of the rectangle or inside
/// it. Likewise an arc's middle and its chord are first judged from its end points and
/// computed exactly only near a decision's boundary. The result is therefore bit for bit
/// that of evaluating every candidate exactly (`same_as_evaluating_every_candidate`).
pub fn visible_segment(c: [f64; 2], r: f64, fp: [f64; 2], min_len: f64) -> Option<Segment> {
    use std::f64::consts::{PI, TAU};
    let [w, l] = fp;
    const EPS: f64 = 1e-12;
    let inside = |p: [f64; 2]| p[0] >= -EPS && p[0] <= w + EPS && p[1] >= -EPS && p[1] <= l + EPS;
    // Some(inside) when `p`, known to within `m`, is clearly in or out; None near an edge.
    let judge = |p: [f64; 2], m: f64| -> Option<bool> {
        let clearly_in =
            p[0] >= -EPS + m && p[0] <= w + EPS - m && p[1] >= -EPS + m && p[1] <= l + EPS - m;
        let clearly_out =
            p[0] < -EPS - m || p[0] > w + EPS + m || p[1] < -EPS - m || p[1] > l + EPS + m;
        if clearly_in {
            Some(true)
        } else if clearly_out {
            Some(false)
        } else {
            None
        }
    };
    let at = |a: f64| [c[0] + r * a.cos(), c[1] + r * a.sin()];
    // The square root and the angle's cosine differ by up to about r sqrt(2 eps) near a
    // tangent crossing; the margin is a hundred times that.
    let margin = CROSSING_MARGIN * (1.0 + r);
    // (angle in [0, 2 pi), exact point at that angle); at most two per edge.
    let mut found = [(0.0f64, [0.0f64; 2]); 8];
    let mut n = 0usize;
    for (axis, value) in [(0usize, 0.0), (0, w), (1, 0.0), (1, l)] {
        let d = value - c[axis];
        if d.abs() > r {
            continue;
        }
        let h = (r * r - d * d).max(0.0).sqrt();
        // The candidates' points from the circle's equation, in the order of `cands`.
        let approx = if axis == 0 {
            [[value, c[1] + h], [value, c[1] - h]]
        } else {
            [[c[0] + h, value], [c[0] - h, value]]
        };
        let verdicts = approx.map(|p| judge(p, margin));
        if verdicts == [Some(false), Some(false)] {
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
            [base, PI - base]
        };
        for (a, verdict) in cands.into_iter().zip(verdicts) {
            let exact = match verdict {
                Some(false) => continue,
                Some(true) => None,
                None => {
                    let p = at(a);
                    if !inside(p) {
                        continue;
                    }
                    Some(p)
                }
            };
            let reduced = a.rem_euclid(TAU);
            let p = match exact {
                Some(p) if reduced.to_bits() == a.to_bits() => p,
                _ => at(reduced),
            };
            found[n] = (reduced, p);
            n += 1;
        }
    }
    let found = &mut found[..n];
    found.sort_by(|x, y| x.0.total_cmp(&y.0));
    // As `Vec::dedup_by`: drop an angle within 1e-12 of the last one kept.
    let mut kept = 0usize;
    for k in 0..found.len() {
        if kept > 0 && (found[k].0 - found[kept - 1].0).abs() < 1e-12 {
            continue;
        }
        found[kept] = found[k];
        kept += 1;
    }
    let angles = &found[..kept];
    if angles.len() < 2 {
        return None;
    }
    let mut best: Option<Segment> = None;
    let mut best_low = f64::NEG_INFINITY;
    let n = angles.len();
    for k in 0..n {
        let (a0, p0) = angles[k];
        let (mut a1, mut p1) = angles[(k + 1) % n];
        let wraps = a1 <= a0;
        if wraps {
            a1 += TAU;
        }
        if !arc_middle_inside(c, r, (a0, p0), (a1, p1), margin, &judge, &|m| inside(at(m))) {
            continue;
        }
        if wraps {
            // The end of an arc over 0 rad is evaluated at its angle plus 2 pi, which
            // rounds differently from the angle itself.
            p1 = at(a1);
        }
        if chord_shorter(p0, p1, min_len) {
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

/// Relative margin (times 1 + r, m) within which [`visible_segment`] computes a crossing
/// or an arc's middle exactly instead of judging it from the circle's equation.
const CROSSING_MARGIN: f64 = 1e-6;

/// Whether the point at the middle angle of the arc from `a0` to `a1` (rad, a1 > a0) is in
/// the rectangle: judged from the bisector of the end points where that is clear (the middle
/// of an arc under pi lies along the bisector, of one over pi opposite it), else `exact`.
fn arc_middle_inside(
    c: [f64; 2],
    r: f64,
    (a0, p0): (f64, [f64; 2]),
    (a1, p1): (f64, [f64; 2]),
    margin: f64,
    judge: &dyn Fn([f64; 2], f64) -> Option<bool>,
    exact: &dyn Fn(f64) -> bool,
) -> bool {
    let span = a1 - a0;
    let b = [p0[0] + p1[0] - 2.0 * c[0], p0[1] + p1[1] - 2.0 * c[1]];
    let len = b[0].hypot(b[1]);
    // Clear of a half turn (bisector too short to give a direction) and of its ambiguity.
    if len > 1e-3 * r && (span - std::f64::consts::PI).abs() > 1e-6 {
        let s = if span < std::f64::consts::PI {
            r / len
        } else {
            -r / len
        };
        let m = [c[0] + s * b[0], c[1] + s * b[1]];
        if let Some(v) = judge(m, margin) {
            return v;
        }
    }
    exact(0.5 * (a0 + a1))
}

/// Whether the chord from `p0` to `p1` is shorter than `min_len` (m), as `hypot` decides it:
/// the squared length settles every case but a relative 1e-9 around `min_len`.
fn chord_shorter(p0: [f64; 2], p1: [f64; 2], min_len: f64) -> bool {
    let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
    let q = dx * dx + dy * dy;
    let m2 = min_len * min_len;
    if q < m2 * (1.0 - 1e-9) {
        true
    } else if q > m2 * (1.0 + 1e-9) {
        false
    } else {
        dx.hypot(dy) < min_len
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::true_errors;

    /// The plain evaluation of every candidate, as the function was first written.
    fn reference_visible_segment(
        c: [f64; 2],
        r: f64,
        fp: [f64; 2],
        min_len: f64,
    ) -> Option<Segment> {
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

    fn bits(s: Option<Segment>) -> Option<[u64; 6]> {
        s.map(|s| [s.a[0], s.a[1], s.b[0], s.b[1], s.c[0], s.c[1]].map(f64::to_bits))
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(4000))]
        /// The fast crossing search returns bit for bit the plain evaluation's segment, for
        /// circles anywhere near a footprint, and for ones through its corners or tangent
        /// to its edges (where the decisions are closest to their boundaries).
        #[test]
        fn same_as_evaluating_every_candidate(
            cx in -3.0f64..3.0, cy in -3.0f64..3.0, r in 0.005f64..4.0,
            w in 0.01f64..0.6, l in 0.01f64..0.6, min_len in 0.0f64..0.2,
            special in 0u8..6, corner in 0u8..4, k in 0.0f64..1.0,
        ) {
            let fp = [w, l];
            let corners = [[0.0, 0.0], [w, 0.0], [0.0, l], [w, l]];
            let c = match special {
                // Through a corner: the centre at distance r from it.
                0 => {
                    let q = corners[corner as usize];
                    let a = k * std::f64::consts::TAU;
                    [q[0] + r * a.cos(), q[1] + r * a.sin()]
                }
                // Tangent to an edge's line, touching it at a fraction k along it.
                1 => match corner {
                    0 => [-r, k * l],
                    1 => [w + r, k * l],
                    2 => [k * w, -r],
                    _ => [k * w, l + r],
                },
                // A huge circle: nearly a straight line across the footprint.
                2 => {
                    let big = 1.0e4 * (1.0 + k);
                    let a = cx * 0.5;
                    [w * 0.5 + big * a.cos(), l * 0.5 + big * a.sin()]
                }
                _ => [cx, cy],
            };
            let r = if special == 2 {
                (c[0] - w * 0.5).hypot(c[1] - l * 0.5) + (k - 0.5) * w
            } else {
                r
            };
            let fast = bits(visible_segment(c, r, fp, min_len));
            let plain = bits(reference_visible_segment(c, r, fp, min_len));
            proptest::prop_assert_eq!(fast, plain, "c {:?} r {} fp {:?} min_len {}", c, r, fp, min_len);
        }
    }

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
