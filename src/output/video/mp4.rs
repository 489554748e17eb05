//! The MP4 sink: RGBA frame -> I420 -> H.264 sample -> fragmented MP4, one fragment per GOP,
//! and the durations patched into the header when the video ends.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

use image::RgbaImage;
use muxide::fragmented::{FragmentConfig, FragmentedMuxer};
use openh264::encoder::{Encoder, FrameType};
use openh264::Timestamp;

use super::h264::{new_encoder, split_annex_b};
use super::mp4box::{duration_offsets, set_lone_sample_duration};
use super::yuv::I420;
use super::{EncoderInitError, VideoError, MP4_TICKS_PER_FRAME};

/// Encodes frames and writes the fragmented MP4.
pub(super) struct Mp4Sink {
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
    /// A sink for a `width` x `height` video at `fps` (odd sides are padded to even).
    pub(super) fn new(
        file: File,
        width: u32,
        height: u32,
        fps: u32,
    ) -> Result<Self, EncoderInitError> {
        let (pw, ph) = (width + width % 2, height + height % 2);
        let encoder = new_encoder(pw, ph, fps)?;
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

    /// Encodes frame `index` and queues it in the current fragment.
    pub(super) fn push(
        &mut self,
        frame: &RgbaImage,
        index: u64,
        fps: u32,
        path: &Path,
    ) -> Result<(), VideoError> {
        self.picture.fill_from(frame);
        let ts = Timestamp::from_millis(index.saturating_mul(1000) / u64::from(fps));
        let enc_err = |message: String| VideoError::Bitstream { index, message };
        let bs = self
            .encoder
            .encode_at(&self.picture, ts)
            .map_err(|source| VideoError::Encoder { index, source })?;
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
            let mut muxer =
                FragmentedMuxer::new(config).map_err(|source| VideoError::Mux { index, source })?;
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
            .map_err(|source| VideoError::Mux { index, source })?;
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
    pub(super) fn finish(
        mut self,
        frames: u64,
        path: &Path,
    ) -> Result<(u32, u32, u64), VideoError> {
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
