//! Video writers: H.264 MP4 and GIF.
//!
//! [`VideoWriter`] takes RGBA frames one at a time ([`VideoWriter::push`]) and writes them as
//! a video at a constant, integer frame rate. Time comes only from the frame count (frame
//! `k` is shown at `k / fps` s), never from the wall clock, and every encoder setting is a
//! constant, so the same frames give byte-identical files (on the same build).
//!
//! # MP4 (H.264)
//! - Encoder: OpenH264, single-threaded, constant settings (see [`Mp4Settings`]): bitrate
//!   rate control with a ceiling of about 0.22 bit per pixel per frame (2.05 Mbit/s at
//!   640 x 480 x 30 fps) and QP 12 ..= 36, so simple scenes (flat floor, lines, text) stay
//!   at the fine end, well under the ceiling (about 100 KiB per second of video); no frame
//!   skipping (every pushed frame is one sample); an IDR frame every `fps` frames (1 s);
//!   Constrained Baseline profile (no B-frames). Colour: RGB -> BT.601 limited-range YUV
//!   4:2:0 (integer maths), signalled in the SPS; alpha is ignored.
//! - Odd sizes: H.264 4:2:0 needs even dimensions, so an odd width (height) is *padded* by
//!   one column (row) that repeats the last one; the file then reports the padded size
//!   ([`VideoStats::width`], [`VideoStats::height`]). Nothing of the frame is cropped.
//! - Container: *fragmented* MP4 (`ftyp` + `moov` with `mvex`, then one `moof` + `mdat`
//!   fragment per second, each starting with its IDR frame), muxed by muxide. Media
//!   timescale `1000 x fps` ticks per second, 1000 ticks per frame, so timestamps are exact.
//!   Each fragment is written and flushed to the OS as soon as its GOP is complete.
//!   [`VideoWriter::finish`] writes the last fragment and then patches the total duration
//!   into `mvhd`, `tkhd` and `mdhd` (left 0 while writing, as in any live fMP4).
//! - **What an interrupted run leaves**: if the process dies (kill, power loss) the file holds
//!   the header and every complete fragment, and plays in ffmpeg/VLC/browsers up to the last
//!   complete second; the frames of the unfinished second (at most `fps` frames) are lost and
//!   the header's duration fields still read 0 (players then take the duration from the
//!   fragments). If the writer is *dropped* without `finish` (an error or a panic unwinding
//!   through the caller), `Drop` finishes the file as `finish` would, ignoring errors.
//!
//! # GIF
//! - image crate's encoder: a palette of up to 256 colours per frame (exact when the frame
//!   has at most 256 colours, otherwise NeuQuant at speed [`GIF_SPEED`]), loops forever,
//!   frame `k` lasts `round(100 (k+1) / fps) - round(100 k / fps)` centiseconds, so the total
//!   length is `frames / fps` to within 10 ms (GIF delays are whole centiseconds; browsers
//!   stretch delays under 2 cs, so prefer `fps <= 50` for GIF). Any size up to 65535 x 65535,
//!   odd sizes as they are; alpha is ignored (frames are opaque).
//! - Frames stream to the file as they come; an interrupted run leaves a GIF without its
//!   one-byte trailer, which decoders read up to the last complete frame (less what was still
//!   in the write buffer, up to 64 KiB).
//!
//! # Errors
//! Every failure is a [`VideoError`]; nothing here panics on bad input (unwritable path, zero
//! or odd size, wrong frame size, zero fps, I/O errors). A writer that got an error should be
//! dropped; its file is whatever had been written.

use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::{Arc, Mutex};

use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, RgbaImage};
use muxide::fragmented::{FragmentConfig, FragmentedMuxer};
use openh264::encoder::{
    BitRate, Complexity, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, QpRange,
    RateControlMode, SpsPpsStrategy, UsageType, VuiConfig,
};
use openh264::formats::YUVSource;
use openh264::{OpenH264API, Timestamp};

/// Highest frame rate accepted, in frames per second (MP4).
pub const MAX_FPS: u32 = 1000;
/// Highest frame rate accepted for GIF, in frames per second (GIF delays are centiseconds).
pub const MAX_GIF_FPS: u32 = 100;
/// Largest MP4 frame side, in pixels (OpenH264 limit: 3840 x 2160 either way round).
pub const MAX_MP4_LONG_SIDE: u32 = 3840;
/// Largest MP4 frame short side, in pixels.
pub const MAX_MP4_SHORT_SIDE: u32 = 2160;
/// Smallest MP4 frame side after padding, in pixels (OpenH264 limit).
pub const MIN_MP4_SIDE: u32 = 16;
/// NeuQuant speed used for GIF frames of more than 256 colours (1 best .. 30 fastest).
pub const GIF_SPEED: i32 = 10;
/// MP4 media ticks per frame (the timescale is `fps` times this).
pub const MP4_TICKS_PER_FRAME: u32 = 1000;
/// `ENCODER_OPTION_TRACE_LEVEL` of OpenH264's C API (`codec_app_def.h`).
const ENCODER_OPTION_TRACE_LEVEL: std::os::raw::c_int = 25;

/// Output container/codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VideoFormat {
    /// H.264 in a fragmented MP4.
    Mp4,
    /// Animated GIF.
    Gif,
}

impl VideoFormat {
    /// The usual file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            VideoFormat::Mp4 => "mp4",
            VideoFormat::Gif => "gif",
        }
    }

    /// The format named by a path's extension (case-insensitive), if it is one of ours.
    pub fn from_path(path: impl AsRef<Path>) -> Option<Self> {
        path.as_ref()
            .extension()
            .and_then(|e| e.to_str())
            .and_then(|e| e.parse().ok())
    }
}

impl fmt::Display for VideoFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.extension())
    }
}

impl FromStr for VideoFormat {
    type Err = VideoError;

    /// Parses "mp4" or "gif" (case-insensitive, surrounding spaces ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mp4" => Ok(VideoFormat::Mp4),
            "gif" => Ok(VideoFormat::Gif),
            _ => Err(VideoError::UnknownFormat(s.to_string())),
        }
    }
}

/// Errors of the video writers.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VideoError {
    /// A format name that is not "mp4" or "gif".
    #[error("unknown video format {0:?}: expected \"mp4\" or \"gif\"")]
    UnknownFormat(String),
    /// A frame size the format cannot hold.
    #[error("video size {width}x{height} is not allowed for {format}: {allowed}")]
    InvalidSize {
        /// Requested width, in pixels.
        width: u32,
        /// Requested height, in pixels.
        height: u32,
        /// The format asked for.
        format: VideoFormat,
        /// What sizes are allowed.
        allowed: &'static str,
    },
    /// A frame rate out of range.
    #[error("frame rate {fps} fps is not allowed for {format}: expected 1..={max}")]
    InvalidFps {
        /// Requested frame rate, in frames per second.
        fps: u32,
        /// The format asked for.
        format: VideoFormat,
        /// Highest allowed frame rate.
        max: u32,
    },
    /// A pushed frame whose size differs from the writer's.
    #[error("frame {index} is {got_width}x{got_height}, but the video is {width}x{height}")]
    FrameSize {
        /// Index of the offending frame (0-based).
        index: u64,
        /// Its width, in pixels.
        got_width: u32,
        /// Its height, in pixels.
        got_height: u32,
        /// The writer's width, in pixels.
        width: u32,
        /// The writer's height, in pixels.
        height: u32,
    },
    /// The output file could not be created.
    #[error("cannot create video file {}: {source}", path.display())]
    Create {
        /// The path asked for.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// Writing the output file failed.
    #[error("writing video file {}: {source}", path.display())]
    Io {
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The H.264 encoder failed.
    #[error("H.264 encoder failed on frame {index}: {message}")]
    Encoder {
        /// Index of the frame (0-based).
        index: u64,
        /// What the encoder said.
        message: String,
    },
    /// The MP4 muxer rejected a sample.
    #[error("MP4 muxer failed on frame {index}: {message}")]
    Mux {
        /// Index of the frame (0-based).
        index: u64,
        /// What the muxer said.
        message: String,
    },
    /// The GIF encoder failed.
    #[error("GIF encoder failed on frame {index}: {message}")]
    Gif {
        /// Index of the frame (0-based).
        index: u64,
        /// What the encoder said.
        message: String,
    },
    /// `finish` was called before any frame was pushed; the empty file has been removed.
    #[error("no frames were written to {}; the empty file was removed", path.display())]
    NoFrames {
        /// The path that was to be written.
        path: PathBuf,
    },
    /// A previous call failed; the writer can take no more frames.
    #[error("the video writer for {} already failed and takes no more frames", path.display())]
    Failed {
        /// The file being written.
        path: PathBuf,
    },
}

/// What a finished video holds.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoStats {
    /// The format written.
    pub format: VideoFormat,
    /// Number of frames written.
    pub frames: u64,
    /// Width as stored in the file, in pixels (MP4: padded to even).
    pub width: u32,
    /// Height as stored in the file, in pixels (MP4: padded to even).
    pub height: u32,
    /// Frame rate, in frames per second.
    pub fps: u32,
    /// Length of the video, `frames / fps`, in seconds (GIF: to within 10 ms).
    pub duration_s: f64,
    /// Size of the file, in bytes.
    pub bytes: u64,
}

/// The constant H.264 settings of the MP4 writer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mp4Settings {
    /// Target bitrate, in bits per second.
    pub bitrate_bps: u32,
    /// Frames between IDR frames (one fragment each).
    pub gop_frames: u32,
    /// Quantiser range (0 best .. 51 worst).
    pub qp_min: u8,
    /// Quantiser range (0 best .. 51 worst).
    pub qp_max: u8,
}

impl Mp4Settings {
    /// Settings for an (even) `width` x `height` video at `fps`: about 0.22 bit per pixel per
    /// frame (`w h fps / 4.5`, clamped to 0.2 .. 40 Mbit/s; 2.05 Mbit/s at 640 x 480 x 30),
    /// an IDR frame every `fps` frames (at least 2), QP 12 ..= 36 (no blocky lines).
    pub fn for_video(width: u32, height: u32, fps: u32) -> Self {
        let px_rate = u64::from(width) * u64::from(height) * u64::from(fps);
        let bps = (px_rate * 2 / 9).clamp(200_000, 40_000_000) as u32;
        Mp4Settings {
            bitrate_bps: bps,
            gop_frames: fps.max(2),
            qp_min: 12,
            qp_max: 36,
        }
    }
}

/// Writes RGBA frames as an MP4 (H.264) or GIF video at a constant frame rate.
///
/// See the [module docs](self) for formats, settings and what an interrupted run leaves.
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
        match format {
            VideoFormat::Mp4 => {
                let (pw, ph) = (width + width % 2, height + height % 2);
                let (long, short) = (pw.max(ph), pw.min(ph));
                if short < MIN_MP4_SIDE || long > MAX_MP4_LONG_SIDE || short > MAX_MP4_SHORT_SIDE {
                    return Err(size_err(
                        "16..=3840 by 16..=2160 (either way round, after padding odd sides)",
                    ));
                }
            }
            VideoFormat::Gif => {
                if width == 0 || height == 0 || width > 65535 || height > 65535 {
                    return Err(size_err("1..=65535 by 1..=65535"));
                }
            }
        }
        let file = File::create(&path).map_err(|source| VideoError::Create {
            path: path.clone(),
            source,
        })?;
        let sink = match format {
            VideoFormat::Mp4 => match Mp4Sink::new(file, width, height, fps) {
                Ok(s) => Sink::Mp4(Box::new(s)),
                Err(message) => {
                    let _ = std::fs::remove_file(&path);
                    return Err(VideoError::Encoder { index: 0, message });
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

// ---------------------------------------------------------------------------------------------
// MP4
// ---------------------------------------------------------------------------------------------

/// An I420 (YUV 4:2:0 planar) picture of even size.
struct I420 {
    width: usize,
    height: usize,
    y: Vec<u8>,
    u: Vec<u8>,
    v: Vec<u8>,
}

impl I420 {
    fn new(width: usize, height: usize) -> Self {
        I420 {
            width,
            height,
            y: vec![0; width * height],
            u: vec![0; width * height / 4],
            v: vec![0; width * height / 4],
        }
    }

    /// Fills the picture from `src` (at most one column and one row smaller: those are padded
    /// by repeating the last column/row), BT.601 limited range, integer maths.
    fn fill_from(&mut self, src: &RgbaImage) {
        let (sw, sh) = (src.width() as usize, src.height() as usize);
        let raw = src.as_raw();
        let px = |x: usize, y: usize| {
            let i = (y.min(sh - 1) * sw + x.min(sw - 1)) * 4;
            (
                i32::from(raw[i]),
                i32::from(raw[i + 1]),
                i32::from(raw[i + 2]),
            )
        };
        let (w, h) = (self.width, self.height);
        for y in 0..h {
            let row = &mut self.y[y * w..(y + 1) * w];
            for (x, out) in row.iter_mut().enumerate() {
                let (r, g, b) = px(x, y);
                *out = (((66 * r + 129 * g + 25 * b + 128) >> 8) + 16) as u8;
            }
        }
        let cw = w / 2;
        for cy in 0..h / 2 {
            for cx in 0..cw {
                let (x, y) = (2 * cx, 2 * cy);
                let p = [px(x, y), px(x + 1, y), px(x, y + 1), px(x + 1, y + 1)];
                let r = (p.iter().map(|q| q.0).sum::<i32>() + 2) >> 2;
                let g = (p.iter().map(|q| q.1).sum::<i32>() + 2) >> 2;
                let b = (p.iter().map(|q| q.2).sum::<i32>() + 2) >> 2;
                let i = cy * cw + cx;
                self.u[i] = (((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128) as u8;
                self.v[i] = (((112 * r - 94 * g - 18 * b + 128) >> 8) + 128) as u8;
            }
        }
    }
}

impl YUVSource for I420 {
    fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn strides(&self) -> (usize, usize, usize) {
        (self.width, self.width / 2, self.width / 2)
    }

    fn y(&self) -> &[u8] {
        &self.y
    }

    fn u(&self) -> &[u8] {
        &self.u
    }

    fn v(&self) -> &[u8] {
        &self.v
    }
}

struct Mp4Sink {
    encoder: Encoder,
    picture: I420,
    file: BufWriter<File>,
    muxer: Option<FragmentedMuxer>,
    /// The init segment (ftyp + moov) as written at offset 0.
    init: Vec<u8>,
    /// Samples queued in the muxer's current fragment.
    in_fragment: u32,
    bytes: u64,
    sample: Vec<u8>,
}

impl Mp4Sink {
    fn new(file: File, width: u32, height: u32, fps: u32) -> Result<Self, String> {
        let (pw, ph) = (width + width % 2, height + height % 2);
        let s = Mp4Settings::for_video(pw, ph, fps);
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(s.bitrate_bps))
            .max_frame_rate(FrameRate::from_hz(fps as f32))
            .rate_control_mode(RateControlMode::Bitrate)
            .skip_frames(false)
            .num_threads(1)
            .usage_type(UsageType::CameraVideoRealTime)
            .sps_pps_strategy(SpsPpsStrategy::ConstantId)
            .complexity(Complexity::Medium)
            .intra_frame_period(IntraFramePeriod::from_num_frames(s.gop_frames))
            .scene_change_detect(false)
            .background_detection(false)
            .adaptive_quantization(false)
            .long_term_reference(false)
            .qp(QpRange::new(s.qp_min, s.qp_max))
            .vui(VuiConfig::bt601());
        let mut encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| e.to_string())?;
        // OpenH264 logs warnings to stderr while it initialises, before the wrapper applies
        // the configured (quiet) trace level; one is that bitrate control works less well
        // without frame skipping, which we keep off on purpose. Silence it up front.
        let mut level: u32 = 0; // WELS_LOG_QUIET
                                // SAFETY: the raw encoder exists (created above) and the trace level is the one
                                // option OpenH264 accepts before initialisation; `level` outlives the call, which
                                // only reads it. No parameter the wrapper relies on is touched.
        let rc = unsafe {
            encoder
                .raw_api()
                .set_option(ENCODER_OPTION_TRACE_LEVEL, (&raw mut level).cast())
        };
        if rc != 0 {
            return Err(format!("setting the trace level failed ({rc})"));
        }
        Ok(Mp4Sink {
            encoder,
            picture: I420::new(pw as usize, ph as usize),
            file: BufWriter::with_capacity(1 << 16, file),
            muxer: None,
            init: Vec::new(),
            in_fragment: 0,
            bytes: 0,
            sample: Vec::new(),
        })
    }

    fn io_err(path: &Path) -> impl FnOnce(io::Error) -> VideoError + '_ {
        move |source| VideoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    fn write(&mut self, data: &[u8], path: &Path) -> Result<(), VideoError> {
        self.file.write_all(data).map_err(Self::io_err(path))?;
        self.bytes += data.len() as u64;
        Ok(())
    }

    fn push(
        &mut self,
        frame: &RgbaImage,
        index: u64,
        fps: u32,
        path: &Path,
    ) -> Result<(), VideoError> {
        self.picture.fill_from(frame);
        let ts = Timestamp::from_millis(index.saturating_mul(1000) / u64::from(fps));
        let enc_err = |message: String| VideoError::Encoder { index, message };
        let bs = self
            .encoder
            .encode_at(&self.picture, ts)
            .map_err(|e| enc_err(e.to_string()))?;
        let frame_type = bs.frame_type();
        if !matches!(frame_type, FrameType::IDR | FrameType::I | FrameType::P) {
            return Err(enc_err(format!("unexpected frame type {frame_type:?}")));
        }
        let is_sync = frame_type == FrameType::IDR;

        // Annex B NAL units -> one length-prefixed sample; parameter sets go to the header.
        self.sample.clear();
        let (mut sps, mut pps) = (None, None);
        for l in 0..bs.num_layers() {
            let Some(layer) = bs.layer(l) else { continue };
            for n in 0..layer.nal_count() {
                let Some(unit) = layer.nal_unit(n) else {
                    continue;
                };
                for nal in split_annex_b(unit) {
                    match nal[0] & 0x1f {
                        7 => sps = Some(nal.to_vec()),
                        8 => pps = Some(nal.to_vec()),
                        9 => {} // access unit delimiter: not used in MP4 samples
                        _ => {
                            self.sample
                                .extend_from_slice(&(nal.len() as u32).to_be_bytes());
                            self.sample.extend_from_slice(nal);
                        }
                    }
                }
            }
        }
        if self.sample.is_empty() {
            return Err(enc_err("the encoder produced no picture data".into()));
        }

        if self.muxer.is_none() {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(enc_err("first frame lacks SPS/PPS".into()));
            };
            if !is_sync {
                return Err(enc_err("first frame is not an IDR frame".into()));
            }
            let mut config = FragmentConfig::new(
                self.picture.width as u32,
                self.picture.height as u32,
                fps * MP4_TICKS_PER_FRAME,
            );
            config.sps = sps;
            config.pps = pps;
            let mut muxer = FragmentedMuxer::new(config).map_err(|e| VideoError::Mux {
                index,
                message: e.to_string(),
            })?;
            let init = muxer.init_segment();
            self.write(&init, path)?;
            self.init = init;
            self.muxer = Some(muxer);
        }

        // A new GOP closes the previous fragment.
        if is_sync && self.in_fragment > 0 {
            self.flush_fragment(path)?;
        }
        let t = index * u64::from(MP4_TICKS_PER_FRAME);
        let Some(muxer) = self.muxer.as_mut() else {
            return Err(enc_err("muxer missing".into()));
        };
        muxer
            .write_video(t, t, &self.sample, is_sync)
            .map_err(|e| VideoError::Mux {
                index,
                message: e.to_string(),
            })?;
        self.in_fragment += 1;
        Ok(())
    }

    /// Writes the queued samples as one `moof` + `mdat` and hands them to the OS.
    fn flush_fragment(&mut self, path: &Path) -> Result<(), VideoError> {
        let Some(mut segment) = self.muxer.as_mut().and_then(|m| m.flush_segment()) else {
            return Ok(());
        };
        if self.in_fragment == 1 {
            // muxide guesses 1/30 s for a lone sample; set its real duration.
            set_lone_sample_duration(&mut segment, MP4_TICKS_PER_FRAME);
        }
        self.in_fragment = 0;
        self.write(&segment, path)?;
        self.file.flush().map_err(Self::io_err(path))
    }

    /// Returns (width, height, bytes) as stored.
    fn finish(mut self, frames: u64, path: &Path) -> Result<(u32, u32, u64), VideoError> {
        self.flush_fragment(path)?;
        let total = frames.saturating_mul(u64::from(MP4_TICKS_PER_FRAME));
        if let Ok(total) = u32::try_from(total) {
            let patches = duration_offsets(&self.init);
            let f = self.file.get_mut();
            for pos in patches {
                f.seek(SeekFrom::Start(pos as u64))
                    .and_then(|_| f.write_all(&total.to_be_bytes()))
                    .map_err(Self::io_err(path))?;
            }
            f.seek(SeekFrom::End(0)).map_err(Self::io_err(path))?;
        }
        self.file.flush().map_err(Self::io_err(path))?;
        Ok((
            self.picture.width as u32,
            self.picture.height as u32,
            self.bytes,
        ))
    }
}

/// Splits an Annex B byte stream into NAL units (without start codes; empty ones dropped).
fn split_annex_b(data: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new(); // (start code begin, payload begin)
    let mut i = 0;
    while i + 3 <= data.len() {
        if data[i] == 0 && data[i + 1] == 0 && data[i + 2] == 1 {
            let begin = if i > 0 && data[i - 1] == 0 { i - 1 } else { i };
            starts.push((begin, i + 3));
            i += 3;
        } else {
            i += 1;
        }
    }
    if starts.is_empty() {
        return if data.is_empty() { vec![] } else { vec![data] };
    }
    let mut out = Vec::with_capacity(starts.len());
    for (k, &(_, payload)) in starts.iter().enumerate() {
        let end = starts.get(k + 1).map_or(data.len(), |s| s.0);
        if payload < end {
            out.push(&data[payload..end]);
        }
    }
    out
}

/// Child boxes of `data[range]`: (offset of the box, type, offset of the payload, end).
fn boxes(data: &[u8], start: usize, end: usize) -> Vec<(usize, [u8; 4], usize, usize)> {
    let mut out = Vec::new();
    let mut pos = start;
    while pos + 8 <= end {
        let size =
            u32::from_be_bytes([data[pos], data[pos + 1], data[pos + 2], data[pos + 3]]) as usize;
        if size < 8 || pos + size > end {
            break;
        }
        let typ = [data[pos + 4], data[pos + 5], data[pos + 6], data[pos + 7]];
        out.push((pos, typ, pos + 8, pos + size));
        pos += size;
    }
    out
}

/// Payload offset of the first box along `path` (each a child of the previous).
fn find_box(data: &[u8], path: &[&[u8; 4]]) -> Option<(usize, usize)> {
    let (mut start, mut end) = (0, data.len());
    for typ in path {
        let (_, _, p, e) = boxes(data, start, end).into_iter().find(|b| &b.1 == *typ)?;
        start = p;
        end = e;
    }
    Some((start, end))
}

/// File offsets of the 32-bit duration fields of `mvhd`, `tkhd` and `mdhd` (version 0
/// boxes only) in the init segment.
fn duration_offsets(init: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    // (path, offset of duration within the payload: version/flags, times, [timescale|id])
    let fields: [(&[&[u8; 4]], usize); 3] = [
        (&[b"moov", b"mvhd"], 16),
        (&[b"moov", b"trak", b"tkhd"], 20),
        (&[b"moov", b"trak", b"mdia", b"mdhd"], 16),
    ];
    for (path, off) in fields {
        if let Some((p, e)) = find_box(init, path) {
            if p < e && init[p] == 0 && p + off + 4 <= e {
                out.push(p + off);
            }
        }
    }
    out
}

/// Sets the duration of the first sample of the first `trun` in a media segment.
fn set_lone_sample_duration(segment: &mut [u8], ticks: u32) {
    let Some((p, e)) = find_box(segment, &[b"moof", b"traf", b"trun"]) else {
        return;
    };
    if p + 8 > e {
        return;
    }
    let flags = u32::from_be_bytes([0, segment[p + 1], segment[p + 2], segment[p + 3]]);
    if flags & 0x100 == 0 {
        return; // durations come from defaults, not per sample
    }
    let mut at = p + 8; // version/flags, sample count
    if flags & 0x1 != 0 {
        at += 4; // data offset
    }
    if flags & 0x4 != 0 {
        at += 4; // first sample flags
    }
    if at + 4 <= e {
        segment[at..at + 4].copy_from_slice(&ticks.to_be_bytes());
    }
}

// ---------------------------------------------------------------------------------------------
// GIF
// ---------------------------------------------------------------------------------------------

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

struct GifSink {
    shared: LatchWriter,
    encoder: Option<GifEncoder<LatchWriter>>,
}

impl GifSink {
    fn new(file: File) -> Self {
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

    fn push(
        &mut self,
        frame: &RgbaImage,
        index: u64,
        fps: u32,
        path: &Path,
    ) -> Result<(), VideoError> {
        let gif_err = |message: String| VideoError::Gif { index, message };
        let Some(encoder) = self.encoder.as_mut() else {
            return Err(gif_err("encoder closed".into()));
        };
        if index == 0 {
            encoder
                .set_repeat(Repeat::Infinite)
                .map_err(|e| gif_err(e.to_string()))?;
        }
        let mut img = frame.clone();
        for p in img.pixels_mut() {
            p[3] = 255;
        }
        let cs = gif_delay_cs(index, fps);
        let delay = Delay::from_numer_denom_ms(cs * 10, 1);
        encoder
            .encode_frame(Frame::from_parts(img, 0, 0, delay))
            .map_err(|e| gif_err(e.to_string()))?;
        self.take_error(path)
    }

    /// Writes the trailer, flushes; returns the bytes written.
    fn finish(mut self, path: &Path) -> Result<u64, VideoError> {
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
    fn format_parses() {
        assert_eq!("mp4".parse::<VideoFormat>().unwrap(), VideoFormat::Mp4);
        assert_eq!(" GIF ".parse::<VideoFormat>().unwrap(), VideoFormat::Gif);
        assert!(matches!(
            "avi".parse::<VideoFormat>(),
            Err(VideoError::UnknownFormat(_))
        ));
        assert_eq!(VideoFormat::from_path("a/b.MP4"), Some(VideoFormat::Mp4));
        assert_eq!(VideoFormat::from_path("a/b"), None);
        assert_eq!(VideoFormat::Gif.to_string(), "gif");
    }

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

    #[test]
    fn annex_b_split() {
        let s = [
            0, 0, 0, 1, 0x67, 1, 2, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 4, 5,
        ];
        let n = split_annex_b(&s);
        assert_eq!(
            n,
            vec![&[0x67, 1, 2][..], &[0x68, 3][..], &[0x65, 4, 5][..]]
        );
        assert!(split_annex_b(&[]).is_empty());
        assert_eq!(split_annex_b(&[0x65, 1]), vec![&[0x65, 1][..]]);
    }

    #[test]
    fn i420_of_known_colours() {
        let mut img = RgbaImage::new(3, 3);
        for p in img.pixels_mut() {
            *p = image::Rgba([255, 255, 255, 255]);
        }
        img.put_pixel(0, 0, image::Rgba([0, 0, 0, 255]));
        let mut pic = I420::new(4, 4);
        pic.fill_from(&img);
        assert_eq!(pic.y[0], 16);
        assert_eq!(pic.y[1], 235);
        // Padding repeats the last column/row (white).
        assert_eq!(pic.y[3], 235);
        assert_eq!(pic.y[15], 235);
        assert!(pic.u.iter().chain(&pic.v).all(|&c| c == 128));
        let red = RgbaImage::from_pixel(2, 2, image::Rgba([255, 0, 0, 255]));
        let mut pic = I420::new(2, 2);
        pic.fill_from(&red);
        assert_eq!((pic.y[0], pic.u[0], pic.v[0]), (82, 90, 240));
    }

    #[test]
    fn writer_can_move_to_another_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<VideoWriter>();
    }

    #[test]
    fn settings_for_vga() {
        let s = Mp4Settings::for_video(640, 480, 30);
        assert_eq!(s.bitrate_bps, 2_048_000);
        assert_eq!(s.gop_frames, 30);
        assert_eq!(Mp4Settings::for_video(2, 2, 1).bitrate_bps, 200_000);
    }
}
