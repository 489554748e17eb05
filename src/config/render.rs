//! `[render]`: the overview camera and the video.

use serde::{Deserialize, Serialize};

/// Overview camera placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverviewMode {
    /// Fixed above the floor centre, showing the whole floor.
    Fixed,
    /// Following the robot from above.
    Follow,
}

/// Where the sensor models' samples come from (`render.camera_sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraSampling {
    /// From the floor picture itself, through the floor homography of each sub-exposure,
    /// whenever nothing but the floor can be in a camera's view (no obstacle in the scene);
    /// else as `pinhole`. The ideal pinhole (`sensors.camera.model = "ideal"`) draws its
    /// views from the floor picture on the CPU in the same case when the graphics adapter is
    /// a CPU one (lavapipe, llvmpipe: its raster is itself a CPU pass, and slower), within
    /// the golden tolerance of the raster; on a hardware adapter, and for a view a lens fault
    /// overlays, the GPU raster draws them.
    #[default]
    Auto,
    /// Always from a pass-1 pinhole raster of each view, resampled (the frames of versions
    /// before `auto`, byte for byte); the ideal pinhole's views always from the GPU raster
    /// (its frames of versions before this one, byte for byte).
    Pinhole,
}

/// `[render]`: overview camera and video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Overview camera mode.
    pub overview: OverviewMode,
    /// Overview image size (width, height), pixels.
    pub overview_resolution: [u32; 2],
    /// Video frame rate in simulated time, Hz.
    pub video_fps: f64,
    /// Where the sensor models (`sensors.camera.model` other than `ideal`) take their
    /// samples from: `auto` or `pinhole`.
    pub camera_sampling: CameraSampling,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            overview: OverviewMode::Fixed,
            overview_resolution: [640, 480],
            video_fps: 30.0,
            camera_sampling: CameraSampling::Auto,
        }
    }
}
