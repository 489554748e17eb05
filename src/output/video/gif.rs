//! The GIF sink: the image crate's encoder streaming into a file that latches I/O errors.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::sync::{Arc, Mutex};

use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, RgbaImage};

use super::{VideoError, GIF_SPEED};

/// The GIF file, shared between the writer and the encoder, latching the first I/O error.
struct GifFile {
    file: BufWriter<File>,
    error: Option<io::Error>,
    bytes: u64,
}

/// A `Write` into [`GifFile`] that never fails: the first error is kept for the writer to
/// report, and later writes are dropped. (So the GIF encoder can never panic or stop
/// half-way through a frame on an I/O error.)
#[derive(Clone)]
struct LatchWriter(Arc<Mutex<GifFile>>);

impl LatchWriter {
    fn with<T>(&self, f: impl FnOnce(&mut GifFile) -> T) -> T {
        let mut guard = self.0.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut guard)
    }
}

impl Write for LatchWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.with(|g| {
            if g.error.is_none() {
                match g.file.write_all(buf) {
                    Ok(()) => g.bytes += buf.len() as u64,
                    Err(e) => g.error = Some(e),
                }
            }
        });
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.with(|g| {
            if g.error.is_none() {
                if let Err(e) = g.file.flush() {
                    g.error = Some(e);
                }
            }
        });
        Ok(())
    }
}

/// Encodes frames into the GIF file as they come.
pub(super) struct GifSink {
    shared: LatchWriter,
    encoder: Option<GifEncoder<LatchWriter>>,
}

impl GifSink {
    /// A sink writing into `file`.
    pub(super) fn new(file: File) -> Self {
        let shared = LatchWriter(Arc::new(Mutex::new(GifFile {
            file: BufWriter::with_capacity(1 << 16, file),
            error: None,
            bytes: 0,
        })));
        GifSink {
            encoder: Some(GifEncoder::new_with_speed(shared.clone(), GIF_SPEED)),
            shared,
        }
    }

    fn take_error(&self, path: &Path) -> Result<(), VideoError> {
        match self.shared.with(|g| g.error.take()) {
            Some(source) => Err(VideoError::Io {
                path: path.to_path_buf(),
                source,
            }),
            None => Ok(()),
        }
    }

    /// Encodes frame `index`, shown for its share of `fps`.
    pub(super) fn push(
        &mut self,
        frame: &RgbaImage,
        index: u64,
        fps: u32,
        path: &Path,
    ) -> Result<(), VideoError> {
        let gif_err = |source: image::ImageError| VideoError::Gif { index, source };
        let Some(encoder) = self.encoder.as_mut() else {
            return Err(VideoError::Failed {
                path: path.to_path_buf(),
            });
        };
        if index == 0 {
            encoder.set_repeat(Repeat::Infinite).map_err(gif_err)?;
        }
        let mut img = frame.clone();
        for p in img.pixels_mut() {
            p[3] = 255;
        }
        let cs = gif_delay_cs(index, fps);
        let delay = Delay::from_numer_denom_ms(cs * 10, 1);
        encoder
            .encode_frame(Frame::from_parts(img, 0, 0, delay))
            .map_err(gif_err)?;
        self.take_error(path)
    }

    /// Writes the trailer, flushes; returns the bytes written.
    pub(super) fn finish(mut self, path: &Path) -> Result<u64, VideoError> {
        // Dropping the gif encoder writes the trailer into the shared file.
        drop(self.encoder.take());
        let mut w = self.shared.clone();
        let _ = w.flush();
        self.take_error(path)?;
        Ok(self.shared.with(|g| g.bytes))
    }
}

/// Delay of GIF frame `index` at `fps`, in centiseconds: the difference of the rounded
/// show times of frames `index + 1` and `index`, so delays never drift.
fn gif_delay_cs(index: u64, fps: u32) -> u32 {
    let fps = u64::from(fps.max(1));
    let at = |k: u64| (k.saturating_mul(200) + fps) / (2 * fps); // round(100 k / fps)
    (at(index + 1) - at(index)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gif_delays_sum_exactly() {
        for fps in [1, 7, 24, 25, 30, 50, 60, 100] {
            let n = 3 * u64::from(fps);
            let total: u32 = (0..n).map(|k| gif_delay_cs(k, fps)).sum();
            assert_eq!(total, 300, "fps {fps}");
            assert!((0..n).all(|k| gif_delay_cs(k, fps) >= 1));
        }
        let d: Vec<u32> = (0..6).map(|k| gif_delay_cs(k, 30)).collect();
        assert_eq!(d, vec![3, 4, 3, 3, 4, 3]);
    }
}
