//! What a controller's program cannot do to a run: leave processes behind (forks with and
//! without `setsid`, keeping or closing the pipes, `sh -c` wrappers), flood `controller.log`,
//! block the run on a full pipe, hold a run past a stop request, or slip a malformed reply or
//! too many log names through. Each test runs on the fast ideal setting (geometric or truth
//! sensing, the kinematic plant) with tiny durations.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions};

use crate::skip::have_python;

fn python_dir() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("python")
        .display()
        .to_string()
}

/// A marker no other process carries: in the command line of every process a test program
/// starts.
fn marker(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    format!("pixytrack-survivor-{tag}-{}-{nanos}", std::process::id())
}

/// Asserts that no process with `marker` is left (allowing a moment for the kernel to
/// finish the ones being killed), then kills any that are, so a failing test leaves none.
fn assert_no_survivors(marker: &str, what: &str) {
    let t0 = Instant::now();
    let mut left = crate::skip::marked_processes(marker);
    while !left.is_empty() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(50));
        left = crate::skip::marked_processes(marker);
    }
    for p in &left {
        let _ = Command::new("kill")
            .args(["-KILL", &p.to_string()])
            .status();
    }
    assert!(
        left.is_empty(),
        "{what}: processes survived the run: {left:?}"
    );
}

fn sets(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn command(args: &[&str]) -> String {
    format!(
        "controller.command={}",
        serde_json::to_string(args).unwrap()
    )
}

/// Runs into `dir/o`; returns (summary, log.csv, controller.log).
fn run_in(
    sc: &Scenario,
    dir: &Path,
    stop: Option<Arc<AtomicBool>>,
) -> (serde_json::Value, String, String) {
    let out = dir.join("o");
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        plots: false,
        video: None,
        stop,
        ..RunOptions::in_memory()
    };
    run(sc, &opts, |_| {}).unwrap();
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let clog = std::fs::read_to_string(out.join("controller.log")).unwrap_or_default();
    (serde_json::from_str(&summary).unwrap(), log, clog)
}

/// An external controller from a Python script on the ideal setting.
fn external(dir: &Path, script: &str, extra: &[&str]) -> Scenario {
    let file = dir.join("ctl.py");
    std::fs::write(&file, script).unwrap();
    let mut s = sets(&[
        "sensors.model=geometric",
        "plant.model=kinematic",
        "duration=0.5",
        "controller.kind=external",
        "controller.timeout_ms=20000",
    ]);
    s.extend(extra.iter().map(|x| x.to_string()));
    s.push(command(&["python3", &file.display().to_string()]));
    Scenario::builtin("paper-fig5", &s).unwrap()
}

/// A `pixy2` program from a Python script (with the shipped `pixy` and `motors` modules).
fn pixy2(dir: &Path, script: &str, extra: &[&str]) -> Scenario {
    let file = dir.join("prog.py");
    let prelude = format!(
        "import sys\nsys.path.insert(0, {:?})\nimport pixy, motors, struct, socket, os, time, subprocess\n",
        python_dir()
    );
    std::fs::write(&file, format!("{prelude}{script}")).unwrap();
    let mut s = sets(&[
        "sensors.model=geometric",
        "plant.model=kinematic",
        "duration=0.5",
        "controller.kind=pixy2",
        "controller.timeout_ms=20000",
    ]);
    s.extend(extra.iter().map(|x| x.to_string()));
    s.push(command(&["python3", &file.display().to_string()]));
    Scenario::builtin("paper-fig5", &s).unwrap()
}

/// Python that starts, with `M` in each one's command line: a child in the program's group
/// that keeps the pipes, one that leaves with `setsid` and closes them, one that leaves and
/// keeps them, a double-forked `setsid` grandchild whose parent exits at once (re-parented),
/// and an `sh -c` wrapper with a sleeping child.
const FORKS: &str = r#"
M = sys.argv[1]
sleeper = [sys.executable, "-c", "import time\nwhile True: time.sleep(1)", M]
subprocess.Popen(sleeper + ["group-pipes"])
subprocess.Popen(sleeper + ["setsid-closed"], start_new_session=True,
                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
subprocess.Popen(sleeper + ["setsid-pipes"], start_new_session=True)
if os.fork() == 0:
    os.setsid()
    if os.fork() == 0:
        os.execv(sys.executable, sleeper + ["double-fork"])
    os._exit(0)
subprocess.Popen(["sh", "-c", "sleep 1000; : " + M + " sh-wrapper"])
"#;

#[test]
fn controller_processes_never_outlive_the_run() {
    if !have_python("controller_processes_never_outlive_the_run") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // An external controller that forks, then runs to the end (outcome ok) ...
    let m = marker("ext-ok");
    let script = format!(
        "import sys, os, json, subprocess\n{FORKS}\nsys.stdin.readline()\nfor line in sys.stdin:\n    \
         if json.loads(line)['type'] == 'end':\n        break\n    \
         print(json.dumps({{'w_left': 10.0, 'w_right': 10.0}}), flush=True)\n"
    );
    let mut sc = external(dir.path(), &script, &[]);
    sc.controller.command.push(m.clone());
    let (s, _, _) = run_in(&sc, &dir.path().join("a"), None);
    assert_eq!(s["outcome"], "ok", "{s}");
    assert_no_survivors(&m, "external, ok");

    // ... and one that forks and then fails (exits mid-run).
    let m = marker("ext-fail");
    let script = format!(
        "import sys, os, json, subprocess\n{FORKS}\nsys.stdin.readline()\nsys.stdin.readline()\n\
         print(json.dumps({{'w_left': 10.0, 'w_right': 10.0}}), flush=True)\nsys.exit(2)\n"
    );
    let mut sc = external(dir.path(), &script, &[]);
    sc.controller.command.push(m.clone());
    let (s, _, _) = run_in(&sc, &dir.path().join("b"), None);
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    assert_no_survivors(&m, "external, failed");

    // A pixy2 program that forks, then drives to the end.
    let m = marker("pixy2");
    let script = format!(
        "{FORKS}\nc = pixy.Pixy2(1)\nc.init()\nwhile True:\n    c.line_get_main_features()\n    \
         motors.set_wheels(10.0, 10.0)\n"
    );
    let mut sc = pixy2(dir.path(), &script, &[]);
    sc.controller.command.push(m.clone());
    let (s, _, clog) = run_in(&sc, &dir.path().join("c"), None);
    assert_eq!(s["outcome"], "ok", "{s}\n{clog}");
    assert_no_survivors(&m, "pixy2");
}

#[test]
fn a_pixy2_program_whose_child_drives_on_after_it_exited_fails_the_run() {
    if !have_python("a_pixy2_program_whose_child_drives_on_after_it_exited_fails_the_run") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = marker("pixy2-orphan");
    // The program hands the wheels to a child and exits; the child would drive on forever.
    let script = "M = sys.argv[1]\nmotors.set_wheels(10.0, 10.0)\nif os.fork() == 0:\n    \
                  time.sleep(0.1)\n    while True:\n        motors.set_wheels(2.0, 2.0)\n\
                  else:\n    os._exit(0)\n";
    let mut sc = pixy2(dir.path(), script, &["duration=3"]);
    // The child's command line is the parent's: the marker is an argument of both.
    sc.controller.command.push(m.clone());
    let (s, log, _) = run_in(&sc, dir.path(), None);
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(why.contains("exited"), "{why}");
    // It failed where the program exited, not after 3 s of its child's driving.
    assert!(log.lines().count() < 60, "{} rows", log.lines().count());
    assert_no_survivors(&m, "the pixy2 program's child");
}

#[test]
fn controller_log_is_capped_and_the_rest_counted() {
    if !have_python("controller_log_is_capped_and_the_rest_counted") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 1 MB of stderr per message received (hello and each tick): far more than a pipe holds,
    // so a run that stopped draining would block the program.
    let script = r#"import sys, json
chunk = (b"x" * 999 + b"\n") * 1000
sys.stderr.buffer.write(chunk); sys.stderr.flush()
sys.stdin.readline()
for line in sys.stdin:
    if json.loads(line)["type"] == "end":
        break
    sys.stderr.buffer.write(chunk); sys.stderr.flush()
    print(json.dumps({"w_left": 10.0, "w_right": 10.0}), flush=True)
"#;
    let limit = 100_000u64;
    let sc = external(
        dir.path(),
        script,
        &[&format!("controller.log_limit={limit}"), "duration=0.3"],
    );
    let (s, log, clog) = run_in(&sc, dir.path(), None);
    assert_eq!(s["outcome"], "ok", "{s}");
    let ticks = (log.lines().count() - 1) as u64;
    let total = 1_000_000 * (1 + ticks);
    let dropped = s["controller_log_dropped_bytes"].as_u64().unwrap();
    assert_eq!(dropped, total - limit, "{ticks} ticks");
    // The first `limit` bytes, then one line that says what was cut.
    let (kept, note) = clog.split_at(limit as usize);
    assert!(kept.bytes().all(|b| b == b'x' || b == b'\n'));
    assert!(
        note.contains(&format!("limit of {limit} bytes"))
            && note.contains(&format!("{dropped} more bytes")),
        "{note}"
    );
    assert!(note.len() < 400, "{note}");

    // A run without a folder keeps no log, so nothing is counted as cut.
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "ok");
    assert_eq!(r.summary.controller_log_dropped_bytes, 0);

    // Under the limit: nothing is cut, and the summary says 0.
    let sc = external(dir.path(), script, &["duration=0.05"]);
    let (s, _, clog) = run_in(&sc, &dir.path().join("small"), None);
    assert_eq!(s["controller_log_dropped_bytes"], 0, "{s}");
    assert!(!clog.contains("[pixytrack]"));

    // The key is range-checked.
    let e = Scenario::builtin("paper-fig5", &sets(&["controller.log_limit=2e12"])).unwrap_err();
    assert!(e.to_string().contains("controller.log_limit"), "{e}");
    let e = Scenario::builtin("paper-fig5", &sets(&["controller.log_limit=-1"])).unwrap_err();
    assert!(e.to_string().contains("log_limit"), "{e}");
    let e = Scenario::builtin("paper-fig5", &sets(&["controller.log_limit=2199023255552"]))
        .unwrap_err();
    assert!(e.to_string().contains("at most 1099511627776"), "{e}");
}

#[test]
fn a_pixy2_programs_output_is_capped_too() {
    if !have_python("a_pixy2_programs_output_is_capped_too") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = "c = pixy.Pixy2(1)\nc.init()\nwhile True:\n    sys.stdout.write('y' * 9999 + '\\n')\n    \
                  sys.stdout.flush()\n    c.line_get_main_features()\n    motors.set_wheels(10.0, 10.0)\n";
    let sc = pixy2(
        dir.path(),
        script,
        &["controller.log_limit=5000", "duration=0.2"],
    );
    let (s, _, clog) = run_in(&sc, dir.path(), None);
    assert_eq!(s["outcome"], "ok", "{s}");
    let dropped = s["controller_log_dropped_bytes"].as_u64().unwrap();
    assert!(dropped >= 50_000, "{dropped}");
    assert!(clog.len() < 5000 + 400, "{} bytes", clog.len());
    assert!(clog.contains(&format!("{dropped} more bytes")), "{clog}");
}

/// Runs `sc` on a thread, sets the stop flag once `ready` exists (the program is waiting),
/// and returns (summary, seconds from the stop to the end of the run).
fn stopped_run(sc: Scenario, dir: &Path, ready: &Path) -> (serde_json::Value, f64) {
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let (d, st) = (dir.to_path_buf(), stop.clone());
    std::thread::spawn(move || {
        let r = run_in(&sc, &d, Some(st));
        let _ = tx.send(r);
    });
    let t0 = Instant::now();
    while !ready.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the program never got ready"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Well inside the wait (the program has 60 s).
    std::thread::sleep(Duration::from_millis(300));
    let t1 = Instant::now();
    stop.store(true, Ordering::SeqCst);
    let (s, _, _) = rx
        .recv_timeout(Duration::from_secs(40))
        .expect("the run did not end within 40 s of the stop");
    (s, t1.elapsed().as_secs_f64())
}

#[test]
fn a_stop_ends_a_run_that_waits_on_its_controller() {
    if !have_python("a_stop_ends_a_run_that_waits_on_its_controller") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let ready = dir.path().join("ready");
    // An external controller that answers twice, then stops replying (timeout 60 s).
    let script = format!(
        "import sys, json, time\nsys.stdin.readline()\nfor i in range(2):\n    sys.stdin.readline()\n    \
         print(json.dumps({{'w_left': 10.0, 'w_right': 10.0}}), flush=True)\n\
         sys.stdin.readline()\nopen({:?}, 'w').close()\ntime.sleep(1000)\n",
        ready.display().to_string()
    );
    let sc = external(
        dir.path(),
        &script,
        &["controller.timeout_ms=60000", "duration=10"],
    );
    let (s, secs) = stopped_run(sc, &dir.path().join("ext"), &ready);
    assert_eq!(s["outcome"], "interrupted", "{s}");
    assert_eq!(s["ticks"], 2, "{s}");
    // Noticed within the poll (50 ms) plus the program's end (SIGTERM, up to 0.3 s grace):
    // generous here for a loaded machine.
    assert!(secs < 10.0, "{secs} s from the stop to the end");

    // A pixy2 program that never synchronises.
    let ready = dir.path().join("ready2");
    let script = format!(
        "open({:?}, 'w').close()\nc = pixy.Pixy2(1)\nc.init()\nwhile True:\n    time.sleep(0.01)\n",
        ready.display().to_string()
    );
    let sc = pixy2(
        dir.path(),
        &script,
        &["controller.timeout_ms=60000", "duration=10"],
    );
    let (s, secs) = stopped_run(sc, &dir.path().join("pixy2"), &ready);
    assert_eq!(s["outcome"], "interrupted", "{s}");
    assert!(secs < 10.0, "{secs} s from the stop to the end");
}

#[test]
fn sigterm_ends_a_cli_run_that_waits_on_its_controller() {
    if !have_python("sigterm_ends_a_cli_run_that_waits_on_its_controller") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let ready = dir.path().join("ready");
    let script = format!(
        "import sys, json, time\nsys.stdin.readline()\nsys.stdin.readline()\n\
         print(json.dumps({{'w_left': 10.0, 'w_right': 10.0}}), flush=True)\n\
         sys.stdin.readline()\nopen({:?}, 'w').close()\ntime.sleep(1000)\n",
        ready.display().to_string()
    );
    let file = dir.path().join("ctl.py");
    std::fs::write(&file, script).unwrap();
    let out = dir.path().join("o");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args([
            "run",
            "--quiet",
            "--no-video",
            "--set",
            "sensors.model=geometric",
            "--set",
            "plant.model=kinematic",
            "--set",
            "duration=10",
            "--set",
            "controller.kind=external",
            "--set",
            "controller.timeout_ms=60000",
            "--set",
            &command(&["python3", &file.display().to_string()]),
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !ready.exists() {
        if t0.elapsed() > Duration::from_secs(60) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "the program never got ready: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let t1 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t1.elapsed() > Duration::from_secs(40) {
            let _ = child.kill();
            panic!("the run did not end within 40 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["outcome"], "interrupted", "{s}");
}

#[test]
fn log_names_are_capped_at_256() {
    let dir = tempfile::tempdir().unwrap();
    let reply = |n: usize| {
        let names: Vec<String> = (0..n).map(|i| format!("\"n{i}\": {i}")).collect();
        format!(
            "{{\"w_left\": 1, \"w_right\": 1, \"log\": {{{}}}}}",
            names.join(", ")
        )
    };
    let run_sh = |n: usize, sub: &str| {
        let script = format!("read h; while read t; do echo '{}'; done", reply(n));
        let s = sets(&[
            "sensors.model=truth",
            "plant.model=kinematic",
            "duration=0.1",
            "controller.kind=external",
            "controller.timeout_ms=20000",
            &command(&["sh", "-c", &script]),
        ]);
        let sc = Scenario::builtin("paper-fig5", &s).unwrap();
        run_in(&sc, &dir.path().join(sub), None)
    };
    let (s, log, _) = run_sh(256, "ok");
    assert_eq!(s["outcome"], "ok", "{s}");
    let header = log.lines().next().unwrap();
    assert_eq!(header.matches(",ext_n").count(), 256);
    let (s, _, _) = run_sh(257, "over");
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(why.contains("257 names; at most 256"), "{why}");
}

#[test]
fn replies_and_timeouts_are_taken_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let run_sh = |script: &str, timeout_ms: &str, sub: &str| {
        let s = sets(&[
            "sensors.model=truth",
            "plant.model=kinematic",
            "duration=1",
            "controller.kind=external",
            &format!("controller.timeout_ms={timeout_ms}"),
            &command(&["sh", "-c", script]),
        ]);
        let sc = Scenario::builtin("paper-fig5", &s).unwrap();
        let t0 = Instant::now();
        let r = run_in(&sc, &dir.path().join(sub), None);
        (r.0, t0.elapsed())
    };
    // A JSON array is not a reply (it used to fill w_left, w_right by position).
    let (s, _) = run_sh(
        "read h; while read t; do echo '[1, 2]'; done",
        "20000",
        "array",
    );
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(why.contains("not a JSON object"), "{why}");

    // A timeout under 1 ms is refused, naming the key.
    for t in ["1e-9", "0.5"] {
        let e = Scenario::builtin(
            "paper-fig5",
            &sets(&[&format!("controller.timeout_ms={t}")]),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("controller.timeout_ms") && e.contains("at least 1 ms"),
            "{e}"
        );
    }
    // A fractional timeout is reported as written.
    let (s, _) = run_sh(
        "read h; read t; echo '{\"w_left\": 1, \"w_right\": 1}'; sleep 30",
        "250.5",
        "frac",
    );
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(why.contains("timeout_ms = 250.5 ms"), "{why}");

    // A program that closes its stdout but keeps running is not reported as exited.
    let (s, took) = run_sh("read h; exec 1>&-; sleep 30", "20000", "closed");
    let f = &s["controller_failure"];
    let why = f["reason"].as_str().unwrap();
    assert!(
        why.contains("closed its output") && !why.contains("exited"),
        "{why}"
    );
    assert!(f["exit_status"].is_null(), "{f}");
    assert!(took < Duration::from_secs(25), "{took:?}");
}

#[test]
fn a_program_that_does_not_read_its_input_cannot_block_the_run() {
    // It replies at once to everything, without ever reading: after a few ticks the pipe to
    // it is full. The run must end (with the timeout), not block on the write.
    let dir = tempfile::tempdir().unwrap();
    let s = sets(&[
        "sensors.model=geometric",
        "plant.model=kinematic",
        "duration=600",
        "controller.kind=external",
        "controller.timeout_ms=500",
        &command(&[
            "sh",
            "-c",
            "while true; do echo '{\"w_left\": 1, \"w_right\": 1}'; done",
        ]),
    ]);
    let sc = Scenario::builtin("paper-fig5", &s).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let d = dir.path().to_path_buf();
    std::thread::spawn(move || {
        let _ = tx.send(run_in(&sc, &d, None));
    });
    let (s, _, _) = rx
        .recv_timeout(Duration::from_secs(120))
        .expect("the run blocked on a full pipe");
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(why.contains("did not read its input"), "{why}");
}

#[test]
fn check_refuses_a_controller_program_that_cannot_run_as_run_would() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let cli = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_pixytrack"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let script = dir.path().join("ctl.sh");
    std::fs::write(
        &script,
        "#!/bin/sh\nread h\nwhile read t; do echo '{\"w_left\": 1, \"w_right\": 1}'; done\n",
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o644)).unwrap();
    for (kind, program, why) in [
        ("external", "./missing.py", "does not exist"),
        ("external", "./ctl.sh", "is not executable"),
        ("pixy2", "./ctl.sh", "is not executable"),
        (
            "external",
            "no-such-program-pixytrack",
            "not a program on PATH",
        ),
    ] {
        let file = dir.path().join(format!("{kind}.toml"));
        std::fs::write(
            &file,
            format!(
                "duration = 0.1\n[sensors]\nmodel = \"geometric\"\n[plant]\nmodel = \"kinematic\"\n\
                 [controller]\nkind = \"{kind}\"\ncommand = [\"{program}\"]\n"
            ),
        )
        .unwrap();
        let f = file.display().to_string();
        for cmd in [
            vec!["check", f.as_str()],
            vec!["run", f.as_str(), "--no-video", "--quiet", "--out", "o"],
        ] {
            let o = cli(&cmd);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{cmd:?} {program}: accepted");
            assert!(
                err.contains(&format!("{kind}.toml"))
                    && err.contains("controller.command")
                    && err.contains(why),
                "{cmd:?} {program}: {err}"
            );
        }
    }
    // Once executable, both accept it.
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let file = dir.path().join("ok.toml");
    std::fs::write(
        &file,
        "duration = 0.1\n[sensors]\nmodel = \"geometric\"\n[plant]\nmodel = \"kinematic\"\n\
         [controller]\nkind = \"external\"\ncommand = [\"./ctl.sh\"]\n",
    )
    .unwrap();
    let o = cli(&["check", &file.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
