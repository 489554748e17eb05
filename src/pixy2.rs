//! The Pixy2 camera's fixed numbers: video frame size, lens field of view, and the sizes of the
//! line program's working image and feature grid. Every module that needs one of them imports
//! it from here.
//!
//! Where a scenario may change a number (`sensors.resolution`, `sensors.fov_deg`), the
//! constant here is the stock Pixy2's value and the scenario's default.

/// Width of the video frame, px.
pub const FRAME_WIDTH: u32 = 316;
/// Height of the video frame, px.
pub const FRAME_HEIGHT: u32 = 208;
/// Video frame size (x, y), px.
pub const FRAME_SIZE: [u32; 2] = [FRAME_WIDTH, FRAME_HEIGHT];

/// Lens field of view (along image x, along image y), degrees.
pub const FOV_DEG: [f64; 2] = [60.0, 40.0];

/// Width of the line program's working image, columns (each half a video pixel).
pub const WORK_WIDTH: usize = 636;
/// Height of the line program's working image, rows (each two video rows).
pub const WORK_HEIGHT: usize = 104;

/// Width of the line-feature grid, cells (636 working columns / 8; 4 video pixels per cell).
pub const GRID_WIDTH: usize = 79;
/// Height of the line-feature grid, cells (104 working rows / 2; 4 video pixels per cell).
pub const GRID_HEIGHT: usize = 52;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_agree_with_each_other() {
        // A grid cell is 8 working columns by 2 working rows, 4 x 4 video pixels.
        assert_eq!(WORK_WIDTH / 8, GRID_WIDTH);
        assert_eq!(WORK_HEIGHT / 2, GRID_HEIGHT);
        assert_eq!(FRAME_HEIGHT as usize, 2 * WORK_HEIGHT);
        assert_eq!(FRAME_WIDTH as usize / 4, GRID_WIDTH);
        assert_eq!(FRAME_HEIGHT as usize / 4, GRID_HEIGHT);
    }
}
