//! Every camera frame of a run, as the extractor saw it, on its way to `run.mcap`.
//!
//! The run loop sees one row per control tick, but the cameras may run faster than the
//! controller: [`FrameTap`] wraps the run's sensing model and queues a copy of each frame
//! right after it is sensed, so the MCAP writer gets every frame, in order.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use crate::plant::PlantState;
use crate::scene::SharedScene;
use crate::sensing::{CameraFrame, Reading, Sensing, SensingError};

/// Frames sensed and not yet written, oldest first (shared by the tap and the writer), and
/// whether the writer wants them at all (a live view alone, with nobody watching a camera
/// channel, does not: then the tap copies nothing).
#[derive(Debug, Clone)]
pub struct FrameQueue(Arc<Shared>);

#[derive(Debug)]
struct Shared {
    frames: Mutex<VecDeque<CameraFrame>>,
    wanted: AtomicBool,
}

impl Default for FrameQueue {
    fn default() -> Self {
        Self(Arc::new(Shared {
            frames: Mutex::new(VecDeque::new()),
            wanted: AtomicBool::new(true),
        }))
    }
}

impl FrameQueue {
    /// Takes every queued frame, oldest first.
    pub fn drain(&self) -> Vec<CameraFrame> {
        match self.0.frames.lock() {
            Ok(mut q) => q.drain(..).collect(),
            Err(p) => p.into_inner().drain(..).collect(),
        }
    }

    /// Whether the tap queues the frames it sees from now on (at first: yes).
    pub fn set_wanted(&self, wanted: bool) {
        self.0.wanted.store(wanted, Ordering::Relaxed);
    }

    fn wanted(&self) -> bool {
        self.0.wanted.load(Ordering::Relaxed)
    }

    fn push(&self, f: CameraFrame) {
        match self.0.frames.lock() {
            Ok(mut q) => q.push_back(f),
            Err(p) => p.into_inner().push_back(f),
        }
    }
}

/// A sensing model that passes everything through to `inner` and queues a copy of each
/// camera frame (images after faults, and the features each extractor reported).
pub struct FrameTap {
    inner: Box<dyn Sensing>,
    queue: FrameQueue,
}

impl FrameTap {
    /// Wraps `inner`; frames go to `queue`.
    pub fn new(inner: Box<dyn Sensing>, queue: FrameQueue) -> Self {
        Self { inner, queue }
    }
}

impl Sensing for FrameTap {
    fn sense(
        &mut self,
        t: f64,
        state: &PlantState,
        chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        self.sense_at(t, state, &state.pose.world_from_robot(), chassis_at)
    }

    fn sense_at(
        &mut self,
        t: f64,
        state: &PlantState,
        world_from_robot: &crate::geometry::Transform2,
        chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        let r = self
            .inner
            .sense_at(t, state, world_from_robot, chassis_at)?;
        if self.queue.wanted() {
            if let Some(f) = self.inner.camera_frame() {
                self.queue.push(f.clone());
            }
        }
        Ok(r)
    }

    fn adapter(&self) -> Option<serde_json::Value> {
        self.inner.adapter()
    }

    fn stage_times(&self) -> Vec<(&'static str, f64)> {
        self.inner.stage_times()
    }

    fn camera_frame(&self) -> Option<&CameraFrame> {
        self.inner.camera_frame()
    }

    fn pending_frame(&self) -> Option<crate::sensing::PendingFrame> {
        self.inner.pending_frame()
    }

    fn working_image(&self, i: usize) -> Option<&crate::vision::WorkingImage> {
        self.inner.working_image(i)
    }

    fn scene(&self) -> Option<SharedScene> {
        self.inner.scene()
    }

    fn pixy_calls(
        &mut self,
        calls: &[Vec<crate::control::PixyCall>; 3],
    ) -> [Vec<(crate::control::PixyCall, i8)>; 3] {
        self.inner.pixy_calls(calls)
    }
}
