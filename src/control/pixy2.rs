//! `kind = "pixy2"`: existing Pixy2 robot code, run unchanged against the simulated cameras.
//!
//! The program (`controller.command`) talks the Pixy2 packet protocol ([`protocol`]) to one
//! endpoint per camera, as it would over I2C, SPI or UART to the Pixy2s on the robot, and
//! sends its wheel commands to a motor endpoint. Each camera answers as the firmware's line
//! program does ([`camera`]), from the features of the frame the controller sees at the
//! tick.
//!
//! **Endpoints** (their paths reach the program in its environment):
//! - `PIXYTRACK_PIXY2_1` .. `PIXYTRACK_PIXY2_<n>`: camera endpoint `i` serves sensor
//!   `controller.pixy2_cameras[i - 1]`; a Unix-domain stream socket, or with
//!   `pixy2_link = "pty"` a pseudo-terminal in raw mode (the UART link);
//!   `PIXYTRACK_PIXY2_LINK` is `socket` or `pty`;
//! - `PIXYTRACK_MOTORS`: a Unix-domain socket, one JSON object per line:
//!   `{"w_left": rad/s, "w_right": rad/s}` (the wheel speeds from now on),
//!   `{"sleep": s}` (wait that long in simulated time, wheels held) and `{"time": null}`
//!   (the simulated time); each is answered `{"t": s}`, the simulated time of the answer;
//! - `PIXYTRACK_RATE` (Hz), `PIXYTRACK_WHEEL_RADIUS` (m), `PIXYTRACK_HALF_TRACK` (m),
//!   `PIXYTRACK_MAX_WHEEL_SPEED` (rad/s): the robot, for code that turns (v, w) into wheels.
//!
//! **Lockstep.** Simulated time stands still while the program runs; the program's clock is
//! the simulator's. A control tick ends, and the simulation advances to the next one, when
//! the program (a) sends a wheel command, (b) asks a camera for features when that camera
//! has no new frame (the reply is `BUSY`; the library's `wait` retries it, and the retry is
//! answered with the next frame), or (c) sleeps. Everything the program asks before that is
//! answered from the frame of this tick, in the order it asks, so a run does not depend on
//! how fast the program or the machine is, and the same program gives byte-identical logs.
//! A program that has not synchronised within `controller.timeout_ms` of wall time (the
//! first tick, which includes the program's start, allows at least [`STARTUP_GRACE`]), or
//! after [`MAX_REQUESTS_PER_TICK`] requests in one tick, that exits, that writes a
//! malformed motor line (or one over [`transport::MAX_MOTOR_LINE`] bytes), or that opens more
//! than [`transport::MAX_CONNECTIONS`] connections at once to one endpoint ends the run with
//! `controller_failed`. The program is the process the command started: once it has exited
//! the run does not go on with a child that still talks to the endpoints (the run fails, and
//! the child is ended with the rest of the program's processes, see [`super::program`]). Its
//! stdout and stderr go to `controller.log`, up to `controller.log_limit`.

pub mod camera;
pub mod protocol;
pub mod transport;

use std::path::PathBuf;
use std::process::Command as Process;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use self::camera::CameraServer;
use self::protocol::Packet;
use super::controller::{
    Command, ControlInput, ControlOutput, Controller, ControllerEnv, ControllerError,
    ControllerFailure, PixyCall,
};
use super::program::{Program, Streams, POLL};
use crate::config::{Pixy2Link, Scenario, SensorModel};

/// Requests one tick may serve before the program counts as never synchronising.
pub const MAX_REQUESTS_PER_TICK: u32 = 10_000;

/// Wall time the first tick allows at least, for the program to start (an interpreter on a
/// busy machine can take over a second).
pub const STARTUP_GRACE: Duration = Duration::from_secs(10);

/// How long the program may take to exit at the end before it is killed.
const EXIT_GRACE: Duration = Duration::from_millis(2000);

/// What an endpoint received.
pub(crate) enum Event {
    /// A packet on camera endpoint `ep` (0-based); the reply goes back on `reply`.
    Packet {
        ep: usize,
        packet: Packet,
        reply: Sender<Vec<u8>>,
    },
    /// A line on the motor endpoint.
    Motor {
        line: String,
        reply: Sender<Vec<u8>>,
    },
    /// A motor line longer than [`transport::MAX_MOTOR_LINE`] bytes (its start).
    MotorTooLong { start: String },
    /// An endpoint refused a connection or could not go on: why, in one sentence.
    Refused(String),
}

/// A motor-endpoint message.
#[derive(Debug, Clone, PartialEq)]
enum MotorMsg {
    Wheels { left: f64, right: f64 },
    Sleep(f64),
    Time,
}

fn parse_motor(line: &str) -> Result<MotorMsg, String> {
    let v: serde_json::Value = serde_json::from_str(line.trim())
        .map_err(|e| format!("the motor line is not JSON ({e})"))?;
    let obj = v.as_object().ok_or("the motor line is not a JSON object")?;
    let num = |k: &str| -> Result<f64, String> {
        obj.get(k)
            .and_then(|x| x.as_f64())
            .filter(|x| x.is_finite())
            .ok_or(format!("`{k}` is not a finite number"))
    };
    let mut keys: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
    keys.sort_unstable();
    match keys.as_slice() {
        ["w_left", "w_right"] => Ok(MotorMsg::Wheels {
            left: num("w_left")?,
            right: num("w_right")?,
        }),
        ["sleep"] => {
            let s = num("sleep")?;
            if s < 0.0 {
                return Err("`sleep` is negative".into());
            }
            Ok(MotorMsg::Sleep(s))
        }
        ["time"] => Ok(MotorMsg::Time),
        _ => Err("expected {\"w_left\", \"w_right\"}, {\"sleep\"} or {\"time\"}".to_string()),
    }
}

fn time_reply(t: f64) -> Vec<u8> {
    format!("{{\"t\": {t}}}\n").into_bytes()
}

/// A running Pixy2 program.
pub struct Pixy2Controller {
    program: Program,
    events: Receiver<Event>,
    endpoints: transport::Endpoints,
    cams: Vec<CameraServer>,
    /// Sensor index (0..3) of each endpoint.
    sensors: Vec<usize>,
    /// Wheel speeds held, (right, left), rad/s.
    hold: [f64; 2],
    /// A sleeping program: wake time (s) and where its answer goes.
    sleep: Option<(f64, Sender<Vec<u8>>)>,
    timeout: Duration,
    /// `controller.timeout_ms` as written, for messages.
    timeout_ms: f64,
    started: bool,
    failed: bool,
    /// The run was stopped while the controller waited: it holds the last command.
    interrupted: bool,
}

impl Pixy2Controller {
    /// Opens the endpoints and starts `controller.command` in the scenario's folder.
    pub fn spawn(sc: &Scenario, env: &ControllerEnv) -> Result<Self, ControllerError> {
        let c = &sc.controller;
        let program = c.command.first().cloned().unwrap_or_default();
        let dir = c.workdir.0.clone().unwrap_or_else(|| PathBuf::from("."));
        let spawn_err = |source: std::io::Error| ControllerError::Spawn {
            program: program.clone(),
            dir: dir.display().to_string(),
            source,
        };
        let (tx, events) = mpsc::channel();
        let n = c.pixy2_cameras.len().clamp(1, 3);
        let endpoints = transport::Endpoints::open(n, c.pixy2_link, tx).map_err(spawn_err)?;
        let mut cmd = Process::new(&program);
        cmd.args(&c.command[1.min(c.command.len())..])
            .env(
                "PIXYTRACK_PIXY2_LINK",
                match c.pixy2_link {
                    Pixy2Link::Socket => "socket",
                    Pixy2Link::Pty => "pty",
                },
            )
            .env("PIXYTRACK_MOTORS", endpoints.motors_path())
            .env("PIXYTRACK_RATE", c.rate.to_string())
            .env("PIXYTRACK_WHEEL_RADIUS", sc.robot.wheel_radius.to_string())
            .env("PIXYTRACK_HALF_TRACK", sc.robot.half_track.to_string())
            .env(
                "PIXYTRACK_MAX_WHEEL_SPEED",
                sc.robot.max_wheel_speed.to_string(),
            );
        for (i, p) in endpoints.camera_paths().iter().enumerate() {
            cmd.env(format!("PIXYTRACK_PIXY2_{}", i + 1), p);
        }
        let (program, _, _) = Program::spawn(
            cmd,
            &program,
            &dir,
            Streams::LogBoth,
            env.stderr_log.as_deref(),
            c.log_limit,
            env.stop.clone(),
        )?;
        let takes_calls = sc.sensors.model == SensorModel::Camera;
        let fps = sc.sensors.rate.round().clamp(0.0, 1e6) as u32;
        Ok(Self {
            program,
            events,
            endpoints,
            cams: (0..n)
                .map(|_| CameraServer::new(takes_calls, fps))
                .collect(),
            sensors: c
                .pixy2_cameras
                .iter()
                .take(n)
                .map(|s| usize::from(s.clamp(&1, &3) - 1))
                .collect(),
            hold: [0.0, 0.0],
            sleep: None,
            timeout: Duration::from_secs_f64(c.timeout_ms / 1000.0),
            timeout_ms: c.timeout_ms,
            started: false,
            failed: false,
            interrupted: false,
        })
    }

    /// The camera endpoints' paths, endpoint 1 first.
    pub fn camera_paths(&self) -> Vec<String> {
        self.endpoints.camera_paths()
    }

    fn output(&self, pixy: [Vec<PixyCall>; 3]) -> ControlOutput {
        ControlOutput {
            command: Command::Wheels {
                right: self.hold[0],
                left: self.hold[1],
            },
            s: None,
            pixy,
            log: Vec::new(),
        }
    }

    /// Ends the program and everything it started, and builds the failure report.
    fn fail(&mut self, reason: String, line: Option<String>) -> ControllerFailure {
        self.failed = true;
        let exit_status = self.program.try_status();
        self.endpoints.close();
        self.program.end();
        ControllerFailure {
            reason,
            exit_status: exit_status.map(|s| s.to_string()),
            line: line.map(|l| l.trim_end().chars().take(200).collect()),
            stderr_tail: self.program.tail(Duration::from_millis(500)),
        }
    }

    /// The program (the process the command started) has exited: the run does not go on
    /// with what it left behind, even if its children still talk to the endpoints.
    fn exited(&mut self, t: f64) -> Option<ControllerFailure> {
        self.program.try_status()?;
        Some(self.fail(format!("the program exited at t = {t} s"), None))
    }

    /// What a stopped run's tick returns: the wheels held.
    fn hold(&mut self, pixy: [Vec<PixyCall>; 3]) -> ControlOutput {
        self.interrupted = true;
        self.output(pixy)
    }
}

impl Controller for Pixy2Controller {
    fn kind(&self) -> &'static str {
        "pixy2"
    }

    fn tick(&mut self, input: &ControlInput) -> Result<ControlOutput, ControllerFailure> {
        if self.failed {
            return Err(ControllerFailure::new("the controller has already failed"));
        }
        let Some(features) = input.cameras else {
            return Err(self.fail(
                "kind = \"pixy2\" needs Pixy2 features (sensors.model = \"camera\" or \"geometric\")"
                    .into(),
                None,
            ));
        };
        let t = input.t;
        let mut calls: [Vec<PixyCall>; 3] = Default::default();
        if self.interrupted || self.program.stopped() {
            return Ok(self.hold(calls));
        }
        if let Some(f) = self.exited(t) {
            return Err(f);
        }
        for (cam, &s) in self.cams.iter_mut().zip(&self.sensors) {
            cam.frame(&features[s]);
        }
        if let Some((until, reply)) = self.sleep.take() {
            if t < until - 1e-9 {
                self.sleep = Some((until, reply));
                return Ok(self.output(calls));
            }
            let _ = reply.send(time_reply(t));
        }
        let allowed = if self.started {
            self.timeout
        } else {
            self.timeout.max(STARTUP_GRACE)
        };
        self.started = true;
        let deadline = Instant::now() + allowed;
        let mut served = 0u32;
        loop {
            let now = Instant::now();
            let ev = match self
                .events
                .recv_timeout(deadline.saturating_duration_since(now).min(POLL))
            {
                Ok(ev) => ev,
                Err(RecvTimeoutError::Timeout) => {
                    if self.program.stopped() {
                        return Ok(self.hold(calls));
                    }
                    if let Some(f) = self.exited(t) {
                        return Err(f);
                    }
                    if Instant::now() >= deadline {
                        return Err(self.fail(
                            format!(
                                "the program did not synchronise (a wheel command, a features \
                                 request without a new frame, or a sleep) within {} ms at t = {t} s \
                                 (timeout_ms = {} ms; the first tick allows at least {} s to start)",
                                allowed.as_secs_f64() * 1000.0,
                                self.timeout_ms,
                                STARTUP_GRACE.as_secs()
                            ),
                            None,
                        ));
                    }
                    continue;
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(self.fail("the endpoints closed".into(), None))
                }
            };
            served += 1;
            if served > MAX_REQUESTS_PER_TICK {
                return Err(self.fail(
                    format!(
                        "the program made {MAX_REQUESTS_PER_TICK} requests at t = {t} s without \
                         synchronising (a wheel command, a features request without a new \
                         frame, or a sleep)"
                    ),
                    None,
                ));
            }
            // A flood of requests must not hide a stop or the program's end.
            if served.is_multiple_of(64) {
                if self.program.stopped() {
                    return Ok(self.hold(calls));
                }
                if let Some(f) = self.exited(t) {
                    return Err(f);
                }
            }
            match ev {
                Event::Packet { ep, packet, reply } => {
                    let s = self.sensors[ep];
                    let out = self.cams[ep].serve(&packet, &features[s]);
                    let _ = reply.send(out.reply);
                    if let Some(c) = out.call {
                        calls[s].push(c);
                    }
                    if out.sync {
                        break;
                    }
                }
                Event::Motor { line, reply } => match parse_motor(&line) {
                    Ok(MotorMsg::Wheels { left, right }) => {
                        self.hold = [right, left];
                        let _ = reply.send(time_reply(t));
                        break;
                    }
                    Ok(MotorMsg::Sleep(s)) => {
                        self.sleep = Some((t + s, reply));
                        break;
                    }
                    Ok(MotorMsg::Time) => {
                        let _ = reply.send(time_reply(t));
                    }
                    Err(why) => {
                        return Err(self.fail(format!("malformed motor line: {why}"), Some(line)))
                    }
                },
                Event::MotorTooLong { start } => {
                    return Err(self.fail(
                        format!(
                            "malformed motor line: a line over {} bytes (the limit of a motor \
                             line)",
                            transport::MAX_MOTOR_LINE
                        ),
                        Some(start),
                    ))
                }
                Event::Refused(why) => return Err(self.fail(why, None)),
            }
        }
        Ok(self.output(calls))
    }

    fn finish(&mut self, _outcome: &str) {
        if self.failed {
            return;
        }
        self.failed = true;
        // Closing the endpoints ends the program's pending request with end of file.
        self.sleep = None;
        let (_, rx) = mpsc::channel();
        drop(std::mem::replace(&mut self.events, rx));
        self.endpoints.close();
        // The program may end by itself (the shipped links do); then it and what it started
        // are ended.
        if !self.interrupted {
            let _ = self.program.wait_exit(EXIT_GRACE);
        }
        self.program.end();
    }

    fn log_dropped(&self) -> u64 {
        self.program.log_dropped()
    }
}

impl Drop for Pixy2Controller {
    fn drop(&mut self) {
        self.endpoints.close();
        self.program.end();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motor_lines() {
        assert_eq!(
            parse_motor(r#"{"w_right": 2.5, "w_left": -1}"#),
            Ok(MotorMsg::Wheels {
                left: -1.0,
                right: 2.5
            })
        );
        assert_eq!(parse_motor(r#"{"sleep": 0.1}"#), Ok(MotorMsg::Sleep(0.1)));
        assert_eq!(parse_motor(r#"{"time": null}"#), Ok(MotorMsg::Time));
        for bad in [
            "",
            "[1, 2]",
            r#"{"w_left": 1}"#,
            r#"{"w_left": 1, "w_right": "x"}"#,
            r#"{"sleep": -1}"#,
            r#"{"w_left": 1, "w_right": 1, "x": 0}"#,
        ] {
            assert!(parse_motor(bad).is_err(), "{bad}");
        }
        assert_eq!(time_reply(0.5), b"{\"t\": 0.5}\n");
    }
}
