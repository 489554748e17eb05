//! `kind = "external"`: a user program, in any language, in lockstep with the simulated
//! clock over its stdin and stdout, one JSON object per line (protocol version
//! [`PROTOCOL_VERSION`], documented in the book, docs/src/controllers.md).
//!
//! - simulator -> program, once: `{"type": "hello", "version": 1, "rate", "wheel_radius",
//!   "half_track", "encoder_cpr", "max_wheel_speed", "frame": [79, 52], "cameras": 3,
//!   "scenario", "seed"}`;
//! - then each control tick: `{"type": "tick", "t", "cameras": [per sensor 1, 2, 3:
//!   {"main": vector | null, "vectors": [...], "intersections": [...], "barcodes": [...]}]
//!   (or null without Pixy2 features), "encoders": {"left", "right"}, "wheel_speed":
//!   {"left", "right"}, "estimate": {"e": [e1, e2, e3], "mode"}, "results": [per camera:
//!   [{"call", "result"}]]}` (plus `"gyro"` where the robot has one); a vector is
//!   `{"x0", "y0", "x1", "y1", "index", "flags"}`;
//! - program -> simulator, one line per tick: `{"w_left": rad/s, "w_right": rad/s}`,
//!   optionally `"pixy": [{"set_next_turn": 90}, {}, {}]` (one object per camera) and
//!   `"log": {"name": number | null}` (columns `ext_<name>` of `log.csv`: the names of the
//!   first tick's reply fix the columns; null is an empty cell);
//! - at the end: `{"type": "end", "outcome"}`, then stdin is closed.
//!
//! The run waits for every reply (up to `timeout_ms`; the first reply, which includes the
//! program's start, may take at least [`STARTUP_GRACE`]), so results do not depend on how
//! fast the program is or how busy the machine is. A program that exits, crashes, closes its
//! stdout, writes a malformed line (not one JSON object, over [`MAX_LINE_BYTES`], more than
//! [`MAX_LOG_NAMES`] `log` names), a non-finite speed, misses the timeout or does not read
//! its input for as long ends the run with `controller_failed` and a [`ControllerFailure`].
//! Its stderr goes to `controller.log` in the run folder, up to `controller.log_limit`; the
//! last lines are kept for the failure report. How the program is started and ended, and
//! how a stop request reaches the waits: [`super::program`].

use std::io::{BufRead, BufReader, Read};
use std::process::{ChildStdin, Command as Process};
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::controller::{
    Command, ControlInput, ControlOutput, Controller, ControllerEnv, ControllerError,
    ControllerFailure, PixyCall, PixyCalls,
};
use super::program::{clip, set_nonblocking, write_all_polled, Program, Streams, WriteStop, POLL};
use crate::config::Scenario;
use crate::vision::{Barcode, Features, Intersection, Vector};

/// The protocol version sent in `hello`.
pub const PROTOCOL_VERSION: u32 = 1;

/// Longest reply line read, bytes; a longer one is a malformed reply.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Most names one reply's `log` may hold (each is a column of `log.csv`).
pub const MAX_LOG_NAMES: usize = 256;

/// How long the program may take to exit after `end` before it is killed.
const EXIT_GRACE: Duration = Duration::from_millis(2000);

/// A line from the program's stdout, or how reading ended.
enum Line {
    Text(String),
    TooLong,
    Error(String),
}

/// The least time the first reply may take: it includes the program's start (an
/// interpreter's start-up on a loaded machine can take over a second).
pub const STARTUP_GRACE: Duration = Duration::from_secs(10);

/// A running external controller.
pub struct ExternalController {
    program: Program,
    stdin: Option<ChildStdin>,
    lines: Receiver<Line>,
    timeout: Duration,
    /// `controller.timeout_ms` as written, for messages.
    timeout_ms: f64,
    results: Option<[Vec<(PixyCall, i8)>; 3]>,
    failed: bool,
    /// Whether the program has answered once (the start-up allowance is spent).
    started: bool,
    /// The run was stopped while the controller waited: it holds the last command.
    interrupted: bool,
    /// The wheel speeds of the last reply, (right, left), rad/s.
    hold: [f64; 2],
}

#[derive(Serialize)]
struct Hello<'a> {
    r#type: &'static str,
    version: u32,
    rate: f64,
    wheel_radius: f64,
    half_track: f64,
    encoder_cpr: u32,
    max_wheel_speed: f64,
    frame: [u32; 2],
    cameras: u32,
    scenario: &'a str,
    seed: u64,
}

#[derive(Serialize)]
struct Camera<'a> {
    main: Option<&'a Vector>,
    vectors: &'a [Vector],
    intersections: &'a [Intersection],
    barcodes: &'a [Barcode],
}

#[derive(Serialize)]
struct Pair<T> {
    left: T,
    right: T,
}

#[derive(Serialize)]
struct EstimateMsg<'a> {
    e: [f64; 3],
    mode: &'a str,
}

#[derive(Serialize)]
struct CallResult {
    call: &'static str,
    result: i8,
}

#[derive(Serialize)]
struct Tick<'a> {
    r#type: &'static str,
    t: f64,
    cameras: Option<Vec<Camera<'a>>>,
    encoders: Pair<i64>,
    wheel_speed: Pair<f64>,
    estimate: EstimateMsg<'a>,
    results: Vec<Vec<CallResult>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gyro: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Reply {
    w_left: f64,
    w_right: f64,
    #[serde(default)]
    pixy: Option<Vec<PixyCalls>>,
    #[serde(default)]
    log: Option<serde_json::Map<String, serde_json::Value>>,
}

impl ExternalController {
    /// Starts `controller.command` in the scenario's folder and sends `hello`.
    pub fn spawn(sc: &Scenario, env: &ControllerEnv) -> Result<Self, ControllerError> {
        let c = &sc.controller;
        let program = c.command.first().cloned().unwrap_or_default();
        let dir = c
            .workdir
            .0
            .clone()
            .unwrap_or_else(|| std::path::PathBuf::from("."));
        let mut cmd = Process::new(&program);
        cmd.args(&c.command[1.min(c.command.len())..]);
        let (program, stdin, stdout) = Program::spawn(
            cmd,
            &program,
            &dir,
            Streams::Protocol,
            env.stderr_log.as_deref(),
            c.log_limit,
            env.stop.clone(),
        )?;
        let stdout = stdout.expect("piped stdout");
        if let Some(w) = &stdin {
            // Writes wait in slices (see `send`): a program that does not read its input
            // cannot block the run.
            let _ = set_nonblocking(w);
        }
        // Bounded: a program that floods its stdout is held back by the pipe, not buffered
        // here without end (the protocol has one line in flight).
        let (tx, lines) = mpsc::sync_channel(4);
        std::thread::spawn(move || {
            let mut rd = BufReader::new(stdout);
            loop {
                let mut buf = Vec::new();
                let n = (&mut rd)
                    .take(MAX_LINE_BYTES as u64 + 1)
                    .read_until(b'\n', &mut buf);
                let msg = match n {
                    Ok(0) => break,
                    Err(e) => Line::Error(e.to_string()),
                    Ok(_) if buf.len() > MAX_LINE_BYTES => Line::TooLong,
                    Ok(_) => Line::Text(String::from_utf8_lossy(&buf).into_owned()),
                };
                let stop = !matches!(msg, Line::Text(_));
                if tx.send(msg).is_err() || stop {
                    break;
                }
            }
        });
        let mut me = Self {
            program,
            stdin,
            lines,
            timeout: Duration::from_secs_f64(c.timeout_ms / 1000.0),
            timeout_ms: c.timeout_ms,
            results: None,
            failed: false,
            started: false,
            interrupted: false,
            hold: [0.0, 0.0],
        };
        let hello = Hello {
            r#type: "hello",
            version: PROTOCOL_VERSION,
            rate: c.rate,
            wheel_radius: sc.robot.wheel_radius,
            half_track: sc.robot.half_track,
            encoder_cpr: sc.motors.encoder_cpr,
            max_wheel_speed: sc.robot.max_wheel_speed,
            frame: [
                crate::pixy2::GRID_WIDTH as u32,
                crate::pixy2::GRID_HEIGHT as u32,
            ],
            cameras: 3,
            scenario: sc.display_name(),
            seed: sc.seed,
        };
        // A program that exits at once is reported at the first tick (with its status).
        let deadline = Instant::now() + STARTUP_GRACE.max(me.timeout);
        let _ = me.send(&hello, deadline);
        Ok(me)
    }

    /// Writes one message line, waiting for room in the pipe until `deadline` (or the
    /// run's stop).
    fn send<T: Serialize>(&mut self, msg: &T, deadline: Instant) -> Result<(), WriteStop> {
        let mut line =
            serde_json::to_string(msg).map_err(|e| WriteStop::Io(std::io::Error::other(e)))?;
        line.push('\n');
        let stop = self.program.stop_flag();
        let Some(w) = self.stdin.as_mut() else {
            return Err(WriteStop::Io(std::io::Error::other("stdin closed")));
        };
        write_all_polled(w, line.as_bytes(), || {
            if stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)) {
                Err(WriteStop::Stopped)
            } else if Instant::now() >= deadline {
                Err(WriteStop::Timeout)
            } else {
                Ok(())
            }
        })
    }

    /// Builds the failure report and ends the program and everything it started.
    fn fail(&mut self, reason: String, line: Option<String>, ended: bool) -> ControllerFailure {
        self.failed = true;
        self.stdin = None;
        // A program that is ending (its output or input closed) may take a moment to exit;
        // it is not waited for otherwise.
        let exit_status = if ended {
            self.program.wait_exit(EXIT_GRACE)
        } else {
            self.program.try_status()
        };
        self.program.end();
        ControllerFailure {
            reason,
            exit_status: exit_status.map(|s| s.to_string()),
            line: line.map(|l| clip(l.trim_end())),
            stderr_tail: self.program.tail(Duration::from_millis(500)),
        }
    }

    /// The program has exited (or closed its output) while the run waited at `t`: the
    /// failure, with what was seen.
    fn ended(&mut self, t: f64, replied: bool) -> ControllerFailure {
        let mut f = self.fail(String::new(), None, true);
        f.reason = match (&f.exit_status, replied) {
            (Some(_), false) => format!("the controller exited at t = {t} s without replying"),
            (Some(_), true) => format!("the controller exited at t = {t} s"),
            (None, _) => format!(
                "the controller closed its output (stdout) at t = {t} s without replying; it \
                 was still running {} s later and was stopped",
                EXIT_GRACE.as_secs_f64()
            ),
        };
        f
    }

    /// What a stopped run's tick returns: the last command held.
    fn hold(&mut self) -> ControlOutput {
        self.interrupted = true;
        ControlOutput::of(Command::Wheels {
            right: self.hold[0],
            left: self.hold[1],
        })
    }

    fn parse(&self, text: &str) -> Result<ControlOutput, String> {
        // A reply is an object: `[1, 2]` would otherwise fill the two speeds by position.
        let value: serde_json::Value = serde_json::from_str(text.trim())
            .map_err(|e| format!("the reply is not a valid reply object ({e})"))?;
        if !value.is_object() {
            return Err(
                "the reply is not a JSON object ({\"w_left\": rad/s, \"w_right\": rad/s, ...})"
                    .to_string(),
            );
        }
        let reply: Reply = serde_json::from_value(value)
            .map_err(|e| format!("the reply is not a valid reply object ({e})"))?;
        for (k, x) in [("w_left", reply.w_left), ("w_right", reply.w_right)] {
            if !x.is_finite() {
                return Err(format!("`{k}` is not a finite number"));
            }
        }
        let mut pixy: [Vec<PixyCall>; 3] = Default::default();
        if let Some(p) = &reply.pixy {
            if p.len() > 3 {
                return Err(format!(
                    "`pixy` has {} entries; at most 3 (one per camera)",
                    p.len()
                ));
            }
            for (i, c) in p.iter().enumerate() {
                pixy[i] = c.calls();
            }
        }
        let mut log = Vec::new();
        if let Some(m) = &reply.log {
            if m.len() > MAX_LOG_NAMES {
                return Err(format!(
                    "`log` has {} names; at most {MAX_LOG_NAMES} (each is a column of log.csv)",
                    m.len()
                ));
            }
            for (k, v) in m {
                let ok_name = !k.is_empty()
                    && k.len() <= 64
                    && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                if !ok_name {
                    return Err(format!(
                        "`log` key `{}`: names are 1-64 letters, digits or _",
                        clip(k)
                    ));
                }
                // null: no value this tick (an empty cell).
                let x = if v.is_null() {
                    f64::NAN
                } else {
                    v.as_f64()
                        .ok_or_else(|| format!("`log.{k}` is not a number or null"))?
                };
                log.push((k.clone(), x));
            }
        }
        Ok(ControlOutput {
            command: Command::Wheels {
                right: reply.w_right,
                left: reply.w_left,
            },
            s: None,
            pixy,
            log,
        })
    }
}

fn camera_msg(f: &Features) -> Camera<'_> {
    Camera {
        main: f.main.as_ref(),
        vectors: &f.vectors,
        intersections: &f.intersections,
        barcodes: &f.barcodes,
    }
}

impl Controller for ExternalController {
    fn kind(&self) -> &'static str {
        "external"
    }

    fn tick(&mut self, input: &ControlInput) -> Result<ControlOutput, ControllerFailure> {
        if self.failed {
            return Err(ControllerFailure::new("the controller has already failed"));
        }
        if self.interrupted || self.program.stopped() {
            return Ok(self.hold());
        }
        let t = input.t;
        // The program is the process the command started: once it has exited, the
        // controller has ended, whatever its children still write.
        if self.program.try_status().is_some() {
            return Err(self.ended(t, true));
        }
        let results = self
            .results
            .take()
            .map(|r| {
                r.iter()
                    .map(|c| {
                        c.iter()
                            .map(|(call, res)| CallResult {
                                call: call.name(),
                                result: *res,
                            })
                            .collect()
                    })
                    .collect()
            })
            .unwrap_or_else(|| vec![Vec::new(), Vec::new(), Vec::new()]);
        let msg = Tick {
            r#type: "tick",
            t,
            cameras: input.cameras.map(|c| c.iter().map(camera_msg).collect()),
            encoders: Pair {
                left: input.encoders[1],
                right: input.encoders[0],
            },
            wheel_speed: Pair {
                left: input.wheel_speed[1],
                right: input.wheel_speed[0],
            },
            estimate: EstimateMsg {
                e: input.estimate.e,
                mode: input.estimate.mode.as_str(),
            },
            results,
            gyro: input.gyro,
        };
        let allowed = if self.started {
            self.timeout
        } else {
            self.timeout.max(STARTUP_GRACE)
        };
        self.started = true;
        let deadline = Instant::now() + allowed;
        let no_reply = |me: &Self, what: &str| {
            format!(
                "{what} within {} ms at t = {t} s (timeout_ms = {} ms; the first reply may \
                 take at least {} s, the program's start)",
                allowed.as_secs_f64() * 1000.0,
                me.timeout_ms,
                STARTUP_GRACE.as_secs()
            )
        };
        match self.send(&msg, deadline) {
            Ok(()) => {}
            Err(WriteStop::Stopped) => return Ok(self.hold()),
            Err(WriteStop::Timeout) => {
                let why = no_reply(self, "the controller did not read its input");
                return Err(self.fail(why, None, false));
            }
            Err(WriteStop::Io(e)) => {
                let mut f = self.fail(
                    format!("the controller stopped reading its input ({e})"),
                    None,
                    true,
                );
                if f.exit_status.is_some() {
                    f.reason = format!("the controller exited at t = {t} s");
                }
                return Err(f);
            }
        }
        let got = loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left.min(POLL)) {
                Err(RecvTimeoutError::Timeout) => {
                    if self.program.stopped() {
                        return Ok(self.hold());
                    }
                    if self.program.try_status().is_some() {
                        // Its last words may still be on their way through the pipe; a
                        // pipe a child keeps open gives nothing more.
                        match self.lines.recv_timeout(Duration::from_millis(200)) {
                            Ok(l) => break Ok(l),
                            Err(RecvTimeoutError::Disconnected) => return Err(self.ended(t, false)),
                            Err(RecvTimeoutError::Timeout) => {
                                let mut f = self.ended(t, false);
                                f.reason.push_str(
                                    " (its stdout is still open in a process it started)",
                                );
                                return Err(f);
                            }
                        }
                    }
                    if left.is_zero() {
                        break Err(());
                    }
                }
                Err(RecvTimeoutError::Disconnected) => return Err(self.ended(t, false)),
                Ok(l) => break Ok(l),
            }
        };
        match got {
            Ok(Line::Text(text)) => match self.parse(&text) {
                Ok(out) => {
                    if let Command::Wheels { right, left } = out.command {
                        self.hold = [right, left];
                    }
                    Ok(out)
                }
                Err(why) => Err(self.fail(format!("malformed reply: {why}"), Some(text), false)),
            },
            Ok(Line::TooLong) => Err(self.fail(
                format!("malformed reply: a line over {MAX_LINE_BYTES} bytes (the limit of a reply line)"),
                None,
                false,
            )),
            Ok(Line::Error(e)) => Err(self.fail(
                format!("cannot read the controller's output: {e}"),
                None,
                false,
            )),
            Err(()) => {
                let why = no_reply(self, "no reply");
                Err(self.fail(why, None, false))
            }
        }
    }

    fn pixy_results(&mut self, results: &[Vec<(PixyCall, i8)>; 3]) {
        self.results = Some(results.clone());
    }

    fn finish(&mut self, outcome: &str) {
        if self.failed {
            return;
        }
        self.failed = true;
        #[derive(Serialize)]
        struct End<'a> {
            r#type: &'static str,
            outcome: &'a str,
        }
        if !(self.interrupted || self.program.stopped()) {
            let deadline = Instant::now() + POLL;
            let _ = self.send(
                &End {
                    r#type: "end",
                    outcome,
                },
                deadline,
            );
            self.stdin = None;
            // The program may finish its work; then it and what it started are ended.
            let _ = self.program.wait_exit(EXIT_GRACE);
        } else {
            let deadline = Instant::now() + POLL;
            let _ = self.send(
                &End {
                    r#type: "end",
                    outcome: "interrupted",
                },
                deadline,
            );
            self.stdin = None;
        }
        self.program.end();
    }

    fn log_dropped(&self) -> u64 {
        self.program.log_dropped()
    }
}

impl Drop for ExternalController {
    fn drop(&mut self) {
        self.stdin = None;
        self.program.end();
    }
}
