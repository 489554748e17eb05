//! The command line as a user meets it: runs, outputs, errors, determinism.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pixytrack"))
}

#[test]
fn run_writes_log_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fig5");
    let st = bin()
        .args(["run", "--set", "duration=3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    for col in [
        "t", "x", "y", "theta", "x_cam", "y_cam", "e1", "e2", "e3", "e1_true", "e2_true",
        "e3_true", "s1", "s2", "s3", "v", "w", "w_right", "w_left",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    // 60 Hz for 3 s: ticks 0..=180.
    assert_eq!(log.lines().count(), 1 + 181);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "scenario",
        "settle_time",
        "rms_e1",
        "rms_e2",
        "rms_e3",
        "max_abs_e2_after_settle",
        "final_radius_error",
        "wall_time",
        "real_time_factor",
    ] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    assert_eq!(s["scenario"], "paper-fig5");
    for p in ["trajectory", "errors", "wheels", "v_over_w"] {
        let img = image::open(out.join("plots").join(format!("{p}.png"))).unwrap();
        assert!(img.width() >= 500, "{p}");
    }
}

#[test]
fn same_scenario_gives_byte_identical_logs() {
    let dir = tempfile::tempdir().unwrap();
    let mut logs = Vec::new();
    for k in 0..2 {
        let out = dir.path().join(format!("r{k}"));
        let st = bin()
            .args([
                "run",
                "paper-fig9",
                "--no-plots",
                "--set",
                "sensors.model=geometric",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(st.status.success());
        logs.push(std::fs::read(out.join("log.csv")).unwrap());
    }
    assert_eq!(logs[0], logs[1]);
    assert!(logs[0].len() > 100_000);
}

#[test]
fn set_changes_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let st = bin()
        .args([
            "run",
            "--no-plots",
            "--set",
            "controller.rate=1000",
            "--set",
            "duration=0.5",
            "--set",
            "controller.gains=[0.05,0.2,1]",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 501);
}

#[test]
fn bad_scenarios_fail_with_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("bad.toml");
    std::fs::write(&f, "[track]\nradius = -1.0\n").unwrap();
    for verb in ["check", "run"] {
        let st = bin().arg(verb).arg(&f).output().unwrap();
        assert!(!st.status.success());
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(
            err.contains("bad.toml: key `track.radius`: must be a finite number > 0"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    let st = bin().args(["run", "--set", "nokey"]).output().unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("expected key.path=value"));
    let st = bin()
        .args(["run", "no-such-scenario.toml"])
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("no-such-scenario.toml: cannot read"));
}

#[test]
fn check_accepts_the_shipped_scenarios() {
    let st = bin().args(["check", "paper-far"]).output().unwrap();
    assert!(st.status.success());
    assert!(String::from_utf8_lossy(&st.stdout).contains("paper-far: ok"));
}
