//! pixytrack: a simulator of a differential-drive robot that follows a circular line with
//! three Pixy2 cameras and the sliding-mode controller of Ngo et al. (the "seed paper").
//!
//! One module per pipeline stage; each stage takes and returns plain data:
//! `config` -> `track` -> `plant` -> `render` -> `vision` -> `estimate` -> `control` -> `output`,
//! driven by the fixed-rate loop in `sim`. Two leaf modules hold what every stage shares:
//! `geometry` (frames, poses, the sensor rig, the circle) and `pixy2` (the camera's fixed sizes).

/// The simulator's version (the crate's, as `summary.json` and `pixytrack --version` give it).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

pub mod check;
pub mod config;
pub mod control;
pub mod estimate;
pub mod faults;
pub mod geometry;
pub mod input;
pub mod output;
pub mod pixy2;
pub mod plant;
pub mod render;
pub mod run;
pub mod scene;
pub mod sensing;
pub mod sim;
pub mod stop;
pub mod sweep;
pub mod track;
pub mod vision;
