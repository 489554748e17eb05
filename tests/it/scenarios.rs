//! Every shipped scenario loads, and every kind of bad input gets a message that names the
//! file, the key and what is allowed.

use std::path::Path;

use pixytrack::config::{Scenario, SensorModel};

fn shipped() -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_scenario_loads() {
    let files = shipped();
    assert!(files.len() >= 6, "{files:?}");
    for f in files {
        let sc = Scenario::load(&f, &[]).unwrap_or_else(|e| panic!("{e}"));
        assert!(sc.duration > 0.0);
        assert_eq!(
            sc.name.as_deref(),
            Some(f.file_stem().unwrap().to_str().unwrap()),
            "name should match the file stem: {}",
            f.display()
        );
    }
}

#[test]
fn the_paper_cases_have_the_papers_numbers() {
    let cases = [
        ("paper-fig5", [1.8, 0.8], [0.01, 0.5, 1.0]),
        ("paper-fig9", [1.8, 0.8], [0.05, 0.2, 1.0]),
        ("paper-fig10", [1.8, 0.8], [0.01, 0.2, 1.0]),
        ("paper-fig11", [1.8, 0.8], [0.1, 0.2, 1.0]),
        ("paper-inside", [1.8, 1.2], [0.3, 1.0, 1.0]),
        ("paper-far", [1.5, 0.5], [0.21, 0.5, 1.0]),
    ];
    for (name, start, k) in cases {
        let sc = Scenario::builtin(name, &[]).unwrap();
        assert_eq!([sc.robot.start.x, sc.robot.start.y], start, "{name}");
        assert_eq!(sc.robot.start.theta_deg, 1.0, "{name}");
        assert_eq!(sc.controller.gains, k, "{name}");
        assert_eq!(sc.robot.half_track, 0.365);
        assert_eq!(sc.robot.wheel_radius, 0.047);
        assert_eq!(sc.track.center, [2.0, 2.0]);
        assert_eq!(sc.track.radius, 1.0);
        // The shipped file and the embedded copy are the same text.
        let file = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/scenarios")
            .join(format!("{name}.toml"));
        assert_eq!(Scenario::load(&file, &[]).unwrap(), sc);
    }
}

fn err_of(text: &str) -> String {
    Scenario::parse(text, "bad.toml", &[])
        .unwrap_err()
        .to_string()
}

#[test]
fn unknown_key_names_file_key_and_allowed() {
    let e = err_of("[robot]\nwheel_radius = 0.05\nwheel_radios = 0.05\n");
    assert!(e.starts_with("bad.toml: key `robot"), "{e}");
    assert!(e.contains("unknown field `wheel_radios`"), "{e}");
    assert!(e.contains("expected one of"), "{e}");
    assert!(e.contains("wheel_radius"), "{e}");
    let e = err_of("durration = 3\n");
    assert!(
        e.contains("bad.toml") && e.contains("durration") && e.contains("duration"),
        "{e}"
    );
}

#[test]
fn wrong_type_names_the_key() {
    let e = err_of("[track]\nradius = \"big\"\n");
    assert!(e.starts_with("bad.toml: key `track.radius`"), "{e}");
    assert!(e.contains("invalid type") && e.contains("f64"), "{e}");
    let e = err_of("[controller]\ngains = [1.0, 2.0]\n");
    assert!(e.contains("key `controller.gains`"), "{e}");
    let e = err_of("[controller]\nswitching = \"smooth\"\n");
    assert!(
        e.contains("key `controller.switching`") && e.contains("`sat`") && e.contains("`sign`"),
        "{e}"
    );
    let e = err_of("[sensors]\nmodel = \"lidar\"\n");
    assert!(
        e.contains("key `sensors.model`") && e.contains("`truth`") && e.contains("`geometric`"),
        "{e}"
    );
}

#[test]
fn out_of_range_values_name_the_key_and_the_range() {
    let e = err_of("[track]\nradius = -1.0\n");
    assert_eq!(
        e,
        "bad.toml: key `track.radius`: must be a finite number > 0 (got -1)"
    );
    let e = err_of("[controller]\nrate = 0\n");
    assert_eq!(
        e,
        "bad.toml: key `controller.rate`: must be a finite number > 0 (got 0)"
    );
    let e = err_of("[robot]\nhalf_track = nan\n");
    assert_eq!(
        e,
        "bad.toml: key `robot.half_track`: must be a finite number > 0 (got NaN)"
    );
    let e = err_of("[robot.start]\nx = inf\n");
    assert_eq!(
        e,
        "bad.toml: key `robot.start.x`: must be a finite number (got inf)"
    );
    let e = err_of("[sensors]\nrate = 0.0\n");
    assert!(e.contains("key `sensors.rate`"), "{e}");
    let e = err_of("[plant]\ndt = 0.1\n");
    assert!(
        e.contains("key `plant.dt`") && e.contains("control period"),
        "{e}"
    );
    let e = err_of("[sensors]\nspacing = 1.5\n");
    assert!(
        e.contains("key `sensors.spacing`") && e.contains("smaller than track.radius"),
        "{e}"
    );
    let e =
        err_of("[[floor.zones]]\nshape = \"rect\"\ncenter = [1.0, 1.0]\nsize = [0.3]\nmu = 0.1\n");
    assert!(
        e.contains("key `floor.zones[0].size`") && e.contains("[x, y]"),
        "{e}"
    );
}

#[test]
fn syntax_errors_and_missing_files_name_the_file() {
    let e = err_of("[robot\n");
    assert!(e.starts_with("bad.toml: not a valid TOML file"), "{e}");
    let e = Scenario::load(Path::new("/nonexistent/dir/x.toml"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/dir/x.toml: cannot read"), "{e}");
}

#[test]
fn set_overrides_are_validated_like_the_file() {
    let e = Scenario::parse("", "f.toml", &["track.radius=-2".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("key `track.radius`") && e.contains("> 0"), "{e}");
    let e = Scenario::parse("", "f.toml", &["robot.nope=1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `nope`"), "{e}");
    let e = Scenario::parse("duration = 3", "f.toml", &["duration.x=1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`duration` is not a table"), "{e}");
    let e = Scenario::parse("", "f.toml", &["duration.x=1".into()])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "--set duration.x=1: `duration` is not a table, so it has no key `x`"
    );
    let sc = Scenario::parse("", "f.toml", &["sensors.model=geometric".into()]).unwrap();
    assert_eq!(sc.sensors.model, SensorModel::Geometric);
}

#[test]
fn as_str_names_are_the_serde_names() {
    use strum::VariantArray;
    fn same<T: serde::Serialize + Copy>(all: &[T], as_str: fn(T) -> &'static str) {
        for &v in all {
            let serde = serde_json::to_value(v).unwrap();
            assert_eq!(Some(as_str(v)), serde.as_str());
        }
    }
    same(SensorModel::VARIANTS, SensorModel::as_str);
    same(
        pixytrack::config::PlantModel::VARIANTS,
        pixytrack::config::PlantModel::as_str,
    );
    same(
        pixytrack::estimate::EstimateMode::VARIANTS,
        pixytrack::estimate::EstimateMode::as_str,
    );
    same(
        pixytrack::sim::Outcome::VARIANTS,
        pixytrack::sim::Outcome::as_str,
    );
}
