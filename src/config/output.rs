//! `[output]`: optional outputs of a run beyond the log, summary, plots and video.

use serde::{Deserialize, Serialize};

/// `[output]`: optional run outputs.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Write `run.mcap` (camera views, vectors, poses, errors on one timeline, for Foxglove
    /// and Rerun; see `crate::output::mcap`). `pixytrack run --mcap` sets it too.
    pub mcap: bool,
    /// How `run.mcap` stores the camera views: `jpeg` (`foxglove.CompressedImage`, quality
    /// [`JPEG_QUALITY`], the default), `png` (`foxglove.CompressedImage`, lossless) or `raw`
    /// (`foxglove.RawImage`, `rgb8`: the file of earlier versions, byte for byte).
    pub images: ImageFormat,
}

/// The JPEG quality of `run.mcap`'s camera views with `images = "jpeg"` (1..100).
pub const JPEG_QUALITY: u8 = 90;

/// `[output] images`: how `run.mcap` stores the camera views.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageFormat {
    /// `foxglove.CompressedImage`, JPEG at [`JPEG_QUALITY`].
    #[default]
    Jpeg,
    /// `foxglove.CompressedImage`, PNG (lossless).
    Png,
    /// `foxglove.RawImage`, `rgb8`.
    Raw,
}

impl ImageFormat {
    /// The key's value as written in a scenario.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Jpeg => "jpeg",
            Self::Png => "png",
            Self::Raw => "raw",
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Scenario;

    #[test]
    fn mcap_is_off_by_default_and_set_by_the_file_or_set() {
        assert!(!Scenario::default().output.mcap);
        let s = Scenario::parse("[output]\nmcap = true\n", "t.toml", &[]).unwrap();
        assert!(s.output.mcap);
        let s = Scenario::parse("", "t.toml", &["output.mcap=true".to_string()]).unwrap();
        assert!(s.output.mcap);
    }

    #[test]
    fn bad_output_keys_name_the_file_and_key() {
        let e = Scenario::parse("[output]\nmcap = 1\n", "t.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml") && e.contains("mcap"), "{e}");
        let e = Scenario::parse("[output]\nmcap_images = true\n", "t.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml") && e.contains("mcap_images"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn images_default_to_jpeg_and_bad_values_name_the_key() {
        assert_eq!(Scenario::default().output.images, super::ImageFormat::Jpeg);
        for (v, want) in [
            ("png", super::ImageFormat::Png),
            ("raw", super::ImageFormat::Raw),
            ("jpeg", super::ImageFormat::Jpeg),
        ] {
            let s = Scenario::parse(&format!("[output]\nimages = \"{v}\"\n"), "t.toml", &[]);
            assert_eq!(s.unwrap().output.images, want);
            assert_eq!(want.as_str(), v);
        }
        for bad in ["\"webp\"", "\"JPEG\"", "1", "true"] {
            let e = Scenario::parse(&format!("[output]\nimages = {bad}\n"), "t.toml", &[])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("t.toml") && e.contains("output.images"),
                "{bad}: {e}"
            );
        }
        let e = Scenario::parse("", "t.toml", &["output.images=gif".to_string()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("output.images") && e.contains("jpeg"), "{e}");
    }
}
