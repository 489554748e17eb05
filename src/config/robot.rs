//! `[robot]`: Table I geometry and the start pose.

use serde::{Deserialize, Serialize};

/// `[robot]`: Table I geometry and the start pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Robot {
    /// r: driving wheel radius, m.
    pub wheel_radius: f64,
    /// b: distance from the robot centre to each driving wheel, m.
    pub half_track: f64,
    /// Start pose of the robot centre in {G}.
    pub start: Start,
    /// Wheel speed limit, rad/s; eq (11) commands beyond it are scaled down (both wheels by
    /// the same factor, so the commanded curvature v/w is kept) and the clamp is logged.
    pub max_wheel_speed: f64,
}

impl Default for Robot {
    fn default() -> Self {
        Self {
            wheel_radius: 0.047,
            half_track: 0.365,
            start: Start::default(),
            max_wheel_speed: 40.0,
        }
    }
}

/// Start pose: robot centre (x, y) in {G}, m, and heading in degrees (user-facing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Start {
    /// x of the robot centre in {G}, m.
    pub x: f64,
    /// y of the robot centre in {G}, m.
    pub y: f64,
    /// Heading in {G}, degrees (counter-clockwise from x).
    pub theta_deg: f64,
}

impl Default for Start {
    fn default() -> Self {
        Self {
            x: 1.8,
            y: 0.8,
            theta_deg: 1.0,
        }
    }
}
