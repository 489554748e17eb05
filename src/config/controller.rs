//! `[controller]`: the sliding-mode controller of eqs (14)-(19).

use serde::{Deserialize, Serialize};

/// Switching function of the SMC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Switching {
    /// Eq (19): saturation with a unit boundary layer.
    Sat,
    /// Eq (18): the discontinuous sign function.
    Sign,
}

/// `[controller]`: the SMC of eqs (14)-(19).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    /// k1, k2, k3 of K = diag(k1, k2, k3).
    pub gains: [f64; 3],
    /// Reference angular velocity w_ref, rad/s (positive = counter-clockwise).
    pub w_ref: f64,
    /// `sat` (eq 19) or `sign` (eq 18).
    pub switching: Switching,
    /// Control update rate, Hz; commands are held (zero-order hold) between updates.
    pub rate: f64,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            gains: [0.01, 0.5, 1.0],
            w_ref: 1.0,
            switching: Switching::Sat,
            rate: 60.0,
        }
    }
}
