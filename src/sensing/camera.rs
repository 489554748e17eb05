//! `camera` sensing: rendered Pixy2 frames -> the Pixy2-like extractor -> the paper's
//! estimator (the same estimator code as `geometric`).
//!
//! At each camera frame the three views are rendered from the chassis' 3D pose over the
//! exposure (`sensors.camera`: the ideal pinhole, or the Pixy2's optics and sensor into the raw
//! Bayer frame, see `render::sensor`), visual faults are applied as a camera would meet them,
//! each view is captured into the 636 x 104 working image ([`capture`]) and run through its own
//! extractor (tracking state carries over between frames, with millisecond timestamps from the
//! simulated clock), and the main vector's tail A, head B and centre C are mapped to metres in
//! {Ci} by the calibration `estimator.calibration` picks (`lens`: undistorted through the camera
//! model; `linear`: the pinhole footprint). The estimator assumes the nominal mount (level, at
//! `sensors.height`), as the paper does. A dead camera reports nothing.

use std::sync::Arc;
use std::time::Instant;

use image::RgbaImage;
use nalgebra::Isometry3;

use super::{Reading, Sensing, SensingError};
use crate::config::{Calibration, CameraParams, Mount, Scenario};
use crate::control::PixyCall;
use crate::estimate::{Estimator, Segment};
use crate::faults::FaultSet;
use crate::geometry::SensorRig;
use crate::plant::PlantState;
use crate::render::AdapterPreference;
use crate::scene::{DeferredFrame, FullFrame, Scene, SensorFrame, SharedScene};
use crate::vision::host::PixyLine;
use crate::vision::{calib, Features, WorkingImage};

/// The last frame the cameras saw: images and features (for videos and the CLI).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Simulated time of the exposure, s.
    pub t: f64,
    /// The three rendered video views (after faults).
    pub images: [RgbaImage; 3],
    /// The raw Bayer frames of the sensor models (`None` for the ideal pinhole).
    pub raw: Option<[Vec<u8>; 3]>,
    /// Size of each raw frame, sensor px.
    pub raw_size: [u32; 2],
    /// What each extractor reported (empty for a dead camera).
    pub features: [Features; 3],
}

/// Rendered-camera sensing.
pub struct CameraSensing {
    scene: SharedScene,
    rig: SensorRig,
    /// The three cameras' line programs, behind the Pixy2 host API.
    extractors: [PixyLine; 3],
    estimator: Estimator,
    faults: FaultSet,
    frame: u64,
    last: Option<LastFrame>,
    times: [f64; 4],
    camera: CameraParams,
    calibration: Calibration,
    /// The working image each camera's line program read at the last frame.
    working: [Option<WorkingImage>; 3],
}

/// The last frame: made with the exposure, or made on the first [`Sensing::camera_frame`]
/// call from the exposure's pass-1 pictures (runs that keep no frames never make it).
// One, replaced every frame: boxing a variant would buy nothing.
#[allow(clippy::large_enum_variant)]
enum LastFrame {
    Ready(CameraFrame),
    Deferred {
        t: f64,
        features: [Features; 3],
        /// Shared with the [`PendingFrame`]s handed out for it (a video making its views on
        /// another thread).
        frame: Arc<DeferredFrame>,
        made: std::cell::OnceCell<CameraFrame>,
    },
}

/// A camera frame whose raw frames and video views are not made yet, as work that another
/// thread can do ([`Sensing::pending_frame`]): the exposure's plan, the working images the
/// line programs read (the quarter of the raw samples they hold is copied, not computed
/// again) and the features. [`Self::make`] gives the bytes [`Sensing::camera_frame`] would.
pub struct PendingFrame {
    t: f64,
    features: [Features; 3],
    frame: Arc<DeferredFrame>,
    known: [Option<Vec<u8>>; 3],
}

impl std::fmt::Debug for PendingFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PendingFrame")
            .field("t", &self.t)
            .field("frame", &self.frame)
            .finish_non_exhaustive()
    }
}

impl PendingFrame {
    /// Simulated time of the exposure, s.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// What each extractor reported of this frame.
    pub fn features(&self) -> &[Features; 3] {
        &self.features
    }

    /// The frame: raw Bayer frames, video views and features (the sensor pass of the whole
    /// frame runs now, on the calling thread's rayon pool).
    pub fn make(self) -> CameraFrame {
        let known = std::array::from_fn(|i| self.known[i].as_deref());
        camera_frame_of(self.t, self.frame.frame_with(known), self.features)
    }
}

impl LastFrame {
    /// The frame; a deferred one is made now, from `working`, the working images the line
    /// programs took of it (the samples they hold are copied, not computed again).
    fn get(&self, working: &[Option<WorkingImage>; 3]) -> &CameraFrame {
        match self {
            Self::Ready(f) => f,
            Self::Deferred {
                t,
                features,
                frame,
                made,
            } => made.get_or_init(|| {
                let known = std::array::from_fn(|i| working[i].as_ref().map(|w| w.pixels()));
                camera_frame_of(*t, frame.frame_with(known), features.clone())
            }),
        }
    }
}

fn camera_frame_of(t: f64, frame: SensorFrame, features: [Features; 3]) -> CameraFrame {
    CameraFrame {
        t,
        images: frame.video,
        raw: frame.raw,
        raw_size: frame.raw_size,
        features,
    }
}

impl CameraSensing {
    /// Camera sensing of a scenario on a scene (which owns the GPU device).
    pub fn new(sc: &Scenario, scene: SharedScene) -> Self {
        let rig = SensorRig::of(sc);
        Self {
            scene,
            rig,
            extractors: std::array::from_fn(|_| PixyLine::new(sc.sensors.pixy.clone())),
            estimator: Estimator::of(sc),
            faults: FaultSet::new(sc),
            frame: 0,
            last: None,
            times: [0.0; 4],
            camera: sc.sensors.camera.effective(),
            calibration: sc.estimator.calibration,
            working: [None, None, None],
        }
    }

    /// Opens a scene for a scenario on the adapter `adapter` picks and returns camera sensing
    /// on it.
    pub fn open(sc: &Scenario, adapter: AdapterPreference) -> Result<Self, SensingError> {
        let scene = Scene::new(sc, adapter)?;
        Ok(Self::new(sc, scene.shared()))
    }

    /// The scene (shared with the video writer).
    pub fn scene(&self) -> SharedScene {
        self.scene.clone()
    }
}

/// The segment a main vector stands for, in metres in {Ci} (the linear calibration).
pub fn segment_of(v: &crate::vision::Vector, footprint: [f64; 2]) -> Segment {
    let m = calib::vector_to_sensor(v, footprint);
    Segment {
        a: m.a,
        b: m.b,
        c: m.c,
    }
}

/// The segment a main vector stands for, in metres in {Ci}, with calibration `cal`: `lens`
/// undistorts the grid points through the camera model (`camera.distortion`, the pinhole field
/// of view `fov_deg`), `linear` is [`segment_of`].
pub fn segment_with(
    v: &crate::vision::Vector,
    rig: &SensorRig,
    camera: &CameraParams,
    cal: Calibration,
) -> Segment {
    let lens = camera.lens();
    if cal == Calibration::Linear || lens.is_none() {
        return segment_of(v, rig.footprint);
    }
    let th = rig.fov_deg.map(|f| (0.5 * f.to_radians()).tan());
    let m = calib::vector_to_sensor_lens(v, rig.footprint, th, &lens);
    Segment {
        a: m.a,
        b: m.b,
        c: m.c,
    }
}

/// The working image of camera `i` of a frame, captured as the camera's grabber reads it:
/// for the sensor models from the raw 632 x 416 Bayer frame (the greens of sensor rows 4r and
/// 4r + 1, [`WorkingImage::from_bayer`]); for the ideal pinhole from its rendered video view
/// (each pixel taken as its 2 x 2 sensor block). A sensor of another size than the Pixy2's
/// (`sensors.resolution` changed) is captured from its debayered video view.
pub fn capture(frame: &SensorFrame, i: usize) -> Result<WorkingImage, crate::vision::VisionError> {
    let stock = [crate::vision::SENSOR_WIDTH, crate::vision::SENSOR_HEIGHT];
    match &frame.raw {
        Some(raw) if frame.raw_size == stock => {
            WorkingImage::from_bayer(frame.raw_size[0], frame.raw_size[1], &raw[i])
        }
        _ => {
            let img = &frame.video[i];
            WorkingImage::from_rgba(img.width(), img.height(), img.as_raw())
        }
    }
}

impl Sensing for CameraSensing {
    fn sense(
        &mut self,
        t: f64,
        state: &PlantState,
        chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        let t0 = Instant::now();
        let (frame, sensor_s) = {
            let mut scene = self.scene.lock().map_err(|_| SensingError::Poisoned)?;
            if let Some(LastFrame::Deferred { frame, .. }) = self.last.take() {
                // Its pictures are reused unless a pending frame still holds them.
                if let Ok(frame) = Arc::try_unwrap(frame) {
                    scene.recycle(frame);
                }
            }
            let frame = match self.camera.mount {
                Mount::Chassis => scene.render_working(chassis_at, t, self.frame)?,
                Mount::Nominal => {
                    let level = |s: f64| {
                        crate::scene::flat_chassis(&crate::scene::flat_pose(&chassis_at(s)))
                    };
                    scene.render_working(&level, t, self.frame)?
                }
            };
            (frame, scene.take_sensor_seconds())
        };
        let t1 = Instant::now();
        let ms = (t * 1000.0).round().clamp(0.0, f64::from(u32::MAX)) as u32;
        let mut features: [Features; 3] = std::array::from_fn(|_| Features {
            timestamp_ms: ms,
            main: None,
            vectors: Vec::new(),
            intersections: Vec::new(),
            main_intersection: None,
            barcodes: Vec::new(),
        });
        let crate::scene::WorkingFrame { working, full } = frame;
        let mut working = working.map(|w| w.map(Some));
        for (i, kept) in self.working.iter_mut().enumerate() {
            *kept = None;
            if self.faults.dead(i, t) {
                continue;
            }
            *kept = match (&mut working, &full) {
                (Some(w), _) => match w[i].take() {
                    Some(px) => Some(WorkingImage::from_working_pixels(px)?),
                    None => None,
                },
                (None, FullFrame::Ready(frame)) => Some(capture(frame, i)?),
                // A deferred or dropped frame always comes with its working images.
                (None, FullFrame::Deferred(_) | FullFrame::Dropped) => None,
            };
        }
        // The three line programs are independent: they run side by side.
        {
            use rayon::prelude::*;
            features
                .par_iter_mut()
                .zip(self.extractors.par_iter_mut())
                .zip(self.working.par_iter())
                .for_each(|((f, ex), wi)| {
                    if let Some(wi) = wi {
                        *f = ex.frame(wi, ms).clone();
                    }
                });
        }
        let t2 = Instant::now();
        let (rig, cam, cal) = (&self.rig, &self.camera, self.calibration);
        let segs: [Option<Segment>; 3] = std::array::from_fn(|i| {
            features[i]
                .main
                .as_ref()
                .map(|v| segment_with(v, rig, cam, cal))
        });
        let estimate = self.estimator.estimate(&segs, &state.odometry);
        let t3 = Instant::now();
        let render = (t1 - t0).as_secs_f64();
        self.times[0] += render - sensor_s.min(render);
        self.times[3] += sensor_s.min(render);
        self.times[1] += (t2 - t1).as_secs_f64();
        self.times[2] += (t3 - t2).as_secs_f64();
        self.frame += 1;
        let reading = Reading {
            t,
            estimate,
            segments: segs,
            features: Some(Box::new(features.clone())),
        };
        self.last = match full {
            FullFrame::Ready(frame) => Some(LastFrame::Ready(camera_frame_of(t, frame, features))),
            FullFrame::Deferred(frame) => Some(LastFrame::Deferred {
                t,
                features,
                frame: Arc::from(frame),
                made: std::cell::OnceCell::new(),
            }),
            FullFrame::Dropped => None,
        };
        Ok(reading)
    }

    /// The calls go to each camera's host API ([`PixyLine`]), with its result codes and
    /// semantics (a next turn fires at the next intersection, set_vector only in
    /// manual-select mode). `set_lamp` is recorded by the camera; the rendered lamp is
    /// `sensors.camera.lamp` (a call does not switch it yet).
    fn pixy_calls(&mut self, calls: &[Vec<PixyCall>; 3]) -> [Vec<(PixyCall, i8)>; 3] {
        std::array::from_fn(|i| {
            let ex = &mut self.extractors[i];
            calls[i]
                .iter()
                .map(|c| {
                    let r = match *c {
                        PixyCall::SetMode(m) => ex.set_mode(m),
                        PixyCall::SetNextTurn(a) => ex.set_next_turn(a),
                        PixyCall::SetDefaultTurn(a) => ex.set_default_turn(a),
                        PixyCall::ReverseVector => ex.reverse_vector(),
                        PixyCall::SetVector(idx) => ex.set_vector(idx),
                        PixyCall::SetLamp(u, l) => ex.set_lamp(u != 0, l != 0),
                    };
                    (*c, r)
                })
                .collect()
        })
    }

    fn adapter(&self) -> Option<serde_json::Value> {
        let scene = self.scene.lock().ok()?;
        serde_json::to_value(scene.adapter()).ok()
    }

    fn camera_model(&self) -> Option<serde_json::Value> {
        serde_json::to_value(self.camera).ok()
    }

    fn stage_times(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("render+readback", self.times[0]),
            ("sensor model", self.times[3]),
            ("extraction", self.times[1]),
            ("estimation", self.times[2]),
        ]
    }

    fn camera_frame(&self) -> Option<&CameraFrame> {
        self.last.as_ref().map(|l| l.get(&self.working))
    }

    fn pending_frame(&self) -> Option<PendingFrame> {
        match self.last.as_ref()? {
            LastFrame::Deferred {
                t,
                features,
                frame,
                made,
            } if made.get().is_none() => Some(PendingFrame {
                t: *t,
                features: features.clone(),
                frame: frame.clone(),
                known: std::array::from_fn(|i| {
                    self.working[i].as_ref().map(|w| w.pixels().to_vec())
                }),
            }),
            _ => None,
        }
    }

    fn scene(&self) -> Option<SharedScene> {
        Some(self.scene.clone())
    }

    fn working_image(&self, i: usize) -> Option<&WorkingImage> {
        self.working.get(i)?.as_ref()
    }
}
