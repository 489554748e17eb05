//! The paper's tracking-error estimator, eqs (2)-(9) and (12), with fallbacks for sensors
//! that see nothing.
//!
//! Inputs are the line segments the three Pixy2 sensors report, as tail A, head B and centre
//! C in each sensor's frame {Ci} (metres); the output is the tracking error vector
//! e = (e1, e2, e3) of eq (12) that the SMC regulates.

use serde::Serialize;

use crate::geometry::{wrap_angle, Pose, SensorRig, Transform2};

/// A line segment seen by one sensor, in its frame {Ci}, m: tail A (the end lower in the
/// image), head B and centre C (the midpoint of A and B, as the Pixy2 reports it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Segment {
    /// Tail A in {Ci}, m.
    pub a: [f64; 2],
    /// Head B in {Ci}, m.
    pub b: [f64; 2],
    /// Centre C in {Ci}, m.
    pub c: [f64; 2],
}

impl Segment {
    /// A segment from its tail and head; C is their midpoint.
    pub fn from_ends(a: [f64; 2], b: [f64; 2]) -> Self {
        Self {
            a,
            b,
            c: [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])],
        }
    }
}

/// Which estimate produced the errors of a control tick.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, strum::IntoStaticStr, strum::VariantArray,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum EstimateMode {
    /// Ground truth (no estimator).
    Truth,
    /// Eq (5): the circle through the three centres.
    Three,
    /// Two centres and the known radius R (also used when the three are collinear).
    Two,
    /// One segment (its centre and direction) and the known radius R.
    One,
    /// No sensor: the last circle centre held in {G} (eq (6)) and the odometry pose.
    Hold,
}

impl EstimateMode {
    /// The name written to logs.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// The estimator's output for one tick.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Tracking errors (e1 m, e2 m, e3 rad) of eq (12).
    pub e: [f64; 3],
    /// Circle centre (x_line, y_line) in {R}, m.
    pub center_r: [f64; 2],
    /// Radius of the fitted circle in eq (5), m (`None` unless three sensors were used).
    pub radius_fit: Option<f64>,
    /// Which case applied.
    pub mode: EstimateMode,
    /// Bit i set when sensor i + 1 reported a segment.
    pub sensors_valid: u8,
}

/// Eq (5): the centre of the circle through three points. The paper prints the 2x2 matrix
/// times the right-hand side; the centre is the solution of that linear system
/// `M [x, y]^T = rhs`, i.e. the printed matrix must be inverted. Returns `None` when the
/// points are (nearly) collinear: the circle degenerates into a straight line (R -> inf).
pub fn circle_through_three(p1: [f64; 2], p2: [f64; 2], p3: [f64; 2]) -> Option<[f64; 2]> {
    let m = [
        [2.0 * (p2[0] - p1[0]), 2.0 * (p2[1] - p1[1])],
        [2.0 * (p3[0] - p1[0]), 2.0 * (p3[1] - p1[1])],
    ];
    let rhs = [
        -p1[0] * p1[0] + p2[0] * p2[0] - p1[1] * p1[1] + p2[1] * p2[1],
        -p1[0] * p1[0] + p3[0] * p3[0] - p1[1] * p1[1] + p3[1] * p3[1],
    ];
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    // Scale-free collinearity test: |det| relative to the product of the side lengths.
    let s1 = (p2[0] - p1[0]).hypot(p2[1] - p1[1]);
    let s2 = (p3[0] - p1[0]).hypot(p3[1] - p1[1]);
    if !det.is_finite() || det.abs() <= 1e-9 * 4.0 * s1 * s2 || s1 == 0.0 || s2 == 0.0 {
        return None;
    }
    let x = (rhs[0] * m[1][1] - m[0][1] * rhs[1]) / det;
    let y = (m[0][0] * rhs[1] - rhs[0] * m[1][0]) / det;
    (x.is_finite() && y.is_finite()).then_some([x, y])
}

/// Centre of the circle of known radius `r` through `rear` and `front`, on the left of the
/// direction rear -> front (counter-clockwise travel keeps the centre on the robot's left).
/// Points further apart than 2r give the chord midpoint pushed by 0 (the nearest circle).
pub fn circle_through_two(rear: [f64; 2], front: [f64; 2], r: f64) -> Option<[f64; 2]> {
    let dx = front[0] - rear[0];
    let dy = front[1] - rear[1];
    let len = dx.hypot(dy);
    if !(len > 0.0 && len.is_finite()) {
        return None;
    }
    let h = 0.5 * len;
    let dist = (r * r - h * h).max(0.0).sqrt();
    let n = [-dy / len, dx / len];
    Some([
        0.5 * (rear[0] + front[0]) + dist * n[0],
        0.5 * (rear[1] + front[1]) + dist * n[1],
    ])
}

/// Eq (6): the circle centre in {G} from the initial pose and the centre in {R}.
pub fn reference_center(pose0: &Pose, center_r0: [f64; 2]) -> [f64; 2] {
    pose0.point_in_world(center_r0)
}

/// Eq (7): the tracking point O_cam in {G} from the reference centre in {G}, the heading and
/// the centre in {R}: `[x_ref - R sin, y_ref + R cos] - Rot(theta) [x_line, y_line]`.
pub fn ocam_global(c_ref: [f64; 2], r: f64, theta: f64, center_r: [f64; 2]) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [
        c_ref[0] - r * s - (c * center_r[0] - s * center_r[1]),
        c_ref[1] + r * c - (s * center_r[0] + c * center_r[1]),
    ]
}

/// Eq (8): the heading from the reference frame's angle and e_cam, rad.
pub fn heading_from_reference(theta_ref: f64, e_cam: f64) -> f64 {
    wrap_angle(theta_ref - e_cam)
}

/// Eq (9): the angle between sensor 2's segment and the robot heading, rad, from its tail A
/// and head B in {C2}: atan((x_B - x_A) / (y_B - y_A)). A segment across the image
/// (y_B = y_A) gives +-pi/2 by the sign of x_B - x_A (0 for a point).
pub fn e_cam(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    if dy == 0.0 {
        if dx == 0.0 {
            0.0
        } else {
            std::f64::consts::FRAC_PI_2.copysign(dx)
        }
    } else {
        (dx / dy).atan()
    }
}

/// Eq (12) in the form of {R}: with the circle centre (x_line, y_line) in {R},
/// e1 = x_line and e2 = y_line - R; e3 is passed through.
pub fn tracking_errors(center_r: [f64; 2], r: f64, e3: f64) -> [f64; 3] {
    [center_r[0], center_r[1] - r, e3]
}

/// Eq (12) as printed: e = Rot(theta)^T (e_x, e_y) with e_x = x_ref - x_cam,
/// e_y = y_ref - y_cam in {G}, and e3 = e_theta.
pub fn tracking_errors_global(
    c_ref: [f64; 2],
    ocam: [f64; 2],
    theta: f64,
    e_theta: f64,
) -> [f64; 3] {
    let ex = c_ref[0] - ocam[0];
    let ey = c_ref[1] - ocam[1];
    let (s, c) = theta.sin_cos();
    [c * ex + s * ey, -s * ex + c * ey, e_theta]
}

/// Heading error from a circle centre in {R}: the counter-clockwise tangent at the point of
/// the circle nearest the robot centre, minus the heading, rad.
pub fn e3_from_center(center_r: [f64; 2]) -> f64 {
    (-center_r[0]).atan2(center_r[1])
}

/// Ground-truth errors of a pose relative to the circle (what `truth` sensing reports):
/// the centre in {R} gives e1, e2; e3 = tangent at the nearest point - theta, wrapped.
pub fn true_errors(pose: &Pose, center_g: [f64; 2], r: f64) -> ([f64; 3], [f64; 2]) {
    true_errors_with(pose, &pose.world_from_robot(), center_g, r)
}

/// [`true_errors`] with the pose's transform {R} -> {G} (`pose.world_from_robot()`) made
/// by the caller, who then computes its sine and cosine once for several uses of the same
/// pose; the same operations in the same order, so the same bits.
pub fn true_errors_with(
    pose: &Pose,
    world_from_robot: &Transform2,
    center_g: [f64; 2],
    r: f64,
) -> ([f64; 3], [f64; 2]) {
    let c = world_from_robot.apply_inverse(center_g);
    let dx = pose.x - center_g[0];
    let dy = pose.y - center_g[1];
    let phi = if dx == 0.0 && dy == 0.0 {
        0.0
    } else {
        dy.atan2(dx)
    };
    let e3 = wrap_angle(phi + std::f64::consts::FRAC_PI_2 - pose.theta);
    (tracking_errors(c, r, e3), c)
}

/// Ground-truth errors of a pose against any route, in eq (12)'s form: the reference circle
/// is the circle of the model radius `r` (m) tangent to the route at its nearest point `n`,
/// on the route's left, so e1, e2 are read off that circle's centre in {R} (returned too) and
/// e3 is the route's direction there minus the heading, wrapped. On a circle of radius `r`
/// given as a route this is [`true_errors`] (the tangent circle is the circle itself).
pub fn true_errors_on_route(
    pose: &Pose,
    n: &crate::geometry::path::Nearest,
    r: f64,
) -> ([f64; 3], [f64; 2]) {
    true_errors_on_route_with(pose, &pose.world_from_robot(), n, r)
}

/// [`true_errors_on_route`] with the pose's transform {R} -> {G} made by the caller (see
/// [`true_errors_with`]).
pub fn true_errors_on_route_with(
    pose: &Pose,
    world_from_robot: &Transform2,
    n: &crate::geometry::path::Nearest,
    r: f64,
) -> ([f64; 3], [f64; 2]) {
    let (s, c) = n.heading.sin_cos();
    let center_g = [n.point[0] - r * s, n.point[1] + r * c];
    let center_r = world_from_robot.apply_inverse(center_g);
    let e3 = wrap_angle(n.heading - pose.theta);
    (tracking_errors(center_r, r, e3), center_r)
}

/// The stateful estimator: eqs (2)-(9) with fallbacks, holding the circle centre in {G}.
///
/// The centre in {G} starts from eq (6) at the first tick with a fit and is refreshed at
/// every tick with a fit, through the odometry pose; with no sensor it is held and mapped
/// back into {R} with the odometry pose (dead reckoning). Refreshing it, rather than keeping
/// eq (6)'s t = 0 value forever, limits the dead-reckoning error to the time the line is lost.
#[derive(Debug, Clone)]
pub struct Estimator {
    rig: SensorRig,
    radius: f64,
    chord_correction: bool,
    known_radius_fit: bool,
    heading_from_circle: bool,
    held_center_g: Option<[f64; 2]>,
    last_center_r: [f64; 2],
}

impl Estimator {
    /// An estimator for a rig and the known track radius R (m). `initial_center_g` is the
    /// centre in {G} known before the first fit (Assumption 1's known start pose), if any.
    /// With `chord_correction`, each chord midpoint C is moved out onto the arc by its
    /// sagitta before the fit (see [`chord_to_arc`]); without it the estimator is the paper's.
    pub fn new(
        rig: SensorRig,
        radius: f64,
        chord_correction: bool,
        initial_center_g: Option<[f64; 2]>,
    ) -> Self {
        Self {
            rig,
            radius,
            chord_correction,
            known_radius_fit: false,
            heading_from_circle: false,
            held_center_g: initial_center_g,
            last_center_r: [0.0, radius],
        }
    }

    /// The estimator a scenario configures (rig, R, `[estimator]`), knowing the circle
    /// centre in {G} at the start (Assumption 1's known start pose).
    pub fn of(sc: &crate::config::Scenario) -> Self {
        Self::new(
            SensorRig::of(sc),
            sc.track.radius,
            sc.estimator.chord_correction,
            Some(sc.track.center),
        )
        .with_known_radius_fit(sc.estimator.fit == crate::config::CircleFit::KnownRadius)
        .with_heading_from_circle(sc.estimator.heading == crate::config::HeadingSource::Circle)
    }

    /// Takes e3 from the estimated circle's tangent instead of eq (9).
    pub fn with_heading_from_circle(mut self, on: bool) -> Self {
        self.heading_from_circle = on;
        self
    }

    /// Refines each fit by least squares with the radius fixed (see
    /// [`crate::config::CircleFit::KnownRadius`]).
    pub fn with_known_radius_fit(mut self, on: bool) -> Self {
        self.known_radius_fit = on;
        self
    }

    /// One estimate from the three sensors' segments and the current odometry pose.
    pub fn estimate(&mut self, segs: &[Option<Segment>; 3], odometry: &Pose) -> Estimate {
        let mut valid = 0u8;
        for (i, s) in segs.iter().enumerate() {
            if s.is_some() {
                valid |= 1 << i;
            }
        }
        let r = self.radius;
        // Eqs (2)-(4): centres and ends in {R}.
        let to_r = |i: usize, p: [f64; 2]| self.rig.robot_from_sensor(i, p);
        let cs: Vec<(usize, [f64; 2])> = segs
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| (i, to_r(i, s.c))))
            .collect();
        let (mut center, mut mode, mut radius_fit) = self.fit(segs, &cs);
        if self.chord_correction {
            if let Some(raw) = center {
                // Move each centre out onto the arc, away from the raw centre, and refit.
                let corrected: Vec<(usize, [f64; 2])> = cs
                    .iter()
                    .map(|&(i, c)| {
                        let s = segs[i].expect("valid");
                        (i, chord_to_arc(c, to_r(i, s.a), to_r(i, s.b), r, raw))
                    })
                    .collect();
                (center, mode, radius_fit) = self.fit(segs, &corrected);
            }
        }
        if self.known_radius_fit {
            if let Some(c0) = center {
                let pts: Vec<[f64; 2]> = cs
                    .iter()
                    .flat_map(|&(i, _)| {
                        let s = segs[i].expect("valid");
                        [to_r(i, s.a), to_r(i, s.b)]
                    })
                    .collect();
                center = fit_known_radius(&pts, r, c0).or(center);
            }
        }
        let center_r = match center {
            Some(c) => {
                self.held_center_g = Some(odometry.point_in_world(c));
                c
            }
            None => match self.held_center_g {
                Some(g) => odometry.point_in_robot(g),
                None => self.last_center_r,
            },
        };
        let mode = if center.is_none() {
            EstimateMode::Hold
        } else {
            mode
        };
        self.last_center_r = center_r;
        // Eq (9) from sensor 2 when it sees the line, else the tangent of the estimated circle.
        let e3 = match segs[1] {
            Some(s) if !self.heading_from_circle => e_cam(s.a, s.b),
            _ => e3_from_center(center_r),
        };
        Estimate {
            e: tracking_errors(center_r, r, e3),
            center_r,
            radius_fit,
            mode,
            sensors_valid: valid,
        }
    }
}

impl Estimator {
    /// The circle fit for the valid sensors' centres `cs` (in {R}, front to rear).
    fn fit(
        &self,
        segs: &[Option<Segment>; 3],
        cs: &[(usize, [f64; 2])],
    ) -> (Option<[f64; 2]>, EstimateMode, Option<f64>) {
        let r = self.radius;
        match cs.len() {
            3 => match circle_through_three(cs[0].1, cs[1].1, cs[2].1) {
                Some(c) => {
                    let rf = (c[0] - cs[1].1[0]).hypot(c[1] - cs[1].1[1]);
                    (Some(c), EstimateMode::Three, Some(rf))
                }
                // Collinear centres: the known radius through the outer two.
                None => (
                    circle_through_two(cs[2].1, cs[0].1, r),
                    EstimateMode::Two,
                    None,
                ),
            },
            // Sensors are ordered front (1) to rear (3): the later index is the rear one.
            2 => (
                circle_through_two(cs[1].1, cs[0].1, r),
                EstimateMode::Two,
                None,
            ),
            1 => {
                let (i, _) = cs[0];
                let s = segs[i].expect("valid");
                let a = self.rig.robot_from_sensor(i, s.a);
                let b = self.rig.robot_from_sensor(i, s.b);
                (one_segment_center(a, b, r), EstimateMode::One, None)
            }
            _ => (None, EstimateMode::Hold, None),
        }
    }
}

/// Least-squares centre of a circle of known radius `r` through `pts` (Gauss-Newton on
/// sum (|p - c| - r)^2 from `init`, which picks the side of the line the centre is on).
/// `None` if it does not converge to a finite point.
pub fn fit_known_radius(pts: &[[f64; 2]], r: f64, init: [f64; 2]) -> Option<[f64; 2]> {
    if pts.len() < 2 {
        return None;
    }
    let mut c = init;
    for _ in 0..20 {
        // Normal equations of the linearised residuals.
        let (mut jtj, mut jtr) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
        for p in pts {
            let dx = c[0] - p[0];
            let dy = c[1] - p[1];
            let d = dx.hypot(dy);
            if d < 1e-12 {
                continue;
            }
            let j = [dx / d, dy / d];
            let res = d - r;
            for a in 0..2 {
                jtr[a] += j[a] * res;
                for b in 0..2 {
                    jtj[a][b] += j[a] * j[b];
                }
            }
        }
        let det = jtj[0][0] * jtj[1][1] - jtj[0][1] * jtj[1][0];
        if det.abs() < 1e-18 {
            break;
        }
        let step = [
            (jtj[1][1] * jtr[0] - jtj[0][1] * jtr[1]) / det,
            (jtj[0][0] * jtr[1] - jtj[1][0] * jtr[0]) / det,
        ];
        c = [c[0] - step[0], c[1] - step[1]];
        if step[0].hypot(step[1]) < 1e-10 {
            break;
        }
    }
    (c[0].is_finite() && c[1].is_finite()).then_some(c)
}

/// Moves a chord midpoint `c` (chord ends `a`, `b`) out onto the arc of radius `r`: by the
/// sagitta r - sqrt(r^2 - (|ab|/2)^2), perpendicular to the chord, away from `center`
/// (all in {R}, m). The Pixy2's segment centre is such a chord midpoint.
pub fn chord_to_arc(c: [f64; 2], a: [f64; 2], b: [f64; 2], r: f64, center: [f64; 2]) -> [f64; 2] {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    let len = dx.hypot(dy);
    if len.is_nan() || len <= 0.0 || 0.5 * len >= r {
        return c;
    }
    let sag = r - (r * r - 0.25 * len * len).sqrt();
    let mut n = [dy / len, -dx / len];
    if n[0] * (c[0] - center[0]) + n[1] * (c[1] - center[1]) < 0.0 {
        n = [-n[0], -n[1]];
    }
    [c[0] + sag * n[0], c[1] + sag * n[1]]
}

/// Centre from one segment A -> B (in {R}) and the known radius: on the perpendicular
/// bisector of the chord, at sqrt(R^2 - (|AB|/2)^2) from its midpoint, on the left of the
/// direction of travel (the segment's direction oriented forward).
fn one_segment_center(a: [f64; 2], b: [f64; 2], r: f64) -> Option<[f64; 2]> {
    // Orient the chord forward (+x_R) so "left" is the side of counter-clockwise travel.
    let (rear, front) = if b[0] >= a[0] { (a, b) } else { (b, a) };
    circle_through_two(rear, front, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Sensors;
    use proptest::prelude::*;

    #[test]
    fn eq_5_hand_worked() {
        // (0,0), (1,1), (2,0): centre (1,0), radius 1.
        let c = circle_through_three([0.0, 0.0], [1.0, 1.0], [2.0, 0.0]).unwrap();
        assert!((c[0] - 1.0).abs() < 1e-12 && c[1].abs() < 1e-12);
    }

    #[test]
    fn eq_5_collinear_is_none_not_nan() {
        assert!(circle_through_three([0.0, 0.0], [1.0, 0.0], [2.0, 0.0]).is_none());
        assert!(circle_through_three([0.0, 0.0], [0.0, 0.0], [2.0, 0.0]).is_none());
        // Nearly straight (R ~ 1e12) is treated as a line too.
        assert!(circle_through_three([-1.0, 0.0], [0.0, 1e-13], [1.0, 0.0]).is_none());
    }

    #[test]
    fn eq_6_and_7_hand_worked() {
        // Robot at (1, 0) heading north (pi/2); centre 1 m to its left in {R}: (0, 1).
        let pose = Pose::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
        let c = reference_center(&pose, [0.0, 1.0]);
        assert!((c[0] - 0.0).abs() < 1e-12 && c[1].abs() < 1e-12);
        // O_cam = (0, R) in {R} = centre itself when the centre is at (0, R).
        let o = ocam_global(c, 1.0, pose.theta, [0.0, 1.0]);
        assert!(o[0].abs() < 1e-12 && o[1].abs() < 1e-12);
        // Eq (7) agrees with O_cam = p + Rot(theta) (0, R) for an arbitrary case.
        let pose = Pose::new(0.3, -0.2, 0.8);
        let c_r = [0.25, 1.4];
        let c_ref = pose.point_in_world(c_r);
        let o = ocam_global(c_ref, 1.0, pose.theta, c_r);
        let want = pose.point_in_world([0.0, 1.0]);
        assert!((o[0] - want[0]).abs() < 1e-12 && (o[1] - want[1]).abs() < 1e-12);
    }

    #[test]
    fn eq_8_and_9_hand_worked() {
        assert!((heading_from_reference(0.5, 0.2) - 0.3).abs() < 1e-15);
        // Segment straight up the image: no angle error.
        assert_eq!(e_cam([0.1, 0.3], [0.1, 0.1]), 0.0);
        // Head 0.1 right of the tail over 0.1 up: atan(0.1 / -0.1) = -pi/4 (the line turns to
        // the robot's right, so the heading is pi/4 to the left of it).
        assert!((e_cam([0.1, 0.3], [0.2, 0.2]) + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((e_cam([0.1, 0.3], [0.2, 0.3]) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn eq_12_two_forms_agree() {
        let pose = Pose::new(1.7, 0.9, 0.4);
        let c_g = [2.0, 2.0];
        let r = 1.0;
        let c_r = pose.point_in_robot(c_g);
        let ocam = pose.point_in_world([0.0, r]);
        let a = tracking_errors(c_r, r, 0.1);
        let b = tracking_errors_global(c_g, ocam, pose.theta, 0.1);
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-12, "{a:?} {b:?}");
        }
    }

    #[test]
    fn eq_13_error_dynamics_rows_1_and_2() {
        // Finite differences of (e1, e2) along a unicycle step equal eq (13):
        // e1' = -v + (e2 + R) w, e2' = -e1 w.
        use crate::plant::kinematic::unicycle_arc;
        let (v, w, r) = (0.6, 0.9, 1.0);
        let p0 = Pose::new(1.8, 0.8, 0.1);
        let h = 1e-6;
        let p1 = unicycle_arc(p0, v, w, h);
        let (e0, _) = true_errors(&p0, [2.0, 2.0], r);
        let (e1, _) = true_errors(&p1, [2.0, 2.0], r);
        let d1 = (e1[0] - e0[0]) / h;
        let d2 = (e1[1] - e0[1]) / h;
        assert!((d1 - (-v + (e0[1] + r) * w)).abs() < 1e-5, "{d1}");
        assert!((d2 - (-e0[0] * w)).abs() < 1e-5, "{d2}");
    }

    #[test]
    fn truth_on_circle_is_zero() {
        // On the circle at its bottom, heading east (counter-clockwise): all errors zero.
        let (e, c) = true_errors(&Pose::new(2.0, 1.0, 0.0), [2.0, 2.0], 1.0);
        assert!(e.iter().all(|x| x.abs() < 1e-12), "{e:?}");
        assert!((c[1] - 1.0).abs() < 1e-12);
        assert!(e3_from_center(c).abs() < 1e-12);
    }

    #[test]
    fn known_radius_fit_recovers_the_centre() {
        let pts: Vec<[f64; 2]> = (0..6)
            .map(|k| {
                let a = -1.8 + 0.1 * k as f64;
                [1.0 * a.cos(), 1.0 * a.sin() + 1.0]
            })
            .collect();
        let c = fit_known_radius(&pts, 1.0, [0.1, 0.8]).unwrap();
        assert!(c[0].abs() < 1e-9 && (c[1] - 1.0).abs() < 1e-9, "{c:?}");
        assert!(fit_known_radius(&pts[..1], 1.0, [0.0, 1.0]).is_none());
    }

    #[test]
    fn two_point_circle_on_the_left() {
        let c = circle_through_two([-0.5, 0.0], [0.5, 0.0], 1.0).unwrap();
        assert!(c[0].abs() < 1e-12 && (c[1] - 0.75f64.sqrt()).abs() < 1e-12);
        assert!(circle_through_two([0.0, 0.0], [0.0, 0.0], 1.0).is_none());
    }

    #[test]
    fn heading_source_is_selectable() {
        // Robot 0.2 m outside the circle, rotated 0.3 rad: eq (9) gives the angle of sensor
        // 2's chord, the circle option the tangent at the nearest point (= the truth).
        let sc = crate::config::Scenario::default();
        let geo = crate::sensing::GeometricSensing::new(&sc);
        let pose = Pose::new(2.0, 0.8, 0.3);
        let segs = geo.segments(&pose);
        assert!(segs[1].is_some());
        let (e_true, _) = true_errors(&pose, [2.0, 2.0], 1.0);
        let mut paper = Estimator::of(&sc);
        let mut circ = Estimator::of(&sc).with_heading_from_circle(true);
        let a = paper.estimate(&segs, &pose);
        let b = circ.estimate(&segs, &pose);
        assert!(
            (b.e[2] - e_true[2]).abs() < 1e-6,
            "{} vs {}",
            b.e[2],
            e_true[2]
        );
        assert!(
            (a.e[2] - e_true[2]).abs() > 0.01,
            "eq (9) differs off the line"
        );
        assert_eq!(a.e[..2], b.e[..2]);
    }

    #[test]
    fn estimator_hold_uses_odometry() {
        let rig = SensorRig::new(&Sensors::default(), 1.0);
        let mut est = Estimator::new(rig, 1.0, true, Some([2.0, 2.0]));
        let pose = Pose::new(2.0, 1.0, 0.0);
        let e = est.estimate(&[None, None, None], &pose);
        assert_eq!(e.mode, EstimateMode::Hold);
        assert!(e.e.iter().all(|x| x.abs() < 1e-12), "{:?}", e.e);
    }

    fn arb_point() -> impl Strategy<Value = [f64; 2]> {
        (-10.0f64..10.0, -10.0f64..10.0).prop_map(|(x, y)| [x, y])
    }

    proptest! {
        #[test]
        fn eq_5_recovers_circle(cx in -5.0f64..5.0, cy in -5.0f64..5.0, r in 0.1f64..5.0,
                                a in 0.0f64..std::f64::consts::TAU, da in 0.3f64..2.0, db in 0.3f64..2.0) {
            let p = |t: f64| [cx + r * t.cos(), cy + r * t.sin()];
            let c = circle_through_three(p(a), p(a + da), p(a + da + db)).unwrap();
            prop_assert!((c[0] - cx).abs() < 1e-6 * (1.0 + r) && (c[1] - cy).abs() < 1e-6 * (1.0 + r));
        }

        #[test]
        fn eq_5_never_nan(p1 in arb_point(), p2 in arb_point(), p3 in arb_point()) {
            if let Some(c) = circle_through_three(p1, p2, p3) {
                prop_assert!(c[0].is_finite() && c[1].is_finite());
            }
        }

        #[test]
        fn frames_round_trip(x in -5.0f64..5.0, y in -5.0f64..5.0, th in -std::f64::consts::PI..std::f64::consts::PI,
                             q in arb_point(), i in 0usize..3) {
            let pose = Pose::new(x, y, th);
            let rig = SensorRig::new(&Sensors::default(), 1.0);
            // {Ci} -> {R} -> {G} -> {R} -> {Ci} is the identity.
            let g = pose.point_in_world(rig.robot_from_sensor(i, q));
            let back = rig.sensor_from_robot(i, pose.point_in_robot(g));
            prop_assert!((back[0] - q[0]).abs() < 1e-9 && (back[1] - q[1]).abs() < 1e-9);
        }
    }
}
