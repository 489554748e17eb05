//! `kind = "pixy2"`: existing Pixy2 code against the simulated cameras over the Pixy2 packet
//! protocol. The shipped Python line follower (on the drop-in `pixy` module) ends paper-fig5's
//! start as the built-in PID does, runs deterministically, also over pseudo-terminals; every
//! request type round-trips through a real endpoint; malformed packets get error replies;
//! programs that never synchronise or exit end the run with `controller_failed`; the Arduino
//! sketch builds against a user-fetched Pixy2 library and completes a run.

use std::path::{Path, PathBuf};
use std::process::Command;

use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn have_python(test: &str) -> bool {
    let ok = Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        crate::skip::cannot_run(test, "python3 is not installed");
    }
    ok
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

fn line_follow() -> String {
    root().join("python/line_follow.py").display().to_string()
}

/// Drops the PID's two extra log columns (the pixy2 program logs none).
fn without_pid_columns(log: &str) -> String {
    log.lines()
        .map(|l| {
            let cut = l.rmatch_indices(',').nth(1).map(|(i, _)| i).unwrap();
            format!("{}\n", &l[..cut])
        })
        .collect()
}

#[test]
fn the_python_line_follower_drives_as_the_built_in_pid_and_is_deterministic() {
    if !have_python("the_python_line_follower_drives_as_the_built_in_pid_and_is_deterministic") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Rendered cameras with the ideal camera model, the firmware's line program, rapier.
    let base = ["duration=4", "sensors.camera.model=ideal"];
    let mut p = sets(&base);
    p.push("controller.kind=pid".into());
    let pid = Scenario::builtin("paper-fig5", &p).unwrap();
    let mut q = sets(&base);
    q.push("controller.kind=pixy2".into());
    q.push(command(&["python3", &line_follow()]));
    let pixy2 = Scenario::builtin("paper-fig5", &q).unwrap();
    let (sa, la) = run_to(&pid, &dir.path().join("pid"));
    let (sb, lb) = run_to(&pixy2, &dir.path().join("pixy2"));
    assert_eq!(sa["outcome"], "ok");
    assert_eq!(sb["outcome"], sa["outcome"], "{sb}");
    assert_eq!(sb["controller"], "pixy2");
    // The same gains on the same main vectors: the same wheel commands, so the same log
    // apart from the PID's own columns.
    assert_eq!(without_pid_columns(&la), lb);
    let clog = std::fs::read_to_string(dir.path().join("pixy2/controller.log")).unwrap();
    assert!(clog.contains("frame 79 x 52"), "{clog}");
    // Byte-identical again.
    let (_, lc) = run_to(&pixy2, &dir.path().join("again"));
    assert_eq!(lb, lc);
}

/// A run of a Python script as the `pixy2` program on the fast ideal setting; the script
/// finds `pixy` and `motors` on its path.
fn script_run(script: &str, extra: &[&str]) -> (serde_json::Value, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("prog.py");
    let prelude = format!(
        "import sys\nsys.path.insert(0, {:?})\nimport pixy, motors, struct, socket, os, time\n",
        root().join("python").display().to_string()
    );
    std::fs::write(&file, format!("{prelude}{script}")).unwrap();
    let mut s = sets(&[
        "sensors.model=geometric",
        "plant.model=kinematic",
        "duration=0.5",
        "controller.kind=pixy2",
    ]);
    s.extend(extra.iter().map(|x| x.to_string()));
    s.push(command(&["python3", &file.display().to_string()]));
    let sc = Scenario::builtin("paper-fig5", &s).unwrap();
    let (summary, log) = run_to(&sc, &dir.path().join("o"));
    let clog = std::fs::read_to_string(dir.path().join("o/controller.log")).unwrap_or_default();
    (summary, log, clog)
}

#[test]
fn every_request_type_round_trips_through_an_endpoint() {
    if !have_python("every_request_type_round_trips_through_an_endpoint") {
        return;
    }
    let script = r#"
c = pixy.Pixy2(1)
assert c.init() == 0
print("version", c.version["hardware"], c.version["firmwareMajor"], c.version["firmwareType"])
print("resolution", c.get_frame_width(), c.get_frame_height())
print("prog", c.change_prog("line"), c.change_prog("nonesuch"))
print("fps", c.get_fps())
print("lamp", c.set_lamp(1, 0), "servos", c.set_servos(500, 1000), "led", c.set_led(1, 2, 3),
      "brightness", c.set_camera_brightness(50))
# geometric sensing: the calls for the line program (setLamp, the line setters) are not
# offered (error), but answered
print("setters", c.line_set_mode(0), c.line_set_next_turn(90), c.line_set_default_turn(-90),
      c.line_set_vector(1), c.line_reverse_vector())
print("main", c.line_get_main_features(), [(v.m_x0, v.m_y0, v.m_x1, v.m_y1) for v in c.vectors])
t0 = motors.time()
print("busy", c.line_get_all_features(wait=False))
print("all", c.line_get_all_features(), "advanced", motors.time() > t0)
t1 = motors.time()
print("main2", c.line_get_main_features(wait=False), c.line_get_main_features(), motors.time() > t1)
# three cameras, three endpoints
cams = [pixy.Pixy2(i) for i in (1, 2, 3)]
print("cams", [k.init() for k in cams])
t2 = motors.time()
print("sleep", round(motors.sleep(0.1) - t2, 3))
print("wheels", motors.set_wheels(1.0, 1.0) > 0)
sys.stdout.flush()
while True:
    c.line_get_main_features()
    motors.set_wheels(10.0, 10.0)
"#;
    let (s, _, clog) = script_run(script, &[]);
    assert_eq!(s["outcome"], "ok", "{s}\n{clog}");
    for want in [
        "version 8705 3 pixytrack",
        "resolution 79 52",
        "prog 0 -1",
        "fps 60",
        "lamp -1 servos 0 led 0 brightness 0",
        "setters -1 -1 -1 -1 -1",
        "busy -2",
        "all 1 advanced True",
        "main2 -2 1 True",
        "cams [0, 0, 0]",
        "sleep 0.1",
        "wheels True",
    ] {
        assert!(clog.contains(want), "missing {want:?} in\n{clog}");
    }
    // The centre camera (endpoint 1 by default) sees the line: one main vector.
    assert!(clog.lines().any(|l| l.starts_with("main 1 [(")), "{clog}");
}

#[test]
fn malformed_packets_get_error_replies_and_the_link_goes_on() {
    if !have_python("malformed_packets_get_error_replies_and_the_link_goes_on") {
        return;
    }
    let script = r#"
c = pixy.Pixy2(1)
assert c.init() == 0
def raw(data):
    c._write(data)
# a reader for one reply after raw bytes
def one():
    prev = c._read(1)[0]
    while True:
        ch = c._read(1)[0]
        if prev | (ch << 8) == 0xc1af:
            break
        prev = ch
    t, n, cs = struct.unpack("<BBH", c._read(4))
    data = c._read(n)
    assert sum(bytearray(data)) & 0xffff == cs
    return t, struct.unpack("<b", data[:1])[0] if t == 3 else data
# garbage with no sync: no reply; then an unknown type
raw(bytes([1, 2, 3, 0xc1, 0x00, 0xff]) + struct.pack("<HBB", 0xc1ae, 0x77, 0))
print("unknown", one())
# a wrong length
raw(struct.pack("<HBB", 0xc1ae, 0x30, 1) + b"\0")
print("length", one())
# a bad checksum
raw(struct.pack("<HBBH", 0xc1af, 0x0e, 2, 999) + b"ab")
print("checksum", one())
# still working
print("version", c.get_version())
sys.stdout.flush()
while True:
    c.line_get_main_features()
    motors.set_wheels(10.0, 10.0)
"#;
    let (s, _, clog) = script_run(script, &[]);
    assert_eq!(s["outcome"], "ok", "{s}\n{clog}");
    for want in [
        "unknown (3, -4)",
        "length (3, -3)",
        "checksum (3, -3)",
        "version 16",
    ] {
        assert!(clog.contains(want), "missing {want:?} in\n{clog}");
    }
}

#[test]
fn programs_that_never_synchronise_or_exit_fail_the_run() {
    if !have_python("programs_that_never_synchronise_or_exit_fail_the_run") {
        return;
    }
    // Asks for the version forever: never synchronises.
    let (s, log, _) = script_run(
        "c = pixy.Pixy2(1)\nc.init()\nwhile True:\n    c.get_version()\n",
        &[],
    );
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    // 10000 requests, or the wall-clock timeout on a slow machine, whichever comes first.
    assert!(why.contains("synchronis"), "{why}");
    assert_eq!(log.lines().count(), 2, "one failed tick: {log}");
    // Exits after two ticks.
    let (s, _, _) = script_run(
        "motors.set_wheels(1, 1)\nmotors.set_wheels(1, 1)\nprint('bye', file=sys.stderr)\nsys.exit(3)\n",
        &[],
    );
    assert_eq!(s["outcome"], "controller_failed", "{s}");
    let f = &s["controller_failure"];
    assert!(f["reason"].as_str().unwrap().contains("exited"), "{f}");
    assert!(f["exit_status"].as_str().unwrap().contains('3'), "{f}");
    assert_eq!(f["stderr_tail"][0], "bye");
    // A malformed motor line.
    let (s, _, _) = script_run("motors._send({'w_left': 1})\n", &[]);
    let f = &s["controller_failure"];
    assert!(
        f["reason"]
            .as_str()
            .unwrap()
            .contains("malformed motor line"),
        "{f}"
    );
}

#[test]
fn the_line_follower_runs_over_pseudo_terminals() {
    if !have_python("the_line_follower_runs_over_pseudo_terminals") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    for link in ["socket", "pty"] {
        let s = vec![
            "sensors.model=geometric".to_string(),
            "plant.model=kinematic".into(),
            "duration=3".into(),
            "controller.kind=pixy2".into(),
            format!("controller.pixy2_link={link}"),
            command(&["python3", &line_follow()]),
        ];
        let sc = Scenario::builtin("paper-fig5", &s).unwrap();
        runs.push(run_to(&sc, &dir.path().join(link)));
    }
    assert_eq!(runs[0].0["outcome"], "ok", "{}", runs[0].0);
    assert_eq!(runs[1].0["outcome"], "ok", "{}", runs[1].0);
    // The transport does not change the run.
    assert_eq!(runs[0].1, runs[1].1);
}

#[test]
fn the_arduino_sketch_builds_with_the_pixy2_library_and_completes_a_run() {
    let test = "the_arduino_sketch_builds_with_the_pixy2_library_and_completes_a_run";
    let Some(lib) = std::env::var_os("PIXY2_ARDUINO_LIB").filter(|l| !l.is_empty()) else {
        // The Pixy2 library is GPL and fetched by the user: CI does not have it.
        let _ = std::io::Write::write_all(
            &mut std::io::stderr(),
            format!(
                "SKIPPED {test}: PIXY2_ARDUINO_LIB (the Pixy2 Arduino library's folder) is not set\n"
            )
            .as_bytes(),
        );
        return;
    };
    let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
    if Command::new(&cxx).arg("--version").output().is_err() {
        crate::skip::cannot_run(test, "no C++ compiler (CXX or c++)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The Python follower's run, which the sketch (the same arithmetic) must repeat.
    let base = [
        "sensors.model=geometric",
        "plant.model=kinematic",
        "duration=3",
        "controller.kind=pixy2",
    ];
    let mut p = sets(&base);
    p.push(command(&["python3", &line_follow()]));
    let (_, plog) = run_to(
        &Scenario::builtin("paper-fig5", &p).unwrap(),
        &dir.path().join("py"),
    );
    // The library's own SPI link (through the SPI stand-in), then the Link2Sim class.
    for (name, flags) in [("spi", ""), ("link2sim", "-DUSE_LINK2SIM")] {
        let exe = dir.path().join(name);
        let out = Command::new("sh")
            .arg(root().join("examples/arduino/build.sh"))
            .arg(root().join("examples/arduino/line_follow/line_follow.ino"))
            .arg(&exe)
            .arg(&lib)
            .env("CXX", &cxx)
            .env("CXXFLAGS", flags)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: build failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mut s = sets(&base);
        s.push(command(&[&exe.display().to_string()]));
        let sc = Scenario::builtin("paper-fig5", &s).unwrap();
        let run_dir = dir.path().join(format!("{name}-run"));
        let (summary, log) = run_to(&sc, &run_dir);
        assert_eq!(summary["outcome"], "ok", "{name}: {summary}");
        let clog = std::fs::read_to_string(run_dir.join("controller.log")).unwrap();
        assert!(
            clog.contains("line_follow: frame 79 x 52"),
            "{name}: {clog}"
        );
        assert_eq!(log, plog, "{name}");
    }
}

#[test]
fn the_sockets_live_in_a_fresh_private_folder_and_stale_ones_are_removed() {
    use std::os::unix::fs::symlink;
    if !have_python("the_sockets_live_in_a_fresh_private_folder_and_stale_ones_are_removed") {
        return;
    }
    let tmp = std::env::temp_dir();
    // A folder of a simulator that is gone (its pid has exited), one of a live process, a
    // link of the pattern and a folder outside the pattern.
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = gone.id();
    gone.wait().unwrap();
    let live = Command::new("sleep").arg("120").spawn().unwrap();
    let stale = tmp.join(format!("pixytrack-{dead}-stale{}", std::process::id()));
    let kept = tmp.join(format!(
        "pixytrack-{}-live{}",
        live.id(),
        std::process::id()
    ));
    let other = tmp.join(format!("pixytrack-x{}-other", std::process::id()));
    let target = tempfile::tempdir().unwrap();
    std::fs::write(target.path().join("keep"), "x").unwrap();
    let link = tmp.join(format!("pixytrack-{dead}-link{}", std::process::id()));
    for d in [&stale, &kept, &other] {
        std::fs::create_dir_all(d).unwrap();
        std::fs::write(d.join("motors.sock"), "").unwrap();
    }
    let _ = std::fs::remove_file(&link);
    symlink(target.path(), &link).unwrap();
    /// Removes the fixtures and ends the live process however the test ends.
    struct Cleanup(Vec<PathBuf>, PathBuf, std::process::Child);
    impl Drop for Cleanup {
        fn drop(&mut self) {
            let _ = self.2.kill();
            let _ = self.2.wait();
            for d in &self.0 {
                let _ = std::fs::remove_dir_all(d);
            }
            let _ = std::fs::remove_file(&self.1);
        }
    }

    let script = r#"
d = os.path.dirname(os.environ["PIXYTRACK_MOTORS"])
print("dir", d, oct(os.stat(d).st_mode & 0o777), flush=True)
c = pixy.Pixy2(1)
c.init()
while True:
    c.line_get_main_features()
    motors.set_wheels(10.0, 10.0)
"#;
    let _cleanup = Cleanup(
        vec![stale.clone(), kept.clone(), other.clone()],
        link.clone(),
        live,
    );
    let dirs: Vec<String> = (0..2)
        .map(|_| {
            let (s, _, clog) = script_run(script, &[]);
            assert_eq!(s["outcome"], "ok", "{s}\n{clog}");
            let line = clog.lines().find(|l| l.starts_with("dir ")).unwrap();
            let parts: Vec<&str> = line.split(' ').collect();
            assert_eq!(parts[2], "0o700", "{line}");
            let name = Path::new(parts[1]).file_name().unwrap().to_str().unwrap();
            let rest = name.strip_prefix("pixytrack-").unwrap();
            let (pid, random) = rest.split_once('-').unwrap();
            assert_eq!(pid, std::process::id().to_string(), "{name}");
            assert!(random.len() >= 12, "{name}");
            // Removed at the end.
            assert!(!Path::new(parts[1]).exists(), "{line}");
            parts[1].to_string()
        })
        .collect();
    assert_ne!(dirs[0], dirs[1], "a folder was reused");
    let gone_now = !stale.exists();
    let (kept_ok, other_ok) = (kept.exists(), other.exists());
    let link_ok = std::fs::symlink_metadata(&link).is_ok() && target.path().join("keep").exists();
    drop(_cleanup);
    assert!(gone_now, "the stale folder of a dead pid was left");
    assert!(kept_ok, "the folder of a live process was removed");
    assert!(other_ok, "a folder outside the pattern was removed");
    assert!(link_ok, "a link was followed or removed");
}

#[test]
fn too_many_connections_and_long_motor_lines_are_reported_as_such() {
    if !have_python("too_many_connections_and_long_motor_lines_are_reported_as_such") {
        return;
    }
    let (s, _, clog) = script_run(
        r#"
socks = []
for i in range(40):
    k = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    k.connect(os.environ["PIXYTRACK_MOTORS"])
    socks.append(k)
while True:
    motors.set_wheels(10.0, 10.0)
"#,
        &["duration=2"],
    );
    assert_eq!(s["outcome"], "controller_failed", "{s}\n{clog}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(
        why.contains("more than 16 connections") && why.contains("PIXYTRACK_MOTORS"),
        "{why}"
    );

    let (s, _, clog) = script_run(
        r#"
k = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
k.connect(os.environ["PIXYTRACK_MOTORS"])
k.sendall(b'{"w_left": 1, "w_right": 1, "pad": "' + b"x" * 100000 + b'"}\n')
time.sleep(30)
"#,
        &[],
    );
    assert_eq!(s["outcome"], "controller_failed", "{s}\n{clog}");
    let why = s["controller_failure"]["reason"].as_str().unwrap();
    assert!(why.contains("over 65536 bytes"), "{why}");
    assert!(!why.contains("not JSON"), "{why}");
}
