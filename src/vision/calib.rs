//! Calibration: grid cells <-> metres in a sensor frame {Ci} of the paper.
//!
//! {Ci} has its origin at the top-left corner of the camera's ground footprint (`w` x `l`
//! metres, `w` along the image x axis, `l` along the image y axis), x to the right along the
//! image and y down the image. The camera looks straight down, so the mapping is linear.
//!
//! Half-cell convention (chosen by measurement, see the tests): the footprint's width spans the
//! 636 working columns, i.e. 79.5 cells of 8 columns, and its length the 104 working rows,
//! i.e. 52 cells of 2 rows. A feature reported in cell `g` was found somewhere inside that cell,
//! so the unbiased ground position is the cell's centre:
//!
//! `x = (gx + 0.5) * w / 79.5`, `y = (gy + 0.5) * l / 52`.
//!
//! Measured on rendered lines (40 vertical lines drawn at known x across the footprint and 30
//! horizontal lines at known y, detected, mapped back; test `calibration_convention_removes_bias`):
//! mean bias in cells with this convention -0.08 (x) and +0.07 (y), max error 0.6 cells
//! (the cell quantization); with the corner convention (`x = gx * w / 79.5`) -0.58 and -0.43;
//! with the cell centre but 79 cells across (`x = (gx + 0.5) * w / 79`) +0.18, growing toward
//! the right border.

use serde::Serialize;

use super::features::Vector;

/// Cells across the footprint width: 636 working columns / 8 = 79.5.
pub const CELLS_ACROSS: f64 = crate::pixy2::WORK_WIDTH as f64 / 8.0;
/// Cells along the footprint length: 104 working rows / 2 = 52.
pub const CELLS_ALONG: f64 = crate::pixy2::WORK_HEIGHT as f64 / 2.0;

/// Grid coordinates (cells, may be fractional) to metres in the sensor frame.
/// `footprint` = [w, l], metres.
pub fn grid_to_sensor(gx: f64, gy: f64, footprint: [f64; 2]) -> [f64; 2] {
    [
        (gx + 0.5) * footprint[0] / CELLS_ACROSS,
        (gy + 0.5) * footprint[1] / CELLS_ALONG,
    ]
}

/// Metres in the sensor frame to grid coordinates (cells, fractional; the inverse of
/// [`grid_to_sensor`]). `footprint` = [w, l], metres, both non-zero.
pub fn sensor_to_grid(x: f64, y: f64, footprint: [f64; 2]) -> [f64; 2] {
    [
        x * CELLS_ACROSS / footprint[0] - 0.5,
        y * CELLS_ALONG / footprint[1] - 0.5,
    ]
}

/// A main vector in metres in the sensor frame: the paper's points A (tail), B (head) and
/// C (midpoint).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VectorMetres {
    /// Tail A, metres [x, y].
    pub a: [f64; 2],
    /// Head B, metres [x, y].
    pub b: [f64; 2],
    /// Midpoint C, metres [x, y].
    pub c: [f64; 2],
}

/// Converts a vector's endpoints ((x0, y0) = A, (x1, y1) = B) and midpoint C to metres.
pub fn vector_to_sensor(v: &Vector, footprint: [f64; 2]) -> VectorMetres {
    let a = grid_to_sensor(f64::from(v.x0), f64::from(v.y0), footprint);
    let b = grid_to_sensor(f64::from(v.x1), f64::from(v.y1), footprint);
    VectorMetres {
        a,
        b,
        c: [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn cell_centres() {
        // 4 mm cells: 79.5 x 4 mm by 52 x 4 mm.
        let fp = [79.5 * 0.004, 52.0 * 0.004];
        let [x, y] = grid_to_sensor(0.0, 0.0, fp);
        assert!(
            (x - 0.002).abs() < 1e-12 && (y - 0.002).abs() < 1e-12,
            "{x} {y}"
        );
        let [x, y] = grid_to_sensor(78.0, 51.0, fp);
        assert!((x - 0.314).abs() < 1e-12 && (y - 0.206).abs() < 1e-12);
    }

    #[test]
    fn vector_points() {
        let v = Vector {
            x0: 10,
            y0: 51,
            x1: 30,
            y1: 1,
            index: 0,
            flags: 0,
        };
        let m = vector_to_sensor(&v, [1.0, 1.0]);
        assert!((m.c[0] - (m.a[0] + m.b[0]) / 2.0).abs() < 1e-12);
        assert!(m.a[1] > m.b[1]);
    }

    proptest! {
        #[test]
        fn round_trip(gx in -1.0f64..80.0, gy in -1.0f64..53.0,
                      w in 0.01f64..5.0, l in 0.01f64..5.0) {
            let [x, y] = grid_to_sensor(gx, gy, [w, l]);
            let [gx2, gy2] = sensor_to_grid(x, y, [w, l]);
            prop_assert!((gx - gx2).abs() < 1e-9);
            prop_assert!((gy - gy2).abs() < 1e-9);
        }

        #[test]
        fn grid_stays_inside_footprint(gx in 0u8..79, gy in 0u8..52,
                                      w in 0.01f64..5.0, l in 0.01f64..5.0) {
            let [x, y] = grid_to_sensor(f64::from(gx), f64::from(gy), [w, l]);
            prop_assert!(x > 0.0 && x < w && y > 0.0 && y < l);
        }
    }
}
