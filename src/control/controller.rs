//! The controller interface: what a controller on the robot knows at each control tick, and
//! what it may do (wheel-speed setpoints, Pixy2 API calls, extra log columns).
//!
//! Per tick a [`Controller`] receives a [`ControlInput`]: the simulated time, per camera the
//! Pixy2 features as the line program reports them (main vector, all vectors, intersections,
//! barcodes), the paper's estimate (for controllers built on it), the encoder counts and the
//! measured wheel speeds, and the gyro where the robot has one. It returns a
//! [`ControlOutput`]: a [`Command`] (a body velocity (v, w) through eq (11), or wheel
//! speeds), optional [`PixyCall`]s per camera and optional named values for `log.csv`.
//! The loop applies the robot's wheel-speed limit to every command.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{smc, wheel_speeds, SmcParams};
use crate::config::Scenario;
use crate::estimate::Estimate;
use crate::vision::Features;

/// What a controller knows at one control tick.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Simulated time, s.
    pub t: f64,
    /// Control period 1 / `controller.rate`, s.
    pub dt: f64,
    /// Per camera (sensor 1, 2, 3), what its line program reported in the frame the
    /// controller sees (with the camera latency); `None` for sensing models without
    /// Pixy2 features (`truth`). A dead camera reports empty features.
    pub cameras: Option<&'a [Features; 3]>,
    /// The paper's estimate from those frames (eqs (2)-(9), (12)).
    pub estimate: &'a Estimate,
    /// Encoder counts (right, left).
    pub encoders: [i64; 2],
    /// Measured wheel speeds (right, left), rad/s.
    pub wheel_speed: [f64; 2],
    /// Yaw rate from the gyro, rad/s, where the robot has one.
    pub gyro: Option<f64>,
}

/// A motion command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Command {
    /// Body velocity: v (m/s) and w (rad/s), turned into wheel speeds by eq (11).
    Body {
        /// Forward speed, m/s.
        v: f64,
        /// Turn rate, rad/s (positive = counter-clockwise).
        w: f64,
    },
    /// Wheel angular speeds, rad/s.
    Wheels {
        /// Right wheel, rad/s.
        right: f64,
        /// Left wheel, rad/s.
        left: f64,
    },
}

/// One Pixy2 host-API call a controller sends to a camera (the Pixy2 library's line calls).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PixyCall {
    /// `setMode(mode)`: the line program's mode bits.
    SetMode(u8),
    /// `setDefaultTurn(angle)`, degrees.
    SetDefaultTurn(i16),
    /// `setNextTurn(angle)`, degrees (applies at the next intersection, then reverts).
    SetNextTurn(i16),
    /// `setVector(index)`: make the vector with this index the main vector.
    SetVector(u8),
    /// `reverseVector()`: swap the main vector's head and tail.
    ReverseVector,
    /// `setLamp(upper, lower)`: the white LEDs (0 off, else on).
    SetLamp(u8, u8),
}

impl PixyCall {
    /// The call's name in the external protocol (the Pixy2 library's, in snake case).
    pub fn name(&self) -> &'static str {
        match self {
            PixyCall::SetMode(_) => "set_mode",
            PixyCall::SetDefaultTurn(_) => "set_default_turn",
            PixyCall::SetNextTurn(_) => "set_next_turn",
            PixyCall::SetVector(_) => "set_vector",
            PixyCall::ReverseVector => "reverse_vector",
            PixyCall::SetLamp(..) => "set_lamp",
        }
    }
}

/// The Pixy2 library's result codes, as API calls return them.
pub mod result {
    /// `PIXY_RESULT_OK`.
    pub const OK: i8 = 0;
    /// `PIXY_RESULT_ERROR`: the call failed (or this camera model does not offer it).
    pub const ERROR: i8 = -1;
    /// `PIXY_RESULT_BUSY`: ask again in the next frame.
    pub const BUSY: i8 = -2;
}

/// What a controller returns for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlOutput {
    /// The motion command (the loop applies the wheel-speed limit).
    pub command: Command,
    /// Sliding variables s of eq (14), for controllers that have them (logged as s1..s3;
    /// NaN otherwise).
    pub s: Option<[f64; 3]>,
    /// Pixy2 API calls per camera (sensor 1, 2, 3), applied before the next frame.
    pub pixy: [Vec<PixyCall>; 3],
    /// Extra named values for `log.csv` (columns `ext_<name>`).
    pub log: Vec<(String, f64)>,
}

impl ControlOutput {
    /// A command with nothing else.
    pub fn of(command: Command) -> Self {
        Self {
            command,
            s: None,
            pixy: Default::default(),
            log: Vec::new(),
        }
    }
}

/// Why a controller could not go on: the run ends with `outcome = "controller_failed"` and
/// this in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[error("{reason}")]
pub struct ControllerFailure {
    /// What went wrong, in one sentence.
    pub reason: String,
    /// The program's exit status, if it ended.
    pub exit_status: Option<String>,
    /// The offending line, cut to 200 characters, if a line was at fault.
    pub line: Option<String>,
    /// The last lines the program wrote to its stderr.
    pub stderr_tail: Vec<String>,
}

impl ControllerFailure {
    /// A failure with only a reason.
    pub fn new(reason: impl Into<String>) -> Self {
        Self {
            reason: reason.into(),
            exit_status: None,
            line: None,
            stderr_tail: Vec::new(),
        }
    }
}

/// Failures to set a controller up (before the run starts).
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// The external program could not be started.
    #[error("controller.command: cannot start `{program}` (in {dir}): {source}")]
    Spawn {
        /// The program.
        program: String,
        /// The folder it was to run in.
        dir: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// `controller.log` could not be created.
    #[error("{file}: cannot create the controller's log: {source}")]
    Log {
        /// The file.
        file: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
}

/// Where a run puts what a controller writes, and how it tells the controller to stop.
#[derive(Debug, Clone, Default)]
pub struct ControllerEnv {
    /// File for the program's output (`controller.log` in the run folder: an external
    /// program's stderr, a `pixy2` program's stdout and stderr), up to
    /// `controller.log_limit` bytes; `None` keeps only its last lines, for the failure
    /// report.
    pub stderr_log: Option<PathBuf>,
    /// The run's stop flag (set by a signal handler): every wait on a program wakes at
    /// least every 50 ms to look at it, and once it is set a tick returns at once, holding
    /// the last command, so that the run can end `interrupted`.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// A controller: called once per control tick, in order.
pub trait Controller: Send {
    /// The `controller.kind` it implements.
    fn kind(&self) -> &'static str;
    /// One control tick. A failure ends the run with `controller_failed`.
    fn tick(&mut self, input: &ControlInput) -> Result<ControlOutput, ControllerFailure>;
    /// The results of the Pixy2 calls of the previous tick, per camera in call order
    /// ([`result`] codes), before the next tick.
    fn pixy_results(&mut self, _results: &[Vec<(PixyCall, i8)>; 3]) {}
    /// The run has ended with `outcome` (e.g. `ok`).
    fn finish(&mut self, _outcome: &str) {}
    /// Bytes of the program's output that `controller.log` did not take
    /// (`controller.log_limit`); 0 for controllers without a program.
    fn log_dropped(&self) -> u64 {
        0
    }
}

/// The paper's SMC (eqs (14)-(19)) on the estimate: `kind = "smc"`.
#[derive(Debug, Clone)]
pub struct SmcController {
    params: SmcParams,
}

impl SmcController {
    /// The SMC of a scenario.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            params: SmcParams::of(sc),
        }
    }
}

impl Controller for SmcController {
    fn kind(&self) -> &'static str {
        "smc"
    }

    fn tick(&mut self, input: &ControlInput) -> Result<ControlOutput, ControllerFailure> {
        let out = smc(input.estimate.e, &self.params);
        Ok(ControlOutput {
            s: Some(out.s),
            ..ControlOutput::of(Command::Body {
                v: out.u[0],
                w: out.u[1],
            })
        })
    }
}

/// Wheel speeds (right, left) of a command, rad/s, before the limit: eq (11) for a body
/// velocity.
pub fn command_wheels(c: &Command, r: f64, b: f64) -> [f64; 2] {
    match *c {
        Command::Body { v, w } => wheel_speeds(v, w, r, b),
        Command::Wheels { right, left } => [right, left],
    }
}

/// Deserialises the per-camera API-call object of the external protocol:
/// `{"set_next_turn": 90, "reverse_vector": true, ...}`. Calls are applied in a fixed order
/// (`set_mode`, `set_default_turn`, `set_next_turn`, `set_vector`, `reverse_vector`,
/// `set_lamp`), whatever the key order.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixyCalls {
    set_mode: Option<u8>,
    set_default_turn: Option<i16>,
    set_next_turn: Option<i16>,
    set_vector: Option<u8>,
    reverse_vector: Option<bool>,
    set_lamp: Option<[u8; 2]>,
}

impl PixyCalls {
    /// The calls, in the fixed order.
    pub fn calls(&self) -> Vec<PixyCall> {
        let mut c = Vec::new();
        if let Some(m) = self.set_mode {
            c.push(PixyCall::SetMode(m));
        }
        if let Some(a) = self.set_default_turn {
            c.push(PixyCall::SetDefaultTurn(a));
        }
        if let Some(a) = self.set_next_turn {
            c.push(PixyCall::SetNextTurn(a));
        }
        if let Some(i) = self.set_vector {
            c.push(PixyCall::SetVector(i));
        }
        if self.reverse_vector == Some(true) {
            c.push(PixyCall::ReverseVector);
        }
        if let Some([u, l]) = self.set_lamp {
            c.push(PixyCall::SetLamp(u, l));
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calls_come_in_the_documented_order() {
        let c: PixyCalls =
            serde_json::from_str(r#"{"reverse_vector": true, "set_next_turn": 90, "set_mode": 1}"#)
                .unwrap();
        assert_eq!(
            c.calls(),
            [
                PixyCall::SetMode(1),
                PixyCall::SetNextTurn(90),
                PixyCall::ReverseVector
            ]
        );
        assert!(serde_json::from_str::<PixyCalls>(r#"{"set_turn": 1}"#).is_err());
        assert!(serde_json::from_str::<PixyCalls>(r#"{"set_next_turn": 100000}"#).is_err());
    }

    #[test]
    fn the_smc_through_the_trait_is_the_smc() {
        let sc = Scenario::default();
        let mut c = SmcController::new(&sc);
        let est = Estimate {
            e: [0.05, -0.1, 0.2],
            center_r: [0.0, 1.0],
            radius_fit: None,
            mode: crate::estimate::EstimateMode::Truth,
            sensors_valid: 7,
        };
        let input = ControlInput {
            t: 0.0,
            dt: 1.0 / 60.0,
            cameras: None,
            estimate: &est,
            encoders: [0, 0],
            wheel_speed: [0.0; 2],
            gyro: None,
        };
        let out = c.tick(&input).unwrap();
        let direct = smc(est.e, &SmcParams::of(&sc));
        assert_eq!(
            out.command,
            Command::Body {
                v: direct.u[0],
                w: direct.u[1]
            }
        );
        assert_eq!(out.s, Some(direct.s));
    }
}
