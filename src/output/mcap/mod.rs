//! `run.mcap`: a run on one timeline for Foxglove and Rerun (and anything else that reads
//! MCAP): the three camera views with their features drawn over them, the robot's pose and
//! the scene in 3D, the errors, wheels and odometry as plots, and a log of what happened.
//!
//! Channels ([`topic`]); log time and publish time are the simulated time in ns:
//!
//! | topic | schema (encoding) | rate |
//! |---|---|---|
//! | `/pixyN/image` | `foxglove.CompressedImage` (protobuf), JPEG or PNG; with `[output] images = "raw"` `foxglove.RawImage`, `rgb8` | every camera frame |
//! | `/pixyN/calibration` | `foxglove.CameraCalibration` (protobuf) | every camera frame |
//! | `/pixyN/annotations` | `foxglove.ImageAnnotations` (protobuf) | every camera frame |
//! | `/pixyN/features` | `pixytrack.Features` (JSON) | every camera frame |
//! | `/tf` | `foxglove.FrameTransforms` (protobuf) | every control tick |
//! | `/scene` | `foxglove.SceneUpdate` (protobuf) | once, at t = 0 |
//! | `/errors`, `/wheels`, `/odometry` | `pixytrack.*` (JSON) | every control tick |
//! | `/log` | `foxglove.Log` (protobuf) | on events |
//!
//! The camera channels exist when the run renders its cameras (`sensors.model = "camera"`).
//! The images are exactly the frames the extractors saw, after faults (a dead camera's image
//! is still written; its features are empty).
//!
//! The file is written as the run goes: messages are collected in zstd-compressed chunks
//! and a chunk is closed and written out at least once a simulated second (see
//! [`McapWriter::on_row`]), so a run that is killed leaves a file that MCAP readers read up
//! to its last whole chunk (its summary section is missing; readers that scan the file
//! from the start, such as the `mcap` crate's `MessageStream` with
//! `Options::IgnoreEndMagic`, or `mcap recover`, read it). A run that ends, or is
//! interrupted, writes the summary and index, so players can seek at once.
//!
//! Deterministic: nothing in the file depends on the wall clock or the machine (a fixed
//! library string, one zstd worker on every machine), so the same scenario and seed give a
//! byte-identical file.

use std::collections::BTreeMap;
use std::path::Path;

use foxglove::Encode;

use super::log::LogRow;
use super::OutputError;
use crate::config::Scenario;
use crate::faults::FaultSet;
use crate::geometry::SensorRig;
use crate::sensing::CameraFrame;

pub mod messages;
pub mod sink;
mod tap;

pub use messages::{chassis_pose, Level};
pub use sink::{ChannelSpec, McapFile, Sink, CHUNK_SIZE, LIBRARY};
pub use tap::{FrameQueue, FrameTap};

use sink::write_err;

/// Name of the file in the run folder.
pub const FILE_NAME: &str = "run.mcap";

/// The topics of `run.mcap`.
pub mod topic {
    /// Transforms world -> robot -> pixy1..3.
    pub const TF: &str = "/tf";
    /// Floor, line path, robot body and camera footprints.
    pub const SCENE: &str = "/scene";
    /// Errors, sliding variables, SMC output.
    pub const ERRORS: &str = "/errors";
    /// Wheel commands and measurements.
    pub const WHEELS: &str = "/wheels";
    /// Ground truth and dead reckoning.
    pub const ODOMETRY: &str = "/odometry";
    /// Warnings, mode changes, faults starting and ending.
    pub const LOG: &str = "/log";

    /// The topic `/pixyN/<name>` of camera `i` (0-based).
    pub fn camera(i: usize, name: &str) -> String {
        format!("/pixy{}/{name}", i + 1)
    }
}

/// The JSON schemas of the JSON channels.
fn json_schemas() -> [(&'static str, &'static str, Vec<u8>); 3] {
    [
        (
            topic::ERRORS,
            "pixytrack.Errors",
            messages::json_schema(
                "pixytrack.Errors",
                &[
                    "t", "e1", "e2", "e3", "e1_true", "e2_true", "e3_true", "s1", "s2", "s3", "v",
                    "w",
                ],
                &[("estimate_mode", "string"), ("sensors_valid", "integer")],
            ),
        ),
        (
            topic::WHEELS,
            "pixytrack.Wheels",
            messages::json_schema(
                "pixytrack.Wheels",
                &[
                    "t",
                    "w_right",
                    "w_left",
                    "w_right_meas",
                    "w_left_meas",
                    "slip_right",
                    "slip_left",
                    "lat_slip_right",
                    "lat_slip_left",
                    "mu_right",
                    "mu_left",
                ],
                &[
                    ("clamped", "boolean"),
                    ("enc_right", "integer"),
                    ("enc_left", "integer"),
                ],
            ),
        ),
        (
            topic::ODOMETRY,
            "pixytrack.Odometry",
            messages::json_schema(
                "pixytrack.Odometry",
                &[
                    "t",
                    "x",
                    "y",
                    "theta",
                    "x_odo",
                    "y_odo",
                    "theta_odo",
                    "v_true",
                    "w_true",
                    "x_line",
                    "y_line",
                ],
                &[("radius_fit", "number")],
            ),
        ),
    ]
}

/// Channels of one camera (indices into the writer's channels).
#[derive(Debug, Clone, Copy)]
struct CameraChannels {
    image: usize,
    calibration: usize,
    annotations: usize,
    features: usize,
}

/// The sinks of a run's messages: `run.mcap` and any others (the live view), each seeing the
/// same channels, in the same order, and the same bytes.
struct Sinks {
    file: Option<McapFile>,
    others: Vec<Box<dyn Sink>>,
    /// Next sequence number per channel.
    seq: Vec<u32>,
}

impl Sinks {
    /// The path errors name: the file's, or the live view.
    fn path(&self) -> &Path {
        self.file
            .as_ref()
            .map_or(Path::new("live view"), McapFile::path)
    }

    /// Registers a channel with every sink; returns its index.
    fn add(&mut self, spec: ChannelSpec<'_>) -> Result<usize, OutputError> {
        if let Some(f) = self.file.as_mut() {
            f.add_channel(&spec)?;
        }
        for s in &mut self.others {
            s.add_channel(&spec)?;
        }
        self.seq.push(0);
        Ok(self.seq.len() - 1)
    }

    /// A protobuf channel of Foxglove's schema `schema`.
    fn proto(
        &mut self,
        schema: Option<foxglove::Schema>,
        topic: &str,
        latched: bool,
    ) -> Result<usize, OutputError> {
        let s = schema.ok_or_else(|| write_err(self.path(), format!("no schema for {topic}")))?;
        self.add(ChannelSpec {
            topic,
            schema_name: &s.name,
            schema_encoding: &s.encoding,
            schema: &s.data,
            message_encoding: "protobuf",
            latched,
        })
    }

    /// A JSON channel with the JSON schema `schema` named `name`.
    fn json(&mut self, name: &str, schema: &[u8], topic: &str) -> Result<usize, OutputError> {
        self.add(ChannelSpec {
            topic,
            schema_name: name,
            schema_encoding: "jsonschema",
            schema,
            message_encoding: "json",
            latched: false,
        })
    }

    /// Whether a message on `channel` goes anywhere (always with the file).
    fn wants(&self, channel: usize) -> bool {
        self.file.is_some() || self.others.iter().any(|s| s.wants(channel))
    }

    fn write(&mut self, channel: usize, t: f64, data: &[u8]) -> Result<(), OutputError> {
        let seq = &mut self.seq[channel];
        let sequence = *seq;
        *seq = seq.wrapping_add(1);
        let ns = messages::nanos(t);
        if let Some(f) = self.file.as_mut() {
            f.write(channel, sequence, ns, data)?;
        }
        for s in &mut self.others {
            if s.wants(channel) {
                s.write(channel, sequence, ns, data)?;
            }
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), OutputError> {
        if let Some(f) = self.file.as_mut() {
            f.flush()?;
        }
        for s in &mut self.others {
            s.flush()?;
        }
        Ok(())
    }
}

/// Writes `run.mcap` as a run goes, and feeds the same messages to the live view
/// ([`crate::output::live`]) when the run serves one: every message is built here, once.
pub struct McapWriter {
    out: Sinks,
    rig: SensorRig,
    fov_deg: [f64; 2],
    cameras: Option<[CameraChannels; 3]>,
    /// How the camera views are stored (`[output] images`).
    images: crate::config::ImageFormat,
    tf: usize,
    scene: usize,
    errors: usize,
    wheels: usize,
    odometry: usize,
    log: usize,
    frames: FrameQueue,
    faults: FaultSet,
    /// Whether each fault was active at the last row.
    fault_active: Vec<bool>,
    /// Warnings already logged.
    warnings: usize,
    last_mode: Option<&'static str>,
    last_valid: Option<u8>,
    last_t: f64,
    /// Simulated time at or after which the next row closes the chunk, s.
    next_flush: f64,
    buf: Vec<u8>,
    /// Wall time spent in this writer on the caller's thread, s (never written to the file).
    time: f64,
}

impl McapWriter {
    /// Creates `path` for a run of `sc`, registers every schema and channel, and writes the
    /// scene. Camera channels are registered when `cameras` is set (rendered sensing);
    /// `frames` is the queue its [`FrameTap`] fills.
    pub fn create(
        path: &Path,
        sc: &Scenario,
        cameras: bool,
        frames: FrameQueue,
    ) -> Result<Self, OutputError> {
        Self::with_sinks(Some(path), Vec::new(), sc, cameras, frames)
    }

    /// Like [`McapWriter::create`], with `others` (the live view) fed the same messages;
    /// `path = None` writes no file, only to `others`.
    pub fn with_sinks(
        path: Option<&Path>,
        others: Vec<Box<dyn Sink>>,
        sc: &Scenario,
        cameras: bool,
        frames: FrameQueue,
    ) -> Result<Self, OutputError> {
        let file = match path {
            Some(p) => {
                let mut meta = BTreeMap::new();
                meta.insert("scenario".to_string(), sc.display_name().to_string());
                meta.insert("seed".to_string(), sc.seed.to_string());
                meta.insert("duration_s".to_string(), sc.duration.to_string());
                meta.insert("plant".to_string(), sc.plant.model.as_str().to_string());
                meta.insert("sensors".to_string(), sc.sensors.model.as_str().to_string());
                meta.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
                Some(McapFile::create(p, meta)?)
            }
            None => None,
        };
        let mut out = Sinks {
            file,
            others,
            seq: Vec::new(),
        };
        use foxglove::messages as fx;
        let cameras = if cameras {
            let mut ch = Vec::new();
            for i in 0..3 {
                let schema = match sc.output.images {
                    crate::config::ImageFormat::Raw => fx::RawImage::get_schema(),
                    _ => fx::CompressedImage::get_schema(),
                };
                let image = out.proto(schema, &topic::camera(i, "image"), false)?;
                let calibration = out.proto(
                    fx::CameraCalibration::get_schema(),
                    &topic::camera(i, "calibration"),
                    false,
                )?;
                let annotations = out.proto(
                    fx::ImageAnnotations::get_schema(),
                    &topic::camera(i, "annotations"),
                    false,
                )?;
                let features = out.json(
                    "pixytrack.Features",
                    &messages::features_schema(),
                    &topic::camera(i, "features"),
                )?;
                ch.push(CameraChannels {
                    image,
                    calibration,
                    annotations,
                    features,
                });
            }
            Some([ch[0], ch[1], ch[2]])
        } else {
            None
        };
        let tf = out.proto(fx::FrameTransforms::get_schema(), topic::TF, false)?;
        let scene = out.proto(fx::SceneUpdate::get_schema(), topic::SCENE, true)?;
        let mut json = [0usize; 3];
        for (k, (t, name, schema)) in json_schemas().into_iter().enumerate() {
            json[k] = out.json(name, &schema, t)?;
        }
        let log = out.proto(fx::Log::get_schema(), topic::LOG, false)?;
        let rig = SensorRig::of(sc);
        let faults = FaultSet::new(sc);
        let n_faults = faults.iter().count();
        let mut me = Self {
            out,
            rig,
            fov_deg: sc.sensors.fov_deg,
            cameras,
            images: sc.output.images,
            tf,
            scene,
            errors: json[0],
            wheels: json[1],
            odometry: json[2],
            log,
            frames,
            faults,
            fault_active: vec![false; n_faults],
            warnings: 0,
            last_mode: None,
            last_valid: None,
            last_t: 0.0,
            next_flush: 1.0,
            buf: Vec::with_capacity(1 << 18),
            time: 0.0,
        };
        me.proto(me.scene, 0.0, &messages::scene(sc, &rig))?;
        me.log_line(
            0.0,
            Level::Info,
            &format!(
                "run of {} (seed {}, {} sensing, {} plant, {} s)",
                sc.display_name(),
                sc.seed,
                sc.sensors.model.as_str(),
                sc.plant.model.as_str(),
                sc.duration
            ),
        )?;
        Ok(me)
    }

    /// Where the file is being written (`None`: no file, only the live view).
    pub fn path(&self) -> Option<&Path> {
        self.out.file.as_ref().map(McapFile::path)
    }

    fn proto<M: Encode>(&mut self, channel: usize, t: f64, m: &M) -> Result<(), OutputError> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        m.encode(&mut buf)
            .map_err(|e| write_err(self.out.path(), e))?;
        let r = self.out.write(channel, t, &buf);
        self.buf = buf;
        r
    }

    fn json<M: serde::Serialize>(
        &mut self,
        channel: usize,
        t: f64,
        m: &M,
    ) -> Result<(), OutputError> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        serde_json::to_writer(&mut buf, m).map_err(|e| write_err(self.out.path(), e))?;
        let r = self.out.write(channel, t, &buf);
        self.buf = buf;
        r
    }

    /// Writes one `/log` message at simulated time `t` (s).
    pub fn log_line(&mut self, t: f64, level: Level, msg: &str) -> Result<(), OutputError> {
        self.proto(self.log, t, &messages::log_message(t, level, msg))
    }

    /// Writes one camera frame: the three images, their calibrations, annotations and
    /// features. Nothing is written without camera channels; a message no sink wants (a
    /// live view alone, with no subscriber) is not built.
    pub fn on_frame(&mut self, f: &CameraFrame) -> Result<(), OutputError> {
        let Some(ch) = self.cameras else {
            return Ok(());
        };
        for (i, c) in ch.iter().enumerate() {
            let img = &f.images[i];
            let size = [img.width(), img.height()];
            if self.out.wants(c.image) {
                if self.images == crate::config::ImageFormat::Raw {
                    self.proto(c.image, f.t, &messages::raw_image(f.t, i, img))?;
                } else {
                    let m = messages::compressed_image(f.t, i, img, self.images)
                        .map_err(|e| write_err(self.out.path(), e))?;
                    self.proto(c.image, f.t, &m)?;
                }
            }
            if self.out.wants(c.calibration) {
                let cal = messages::calibration(f.t, i, size[0], size[1], self.fov_deg);
                self.proto(c.calibration, f.t, &cal)?;
            }
            if self.out.wants(c.annotations) {
                let ann = messages::annotations(f.t, &f.features[i], size);
                self.proto(c.annotations, f.t, &ann)?;
            }
            if self.out.wants(c.features) {
                self.json(c.features, f.t, &f.features[i])?;
            }
        }
        Ok(())
    }

    /// Writes the frames sensed since the last row, then the row's channels (`/tf`,
    /// `/errors`, `/wheels`, `/odometry`), and logs new `warnings` (the run's warnings so
    /// far), estimator mode changes, sensors losing or finding the line, and faults starting
    /// or ending. Closes the chunk (so a killed run leaves it readable) when the row reaches
    /// the next whole simulated second.
    pub fn on_row(&mut self, row: &LogRow, warnings: &[String]) -> Result<(), OutputError> {
        let t0 = std::time::Instant::now();
        let r = self.write_row(row, warnings);
        self.time += t0.elapsed().as_secs_f64();
        r
    }

    fn write_row(&mut self, row: &LogRow, warnings: &[String]) -> Result<(), OutputError> {
        for f in self.frames.drain() {
            self.on_frame(&f)?;
        }
        let t = row.t;
        if self.out.wants(self.tf) {
            self.proto(self.tf, t, &messages::transforms(row, &self.rig))?;
        }
        if self.out.wants(self.errors) {
            self.json(self.errors, t, &messages::ErrorsMsg::of(row))?;
        }
        if self.out.wants(self.wheels) {
            self.json(self.wheels, t, &messages::WheelsMsg::of(row))?;
        }
        if self.out.wants(self.odometry) {
            self.json(self.odometry, t, &messages::OdometryMsg::of(row))?;
        }
        self.log_events(row, warnings)?;
        // The frames of the next ticks are copied only if a camera channel goes anywhere.
        let want = self.cameras.is_some_and(|ch| {
            ch.iter().any(|c| {
                [c.image, c.calibration, c.annotations, c.features]
                    .into_iter()
                    .any(|k| self.out.wants(k))
            })
        });
        self.frames.set_wanted(want);
        self.last_t = t;
        if t >= self.next_flush || t.is_nan() {
            self.out.flush()?;
            self.next_flush = if t.is_finite() {
                t.floor() + 1.0
            } else {
                f64::INFINITY
            };
        }
        Ok(())
    }

    fn log_events(&mut self, row: &LogRow, warnings: &[String]) -> Result<(), OutputError> {
        let t = row.t;
        self.log_warnings(t, warnings)?;
        if self.last_mode != Some(row.estimate_mode) {
            let msg = match self.last_mode {
                Some(m) => format!("estimator mode {m} -> {}", row.estimate_mode),
                None => format!("estimator mode {}", row.estimate_mode),
            };
            self.log_line(t, Level::Info, &msg)?;
            self.last_mode = Some(row.estimate_mode);
        }
        let valid = row.sensors_valid;
        let before = self.last_valid.unwrap_or(0b111);
        for i in 0..3 {
            let (was, is) = (before & (1 << i) != 0, valid & (1 << i) != 0);
            if was != is {
                let msg = if is {
                    format!("pixy{} sees the line again", i + 1)
                } else {
                    format!("pixy{} does not see the line", i + 1)
                };
                self.log_line(t, Level::Info, &msg)?;
            }
        }
        self.last_valid = Some(valid);
        let changes: Vec<(usize, bool, String)> = self
            .faults
            .iter()
            .filter_map(|(k, f)| {
                let on = f.active(t);
                (on != self.fault_active[k]).then(|| (k, on, describe_fault(k, f)))
            })
            .collect();
        for (k, on, what) in changes {
            self.fault_active[k] = on;
            let msg = format!("{what} {}", if on { "starts" } else { "ends" });
            self.log_line(t, Level::Warning, &msg)?;
        }
        Ok(())
    }

    fn log_warnings(&mut self, t: f64, warnings: &[String]) -> Result<(), OutputError> {
        for w in warnings.iter().skip(self.warnings) {
            self.log_line(t, Level::Warning, w)?;
        }
        self.warnings = self.warnings.max(warnings.len());
        Ok(())
    }

    /// Writes the frames not yet written, the run's last warnings (`warnings`: every warning
    /// of the summary) and how it ended, then the file's summary section and index; returns
    /// the file's size (bytes; `None` without a file) and the wall time spent in the writer on
    /// the caller's thread (s). The other sinks (the live view) are dropped here.
    pub fn finish(
        mut self,
        warnings: &[String],
        outcome: &str,
    ) -> Result<(Option<u64>, f64), OutputError> {
        let t0 = std::time::Instant::now();
        for f in self.frames.drain() {
            self.on_frame(&f)?;
        }
        let t = self.last_t;
        self.log_warnings(t, warnings)?;
        self.log_line(t, Level::Info, &format!("run ended: outcome {outcome}"))?;
        let bytes = match self.out.file.take() {
            Some(f) => Some(f.finish()?),
            None => None,
        };
        let time = self.time + t0.elapsed().as_secs_f64();
        Ok((bytes, time))
    }
}

/// "fault 2 (camera_dead)": a fault as the log names it (1-based, as in the
/// scenario file's `[[faults]]` order).
fn describe_fault(k: usize, f: &crate::config::Fault) -> String {
    format!("fault {} ({})", k + 1, f.name())
}
