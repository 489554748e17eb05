//! Reading the user's input files within limits: a file of the wrong kind (`/dev/zero`, a
//! decompression bomb, a 5000 x 1 image) is refused with one line instead of filling memory
//! or being resampled silently.

use std::io::Read as _;
use std::path::{Path, PathBuf};

use crate::pixy2::FRAME_SIZE;
use crate::vision::WorkingImage;

/// Largest scenario file read, bytes (the shipped ones are under 4 kB).
pub const MAX_SCENARIO_BYTES: u64 = 4 << 20;

/// Largest image file read by the extractor, bytes (a Pixy2 frame as PNG is under 200 kB;
/// this leaves room for large photos taken with `--resize`).
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// Largest decoded image, bytes of RGBA (8192 x 8192 px).
pub const MAX_IMAGE_DECODED_BYTES: u64 = 8192 * 8192 * 4;

/// Failures reading an input file. Every message is one line naming the file.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than the limit for its kind.
    #[error("{path}: larger than {limit} bytes, the limit for {what}")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// What the file was read as ("a scenario file").
        what: &'static str,
        /// The limit, bytes.
        limit: u64,
    },
    /// The file is not UTF-8 text.
    #[error("{path}: not UTF-8 text ({what} is a TOML text file)")]
    NotText {
        /// The file.
        path: PathBuf,
        /// What the file was read as.
        what: &'static str,
    },
    /// The image could not be decoded.
    #[error("{path}: not an image that can be read ({msg})")]
    Decode {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        msg: String,
    },
    /// The image is not a Pixy2 frame and resampling was not asked for.
    #[error(
        "{path}: the image is {width} x {height} px; the extractor takes Pixy2 frames of \
         {} x {} px (pass --resize to resample other sizes)",
        FRAME_SIZE[0],
        FRAME_SIZE[1]
    )]
    FrameSize {
        /// The file.
        path: PathBuf,
        /// Width found, px.
        width: u32,
        /// Height found, px.
        height: u32,
    },
}

/// Reads at most `limit` bytes of `path`; a longer file (or an endless one such as
/// `/dev/zero`) is refused after reading `limit + 1` bytes. `what` names the file's kind in
/// the message.
pub fn read_capped(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let too_large = || InputError::TooLarge {
        path: path.to_path_buf(),
        what,
        limit,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(io(std::io::Error::other("is a folder, not a file")));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(too_large());
    }
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
}

/// [`read_capped`] as UTF-8 text.
pub fn read_to_string_capped(
    path: &Path,
    limit: u64,
    what: &'static str,
) -> Result<String, InputError> {
    String::from_utf8(read_capped(path, limit, what)?).map_err(|_| InputError::NotText {
        path: path.to_path_buf(),
        what,
    })
}

/// Checks, without reading it, that a scenario file is not larger than
/// [`MAX_SCENARIO_BYTES`] and is not a device (`/dev/zero`); pipes pass (reading them would
/// consume them).
pub fn check_scenario_file(path: &Path) -> Result<(), InputError> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        // A missing file is reported by the loader, with the scenario's own message.
        Err(_) => return Ok(()),
    };
    let too_large = || InputError::TooLarge {
        path: path.to_path_buf(),
        what: "a scenario file",
        limit: MAX_SCENARIO_BYTES,
    };
    if meta.is_file() && meta.len() > MAX_SCENARIO_BYTES {
        return Err(too_large());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        let t = meta.file_type();
        if t.is_char_device() || t.is_block_device() {
            return Err(InputError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::other("is a device, not a scenario file"),
            });
        }
    }
    Ok(())
}

/// An image read for the extractor.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The working image the extractor takes.
    pub image: WorkingImage,
    /// The image's size, px (width, height).
    pub size: [u32; 2],
    /// Whether it was resampled from a size other than [`FRAME_SIZE`].
    pub resized: bool,
}

/// Decodes an image file's bytes (PNG, JPEG or GIF) into the extractor's working image. An
/// image that is not [`FRAME_SIZE`] in size is refused unless `resize` is set, in which case
/// it is resampled (and [`Frame::resized`] says so). The decoded size is capped at
/// [`MAX_IMAGE_DECODED_BYTES`].
pub fn decode_frame(path: &Path, bytes: &[u8], resize: bool) -> Result<Frame, InputError> {
    let decode_err = |e: image::ImageError| InputError::Decode {
        path: path.to_path_buf(),
        msg: e.to_string().replace('\n', " "),
    };
    let reader = || {
        image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| InputError::Io {
                path: path.to_path_buf(),
                source: e,
            })
    };
    let r = reader()?;
    let format = r.format();
    let (width, height) = r.into_dimensions().map_err(decode_err)?;
    let size = [width, height];
    let decoded_bytes = u64::from(width) * u64::from(height) * 4;
    if decoded_bytes > MAX_IMAGE_DECODED_BYTES {
        return Err(InputError::Decode {
            path: path.to_path_buf(),
            msg: format!(
                "{width} x {height} px would take {decoded_bytes} bytes decoded, over the limit \
                 of {MAX_IMAGE_DECODED_BYTES} bytes (8192 x 8192 px of RGBA)"
            ),
        });
    }
    if format == Some(image::ImageFormat::Gif) && gif_frames(bytes) > 1 {
        return Err(InputError::Decode {
            path: path.to_path_buf(),
            msg: "an animated GIF: extract takes one frame per file (split the animation \
                  into one image per frame)"
                .to_string(),
        });
    }
    let resized = size != FRAME_SIZE;
    if resized && !resize {
        return Err(InputError::FrameSize {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    let mut r = reader()?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_IMAGE_DECODED_BYTES);
    r.limits(limits);
    let decoded = r.decode().map_err(decode_err)?;
    let image = WorkingImage::from_decoded(decoded).map_err(|e| InputError::Decode {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    Ok(Frame {
        image,
        size,
        resized,
    })
}

/// Frames of a GIF, counted up to 2 (0 when it does not decode: the decoder reports that).
fn gif_frames(bytes: &[u8]) -> usize {
    use image::AnimationDecoder as _;
    match image::codecs::gif::GifDecoder::new(std::io::Cursor::new(bytes)) {
        Ok(d) => d.into_frames().take(2).count(),
        Err(_) => 0,
    }
}

/// Reads an image file within [`MAX_IMAGE_BYTES`] and decodes it with [`decode_frame`]. Only
/// a regular file is read: a pipe with no writer would block for ever, a device never ends.
pub fn read_frame(path: &Path, resize: bool) -> Result<Frame, InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::other(
            "not a regular file (a folder, pipe, socket or device); extract reads image files",
        )));
    }
    let bytes = read_capped(path, MAX_IMAGE_BYTES, "an image file")?;
    decode_frame(path, &bytes, resize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endless_and_oversized_files_are_refused_fast() {
        let t0 = std::time::Instant::now();
        #[cfg(unix)]
        {
            let e =
                read_capped(Path::new("/dev/zero"), MAX_IMAGE_BYTES, "an image file").unwrap_err();
            assert!(matches!(e, InputError::TooLarge { .. }), "{e}");
            assert!(e.to_string().contains("/dev/zero"), "{e}");
            let e = check_scenario_file(Path::new("/dev/zero")).unwrap_err();
            assert!(e.to_string().contains("device"), "{e}");
        }
        assert!(t0.elapsed().as_secs_f64() < 5.0);
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.toml");
        std::fs::write(&big, vec![b'#'; (MAX_SCENARIO_BYTES + 1) as usize]).unwrap();
        let e = check_scenario_file(&big).unwrap_err();
        assert!(e.to_string().contains("limit for a scenario file"), "{e}");
        let e = read_to_string_capped(&big, MAX_SCENARIO_BYTES, "a scenario file").unwrap_err();
        assert!(matches!(e, InputError::TooLarge { .. }));
        std::fs::write(&big, "duration = 1.0\n").unwrap();
        assert_eq!(
            read_to_string_capped(&big, MAX_SCENARIO_BYTES, "a scenario file").unwrap(),
            "duration = 1.0\n"
        );
        let e = read_capped(dir.path(), 10, "an image file").unwrap_err();
        assert!(e.to_string().contains("folder"), "{e}");
    }

    fn png(w: u32, h: u32) -> Vec<u8> {
        let img = image::RgbaImage::from_pixel(w, h, image::Rgba([10, 200, 30, 255]));
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png).unwrap();
        out.into_inner()
    }

    #[test]
    fn only_pixy2_frames_unless_resized() {
        let p = Path::new("frame.png");
        let f = decode_frame(p, &png(316, 208), false).unwrap();
        assert!(!f.resized);
        assert_eq!(f.image.get(10, 10), 200);
        for (w, h) in [(640, 480), (5000, 1), (79, 52)] {
            let e = decode_frame(p, &png(w, h), false).unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.contains(&format!("{w} x {h} px"))
                    && msg.contains("316 x 208")
                    && msg.contains("--resize"),
                "{msg}"
            );
            let f = decode_frame(p, &png(w, h), true).unwrap();
            assert!(f.resized);
            assert_eq!(f.size, [w, h]);
        }
        let e = decode_frame(p, b"not an image", true).unwrap_err();
        assert!(matches!(e, InputError::Decode { .. }), "{e}");
    }

    /// CRC-32 of PNG chunks (ISO 3309), for patching a header.
    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    #[test]
    fn a_huge_image_is_refused_naming_the_limit() {
        // A small PNG whose header claims 20000 x 20000 px: the limit is found from the header.
        let mut b = png(316, 208);
        b[16..20].copy_from_slice(&20000u32.to_be_bytes());
        b[20..24].copy_from_slice(&20000u32.to_be_bytes());
        let crc = crc32(&b[12..29]);
        b[29..33].copy_from_slice(&crc.to_be_bytes());
        let msg = decode_frame(Path::new("huge.png"), &b, true)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("20000 x 20000 px")
                && msg.contains(&format!("limit of {MAX_IMAGE_DECODED_BYTES} bytes"))
                && msg.contains("8192 x 8192"),
            "{msg}"
        );
    }

    #[test]
    fn an_animated_gif_is_refused_and_a_still_one_read() {
        let gif = |n: usize| {
            let mut out = Vec::new();
            {
                let mut enc = image::codecs::gif::GifEncoder::new(&mut out);
                for i in 0..n {
                    let img = image::RgbaImage::from_pixel(
                        316,
                        208,
                        image::Rgba([10, 20 * i as u8, 30, 255]),
                    );
                    enc.encode_frame(image::Frame::new(img)).unwrap();
                }
            }
            out
        };
        let p = Path::new("anim.gif");
        let msg = decode_frame(p, &gif(3), false).unwrap_err().to_string();
        assert!(
            msg.contains("anim.gif") && msg.contains("an animated GIF"),
            "{msg}"
        );
        assert!(decode_frame(p, &gif(1), false).is_ok());
    }

    #[cfg(unix)]
    #[test]
    fn a_pipe_with_no_writer_is_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("frame.png");
        let ok = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success();
        assert!(ok, "mkfifo failed");
        let t0 = std::time::Instant::now();
        let msg = read_frame(&fifo, false).unwrap_err().to_string();
        assert!(msg.contains("not a regular file"), "{msg}");
        assert!(t0.elapsed().as_secs_f64() < 5.0);
    }
}
