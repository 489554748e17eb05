//! The fixed-rate loop: physics at `plant.dt`, sensing at `sensors.rate`, control at
//! `controller.rate` with a zero-order hold. No wall clock enters the loop: the same scenario
//! gives the same rows, bit for bit.

use std::collections::VecDeque;
use std::time::Instant;

use serde::Serialize;

use crate::config::Scenario;
use crate::control::controller::command_wheels;
use crate::control::{
    limit_wheels, ControlInput, Controller, ControllerEnv, ControllerError, ControllerFailure,
    WheelCommand,
};
use crate::estimate::{true_errors_on_route_with, true_errors_with};
use crate::geometry::path::{Route, RouteTracker};
use crate::geometry::{wrap_angle, Pose};
use crate::output::log::LogRow;
use crate::plant::{self, Plant, PlantError};
use crate::render::AdapterPreference;
use crate::sensing::{self, Reading, Sensing, SensingError};

/// Failures that stop a run before it starts (bad setup); run-time failures of the robot
/// (leaving the floor, divergence) end the run cleanly with an outcome instead.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The plant could not be created.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The sensing model could not be created or failed.
    #[error(transparent)]
    Sensing(#[from] SensingError),
    /// The controller could not be set up (an external program that cannot be started).
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

/// How a run ended.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    serde::Deserialize,
    strum::IntoStaticStr,
    strum::VariantArray,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum Outcome {
    /// Ran to the end.
    Ok,
    /// The line was lost for good: at the end no sensor had seen it for `LOST_AFTER` s.
    Lost,
    /// The robot hardly moved: its centre covered less than [`STALL_DISTANCE`] in a run
    /// meant to track (see [`STALL_MIN_REFERENCE`]), e.g. wheels that cannot move a huge
    /// mass, or zero wheel-speed limits.
    Stalled,
    /// The robot centre left the floor.
    LeftFloor,
    /// The robot was stuck against an obstacle: for [`STUCK_AFTER`] s its centre stayed
    /// within [`STUCK_DISTANCE`] of where it was while the controller asked for at least
    /// [`STUCK_MIN_SPEED`]. Checked only in runs with solid obstacles; the run ends there.
    Stuck,
    /// The state became non-finite.
    Diverged,
    /// The controller failed: an external program exited, crashed, wrote a malformed reply
    /// or missed its timeout (the reason is in `summary.json`, `controller_failure`).
    ControllerFailed,
}

impl Outcome {
    /// The name written to summaries.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// With estimated sensing, a run whose sensors have seen nothing for at least this long when
/// it ends has outcome `lost`, s. The run is not cut short: the estimator dead-reckons while
/// the line is out of sight, and a robot may well come back to it.
pub const LOST_AFTER: f64 = 3.0;

/// A run whose robot centre covers less than this path length ends with outcome `stalled`
/// (when it was meant to track, see [`STALL_MIN_REFERENCE`]), m.
pub const STALL_DISTANCE: f64 = 0.03;

/// A run is meant to track when its reference motion, |w_ref| R T (reference angular rate,
/// circle radius, simulated time), is at least this long, m: ten times [`STALL_DISTANCE`], so
/// that a short run, or one with w_ref = 0, is never called stalled.
pub const STALL_MIN_REFERENCE: f64 = 10.0 * STALL_DISTANCE;

/// How long a robot must make no progress to be [`Outcome::Stuck`], s.
pub const STUCK_AFTER: f64 = 3.0;

/// "No progress": the robot centre stays within this distance of where it was
/// [`STUCK_AFTER`] s before (and at every control tick since), m.
pub const STUCK_DISTANCE: f64 = 0.02;

/// The controller's mean |v| over the window must be at least this for a robot to count as
/// stuck rather than told to stand, m/s.
pub const STUCK_MIN_SPEED: f64 = 0.05;

/// Wall-clock time spent per stage, s (for benchmarks; never written to logs).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Plant steps.
    pub physics: f64,
    /// Sensing (truth/geometric, or render + extraction + estimation for cameras).
    pub sensing: f64,
    /// SMC and wheel command.
    pub control: f64,
}

/// The simulation state between steps.
pub struct Simulation {
    sc: Scenario,
    plant: Box<dyn Plant>,
    sensing: Box<dyn Sensing>,
    controller: Box<dyn Controller>,
    dt: f64,
    step: u64,
    total_steps: u64,
    sense_k: u64,
    ctrl_k: u64,
    /// The steps at which camera frame `sense_k` and control tick `ctrl_k` fall
    /// ([`tick_step`]), kept with the counts (the loop asks for them at every event).
    sense_step: u64,
    ctrl_step: u64,
    queue: VecDeque<Reading>,
    latency: usize,
    command: WheelCommand,
    failure: Option<ControllerFailure>,
    /// Names of the controller's extra log columns, fixed by its first tick.
    ext_names: Option<Vec<String>>,
    /// Column of each name of `ext_names`.
    ext_index: std::collections::HashMap<String, usize>,
    ext_dropped: bool,
    lost_since: Option<f64>,
    /// Path length of the robot centre over the control ticks so far, m.
    path_length: f64,
    /// Robot centre at the last control tick, m.
    last_position: Option<[f64; 2]>,
    /// The route the true errors are measured along, and where the robot is on it.
    route: Route,
    tracker: RouteTracker,
    outcome: Outcome,
    warnings: Vec<String>,
    /// Whether the scenario has solid obstacles (then `stuck` is checked).
    obstacles: bool,
    /// (t, x, y, |v commanded|) at the control ticks of the last [`STUCK_AFTER`] s.
    recent: VecDeque<(f64, f64, f64, f64)>,
    /// Whether the loop stands at a control tick whose sensing is done and whose control is
    /// not (see [`Simulation::advance`]).
    due: bool,
    /// When the sensing of the current step ended, if it sensed (the start of control's
    /// time).
    sensed_at: Option<Instant>,
    /// The route's nearest point to the robot at the due control tick.
    near: Option<crate::geometry::path::Nearest>,
    /// Wall time per stage (zero while the stage clocks are off, see
    /// [`Self::set_stage_clocks`]).
    pub times: StageTimes,
    /// Whether the stages are timed (four clock reads a tick).
    stage_clocks: bool,
}

/// What a control tick decided, with the plant state it decided at: what its log row is
/// built from once the plant has stepped on (see [`Simulation::tick`]).
struct Decided {
    /// Simulated time of the tick, s.
    t: f64,
    /// The plant state at the tick (after the wheel targets were set).
    state: crate::plant::PlantState,
    /// Eq (1) at the tick's pose, from the plant.
    world_from_robot: crate::geometry::Transform2,
    /// The errors the controller was given (m, m, rad).
    e: [f64; 3],
    /// The wheel command, limited.
    cmd: WheelCommand,
    /// The controller's sliding surfaces (NaN without them).
    s: [f64; 3],
    /// (v m/s, w rad/s) of the command.
    vw: [f64; 2],
    /// The controller's extra log columns' values.
    ext: Vec<f64>,
}

/// Step index at which tick `k` of a `rate` Hz clock falls, with physics step `dt`: the
/// first step at or after k / rate (a tolerance absorbs rounding of exact multiples).
fn tick_step(k: u64, rate: f64, dt: f64) -> u64 {
    ((k as f64) / (rate * dt) - 1e-6).ceil().max(0.0) as u64
}

impl Simulation {
    /// Sets up the plant and sensing of a scenario at its start pose; rendered sensing opens
    /// its GPU on the adapter `adapter` picks.
    pub fn new(sc: &Scenario, adapter: AdapterPreference) -> Result<Self, SimError> {
        Self::with_env(sc, adapter, &ControllerEnv::default())
    }

    /// As [`Self::new`], with where the controller's output goes (`controller.log`).
    pub fn with_env(
        sc: &Scenario,
        adapter: AdapterPreference,
        env: &ControllerEnv,
    ) -> Result<Self, SimError> {
        let plant = plant::create(sc)?;
        let sensing = sensing::create(sc, adapter)?;
        let controller = crate::control::create_controller(sc, env)?;
        Ok(Self::with_parts(sc, plant, sensing, controller))
    }

    /// A simulation with a given plant, sensing model and controller (for tests and
    /// comparisons).
    pub fn with_parts(
        sc: &Scenario,
        plant: Box<dyn Plant>,
        sensing: Box<dyn Sensing>,
        controller: Box<dyn Controller>,
    ) -> Self {
        let dt = sc.plant.dt;
        Self {
            sc: sc.clone(),
            plant,
            sensing,
            controller,
            dt,
            step: 0,
            total_steps: (sc.duration / dt).round() as u64,
            sense_k: 0,
            ctrl_k: 0,
            sense_step: tick_step(0, sc.sensors.rate, dt),
            ctrl_step: tick_step(0, sc.controller.rate, dt),
            queue: VecDeque::new(),
            latency: sc.sensors.latency() as usize,
            command: WheelCommand {
                wheels: [0.0, 0.0],
                clamped: false,
            },
            failure: None,
            ext_names: None,
            ext_index: std::collections::HashMap::new(),
            ext_dropped: false,
            lost_since: None,
            path_length: 0.0,
            last_position: None,
            route: crate::track::route_of(sc),
            tracker: RouteTracker::new(),
            outcome: Outcome::Ok,
            warnings: Vec::new(),
            obstacles: sc.plant.model == crate::config::PlantModel::Rapier
                && !crate::plant::rapier::all_obstacles(sc).is_empty(),
            recent: VecDeque::new(),
            due: false,
            sensed_at: None,
            near: None,
            times: StageTimes::default(),
            stage_clocks: true,
        }
    }

    /// Times the stages ([`Self::times`]) or not; on by default. Timing takes four reads of
    /// the wall clock a tick, which were 15 % of the time of a tick of the kinematic plant
    /// with truth sensing (0.13 of 0.88 us); a run that reports no stage times (a run of the
    /// command line, a sweep) turns it off. Nothing simulated depends on it.
    pub fn set_stage_clocks(&mut self, on: bool) {
        self.stage_clocks = on;
    }

    /// The wall clock now, when the stages are timed.
    fn stage_clock(&self) -> Option<Instant> {
        self.stage_clocks.then(Instant::now)
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// Simulated time now, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.step.min(self.total_steps)
    }

    /// Whether the run has ended (end time reached, left the floor or diverged).
    pub fn finished(&self) -> bool {
        self.step > self.total_steps || self.outcome != Outcome::Ok
    }

    /// How the run ended (so far): `lost` once the line has been out of sight for
    /// [`LOST_AFTER`] s up to now; else `stalled` if the robot has not covered
    /// [`STALL_DISTANCE`] in a run meant to track.
    pub fn outcome(&self) -> Outcome {
        match (self.outcome, self.lost_since) {
            (Outcome::Ok, Some(t0)) if self.time().min(self.sc.duration) - t0 >= LOST_AFTER => {
                Outcome::Lost
            }
            (Outcome::Ok, _) if self.stalled() => Outcome::Stalled,
            (o, _) => o,
        }
    }

    /// Path length of the robot centre so far, sampled at the control ticks, m.
    pub fn path_length(&self) -> f64 {
        self.path_length
    }

    /// Length of the reference motion so far, |w_ref| R T, m.
    pub fn reference_length(&self) -> f64 {
        self.sc.controller.w_ref.abs() * self.sc.track.radius * self.time().min(self.sc.duration)
    }

    fn stalled(&self) -> bool {
        self.reference_length() >= STALL_MIN_REFERENCE && self.path_length < STALL_DISTANCE
    }

    /// Why the controller failed, when the outcome is `controller_failed`.
    pub fn controller_failure(&self) -> Option<&ControllerFailure> {
        self.failure.as_ref()
    }

    /// The `controller.kind` driving the robot.
    pub fn controller_kind(&self) -> &'static str {
        self.controller.kind()
    }

    /// The controller's extra log columns (`ext_<name>`), fixed by its first tick; empty
    /// before it and for controllers without any.
    pub fn ext_columns(&self) -> &[String] {
        self.ext_names.as_deref().unwrap_or(&[])
    }

    /// Bytes of the controller program's output that `controller.log` did not take
    /// (`controller.log_limit`), once the controller has finished.
    pub fn controller_log_dropped(&self) -> u64 {
        self.controller.log_dropped()
    }

    /// Tells the controller the run has ended (an external program gets `end`).
    pub fn finish_controller(&mut self) {
        let outcome: &'static str = self.outcome().into();
        self.controller.finish(outcome);
    }

    /// Records a warning for the summary.
    pub fn warn(&mut self, msg: String) {
        self.warnings.push(msg);
    }

    /// Warnings raised so far.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The plant's current state.
    pub fn plant_state(&self) -> &crate::plant::PlantState {
        self.plant.state()
    }

    /// The reading the controller used at the last tick.
    pub fn current_reading(&self) -> Option<&Reading> {
        self.queue.front()
    }

    /// The sensing model (for adapter names and stage times).
    pub fn sensing(&self) -> &dyn Sensing {
        self.sensing.as_ref()
    }

    /// Advances to the next control tick and returns its log row, or `None` at the end: the
    /// scenario's controller acts ([`Self::tick`] with no wheel command).
    pub fn next_row(&mut self) -> Result<Option<LogRow>, SimError> {
        self.tick(None)
    }

    /// Runs the loop up to the next control tick and stops there with the tick's sensing done
    /// and its control due: the plant is stepped and the cameras expose on the way. Returns
    /// `false` once the run has ended (then nothing is due). Calling it again while a tick is
    /// due changes nothing. What the controller will see at that tick is then
    /// [`Self::current_reading`], [`Self::plant_state`] and [`Self::route_point`].
    ///
    /// Between events (a camera frame, a control tick, the end) the plant is stepped in one
    /// batch at `plant.dt`; the wheel targets are constant over a batch (zero-order hold).
    pub fn advance(&mut self) -> Result<bool, SimError> {
        if self.due {
            return Ok(true);
        }
        while !self.finished() {
            let i = self.step;
            if i == self.sense_step {
                // The clock read that ends the sensing starts the control of the same step
                // (one read fewer a tick; what lies between, the reading's queueing, is
                // control's).
                self.sensed_at = self.sense()?;
                self.sense_k += 1;
                self.sense_step = tick_step(self.sense_k, self.sc.sensors.rate, self.dt);
            }
            if i == self.ctrl_step {
                let pose = self.plant.state().pose;
                self.near = Some(self.tracker.update(&self.route, [pose.x, pose.y]));
                self.due = true;
                return Ok(true);
            }
            self.integrate(None);
        }
        Ok(false)
    }

    /// Advances one control tick and returns its log row, or `None` once the run has ended.
    /// The tick's control is the scenario's controller with `wheels = None`; with
    /// `wheels = Some([right, left])` (rad/s) that wheel command, limited to
    /// `robot.max_wheel_speed` as a controller's is, replaces the controller for this tick
    /// (the controller is not asked; `s` and its extra columns are empty in the row). The
    /// command is held until the next tick, and the loop then stands after the tick, with
    /// the next tick not yet reached (see [`Self::advance`]).
    pub fn tick(&mut self, wheels: Option<[f64; 2]>) -> Result<Option<LogRow>, SimError> {
        if !self.advance()? {
            return Ok(None);
        }
        let sensed = self.sensed_at.take();
        let (decided, controlled_at) = self.control(sensed, wheels);
        self.ctrl_k += 1;
        self.ctrl_step = tick_step(self.ctrl_k, self.sc.controller.rate, self.dt);
        self.due = false;
        // The clock read that ends the control starts the physics (one read fewer a tick;
        // what lies between, finding the step of the next event, is physics'). The row is
        // built after the step, from the state the tick decided at.
        self.integrate(controlled_at);
        Ok(Some(self.log_row(decided)))
    }

    /// Steps the plant to the next event (a camera frame, a control tick or the end), or past
    /// the last step, and checks how the run stands; `start` is when the control of this
    /// step ended, if nothing has run since (the start of physics' time).
    fn integrate(&mut self, start: Option<Instant>) {
        self.sensed_at = None;
        let i = self.step;
        let next = self.sense_step.min(self.ctrl_step).min(self.total_steps);
        if next > i {
            let t0 = start.or_else(|| self.stage_clock());
            let r = self.plant.step_many(self.dt, next - i);
            if let Some(t0) = t0 {
                self.times.physics += t0.elapsed().as_secs_f64();
            }
            self.step = next;
            if let Err(e) = r {
                self.warnings.push(e.to_string());
                self.outcome = Outcome::Diverged;
            } else {
                self.check_outcome();
            }
        } else {
            // At the last step: nothing more to integrate.
            self.step += 1;
        }
    }

    /// The route's nearest point to the robot at the control tick that is due (see
    /// [`Self::advance`]) or, after it, at the last one; `None` before the first.
    pub fn route_point(&self) -> Option<&crate::geometry::path::Nearest> {
        self.near.as_ref()
    }

    /// Route distance travelled from the first control tick to the last one reached, m
    /// (negative when going backwards; whole laps counted).
    pub fn route_progress(&self) -> f64 {
        self.tracker.progress()
    }

    /// Runs to the end, collecting every row (in memory: for tests and short runs).
    pub fn run_to_end(&mut self) -> Result<Vec<LogRow>, SimError> {
        let mut rows = Vec::new();
        while let Some(r) = self.next_row()? {
            rows.push(r);
        }
        Ok(rows)
    }

    /// Senses, and returns when the sensing ended (when the stages are timed).
    fn sense(&mut self) -> Result<Option<Instant>, SimError> {
        let t0 = self.stage_clock();
        let t = self.time();
        let plant = self.plant.as_ref();
        let reading = self
            .sensing
            .sense_at(t, plant.state(), &plant.world_from_robot(), &|s| {
                plant.chassis_at(s)
            })?;
        let end = t0.map(|t0| {
            let end = Instant::now();
            self.times.sensing += (end - t0).as_secs_f64();
            end
        });
        if self.sense_k == 0 && self.sc.sensors.model != crate::config::SensorModel::Truth {
            // Assumption 1 is about the geometry at t = 0 (a real Pixy2 reports its first
            // valid vector only on its second frame), so it is checked on ideal segments.
            let ideal = crate::sensing::GeometricSensing::new(&self.sc);
            let segs = ideal.segments(&self.plant.state().pose);
            let missing: Vec<String> = (0..3)
                .filter(|&i| segs[i].is_none())
                .map(|i| (i + 1).to_string())
                .collect();
            if !missing.is_empty() {
                self.warnings.push(format!(
                    "Assumption 1 does not hold at t = 0: sensor(s) {} do not see the line; \
                     the estimator starts from fallbacks",
                    missing.join(", ")
                ));
            }
        }
        self.queue.push_back(reading);
        while self.queue.len() > self.latency + 1 {
            self.queue.pop_front();
        }
        Ok(end)
    }

    /// Runs the controller, or holds `wheels` (right, left, rad/s) in its place, and returns
    /// what it decided, for the tick's log row, and when the control ended where nothing has
    /// run after it (see [`Self::tick`]); `start` is when the sensing of this step ended, if
    /// it sensed.
    fn control(
        &mut self,
        start: Option<Instant>,
        wheels: Option<[f64; 2]>,
    ) -> (Decided, Option<Instant>) {
        let t0 = start.or_else(|| self.stage_clock());
        // The reading is read where it lies in the queue, not copied out of it: the controller
        // sees it by reference, and the row copies the parts it logs.
        let e = self
            .queue
            .front()
            .expect("a reading precedes control")
            .estimate
            .e;
        let (r, b) = (self.sc.robot.wheel_radius, self.sc.robot.half_track);
        // (v, w) of limited wheel speeds: eq (11) inverted.
        let body = |cmd: &WheelCommand| {
            [
                r * (cmd.wheels[0] + cmd.wheels[1]) / 2.0,
                r * (cmd.wheels[0] - cmd.wheels[1]) / (2.0 * b),
            ]
        };
        let ticked = match wheels {
            Some(_) => Ok(None),
            None => {
                let reading = self.queue.front().expect("a reading precedes control");
                let st = self.plant.state();
                let input = ControlInput {
                    t: self.time(),
                    dt: 1.0 / self.sc.controller.rate,
                    cameras: reading.features.as_deref(),
                    estimate: &reading.estimate,
                    encoders: st.encoder,
                    wheel_speed: st.wheel_speed,
                    gyro: Some(st.gyro),
                };
                self.controller.tick(&input).map(Some)
            }
        };
        let (cmd, s, vw, ext) = match ticked {
            Ok(Some(out)) => {
                let cmd = limit_wheels(
                    command_wheels(&out.command, r, b),
                    self.sc.robot.max_wheel_speed,
                );
                // (v, w) of the command: the controller's own for a body velocity, else
                // eq (11) inverted on the limited wheel speeds.
                let vw = match out.command {
                    crate::control::Command::Body { v, w } => [v, w],
                    crate::control::Command::Wheels { .. } => body(&cmd),
                };
                let results = self.sensing.pixy_calls(&out.pixy);
                self.controller.pixy_results(&results);
                let ext = self.ext_values(&out.log);
                (cmd, out.s.unwrap_or([f64::NAN; 3]), vw, ext)
            }
            Ok(None) => {
                let cmd = limit_wheels(wheels.unwrap_or([0.0, 0.0]), self.sc.robot.max_wheel_speed);
                let n = self.ext_columns().len();
                (cmd, [f64::NAN; 3], body(&cmd), vec![f64::NAN; n])
            }
            Err(f) => {
                self.warnings.push(format!(
                    "the controller failed at t = {} s: {}",
                    self.time(),
                    f.reason
                ));
                self.failure = Some(f);
                self.outcome = Outcome::ControllerFailed;
                let n = self.ext_columns().len();
                (
                    WheelCommand {
                        wheels: [0.0, 0.0],
                        clamped: false,
                    },
                    [f64::NAN; 3],
                    [0.0, 0.0],
                    vec![f64::NAN; n],
                )
            }
        };
        self.plant.set_wheel_targets(cmd.wheels[0], cmd.wheels[1]);
        self.command = cmd;
        // The state the row logs, copied before the plant steps on: control's time (a copy
        // of a few hundred bytes), so that the read ending the control can start the physics.
        let decided = Decided {
            t: self.time(),
            state: self.plant.state().clone(),
            world_from_robot: self.plant.world_from_robot(),
            e,
            cmd,
            s,
            vw,
            ext,
        };
        let end = t0.map(|t0| {
            let end = Instant::now();
            self.times.control += (end - t0).as_secs_f64();
            end
        });
        if self.obstacles {
            self.check_stuck(decided.state.pose, vw[0]);
            return (decided, None);
        }
        (decided, end)
    }

    /// The log row of a control tick, from what it decided ([`Self::control`]); also adds
    /// the tick's stretch to the path length.
    fn log_row(&mut self, d: Decided) -> LogRow {
        let Decided {
            t,
            state: ref st,
            world_from_robot: tf,
            e,
            cmd,
            s,
            vw,
            ext,
        } = d;
        let pose = st.pose;
        if let Some([x0, y0]) = self.last_position {
            self.path_length += (pose.x - x0).hypot(pose.y - y0);
        }
        self.last_position = Some([pose.x, pose.y]);
        // Found when the tick became due (`advance`), from the same pose.
        let near = match self.near {
            Some(n) => n,
            None => self.tracker.update(&self.route, [pose.x, pose.y]),
        };
        // The plant's transform of the tick's pose (with its heading's sine and cosine, when
        // it holds them) for the true errors and O_cam.
        let (e_true, _) = match self.sc.track.shape {
            crate::config::TrackShape::Circle => {
                true_errors_with(&pose, &tf, self.sc.track.center, self.sc.track.radius)
            }
            crate::config::TrackShape::Path => {
                true_errors_on_route_with(&pose, &tf, &near, self.sc.track.radius)
            }
        };
        let ocam = tf.apply([0.0, self.sc.track.radius]);
        let reading = self.queue.front().expect("a reading precedes control");
        LogRow {
            t,
            x: pose.x,
            y: pose.y,
            theta: pose.theta,
            x_cam: ocam[0],
            y_cam: ocam[1],
            e,
            e_true,
            s,
            v: vw[0],
            w: vw[1],
            w_cmd: cmd.wheels,
            clamped: cmd.clamped,
            w_meas: st.wheel_speed,
            v_true: st.v,
            w_true: st.w,
            slip: st.slip,
            lat_slip: st.lateral_slip,
            mu: st.mu,
            encoder: st.encoder,
            odo: [st.odometry.x, st.odometry.y, st.odometry.theta],
            center_r: reading.estimate.center_r,
            radius_fit: reading.estimate.radius_fit,
            sensors_valid: reading.estimate.sensors_valid,
            estimate_mode: reading.estimate.mode.as_str(),
            segments: reading.segments,
            ext,
            z: st.z,
            roll: st.roll,
            pitch: st.pitch,
            duty: st.drive.map_or([None; 2], |d| d.map(|d| Some(d.duty))),
            current: st.drive.map_or([None; 2], |d| d.map(|d| Some(d.current))),
            torque: st.drive.map_or([None; 2], |d| d.map(|d| Some(d.torque))),
            saturated: st.drive.map_or([false; 2], |d| d.map(|d| d.saturated)),
            gyro: st.gyro,
            route_s: near.s,
            cross_track: near.cross_track,
            heading_error: wrap_angle(near.heading - pose.theta),
            curvature: near.curvature,
        }
    }

    /// Records a control tick and ends the run as `stuck` once the robot has made no
    /// progress for [`STUCK_AFTER`] s while told to move.
    fn check_stuck(&mut self, pose: Pose, v_cmd: f64) {
        let t = self.time();
        self.recent.push_back((t, pose.x, pose.y, v_cmd.abs()));
        while self
            .recent
            .get(1)
            .is_some_and(|&(t1, ..)| t - t1 >= STUCK_AFTER - 1e-9)
        {
            self.recent.pop_front();
        }
        let Some(&(t0, ..)) = self.recent.front() else {
            return;
        };
        if t - t0 < STUCK_AFTER - 1e-9 {
            return;
        }
        let n = self.recent.len() as f64;
        let mean_v = self.recent.iter().map(|r| r.3).sum::<f64>() / n;
        let moved = self
            .recent
            .iter()
            .map(|&(_, x, y, _)| (x - pose.x).hypot(y - pose.y))
            .fold(0.0, f64::max);
        if moved < STUCK_DISTANCE && mean_v >= STUCK_MIN_SPEED {
            self.outcome = Outcome::Stuck;
            self.warnings.push(format!(
                "the robot was stuck at t = {t:.3} s (x = {:.3} m, y = {:.3} m): it moved less \
                 than {STUCK_DISTANCE} m in {STUCK_AFTER} s while commanded {mean_v:.3} m/s",
                pose.x, pose.y
            ));
        }
    }

    /// The values of the extra log columns, in the order fixed by the first tick's names;
    /// a name not in that set is dropped (with one warning), a missing one is NaN (empty).
    fn ext_values(&mut self, log: &[(String, f64)]) -> Vec<f64> {
        if self.ext_names.is_none() {
            let names: Vec<String> = log.iter().map(|(k, _)| k.clone()).collect();
            for (i, n) in names.iter().enumerate() {
                self.ext_index.entry(n.clone()).or_insert(i);
            }
            self.ext_names = Some(names);
        }
        let n = self.ext_columns().len();
        // One look-up per name (a map: a reply's names cost linear time, not quadratic).
        let mut vals = vec![f64::NAN; n];
        let mut dropped = false;
        for (k, x) in log {
            match self.ext_index.get(k) {
                Some(&i) => vals[i] = *x,
                None => dropped = true,
            }
        }
        if dropped && !self.ext_dropped {
            self.ext_dropped = true;
            let names = self.ext_columns().to_vec();
            self.warnings.push(format!(
                "the controller logged a name its first tick did not have (first tick: {:?}); \
                 extra log columns are fixed by the first tick, later names are dropped",
                names
            ));
        }
        vals
    }

    fn check_outcome(&mut self) {
        let st = self.plant.state();
        let p: Pose = st.pose;
        if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
            self.outcome = Outcome::Diverged;
            return;
        }
        let [fx, fy] = self.sc.floor.size;
        if p.x < 0.0 || p.y < 0.0 || p.x > fx || p.y > fy {
            self.outcome = Outcome::LeftFloor;
            self.warnings.push(format!(
                "the robot left the floor at t = {:.3} s (x = {:.3} m, y = {:.3} m)",
                st.t, p.x, p.y
            ));
            return;
        }
        if self.sc.sensors.model != crate::config::SensorModel::Truth {
            let t = st.t;
            match (
                self.queue.back().map(|r| r.estimate.sensors_valid),
                self.lost_since,
            ) {
                (Some(0), None) => self.lost_since = Some(t),
                (Some(v), _) if v != 0 => self.lost_since = None,
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_steps_are_exact_and_monotone() {
        assert_eq!(tick_step(0, 60.0, 0.001), 0);
        assert_eq!(tick_step(1, 60.0, 0.001), 17);
        assert_eq!(tick_step(3, 60.0, 0.001), 50);
        assert_eq!(tick_step(60, 60.0, 0.001), 1000);
        assert_eq!(tick_step(7, 1000.0, 0.001), 7);
        let mut last = 0;
        for k in 1..10_000 {
            let s = tick_step(k, 60.0, 0.001);
            assert!(s > last);
            last = s;
        }
    }

    #[test]
    fn held_wheel_commands_reproduce_the_controllers_run() {
        let sc = Scenario {
            duration: 1.0,
            plant: crate::config::PlantConfig {
                model: crate::config::PlantModel::Kinematic,
                ..Default::default()
            },
            sensors: crate::config::Sensors {
                model: crate::config::SensorModel::Geometric,
                ..Default::default()
            },
            ..Scenario::default()
        };
        let rows = Simulation::new(&sc, AdapterPreference::Auto)
            .unwrap()
            .run_to_end()
            .unwrap();
        let mut sim = Simulation::new(&sc, AdapterPreference::Auto).unwrap();
        // `advance` stops at a due tick and is idempotent there.
        assert!(sim.advance().unwrap());
        assert!(sim.advance().unwrap());
        assert_eq!(sim.time(), 0.0);
        for (k, r) in rows.iter().enumerate() {
            let mine = sim.tick(Some(r.w_cmd)).unwrap().unwrap();
            assert_eq!(
                (mine.t, mine.x, mine.y, mine.theta),
                (r.t, r.x, r.y, r.theta),
                "{k}"
            );
            assert_eq!(mine.w_cmd, r.w_cmd);
            assert!(mine.s.iter().all(|s| s.is_nan()));
        }
        assert!(sim.tick(None).unwrap().is_none());
        assert!(!sim.advance().unwrap());
    }

    #[test]
    fn one_row_per_control_tick() {
        let sc = Scenario {
            duration: 1.0,
            ..Scenario::default()
        };
        let mut sim = Simulation::new(&sc, AdapterPreference::Auto).unwrap();
        let rows = sim.run_to_end().unwrap();
        // Ticks at k / 60 s for k = 0..=60.
        assert_eq!(rows.len(), 61);
        assert_eq!(rows[0].t, 0.0);
        assert!((rows[60].t - 1.0).abs() < 1e-12);
        assert_eq!(sim.steps(), 1000);
    }
}
