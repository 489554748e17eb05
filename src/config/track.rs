//! `[track]`: the painted line.

use serde::{Deserialize, Serialize};

/// Shape of the line path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackShape {
    /// A circle of `radius` around `center`, travelled counter-clockwise.
    Circle,
}

/// `[track]`: the painted line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Track {
    /// Path shape.
    pub shape: TrackShape,
    /// Circle centre in {G}, m.
    pub center: [f64; 2],
    /// R: circle radius, m.
    pub radius: f64,
    /// Width of the painted band, m.
    pub line_width: f64,
}

impl Default for Track {
    fn default() -> Self {
        Self {
            shape: TrackShape::Circle,
            center: [2.0, 2.0],
            radius: 1.0,
            line_width: 0.02,
        }
    }
}
