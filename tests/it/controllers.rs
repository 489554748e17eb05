//! Controllers through the trait: the PID baseline tracks the circle; an external program
//! in lockstep reproduces the built-in PID, is deterministic, reaches the cameras through
//! Pixy2 API calls, and every way it can fail ends the run with `controller_failed`.

use std::path::{Path, PathBuf};

use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn example() -> PathBuf {
    root().join("examples/controllers/pid.py")
}

use crate::skip::have_python;

fn scenario(name: &str, sets: &[String]) -> Scenario {
    Scenario::builtin(name, sets).unwrap()
}

fn sets(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// Runs into a fresh folder; returns (summary JSON, log.csv text, folder).
fn run_to(sc: &Scenario, dir: &Path) -> (serde_json::Value, String) {
    let opts = RunOptions {
        out_dir: Some(dir.to_path_buf()),
        plots: false,
        video: None,
        ..RunOptions::in_memory()
    };
    run(sc, &opts, |_| {}).unwrap();
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let log = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    (serde_json::from_str(&summary).unwrap(), log)
}

const IDEAL: [&str; 2] = ["sensors.model=geometric", "plant.model=kinematic"];

#[test]
fn pid_tracks_the_circle_from_the_paper_starts() {
    // From paper-far sensor 2 sees no line at t = 0, and the demo's rule (no vector: stop)
    // keeps the robot still: that start is a known failure of the baseline.
    for name in ["paper-fig5", "paper-inside"] {
        let mut s = sets(&IDEAL);
        s.push("controller.kind=pid".into());
        s.push("duration=20".into());
        let sc = scenario(name, &s);
        let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
        let m = &r.summary;
        assert_eq!(m.outcome, "ok", "{name}: {:?}", m.warnings);
        assert_eq!(m.controller, "pid");
        assert!(
            m.final_radius_error < 0.01,
            "{name}: ends {} m off the circle",
            m.final_radius_error
        );
    }
    let mut s = sets(&IDEAL);
    s.push("controller.kind=pid".into());
    let r = run(&scenario("paper-far", &s), &RunOptions::in_memory(), |_| {}).unwrap();
    assert_ne!(
        r.summary.outcome, "ok",
        "paper-far: the PID cannot start without a vector"
    );
}

#[test]
fn the_external_example_matches_the_built_in_pid() {
    if !have_python("the_external_example_matches_the_built_in_pid") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The full pipeline: rendered cameras, the extractor, the rapier plant.
    let base = sets(&["duration=4", "controller.kind=pid"]);
    let builtin = scenario("paper-fig5", &base);
    // A generous per-reply timeout: the test machine may be busy with other tests.
    let mut ext = sets(&[
        "duration=4",
        "controller.kind=external",
        "controller.timeout_ms=20000",
    ]);
    ext.push(format!(
        "controller.command=[\"python3\", \"{}\"]",
        example().display()
    ));
    let external = scenario("paper-fig5", &ext);
    let (sa, la) = run_to(&builtin, &dir.path().join("builtin"));
    let (sb, lb) = run_to(&external, &dir.path().join("external"));
    assert_eq!(sa["outcome"], "ok");
    assert_eq!(sb["outcome"], "ok", "{sb}");
    assert_eq!(sb["controller"], "external");
    assert!(la
        .lines()
        .next()
        .unwrap()
        .ends_with(",ext_pid_error,ext_pid_w"));
    // The same log, byte for byte: the same arithmetic on the same numbers, and JSON
    // numbers that round-trip exactly.
    assert_eq!(la.lines().count(), lb.lines().count());
    for (i, (a, b)) in la.lines().zip(lb.lines()).enumerate() {
        assert_eq!(a, b, "log line {i}");
    }
    // The program's stderr is in the run folder.
    let clog = std::fs::read_to_string(dir.path().join("external/controller.log")).unwrap();
    assert!(clog.contains("pid: kp"), "{clog}");
    assert!(clog.contains("run ended: ok"), "{clog}");
    // Two runs of the external controller are byte-identical.
    let (_, lc) = run_to(&external, &dir.path().join("again"));
    assert_eq!(lb, lc);
}

/// A run of `sh -c script` as the controller on the fast ideal setting.
fn failing(script: &str, timeout_ms: u32) -> (serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let mut s = sets(&IDEAL);
    s.push("duration=2".into());
    s.push("controller.kind=external".into());
    s.push(format!("controller.timeout_ms={timeout_ms}"));
    let cmd = serde_json::to_string(&["sh", "-c", script]).unwrap();
    s.push(format!("controller.command={cmd}"));
    let sc = scenario("paper-fig5", &s);
    run_to(&sc, &dir.path().join("o"))
}

fn failure(s: &serde_json::Value) -> &serde_json::Value {
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    &s["controller_failure"]
}

#[test]
fn every_way_an_external_controller_fails_is_reported() {
    let reply = r#"{"w_left": 10.0, "w_right": 10.0}"#;
    // Exits after three replies, with a message on stderr.
    let (s, log) = failing(
        &format!("read h; for i in 1 2 3; do read t; echo '{reply}'; done; echo bye >&2; exit 3"),
        2000,
    );
    let f = failure(&s);
    assert!(f["reason"].as_str().unwrap().contains("exited"), "{f}");
    assert!(f["exit_status"].as_str().unwrap().contains('3'), "{f}");
    assert_eq!(f["stderr_tail"][0], "bye");
    // The rows before the failure are in the log: three answered ticks and the failed one.
    assert_eq!(log.lines().count(), 1 + 4, "{log}");

    // Crashes (killed by a signal).
    let (s, _) = failing("read h; read t; kill -SEGV $$", 2000);
    let f = failure(&s);
    assert!(f["exit_status"].as_str().unwrap().contains("signal"), "{f}");

    // A malformed line: quoted back, cut to 200 characters.
    let long = "x".repeat(300);
    let (s, _) = failing(
        &format!("read h; read t; echo '{{\"w_left\": {long}'"),
        2000,
    );
    let f = failure(&s);
    assert!(
        f["reason"].as_str().unwrap().starts_with("malformed reply"),
        "{f}"
    );
    let line = f["line"].as_str().unwrap();
    assert!(
        line.starts_with("{\"w_left\": xxx") && line.chars().count() <= 203,
        "{line}"
    );

    // NaN (as Python's json.dumps writes it) is not a number.
    let (s, _) = failing(
        r#"read h; read t; echo '{"w_left": NaN, "w_right": 0}'"#,
        2000,
    );
    assert!(failure(&s)["reason"]
        .as_str()
        .unwrap()
        .contains("malformed"));
    // A number that is not finite.
    let (s, _) = failing(
        r#"read h; read t; echo '{"w_left": 1e999, "w_right": 0}'"#,
        2000,
    );
    let r = failure(&s)["reason"].as_str().unwrap().to_string();
    assert!(r.contains("malformed"), "{r}");

    // Misses the timeout: the run ends after it, not after the program's sleep.
    let t0 = std::time::Instant::now();
    let (s, _) = failing("read h; read t; sleep 30", 300);
    assert!(failure(&s)["reason"]
        .as_str()
        .unwrap()
        .contains("timeout_ms = 300"));
    assert!(t0.elapsed().as_secs() < 20);

    // A program that cannot be started is a setup error naming the key.
    let mut s = sets(&IDEAL);
    s.push("controller.kind=external".into());
    s.push("controller.command=[\"/nonexistent/controller\"]".into());
    let sc = scenario("paper-fig5", &s);
    let e = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("controller.command"), "{e}");
}

#[test]
fn an_external_controller_without_a_command_is_refused() {
    let e = Scenario::builtin("paper-fig5", &sets(&["controller.kind=external"])).unwrap_err();
    assert!(e.to_string().contains("controller.command"), "{e}");
    let e = Scenario::builtin(
        "paper-fig5",
        &sets(&["controller.kind=pid", "sensors.model=truth"]),
    )
    .unwrap_err();
    assert!(e.to_string().contains("controller.kind"), "{e}");
    let e = Scenario::builtin("paper-fig5", &sets(&["controller.sensor=4"])).unwrap_err();
    assert!(e.to_string().contains("controller.sensor"), "{e}");
}

/// A floor with a Y fork under sensor 2 of a robot standing at (1, 1) heading north: the stem
/// comes up from the bottom of the image to the fork at the image centre, the branches go
/// up-left and up-right.
fn fork_floor(dir: &Path) -> PathBuf {
    let scale = 0.002; // m per pixel
    let (w, h) = (1000u32, 1000u32); // 2 m x 2 m
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([200, 200, 195]));
    let px = |x: f64, y: f64| ((x / scale), (f64::from(h) - y / scale));
    let seg = |img: &mut image::RgbImage, a: [f64; 2], b: [f64; 2]| {
        let (ax, ay) = px(a[0], a[1]);
        let (bx, by) = px(b[0], b[1]);
        for j in 0..h {
            for i in 0..w {
                let (x, y) = (f64::from(i) + 0.5, f64::from(j) + 0.5);
                let (dx, dy) = (bx - ax, by - ay);
                let t = (((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                let d = (x - ax - t * dx).hypot(y - ay - t * dy);
                if d * scale <= 0.01 {
                    img.put_pixel(i, j, image::Rgb([30, 30, 30]));
                }
            }
        }
    };
    seg(&mut img, [1.0, 0.7], [1.0, 1.0]);
    seg(&mut img, [1.0, 1.0], [0.8, 1.2]);
    seg(&mut img, [1.0, 1.0], [1.2, 1.2]);
    let p = dir.join("fork.png");
    img.save(&p).unwrap();
    p
}

#[test]
fn pixy_calls_from_an_external_controller_reach_the_camera() {
    if !have_python("pixy_calls_from_an_external_controller_reach_the_camera") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let floor = fork_floor(dir.path());
    // Stands still, asks camera 2 for its next turn, and logs camera 2's main vector head.
    // (`set_next_turn`, not `set_default_turn`: as in the firmware, the first turn after the
    // line is acquired goes straight whatever the default turn is.)
    let prog = dir.path().join("turner.py");
    std::fs::write(
        &prog,
        r#"import json, sys
turn = int(sys.argv[1])
sys.stdin.readline()
for line in sys.stdin:
    m = json.loads(line)
    if m["type"] == "end":
        break
    v = m["cameras"][1]["main"]
    log = {"x1": v["x1"] if v else None, "y1": v["y1"] if v else None}
    r = m["results"][1]
    log["result"] = r[0]["result"] if r else None
    print(json.dumps({"w_left": 0.0, "w_right": 0.0,
                      "pixy": [{}, {"set_next_turn": turn}, {}], "log": log}), flush=True)
"#,
    )
    .unwrap();
    let run_turn = |turn: i32| {
        let mut s = sets(&[
            "duration=1",
            "plant.model=kinematic",
            "sensors.model=camera",
            "controller.kind=external",
            "robot.start.x=1.0",
            "robot.start.y=1.0",
            "robot.start.theta_deg=90",
            "floor.size=[2.0, 2.0]",
            "floor.scale=0.002",
            "track.center=[1.0, 1.0]",
            "track.radius=0.5",
        ]);
        s.push(format!("floor.image=\"{}\"", floor.display()));
        s.push(format!(
            "controller.command=[\"python3\", \"{}\", \"{turn}\"]",
            prog.display()
        ));
        let sc = scenario("paper-fig5", &s);
        let (_, log) = run_to(&sc, &dir.path().join(format!("turn{turn}")));
        let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let last: Vec<&str> = log.lines().last().unwrap().split(',').collect();
        let first_result = log
            .lines()
            .skip(2)
            .map(|l| {
                l.split(',')
                    .nth(col("ext_result"))
                    .unwrap_or("")
                    .to_string()
            })
            .find(|c| !c.is_empty());
        (last[col("ext_x1")].parse::<f64>().ok(), first_result)
    };
    let (left, res) = run_turn(90);
    let (right, _) = run_turn(-90);
    // The call was accepted...
    assert_eq!(res.as_deref(), Some("0"));
    // ... and the main vector took the branch it asked for at the fork.
    let (l, r) = (left.expect("a main vector"), right.expect("a main vector"));
    assert!(
        l < 39.0 && r > 39.0,
        "turn 90: head x {l}; turn -90: head x {r}"
    );
}
