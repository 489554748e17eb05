//! The 636 x 104 8-bit green image that Pixy2's line program works on, built the way the
//! camera's grabber reads it (the `capture` stage) from a raw sensor frame, a 316 x 208 video
//! frame, or (after area-wise resampling to 316 x 208) a picture of any other size.

use std::path::Path;

use super::capture;
use super::error::VisionError;
use crate::pixy2::{FRAME_HEIGHT, FRAME_WIDTH};

pub use crate::pixy2::{WORK_HEIGHT, WORK_WIDTH};

/// The 636 x 104 single-channel (green) 8-bit image the line extractor works on.
///
/// One working column is one sensor column (half a video pixel) and one working row is one
/// pair of sensor rows out of every four (every second video row), so a line-feature grid
/// cell (8 columns x 2 rows) is 4 x 4 video pixels. How each source becomes one:
/// - a raw Bayer sensor frame, 632 x 416 ([`WorkingImage::from_bayer`]): the grabber's own
///   row and column selection (firmware frame_m0.c, grabM0R3);
/// - a 316 x 208 video frame (what `pixytrack render` writes and PixyMon shows): each video
///   pixel is taken as its 2 x 2 block of sensor pixels (green channel), then captured as
///   above: working row `r` is video row `2r`, each video pixel fills two working columns;
/// - a 632 x 416 picture: taken as the sensor's green plane, then captured as above;
/// - any other size: area-resampled (each video pixel the mean of the source area it
///   covers) to 316 x 208 first, then taken as a video frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkingImage {
    pixels: Vec<u8>,
}

impl WorkingImage {
    /// Builds the working image from an RGBA buffer (`width * height * 4` bytes, row-major,
    /// no row padding), using the green channel only, as the Pixy2 line program does; see the
    /// type's documentation for how each size is captured.
    pub fn from_rgba(width: u32, height: u32, rgba: &[u8]) -> Result<Self, VisionError> {
        check_buffer(width, height, 4, rgba.len())?;
        Ok(Self::captured(width as usize, height as usize, 4, 1, rgba))
    }

    /// Builds the working image from a single-channel 8-bit buffer (`width * height` bytes,
    /// row-major), taken to be the green channel; sizes as for [`WorkingImage::from_rgba`].
    pub fn from_gray(width: u32, height: u32, gray: &[u8]) -> Result<Self, VisionError> {
        check_buffer(width, height, 1, gray.len())?;
        Ok(Self::captured(width as usize, height as usize, 1, 0, gray))
    }

    /// Builds the working image from a raw Bayer sensor frame of 632 x 416 pixels (one byte a
    /// pixel, row-major, pattern B G / G R), as the Pixy2's grabber reads it: stored row `r`
    /// takes the green of sensor row `4r` at odd columns and of row `4r + 1` at even columns
    /// (firmware frame_m0.c, grabM0R3 and lineM0R3). Other sizes are an error.
    pub fn from_bayer(width: u32, height: u32, raw: &[u8]) -> Result<Self, VisionError> {
        Ok(Self {
            pixels: capture::from_bayer(width, height, raw)?,
        })
    }

    /// Loads a PNG, JPEG or GIF file (a frame saved from a real Pixy2 or PixyMon, a rendered
    /// view, a photo) and builds the working image from its green channel; sizes as for
    /// [`WorkingImage::from_rgba`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, VisionError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| VisionError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let decoded = image::load_from_memory(&bytes).map_err(|e| VisionError::Decode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_decoded(decoded)
    }

    /// The working image of a decoded picture: its green channel (a grey picture's only
    /// one); sizes as for [`WorkingImage::from_rgba`].
    pub fn from_decoded(decoded: image::DynamicImage) -> Result<Self, VisionError> {
        match decoded {
            image::DynamicImage::ImageLuma8(gray) => {
                let (w, h) = gray.dimensions();
                Self::from_gray(w, h, gray.as_raw())
            }
            other => {
                let rgb = other.to_rgb8();
                let (w, h) = rgb.dimensions();
                check_buffer(w, h, 3, rgb.as_raw().len())?;
                Ok(Self::captured(w as usize, h as usize, 3, 1, rgb.as_raw()))
            }
        }
    }

    /// Wraps pixels that already are a 636 x 104 row-major working image.
    pub fn from_working_pixels(pixels: Vec<u8>) -> Result<Self, VisionError> {
        check_buffer(WORK_WIDTH as u32, WORK_HEIGHT as u32, 1, pixels.len())?;
        Ok(Self { pixels })
    }

    /// A working image of one uniform value.
    pub fn uniform(value: u8) -> Self {
        Self {
            pixels: vec![value; WORK_WIDTH * WORK_HEIGHT],
        }
    }

    /// All pixels, row-major, 636 per row.
    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// One working row (636 values); `y` must be below 104.
    pub fn row(&self, y: usize) -> &[u8] {
        &self.pixels[y * WORK_WIDTH..(y + 1) * WORK_WIDTH]
    }

    /// The value at working column `x` (< 636) and row `y` (< 104).
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.pixels[y * WORK_WIDTH + x]
    }

    /// Channel `channel` of an interleaved `channels`-byte image of `sw` x `sh`, captured
    /// according to its size (see the type's documentation).
    fn captured(sw: usize, sh: usize, channels: usize, channel: usize, data: &[u8]) -> Self {
        let (vw, vh) = (FRAME_WIDTH as usize, FRAME_HEIGHT as usize);
        let pixels = if (sw, sh) == (vw, vh) {
            match channels {
                1 => capture::from_video::<1>(data, channel),
                3 => capture::from_video::<3>(data, channel),
                _ => capture::from_video::<4>(data, channel),
            }
        } else if (sw, sh) == (2 * vw, 2 * vh) {
            match channels {
                1 => capture::from_sensor::<1>(data, channel),
                3 => capture::from_sensor::<3>(data, channel),
                _ => capture::from_sensor::<4>(data, channel),
            }
        } else {
            capture::from_video_green(&resample(sw, sh, channels, channel, data, vw, vh))
        };
        Self { pixels }
    }
}

/// Area-wise resampling of channel `channel` of an interleaved `channels`-byte `sw` x `sh`
/// image to `dw` x `dh` single-channel bytes: every output pixel is the mean of the source
/// area it covers, with fractional weights at the borders of that area.
fn resample(
    sw: usize,
    sh: usize,
    channels: usize,
    channel: usize,
    data: &[u8],
    dw: usize,
    dh: usize,
) -> Vec<u8> {
    let rows = AreaWeights::new(sh, dh);
    let cols = AreaWeights::new(sw, dw);
    // Vertical pass first: it shrinks tall photos before the horizontal pass.
    let mut mid = vec![0f32; dh * sw];
    for oy in 0..dh {
        let out = &mut mid[oy * sw..(oy + 1) * sw];
        for (sy, w) in rows.taps(oy) {
            let src = &data[sy * sw * channels..(sy + 1) * sw * channels];
            match channels {
                1 => accumulate::<1>(out, src, channel, w),
                3 => accumulate::<3>(out, src, channel, w),
                _ => accumulate::<4>(out, src, channel, w),
            }
        }
    }
    let mut pixels = vec![0u8; dw * dh];
    for oy in 0..dh {
        let src = &mid[oy * sw..(oy + 1) * sw];
        let out = &mut pixels[oy * dw..(oy + 1) * dw];
        for (ox, o) in out.iter_mut().enumerate() {
            let w = &cols.weights[cols.offsets[ox]..cols.offsets[ox + 1]];
            let s = &src[cols.first[ox]..cols.first[ox] + w.len()];
            let v: f32 = w.iter().zip(s).map(|(w, s)| w * s).sum();
            *o = (v + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
    pixels
}

/// `out[x] += w * src[x * CH + channel]` over a row.
fn accumulate<const CH: usize>(out: &mut [f32], src: &[u8], channel: usize, w: f32) {
    for (o, px) in out.iter_mut().zip(src.chunks_exact(CH)) {
        *o += w * f32::from(px[channel]);
    }
}

fn check_buffer(width: u32, height: u32, channels: u32, len: usize) -> Result<(), VisionError> {
    if width == 0 || height == 0 {
        return Err(VisionError::EmptyImage { width, height });
    }
    let expected = u64::from(width) * u64::from(height) * u64::from(channels);
    if expected != len as u64 {
        return Err(VisionError::BufferSize {
            width,
            height,
            channels,
            expected,
            actual: len,
        });
    }
    Ok(())
}

/// For each of `dst` output samples, the source samples it overlaps and their weights
/// (overlap length / output footprint, summing to 1), when `src` samples are stretched onto
/// `dst` samples edge to edge. Stored flat: output `i` has taps `first[i]..` of `weight[i]`.
struct AreaWeights {
    /// First source sample of each output sample.
    first: Vec<usize>,
    /// Offsets into `weights` (len = dst + 1).
    offsets: Vec<usize>,
    weights: Vec<f32>,
}

impl AreaWeights {
    fn new(src: usize, dst: usize) -> Self {
        let scale = src as f64 / dst as f64;
        let mut first = Vec::with_capacity(dst);
        let mut offsets = Vec::with_capacity(dst + 1);
        let mut weights = Vec::with_capacity(dst * 3);
        offsets.push(0);
        for i in 0..dst {
            // Exact for integer multiples: (i * src) / dst, not i * (src / dst).
            let a = (i * src) as f64 / dst as f64;
            let b = ((i + 1) * src) as f64 / dst as f64;
            let mut lo = a.floor() as usize;
            let hi = (b.ceil() as usize).min(src).max(lo + 1);
            // Skip slivers from rounding at the start.
            while lo + 1 < hi && (lo + 1) as f64 - a <= 1e-12 {
                lo += 1;
            }
            first.push(lo);
            for s in lo..hi {
                let overlap = (b.min((s + 1) as f64) - a.max(s as f64)).max(0.0);
                weights.push((overlap / scale) as f32);
            }
            offsets.push(weights.len());
        }
        Self {
            first,
            offsets,
            weights,
        }
    }

    /// (source index, weight) of output sample `i`.
    fn taps(&self, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let w = &self.weights[self.offsets[i]..self.offsets[i + 1]];
        w.iter()
            .enumerate()
            .map(move |(k, &w)| (self.first[i] + k, w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_for_many_sizes() {
        for src in [1usize, 2, 3, 103, 104, 105, 208, 316, 636, 637, 1296, 4000] {
            for dst in [WORK_WIDTH, WORK_HEIGHT] {
                let w = AreaWeights::new(src, dst);
                assert_eq!(w.first.len(), dst);
                for i in 0..dst {
                    let s: f32 = w.taps(i).map(|t| t.1).sum();
                    assert!((s - 1.0).abs() < 1e-4, "src {src} dst {dst} sum {s}");
                    assert!(w.taps(i).all(|t| t.0 < src));
                }
            }
        }
    }

    #[test]
    fn rendered_view_takes_every_second_row_without_averaging() {
        // 316 x 208: row 2k = 100, row 2k+1 = 200 -> every working row is 100 (the firmware
        // reads sensor rows 4r and 4r+1, both inside video row 2r).
        let (w, h) = (316u32, 208u32);
        let mut rgba = vec![0u8; (w * h * 4) as usize];
        for y in 0..h as usize {
            for x in 0..w as usize {
                let g = if y % 2 == 0 { 100 } else { 200 };
                rgba[(y * w as usize + x) * 4 + 1] = g;
                rgba[(y * w as usize + x) * 4] = 7; // red is ignored
            }
        }
        let img = WorkingImage::from_rgba(w, h, &rgba).unwrap();
        assert!(img.pixels().iter().all(|&p| p == 100));
    }

    #[test]
    fn a_video_step_lands_on_a_sensor_column_without_blur() {
        // A step at video column 158 lands at working column 316 (= 2 x 158), sharp.
        let (w, h) = (316usize, 208usize);
        let gray: Vec<u8> = (0..w * h)
            .map(|i| if i % w < 158 { 200 } else { 40 })
            .collect();
        let img = WorkingImage::from_gray(w as u32, h as u32, &gray).unwrap();
        let row = img.row(50);
        assert!(row[..316].iter().all(|&p| p == 200));
        assert!(row[316..].iter().all(|&p| p == 40));
    }

    #[test]
    fn other_sizes_are_resampled_to_the_video_frame_first() {
        // 632 x 416 is the sensor's green; 948 x 624 (3x the video) is area-resampled.
        let step = |w: usize, h: usize, at: usize| -> Vec<u8> {
            (0..w * h)
                .map(|i| if i % w < at { 200 } else { 40 })
                .collect()
        };
        let s = WorkingImage::from_gray(632, 416, &step(632, 416, 317)).unwrap();
        assert_eq!(s.row(3)[316], 200);
        assert_eq!(s.row(3)[317], 40);
        let big = WorkingImage::from_gray(948, 624, &step(948, 624, 474)).unwrap();
        assert!(big.row(3)[..316].iter().all(|&p| p == 200));
        assert!(big.row(3)[316..].iter().all(|&p| p == 40));
    }

    #[test]
    fn bad_buffers_are_errors() {
        assert!(matches!(
            WorkingImage::from_rgba(0, 10, &[]),
            Err(VisionError::EmptyImage { .. })
        ));
        assert!(matches!(
            WorkingImage::from_gray(10, 10, &[0; 99]),
            Err(VisionError::BufferSize { expected: 100, .. })
        ));
        assert!(WorkingImage::from_working_pixels(vec![0; 5]).is_err());
    }

    #[test]
    fn one_pixel_image_fills_everything() {
        let img = WorkingImage::from_gray(1, 1, &[77]).unwrap();
        assert!(img.pixels().iter().all(|&p| p == 77));
    }
}
