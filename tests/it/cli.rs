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
    // The default pipeline renders its cameras and writes a video (3 s at 30 fps).
    assert_eq!(s["sensors"], "camera");
    assert_eq!(s["plant"], "rapier");
    assert!(s["adapter"]["name"].is_string(), "{}", s["adapter"]);
    let mp4 = std::fs::read(out.join("video.mp4")).unwrap();
    assert_eq!(&mp4[4..8], b"ftyp");
    assert!(mp4.len() > 10_000);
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
                // The log is what is compared; the video (drawn from the same states) would
                // take most of the run's time.
                "--no-video",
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

#[test]
fn render_writes_four_pngs_and_extract_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    let st = bin()
        .args([
            "render",
            "paper-fig5",
            "--at",
            "2",
            "--set",
            "sensors.model=geometric",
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
    for (name, w, h) in [
        ("pixy1", 316, 208),
        ("pixy2", 316, 208),
        ("pixy3", 316, 208),
        ("overview", 640, 480),
    ] {
        let img = image::open(out.join(format!("{name}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (w, h), "{name}");
    }
    // The extractor alone on the rendered view, twice (valid on the second frame).
    let p = out.join("pixy2.png");
    let st = bin()
        .arg("extract")
        .arg(&p)
        .arg(&p)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let text = String::from_utf8_lossy(&st.stdout);
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert!(
        lines[0]["main"].is_null(),
        "a line seen once is not yet valid"
    );
    let m = &lines[1]["main"];
    for k in ["x0", "y0", "x1", "y1", "index", "flags"] {
        assert!(m[k].is_u64(), "main.{k} in {m}");
    }
    assert!(lines[1]["vectors"]
        .as_array()
        .is_some_and(|v| !v.is_empty()));
    assert!(lines[1]["intersections"].is_array());
    // Parameters are settable, and wrong keys are refused.
    let st = bin()
        .arg("extract")
        .arg(&p)
        .args(["--set", "sensors.pixy.edge_threshold=250", "--json"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let v: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&st.stdout).trim()).unwrap();
    assert!(
        v["vectors"].as_array().unwrap().is_empty(),
        "threshold 250 sees no edge"
    );
    let st = bin()
        .arg("extract")
        .arg(&p)
        .args(["--set", "robot.half_track=1"])
        .output()
        .unwrap();
    assert!(!st.status.success());
    let st = bin()
        .args(["extract", "/nonexistent.png"])
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(!String::from_utf8_lossy(&st.stderr).contains("panicked"));
}

/// Runs `pixytrack frames VERB paper-fig5 --golden DIR` on the geometric/kinematic
/// variant at t = 0 and 1.5 s, with extra arguments.
fn frames(verb: &str, golden: &std::path::Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["frames", verb, "paper-fig5", "--golden"])
        .arg(golden)
        .args([
            "--set",
            "sensors.model=geometric",
            "--set",
            "plant.model=kinematic",
        ])
        .args(["--at", "0,1.5"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn frames_check_without_goldens_suggests_frames_update_and_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let golden = dir.path().join("goldens");
    let st = frames("check", &golden, &[]);
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success(), "{err}");
    assert!(
        err.contains("no such folder of golden images")
            && err.contains("pixytrack frames update paper-fig5 --golden"),
        "{err}"
    );
    assert!(!err.contains("UPDATE_GOLDEN"), "{err}");
    assert!(!golden.exists(), "frames check created the golden folder");
}

#[test]
fn frames_check_passes_on_the_same_scenario_and_fails_on_a_changed_one() {
    let dir = tempfile::tempdir().unwrap();
    let golden = dir.path().join("golden");
    let st = frames("update", &golden, &[]);
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(golden.join("t1.5-pixy2.png").exists() && golden.join("t0-overview.png").exists());
    let st = frames("check", &golden, &[]);
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stdout)
    );
    // A deliberately changed scenario (start 1 cm further east) fails with exit code 1.
    let st = frames("check", &golden, &["--set", "robot.start.x=1.81"]);
    assert_eq!(st.status.code(), Some(1));
    assert!(
        golden.join("t0-pixy1-diff.png").exists() && golden.join("t0-pixy1-actual.png").exists()
    );
    // A missing golden fails too.
    let st = frames("check", &golden, &["--at", "3"]);
    assert_eq!(st.status.code(), Some(1));
}

/// `cargo run --release` with no arguments: the built-in paper-fig5 with the full pipeline,
/// every output in out/paper-fig5/ of the current folder.
#[test]
fn no_arguments_runs_paper_fig5_with_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let st = bin().current_dir(dir.path()).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let out = dir.path().join("out/paper-fig5");
    for f in [
        "log.csv",
        "summary.json",
        "video.mp4",
        "plots/trajectory.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["outcome"], "ok");
    assert_eq!(s["ticks"], 1201);
    // The full pipeline ends as close to the circle as the paper's model does (3.1 cm).
    assert!(s["final_radius_error"].as_f64().unwrap() < 0.045, "{s}");
}

/// A fast run (kinematic plant, ideal sensing) into `out` with extra arguments.
fn quick_run(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args([
            "run",
            "--quiet",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=truth",
            "--set",
            "duration=1",
        ])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn a_second_run_into_the_same_folder_fails_at_once_naming_the_other() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("busy");
    // A long first run (ended when the test ends, also when it fails).
    struct KillOnDrop(std::process::Child);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let first = bin()
        .args([
            "run",
            "--quiet",
            "--no-video",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=geometric",
            "--set",
            "duration=100000",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let first = KillOnDrop(first);
    let lock = out.join(pixytrack::output::folder::LOCK_FILE);
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|s| s.contains("pid")) {
        assert!(t0.elapsed().as_secs() < 60, "the first run did not start");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let t1 = std::time::Instant::now();
    let second = quick_run(&out, &[]);
    let took = t1.elapsed();
    let first_pid = first.0.id();
    drop(first);
    assert!(!second.status.success());
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(&out.display().to_string()), "{err}");
    assert!(err.contains(&format!("pid {first_pid}")), "{err}");
    assert!(err.contains("in use by another run"), "{err}");
    assert!(took.as_secs() < 20, "took {took:?}");
}

#[test]
fn a_rerun_replaces_every_output_of_the_earlier_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let st = quick_run(
        &out,
        &[
            "--set",
            "sensors.model=geometric",
            "--set",
            "render.overview_resolution=[160,120]",
            "--video-format",
            "gif",
        ],
    );
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(out.join("video.gif").exists() && out.join("plots/errors.png").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let st = quick_run(&out, &["--no-video", "--no-plots", "--set", "duration=0.5"]);
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    names.sort();
    assert_eq!(names, ["log.csv", "notes.txt", "summary.json"]);
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 31);
}

#[test]
fn os_errors_are_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "").unwrap();
    let outputs = [
        bin()
            .args(["extract", "/nonexistent.png"])
            .output()
            .unwrap(),
        bin().args(["check", "/nonexistent.toml"]).output().unwrap(),
        quick_run(&file.join("out"), &[]),
    ];
    for o in outputs {
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert_eq!(err.matches("(os error").count(), 1, "{err}");
        assert!(err.starts_with("error: "), "{err}");
    }
}

fn png(path: &std::path::Path, w: u32, h: u32) {
    image::RgbaImage::from_pixel(w, h, image::Rgba([200, 200, 200, 255]))
        .save(path)
        .unwrap();
}

#[test]
fn extract_takes_pixy2_frames_and_resamples_others_only_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let ok = dir.path().join("frame.png");
    png(&ok, 316, 208);
    let st = bin().arg("extract").arg(&ok).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for (w, h) in [(640, 480), (5000, 1), (79, 52)] {
        let p = dir.path().join(format!("{w}x{h}.png"));
        png(&p, w, h);
        let st = bin().arg("extract").arg(&p).output().unwrap();
        assert!(!st.status.success(), "{w} x {h} accepted");
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(
            err.contains(&format!("{w} x {h} px"))
                && err.contains("316 x 208")
                && err.contains("--resize"),
            "{err}"
        );
        let st = bin()
            .arg("extract")
            .arg(&p)
            .arg("--resize")
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(
            err.contains("warning") && err.contains("resampled"),
            "{err}"
        );
    }
}

/// Endless or huge inputs fail fast with one line, under a memory limit that an unbounded
/// read would hit.
#[cfg(unix)]
#[test]
fn endless_and_huge_input_files_are_refused_fast() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.toml");
    let mut text = String::from("duration = 1.0\n");
    while text.len() < 5 << 20 {
        text.push_str("# a comment line to make the file large\n");
    }
    std::fs::write(&big, text).unwrap();
    let big = big.display().to_string();
    for args in [
        vec!["extract", "/dev/zero"],
        vec!["check", "/dev/zero"],
        vec!["run", "/dev/zero"],
        vec!["check", big.as_str()],
    ] {
        let t0 = std::time::Instant::now();
        let o = std::process::Command::new("sh")
            .arg("-c")
            .arg("ulimit -v 4000000 && exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_pixytrack"))
            .args(&args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", o.status);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(args[1]), "{err}");
        assert!(err.contains("limit") || err.contains("device"), "{err}");
        assert!(
            t0.elapsed().as_secs() < 20,
            "{args:?} took {:?}",
            t0.elapsed()
        );
    }
}

/// `run`'s exit status: 0 for every outcome the robot made, 3 when the controller program
/// failed, and with `--require-ok` 4 for a robot outcome but `ok`.
#[test]
fn run_exit_statuses_tell_the_robot_from_the_controller() {
    let tmp = tempfile::tempdir().unwrap();
    let outcome = |out: &std::path::Path| -> String {
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        s["outcome"].as_str().unwrap().to_string()
    };
    // A floor smaller than the track is refused by check now; a robot that starts at the
    // floor's edge with near-zero gains drives off it.
    let off_floor = [
        "--set",
        "duration=6",
        "--set",
        "robot.start.x=0.05",
        "--set",
        "robot.start.y=2.0",
        "--set",
        "robot.start.theta_deg=0",
        "--set",
        "controller.gains=[1e-6, 1e-6, 1e-6]",
    ];
    let failing = [
        "--set",
        "controller.kind=external",
        "--set",
        r#"controller.command=["sh", "-c", "exit 1"]"#,
    ];
    for (name, extra, require_ok, want_outcome, code) in [
        ("ok", &[][..], false, "ok", 0),
        ("ok-required", &["--require-ok"][..], true, "ok", 0),
        ("left", &off_floor[..], false, "left_floor", 0),
        ("left-required", &off_floor[..], true, "left_floor", 4),
        ("failed", &failing[..], false, "controller_failed", 3),
        (
            "failed-required",
            &failing[..],
            true,
            "controller_failed",
            3,
        ),
    ] {
        let out = tmp.path().join(name);
        let mut args: Vec<&str> = extra.to_vec();
        if require_ok && !args.contains(&"--require-ok") {
            args.push("--require-ok");
        }
        let o = quick_run(&out, &args);
        assert_eq!(
            o.status.code(),
            Some(code),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(outcome(&out), want_outcome, "{name}");
    }
}
