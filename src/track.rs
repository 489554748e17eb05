//! The scenario's world as geometry: the line path, the start pose and the sensor rig of a
//! scenario, built from its sections. The types and the frame conventions ({G}, {R}, {Ci} of
//! the paper; see ARCHITECTURE.md) live in [`crate::geometry`]; this module is the one place
//! that maps scenario sections onto them, so that `geometry` (and the renderer, which uses it)
//! never depends on the scenario format.

use crate::config::{Scenario, Sensors, Track};
use crate::geometry::path::Route;
use crate::geometry::{Circle, Pose, SensorRig};

impl Pose {
    /// Start pose of a scenario: `robot.start` in {G} (m, rad).
    pub fn start_of(sc: &Scenario) -> Self {
        Self::new(sc.robot.start.x, sc.robot.start.y, sc.start_theta())
    }
}

impl Circle {
    /// The circle of a `[track]` section.
    pub fn from_track(t: &Track) -> Self {
        Self::new(t.center, t.radius, t.line_width)
    }
}

/// The route of a scenario's track ([`crate::config::Track::route`]); a scenario that passed
/// validation always has one, and should it not, the circle's route stands in.
pub fn route_of(sc: &Scenario) -> Route {
    sc.track
        .route()
        .unwrap_or_else(|_| Route::circle(sc.track.center, sc.track.radius))
}

/// Each subpath of a parsed path as a polyline sampled every centimetre (and at every
/// piece's ends), m in {G}: for plots.
pub fn polylines(shape: &crate::geometry::path::PathShape) -> Vec<Vec<(f64, f64)>> {
    shape
        .subpaths
        .iter()
        .map(|sub| {
            let mut line = Vec::new();
            for p in &sub.pieces {
                let len = p.length();
                let n = (len / 0.01).ceil().max(1.0) as usize;
                for k in 0..=n {
                    let q = p.at(len * k as f64 / n as f64).0;
                    line.push((q[0], q[1]));
                }
            }
            line
        })
        .collect()
}

impl SensorRig {
    /// The rig of a `[sensors]` section on a track of radius `track_radius` (m): the lenses
    /// on the track's arc (Assumption 3, see [`SensorRig::on_track_arc`]).
    pub fn new(sensors: &Sensors, track_radius: f64) -> Self {
        Self::on_track_arc(
            sensors.spacing,
            track_radius,
            sensors.height,
            sensors.fov_deg,
            sensors.resolution,
        )
    }

    /// The rig of a scenario.
    pub fn of(sc: &Scenario) -> Self {
        Self::new(&sc.sensors, sc.track.radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_sections_map_onto_the_geometry() {
        let sc = Scenario::builtin("paper-fig5", &[]).unwrap();
        let rig = SensorRig::of(&sc);
        let s = &sc.sensors;
        assert_eq!(
            rig,
            SensorRig::on_track_arc(s.spacing, 1.0, s.height, s.fov_deg, s.resolution)
        );
        assert_eq!(rig.resolution, crate::pixy2::FRAME_SIZE);
        assert_eq!(rig.fov_deg, crate::pixy2::FOV_DEG);
        let c = Circle::from_track(&sc.track);
        assert_eq!((c.center, c.radius, c.line_width), ([2.0, 2.0], 1.0, 0.02));
        let p = Pose::start_of(&sc);
        assert_eq!((p.x, p.y), (1.8, 0.8));
        assert!((p.theta - 1f64.to_radians()).abs() < 1e-15);
    }
}
