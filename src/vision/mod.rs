//! Pixy2-like line extractor: pure CPU code on an 8-bit image, no GPU types.

mod params;

pub use params::PixyParams;
