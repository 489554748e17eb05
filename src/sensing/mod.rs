//! Sensing: from the plant's state to the tracking errors the controller sees.
//!
//! `truth` reads the errors off the ground-truth pose (the paper's own simulation);
//! `geometric` reports what three ideal Pixy2s would see and runs the paper's estimator;
//! `camera` (rendered frames + extractor) plugs in behind the same trait.

use nalgebra::Isometry3;
use serde::Serialize;

use crate::config::{Scenario, SensorModel};
use crate::control::controller::result;
use crate::control::PixyCall;
use crate::estimate::{Estimate, Segment};
use crate::plant::PlantState;
use crate::render::AdapterPreference;

pub mod camera;
pub mod geometric;
pub mod truth;

pub use camera::{CameraFrame, CameraSensing, PendingFrame};
pub use geometric::GeometricSensing;
pub use truth::TruthSensing;

/// Failures of a sensing model; each keeps its cause.
#[derive(Debug, thiserror::Error)]
pub enum SensingError {
    /// Rendering the camera views failed (or the GPU could not be opened).
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    /// A rendered view could not be turned into the extractor's working image.
    #[error(transparent)]
    Image(#[from] crate::vision::VisionError),
    /// Another thread panicked while it held the renderer.
    #[error("the renderer was poisoned")]
    Poisoned,
}

/// One frame of sensing: the estimate and what each sensor reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reading {
    /// Simulated time of the exposure, s.
    pub t: f64,
    /// Errors, centre, mode and validity bits.
    pub estimate: Estimate,
    /// Per sensor: the segment it reported in its frame {Ci} (m), if any.
    pub segments: [Option<Segment>; 3],
    /// Per sensor: the Pixy2 features it reported (what a controller on the robot gets
    /// through the Pixy2 library); `None` for `truth`, which has no cameras. Boxed: the
    /// three are about 1 KB, and a reading is moved and copied every tick.
    pub features: Option<Box<[crate::vision::Features; 3]>>,
}

/// A sensing model: called at each camera frame with the plant's current state.
pub trait Sensing: Send {
    /// Senses the line at simulated time `t` (s), from the plant's `state` now and the
    /// chassis' 3D pose ({R} in {G}) at any recent time, `chassis_at` (for the exposure and
    /// readout of rendered cameras).
    fn sense(
        &mut self,
        t: f64,
        state: &PlantState,
        chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
    ) -> Result<Reading, SensingError>;
    /// [`Self::sense`] given also eq (1) at the plant's pose, `world_from_robot` (that is,
    /// `state.pose.world_from_robot()`, from [`crate::plant::Plant::world_from_robot`]), for
    /// models that map points of the pose: the same reading, to the bit. The default senses
    /// without it.
    fn sense_at(
        &mut self,
        t: f64,
        state: &PlantState,
        world_from_robot: &crate::geometry::Transform2,
        chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        let _ = world_from_robot;
        self.sense(t, state, chassis_at)
    }
    /// Name of the graphics adapter used, if any (for logs and summaries).
    fn adapter(&self) -> Option<serde_json::Value> {
        None
    }
    /// The effective camera model (`sensors.camera`) of models that render, for summaries.
    fn camera_model(&self) -> Option<serde_json::Value> {
        None
    }
    /// Accumulated time per internal stage, `(name, seconds)`, for benchmarks.
    fn stage_times(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// The last rendered frame, for models that render (none from a scene told that no
    /// full frame would be asked for: [`crate::scene::Scene::set_full_frames`]).
    fn camera_frame(&self) -> Option<&CameraFrame> {
        None
    }
    /// The last rendered frame as work for another thread, when its full frame is not made
    /// yet and can be made later ([`PendingFrame::make`] gives the bytes [`Self::camera_frame`]
    /// would); `None` when it is made already (take [`Self::camera_frame`]) or there is none.
    fn pending_frame(&self) -> Option<PendingFrame> {
        None
    }
    /// The 636 x 104 working image camera `i` (0..3) read at the last frame, for models that
    /// render; `None` for a dead camera or before the first frame.
    fn working_image(&self, i: usize) -> Option<&crate::vision::WorkingImage> {
        let _ = i;
        None
    }
    /// The rendered scene, for models that render (shared with the video).
    fn scene(&self) -> Option<crate::scene::SharedScene> {
        None
    }
    /// Applies a controller's Pixy2 API calls per camera (sensor 1, 2, 3) before the next
    /// frame and returns each call's result code (`control::controller::result`); models
    /// without a line program answer `ERROR` to every call.
    fn pixy_calls(&mut self, calls: &[Vec<PixyCall>; 3]) -> [Vec<(PixyCall, i8)>; 3] {
        std::array::from_fn(|i| calls[i].iter().map(|c| (*c, result::ERROR)).collect())
    }
}

/// Creates the sensing model a scenario selects; a model that renders opens its GPU on the
/// adapter `adapter` picks.
pub fn create(sc: &Scenario, adapter: AdapterPreference) -> Result<Box<dyn Sensing>, SensingError> {
    match sc.sensors.model {
        SensorModel::Truth => Ok(Box::new(TruthSensing::new(sc))),
        SensorModel::Geometric => Ok(Box::new(GeometricSensing::new(sc))),
        SensorModel::Camera => Ok(Box::new(CameraSensing::open(sc, adapter)?)),
    }
}
