//! The H.264 encoder: its constant settings, and the split of its Annex B output into NAL
//! units.

use openh264::encoder::{
    BitRate, Complexity, Encoder, EncoderConfig, FrameRate, IntraFramePeriod, QpRange,
    RateControlMode, SpsPpsStrategy, UsageType, VuiConfig,
};
use openh264::OpenH264API;

use super::EncoderInitError;

/// `ENCODER_OPTION_TRACE_LEVEL` of OpenH264's C API (`codec_app_def.h`).
const ENCODER_OPTION_TRACE_LEVEL: std::os::raw::c_int = 25;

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

/// An OpenH264 encoder with the constant settings of [`Mp4Settings::for_video`] for an (even)
/// `width` x `height` video at `fps`, single-threaded, silent on stderr.
pub(super) fn new_encoder(width: u32, height: u32, fps: u32) -> Result<Encoder, EncoderInitError> {
    let s = Mp4Settings::for_video(width, height, fps);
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
        .map_err(EncoderInitError::OpenH264)?;
    // OpenH264 logs warnings to stderr while it initialises, before the wrapper applies the
    // configured (quiet) trace level; one is that bitrate control works less well without
    // frame skipping, which we keep off on purpose. Silence it up front.
    // WELS_LOG_QUIET
    let mut level: u32 = 0;
    // One of the crate's two unsafe sites (the lint is `deny`; the other is the sensor pass's
    // AVX2 dispatch in `render::sensor`).
    // SAFETY: the raw encoder exists (created above) and the trace level is the one option
    // OpenH264 accepts before initialisation; `level` outlives the call, which only reads it.
    // No parameter the wrapper relies on is touched.
    #[allow(unsafe_code)]
    let rc = unsafe {
        encoder
            .raw_api()
            .set_option(ENCODER_OPTION_TRACE_LEVEL, (&raw mut level).cast())
    };
    if rc != 0 {
        return Err(EncoderInitError::TraceLevel(rc));
    }
    Ok(encoder)
}

/// Splits an Annex B byte stream into NAL units (without start codes; empty ones dropped).
pub(super) fn split_annex_b(data: &[u8]) -> Vec<&[u8]> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
    fn settings_for_vga() {
        let s = Mp4Settings::for_video(640, 480, 30);
        assert_eq!(s.bitrate_bps, 2_048_000);
        assert_eq!(s.gop_frames, 30);
        assert_eq!(Mp4Settings::for_video(2, 2, 1).bitrate_bps, 200_000);
    }
}
