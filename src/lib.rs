//! pixytrack: a simulator of a differential-drive robot that follows a circular line with
//! three Pixy2 cameras and the sliding-mode controller of Ngo et al. (the "seed paper").
//!
//! One module per pipeline stage; each stage takes and returns plain data:
//! `config` -> `track` -> `plant` -> `render` -> `vision` -> `estimate` -> `control` -> `output`,
//! driven by the fixed-rate loop in `sim`.

pub mod output;
pub mod render;
pub mod vision;
