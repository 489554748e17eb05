//! The writer API: [`VideoWriter`] checks sizes and rates, counts frames and hands each frame
//! to the MP4 or GIF sink.

use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};

use image::RgbaImage;

use super::gif::GifSink;
use super::mp4::Mp4Sink;
use super::{VideoError, VideoFormat, VideoStats, MAX_FPS, MAX_GIF_FPS};

/// Writes RGBA frames as an MP4 (H.264) or GIF video at a constant frame rate.
///
/// See the [module docs](crate::output::video) for formats, settings and what an interrupted run leaves.
pub struct VideoWriter {
    path: PathBuf,
    format: VideoFormat,
    width: u32,
    height: u32,
    fps: u32,
    frames: u64,
    sink: Sink,
}

enum Sink {
    Mp4(Box<Mp4Sink>),
    Gif(Box<GifSink>),
    /// Finished or failed.
    Closed,
}

impl fmt::Debug for VideoWriter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("VideoWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("fps", &self.fps)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl VideoWriter {
    /// Creates (truncates) the file at `path` for a `width` x `height` pixel video at `fps`
    /// frames per second (MP4: 1 ..= [`MAX_FPS`]; GIF: 1 ..= [`MAX_GIF_FPS`]).
    ///
    /// Sizes: MP4 from 16 x 16 up to 3840 x 2160 either way round, after padding odd sides
    /// to even (so 15 is allowed, 14 is not); GIF from 1 x 1 up to 65535 x 65535.
    pub fn create(
        path: impl AsRef<Path>,
        format: VideoFormat,
        width: u32,
        height: u32,
        fps: u32,
    ) -> Result<Self, VideoError> {
        let path = path.as_ref().to_path_buf();
        let max_fps = match format {
            VideoFormat::Mp4 => MAX_FPS,
            VideoFormat::Gif => MAX_GIF_FPS,
        };
        if fps == 0 || fps > max_fps {
            return Err(VideoError::InvalidFps {
                fps,
                format,
                max: max_fps,
            });
        }
        let size_err = |allowed| VideoError::InvalidSize {
            width,
            height,
            format,
            allowed,
        };
        if !format.fits(width, height) {
            return Err(size_err(match format {
                VideoFormat::Mp4 => {
                    "16..=3840 by 16..=2160 (either way round, after padding odd sides)"
                }
                VideoFormat::Gif => "1..=65535 by 1..=65535",
            }));
        }
        let file = File::create(&path).map_err(|source| VideoError::Create {
            path: path.clone(),
            source,
        })?;
        let sink = match format {
            VideoFormat::Mp4 => match Mp4Sink::new(file, width, height, fps) {
                Ok(s) => Sink::Mp4(Box::new(s)),
                Err(source) => {
                    let _ = std::fs::remove_file(&path);
                    return Err(VideoError::EncoderInit { path, source });
                }
            },
            VideoFormat::Gif => Sink::Gif(Box::new(GifSink::new(file))),
        };
        Ok(VideoWriter {
            path,
            format,
            width,
            height,
            fps,
            frames: 0,
            sink,
        })
    }

    /// The format being written.
    pub fn format(&self) -> VideoFormat {
        self.format
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The path being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one frame, shown at `frames() / fps` s for `1 / fps` s. The frame must have
    /// the size given to [`create`](Self::create) (else [`VideoError::FrameSize`], and the
    /// writer goes on). After an encoder, muxer or I/O error the writer is closed: later
    /// calls return [`VideoError::Failed`] and the file keeps what was written before.
    pub fn push(&mut self, frame: &RgbaImage) -> Result<(), VideoError> {
        if frame.dimensions() != (self.width, self.height) {
            return Err(VideoError::FrameSize {
                index: self.frames,
                got_width: frame.width(),
                got_height: frame.height(),
                width: self.width,
                height: self.height,
            });
        }
        let index = self.frames;
        let result = match &mut self.sink {
            Sink::Mp4(s) => s.push(frame, index, self.fps, &self.path),
            Sink::Gif(s) => s.push(frame, index, self.fps, &self.path),
            Sink::Closed => {
                return Err(VideoError::Failed {
                    path: self.path.clone(),
                })
            }
        };
        match result {
            Ok(()) => {
                self.frames += 1;
                Ok(())
            }
            Err(e) => {
                self.sink = Sink::Closed;
                Err(e)
            }
        }
    }

    /// Writes what is left and closes the file. With no frames pushed, the empty file is
    /// removed and [`VideoError::NoFrames`] returned.
    pub fn finish(mut self) -> Result<VideoStats, VideoError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<VideoStats, VideoError> {
        let sink = std::mem::replace(&mut self.sink, Sink::Closed);
        if matches!(sink, Sink::Closed) {
            return Err(VideoError::Failed {
                path: self.path.clone(),
            });
        }
        if self.frames == 0 {
            drop(sink);
            let _ = std::fs::remove_file(&self.path);
            return Err(VideoError::NoFrames {
                path: self.path.clone(),
            });
        }
        let (width, height, bytes) = match sink {
            Sink::Mp4(s) => s.finish(self.frames, &self.path)?,
            Sink::Gif(s) => (self.width, self.height, s.finish(&self.path)?),
            Sink::Closed => unreachable!("checked above"),
        };
        Ok(VideoStats {
            format: self.format,
            frames: self.frames,
            width,
            height,
            fps: self.fps,
            duration_s: self.frames as f64 / f64::from(self.fps),
            bytes,
        })
    }
}

impl Drop for VideoWriter {
    /// Finishes the file best-effort if [`VideoWriter::finish`] was not called; never panics.
    fn drop(&mut self) {
        if !matches!(self.sink, Sink::Closed) {
            let _ = self.finish_inner();
        }
    }
}
