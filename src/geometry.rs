//! The one model of the world's geometry: frames, robot poses, the sensor rig on the robot and
//! the circular line. The plant, the estimator, the scene and the renderer all use these types;
//! nothing here depends on the scenario format (`track` builds them from a scenario).
//!
//! Frames (the paper's; see ARCHITECTURE.md), all in metres and radians:
//! - {G}, the world: x east, y north, z up, the floor at z = 0.
//! - {R}, the robot: origin at the robot centre (midpoint of the driving-wheel axle), x forward,
//!   y left.
//! - {Ci}, sensor i: origin at the top-left corner of camera i's ground footprint as seen in
//!   its image, x to the right of the image (= -y_R), y down the image (= -x_R).
//!
//! Names say the frame: a point is named for the frame it is given in (`point_in_world`,
//! `point_in_robot`, `point_in_sensor`), a transform for the frames it maps between, target
//! first (`world_from_robot` takes a point in {R} to {G}).

use serde::Serialize;

pub mod path;

/// Wraps an angle to (-pi, pi], rad.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    // `a % 2 pi` is exact, so for |a| < 2 pi it is `a` itself: the remainder (a call into
    // the maths library) is needed only for larger angles. Same bits either way.
    let mut x = if a.abs() < two_pi { a } else { a % two_pi };
    if x <= -std::f64::consts::PI {
        x += two_pi;
    } else if x > std::f64::consts::PI {
        x -= two_pi;
    }
    x
}

/// A rigid transform of the plane, `q = Rot(angle) p + translation`, with its sine and cosine
/// computed once. Written out by hand (not `nalgebra::Isometry2`) so that the order of the
/// floating-point operations, and with it every logged number, is fixed here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform2 {
    translation: [f64; 2],
    sin: f64,
    cos: f64,
}

impl Transform2 {
    /// The transform that rotates by `angle` (rad) and then translates by `translation` (m).
    pub fn new(translation: [f64; 2], angle: f64) -> Self {
        let (sin, cos) = angle.sin_cos();
        Self {
            translation,
            sin,
            cos,
        }
    }

    /// The transform that rotates by the angle whose sine and cosine are `sin_cos` and then
    /// translates by `translation` (m): [`Self::new`] for a caller that has `angle.sin_cos()`
    /// already (the same transform, to the bit, when they are that angle's).
    pub fn from_sin_cos(translation: [f64; 2], sin_cos: (f64, f64)) -> Self {
        let (sin, cos) = sin_cos;
        Self {
            translation,
            sin,
            cos,
        }
    }

    /// The image of point `p`, m.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        [
            self.translation[0] + c * p[0] - s * p[1],
            self.translation[1] + s * p[0] + c * p[1],
        ]
    }

    /// The image of direction `d` (rotation only).
    pub fn rotate(&self, d: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        [c * d[0] - s * d[1], s * d[0] + c * d[1]]
    }

    /// The point whose image is `q`, m (the inverse transform).
    pub fn apply_inverse(&self, q: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        let dx = q[0] - self.translation[0];
        let dy = q[1] - self.translation[1];
        [c * dx + s * dy, -s * dx + c * dy]
    }
}

/// A pose of the robot centre in {G}: x, y in m, theta in rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Pose {
    /// x in {G}, m.
    pub x: f64,
    /// y in {G}, m.
    pub y: f64,
    /// Heading in {G}, rad.
    pub theta: f64,
}

impl Pose {
    /// A pose from its parts: position (m) and heading (rad) in {G}.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// Eq (1) as a transform: {R} -> {G}.
    pub fn world_from_robot(&self) -> Transform2 {
        Transform2::new([self.x, self.y], self.theta)
    }

    /// Eq (1): a point given in {R} expressed in {G}, m.
    pub fn point_in_world(&self, point_in_robot: [f64; 2]) -> [f64; 2] {
        self.world_from_robot().apply(point_in_robot)
    }

    /// Inverse of eq (1): a point given in {G} expressed in {R}, m.
    pub fn point_in_robot(&self, point_in_world: [f64; 2]) -> [f64; 2] {
        self.world_from_robot().apply_inverse(point_in_world)
    }
}

/// The circular line path, travelled counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Circle {
    /// Centre in {G}, m.
    pub center: [f64; 2],
    /// Radius R, m.
    pub radius: f64,
    /// Width of the painted band, m.
    pub line_width: f64,
}

impl Circle {
    /// A circle of centre `center` (m in {G}), radius `radius` (m) and a painted band
    /// `line_width` (m) wide.
    pub fn new(center: [f64; 2], radius: f64, line_width: f64) -> Self {
        Self {
            center,
            radius,
            line_width,
        }
    }

    /// Signed distance of a point in {G} from the centreline, m (positive outside the circle).
    pub fn radial_error(&self, point_in_world: [f64; 2]) -> f64 {
        let p = point_in_world;
        (p[0] - self.center[0]).hypot(p[1] - self.center[1]) - self.radius
    }

    /// Direction of travel (counter-clockwise tangent) in {G} at the point of the circle
    /// nearest to `point_in_world`, rad. At the centre itself (no nearest point) the tangent at
    /// angle 0 is used.
    pub fn tangent_angle_at_nearest(&self, point_in_world: [f64; 2]) -> f64 {
        let dx = point_in_world[0] - self.center[0];
        let dy = point_in_world[1] - self.center[1];
        let phi = if dx == 0.0 && dy == 0.0 {
            0.0
        } else {
            dy.atan2(dx)
        };
        wrap_angle(phi + std::f64::consts::FRAC_PI_2)
    }
}

/// Where the three Pixy2 sensors sit on the robot, how they are built, and what each sees of
/// the floor: the one description of the cameras that the estimator, the scene and the
/// renderer share.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorRig {
    /// Lens centres in {R} (sensor 1 ahead, 2 at the robot centre, 3 behind), m.
    pub lens: [[f64; 2]; 3],
    /// Lens height above the floor, m.
    pub height: f64,
    /// Field of view along image x and image y, degrees.
    pub fov_deg: [f64; 2],
    /// Image size (x, y), px.
    pub resolution: [u32; 2],
    /// Ground footprint (w across the image x axis, l along the image y axis), m:
    /// `2 h tan(fov / 2)`.
    pub footprint: [f64; 2],
}

impl SensorRig {
    /// Assumption 3: the lens centres lie on an arc of radius `track_radius` (R, m) centred at
    /// O_cam = (0, R) in {R}; sensor 2 at the robot centre, sensors 1 and 3 `spacing` (m)
    /// ahead and behind, both offset left by R - sqrt(R^2 - d^2). Each lens looks straight
    /// down from `height` (m) with a `fov_deg` (degrees) field of view onto a `resolution`
    /// (px) image.
    pub fn on_track_arc(
        spacing: f64,
        track_radius: f64,
        height: f64,
        fov_deg: [f64; 2],
        resolution: [u32; 2],
    ) -> Self {
        let d = spacing;
        let r = track_radius;
        let off = r - (r * r - d * d).max(0.0).sqrt();
        let w = 2.0 * height * (0.5 * fov_deg[0].to_radians()).tan();
        let l = 2.0 * height * (0.5 * fov_deg[1].to_radians()).tan();
        Self {
            lens: [[d, off], [0.0, 0.0], [-d, off]],
            height,
            fov_deg,
            resolution,
            footprint: [w, l],
        }
    }

    /// (d_xi, d_yi) of eqs (2)-(4) as signed coordinates: the origin of {Ci} (top-left corner
    /// of the footprint: the forward-left corner) in {R}, m. The paper writes sensor 3's as
    /// `-d_x3` with d_x3 a distance; here the sign is carried by the value itself.
    pub fn sensor_origin_in_robot(&self, i: usize) -> [f64; 2] {
        [
            self.lens[i][0] + 0.5 * self.footprint[1],
            self.lens[i][1] + 0.5 * self.footprint[0],
        ]
    }

    /// Eqs (2)-(4): a point in {Ci} (m) expressed in {R}:
    /// `[Rx, Ry] = Rot(pi/2) diag(1, -1) [Cx, Cy] + [d_x, d_y]`, i.e. Rx = d_x - Cy,
    /// Ry = d_y - Cx.
    pub fn robot_from_sensor(&self, i: usize, point_in_sensor: [f64; 2]) -> [f64; 2] {
        robot_from_sensor(point_in_sensor, self.sensor_origin_in_robot(i))
    }

    /// Inverse of eqs (2)-(4): a point in {R} expressed in {Ci}, m.
    pub fn sensor_from_robot(&self, i: usize, point_in_robot: [f64; 2]) -> [f64; 2] {
        let o = self.sensor_origin_in_robot(i);
        [o[1] - point_in_robot[1], o[0] - point_in_robot[0]]
    }

    /// Lens centre of sensor `i` in {G} for a robot at `pose`, m (x, y, and the height z).
    pub fn lens_in_world(&self, i: usize, pose: &Pose) -> [f64; 3] {
        let l = pose.point_in_world(self.lens[i]);
        [l[0], l[1], self.height]
    }
}

/// Eqs (2)-(4) with an explicit origin `(d_x, d_y)` of {Ci} in {R}: the rotation by pi/2 of
/// the mirrored sensor coordinates, `[[cos, sin], [-sin, cos]](pi/2) * diag(1, -1) * c + d`.
/// Takes a point in {Ci} to {R}, m.
pub fn robot_from_sensor(point_in_sensor: [f64; 2], sensor_origin_in_robot: [f64; 2]) -> [f64; 2] {
    let c = point_in_sensor;
    let d = sensor_origin_in_robot;
    let (s, co) = std::f64::consts::FRAC_PI_2.sin_cos();
    // diag(1, -1) * c
    let m = [c[0], -c[1]];
    // [[cos, sin], [-sin, cos]] * m
    [co * m[0] + s * m[1] + d[0], -s * m[0] + co * m[1] + d[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_rig() -> SensorRig {
        SensorRig::on_track_arc(0.25, 1.0, 0.45, [60.0, 40.0], [316, 208])
    }

    #[test]
    fn wrap_is_half_open() {
        use std::f64::consts::PI;
        assert!((wrap_angle(PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(0.1 + 4.0 * PI) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn wrap_skips_the_remainder_to_the_bit() {
        use std::f64::consts::{PI, TAU};
        // The remainder taken always, as the wrap was first written.
        let plain = |a: f64| {
            let mut x = a % TAU;
            if x <= -PI {
                x += TAU;
            } else if x > PI {
                x -= TAU;
            }
            x
        };
        let mut cases = vec![
            0.0,
            -0.0,
            PI,
            -PI,
            TAU,
            -TAU,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
        ];
        for a in [PI, TAU, 3.0 * PI] {
            cases.extend([a.next_up(), a.next_down(), -a.next_up(), -a.next_down()]);
        }
        cases.extend((-2000..=2000).map(|k| k as f64 * 0.00731 * PI));
        for a in cases {
            assert_eq!(wrap_angle(a).to_bits(), plain(a).to_bits(), "{a}");
        }
    }

    #[test]
    fn eqs_2_to_4_hand_worked() {
        // Origin at (0.2, 0.3) in {R}; image point (0.1, 0.05) m: Rx = 0.2 - 0.05, Ry = 0.3 - 0.1.
        let p = robot_from_sensor([0.1, 0.05], [0.2, 0.3]);
        assert!((p[0] - 0.15).abs() < 1e-15 && (p[1] - 0.2).abs() < 1e-15);
    }

    #[test]
    fn rig_matches_assumption_3() {
        let rig = paper_rig();
        // Each lens is at distance R from O_cam = (0, R).
        for l in rig.lens {
            let d = l[0].hypot(l[1] - 1.0);
            assert!((d - 1.0).abs() < 1e-12);
        }
        assert!(rig.lens[0][0] > 0.0 && rig.lens[2][0] < 0.0 && rig.lens[0][1] > 0.0);
        // Footprint of a 60 x 40 degree lens at 0.45 m.
        assert!((rig.footprint[0] - 0.9 * (30f64).to_radians().tan()).abs() < 1e-12);
        assert!((rig.footprint[1] - 0.9 * (20f64).to_radians().tan()).abs() < 1e-12);
        // The image centre maps onto the lens centre.
        for i in 0..3 {
            let c = rig.robot_from_sensor(i, [0.5 * rig.footprint[0], 0.5 * rig.footprint[1]]);
            assert!((c[0] - rig.lens[i][0]).abs() < 1e-12);
            assert!((c[1] - rig.lens[i][1]).abs() < 1e-12);
            let back = rig.sensor_from_robot(i, c);
            assert!((back[0] - 0.5 * rig.footprint[0]).abs() < 1e-12);
        }
        // Sensor 3's origin x is the paper's -d_x3 (behind the lens by less than l/2 here).
        assert!(rig.sensor_origin_in_robot(2)[0] < rig.sensor_origin_in_robot(1)[0]);
    }

    #[test]
    fn lens_in_world_follows_the_pose() {
        let rig = paper_rig();
        // Heading north: lens 1 is 0.25 m north of the robot centre and offset west (left).
        let pose = Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let l = rig.lens_in_world(0, &pose);
        assert!((l[0] - (1.0 - rig.lens[0][1])).abs() < 1e-12);
        assert!((l[1] - 2.25).abs() < 1e-12);
        assert_eq!(l[2], 0.45);
        assert_eq!(rig.lens_in_world(1, &pose), [1.0, 2.0, 0.45]);
    }

    #[test]
    fn pose_round_trip() {
        let p = Pose::new(1.0, 2.0, 0.7);
        let g = p.point_in_world([0.3, -0.2]);
        let r = p.point_in_robot(g);
        assert!((r[0] - 0.3).abs() < 1e-12 && (r[1] + 0.2).abs() < 1e-12);
        // Directions turn but do not move.
        let t = p.world_from_robot();
        let d = t.rotate([1.0, 0.0]);
        assert!((d[0] - 0.7f64.cos()).abs() < 1e-15 && (d[1] - 0.7f64.sin()).abs() < 1e-15);
    }

    #[test]
    fn circle_errors_and_tangent() {
        let c = Circle::new([2.0, 2.0], 1.0, 0.02);
        assert!((c.radial_error([3.5, 2.0]) - 0.5).abs() < 1e-15);
        assert!((c.radial_error([2.0, 2.5]) + 0.5).abs() < 1e-15);
        // East of the centre the counter-clockwise tangent points north.
        let t = c.tangent_angle_at_nearest([3.0, 2.0]);
        assert!((t - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!(
            (c.tangent_angle_at_nearest([2.0, 2.0]) - std::f64::consts::FRAC_PI_2).abs() < 1e-15
        );
    }
}
