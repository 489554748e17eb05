//! Runs that must not lose or corrupt results: bounded memory, an earlier run's outputs kept
//! when a rerun fails, a robot that cannot move.

use pixytrack::config::{PlantModel, Scenario, SensorModel};
use pixytrack::output::plots::Trace;
use pixytrack::run::{run, RunOptions};

fn kinematic_truth(duration: f64) -> Scenario {
    Scenario::builtin(
        "paper-fig5",
        &[
            "plant.model=kinematic".into(),
            "sensors.model=truth".into(),
            format!("duration={duration}"),
        ],
    )
    .unwrap()
}

/// A run holds nothing that grows with its duration: no rows, and a plot trace of at most
/// the cap however many rows the run makes.
#[test]
fn a_long_kinematic_run_keeps_memory_bounded() {
    let mut sc = kinematic_truth(100.0);
    // 1 kHz control: 100 001 rows, three times the trace's cap.
    sc.controller.rate = 1000.0;
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.ticks, 100_001);
    assert!(r.rows.is_empty(), "rows are kept only when asked for");
    assert_eq!(r.trace.rows_seen(), 100_001);
    assert!(
        r.trace.len() <= Trace::DEFAULT_CAP + 1,
        "the trace holds {} points",
        r.trace.len()
    );
    assert!(r.trace.len() > Trace::DEFAULT_CAP / 2);
    assert_eq!(r.trace.stride(), 4);
    // The last row is always in the trace (the end of the trajectory).
    let last = r.trace.iter().last().unwrap();
    assert!((last.t - 100.0).abs() < 1e-9, "{}", last.t);
    // Opt-in: every row.
    let short = kinematic_truth(1.0);
    let r = run(&short, &RunOptions::with_rows(), |_| {}).unwrap();
    assert_eq!(r.rows.len(), 61);
    assert_eq!(r.trace.len(), 61);
}

/// The summary computed online equals the one computed from all the rows.
#[test]
fn the_online_summary_equals_the_summary_of_all_rows() {
    let sc = Scenario::builtin(
        "paper-fig9",
        &[
            "plant.model=kinematic".into(),
            "sensors.model=geometric".into(),
        ],
    )
    .unwrap();
    let r = run(&sc, &RunOptions::with_rows(), |_| {}).unwrap();
    let m = pixytrack::output::summary::Metrics::of(&r.rows, 1.0 / sc.controller.rate);
    let s = &r.summary;
    assert_eq!(s.settle_time, m.settle_time);
    assert_eq!([s.rms_e1, s.rms_e2, s.rms_e3], m.rms);
    assert_eq!([s.max_abs_e1, s.max_abs_e2, s.max_abs_e3], m.max_abs);
    assert_eq!(s.max_abs_e2_after_settle, m.max_abs_e2_after_settle);
    assert_eq!(s.max_estimate_error, m.max_estimate_error);
    assert_eq!(s.time_line_lost, m.time_line_lost);
    assert_eq!(s.estimate_modes, m.modes);
    assert_eq!(s.ticks, r.rows.len());
    assert_eq!(s.final_errors, r.rows.last().unwrap().e_true);
    assert_eq!(Trace::from_rows(&r.rows), r.trace);
}

/// A rerun that dies part-way (here: a panic while rows are being made) leaves the earlier
/// run's files exactly as they were, and no partial files.
#[test]
fn a_failed_rerun_keeps_the_previous_results() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, opts) = folder_with_plots(tmp.path());
    run(&kinematic_truth(2.0), &opts, |_| {}).unwrap();
    let files = [
        "log.csv",
        "summary.json",
        "plots/trajectory.png",
        "plots/errors.png",
    ];
    let before: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let longer = kinematic_truth(5.0);
    let failed = std::panic::catch_unwind(|| {
        run(&longer, &opts, |row| {
            assert!(row.t < 3.0, "a failure late in the run");
        })
    });
    assert!(failed.is_err());
    for (f, old) in files.iter().zip(&before) {
        assert_eq!(&std::fs::read(out.join(f)).unwrap(), old, "{f} changed");
    }
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names
            .iter()
            .any(|n| n == pixytrack::output::folder::STAGING_DIR),
        "{names:?}"
    );
    // And the folder is free again: the next run replaces the earlier one.
    let r = run(&longer, &opts, |_| {}).unwrap();
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + r.summary.ticks);
}

/// The bytes of `files` under `dir`.
/// The folder `run` under `tmp` and options that write a run with its plots there.
fn folder_with_plots(tmp: &std::path::Path) -> (std::path::PathBuf, RunOptions) {
    let out = tmp.join("run");
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        plots: true,
        ..RunOptions::in_memory()
    };
    (out, opts)
}

fn read_all(dir: &std::path::Path, files: &[&str]) -> Vec<Vec<u8>> {
    files
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect()
}

/// A link planted inside the output folder where a run locks or writes (the lock file,
/// `plots/`) is refused, naming it; nothing is written through it, and the earlier run's
/// files stay as they were.
#[cfg(unix)]
#[test]
fn a_planted_link_in_the_output_folder_is_never_followed() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let elsewhere = tmp.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        plots: true,
        ..RunOptions::in_memory()
    };
    let sc = kinematic_truth(1.0);
    let files = ["log.csv", "summary.json", "plots/errors.png"];
    for link in [pixytrack::output::folder::LOCK_FILE, "plots"] {
        run(&sc, &opts, |_| {}).unwrap();
        let at = out.join(link);
        // The target: a file of the user's for the lock, a folder with a file for plots.
        let (target, victim) = if link == "plots" {
            std::fs::rename(&at, elsewhere.join("old-plots")).unwrap();
            let t = elsewhere.join("plots");
            std::fs::create_dir_all(&t).unwrap();
            std::fs::write(t.join("errors.png"), "precious").unwrap();
            (t.clone(), t.join("errors.png"))
        } else {
            std::fs::remove_file(&at).unwrap();
            let t = elsewhere.join("notes.txt");
            std::fs::write(&t, "precious").unwrap();
            (t.clone(), t)
        };
        std::os::unix::fs::symlink(&target, &at).unwrap();
        let before = if link == "plots" {
            read_all(&out, &files[..2])
        } else {
            read_all(&out, &files)
        };
        let e = run(&sc, &opts, |_| {}).unwrap_err().to_string();
        assert!(
            e.contains(&at.display().to_string()) && e.contains("link"),
            "{link}: {e}"
        );
        assert_eq!(
            std::fs::read_to_string(&victim).unwrap(),
            "precious",
            "{link}"
        );
        if link == "plots" {
            assert_eq!(std::fs::read_dir(&target).unwrap().count(), 1, "{link}");
            assert_eq!(read_all(&out, &files[..2]), before, "{link}");
        } else {
            assert_eq!(read_all(&out, &files), before, "{link}");
        }
        std::fs::remove_file(&at).unwrap();
        if link == "plots" {
            std::fs::rename(elsewhere.join("old-plots"), &at).unwrap();
        }
    }
}

/// A rerun whose commit cannot complete (here `summary.json` has become a folder) fails
/// and leaves every file of the earlier run as it was: nothing is replaced part way.
#[test]
fn a_rerun_that_fails_at_its_commit_leaves_the_earlier_run_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, opts) = folder_with_plots(tmp.path());
    run(&kinematic_truth(1.0), &opts, |_| {}).unwrap();
    let files = [
        "log.csv",
        "plots/trajectory.png",
        "plots/errors.png",
        "plots/wheels.png",
    ];
    let before = read_all(&out, &files);
    std::fs::remove_file(out.join("summary.json")).unwrap();
    std::fs::create_dir_all(out.join("summary.json").join("inside")).unwrap();
    let e = run(&kinematic_truth(2.0), &opts, |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("summary.json"), "{e}");
    assert_eq!(read_all(&out, &files), before, "the earlier files changed");
    assert!(out.join("summary.json/inside").is_dir());
    for hidden in [
        pixytrack::output::folder::STAGING_DIR,
        pixytrack::output::folder::PREVIOUS_DIR,
    ] {
        assert!(!out.join(hidden).exists(), "{hidden} left behind");
    }
    // A file where the plots folder goes is refused the same way.
    std::fs::remove_dir_all(out.join("summary.json")).unwrap();
    run(&kinematic_truth(1.0), &opts, |_| {}).unwrap();
    let before = read_all(&out, &["log.csv", "summary.json"]);
    std::fs::remove_dir_all(out.join("plots")).unwrap();
    std::fs::write(out.join("plots"), "a file").unwrap();
    let e = run(&kinematic_truth(2.0), &opts, |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("plots"), "{e}");
    assert_eq!(read_all(&out, &["log.csv", "summary.json"]), before);
}

/// A robot that cannot move (wheels on a frictionless floor on rapier, wheels limited to
/// nothing on the kinematic plant) ends `stalled`, not `ok`. (A chassis of 1e308 kg, the
/// issue's example, is now refused by the rapier plant's own checks.)
#[test]
fn a_robot_that_never_moves_is_stalled() {
    let mut sc = kinematic_truth(2.0);
    sc.robot.max_wheel_speed = 1e-9;
    sc.validate().unwrap();
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "stalled", "{:?}", r.summary.warnings);
    assert!(
        r.summary.warnings.iter().any(|w| w.contains("stalled")),
        "{:?}",
        r.summary.warnings
    );
    let mut heavy = Scenario::builtin(
        "paper-fig5",
        &[
            "sensors.model=truth".into(),
            "duration=2".into(),
            "floor.mu=0".into(),
        ],
    )
    .unwrap();
    assert_eq!(heavy.plant.model, PlantModel::Rapier);
    heavy.validate().unwrap();
    let r = run(&heavy, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "stalled", "{:?}", r.summary.warnings);
    // The same run on the default floor tracks.
    heavy.floor.mu = Scenario::default().floor.mu;
    let r = run(&heavy, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "ok", "{:?}", r.summary.warnings);
}

/// Stalled needs a run meant to track: a run too short for the reference motion to reach
/// the threshold, or one with no reference motion, is not stalled.
#[test]
fn short_or_standing_runs_are_not_stalled() {
    let mut sc = kinematic_truth(0.2);
    sc.robot.max_wheel_speed = 1e-9;
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "ok");
    let mut sc = kinematic_truth(2.0);
    sc.robot.max_wheel_speed = 1e-9;
    sc.controller.w_ref = 0.0;
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "ok");
    assert_eq!(sc.sensors.model, SensorModel::Truth);
}
