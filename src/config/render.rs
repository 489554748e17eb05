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
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            overview: OverviewMode::Fixed,
            overview_resolution: [640, 480],
            video_fps: 30.0,
        }
    }
}
