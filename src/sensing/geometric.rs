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
use crate::geometry::{Pose, SensorRig, Transform2};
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
        self.segments_with(pose, &pose.world_from_robot())
    }

    /// [`Self::segments`] with the pose's transform {R} -> {G} (`pose.world_from_robot()`)
    /// made by the caller, who then computes its sine and cosine once for several uses of the
    /// same pose; the same segments, to the bit.
    pub fn segments_with(
        &self,
        pose: &Pose,
        world_from_robot: &Transform2,
    ) -> [Option<Segment>; 3] {
        if let Some((route, hint)) = &self.route {
            let p = [pose.x, pose.y];
            let n = match hint.get() {
                Some(s) => route.nearest_near(p, s, TRACK_WINDOW),
                None => route.nearest(p),
            };
            hint.set(Some(n.s));
            return std::array::from_fn(|i| {
                route_segment_seen(route, n.s, world_from_robot, &self.rig, i, self.min_len)
            });
        }
        let c_r = world_from_robot.apply_inverse(self.center);
        let seen = |i: usize| {
            let c = self.rig.sensor_from_robot(i, c_r);
            visible_segment(c, self.radius, self.rig.footprint, self.min_len)
        };
        // Written out, not `array::from_fn`, whose array is copied once more when made.
        [seen(0), seen(1), seen(2)]
    }
}

impl Sensing for GeometricSensing {
    fn sense(
        &mut self,
        t: f64,
        state: &PlantState,
        chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        self.sense_at(t, state, &state.pose.world_from_robot(), chassis_at)
    }

    fn sense_at(
        &mut self,
        t: f64,
        state: &PlantState,
        world_from_robot: &Transform2,
        _chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        let mut segments = self.segments_with(&state.pose, world_from_robot);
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
            features: Some(Box::new(features)),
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
    route_segment_seen(route, s, &pose.world_from_robot(), rig, i, min_len)
}

/// [`visible_route_segment`] from the pose's transform {R} -> {G}: its sine and cosine are
/// computed once, not once for each of the samples and bisection steps (same bits).
fn route_segment_seen(
    route: &Route,
    s: f64,
    world_from_robot: &Transform2,
    rig: &SensorRig,
    i: usize,
    min_len: f64,
) -> Option<Segment> {
    let [w, l] = rig.footprint;
    let to_sensor =
        |u: f64| rig.sensor_from_robot(i, world_from_robot.apply_inverse(route.at(u).0));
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
                    keep_lowest(&mut best, a, end);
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
/// The circle crosses the edge line x = v at (v, c_y +- h) and the line y = v at
/// (c_x +- h, v), h = sqrt(r^2 - d^2) for the distance d of the line from the centre (no
/// trigonometry: the crossings are exact to rounding, where the angle form cos(acos(d / r))
/// is not). The crossings inside the rectangle are put in counter-clockwise order around the
/// centre, and each arc between neighbours is inside when its middle is: the middle of the
/// arc from u0 to u1 (unit vectors from the centre) lies on the chord's right-hand normal.
pub fn visible_segment(c: [f64; 2], r: f64, fp: [f64; 2], min_len: f64) -> Option<Segment> {
    let [w, l] = fp;
    const EPS: f64 = 1e-12;
    let inside = |p: [f64; 2]| p[0] >= -EPS && p[0] <= w + EPS && p[1] >= -EPS && p[1] <= l + EPS;
    // The crossings inside, at most two per edge, found first and ordered after: the edges'
    // square roots, and then the points' divisions, do not wait on one another.
    let mut points = [[0.0f64; 2]; 8];
    let mut n = 0usize;
    for (axis, value) in [(0usize, 0.0), (0, w), (1, 0.0), (1, l)] {
        let d = value - c[axis];
        if d.abs() > r {
            continue;
        }
        let h = ((r - d.abs()) * (r + d.abs())).sqrt();
        for p in if axis == 0 {
            [[value, c[1] + h], [value, c[1] - h]]
        } else {
            [[c[0] + h, value], [c[0] - h, value]]
        } {
            if inside(p) {
                points[n] = p;
                n += 1;
            }
        }
    }
    // (order around the centre, point).
    let mut found = [(0.0f64, [0.0f64; 2]); 8];
    for (f, p) in found.iter_mut().zip(&points[..n]) {
        *f = (pseudo_angle(p[0] - c[0], p[1] - c[1]), *p);
    }
    let found = &mut found[..n];
    sort_small(found);
    // A crossing found twice (at a corner, or a tangent's double root) counts once.
    let mut kept = 0usize;
    for k in 0..found.len() {
        if kept > 0 {
            let q = found[kept - 1].1;
            let p = found[k].1;
            if (p[0] - q[0]).abs().max((p[1] - q[1]).abs()) < 1e-12 * r.max(1.0) {
                continue;
            }
        }
        found[kept] = found[k];
        kept += 1;
    }
    let ends = &found[..kept];
    if ends.len() < 2 {
        return None;
    }
    let mut best: Option<Segment> = None;
    let n = ends.len();
    // The squared chord and its length of the arc from crossing k to the next. With two
    // crossings (the usual case) both arcs have the same chord, reversed: a - b is -(b - a)
    // exactly, so its squares and their sum are the same bits, and are computed once.
    let chord = |k: usize| {
        let (p0, p1) = (ends[k].1, ends[(k + 1) % n].1);
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        let len2 = dx * dx + dy * dy;
        (len2, len2.sqrt())
    };
    let first = chord(0);
    for k in 0..n {
        let p0 = ends[k].1;
        let p1 = ends[(k + 1) % n].1;
        let wraps = k + 1 == n;
        let (len2, len) = if k == 0 || n == 2 { first } else { chord(k) };
        if !inside(arc_middle(c, r, p0, p1, len, wraps)) {
            continue;
        }
        if len2 < min_len * min_len {
            continue;
        }
        keep_lowest(&mut best, p0, p1);
    }
    best
}

/// Sorts the crossings by their order around the centre (`f64::total_cmp` of the first
/// element), stably: the order `sort_by` gives, by insertion in place for the at most eight
/// crossings there are (no call into the general sort).
fn sort_small(v: &mut [(f64, [f64; 2])]) {
    for i in 1..v.len() {
        let x = v[i];
        let mut j = i;
        while j > 0 && v[j - 1].0.total_cmp(&x.0).is_gt() {
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = x;
    }
}

/// Keeps in `best` the segment between `p0` and `p1` (tail = the end lower in the image, the
/// larger y) when its tail is lower than the kept one's: of equally low ones the first stays.
fn keep_lowest(best: &mut Option<Segment>, p0: [f64; 2], p1: [f64; 2]) {
    let (tail, head) = if p0[1] >= p1[1] { (p0, p1) } else { (p1, p0) };
    if tail[1] > best.map_or(f64::NEG_INFINITY, |b| b.a[1]) {
        *best = Some(Segment::from_ends(tail, head));
    }
}

/// A number in [0, 4) that grows with the angle of (dx, dy) from the +x axis
/// counter-clockwise (the "diamond angle"): sorts points around a centre without `atan2`.
fn pseudo_angle(dx: f64, dy: f64) -> f64 {
    let p = dy / (dx.abs() + dy.abs());
    if dx < 0.0 {
        2.0 - p
    } else if dy < 0.0 {
        4.0 + p
    } else {
        p
    }
}

/// The middle of the counter-clockwise arc of the circle (centre `c`, radius `r`) from `p0`
/// to `p1`, whose chord `p1 - p0` is `len` long (`sqrt` of its squared components' sum: for
/// chords of circle-scale lengths it needs none of `hypot`'s care, and costs a fifth).
/// `wraps` says that the arc passes angle 0 (from the last crossing in order to the first),
/// which, for ends a hair apart, tells the arc of nearly a full turn from the one of nearly
/// none.
fn arc_middle(c: [f64; 2], r: f64, p0: [f64; 2], p1: [f64; 2], len: f64, wraps: bool) -> [f64; 2] {
    let ch = [p1[0] - p0[0], p1[1] - p0[1]];
    if len > 1e-6 * r {
        // On the chord's right-hand normal: the arc runs counter-clockwise.
        let k = r / len;
        return [c[0] + k * ch[1], c[1] - k * ch[0]];
    }
    // Ends a hair apart: nearly no arc, or (passing angle 0) nearly the whole circle.
    let b = [p0[0] + p1[0] - 2.0 * c[0], p0[1] + p1[1] - 2.0 * c[1]];
    let bl = (b[0] * b[0] + b[1] * b[1]).sqrt();
    let k = if wraps { -r / bl } else { r / bl };
    [c[0] + k * b[0], c[1] + k * b[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::true_errors;

    /// The first form: the crossings from their angles (acos, asin, cos, sin).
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
            keep_lowest(&mut best, p0, p1);
        }
        best
    }

    /// Whether two results are the same arc to `tol` m (both `None`, or ends within it; the
    /// ends may be swapped where they are level to `tol`, as rounding then picks the tail),
    /// or two arcs whose tails tie for the lowest to `tol` (two crossings of the image's
    /// bottom edge: rounding picks one).
    fn same_arc(a: Option<Segment>, b: Option<Segment>, tol: f64) -> bool {
        let near =
            |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).abs() < tol && (p[1] - q[1]).abs() < tol;
        match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => {
                let same = near(a.c, b.c)
                    && ((near(a.a, b.a) && near(a.b, b.b))
                        || ((a.a[1] - a.b[1]).abs() < tol && near(a.a, b.b) && near(a.b, b.a)));
                // Two arcs whose tails are level to `tol` tie for the lowest: either is right.
                same || (a.a[1] - b.a[1]).abs() < tol
            }
            _ => false,
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(4000))]
        /// The closed-form crossings give the trigonometric evaluation's arc to 1e-9 m, for
        /// circles anywhere near a footprint, and for ones through its corners, tangent to
        /// its edges or huge (where the decisions are closest to their boundaries).
        #[test]
        fn closed_form_matches_the_angle_form(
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
            let fast = visible_segment(c, r, fp, min_len);
            let plain = reference_visible_segment(c, r, fp, min_len);
            // The closed form's ends are on the circle and on the rectangle.
            if let Some(s) = fast {
                for p in [s.a, s.b] {
                    let on = ((p[0] - c[0]).hypot(p[1] - c[1]) - r).abs();
                    proptest::prop_assert!(on < 1e-12 * (1.0 + r), "{:?} off the circle by {}", p, on);
                    proptest::prop_assert!(p[0] >= -1e-12 && p[0] <= w + 1e-12);
                    proptest::prop_assert!(p[1] >= -1e-12 && p[1] <= l + 1e-12);
                }
            }
            let tol = 1e-9 * (1.0 + r);
            if special == 2 {
                // The angle form's points are off by about 1e-16 (|c| + r), over the inside
                // test's 1e-12 m for these: it can miss an arc. Where it finds one, it is the
                // same.
                if plain.is_some() {
                    proptest::prop_assert!(same_arc(fast, plain, tol));
                }
            } else {
                proptest::prop_assert!(
                    same_arc(fast, plain, tol),
                    "c {:?} r {} fp {:?} min_len {}: {:?} vs {:?}", c, r, fp, min_len, fast, plain
                );
            }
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
