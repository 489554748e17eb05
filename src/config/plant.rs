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

/// `[motors]`: velocity-controlled wheel motors and their encoders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Motors {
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
}

impl Default for Motors {
    fn default() -> Self {
        Self {
            stall_torque: 10.0,
            time_constant: 0.0,
            gain: 50.0,
            encoder_cpr: 4096,
            start_rolling: false,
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
        }
    }
}
