//! The 636 x 104 8-bit green image that Pixy2's line program works on, and the area-wise
//! resampling that builds it from a rendered view or a photo of any size.

use std::path::Path;

use super::error::VisionError;

pub use crate::pixy2::{WORK_HEIGHT, WORK_WIDTH};

/// The 636 x 104 single-channel (green) 8-bit image the line extractor works on.
///
/// One working column is half a pixel of Pixy2's 316 x 208 video image and one working row is
/// two video rows, so a line-feature grid cell (8 columns x 2 rows) is 4 x 4 video pixels.
/// Whatever the source size, the whole source frame is mapped onto the whole working image
/// (the camera's full field of view), area-wise: every working pixel is the mean of the source
/// area it covers, with fractional weights at the borders of that area.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkingImage {
    pixels: Vec<u8>,
}

impl WorkingImage {
    /// Builds the working image from an RGBA buffer (`width * height * 4` bytes, row-major,
    /// no row padding), using the green channel only, as the Pixy2 line program does.
    ///
    /// For Pixy2's own 316 x 208 video size this resamples 316 columns to 636 and averages
    /// each pair of rows into one working row.
    pub fn from_rgba(width: u32, height: u32, rgba: &[u8]) -> Result<Self, VisionError> {
        check_buffer(width, height, 4, rgba.len())?;
        Ok(Self::resampled(width as usize, height as usize, 4, 1, rgba))
    }

    /// Builds the working image from a single-channel 8-bit buffer (`width * height` bytes,
    /// row-major), taken to be the green channel.
    pub fn from_gray(width: u32, height: u32, gray: &[u8]) -> Result<Self, VisionError> {
        check_buffer(width, height, 1, gray.len())?;
        Ok(Self::resampled(width as usize, height as usize, 1, 0, gray))
    }

    /// Loads a PNG, JPEG or GIF file of any size (a frame saved from a real Pixy2, a phone
    /// photo, a rendered view) and builds the working image from its green channel.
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

    /// The working image of a decoded picture of any size: its green channel (a grey
    /// picture's only one), area-resampled.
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
                Ok(Self::resampled(w as usize, h as usize, 3, 1, rgb.as_raw()))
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

    /// Area-wise resampling of channel `channel` of an interleaved `channels`-byte image.
    fn resampled(sw: usize, sh: usize, channels: usize, channel: usize, data: &[u8]) -> Self {
        let rows = AreaWeights::new(sh, WORK_HEIGHT);
        let cols = AreaWeights::new(sw, WORK_WIDTH);
        // Vertical pass first: it shrinks tall photos before the horizontal pass.
        let mut mid = vec![0f32; WORK_HEIGHT * sw];
        for oy in 0..WORK_HEIGHT {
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
        let mut pixels = vec![0u8; WORK_WIDTH * WORK_HEIGHT];
        for oy in 0..WORK_HEIGHT {
            let src = &mid[oy * sw..(oy + 1) * sw];
            let out = &mut pixels[oy * WORK_WIDTH..(oy + 1) * WORK_WIDTH];
            for (ox, o) in out.iter_mut().enumerate() {
                let w = &cols.weights[cols.offsets[ox]..cols.offsets[ox + 1]];
                let s = &src[cols.first[ox]..cols.first[ox] + w.len()];
                let v: f32 = w.iter().zip(s).map(|(w, s)| w * s).sum();
                *o = (v + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
        Self { pixels }
    }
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
    fn rendered_view_rows_average_two_rows() {
        // 316 x 208: row 2k = 100, row 2k+1 = 200 -> every working row is 150.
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
        assert!(img.pixels().iter().all(|&p| p == 150));
    }

    #[test]
    fn horizontal_resample_keeps_a_step_in_place() {
        // A step at video column 158 (half of 316) lands at working column 318 (half of 636).
        let (w, h) = (316usize, 208usize);
        let gray: Vec<u8> = (0..w * h)
            .map(|i| if i % w < 158 { 200 } else { 40 })
            .collect();
        let img = WorkingImage::from_gray(w as u32, h as u32, &gray).unwrap();
        let row = img.row(50);
        assert_eq!(row[316], 200);
        assert_eq!(row[317], 200);
        assert_eq!(row[318], 40);
        assert_eq!(row[319], 40);
        assert!(row[..316].iter().all(|&p| p == 200));
        assert!(row[319..].iter().all(|&p| p == 40));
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
