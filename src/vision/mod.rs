//! Pixy2-like line extractor: pure CPU code on an 8-bit image, no GPU types.
//!
//! The pipeline of one frame, as in the Pixy2 firmware's line mode:
//! 1. [`WorkingImage`]: the 636 x 104 green image (any source size, area-resampled);
//! 2. edge scans (horizontal with hysteresis, vertical every 4th column) and line crossings
//!    marked on the 79 x 52 grid (one cell = 8 working columns x 2 working rows);
//! 3. tracing of marked cells into lines of 12-point segments;
//! 4. intersections and cleanup;
//! 5. tracking across frames, the main vector, intersections on it and turns
//!    ([`Extractor::process`] returns [`Features`]).
//!
//! Grid coordinates are the real API's: x = 0..=78 left to right, y = 0..=51 top to bottom,
//! raw image space. [`calib`] maps them to metres in a sensor frame.

pub mod calib;
mod edges;
mod error;
mod extractor;
mod features;
mod image;
mod intersect;
mod params;
pub mod synth;
mod trace;

use std::path::PathBuf;

pub use error::VisionError;
pub use extractor::{Extractor, ACQUISITION_LENGTH};
pub use features::{
    format_features_text, Branch, Features, Intersection, Vector, FLAG_INTERSECTION_PRESENT,
    STATE_LEADING, STATE_TRAILING, STATE_VALID,
};
pub use image::{WorkingImage, WORK_HEIGHT, WORK_WIDTH};
pub use params::PixyParams;

/// Line-feature grid width, cells (636 / 8).
pub const GRID_WIDTH: usize = 79;
/// Line-feature grid height, cells (104 / 2).
pub const GRID_HEIGHT: usize = 52;

/// Runs the extractor over image files taken as successive frames at `rate_hz` frames per
/// second (frame k at `round(1000 k / rate_hz)` ms), so tracking state carries over from one
/// image to the next. Returns one [`Features`] per path, in order; the first unreadable file
/// is an error naming it.
pub fn extract_sequence(
    paths: &[PathBuf],
    params: &PixyParams,
    rate_hz: f64,
) -> Result<Vec<Features>, VisionError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(VisionError::InvalidRate(rate_hz));
    }
    let mut ex = Extractor::new(params.clone());
    let mut out = Vec::with_capacity(paths.len());
    for (k, path) in paths.iter().enumerate() {
        let img = WorkingImage::load(path)?;
        let t = (k as f64 * 1000.0 / rate_hz).round();
        let t = if t >= f64::from(u32::MAX) {
            u32::MAX
        } else {
            t as u32
        };
        out.push(ex.process(&img, t));
    }
    Ok(out)
}

/// TEMPORARY debugging dump.
#[doc(hidden)]
pub fn debug_dump(img: &WorkingImage, params: &PixyParams) -> String {
    let e = edges::EdgeSettings::new(params);
    let flags = edges::detect(img, &e);
    let (lines, labels) = trace::trace_lines(&flags);
    let g = intersect::build(
        &lines,
        &labels,
        params.max_merge_dist,
        params.min_line_length,
    );
    let mut s = String::new();
    for y in 0..GRID_HEIGHT {
        for x in 0..GRID_WIDTH {
            let f = flags[y * GRID_WIDTH + x];
            let l = labels[y * GRID_WIDTH + x];
            s.push(match (f, l) {
                (0, _) => '.',
                (_, 0) => ['?', 'h', 'v', 'b'][f as usize],
                (_, l) => (b'A' + (l - 1) % 26) as char,
            });
        }
        s.push('\n');
    }
    for (i, l) in lines.iter().enumerate() {
        s.push_str(&format!(
            "traced {i}: {:?} -> {:?} ({} pts) {:?}\n",
            l.points[0],
            l.points.last().unwrap(),
            l.points.len(),
            l.points
        ));
    }
    for l in g.lines.iter().filter(|l| l.alive) {
        s.push_str(&format!("line {:?} ends {:?}\n", l.p, l.ends));
    }
    for (i, n) in g.inters.iter().enumerate().filter(|n| n.1.alive) {
        s.push_str(&format!("inter {i} {:?}\n", n.pos));
    }
    s
}
