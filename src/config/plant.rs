//! `[plant]`, `[motors]` and `[chassis]`: the robot's dynamics model, its wheel motors and the
//! rapier plant's body.

use serde::{Deserialize, Serialize};

/// Which plant integrates the robot's motion.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::VariantArray,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum PlantModel {
    /// Eq (10) integrated exactly (unicycle arc per step); wheels follow commands instantly.
    Kinematic,
    /// rapier3d rigid bodies: chassis, motorised wheels, casters, friction and slip.
    Rapier,
}

impl PlantModel {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// `[plant]`: model and time step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Plant model.
    pub model: PlantModel,
    /// Physics time step, s.
    pub dt: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            model: PlantModel::Kinematic,
            dt: 0.001,
        }
    }
}

/// How the rapier plant drives its wheels (`motors.model`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    Default,
    strum::IntoStaticStr,
    strum::VariantArray,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum MotorModel {
    /// A velocity servo with constant torque up to `stall_torque` (`gain`, `time_constant`):
    /// no voltage, current or back-EMF limit.
    #[default]
    Ideal,
    /// A geared permanent-magnet DC motor per wheel (supply voltage, back-EMF, winding
    /// resistance, current limit, rotor inertia, friction) driven by a PI speed loop on the
    /// encoder with PWM duty saturation, as a real motor driver is.
    Dc,
}

impl MotorModel {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// `[motors]`: the wheel motors, their drivers and their encoders.
///
/// The `dc` defaults are a representative 24 V, 250 W class brushed motor with a 9:1
/// planetary gearbox, the kind a 20 kg AGV with 47 mm wheels carries (the numbers follow the
/// datasheet pattern of such motors: no-load speed 4,400 rpm at 24 V, stall current 40 A,
/// terminal resistance 0.6 ohm, rotor inertia 100 g cm^2, no-load current about 0.25 A):
/// K_e = K_t = 24 V / 461 rad/s = 0.052 V s/rad; at the wheel the no-load speed is
/// 461 / 9 = 51 rad/s (2.4 m/s), above the 40 rad/s wheel-speed limit, and the 10 A driver
/// limit gives 0.052 * 10 * 9 * 0.85 = 4.0 N m per wheel (170 N on the robot, 8 m/s^2 for
/// 21 kg: more than the traction a 0.8 floor gives).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Motors {
    /// Motor model: `ideal` (a torque-limited velocity servo) or `dc`.
    pub model: MotorModel,
    /// Stall torque (torque limit) of each wheel motor, N m.
    pub stall_torque: f64,
    /// First-order lag of the speed target, s (0 = none).
    pub time_constant: f64,
    /// Velocity-loop gain of the motor (torque per rad/s of speed error), N m s/rad.
    pub gain: f64,
    /// Encoder counts per wheel revolution.
    pub encoder_cpr: u32,
    /// Start with the robot already rolling at the wheel speeds of the first command, as the
    /// kinematic plant does at t = 0, instead of from rest (rapier plant).
    pub start_rolling: bool,
    /// `dc`: supply (battery) voltage, V.
    pub supply_voltage: f64,
    /// `dc`: gear ratio, motor turns per wheel turn.
    pub gear_ratio: f64,
    /// `dc`: gearbox efficiency, 0..1 (scales the torque passed through it either way).
    pub gear_efficiency: f64,
    /// `dc`: torque constant K_t, N m/A (motor side).
    pub torque_constant: f64,
    /// `dc`: back-EMF constant K_e, V s/rad (motor side; equal to K_t in SI units for an
    /// ideal motor).
    pub back_emf_constant: f64,
    /// `dc`: winding (terminal) resistance, ohm.
    pub resistance: f64,
    /// `dc`: the driver's current limit, A (either direction).
    pub current_limit: f64,
    /// `dc`: rotor inertia, kg m^2 (motor side; the wheel sees gear_ratio^2 times it).
    pub rotor_inertia: f64,
    /// `dc`: viscous friction, N m s/rad (motor side).
    pub viscous_friction: f64,
    /// `dc`: Coulomb friction, N m (motor side).
    pub coulomb_friction: f64,
    /// `dc`: proportional gain of the driver's speed loop, duty per rad/s of wheel-speed
    /// error.
    pub kp: f64,
    /// `dc`: integral gain of the driver's speed loop, duty per rad of integrated
    /// wheel-speed error (per rad/s per s).
    pub ki: f64,
    /// `dc`: the driver measures wheel speed as the encoder counts over this window, s (the
    /// resolution is 2 pi / (encoder_cpr * window) rad/s).
    pub speed_window: f64,
    /// Encoder noise: standard deviation of the wheel angle at which each reading is taken,
    /// rad (edge-position error of the code wheel; 0 = none).
    pub encoder_noise: f64,
    /// Encoder timing jitter: standard deviation of the instant at which each reading is
    /// latched, s (the reading is the angle at t + jitter; 0 = none).
    pub encoder_jitter: f64,
}

impl Default for Motors {
    fn default() -> Self {
        Self {
            model: MotorModel::Ideal,
            stall_torque: 10.0,
            time_constant: 0.0,
            gain: 50.0,
            encoder_cpr: 4096,
            start_rolling: false,
            supply_voltage: 24.0,
            gear_ratio: 9.0,
            gear_efficiency: 0.85,
            torque_constant: 0.052,
            back_emf_constant: 0.052,
            resistance: 0.6,
            current_limit: 10.0,
            rotor_inertia: 1.0e-5,
            viscous_friction: 1.0e-5,
            coulomb_friction: 0.01,
            kp: 0.05,
            ki: 1.5,
            speed_window: 0.002,
            encoder_noise: 0.0,
            encoder_jitter: 0.0,
        }
    }
}

/// `[chassis]`: the rapier plant's body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Chassis {
    /// Chassis mass, kg.
    pub mass: f64,
    /// Chassis box size (length along x_R, width along y_R, height), m.
    pub size: [f64; 3],
    /// Height of the centre of mass above the floor, m.
    pub com_height: f64,
    /// Position of the centre of mass along x_R, m (0 = above the axle, negative = behind it,
    /// towards the rear caster). The chassis box is centred on the centre of mass.
    pub com_x: f64,
    /// Mass of each driving wheel, kg.
    pub wheel_mass: f64,
    /// Width of each driving wheel, m (the tyre's profile is a half circle of this diameter,
    /// so the wheel touches the floor in its mid-plane, at `robot.half_track`).
    pub wheel_width: f64,
    /// Radius of the passive ball casters, m.
    pub caster_radius: f64,
    /// Number of casters (1 = at the rear, 2 = front and rear), each
    /// `size[0] / 2 - caster_radius` from the axle.
    pub casters: u32,
    /// Spring preload of each caster's suspension at ride height, N: the load a caster
    /// carries when the robot stands level (with 2 casters and the centre of mass above the
    /// axle, the driving wheels carry the rest of the weight).
    pub caster_preload: f64,
    /// Stiffness of each caster's suspension spring, N/m.
    pub caster_stiffness: f64,
    /// Damping of each caster's suspension, N s/m.
    pub caster_damping: f64,
    /// Rolling resistance of each caster, as a coefficient of its normal load (drag force
    /// = caster_drag * N against the caster's motion over the floor; 0 = an ideal swivel).
    pub caster_drag: f64,
    /// Each driving wheel's true radius relative to `robot.wheel_radius` (right, left): the
    /// radius is r (1 + error) while odometry and the controller assume r.
    pub wheel_radius_error: [f64; 2],
    /// Manufacturing tolerance of the wheel radius, relative: each wheel's radius error gets
    /// an extra term drawn uniformly in -tolerance..tolerance from the run's seed.
    pub wheel_radius_tolerance: f64,
}

impl Default for Chassis {
    fn default() -> Self {
        Self {
            mass: 20.0,
            size: [0.6, 0.6, 0.15],
            com_height: 0.12,
            com_x: 0.0,
            wheel_mass: 0.5,
            wheel_width: 0.03,
            caster_radius: 0.02,
            casters: 2,
            caster_preload: 5.0,
            caster_stiffness: 2_000.0,
            caster_damping: 150.0,
            caster_drag: 0.0,
            wheel_radius_error: [0.0, 0.0],
            wheel_radius_tolerance: 0.0,
        }
    }
}

/// Range checks of the motor, rolling-resistance, obstacle, wheel-radius and gyro keys
/// (hooked into [`super::Scenario::validate`]).
pub(super) fn check_physics(v: &mut super::Validator, sc: &super::Scenario) {
    let m = &sc.motors;
    if m.model == MotorModel::Dc {
        for (key, x) in [
            ("motors.supply_voltage", m.supply_voltage),
            ("motors.gear_ratio", m.gear_ratio),
            ("motors.torque_constant", m.torque_constant),
            ("motors.back_emf_constant", m.back_emf_constant),
            ("motors.resistance", m.resistance),
            ("motors.current_limit", m.current_limit),
            ("motors.speed_window", m.speed_window),
        ] {
            v.positive(key, x);
        }
        if !(m.gear_efficiency.is_finite() && m.gear_efficiency > 0.0 && m.gear_efficiency <= 1.0) {
            v.fail(
                "motors.gear_efficiency",
                &format!(
                    "must be within 0 (exclusive)..1 (got {})",
                    super::num(m.gear_efficiency)
                ),
            );
        }
        for (key, x) in [
            ("motors.rotor_inertia", m.rotor_inertia),
            ("motors.viscous_friction", m.viscous_friction),
            ("motors.coulomb_friction", m.coulomb_friction),
            ("motors.kp", m.kp),
            ("motors.ki", m.ki),
        ] {
            v.non_negative(key, x);
        }
        if m.speed_window.is_finite() && m.speed_window > 1.0 {
            v.fail(
                "motors.speed_window",
                &format!("must be at most 1 s (got {})", super::num(m.speed_window)),
            );
        }
    }
    v.non_negative("motors.encoder_noise", m.encoder_noise);
    v.non_negative("motors.encoder_jitter", m.encoder_jitter);
    v.max_unit("motors.encoder_jitter", m.encoder_jitter, 0.1, "s");
    let ch = &sc.chassis;
    v.non_negative("chassis.caster_drag", ch.caster_drag);
    v.max("chassis.caster_drag", ch.caster_drag, 1.0);
    for e in ch.wheel_radius_error {
        v.finite("chassis.wheel_radius_error", e);
        if e.is_finite() && e.abs() > 0.5 {
            v.fail(
                "chassis.wheel_radius_error",
                &format!(
                    "each must be within -0.5..0.5 (relative to robot.wheel_radius; got {})",
                    super::num(e)
                ),
            );
        }
    }
    if !(ch.wheel_radius_tolerance.is_finite() && (0.0..=0.2).contains(&ch.wheel_radius_tolerance))
    {
        v.fail(
            "chassis.wheel_radius_tolerance",
            &format!(
                "must be within 0..0.2 (relative; got {})",
                super::num(ch.wheel_radius_tolerance)
            ),
        );
    }
    super::imu::check(v, &sc.imu);
    super::obstacles::check(v, sc);
}

#[cfg(test)]
mod tests {
    use crate::config::Scenario;

    fn refused(sets: &[&str], key: &str, why: &str) {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let e = Scenario::parse("", "t.toml", &sets)
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains(why), "{sets:?}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }

    #[test]
    fn new_physics_keys_are_range_checked_by_name() {
        refused(
            &["motors.model=dc", "motors.supply_voltage=0"],
            "motors.supply_voltage",
            "> 0",
        );
        refused(
            &["motors.model=dc", "motors.gear_efficiency=1.5"],
            "motors.gear_efficiency",
            "0 (exclusive)..1",
        );
        refused(
            &["motors.encoder_jitter=1"],
            "motors.encoder_jitter",
            "at most 0.1 s",
        );
        refused(
            &["chassis.wheel_radius_error=[0.9, 0.0]"],
            "chassis.wheel_radius_error",
            "-0.5..0.5",
        );
        refused(
            &["floor.rolling_resistance=2"],
            "floor.rolling_resistance",
            "0..1",
        );
        refused(&["imu.gyro_bias_time=0"], "imu.gyro_bias_time", "> 0");
        refused(
            &["floor.obstacles=[{shape = \"box\", center = [1.0, 1.0], size = [0.2], height = 0.1}]"],
            "floor.obstacles[0].size",
            "[length, width]",
        );
        refused(
            &["floor.obstacles=[{shape = \"cable\", center = [1.0, 1.0], size = [1.0], height = 0.01, fixed = false}]"],
            "floor.obstacles[0].mass",
            "required with fixed = false",
        );
        // Ideal motors do not look at the dc keys; good values pass.
        let ok = Scenario::parse("", "t.toml", &["motors.supply_voltage=0".to_string()]);
        assert!(ok.is_ok());
        let ok = Scenario::parse(
            "",
            "t.toml",
            &["floor.obstacles=[{shape = \"ramp\", center = [1.0, 1.0], size = [0.5, 0.4], height = 0.05, yaw_deg = 45}]".to_string()],
        );
        assert!(ok.is_ok(), "{ok:?}");
    }

    #[test]
    fn a_floor_object_with_a_height_is_also_a_solid_box() {
        let object = |h: f64| {
            format!(
                "faults=[{{kind = \"floor_object\", center = [3.0, 2.1], size = [0.15, 0.1], \
                 height = {h}}}]"
            )
        };
        let paint = Scenario::parse("", "t.toml", &[object(0.0)]).unwrap();
        assert!(paint.solid_obstacles().is_empty());
        let solid = Scenario::parse("", "t.toml", &[object(0.05)]).unwrap();
        let o = solid.solid_obstacles();
        assert_eq!(o.len(), 1);
        assert_eq!(
            (o[0].center, o[0].size.as_slice(), o[0].height),
            ([3.0, 2.1], &[0.15, 0.1][..], 0.05)
        );
        assert!(o[0].fixed);
    }
}
