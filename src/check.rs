//! What `pixytrack check` verifies beyond the schema: that every stage a run uses can build
//! what the scenario asks for, so that a scenario `check` accepts does not fail when it runs.
//!
//! [`Scenario::validate`] checks each key's range on its own; this module asks the stages:
//! the plant ([`plant::validate`]), the controller's program
//! ([`crate::control::program::check_command`]), the renderer (floor texture and camera views, for camera
//! sensing and for videos) and the video encoder (frame size, for the format the run writes).
//! Every refusal is a [`ConfigError::Invalid`]: one line naming the file, the key and what
//! is allowed.
//!
//! The dependencies point one way: `check` uses `config`, `control`, `plant`, `scene`, `render`, `run`
//! and `output`; none of them uses `check`.

use crate::config::{num, ConfigError, InvalidKey, Scenario, SensorModel, Validator};
use crate::output::video::{
    VideoFormat, MAX_GIF_SIDE, MAX_MP4_LONG_SIDE, MAX_MP4_SHORT_SIDE, MIN_MP4_SIDE,
};
use crate::plant;
use crate::render::{max_texture_side, MAX_TEXELS};
use crate::run::INSET_STRIP_PX;
use crate::scene::FLOOR_TEXEL_M;

/// The stage checks of a scenario loaded from `file` (as messages name it): the plant it
/// selects, and for camera sensing the rendered floor and views.
pub fn scenario(sc: &Scenario, file: &str) -> Result<(), ConfigError> {
    plant::validate(sc).map_err(|e| e.in_file(file))?;
    // The program of an `external` or `pixy2` controller exists and may be executed.
    crate::control::program::check_command(sc).map_err(|e| e.in_file(file))?;
    if sc.sensors.model == SensorModel::Camera {
        scene(sc).map_err(|e| e.in_file(file))?;
    }
    Ok(())
}

/// The checks of a run that writes a `format` video: the rendered floor and views (every
/// video shows them) and the video frame, the overview plus the strip of camera views.
pub fn video(sc: &Scenario, file: &str, format: VideoFormat) -> Result<(), ConfigError> {
    scene(sc).map_err(|e| e.in_file(file))?;
    video_frame(sc, format).map_err(|e| e.in_file(file))
}

/// What the renderer needs: a floor texture it can build and the three camera views stacked
/// in one texture.
pub fn scene(sc: &Scenario) -> Result<(), InvalidKey> {
    let mut v = Validator::default();
    let f = &sc.floor;
    if f.image.is_none() {
        // The track is drawn into a texture of FLOOR_TEXEL_M texels, as the scene does.
        let texels = |m: f64| (m / FLOOR_TEXEL_M - 1e-9).ceil().max(1.0);
        let (cols, rows) = (texels(f.size[0]), texels(f.size[1]));
        if cols * rows > MAX_TEXELS {
            let n = MAX_TEXELS.sqrt();
            let side = n * FLOOR_TEXEL_M;
            let area = MAX_TEXELS * FLOOR_TEXEL_M * FLOOR_TEXEL_M;
            v.fail(
                "floor.size",
                &format!(
                    "too large to draw: the floor texture has {} mm texels, at most {n} x {n} \
                     of them, so x * y must be at most {area:.1} m^2 (e.g. [{side:.2}, \
                     {side:.2}]); got [{}, {}] m",
                    FLOOR_TEXEL_M * 1000.0,
                    num(f.size[0]),
                    num(f.size[1])
                ),
            );
        }
    }
    let [w, h] = sc.sensors.resolution;
    let max = max_texture_side();
    if w > max || u64::from(h) * 3 > u64::from(max) {
        v.fail(
            "sensors.resolution",
            &format!(
                "the three camera views are rendered stacked in one texture of width x \
                 (3 x height) pixels, at most {max} x {max} on every graphics adapter: width \
                 at most {max}, height at most {} (got [{w}, {h}])",
                max / 3
            ),
        );
    }
    v.result()
}

/// The video frame of a run: the overview (`render.overview_resolution`) above a strip of
/// [`INSET_STRIP_PX`] pixels of camera views, within what `format` can encode.
pub fn video_frame(sc: &Scenario, format: VideoFormat) -> Result<(), InvalidKey> {
    let [w, h] = sc.render.overview_resolution;
    let (fw, fh) = (w, h.saturating_add(INSET_STRIP_PX));
    if format.fits(fw, fh) {
        return Ok(());
    }
    let allowed = match format {
        VideoFormat::Mp4 => format!(
            "MP4 frames are {MIN_MP4_SIDE}..{MAX_MP4_LONG_SIDE} by \
             {MIN_MP4_SIDE}..{MAX_MP4_SHORT_SIDE} pixels either way round, so at most \
             [{MAX_MP4_LONG_SIDE}, {}] or [{MAX_MP4_SHORT_SIDE}, {}] (a GIF video, or none, \
             allows more)",
            MAX_MP4_SHORT_SIDE - INSET_STRIP_PX,
            MAX_MP4_LONG_SIDE - INSET_STRIP_PX
        ),
        VideoFormat::Gif => format!(
            "GIF frames are at most {MAX_GIF_SIDE} x {MAX_GIF_SIDE} pixels, so the height \
             at most {}",
            MAX_GIF_SIDE - INSET_STRIP_PX
        ),
    };
    Err(InvalidKey::new(
        "render.overview_resolution",
        format!(
            "the {} video frame is the overview plus a {INSET_STRIP_PX} px strip of \
             camera views, {fw} x {fh} pixels; {allowed} (got [{w}, {h}])",
            format.extension().to_uppercase()
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::video::VideoWriter;

    fn with(sets: &[&str]) -> Scenario {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::parse("", "t.toml", &sets).unwrap()
    }

    #[test]
    fn frame_rule_agrees_with_the_video_writer() {
        let dir = tempfile::tempdir().unwrap();
        let sides = [
            1, 14, 15, 16, 17, 2159, 2160, 2161, 3839, 3840, 3841, 65535, 65536,
        ];
        for format in [VideoFormat::Mp4, VideoFormat::Gif] {
            for &w in &sides {
                for &h in &[15, 16, 2160, 2161, 3840, 3841] {
                    let path = dir.path().join(format!("v.{format}"));
                    let made = VideoWriter::create(&path, format, w, h, 30).is_ok();
                    assert_eq!(format.fits(w, h), made, "{format} {w} x {h}");
                }
            }
        }
    }

    #[test]
    fn floor_texture_limit_matches_the_floor_builder() {
        // Just inside the limit: 16.38 m square at 1 mm is 16380^2 texels.
        assert!(scene(&with(&["floor.size=[16.38, 16.38]"])).is_ok());
        for size in ["[40, 40]", "[1e9, 1e9]", "[300, 3.5]"] {
            let e = scene(&with(&[&format!("floor.size={size}")])).unwrap_err();
            assert_eq!(e.key, "floor.size", "{size}");
            assert!(e.msg.contains("268.4 m^2"), "{}", e.msg);
        }
        // What the scene would refuse at run time, the check refuses.
        let sc = with(&["floor.size=[40, 40]"]);
        assert!(crate::scene::base_floor(&sc).is_err());
    }

    #[test]
    fn stacked_views_must_fit_every_adapter() {
        assert!(scene(&with(&["sensors.resolution=[8192, 2730]"])).is_ok());
        let e = scene(&with(&["sensors.resolution=[8192, 8192]"])).unwrap_err();
        assert_eq!(e.key, "sensors.resolution");
        assert!(e.msg.contains("height at most 2730"), "{}", e.msg);
    }

    #[test]
    fn mp4_frames_are_limited_gif_frames_are_not() {
        let sc = with(&["render.overview_resolution=[8192, 8192]"]);
        let e = video_frame(&sc, VideoFormat::Mp4).unwrap_err();
        assert_eq!(e.key, "render.overview_resolution");
        assert!(e.msg.contains("at most [3840, 1990]"), "{}", e.msg);
        assert!(video_frame(&sc, VideoFormat::Gif).is_ok());
        let ok = with(&["render.overview_resolution=[3840, 1990]"]);
        assert!(video_frame(&ok, VideoFormat::Mp4).is_ok());
        assert!(video_frame(&Scenario::default(), VideoFormat::Mp4).is_ok());
    }

    #[test]
    fn camera_sensing_checks_the_scene_truth_does_not() {
        let truth = with(&["floor.size=[40, 40]"]);
        assert!(scenario(&truth, "t.toml").is_ok());
        let camera = with(&["floor.size=[40, 40]", "sensors.model=camera"]);
        let e = scenario(&camera, "t.toml").unwrap_err().to_string();
        assert!(e.starts_with("t.toml: key `floor.size`: too large"), "{e}");
        // A video shows the floor whatever the sensing.
        let e = video(&truth, "t.toml", VideoFormat::Gif)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.toml: key `floor.size`"), "{e}");
    }
}
