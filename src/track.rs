//! The line path and the sensor geometry on the robot (frames {G}, {R}, {Ci} of the paper).
//!
//! Conventions (DESIGN.md): {G} x east, y north; {R} x forward, y left, origin at the robot
//! centre (axle midpoint); {Ci} origin at the top-left corner of camera i's ground footprint,
//! x to the right of the image (= -y_R), y down the image (= -x_R).

use serde::Serialize;

use crate::config::{Scenario, Sensors, Track};

/// Wraps an angle to (-pi, pi], rad.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut x = a % two_pi;
    if x <= -std::f64::consts::PI {
        x += two_pi;
    } else if x > std::f64::consts::PI {
        x -= two_pi;
    }
    x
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
    /// A pose from its parts.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// Eq (1): a point given in {R} expressed in {G}.
    pub fn to_global(&self, p_r: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [
            self.x + c * p_r[0] - s * p_r[1],
            self.y + s * p_r[0] + c * p_r[1],
        ]
    }

    /// Inverse of eq (1): a point given in {G} expressed in {R}.
    pub fn to_robot(&self, p_g: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        let dx = p_g[0] - self.x;
        let dy = p_g[1] - self.y;
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// Start pose of a scenario.
    pub fn start_of(sc: &Scenario) -> Self {
        Self::new(sc.robot.start.x, sc.robot.start.y, sc.start_theta())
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
    /// The circle of a `[track]` section.
    pub fn from_track(t: &Track) -> Self {
        Self {
            center: t.center,
            radius: t.radius,
            line_width: t.line_width,
        }
    }

    /// Signed distance of a point from the centreline, m (positive outside the circle).
    pub fn radial_error(&self, p: [f64; 2]) -> f64 {
        (p[0] - self.center[0]).hypot(p[1] - self.center[1]) - self.radius
    }

    /// Direction of travel (counter-clockwise tangent) at the point of the circle nearest to
    /// `p`, rad. At the centre itself (no nearest point) the tangent at angle 0 is used.
    pub fn tangent_angle_at_nearest(&self, p: [f64; 2]) -> f64 {
        let dx = p[0] - self.center[0];
        let dy = p[1] - self.center[1];
        let phi = if dx == 0.0 && dy == 0.0 {
            0.0
        } else {
            dy.atan2(dx)
        };
        wrap_angle(phi + std::f64::consts::FRAC_PI_2)
    }
}

/// Where the three Pixy2 sensors sit on the robot, and what each sees of the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorRig {
    /// Lens centres in {R} (sensor 1 ahead, 2 at the robot centre, 3 behind), m.
    pub lens: [[f64; 2]; 3],
    /// Lens height above the floor, m.
    pub height: f64,
    /// Ground footprint (w across the image x axis, l along the image y axis), m.
    pub footprint: [f64; 2],
}

impl SensorRig {
    /// Assumption 3: the lens centres lie on an arc of radius R centred at O_cam = (0, R) in
    /// {R}; sensor 2 at the robot centre, sensors 1 and 3 `spacing` ahead and behind, both
    /// offset left by R - sqrt(R^2 - d^2).
    pub fn new(sensors: &Sensors, radius: f64) -> Self {
        let d = sensors.spacing;
        let off = radius - (radius * radius - d * d).max(0.0).sqrt();
        let w = 2.0 * sensors.height * (0.5 * sensors.fov_deg[0].to_radians()).tan();
        let l = 2.0 * sensors.height * (0.5 * sensors.fov_deg[1].to_radians()).tan();
        Self {
            lens: [[d, off], [0.0, 0.0], [-d, off]],
            height: sensors.height,
            footprint: [w, l],
        }
    }

    /// The rig of a scenario.
    pub fn of(sc: &Scenario) -> Self {
        Self::new(&sc.sensors, sc.track.radius)
    }

    /// (d_xi, d_yi) of eqs (2)-(4) as signed coordinates: the origin of {Ci} (top-left corner
    /// of the footprint: the forward-left corner) in {R}, m. The paper writes sensor 3's as
    /// `-d_x3` with d_x3 a distance; here the sign is carried by the value itself.
    pub fn origin(&self, i: usize) -> [f64; 2] {
        [
            self.lens[i][0] + 0.5 * self.footprint[1],
            self.lens[i][1] + 0.5 * self.footprint[0],
        ]
    }

    /// Eqs (2)-(4): a point in {Ci} (m) expressed in {R}:
    /// `[Rx, Ry] = Rot(pi/2) diag(1, -1) [Cx, Cy] + [d_x, d_y]`, i.e. Rx = d_x - Cy,
    /// Ry = d_y - Cx.
    pub fn sensor_to_robot(&self, i: usize, c: [f64; 2]) -> [f64; 2] {
        sensor_to_robot(c, self.origin(i))
    }

    /// Inverse of eqs (2)-(4): a point in {R} expressed in {Ci}, m.
    pub fn robot_to_sensor(&self, i: usize, p: [f64; 2]) -> [f64; 2] {
        let o = self.origin(i);
        [o[1] - p[1], o[0] - p[0]]
    }

    /// Footprint corners of sensor `i` in {G} for a robot pose (top-left, top-right,
    /// bottom-right, bottom-left as seen in the image), m.
    pub fn footprint_corners(&self, i: usize, pose: &Pose) -> [[f64; 2]; 4] {
        let [w, l] = self.footprint;
        [[0.0, 0.0], [w, 0.0], [w, l], [0.0, l]].map(|c| pose.to_global(self.sensor_to_robot(i, c)))
    }
}

/// Eqs (2)-(4) with an explicit origin `(d_x, d_y)` of {Ci} in {R}: the rotation by pi/2 of
/// the mirrored sensor coordinates, `[[cos, sin], [-sin, cos]](pi/2) * diag(1, -1) * c + d`.
pub fn sensor_to_robot(c: [f64; 2], d: [f64; 2]) -> [f64; 2] {
    let (s, co) = std::f64::consts::FRAC_PI_2.sin_cos();
    // diag(1, -1) * c
    let m = [c[0], -c[1]];
    // [[cos, sin], [-sin, cos]] * m
    [co * m[0] + s * m[1] + d[0], -s * m[0] + co * m[1] + d[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        use std::f64::consts::PI;
        assert!((wrap_angle(PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(0.1 + 4.0 * PI) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn eqs_2_to_4_hand_worked() {
        // Origin at (0.2, 0.3) in {R}; image point (0.1, 0.05) m: Rx = 0.2 - 0.05, Ry = 0.3 - 0.1.
        let p = sensor_to_robot([0.1, 0.05], [0.2, 0.3]);
        assert!((p[0] - 0.15).abs() < 1e-15 && (p[1] - 0.2).abs() < 1e-15);
    }

    #[test]
    fn rig_matches_assumption_3() {
        let s = Sensors::default();
        let rig = SensorRig::new(&s, 1.0);
        // Each lens is at distance R from O_cam = (0, R).
        for l in rig.lens {
            let d = l[0].hypot(l[1] - 1.0);
            assert!((d - 1.0).abs() < 1e-12);
        }
        // Footprint of a 60 x 40 degree lens at 0.45 m.
        assert!((rig.footprint[0] - 0.9 * (30f64).to_radians().tan()).abs() < 1e-12);
        assert!((rig.footprint[1] - 0.9 * (20f64).to_radians().tan()).abs() < 1e-12);
        // The image centre maps onto the lens centre.
        for i in 0..3 {
            let c = rig.sensor_to_robot(i, [0.5 * rig.footprint[0], 0.5 * rig.footprint[1]]);
            assert!((c[0] - rig.lens[i][0]).abs() < 1e-12);
            assert!((c[1] - rig.lens[i][1]).abs() < 1e-12);
            let back = rig.robot_to_sensor(i, c);
            assert!((back[0] - 0.5 * rig.footprint[0]).abs() < 1e-12);
        }
        // Sensor 3's origin x is the paper's -d_x3 (behind the lens by less than l/2 here).
        assert!(rig.origin(2)[0] < rig.origin(1)[0]);
    }

    #[test]
    fn pose_round_trip() {
        let p = Pose::new(1.0, 2.0, 0.7);
        let g = p.to_global([0.3, -0.2]);
        let r = p.to_robot(g);
        assert!((r[0] - 0.3).abs() < 1e-12 && (r[1] + 0.2).abs() < 1e-12);
    }
}
