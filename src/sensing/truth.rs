//! `truth` sensing: the errors of eq (12) read off the ground-truth pose.

use super::{GeometricSensing, Reading, Sensing, SensingError};
use crate::config::Scenario;
use crate::estimate::{true_errors_on_route_with, true_errors_with, Estimate, EstimateMode};
use crate::geometry::path::{Route, RouteTracker};
use crate::geometry::Transform2;
use crate::plant::PlantState;

/// Ground-truth errors: the circle centre in {R} gives e1 = x_line, e2 = y_line - R;
/// e3 = counter-clockwise tangent at the nearest point of the circle - theta.
/// The segments ideal sensors would see are reported too (for the log), but not used.
/// On a `path` track the errors are eq (12)'s against the circle of radius R tangent to the
/// route at its nearest point ([`crate::estimate::true_errors_on_route`]), the route followed
/// from tick to tick so a crossing never switches branches.
#[derive(Debug, Clone)]
pub struct TruthSensing {
    center: [f64; 2],
    radius: f64,
    ideal: GeometricSensing,
    /// A `path` track's route and the robot's place on it.
    route: Option<(Route, RouteTracker)>,
}

impl TruthSensing {
    /// Truth sensing of a scenario's circle.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            center: sc.track.center,
            radius: sc.track.radius,
            ideal: GeometricSensing::new(sc),
            route: (sc.track.shape == crate::config::TrackShape::Path)
                .then(|| (crate::track::route_of(sc), RouteTracker::new())),
        }
    }
}

impl Sensing for TruthSensing {
    fn sense(
        &mut self,
        t: f64,
        state: &PlantState,
        chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        self.sense_at(t, state, &state.pose.world_from_robot(), chassis_at)
    }

    /// One transform of the pose (one sine and cosine) for the errors and the segments.
    fn sense_at(
        &mut self,
        t: f64,
        state: &PlantState,
        tf: &Transform2,
        _chassis_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    ) -> Result<Reading, SensingError> {
        let (e, c) = match &mut self.route {
            None => true_errors_with(&state.pose, tf, self.center, self.radius),
            Some((route, tracker)) => {
                let n = tracker.update(route, [state.pose.x, state.pose.y]);
                true_errors_on_route_with(&state.pose, tf, &n, self.radius)
            }
        };
        let segments = self.ideal.segments_with(&state.pose, tf);
        let sensors_valid = segments
            .iter()
            .enumerate()
            .fold(0u8, |v, (i, s)| v | (u8::from(s.is_some()) << i));
        Ok(Reading {
            t,
            estimate: Estimate {
                e,
                center_r: c,
                radius_fit: None,
                mode: EstimateMode::Truth,
                sensors_valid,
            },
            segments,
            features: None,
        })
    }
}
