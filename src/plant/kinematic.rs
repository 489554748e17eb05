//! The paper's kinematic plant: eq (10) integrated exactly.
//!
//! Eq (10) describes the tracking point O_cam = (0, R) in {R}; it is the unicycle
//! x' = v cos(theta), y' = v sin(theta), theta' = w of the robot centre seen from a point
//! offset by R to the left. With (v, w) held over a step the unicycle moves along a circular
//! arc, which is integrated in closed form (no Euler error), and O_cam follows from the pose.
//! Wheels follow their targets instantly and never slip. Since the arc is exact for any
//! length, a hold of n steps is integrated as one arc of n dt (`step_many`); encoders and
//! odometry are then updated once per hold, as a robot reading its encoders at the control
//! rate would.

pub use super::arc::unicycle_arc;
use super::arc::unicycle_arc_from;
use super::history::{flat, Arcs, Hold};
use super::sensors::{wheel_radii, Encoders, Gyro};
use super::{history_len, Odometry, Plant, PlantError, PlantState};
use crate::config::Scenario;
use crate::geometry::{Pose, Transform2};

/// Eq (10) integrated exactly with wheels that follow their targets instantly.
#[derive(Debug, Clone)]
pub struct KinematicPlant {
    r: f64,
    b: f64,
    /// Each wheel's true radius (right, left), m.
    radii: [f64; 2],
    encoders: Encoders,
    gyro: Gyro,
    target: [f64; 2],
    wheel_angle: [f64; 2],
    mu: f64,
    odo: Odometry,
    state: PlantState,
    /// The recent holds, for [`Plant::chassis_at`].
    arcs: Arcs,
    /// Sine and cosine of the heading of `state.pose` (`state.pose.theta.sin_cos()`): for
    /// the next step's arc, and for [`Plant::world_from_robot`].
    heading_trig: (f64, f64),
}

impl KinematicPlant {
    /// A plant at the scenario's start pose.
    pub fn new(sc: &Scenario) -> Self {
        let pose = Pose::start_of(sc);
        let r = sc.robot.wheel_radius;
        let b = sc.robot.half_track;
        let cpr = sc.motors.encoder_cpr;
        let mu = sc.floor.mu;
        Self {
            r,
            b,
            radii: wheel_radii(sc),
            encoders: Encoders::new(sc),
            gyro: Gyro::new(sc),
            target: [0.0, 0.0],
            wheel_angle: [0.0, 0.0],
            mu,
            odo: Odometry::new(pose, [0, 0], r, cpr, b),
            state: PlantState {
                pose,
                odometry: pose,
                mu: [mu, mu],
                axle_height: r,
                ..PlantState::default()
            },
            // Every hold is at least one step long.
            arcs: Arcs::new(history_len(sc.plant.dt), pose),
            heading_trig: pose.theta.sin_cos(),
        }
    }
}

impl Plant for KinematicPlant {
    fn set_wheel_targets(&mut self, right: f64, left: f64) {
        self.target = [right, left];
    }

    fn step(&mut self, dt: f64) -> Result<(), PlantError> {
        self.step_many(dt, 1)
    }

    fn step_many(&mut self, dt: f64, n: u64) -> Result<(), PlantError> {
        let dt = dt * n as f64;
        let [wr, wl] = self.target;
        // Inverse of eq (11): v = r (wr + wl) / 2, w = r (wr - wl) / (2 b), with each wheel's
        // true radius when they differ from r.
        let (v, w) = if self.radii == [self.r; 2] {
            (
                self.r * (wr + wl) / 2.0,
                self.r * (wr - wl) / (2.0 * self.b),
            )
        } else {
            let [rr, rl] = self.radii;
            (
                (rr * wr + rl * wl) / 2.0,
                (rr * wr - rl * wl) / (2.0 * self.b),
            )
        };
        let (pose, trig) = unicycle_arc_from(self.state.pose, Some(self.heading_trig), v, w, dt);
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite()) {
            return Err(PlantError::Diverged {
                t: self.state.t + dt,
            });
        }
        // Computed here where the arc did not (a straight step, or a wrapped heading): the
        // tick's sensing and control map points of this pose.
        self.heading_trig = trig.unwrap_or_else(|| pose.theta.sin_cos());
        self.wheel_angle[0] += wr * dt;
        self.wheel_angle[1] += wl * dt;
        let enc = [
            self.encoders.read(self.wheel_angle[0], wr),
            self.encoders.read(self.wheel_angle[1], wl),
        ];
        let gyro = self.gyro.read(w, dt);
        let odometry = self.odo.update(enc);
        self.arcs.push(Hold {
            t0: self.state.t,
            t1: self.state.t + dt,
            start: self.state.pose,
            end: pose,
            v,
            w,
        });
        self.state = PlantState {
            t: self.state.t + dt,
            pose,
            v,
            w,
            wheel_speed: [wr, wl],
            encoder: enc,
            slip: [0.0, 0.0],
            lateral_slip: [0.0, 0.0],
            mu: [self.mu, self.mu],
            odometry,
            z: 0.0,
            roll: 0.0,
            pitch: 0.0,
            axle_height: self.r,
            drive: None,
            gyro,
        };
        Ok(())
    }

    fn state(&self) -> &PlantState {
        &self.state
    }

    fn world_from_robot(&self) -> Transform2 {
        let p = &self.state.pose;
        Transform2::from_sin_cos([p.x, p.y], self.heading_trig)
    }

    /// Exact: the arc the hold containing `t` integrated, evaluated at `t`.
    fn chassis_at(&self, t: f64) -> nalgebra::Isometry3<f64> {
        flat(self.arcs.at(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chassis_at_reproduces_the_arcs() {
        let sc = Scenario::default();
        let mut p = KinematicPlant::new(&sc);
        let start = p.state().pose;
        p.set_wheel_targets(12.0, 8.0);
        p.step_many(0.001, 17).unwrap();
        let mid_hold = p.state().clone();
        p.set_wheel_targets(5.0, 9.0);
        p.step_many(0.001, 16).unwrap();
        // The ends of the holds are the states reached.
        assert_eq!(p.chassis_at(p.state().t), p.state().chassis());
        assert_eq!(p.chassis_at(mid_hold.t), flat(mid_hold.pose));
        // Inside a hold: the same arc, integrated to t.
        let v = sc.robot.wheel_radius * 10.0;
        let w = sc.robot.wheel_radius * 4.0 / (2.0 * sc.robot.half_track);
        let want = unicycle_arc(start, v, w, 0.0071);
        let got = p.chassis_at(0.0071);
        assert!((got.translation.x - want.x).abs() < 1e-15);
        assert!((got.translation.y - want.y).abs() < 1e-15);
        assert!((got.rotation.euler_angles().2 - want.theta).abs() < 1e-15);
        // Clamped before the start and after now; flat throughout.
        assert_eq!(p.chassis_at(-1.0), flat(start));
        assert_eq!(p.chassis_at(10.0), p.state().chassis());
        assert_eq!(got.translation.z, 0.0);
    }

    #[test]
    fn held_heading_trig_is_the_poses() {
        // Turns both ways across the +-pi wrap, and straight holds.
        let sc = Scenario::default();
        let mut p = KinematicPlant::new(&sc);
        for k in 0..600 {
            let (r, l) = match k % 5 {
                0 => (7.0, 7.0),
                1 | 2 => (15.0, 2.0),
                _ => (1.0, 14.0),
            };
            p.set_wheel_targets(r, l);
            p.step_many(0.001, 17).unwrap();
            let want = p.state().pose.world_from_robot();
            let got = p.world_from_robot();
            for q in [[0.3, -0.2], [0.0, 1.0]] {
                assert_eq!(
                    got.apply(q).map(f64::to_bits),
                    want.apply(q).map(f64::to_bits)
                );
            }
        }
    }

    #[test]
    fn eq_10_tracking_point_velocity() {
        // Finite difference of O_cam = p + R(-sin, cos) matches eq (10):
        // [x', y', th'] = [[cos, -R cos], [sin, -R sin], [0, 1]] [v, w].
        let big_r = 1.0;
        let (v, w) = (0.7, 0.4);
        let p0 = Pose::new(1.0, 0.5, 0.3);
        let h = 1e-6;
        let p1 = unicycle_arc(p0, v, w, h);
        let ocam = |p: Pose| [p.x - big_r * p.theta.sin(), p.y + big_r * p.theta.cos()];
        let (a, b) = (ocam(p0), ocam(p1));
        let vx = (b[0] - a[0]) / h;
        let vy = (b[1] - a[1]) / h;
        let th = p0.theta;
        assert!(
            (vx - (th.cos() * v - big_r * th.cos() * w)).abs() < 1e-5,
            "{vx}"
        );
        assert!(
            (vy - (th.sin() * v - big_r * th.sin() * w)).abs() < 1e-5,
            "{vy}"
        );
    }
}
