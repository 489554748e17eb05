//! The robot's motion: the `Plant` trait and its implementations.
//!
//! A plant takes wheel-speed targets (eq (11)'s output, rad/s) and advances by fixed steps;
//! it reports ground truth and what on-board sensors measure (wheel speeds, encoder counts).

use serde::Serialize;

use crate::config::{InvalidKey, PlantModel, Scenario};
use crate::geometry::{wrap_angle, Pose};

pub mod arc;
pub mod friction;
mod history;
pub mod kinematic;
pub mod motor;
pub mod rapier;
pub mod sensors;

pub use friction::FrictionMap;
pub use kinematic::KinematicPlant;
pub use motor::DriveState;
pub use rapier::{RapierPlant, WheelJoints};

/// Failures of a plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// The state became NaN or infinite.
    #[error("the plant state diverged (non-finite pose) at t = {t} s")]
    Diverged {
        /// Simulated time, s.
        t: f64,
    },
    /// The scenario asks for something this plant cannot build (see [`validate`]).
    #[error(transparent)]
    Invalid(#[from] InvalidKey),
    /// rapier refused to create a multibody joint of the robot (a joint that would close a
    /// loop, or bodies already jointed).
    #[error("rapier refused the multibody joint of the {joint}")]
    JointRefused {
        /// Which joint: `right wheel`, `left wheel` or `caster slide`.
        joint: &'static str,
    },
}

/// What a plant reports after each step. Index 0 is the right wheel, 1 the left.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct PlantState {
    /// Simulated time, s.
    pub t: f64,
    /// Ground-truth pose of the robot centre in {G}.
    pub pose: Pose,
    /// Ground-truth forward speed of the robot centre, m/s.
    pub v: f64,
    /// Ground-truth yaw rate, rad/s.
    pub w: f64,
    /// Measured wheel angular speeds (right, left), rad/s.
    pub wheel_speed: [f64; 2],
    /// Encoder counts (right, left), quantised.
    pub encoder: [i64; 2],
    /// Longitudinal slip (right, left): (r w - v_contact) / max(|r w|, |v_contact|, eps).
    pub slip: [f64; 2],
    /// Lateral slip speed of each wheel's contact point, m/s.
    pub lateral_slip: [f64; 2],
    /// Friction coefficient under each wheel.
    pub mu: [f64; 2],
    /// Dead-reckoned pose from the encoder counts.
    pub odometry: Pose,
    /// Height of the 3D robot frame's origin above its rest height on a flat floor, m (0 at
    /// rest; see [`PlantState::chassis`]). Always 0 for the kinematic plant.
    pub z: f64,
    /// Roll of the chassis about x_R, rad, right-handed: positive lifts the left side (+y_R)
    /// and lowers the right. Always 0 for the kinematic plant.
    pub roll: f64,
    /// Pitch of the chassis about y_R (pointing left), rad, right-handed: positive lowers the
    /// nose (+x_R), as when braking while driving forward. Always 0 for the kinematic plant.
    pub pitch: f64,
    /// Height of the driving-wheel axle midpoint above the 3D robot frame's origin, in that
    /// frame, m: the wheel radius less the tyres' rest sinkage for the rapier plant, the wheel
    /// radius for the kinematic plant. `pose` (x, y) is the axle midpoint's projection on the
    /// floor, so the frame's origin follows from it, the attitude and this height.
    pub axle_height: f64,
    /// The `dc` motors' drivers (right, left): duty, current, torque, saturation; `None` for
    /// the ideal motors and the kinematic plant.
    pub drive: Option<[DriveState; 2]>,
    /// The yaw-rate gyro's reading over the last hold, rad/s (see `[imu]`).
    pub gyro: f64,
}

impl PlantState {
    /// The chassis' rotation in {G}: R = Rz(theta) Ry(pitch) Rx(roll) (yaw, pitch, roll
    /// applied about the moving axes z, y, x; nalgebra's `from_euler_angles(roll, pitch,
    /// yaw)`).
    pub fn attitude(&self) -> nalgebra::UnitQuaternion<f64> {
        nalgebra::UnitQuaternion::from_euler_angles(self.roll, self.pitch, self.pose.theta)
    }

    /// Pose of the 3D robot frame in {G}: maps points given in that frame (x forward, y left,
    /// z up, origin on the floor plane below the axle midpoint when the robot stands at rest
    /// on a flat floor) to {G}, m. The frame is rigid with the chassis: its origin is
    /// `axle_height` below the axle midpoint along the chassis' own z, so pitch and roll
    /// rotate it about the axle. With z = roll = pitch = 0 (the kinematic plant) it is
    /// (x, y, 0) and the heading theta about z.
    pub fn chassis(&self) -> nalgebra::Isometry3<f64> {
        let rot = self.attitude();
        let up = rot * nalgebra::Vector3::new(0.0, 0.0, self.axle_height);
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(self.pose.x - up.x, self.pose.y - up.y, self.z),
            rot,
        )
    }
}

/// A robot plant: wheel-speed targets in, fixed steps, state out.
pub trait Plant: Send {
    /// Sets the wheel angular-speed targets (right, left), rad/s, held until the next call.
    fn set_wheel_targets(&mut self, right: f64, left: f64);
    /// Advances the simulation by `dt` seconds.
    fn step(&mut self, dt: f64) -> Result<(), PlantError>;
    /// Advances by `n` steps of `dt` seconds with the targets held; plants whose motion has
    /// a closed form over a hold may do it at once.
    fn step_many(&mut self, dt: f64, n: u64) -> Result<(), PlantError> {
        for _ in 0..n {
            self.step(dt)?;
        }
        Ok(())
    }
    /// The current state.
    fn state(&self) -> &PlantState;
    /// Eq (1) at the current pose, {R} -> {G}: `state().pose.world_from_robot()`. A plant
    /// that holds its heading's sine and cosine already gives them (the same transform, to
    /// the bit), so the sensing and control of a tick do not compute them again.
    fn world_from_robot(&self) -> crate::geometry::Transform2 {
        self.state().pose.world_from_robot()
    }
    /// Pose of the 3D robot frame (see [`PlantState::chassis`]) in {G} at simulated time `t`
    /// (s) within the recent past: at least the last [`POSE_HISTORY`] s, clamped to the oldest
    /// pose kept before that and to the current pose after now. For motion blur and rolling
    /// shutter, which integrate the motion over an exposure.
    fn chassis_at(&self, t: f64) -> nalgebra::Isometry3<f64>;
}

/// How far back [`Plant::chassis_at`] reaches at least, s.
pub const POSE_HISTORY: f64 = 0.1;

/// Number of entries a pose history needs to cover twice [`POSE_HISTORY`] at steps of `dt` s
/// (at least 4; at most 1e6 for absurdly small steps).
pub(crate) fn history_len(dt: f64) -> usize {
    let n = (2.0 * POSE_HISTORY / dt).ceil();
    if n.is_finite() {
        (n as usize).clamp(4, 1_000_000)
    } else {
        4
    }
}

/// What the plant a scenario selects needs beyond the schema's own ranges: nothing for the
/// kinematic plant; chassis travel and weight, and single-precision ranges, for the rapier
/// plant ([`rapier::validate`]). `pixytrack check` reports the first failure.
pub fn validate(sc: &Scenario) -> Result<(), InvalidKey> {
    match sc.plant.model {
        PlantModel::Kinematic => Ok(()),
        PlantModel::Rapier => rapier::validate(sc),
    }
}

/// Creates the plant a scenario selects.
pub fn create(sc: &Scenario) -> Result<Box<dyn Plant>, PlantError> {
    match sc.plant.model {
        PlantModel::Kinematic => Ok(Box::new(KinematicPlant::new(sc))),
        PlantModel::Rapier => Ok(Box::new(RapierPlant::new(sc)?)),
    }
}

/// Slip ratio along the rolling direction: (r w - v_contact) / max(|r w|, |v_contact|, eps);
/// 0 for pure rolling, +1 for a wheel spinning in place, -1 for a locked wheel sliding.
pub fn slip_ratio(rim_speed: f64, contact_speed: f64) -> f64 {
    let den = rim_speed.abs().max(contact_speed.abs()).max(1e-3);
    (rim_speed - contact_speed) / den
}

/// Differential-drive dead reckoning from encoder counts (the standard midpoint update).
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    pose: Pose,
    last: [i64; 2],
    /// Metres of wheel travel per encoder count.
    m_per_count: f64,
    half_track: f64,
}

impl Odometry {
    /// Starts at `pose` with the encoders reading `counts`.
    pub fn new(pose: Pose, counts: [i64; 2], wheel_radius: f64, cpr: u32, half_track: f64) -> Self {
        Self {
            pose,
            last: counts,
            m_per_count: std::f64::consts::TAU * wheel_radius / f64::from(cpr.max(1)),
            half_track,
        }
    }

    /// Integrates the counts read now; returns the new pose.
    pub fn update(&mut self, counts: [i64; 2]) -> Pose {
        let dr = (counts[0] - self.last[0]) as f64 * self.m_per_count;
        let dl = (counts[1] - self.last[1]) as f64 * self.m_per_count;
        self.last = counts;
        let ds = 0.5 * (dr + dl);
        let dth = (dr - dl) / (2.0 * self.half_track);
        let mid = self.pose.theta + 0.5 * dth;
        self.pose.x += ds * mid.cos();
        self.pose.y += ds * mid.sin();
        self.pose.theta = wrap_angle(self.pose.theta + dth);
        self.pose
    }

    /// The current dead-reckoned pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }
}

/// Encoder count of a wheel that has turned `angle` rad: floor(angle / 2 pi * cpr).
pub fn encoder_count(angle: f64, cpr: u32) -> i64 {
    (angle / std::f64::consts::TAU * f64::from(cpr)).floor() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_ratio_limits() {
        assert_eq!(slip_ratio(1.0, 1.0), 0.0);
        assert_eq!(slip_ratio(1.0, 0.0), 1.0);
        assert_eq!(slip_ratio(0.0, 1.0), -1.0);
        assert!((slip_ratio(1.0, 0.8) - 0.2).abs() < 1e-12);
        assert_eq!(slip_ratio(0.0, 0.0), 0.0);
    }

    #[test]
    fn odometry_straight_and_spin() {
        let cpr = 1000;
        let r = 0.05;
        let mut o = Odometry::new(Pose::default(), [0, 0], r, cpr, 0.2);
        // One revolution of both wheels: 2 pi r forward.
        let p = o.update([1000, 1000]);
        assert!((p.x - std::f64::consts::TAU * r).abs() < 1e-12 && p.y.abs() < 1e-12);
        // Opposite quarter turns of the wheels: spin of (2 * pi r / 4) * 2 / (2 b).
        let mut o = Odometry::new(Pose::default(), [0, 0], r, cpr, 0.2);
        let p = o.update([250, -250]);
        let want = std::f64::consts::TAU * r / 4.0 / 0.2;
        assert!((p.theta - want).abs() < 1e-12 && p.x.abs() < 1e-12);
    }

    #[test]
    fn encoder_quantises_down() {
        assert_eq!(encoder_count(std::f64::consts::TAU * 0.9999, 100), 99);
        assert_eq!(encoder_count(-0.001, 100), -1);
    }

    fn scenario(sets: &[&str]) -> Scenario {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::parse("", "t.toml", &sets).unwrap()
    }

    #[test]
    fn the_rapier_plant_checks_its_chassis() {
        let refused = |sets: &[&str], key: &str, why: &str| {
            let sc = scenario(&[&["plant.model=rapier"], sets].concat());
            let e = validate(&sc).unwrap_err();
            assert_eq!(e.key, key, "{sets:?}: {e}");
            assert!(e.msg.contains(why), "{sets:?}: {e}");
            // The plant itself refuses what the check refuses.
            assert!(matches!(
                RapierPlant::new(&sc),
                Err(PlantError::Invalid(k)) if k == e
            ));
        };
        refused(
            &["chassis.caster_preload=50"],
            "chassis.caster_preload",
            "travel",
        );
        refused(&["chassis.mass=1e308"], "chassis.mass", "single precision");
        refused(
            &["chassis.mass=1e-300"],
            "chassis.mass",
            "more than 1.019 kg",
        );
        refused(&["chassis.mass=0.5"], "chassis.mass", "lift the robot");
        refused(
            &["chassis.wheel_mass=1e-300"],
            "chassis.wheel_mass",
            "at least 1.1754944e-38 kg",
        );
        refused(
            &["motors.gain=1e300"],
            "motors.gain",
            "at most 3.4028235e38 N m s/rad",
        );
        refused(
            &["floor.zones=[{shape = \"disc\", center = [1.0, 1.0], size = [0.2], mu = 1e300}]"],
            "floor.zones[0].mu",
            "single precision",
        );
        assert!(validate(&scenario(&["plant.model=rapier"])).is_ok());
        assert!(validate(&scenario(&["plant.model=rapier", "chassis.mass=1.1"])).is_ok());
        // The kinematic plant has no chassis: nothing to refuse.
        assert!(validate(&scenario(&[
            "chassis.mass=1e308",
            "chassis.caster_preload=50"
        ]))
        .is_ok());
    }

    #[test]
    fn gravity_is_the_single_precision_constant_it_replaced() {
        assert_eq!(rapier::GRAVITY as f32, 9.81_f32);
    }
}
