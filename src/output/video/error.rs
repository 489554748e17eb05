//! The errors of the video writers.

use std::io;
use std::path::PathBuf;

use super::VideoFormat;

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
    /// The H.264 encoder could not be started; the empty file has been removed.
    #[error("cannot start the H.264 encoder for {}", path.display())]
    EncoderInit {
        /// The path that was to be written.
        path: PathBuf,
        /// Why the encoder could not be started.
        #[source]
        source: EncoderInitError,
    },
    /// The H.264 encoder failed.
    #[error("H.264 encoder failed on frame {index}")]
    Encoder {
        /// Index of the frame (0-based).
        index: u64,
        /// What the encoder said.
        #[source]
        source: openh264::Error,
    },
    /// The H.264 encoder returned a picture an MP4 sample cannot be made of.
    #[error("H.264 encoder failed on frame {index}: {message}")]
    Bitstream {
        /// Index of the frame (0-based).
        index: u64,
        /// What is wrong with the encoder's output.
        message: String,
    },
    /// The MP4 muxer rejected a sample.
    #[error("MP4 muxer failed on frame {index}")]
    Mux {
        /// Index of the frame (0-based).
        index: u64,
        /// What the muxer said.
        #[source]
        source: muxide::fragmented::FragmentedError,
    },
    /// The GIF encoder failed.
    #[error("GIF encoder failed on frame {index}")]
    Gif {
        /// Index of the frame (0-based).
        index: u64,
        /// What the encoder said.
        #[source]
        source: image::ImageError,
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

/// Why the H.264 encoder could not be started.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EncoderInitError {
    /// OpenH264 could not be loaded or refused the configuration.
    #[error("OpenH264 refused the encoder configuration")]
    OpenH264(#[source] openh264::Error),
    /// OpenH264 refused to be silenced (`ENCODER_OPTION_TRACE_LEVEL`).
    #[error("setting the OpenH264 trace level failed (return code {0})")]
    TraceLevel(std::os::raw::c_int),
}

#[cfg(test)]
mod tests {
    use std::error::Error as _;

    use super::*;

    #[test]
    fn encoder_and_muxer_errors_keep_their_cause() {
        let mux = muxide::fragmented::FragmentedError::InvalidDimensions {
            width: 0,
            height: 0,
        };
        let e = VideoError::Mux {
            index: 3,
            source: mux.clone(),
        };
        let cause = e
            .source()
            .and_then(|s| s.downcast_ref::<muxide::fragmented::FragmentedError>());
        assert_eq!(cause, Some(&mux));
        assert_eq!(e.to_string(), "MP4 muxer failed on frame 3");

        let e = VideoError::EncoderInit {
            path: PathBuf::from("v.mp4"),
            source: EncoderInitError::OpenH264(openh264::Error::msg("no memory")),
        };
        let init = e.source().expect("the init error");
        assert!(init.to_string().contains("OpenH264 refused"), "{init}");
        let h264 = init.source().expect("the OpenH264 error");
        assert!(h264.to_string().contains("no memory"), "{h264}");
        assert!(
            !e.to_string().contains("no memory"),
            "the cause is not repeated: {e}"
        );
    }
}
