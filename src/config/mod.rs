//! Scenario files: the public schema (TOML, serde, `deny_unknown_fields`).
//!
//! Defaults are Table I of the paper (b = 0.365 m, r = 0.047 m, R = 1 m, w_ref = 1 rad/s,
//! circle centre (2, 2) m) and the first simulation of Section IV (start (1.8, 0.8) m, 1 deg,
//! k = (0.01, 0.5, 1)). Every key can be overridden from the command line with
//! `--set key.path=value`, where `value` is a TOML value (`1.5`, `[0.05, 0.2, 1]`, `"sat"`);
//! a bare word that is not valid TOML is taken as a string (`--set sensors.model=truth`).
//!
//! A bad file is reported once, naming the file, the key and what is allowed; nothing here
//! panics on user input.
//!
//! One file per section of the file (`[robot]` in `robot.rs`, ...); `validate` holds the
//! range checks, `overrides` the `--set` engine, `builtin` the scenarios shipped with the
//! program. Behaviour that uses the schema lives with the stage that owns it (friction zones
//! in the plant, fault windows in `faults`).

mod builtin;
mod camera;
mod controller;
mod error;
mod estimator;
mod faults;
mod floor;
mod imu;
mod obstacles;
mod output;
mod overrides;
mod plant;
mod render;
mod robot;
mod scenario;
pub mod schema;
mod sensors;
mod track;
mod validate;

pub use builtin::BUILTIN_SCENARIOS;
pub use camera::{CameraConfig, CameraModel, CameraParams, Mount, REFERENCE_EXPOSURE_MS};
pub use controller::{Controller, ControllerKind, Pixy2Link, Switching, PID_DEFAULT_GAINS};
pub(crate) use error::num;
pub use error::{ConfigError, InvalidKey};
pub use estimator::{Calibration, CircleFit, EstimatorConfig, HeadingSource};
pub use faults::{line_place_s, Fault, FaultKind, OcclusionShape, SensorSel};
pub use floor::{Floor, FloorBarcode, Zone, ZoneShape};
pub use imu::{Imu, MEMS_EXAMPLE};
pub use obstacles::{Obstacle, ObstacleShape};
pub use output::{ImageFormat, OutputConfig, JPEG_QUALITY};
pub use overrides::apply_set;
pub use plant::{Chassis, MotorModel, Motors, PlantConfig, PlantModel};
pub use render::{CameraSampling, OverviewMode, RenderConfig};
pub use robot::{Robot, Start};
pub use scenario::{source_label, Scenario};
pub use sensors::{SensorModel, Sensors};
pub use track::{Track, TrackShape};
pub(crate) use validate::Validator;
pub use validate::{
    MAX_DURATION, MAX_GAIN, MAX_GLARE_RADIUS, MAX_NAME_BYTES, MAX_START_THETA_DEG, MAX_TRACK_RADIUS,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_one() {
        let s = Scenario::default();
        assert_eq!(s.robot.half_track, 0.365);
        assert_eq!(s.robot.wheel_radius, 0.047);
        assert_eq!(s.track.radius, 1.0);
        assert_eq!(s.controller.w_ref, 1.0);
        assert_eq!(s.track.center, [2.0, 2.0]);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn set_overrides_nested_and_arrays() {
        let sets = vec![
            "controller.gains=[0.05,0.2,1]".to_string(),
            "robot.start.x=1.9".to_string(),
            "controller.rate=1000".to_string(),
            "sensors.model=geometric".to_string(),
        ];
        let s = Scenario::parse("", "t.toml", &sets).unwrap();
        assert_eq!(s.controller.gains, [0.05, 0.2, 1.0]);
        assert_eq!(s.robot.start.x, 1.9);
        assert_eq!(s.controller.rate, 1000.0);
        assert_eq!(s.sensors.model, SensorModel::Geometric);
    }

    #[test]
    fn set_indexes_arrays() {
        let text = "[controller]\ngains = [0.01, 0.5, 1.0]\n[[floor.zones]]\nshape = \"disc\"\ncenter = [1.0, 1.0]\nsize = [0.2]\nmu = 0.1\n";
        let s = Scenario::parse(
            text,
            "t.toml",
            &[
                "controller.gains[1]=0.2".into(),
                "floor.zones[0].mu=0.3".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.controller.gains, [0.01, 0.2, 1.0]);
        assert_eq!(s.floor.zones[0].mu, 0.3);
        let e = Scenario::parse(text, "t.toml", &["controller.gains[3]=1".into()]).unwrap_err();
        assert!(
            e.to_string()
                .contains("has 3 element(s), so [3] does not exist"),
            "{e}"
        );
        let e = Scenario::parse(text, "t.toml", &["robot[0]=1".into()]).unwrap_err();
        assert!(e.to_string().contains("`robot` is not an array"), "{e}");
        // An array the file does not list is indexed in its default value.
        let s = Scenario::parse("", "t.toml", &["controller.gains[0]=0.05".into()]).unwrap();
        assert_eq!(s.controller.gains, [0.05, 0.5, 1.0]);
    }

    #[test]
    fn set_without_equals_is_an_error() {
        let e = Scenario::parse("", "t.toml", &["robot.start.x".into()]).unwrap_err();
        assert!(e.to_string().contains("expected key.path=value"), "{e}");
    }

    #[test]
    fn chassis_keys_are_validated() {
        let bad = |sets: &[&str], key: &str| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            let e = Scenario::parse("", "t.toml", &sets)
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("key `{key}`")), "{sets:?}: {e}");
        };
        bad(&["chassis.casters=1"], "chassis.com_x");
        bad(&["chassis.com_x=0.4"], "chassis.com_x");
        bad(&["chassis.wheel_width=0.1"], "chassis.wheel_width");
        bad(&["chassis.caster_radius=0.3"], "chassis.caster_radius");
        bad(&["chassis.caster_stiffness=0"], "chassis.caster_stiffness");
        bad(&["chassis.caster_damping=-1"], "chassis.caster_damping");
        let ok = Scenario::parse(
            "",
            "t.toml",
            &["chassis.casters=1".into(), "chassis.com_x=-0.05".into()],
        );
        assert!(ok.is_ok(), "{ok:?}");
    }

    fn refusal(sets: &[&str]) -> InvalidKey {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        match Scenario::parse("", "t.toml", &sets) {
            Err(ConfigError::Invalid { key, msg, .. }) => InvalidKey { key, msg },
            other => panic!("{sets:?}: expected a refused key, got {other:?}"),
        }
    }

    #[test]
    fn validate_returns_the_key_and_the_range() {
        let mut sc = Scenario::default();
        sc.track.radius = -1.0;
        let e = sc.validate().unwrap_err();
        assert_eq!(
            e,
            InvalidKey::new("track.radius", "must be a finite number > 0 (got -1)")
        );
        assert_eq!(
            e.to_string(),
            "key `track.radius`: must be a finite number > 0 (got -1)"
        );
    }

    #[test]
    fn a_name_is_a_label_not_a_path() {
        for name in [
            r#"name="../../etc/passwd""#,
            r#"name="/abs/path""#,
            r#"name="a\\b""#,
            r#"name="..""#,
            r#"name=".""#,
            r#"name="""#,
            r#"name="  ""#,
            r#"name="bell\u0007""#,
            r#"name="line\nbreak""#,
        ] {
            let e = refusal(&[name]);
            assert_eq!(e.key, "name", "{name}");
            assert!(e.msg.contains("a name is a label"), "{name}: {}", e.msg);
            assert!(!e.msg.chars().any(char::is_control), "{name}: {}", e.msg);
        }
        let long = format!("name=\"{}\"", "n".repeat(MAX_NAME_BYTES + 1));
        assert_eq!(refusal(&[&long]).key, "name");
        for ok in ["paper-fig5", "run 3 (mu=0.2)", "a..b", "été"] {
            let sc = Scenario::parse("", "t.toml", &[format!("name=\"{ok}\"")]).unwrap();
            assert_eq!(sc.display_name(), ok);
        }
    }

    #[test]
    fn a_file_name_that_is_no_label_is_refused_as_the_default_name() {
        let dir = tempfile::tempdir().unwrap();
        // The stem of `..toml` is `.`: out/. would be the output folder itself.
        let p = dir.path().join("..toml");
        std::fs::write(&p, "duration = 1\n").unwrap();
        let e = Scenario::load(&p, &[]).unwrap_err().to_string();
        assert!(
            e.contains("key `name`") && e.contains("defaults to the file name"),
            "{e}"
        );
        std::fs::write(&p, "name = \"ok\"\n").unwrap();
        assert_eq!(Scenario::load(&p, &[]).unwrap().display_name(), "ok");
    }

    #[test]
    fn huge_values_that_cannot_run_are_refused_with_their_range() {
        let e = refusal(&["track.radius=1e308"]);
        assert_eq!(e.key, "track.radius");
        assert!(e.msg.contains("at most 1e6 m (got 1e308)"), "{}", e.msg);
        let e = refusal(&["robot.start.theta_deg=1e308"]);
        assert_eq!(e.key, "robot.start.theta_deg");
        assert!(e.msg.contains("within -360..360 degrees"), "{}", e.msg);
        assert!(Scenario::parse("", "t.toml", &["robot.start.theta_deg=-360".into()]).is_ok());
        let e = refusal(&["controller.gains=[1e308, 0.5, 1]"]);
        assert_eq!(e.key, "controller.gains");
        assert!(e.msg.contains("at most 1e6 (got 1e308)"), "{}", e.msg);
        let e = refusal(&["controller.w_ref=-1e300"]);
        assert_eq!(e.key, "controller.w_ref");
    }

    #[test]
    fn a_huge_glare_is_refused_in_one_line() {
        let text = "[[faults]]\nkind = \"glare\"\nradius = 1e308\n";
        let e = Scenario::parse(text, "t.toml", &[])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "t.toml: key `faults[0].radius`: must be at most 10 image widths (got 1e308)"
        );
        let ok = "[[faults]]\nkind = \"glare\"\nradius = 10\n";
        assert!(Scenario::parse(ok, "t.toml", &[]).is_ok());
    }

    #[test]
    fn floor_image_must_be_a_readable_image() {
        let dir = tempfile::tempdir().unwrap();
        let scenario = |image: &str| {
            let p = dir.path().join("s.toml");
            std::fs::write(&p, format!("[floor]\nimage = \"{image}\"\nscale = 0.01\n")).unwrap();
            Scenario::load(&p, &[])
        };
        let refused = |image: &str, why: &str| {
            let e = scenario(image).unwrap_err().to_string();
            assert!(e.contains("key `floor.image`"), "{image}: {e}");
            assert!(e.contains(why), "{image}: {e}");
            assert!(
                e.contains("expected a PNG, JPEG or GIF file"),
                "{image}: {e}"
            );
            assert!(!e.contains("os error"), "{image}: {e}");
        };
        refused("", "is empty");
        refused("missing.png", "cannot read");
        std::fs::create_dir(dir.path().join("pictures")).unwrap();
        refused("pictures", "is a folder");
        std::fs::write(dir.path().join("notes.png"), "not a picture").unwrap();
        refused("notes.png", "is not a readable image");
        image::RgbaImage::new(4, 3)
            .save(dir.path().join("floor.png"))
            .unwrap();
        let sc = scenario("floor.png").unwrap();
        assert_eq!(sc.floor.image, Some(dir.path().join("floor.png")));
        // Without a file to resolve against, "" is still refused.
        assert_eq!(
            refusal(&["floor.image=\"\"", "floor.scale=0.01"]).key,
            "floor.image"
        );
    }

    #[test]
    fn deeply_nested_toml_is_reported_briefly() {
        let text = format!("a = {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
        let e = Scenario::parse(&text, "t.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.toml: not a valid TOML file: TOML parse error at line 1"),
            "{e}"
        );
        assert!(e.len() < 300, "{} bytes: {e}", e.len());
        assert!(!e.contains('\n'));
        // A long unknown value is cut too, and the allowed values are kept.
        let long = format!("[sensors]\nmodel = \"{}\"\n", "x".repeat(200_000));
        let e = Scenario::parse(&long, "t.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.len() < 300, "{} bytes: {e}", e.len());
        assert!(e.contains("`truth`") && e.contains("`camera`"), "{e}");
        let e = Scenario::parse("", "t.toml", &[format!("{}=1", "k".repeat(100_000))])
            .unwrap_err()
            .to_string();
        assert!(e.len() < 600, "{} bytes", e.len());
    }

    #[test]
    fn as_str_is_the_serde_name_of_every_variant() {
        use strum::VariantArray;
        let serde_name = |v: serde_json::Value| v.as_str().unwrap().to_string();
        for m in SensorModel::VARIANTS {
            assert_eq!(m.as_str(), serde_name(serde_json::to_value(m).unwrap()));
        }
        for m in PlantModel::VARIANTS {
            assert_eq!(m.as_str(), serde_name(serde_json::to_value(m).unwrap()));
        }
        let one = SensorSel::One(1);
        let kinds = [
            FaultKind::CameraDead { sensor: one },
            FaultKind::LensOcclusion {
                sensor: one,
                coverage: 0.5,
                shape: OcclusionShape::Blob,
                position: [0.5, 0.5],
            },
            FaultKind::LineGap {
                at_deg: Some(0.0),
                at_s: None,
                at: None,
                length: 0.1,
            },
            FaultKind::LineFade {
                at_deg: Some(0.0),
                at_s: None,
                at: None,
                length: 0.1,
                contrast: 0.5,
            },
            FaultKind::FloorObject {
                center: [1.0, 1.0],
                size: [0.1, 0.1],
                color: [0, 0, 0],
                height: 0.0,
            },
            FaultKind::CameraNoise {
                sensor: one,
                sigma: 1.0,
                gain: 1.0,
                blur: 0.0,
            },
            FaultKind::Glare {
                sensor: one,
                position: [0.5, 0.5],
                radius: 0.1,
                strength: 1.0,
            },
            FaultKind::LightLevel { level: 1.0 },
            FaultKind::BarcodeSmudge {
                barcode: 0,
                coverage: 0.5,
            },
        ];
        for kind in kinds {
            // Every kind is listed above: adding one fails to compile here until it is.
            match kind {
                FaultKind::CameraDead { .. }
                | FaultKind::LensOcclusion { .. }
                | FaultKind::LineGap { .. }
                | FaultKind::LineFade { .. }
                | FaultKind::FloorObject { .. }
                | FaultKind::CameraNoise { .. }
                | FaultKind::Glare { .. }
                | FaultKind::LightLevel { .. }
                | FaultKind::BarcodeSmudge { .. } => {}
            }
            let f = Fault {
                kind,
                from: 0.0,
                to: None,
            };
            let v = serde_json::to_value(&f).unwrap();
            assert_eq!(f.name(), serde_name(v["kind"].clone()));
        }
    }
}
