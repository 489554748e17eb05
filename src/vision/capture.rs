//! Capture: how the Pixy2's line program reads its 636 x 104 working image off the sensor.
//!
//! In line mode the camera streams the mode-1 sensor frame: 632 x 416 sensor pixels covering
//! the video's field of view (one video pixel of the 316 x 208 view is 2 x 2 sensor pixels),
//! Bayer pattern B G / G R (row 0: blue at even columns, green at odd; row 1: green at even,
//! red at odd). For stored row `r` (0..104) the grabber reads sensor rows `4r` and `4r + 1`:
//! the green of row `4r` lands in the odd columns and the green of row `4r + 1` in the even
//! columns of a 636-column row; the next two sensor rows pass while the edge detectors run
//! (firmware frame_m0.c, functions grabM0R3 and lineM0R3). There is no averaging of rows and
//! no horizontal stretching: one working column is one sensor column.
//!
//! Two things the source does not settle, and what we do:
//! - The grabber samples the pixel port for 636 columns of a 632-column window, so columns
//!   632..636 are read past the active pixels. We clamp them to the last green of the same
//!   row (column 631 for odd columns, 630 for even ones), i.e. the edge of the image is
//!   extended, which creates no edge there.
//! - When an edge scan overruns its time slot the firmware skips the next stored row; that
//!   depends on the hardware's timing and is not modelled (every row is captured).

use super::error::VisionError;
use crate::pixy2::{WORK_HEIGHT, WORK_WIDTH};

/// Sensor columns of the mode-1 frame the line program reads.
pub const SENSOR_WIDTH: u32 = 632;
/// Sensor rows of the mode-1 frame the line program reads.
pub const SENSOR_HEIGHT: u32 = 416;

/// The sensor column whose green a working column `c` (0..636) of stored row `r` holds, and
/// whether it comes from the first (`4r`, false) or second (`4r + 1`, true) sensor row.
/// Columns past the sensor's width are clamped to its last green of the same parity.
#[cfg(test)]
fn source_column(c: usize) -> (usize, bool) {
    let w = SENSOR_WIDTH as usize;
    let odd = c % 2 == 1;
    let col = if c < w {
        c
    } else if odd {
        w - 1
    } else {
        w - 2
    };
    (col, !odd)
}

/// Builds the 636 x 104 working image from a raw Bayer frame (`width * height` bytes, one
/// per sensor pixel, row-major), as the firmware's grabber does (module docs).
pub(crate) fn from_bayer(width: u32, height: u32, raw: &[u8]) -> Result<Vec<u8>, VisionError> {
    if width != SENSOR_WIDTH || height != SENSOR_HEIGHT {
        return Err(VisionError::SensorSize { width, height });
    }
    let expected = u64::from(width) * u64::from(height);
    if raw.len() as u64 != expected {
        return Err(VisionError::BufferSize {
            width,
            height,
            channels: 1,
            expected,
            actual: raw.len(),
        });
    }
    Ok(from_sensor::<1>(raw, 0))
}

/// Working image of a 632 x 416 sensor plane of `CH`-byte pixels whose channel `channel` is
/// the green (a raw Bayer frame: `CH = 1`): stored row `r`, column `c` < 632 takes sensor
/// row `4r` (odd `c`) or `4r + 1` (even `c`) at column `c`; columns 632..636 are clamped
/// (module docs). Row by row, two columns at a time; the same values as [`capture`].
pub(crate) fn from_sensor<const CH: usize>(data: &[u8], channel: usize) -> Vec<u8> {
    let w = SENSOR_WIDTH as usize;
    let stride = w * CH;
    let mut out = vec![0u8; WORK_WIDTH * WORK_HEIGHT];
    for (r, row) in out.chunks_exact_mut(WORK_WIDTH).enumerate() {
        let first = &data[4 * r * stride..(4 * r + 1) * stride];
        let second = &data[(4 * r + 1) * stride..(4 * r + 2) * stride];
        let (head, tail) = row.split_at_mut(w);
        for ((o, f), s) in head
            .chunks_exact_mut(2)
            .zip(first.chunks_exact(2 * CH))
            .zip(second.chunks_exact(2 * CH))
        {
            o[0] = s[channel];
            o[1] = f[CH + channel];
        }
        let (even, odd) = (head[w - 2], head[w - 1]);
        for pair in tail.chunks_exact_mut(2) {
            pair[0] = even;
            pair[1] = odd;
        }
    }
    out
}

/// Working image of a 316 x 208 video frame of `CH`-byte pixels whose channel `channel` is
/// the green: each video pixel stands for its 2 x 2 sensor block, so stored row `r` is video
/// row `2r` with every pixel doubled, and columns 632..636 repeat the row's last pixel. The
/// same values as [`capture`] of the frame's green plane, without building that plane.
pub(crate) fn from_video<const CH: usize>(data: &[u8], channel: usize) -> Vec<u8> {
    let vw = (SENSOR_WIDTH / 2) as usize;
    let stride = vw * CH;
    let mut out = vec![0u8; WORK_WIDTH * WORK_HEIGHT];
    for (r, row) in out.chunks_exact_mut(WORK_WIDTH).enumerate() {
        let src = &data[2 * r * stride..(2 * r + 1) * stride];
        let (head, tail) = row.split_at_mut(2 * vw);
        for (o, px) in head.chunks_exact_mut(2).zip(src.chunks_exact(CH)) {
            o[0] = px[channel];
            o[1] = px[channel];
        }
        tail.fill(src[stride - CH + channel]);
    }
    out
}

/// Builds the working image from a green sensor plane sampled by `green(col, sensor_row)`:
/// stored row `r`, column `c` takes sensor row `4r` (odd `c`) or `4r + 1` (even `c`). The
/// plain definition of the capture, kept as the reference of [`from_sensor`] and
/// [`from_video`].
#[cfg(test)]
pub(crate) fn capture(green: impl Fn(usize, usize) -> u8) -> Vec<u8> {
    let mut out = vec![0u8; WORK_WIDTH * WORK_HEIGHT];
    for r in 0..WORK_HEIGHT {
        let row = &mut out[r * WORK_WIDTH..(r + 1) * WORK_WIDTH];
        for (c, o) in row.iter_mut().enumerate() {
            let (col, second) = source_column(c);
            *o = green(col, 4 * r + usize::from(second));
        }
    }
    out
}

/// Working image of a 316 x 208 video frame's green plane (`green[y * 316 + x]`): each video
/// pixel stands for its 2 x 2 block of sensor pixels, then the capture.
pub(crate) fn from_video_green(green: &[u8]) -> Vec<u8> {
    from_video::<1>(green, 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn noise(seed: u64, n: usize) -> Vec<u8> {
        let mut x = seed | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn row_wise_capture_equals_the_plain_definition(seed in any::<u64>(), channel in 0usize..4) {
            let (w, h) = (SENSOR_WIDTH as usize, SENSOR_HEIGHT as usize);
            let raw = noise(seed, w * h);
            prop_assert_eq!(
                from_sensor::<1>(&raw, 0),
                capture(|col, srow| raw[srow * w + col])
            );
            let rgba = noise(seed ^ 0x5555, w * h * 4);
            prop_assert_eq!(
                from_sensor::<4>(&rgba, channel),
                capture(|col, srow| rgba[(srow * w + col) * 4 + channel])
            );
            let (vw, vh) = (w / 2, h / 2);
            let video = noise(seed ^ 0xaaaa, vw * vh * 4);
            prop_assert_eq!(
                from_video::<4>(&video, channel),
                capture(|col, srow| video[((srow / 2) * vw + col / 2) * 4 + channel])
            );
            let green = &video[..vw * vh];
            prop_assert_eq!(
                from_video::<1>(green, 0),
                capture(|col, srow| green[(srow / 2) * vw + col / 2])
            );
        }
    }

    #[test]
    fn bayer_rows_and_columns_follow_the_grabber() {
        // Encode (sensor row, column) into every raw byte: row 4r gives odd columns, row
        // 4r + 1 even ones; the blue and red pixels never appear.
        let (w, h) = (SENSOR_WIDTH as usize, SENSOR_HEIGHT as usize);
        let raw: Vec<u8> = (0..w * h)
            .map(|i| {
                let (s, c) = (i / w, i % w);
                let green = (s % 2 == 0 && c % 2 == 1) || (s % 2 == 1 && c % 2 == 0);
                if green {
                    ((s * 7 + c) % 251) as u8
                } else {
                    255
                }
            })
            .collect();
        let img = from_bayer(632, 416, &raw).unwrap();
        for r in [0usize, 1, 50, 103] {
            for c in [0usize, 1, 2, 3, 300, 301, 630, 631] {
                let s = 4 * r + usize::from(c % 2 == 0);
                assert_eq!(
                    img[r * WORK_WIDTH + c],
                    ((s * 7 + c) % 251) as u8,
                    "r {r} c {c}"
                );
            }
            // Past the sensor: clamped to the last green of the same parity.
            let row = &img[r * WORK_WIDTH..(r + 1) * WORK_WIDTH];
            assert_eq!(row[632], row[630]);
            assert_eq!(row[634], row[630]);
            assert_eq!(row[633], row[631]);
            assert_eq!(row[635], row[631]);
        }
    }

    #[test]
    fn bayer_size_is_checked() {
        assert!(matches!(
            from_bayer(316, 208, &[0; 316 * 208]),
            Err(VisionError::SensorSize { .. })
        ));
        assert!(matches!(
            from_bayer(632, 416, &[0; 10]),
            Err(VisionError::BufferSize { .. })
        ));
    }

    #[test]
    fn video_frame_takes_even_rows_and_doubles_columns() {
        // Video row y = y, column x = x: working row r is video row 2r, column c video c/2.
        let g: Vec<u8> = (0..316 * 208)
            .map(|i| ((i / 316) as u8).wrapping_mul(3) ^ (i % 316) as u8)
            .collect();
        let img = from_video_green(&g);
        for r in [0usize, 7, 103] {
            for c in [0usize, 1, 2, 401, 631] {
                assert_eq!(img[r * WORK_WIDTH + c], g[2 * r * 316 + c / 2]);
            }
            for c in 632..636 {
                assert_eq!(img[r * WORK_WIDTH + c], g[2 * r * 316 + 315]);
            }
        }
    }
}
