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

mod error;
mod gif;
mod h264;
mod mp4;
mod mp4box;
mod writer;
mod yuv;

use std::fmt;
use std::path::Path;
use std::str::FromStr;

pub use error::{EncoderInitError, VideoError};
pub use h264::Mp4Settings;
pub use writer::VideoWriter;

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
/// Largest GIF frame side, in pixels (the format stores sides as 16-bit numbers).
pub const MAX_GIF_SIDE: u32 = 65535;
/// NeuQuant speed used for GIF frames of more than 256 colours (1 best .. 30 fastest).
pub const GIF_SPEED: i32 = 10;
/// MP4 media ticks per frame (the timescale is `fps` times this).
pub const MP4_TICKS_PER_FRAME: u32 = 1000;

/// Output container/codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VideoFormat {
    /// H.264 in a fragmented MP4.
    Mp4,
    /// Animated GIF.
    Gif,
}

impl VideoFormat {
    /// Whether this format can encode frames of `width` x `height` pixels: MP4 pads odd sides
    /// to even, then needs [`MIN_MP4_SIDE`]..=[`MAX_MP4_SHORT_SIDE`] on the short side and at
    /// most [`MAX_MP4_LONG_SIDE`] on the long one; GIF takes 1..=[`MAX_GIF_SIDE`] each way.
    /// The one rule for [`VideoWriter::create`] and for `check`.
    pub fn fits(self, width: u32, height: u32) -> bool {
        match self {
            Self::Mp4 => {
                let (pw, ph) = (
                    width.saturating_add(width % 2),
                    height.saturating_add(height % 2),
                );
                let (long, short) = (pw.max(ph), pw.min(ph));
                (MIN_MP4_SIDE..=MAX_MP4_SHORT_SIDE).contains(&short) && long <= MAX_MP4_LONG_SIDE
            }
            Self::Gif => {
                (1..=MAX_GIF_SIDE).contains(&width) && (1..=MAX_GIF_SIDE).contains(&height)
            }
        }
    }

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
    fn writer_can_move_to_another_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<VideoWriter>();
    }
}
