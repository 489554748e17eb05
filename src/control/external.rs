//! `kind = "external"`: a user program, in any language, in lockstep with the simulated
//! clock over its stdin and stdout, one JSON object per line (protocol version
//! [`PROTOCOL_VERSION`], documented in the README, "Bring your own controller").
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
//! fast the program is or how busy the machine is. A program that exits, crashes, writes a malformed line, a non-finite
//! speed, or misses the timeout ends the run with `controller_failed` and a
//! [`ControllerFailure`]. Its stderr goes to `controller.log` in the run folder; the last
//! lines are kept for the failure report.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command as Process, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::controller::{
    Command, ControlInput, ControlOutput, Controller, ControllerEnv, ControllerError,
    ControllerFailure, PixyCall, PixyCalls,
};
use crate::config::Scenario;
use crate::vision::{Barcode, Features, Intersection, Vector};

/// The protocol version sent in `hello`.
pub const PROTOCOL_VERSION: u32 = 1;

/// Longest reply line read, bytes; a longer one is a malformed reply.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Stderr lines kept for the failure report.
const STDERR_TAIL: usize = 20;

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
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<Line>,
    timeout: Duration,
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    stderr_thread: Option<std::thread::JoinHandle<()>>,
    results: Option<[Vec<(PixyCall, i8)>; 3]>,
    failed: bool,
    /// Whether the program has answered once (the start-up allowance is spent).
    started: bool,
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

/// Cuts a line to 200 characters for a report.
fn clip(s: &str) -> String {
    let t: String = s.chars().take(200).collect();
    if t.len() < s.len() {
        format!("{t}...")
    } else {
        t
    }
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
        let mut child = Process::new(&program)
            .args(&c.command[1.min(c.command.len())..])
            .current_dir(&dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|source| ControllerError::Spawn {
                program: program.clone(),
                dir: dir.display().to_string(),
                source,
            })?;
        let mut log_file = match &env.stderr_log {
            Some(p) => Some(
                std::fs::File::create(p).map_err(|source| ControllerError::Log {
                    file: p.display().to_string(),
                    source,
                })?,
            ),
            None => None,
        };
        let stdout = child.stdout.take().expect("piped stdout");
        let stderr = child.stderr.take().expect("piped stderr");
        let (tx, lines) = mpsc::channel();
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
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let tail2 = tail.clone();
        let stderr_thread = std::thread::spawn(move || {
            let mut rd = BufReader::new(stderr);
            let mut buf = Vec::new();
            while let Ok(n) = rd.read_until(b'\n', &mut buf) {
                if n == 0 {
                    break;
                }
                if let Some(f) = log_file.as_mut() {
                    let _ = f.write_all(&buf);
                }
                if let Ok(mut t) = tail2.lock() {
                    let line = String::from_utf8_lossy(&buf);
                    t.push_back(clip(line.trim_end()));
                    while t.len() > STDERR_TAIL {
                        t.pop_front();
                    }
                }
                buf.clear();
            }
            if let Some(f) = log_file.as_mut() {
                let _ = f.flush();
            }
        });
        let stdin = child.stdin.take();
        let mut me = Self {
            child,
            stdin,
            lines,
            timeout: Duration::from_secs_f64(c.timeout_ms / 1000.0),
            stderr_tail: tail,
            stderr_thread: Some(stderr_thread),
            results: None,
            failed: false,
            started: false,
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
        let _ = me.send(&hello);
        Ok(me)
    }

    /// Writes one message line.
    fn send<T: Serialize>(&mut self, msg: &T) -> std::io::Result<()> {
        let mut line = serde_json::to_string(msg).map_err(std::io::Error::other)?;
        line.push('\n');
        let Some(w) = self.stdin.as_mut() else {
            return Err(std::io::Error::other("stdin closed"));
        };
        w.write_all(line.as_bytes())?;
        w.flush()
    }

    /// The last stderr lines, after giving the reader a moment to catch up with a program
    /// that has ended.
    fn stderr_tail(&mut self, ended: bool) -> Vec<String> {
        if ended {
            // The reader ends when the program's stderr closes; a grandchild that keeps it
            // open must not hang the run, so the wait is bounded.
            let deadline = std::time::Instant::now() + Duration::from_millis(500);
            while let Some(h) = &self.stderr_thread {
                if h.is_finished() {
                    let _ = self.stderr_thread.take().map(|h| h.join());
                } else if std::time::Instant::now() >= deadline {
                    break;
                } else {
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
        }
        self.stderr_tail
            .lock()
            .map(|t| t.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// Waits for the program to end (up to the grace time) and describes its status.
    fn exit_status(&mut self) -> Option<String> {
        let deadline = std::time::Instant::now() + EXIT_GRACE;
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) => return Some(s.to_string()),
                Ok(None) if std::time::Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                _ => return None,
            }
        }
    }

    /// Builds the failure report and stops the program.
    fn fail(&mut self, reason: String, line: Option<String>, ended: bool) -> ControllerFailure {
        self.failed = true;
        let exit_status = if ended {
            let s = self.exit_status();
            if s.is_none() {
                let _ = self.child.kill();
                let _ = self.child.wait();
            }
            s
        } else {
            let _ = self.child.kill();
            let _ = self.child.wait();
            None
        };
        self.stdin = None;
        ControllerFailure {
            reason,
            exit_status,
            line: line.map(|l| clip(l.trim_end())),
            stderr_tail: self.stderr_tail(true),
        }
    }

    fn parse(&self, text: &str) -> Result<ControlOutput, String> {
        let reply: Reply = serde_json::from_str(text.trim())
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
            t: input.t,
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
        if let Err(e) = self.send(&msg) {
            let mut f = self.fail(
                format!("the controller stopped reading its input ({e})"),
                None,
                true,
            );
            if f.exit_status.is_some() {
                f.reason = format!("the controller exited at t = {} s", input.t);
            }
            return Err(f);
        }
        let allowed = if self.started {
            self.timeout
        } else {
            self.timeout.max(STARTUP_GRACE)
        };
        self.started = true;
        match self.lines.recv_timeout(allowed) {
            Ok(Line::Text(text)) => match self.parse(&text) {
                Ok(out) => Ok(out),
                Err(why) => Err(self.fail(format!("malformed reply: {why}"), Some(text), false)),
            },
            Ok(Line::TooLong) => Err(self.fail(
                format!("malformed reply: a line over {MAX_LINE_BYTES} bytes"),
                None,
                false,
            )),
            Ok(Line::Error(e)) => Err(self.fail(
                format!("cannot read the controller's output: {e}"),
                None,
                false,
            )),
            Err(RecvTimeoutError::Timeout) => Err(self.fail(
                format!(
                    "no reply within {} ms at t = {} s (timeout_ms = {} ms; the first reply may \
                     take at least {} s, the program's start)",
                    allowed.as_millis(),
                    input.t,
                    self.timeout.as_millis(),
                    STARTUP_GRACE.as_secs()
                ),
                None,
                false,
            )),
            Err(RecvTimeoutError::Disconnected) => Err(self.fail(
                format!(
                    "the controller exited at t = {} s without replying",
                    input.t
                ),
                None,
                true,
            )),
        }
    }

    fn pixy_results(&mut self, results: &[Vec<(PixyCall, i8)>; 3]) {
        self.results = Some(results.clone());
    }

    fn finish(&mut self, outcome: &str) {
        if self.failed {
            return;
        }
        #[derive(Serialize)]
        struct End<'a> {
            r#type: &'static str,
            outcome: &'a str,
        }
        let _ = self.send(&End {
            r#type: "end",
            outcome,
        });
        self.stdin = None;
        if self.exit_status().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let _ = self.stderr_tail(true);
        self.failed = true;
    }
}

impl Drop for ExternalController {
    fn drop(&mut self) {
        if !self.failed {
            self.stdin = None;
            if matches!(self.child.try_wait(), Ok(None)) {
                let _ = self.child.kill();
            }
            let _ = self.child.wait();
        }
    }
}
