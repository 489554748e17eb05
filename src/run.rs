//! One run of a scenario into an output folder: `log.csv`, `summary.json`, `plots/`, video,
//! and `run.mcap` when `output.mcap` is set; served live too with [`run_live`].
//!
//! A run holds nothing in memory that grows with its duration: rows stream to `log.csv` as
//! they are made, the summary is computed online ([`MetricsAcc`]) and the plots are drawn
//! from a thinned [`Trace`]. The folder is locked for the run and its files replace those of
//! an earlier run only when it ends (see [`crate::output::folder`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::config::Scenario;
use crate::geometry::Circle;
use crate::output::compose::{compose_frame, InsetOverlay};
use crate::output::folder::OutputFolder;
use crate::output::live::LiveServer;
use crate::output::log::{CsvLog, LogRow};
use crate::output::mcap::{FrameQueue, FrameTap, McapWriter};
use crate::output::plots::{self, Trace};
use crate::output::summary::{MetricsAcc, Summary};
use crate::output::video::{VideoError, VideoFormat, VideoWriter};
use crate::output::OutputError;
use crate::render::AdapterPreference;
use crate::scene::{Scene, SharedScene};
use crate::sim::{SimError, Simulation, StageTimes};
use crate::stop::StopToken;
use crate::vision::{calib, Features};

/// Failures of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Setting up or stepping the simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Writing the video failed.
    #[error("video: {0}")]
    Video(#[from] VideoError),
    /// Rendering a video frame failed.
    #[error("video frame: {0}")]
    Render(#[from] crate::render::RenderError),
}

/// What to write.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder; `None` = keep everything in memory (tests, benchmarks, sweeps).
    pub out_dir: Option<PathBuf>,
    /// Draw `plots/*.png`.
    pub plots: bool,
    /// Write `video.mp4` / `video.gif` (needs `out_dir`); `None` = no video.
    pub video: Option<VideoFormat>,
    /// Set (e.g. by a Ctrl-C handler) to stop the run early: it ends cleanly with outcome
    /// `interrupted` and writes its summary, plots and the video so far. The run makes it
    /// the current [`crate::stop::StopToken`] of its thread, so set-up steps and controller
    /// waits see it too (within [`crate::stop::POLL`]).
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// The graphics adapter for rendered sensing and the video (the library never reads the
    /// environment; the CLI's `--adapter` or `PIXYTRACK_ADAPTER` fills this).
    pub adapter: AdapterPreference,
    /// Keep every log row in [`RunReport::rows`] (tests, short runs: memory grows with the
    /// duration, about 0.5 kB a row); otherwise rows only stream to `log.csv`.
    pub keep_rows: bool,
    /// Time the stages (physics, sensing, control) for [`RunReport::times`] (`pixytrack
    /// bench`): four reads of the wall clock a tick, 15 % of a tick of the kinematic plant
    /// with truth sensing. Off, [`RunReport::times`] is zero; nothing else changes.
    pub stage_times: bool,
}

impl RunOptions {
    /// No folder, no plots, no video, no rows kept: only the summary (benchmarks, sweeps).
    pub fn in_memory() -> Self {
        Self {
            out_dir: None,
            plots: false,
            video: None,
            stop: None,
            adapter: AdapterPreference::Auto,
            keep_rows: false,
            stage_times: false,
        }
    }

    /// Like [`RunOptions::in_memory`], and every row kept in [`RunReport::rows`] (tests).
    pub fn with_rows() -> Self {
        Self {
            keep_rows: true,
            ..Self::in_memory()
        }
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            out_dir: None,
            plots: true,
            video: None,
            stop: None,
            adapter: AdapterPreference::Auto,
            keep_rows: false,
            stage_times: false,
        }
    }
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Every log row if [`RunOptions::keep_rows`] was set, else empty.
    pub rows: Vec<LogRow>,
    /// The rows thinned for plots (bounded: see [`Trace`]).
    pub trace: Trace,
    /// The summary (also written as `summary.json`).
    pub summary: Summary,
    /// Wall time per stage (zero unless [`RunOptions::stage_times`] was set).
    pub times: StageTimes,
    /// Wall time per stage inside the sensing model (render, extraction, estimation), s.
    pub sensing_stages: Vec<(&'static str, f64)>,
    /// Wall time spent on the video (render overview, compose, encode), s.
    pub video_time: f64,
    /// Video frames written.
    pub video_frames: u64,
    /// `run.mcap`: its size, bytes, and the wall time spent writing it on the run's thread,
    /// s (zstd compresses on a thread of its own); `None` without it.
    pub mcap: Option<(u64, f64)>,
    /// The controller's extra log columns, without their `ext_` prefix (`log.csv`'s last
    /// columns; the values are each row's `ext`).
    pub ext_columns: Vec<String>,
}

/// Builds the summary of a finished simulation from its rows' online metrics.
pub fn summarize_online(sim: &Simulation, acc: &MetricsAcc, wall_time: f64) -> Summary {
    let sc = sim.scenario();
    let sim_time = sim.time().min(sc.duration);
    let mut s = summary_of(sc, acc, wall_time, sim_time);
    s.controller = sim.controller_kind().to_string();
    s.outcome = sim.outcome().as_str().to_string();
    s.controller_failure = sim.controller_failure().cloned();
    s.controller_log_dropped_bytes = sim.controller_log_dropped();
    s.warnings = sim.warnings().to_vec();
    if sim.outcome() == crate::sim::Outcome::Lost {
        s.warnings.push(format!(
            "the line was lost: no sensor saw it during the last {} s or more",
            crate::sim::LOST_AFTER
        ));
    }
    if sim.outcome() == crate::sim::Outcome::Stalled {
        s.warnings.push(format!(
            "the robot stalled: its centre moved {:.4} m in {sim_time} s, less than {} m, \
             while the reference motion is {:.3} m",
            sim.path_length(),
            crate::sim::STALL_DISTANCE,
            sim.reference_length()
        ));
    }
    s.adapter = sim.sensing().adapter();
    s.camera = sim.sensing().camera_model();
    s.steps = sim.steps();
    s
}

/// The summary of a run that was stopped before its simulation was set up (a signal while
/// the floor was painted): outcome `interrupted`, no rows.
fn summarize_unstarted(sc: &Scenario, acc: &MetricsAcc, wall_time: f64) -> Summary {
    let mut s = summary_of(sc, acc, wall_time, 0.0);
    s.outcome = "interrupted".to_string();
    s.controller = serde_json::to_value(sc.controller.kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    s.warnings
        .push("the run was interrupted while it was set up, before its first tick".to_string());
    s
}

/// The summary of `sc` from its rows' metrics `acc` after `sim_time` simulated seconds, with
/// the simulation's own fields (outcome, controller, warnings, adapter, steps) left empty.
fn summary_of(sc: &Scenario, acc: &MetricsAcc, wall_time: f64, sim_time: f64) -> Summary {
    let m = acc.finish();
    let circle = Circle::from_track(&sc.track);
    let last = acc.last();
    let final_radius_error = match sc.track.shape {
        crate::config::TrackShape::Circle => {
            last.map_or(f64::NAN, |r| circle.radial_error([r.x, r.y]).abs())
        }
        crate::config::TrackShape::Path => f64::NAN,
    };
    Summary {
        scenario: sc.display_name().to_string(),
        seed: sc.seed,
        duration: sc.duration,
        plant: sc.plant.model.as_str().to_string(),
        sensors: sc.sensors.model.as_str().to_string(),
        controller: String::new(),
        outcome: String::new(),
        controller_failure: None,
        settle_time: m.settle_time,
        rms_e1: m.rms[0],
        rms_e2: m.rms[1],
        rms_e3: m.rms[2],
        max_abs_e1: m.max_abs[0],
        max_abs_e2: m.max_abs[1],
        max_abs_e3: m.max_abs[2],
        max_abs_e2_after_settle: m.max_abs_e2_after_settle,
        final_radius_error,
        rms_radius_error: m.rms_radius_error,
        final_errors: last.map_or([f64::NAN; 3], |r| r.e_true),
        max_estimate_error: m.max_estimate_error,
        time_line_lost: m.time_line_lost,
        time_clamped: m.time_clamped,
        max_slip: m.max_slip,
        time_slipping: m.time_slipping,
        max_lateral_slip: m.max_lateral_slip,
        estimate_modes: m.modes,
        warnings: Vec::new(),
        adapter: None,
        camera: None,
        version: env!("CARGO_PKG_VERSION").to_string(),
        ticks: acc.rows(),
        steps: 0,
        wall_time,
        real_time_factor: if wall_time > 0.0 {
            sim_time / wall_time
        } else {
            f64::INFINITY
        },
        motors: match sc.plant.model {
            crate::config::PlantModel::Rapier => sc.motors.model.as_str(),
            crate::config::PlantModel::Kinematic => "none",
        }
        .to_string(),
        time_saturated: m.time_saturated,
        max_abs_current: m.max_abs_current,
        rms_cross_track: m.rms_cross_track,
        max_cross_track: m.max_cross_track,
        progress: m.progress,
        laps: m.laps,
        time_per_lap: m.time_per_lap,
        controller_log_dropped_bytes: 0,
    }
}

/// Writes a summary as pretty JSON to `path`.
fn write_summary_to(path: &Path, s: &Summary) -> Result<(), OutputError> {
    let path = path.to_path_buf();
    let mut text = serde_json::to_string_pretty(s).map_err(|e| OutputError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    std::fs::write(&path, text).map_err(|e| OutputError::io(&path, e))
}

/// Height of the strip under the overview that holds the three camera views, px.
pub const INSET_STRIP_PX: u32 = 170;

/// The video of a run: the overview with the three Pixy2 views in a strip under it, at
/// `render.video_fps` of simulated time.
struct Video {
    /// Frames (with the number of video ticks each covers) to the encoder thread.
    frames: Option<std::sync::mpsc::SyncSender<Frame>>,
    encoder: Option<std::thread::JoinHandle<Result<u64, RunError>>>,
    /// The pool that makes the camera views of frames whose full frame is not made yet
    /// ([`crate::sensing::PendingFrame`]), beside the simulation (`None`: they are made on
    /// the simulation's thread).
    views: Option<rayon::ThreadPool>,
    scene: SharedScene,
    fps: f64,
    next: u64,
    time: f64,
}

impl Video {
    fn open(
        sc: &Scenario,
        sim: &Simulation,
        path: &std::path::Path,
        fmt: VideoFormat,
        adapter: AdapterPreference,
    ) -> Result<Self, RunError> {
        let scene = video_scene(sim, adapter)?;
        let [w, h] = sc.render.overview_resolution;
        let fps = sc.render.video_fps;
        let mut writer = VideoWriter::create(path, fmt, w, h + INSET_STRIP_PX, fps as u32)?;
        // Composing and encoding run on their own thread, in order, while the simulation
        // goes on; a short queue bounds the memory held.
        let (tx, rx) = std::sync::mpsc::sync_channel::<Frame>(2);
        let encoder = std::thread::spawn(move || -> Result<u64, RunError> {
            for f in rx {
                let insets = f.insets.wait()?;
                let frame = compose_frame(&f.canvas, &insets, &f.overlays, &f.caption);
                for _ in 0..f.repeat {
                    writer.push(&frame)?;
                }
            }
            Ok(writer.finish()?.frames)
        });
        // Half the cores (one on two): the views take the time the simulation leaves (its
        // serial stages, the overview's raster) instead of making it wait for them. On two
        // cores a second thread measured slower: idle pool threads spin a while before they
        // sleep, and two pools of two took that time from the simulation's work.
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let views = rayon::ThreadPoolBuilder::new()
            .num_threads((cores / 2).max(1))
            .thread_name(|i| format!("pixytrack-views-{i}"))
            .build()
            .ok();
        Ok(Self {
            frames: Some(tx),
            encoder: Some(encoder),
            views,
            scene,
            fps,
            next: 0,
            time: 0.0,
        })
    }

    /// Adds frames up to the row's time.
    fn on_row(
        &mut self,
        sim: &Simulation,
        row: &LogRow,
        footprint: [f64; 2],
    ) -> Result<(), RunError> {
        if row.t + 1e-9 < self.next as f64 / self.fps {
            return Ok(());
        }
        let t0 = Instant::now();
        // A frame whose views are not made yet has them made on the views pool, while the
        // simulation goes on; the encoder waits for them in order.
        let pending = self.views.as_ref().and_then(|p| {
            let job = sim.sensing().pending_frame()?;
            let (tx, rx) = std::sync::mpsc::sync_channel(1);
            let features = job.features().clone();
            p.spawn(move || {
                // A panic drops the sender: the encoder reports the lost views.
                let made = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job.make()));
                if let Ok(f) = made {
                    let _ = tx.send(f.images);
                }
            });
            Some((rx, features))
        });
        let (canvas, insets, overlays, caption) = frame_parts(
            sim,
            &self.scene,
            &FrameTick::of(row),
            footprint,
            self.next,
            pending,
        )?;
        // One frame per video tick that this control tick reaches (control rate >= fps).
        let mut repeat = 0;
        while row.t + 1e-9 >= self.next as f64 / self.fps {
            repeat += 1;
            self.next += 1;
        }
        let frame = Frame {
            canvas,
            insets,
            overlays,
            caption,
            repeat,
        };
        if let Some(tx) = &self.frames {
            if tx.send(frame).is_err() {
                // The encoder stopped on an error: `finish` reports it.
                self.frames = None;
            }
        }
        self.time += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Waits for the encoder and closes the file; returns the frames written.
    fn finish(mut self) -> Result<u64, RunError> {
        drop(self.frames.take());
        match self.encoder.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RunError::Output(OutputError::Plot {
                path: "video".into(),
                msg: "the video encoder thread panicked".into(),
            })),
            None => Ok(0),
        }
    }
}

/// The scene a run's video renders with: the sensing model's own (camera sensing), else a new
/// one on the adapter `adapter` picks.
pub fn video_scene(sim: &Simulation, adapter: AdapterPreference) -> Result<SharedScene, RunError> {
    Ok(match sim.sensing().scene() {
        Some(s) => s,
        None => Scene::new(sim.scenario(), adapter)?.shared(),
    })
}

/// One video frame as a run's video shows it after the control tick of `row` (the pose is the
/// plant's now): the overview with the three camera views in a strip under it, their
/// features drawn on them, and the caption. With `row = None` (before the first tick), the
/// caption and overlays show the reading the next tick will use, with v = w = 0. `index`
/// numbers the frame (sensing without cameras renders its views with it); `scene` is
/// [`video_scene`]'s.
pub fn video_frame(
    sim: &Simulation,
    scene: &SharedScene,
    row: Option<&LogRow>,
    index: u64,
) -> Result<image::RgbaImage, RunError> {
    let footprint = crate::geometry::SensorRig::of(sim.scenario()).footprint;
    let tick = match row {
        Some(r) => FrameTick::of(r),
        None => {
            let reading = sim.current_reading();
            FrameTick {
                t: sim.time().min(sim.scenario().duration),
                e: reading.map_or([f64::NAN; 3], |r| r.estimate.e),
                vw: [0.0, 0.0],
                mode: reading.map_or("none", |r| r.estimate.mode.as_str()),
                sensors_valid: reading.map_or(0, |r| r.estimate.sensors_valid),
                segments: reading.map_or([None; 3], |r| r.segments),
            }
        }
    };
    let (canvas, insets, overlays, caption) =
        frame_parts(sim, scene, &tick, footprint, index, None)?;
    let insets = insets.wait()?;
    Ok(compose_frame(&canvas, &insets, &overlays, &caption))
}

/// What a video frame shows of a control tick.
struct FrameTick {
    /// Simulated time, s.
    t: f64,
    /// The estimated errors.
    e: [f64; 3],
    /// The commanded (v, w), m/s and rad/s.
    vw: [f64; 2],
    /// The estimator's mode.
    mode: &'static str,
    /// The sensors' validity bits.
    sensors_valid: u8,
    /// Each sensor's segment.
    segments: [Option<crate::estimate::Segment>; 3],
}

impl FrameTick {
    fn of(row: &LogRow) -> Self {
        Self {
            t: row.t,
            e: row.e,
            vw: [row.v, row.w],
            mode: row.estimate_mode,
            sensors_valid: row.sensors_valid,
            segments: row.segments,
        }
    }
}

/// The parts of a video frame before composing (the run's video composes on its encoder
/// thread): the canvas (overview over an empty strip), the camera views, their overlays and
/// the caption.
type FrameParts = (image::RgbaImage, Insets, [InsetOverlay; 3], String);

/// The camera views of a video frame: made, or being made on the video's views pool.
enum Insets {
    Made([image::RgbaImage; 3]),
    Pending(std::sync::mpsc::Receiver<[image::RgbaImage; 3]>),
}

impl Insets {
    /// The views, once made (an error when their job panicked).
    fn wait(self) -> Result<[image::RgbaImage; 3], RunError> {
        match self {
            Self::Made(i) => Ok(i),
            Self::Pending(r) => r.recv().map_err(|_| {
                RunError::Output(OutputError::Plot {
                    path: "video".into(),
                    msg: "the camera views of a video frame were not made (their worker panicked)"
                        .into(),
                })
            }),
        }
    }
}

/// [`video_frame`]'s parts; `pending`, the camera views being made elsewhere (with the
/// features of their frame), goes in as [`Insets::Pending`].
fn frame_parts(
    sim: &Simulation,
    scene: &SharedScene,
    row: &FrameTick,
    footprint: [f64; 2],
    index: u64,
    pending: Option<(
        std::sync::mpsc::Receiver<[image::RgbaImage; 3]>,
        [Features; 3],
    )>,
) -> Result<FrameParts, RunError> {
    let pose = sim.plant_state().pose;
    let mut scene = scene.lock().map_err(|_| OutputError::Plot {
        path: "video".into(),
        msg: "renderer poisoned".into(),
    })?;
    let of_features = |f: &[Features; 3]| -> [InsetOverlay; 3] {
        std::array::from_fn(|i| inset_of_features(&f[i], row.sensors_valid & (1 << i) != 0))
    };
    let (insets, overlays) = match pending {
        Some((rx, features)) => (Insets::Pending(rx), of_features(&features)),
        None => match sim.sensing().camera_frame() {
            Some(f) => (Insets::Made(f.images.clone()), of_features(&f.features)),
            None => {
                let imgs = scene.render_views(&pose, row.t, index)?;
                let ov =
                    std::array::from_fn(|i| inset_of_segment(row.segments[i].as_ref(), footprint));
                (Insets::Made(imgs), ov)
            }
        },
    };
    let overview = scene.render_overview(&pose, row.t)?;
    drop(scene);
    // The camera insets go in a strip under the overview, so they never hide the robot: the
    // overview's rows, then the strip's (one buffer, no copy of the overview).
    let (w, h) = overview.dimensions();
    let mut raw = overview.into_raw();
    let strip = [40u8, 40, 44, 255];
    raw.reserve(w as usize * INSET_STRIP_PX as usize * 4);
    for _ in 0..w as usize * INSET_STRIP_PX as usize {
        raw.extend_from_slice(&strip);
    }
    let canvas = image::RgbaImage::from_raw(w, h + INSET_STRIP_PX, raw)
        .expect("the overview and the strip are w x (h + strip) pixels");
    let caption = format!(
        "t {:.2} s  e1 {:+.3} m  e2 {:+.3} m  e3 {:+.3} rad  v {:.2} m/s  w {:.2} rad/s  [{}]",
        row.t, row.e[0], row.e[1], row.e[2], row.vw[0], row.vw[1], row.mode
    );
    Ok((canvas, insets, overlays, caption))
}

/// One video frame on its way to the encoder thread.
struct Frame {
    canvas: image::RgbaImage,
    insets: Insets,
    overlays: [InsetOverlay; 3],
    caption: String,
    repeat: u32,
}

/// PixyMon-style overlay of an extractor's features.
fn inset_of_features(f: &Features, valid: bool) -> InsetOverlay {
    let v4 = |v: &crate::vision::Vector| {
        [
            f32::from(v.x0),
            f32::from(v.y0),
            f32::from(v.x1),
            f32::from(v.y1),
        ]
    };
    InsetOverlay {
        vectors: f.vectors.iter().map(v4).collect(),
        main: f.main.as_ref().map(v4),
        intersections: f
            .intersections
            .iter()
            .map(|i| [f32::from(i.x), f32::from(i.y)])
            .collect(),
        valid,
    }
}

/// Overlay of an ideal segment (metres in {Ci}) in grid units.
fn inset_of_segment(s: Option<&crate::estimate::Segment>, footprint: [f64; 2]) -> InsetOverlay {
    let main = s.map(|s| {
        let a = calib::sensor_to_grid(s.a[0], s.a[1], footprint);
        let b = calib::sensor_to_grid(s.b[0], s.b[1], footprint);
        [a[0] as f32, a[1] as f32, b[0] as f32, b[1] as f32]
    });
    InsetOverlay {
        vectors: main.into_iter().collect(),
        main,
        intersections: Vec::new(),
        valid: s.is_some(),
    }
}

/// Runs a scenario to its end. `on_row` sees each row as it is made (progress bars).
///
/// With an output folder, the folder is locked for the run (a second run into it fails at
/// once) and the files are moved into place when the run ends, replacing every output of an
/// earlier run; a run that fails leaves the earlier run's files as they were.
pub fn run(
    sc: &Scenario,
    opts: &RunOptions,
    on_row: impl FnMut(&LogRow),
) -> Result<RunReport, RunError> {
    run_live(sc, opts, None, on_row)
}

/// [`run`], and with `live` the run is also served on that server as it goes: the channels
/// and messages of `run.mcap` (see [`crate::output::live`]), whether or not the run writes the
/// file. The channels are withdrawn when the run ends; the server keeps running (its owner
/// shuts it down).
pub fn run_live(
    sc: &Scenario,
    opts: &RunOptions,
    live: Option<&LiveServer>,
    mut on_row: impl FnMut(&LogRow),
) -> Result<RunReport, RunError> {
    let start = Instant::now();
    // The run's stop token is current on this thread for the whole run, so that long set-up
    // steps and the controller's waits see it (see `crate::stop`).
    let token = opts
        .stop
        .clone()
        .map(StopToken::from_flag)
        .unwrap_or_default();
    let _stop_scope = crate::stop::enter(token.clone());
    let mut folder = match &opts.out_dir {
        Some(d) => Some(OutputFolder::open(d)?),
        None => None,
    };
    let env = crate::control::ControllerEnv {
        stderr_log: folder.as_ref().map(|f| f.staged("controller.log")),
        stop: opts.stop.clone(),
    };
    let mut mcap_frames = None;
    let file = folder.is_some() && sc.output.mcap;
    let made = if file || live.is_some() {
        simulation_with_frame_tap(sc, opts.adapter, &env).map(|(sim, frames)| {
            mcap_frames = Some(frames);
            sim
        })
    } else {
        Simulation::with_env(sc, opts.adapter, &env)
    };
    let mut sim = match made {
        Ok(mut sim) => {
            sim.set_stage_clocks(opts.stage_times);
            sim
        }
        // Stopped while it was set up (painting a large floor): the run ends as
        // `interrupted`, with its summary.
        Err(e) if token.is_requested() || crate::stop::is_stop(&e) => {
            return interrupted_before_start(sc, folder, start);
        }
        Err(e) => return Err(e.into()),
    };
    let mut mcap = match mcap_frames {
        Some(frames) => {
            let path = match &folder {
                Some(f) if file => Some(f.staged(crate::output::mcap::FILE_NAME)),
                _ => None,
            };
            let others: Vec<Box<dyn crate::output::mcap::Sink>> = match live {
                Some(l) => vec![Box::new(l.sink())],
                None => Vec::new(),
            };
            Some(McapWriter::with_sinks(
                path.as_deref(),
                others,
                sc,
                sc.sensors.model == crate::config::SensorModel::Camera,
                frames,
            )?)
        }
        None => None,
    };
    let mut log = match &folder {
        Some(f) => Some(CsvLog::create(&f.staged("log.csv"))?),
        None => None,
    };
    let mut video = match (&folder, opts.video) {
        (Some(f), Some(fmt)) => {
            let path = f.staged(&format!("video.{}", fmt.extension()));
            match Video::open(sc, &sim, &path, fmt, opts.adapter) {
                Ok(v) => Some(v),
                // A stop while the video's scene was set up: the loop below ends the run.
                Err(RunError::Render(e)) if crate::stop::is_stop(&e) => None,
                // Ideal sensing needs no GPU: without one, the run goes on without a video.
                Err(RunError::Render(e)) => {
                    sim.warn(format!("no video: {e}"));
                    None
                }
                Err(e) => return Err(e),
            }
        }
        _ => None,
    };
    if video.is_none() && mcap.is_none() {
        // Nothing will ask for a camera frame's full raw frames or video views.
        if let Some(Ok(mut scene)) = sim.sensing().scene().as_ref().map(|s| s.lock()) {
            scene.set_full_frames(false);
        }
    }
    let footprint = crate::geometry::SensorRig::of(sc).footprint;
    let route = crate::track::route_of(sc);
    let mut metrics = match sc.track.shape {
        crate::config::TrackShape::Circle => {
            MetricsAcc::for_circle(1.0 / sc.controller.rate, sc.track.center, sc.track.radius)
        }
        crate::config::TrackShape::Path => MetricsAcc::new(1.0 / sc.controller.rate),
    }
    .with_route(route.length(), route.closed());
    let mut trace = Trace::default();
    let mut rows = Vec::new();
    let stopped = || {
        opts.stop
            .as_ref()
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
    };
    let interrupted;
    loop {
        let row = match sim.next_row() {
            Ok(Some(row)) => row,
            // A run that ends as a stop is asked for (a controller wait cut short by it ends
            // the run) is interrupted too.
            Ok(None) => {
                interrupted = stopped();
                break;
            }
            // A step that a stop cut short (a wait on the controller) ends the run as
            // `interrupted`, not as a failed run.
            Err(e) if stopped() || crate::stop::is_stop(&e) => {
                interrupted = true;
                break;
            }
            Err(e) => return Err(e.into()),
        };
        if stopped() {
            interrupted = true;
            break;
        }
        if let Some(l) = log.as_mut() {
            // The controller's extra columns are known from its first tick on.
            l.set_ext_columns(sim.ext_columns());
            l.push(&row)?;
        }
        if let Some(v) = video.as_mut() {
            v.on_row(&sim, &row, footprint)?;
        }
        if let Some(m) = mcap.as_mut() {
            m.on_row(&row, sim.warnings())?;
        }
        on_row(&row);
        metrics.push(&row);
        trace.push(&row);
        if opts.keep_rows {
            rows.push(row);
        }
    }
    sim.finish_controller();
    if let Some(l) = log {
        l.finish()?;
    }
    let (video_time, video_frames) = match video {
        Some(v) => {
            let t0 = Instant::now();
            let t = v.time;
            let frames = v.finish()?;
            (t + t0.elapsed().as_secs_f64(), frames)
        }
        None => (0.0, 0),
    };
    let wall = start.elapsed().as_secs_f64();
    let mut summary = summarize_online(&sim, &metrics, wall);
    if interrupted {
        summary.outcome = "interrupted".to_string();
        // A controller wait that the stop cut short is no failure of the controller.
        summary.controller_failure = None;
        let t = metrics.last().map_or(0.0, |r| r.t);
        summary
            .warnings
            .push(format!("the run was interrupted at t = {t:.3} s"));
    }
    let mcap = match mcap {
        Some(m) => match m.finish(&summary.warnings, &summary.outcome)? {
            (Some(bytes), time) => Some((bytes, time)),
            (None, _) => None,
        },
        None => None,
    };
    if let Some(f) = folder.as_mut() {
        write_summary_to(&f.staged("summary.json"), &summary)?;
        if opts.plots {
            match sc.track.shape() {
                Some(Ok(shape)) => plots::write_all_for_path(
                    &f.staged("plots"),
                    &trace,
                    &crate::track::polylines(&shape),
                    sc.display_name(),
                )?,
                _ => plots::write_all(
                    &f.staged("plots"),
                    &trace,
                    sc.track.center,
                    sc.track.radius,
                    sc.display_name(),
                )?,
            }
        }
        f.commit()?;
    }
    Ok(RunReport {
        rows,
        trace,
        summary,
        times: sim.times.clone(),
        sensing_stages: sim.sensing().stage_times(),
        video_time,
        video_frames,
        mcap,
        ext_columns: sim.ext_columns().to_vec(),
    })
}

/// Ends a run that was stopped before its simulation was made: `summary.json` (outcome
/// `interrupted`, no ticks) and an empty `log.csv` (its header only) replace the earlier
/// run's files, as any interrupted run's do.
fn interrupted_before_start(
    sc: &Scenario,
    mut folder: Option<OutputFolder>,
    start: Instant,
) -> Result<RunReport, RunError> {
    let metrics = MetricsAcc::new(1.0 / sc.controller.rate);
    let summary = summarize_unstarted(sc, &metrics, start.elapsed().as_secs_f64());
    if let Some(f) = folder.as_mut() {
        CsvLog::create(&f.staged("log.csv"))?.finish()?;
        write_summary_to(&f.staged("summary.json"), &summary)?;
        f.commit()?;
    }
    Ok(RunReport {
        rows: Vec::new(),
        trace: Trace::default(),
        summary,
        times: StageTimes::default(),
        sensing_stages: Vec::new(),
        video_time: 0.0,
        video_frames: 0,
        mcap: None,
        ext_columns: Vec::new(),
    })
}

/// A simulation whose sensing is wrapped in a [`FrameTap`], so that every camera frame also
/// reaches the returned queue (for `run.mcap` and the live view).
fn simulation_with_frame_tap(
    sc: &Scenario,
    adapter: AdapterPreference,
    env: &crate::control::ControllerEnv,
) -> Result<(Simulation, FrameQueue), SimError> {
    let frames = FrameQueue::default();
    let plant = crate::plant::create(sc)?;
    let sensing = crate::sensing::create(sc, adapter)?;
    let tap = Box::new(FrameTap::new(sensing, frames.clone()));
    let controller = crate::control::create_controller(sc, env)?;
    Ok((Simulation::with_parts(sc, plant, tap, controller), frames))
}

/// Renders the three Pixy2 views and the overview at each of `times` (s, ascending) of a
/// scenario's run: the run is simulated (its own plant and sensing) up to each time, on the
/// adapter `adapter` picks. Names are `t{T}-pixy1` .. `t{T}-pixy3` and `t{T}-overview`.
pub fn render_frames(
    sc: &Scenario,
    times: &[f64],
    adapter: AdapterPreference,
) -> Result<Vec<(String, image::RgbaImage)>, RunError> {
    let mut sim = Simulation::new(sc, adapter)?;
    let scene = match sim.sensing().scene() {
        Some(s) => s,
        None => Scene::new(sc, adapter)?.shared(),
    };
    let mut out = Vec::new();
    let mut sorted = times.to_vec();
    sorted.sort_by(f64::total_cmp);
    for (k, &t) in sorted.iter().enumerate() {
        while sim.time() + 1e-9 < t && !sim.finished() {
            if sim.next_row()?.is_none() {
                break;
            }
        }
        let pose = sim.plant_state().pose;
        let now = sim.time().min(t.max(0.0));
        let mut s = scene.lock().map_err(|_| OutputError::Plot {
            path: "frames".into(),
            msg: "renderer poisoned".into(),
        })?;
        let views = s.render_views(&pose, now, k as u64)?;
        let overview = s.render_overview(&pose, now)?;
        let tag = format!("t{t}");
        for (i, v) in views.into_iter().enumerate() {
            out.push((format!("{tag}-pixy{}", i + 1), v));
        }
        out.push((format!("{tag}-overview"), overview));
    }
    Ok(out)
}
