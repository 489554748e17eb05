//! SIGINT (Ctrl-C) and SIGTERM (what `timeout`, Slurm and Kubernetes send) end a run
//! cleanly: summary with outcome `interrupted`, plots, a playable video, whole rows, and the
//! exit status a shell gives a process stopped by the signal (130, 143).
#![cfg(unix)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A child process that is killed if the test ends before it does.
struct Run(Option<Child>);

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Starts a long run (kinematic plant, ideal sensing, a GIF video) into `out`.
fn start(out: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args([
            "run",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=geometric",
            "--set",
            "duration=3600",
            "--set",
            "render.overview_resolution=[160,120]",
            "--set",
            "render.video_fps=5",
            "--video-format",
            "gif",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the run has logged a few simulated seconds.
fn wait_for_rows(out: &Path, child: &mut Child) {
    let log = out
        .join(pixytrack::output::folder::STAGING_DIR)
        .join("log.csv");
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&log).map_or(0, |s| s.lines().count());
        if n > 200 {
            return;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended early: {st}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no rows after 120 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn signal(child: &Child, name: &str) {
    let st = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

/// Waits at most 120 s for the child to end.
fn wait(mut run: Run) -> std::process::Output {
    let t0 = Instant::now();
    while run.0.as_mut().unwrap().try_wait().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run did not end within 120 s of the signal"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    run.0.take().unwrap().wait_with_output().unwrap()
}

fn check_outputs(out: &Path) {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["outcome"], "interrupted", "{s}");
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let mut lines = log.lines();
    let columns = lines.next().unwrap().split(',').count();
    let mut rows = 0;
    for l in lines {
        assert_eq!(l.split(',').count(), columns, "a partial row: {l}");
        rows += 1;
    }
    assert!(log.ends_with('\n'));
    assert_eq!(s["ticks"].as_u64().unwrap(), rows);
    for p in ["trajectory", "errors", "wheels", "v_over_w"] {
        image::open(out.join("plots").join(format!("{p}.png"))).unwrap();
    }
    // The video so far decodes to the end.
    let gif = std::fs::File::open(out.join("video.gif")).unwrap();
    let frames = image::AnimationDecoder::into_frames(
        image::codecs::gif::GifDecoder::new(std::io::BufReader::new(gif)).unwrap(),
    )
    .collect_frames()
    .unwrap();
    assert!(!frames.is_empty());
    assert!(!out.join(pixytrack::output::folder::STAGING_DIR).exists());
}

#[test]
fn sigint_and_sigterm_end_a_run_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, code) in [("INT", 130), ("TERM", 143)] {
        let out = tmp.path().join(name);
        let mut run = Run(Some(start(&out)));
        wait_for_rows(&out, run.0.as_mut().unwrap());
        signal(run.0.as_ref().unwrap(), name);
        let o = wait(run);
        assert_eq!(
            o.status.code(),
            Some(code),
            "SIG{name}: {} {}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
        check_outputs(&out);
    }
}

/// A grid of 12 runs of 2000 simulated seconds each (kinematic plant, true errors): a few
/// seconds of work in all, each run a fraction of a second.
const LONG_SWEEP: &str = "scenario = \"paper-fig5\"
set = [\"duration=2000\", \"sensors.model=truth\", \"plant.model=kinematic\"]
[[param]]
key = \"controller.gains[0]\"
values = [0.05, 0.1, 0.2]
[[param]]
key = \"robot.start.x\"
values = [1.8, 1.9, 2.0, 2.1]
";

/// `pixytrack sweep s.toml --out OUT -j 1 -q [extra]` in `dir`, with SIGINT ignored as a
/// background job of a shell inherits it when `ignore_int` is set.
fn start_sweep(dir: &Path, out: &str, ignore_int: bool, extra: &[&str]) -> Child {
    let bin = env!("CARGO_BIN_EXE_pixytrack");
    let mut args = vec!["sweep", "s.toml", "--out", out, "-j", "1", "-q"];
    args.extend_from_slice(extra);
    let mut cmd = if ignore_int {
        let mut c = Command::new("sh");
        c.args(["-c", "trap '' INT; exec \"$0\" \"$@\"", bin]);
        c
    } else {
        Command::new(bin)
    };
    cmd.args(&args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Every file under `dir`, relative to it, with its bytes.
fn files_under(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// The outcome cell of every row of a `sweep.csv` (the keys' values hold no commas here).
fn outcomes(csv: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "outcome").unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().to_string())
        .collect()
}

/// A signal part way through a sweep: the finished runs' rows are kept, the others say
/// `interrupted`, the plots are drawn from what finished, and the exit status is the
/// signal's. `--resume` then makes only the missing runs, and the folder is byte for byte
/// that of a sweep never interrupted. Also with SIGINT inherited as ignored.
#[test]
fn a_signalled_sweep_keeps_its_finished_runs_and_resumes_to_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("s.toml"), LONG_SWEEP).unwrap();
    let whole = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["sweep", "s.toml", "--out", "whole", "-j", "1", "-q"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(whole.status.success(), "{whole:?}");
    let expected = files_under(&d.join("whole"));
    assert!(
        expected.contains_key("plots/success_rate.png"),
        "{expected:?}"
    );
    for (name, ignore_int, code) in [("TERM", false, 143), ("INT", true, 130)] {
        // Signalled when some runs have finished and some not: tried later until it is so
        // (a loaded machine may need longer for the first run).
        let mut delay = Duration::from_millis(600);
        let (out, csv) = loop {
            let out = format!("part-{name}-{}", delay.as_millis());
            let run = Run(Some(start_sweep(d, &out, ignore_int, &[])));
            std::thread::sleep(delay);
            signal(run.0.as_ref().unwrap(), name);
            let o = wait(run);
            let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
            if o.status.success() {
                // The sweep ended before the signal: a faster machine than assumed.
                panic!("SIG{name} came after the sweep's end: {stderr}");
            }
            assert_eq!(
                o.status.code(),
                Some(code),
                "SIG{name}: {}: {stderr}",
                o.status
            );
            assert!(stderr.contains("--resume"), "{stderr}");
            let csv = std::fs::read_to_string(d.join(&out).join("sweep.csv")).unwrap();
            let kinds = outcomes(&csv);
            assert_eq!(kinds.len(), 12, "one row per run: {csv}");
            let finished = kinds.iter().filter(|k| *k == "ok").count();
            let interrupted = kinds.iter().filter(|k| *k == "interrupted").count();
            assert_eq!(finished + interrupted, 12, "{csv}");
            assert!(interrupted > 0, "{csv}");
            if finished > 0 {
                break (out, csv);
            }
            assert!(delay < Duration::from_secs(20), "no run finished: {csv}");
            delay *= 2;
        };
        let dir = d.join(&out);
        let kinds = outcomes(&csv);
        let interrupted = kinds.iter().filter(|k| *k == "interrupted").count();
        // The finished rows are those of the uninterrupted sweep.
        let whole_csv = String::from_utf8(expected["sweep.csv"].clone()).unwrap();
        for (line, kind) in csv.lines().skip(1).zip(&kinds) {
            if kind == "ok" {
                assert!(whole_csv.contains(line), "{line}");
            }
        }
        let info: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap())
                .unwrap();
        assert_eq!(info["interrupted"], interrupted, "{info}");
        assert!(dir.join("plots/success_rate.png").exists());
        // Resumed: only the interrupted runs are made.
        let o = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
            .args(["sweep", "s.toml", "--out", &out, "-j", "1", "--resume"])
            .current_dir(d)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{stderr}");
        assert!(
            stderr.contains(&format!(
                "{} runs finished before, {interrupted} to make",
                12 - interrupted
            )),
            "{stderr}"
        );
        let resumed = files_under(&dir);
        assert_eq!(
            resumed.keys().collect::<Vec<_>>(),
            expected.keys().collect::<Vec<_>>(),
            "SIG{name}"
        );
        for (f, bytes) in &expected {
            assert!(
                resumed[f] == *bytes,
                "SIG{name}: {f} differs from the whole sweep's"
            );
        }
    }
}

/// A path of 20,000 segments packed into a 0.3 m square, seen by the cameras: the set-up
/// (painting the floor, the graphics device, the floor's upload) takes over a second on a
/// 2-core machine (painting alone took 24 s of CPU before the floor was painted in blocks).
fn dense_path_scenario() -> String {
    let n = 20_000;
    let mut path = String::from("M 1 1");
    for i in 1..=n {
        let x = if i % 2 == 1 { 1.3 } else { 1.0 };
        path.push_str(&format!(
            " L {x} {:.6}",
            1.0 + 0.3 * f64::from(i) / f64::from(n)
        ));
    }
    format!(
        "[track]\nshape = \"path\"\nclosed = false\nline_width = 0.02\npath = \"{path}\"\n\
         [sensors]\nmodel = \"camera\"\n[sensors.camera]\nmodel = \"ideal\"\n\
         [plant]\nmodel = \"kinematic\"\n"
    )
}

/// A signal while the floor is being painted (a long set-up step) ends the run at once, as
/// `interrupted`, with its summary and the signal's exit status.
#[test]
fn a_signal_during_set_up_ends_the_run_at_once_with_its_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("dense.toml"), dense_path_scenario()).unwrap();
    let out = d.join("out");
    let child = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["run", "dense.toml", "--no-video", "--quiet", "--out", "out"])
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut run = Run(Some(child));
    // The folder is opened just before the set-up; then the floor is painted.
    let staging = out.join(pixytrack::output::folder::STAGING_DIR);
    let t0 = Instant::now();
    while !staging.exists() {
        assert!(
            run.0.as_mut().unwrap().try_wait().unwrap().is_none(),
            "the run ended early"
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "no output folder");
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Instant::now();
    signal(run.0.as_ref().unwrap(), "TERM");
    let o = wait(run);
    let took = sent.elapsed();
    assert_eq!(
        o.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Noticed within the half second a poll allows; the rest is a loaded machine's slack.
    assert!(
        took < Duration::from_secs(3),
        "ended {took:?} after SIGTERM"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["outcome"], "interrupted", "{s}");
    assert_eq!(s["ticks"], 0, "{s}");
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1, "the header only: {log}");
    assert!(!staging.exists());
}

/// One of the signal masks of `/proc/PID/status` (`SigCgt`: caught, `SigPnd`/`ShdPnd`:
/// pending for the thread / the process), or None once the process is gone.
fn signal_mask(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| {
        let v = l.strip_prefix(field)?.strip_prefix(':')?;
        u64::from_str_radix(v.trim(), 16).ok()
    })
}

/// A second signal ends a sweep at once: the process dies of it (no orderly exit status).
/// The orderly end after the first signal takes only milliseconds, so the two are made to
/// arrive together: the sweep is stopped (SIGSTOP), sent SIGINT and SIGTERM (two signals of
/// one kind would merge into one) and continued; the first handled asks for the orderly
/// end, the second ends the process. A try in which two threads took the two signals at the
/// same instant (both saw no earlier signal: exit 130 or 143) tells nothing and is made
/// again.
#[test]
fn a_second_signal_ends_a_sweep_at_once() {
    use std::os::unix::process::ExitStatusExt;
    if signal_mask(std::process::id(), "SigCgt").is_none() {
        eprintln!("skipped: needs /proc/PID/status (Linux)");
        return;
    }
    let bit = |sig: u32| 1u64 << (sig - 1);
    let both = bit(2) | bit(15);
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("s.toml"), LONG_SWEEP).unwrap();
    let mut orderly = Vec::new();
    for attempt in 0..5 {
        let run = Run(Some(start_sweep(d, &format!("o{attempt}"), false, &[])));
        let pid = run.0.as_ref().unwrap().id();
        let t0 = Instant::now();
        // The handlers are installed once the sweep file is read.
        while signal_mask(pid, "SigCgt").unwrap_or(0) & both != both {
            assert!(t0.elapsed() < Duration::from_secs(60), "no signal handlers");
            std::thread::sleep(Duration::from_millis(5));
        }
        let sent = Instant::now();
        for name in ["STOP", "INT", "TERM", "CONT"] {
            signal(run.0.as_ref().unwrap(), name);
        }
        let o = wait(run);
        let took = sent.elapsed();
        match (o.status.signal(), o.status.code()) {
            (Some(2 | 15), _) => {
                assert!(took < Duration::from_secs(2), "ended {took:?} after it");
                // Nothing was written: the process ended before its orderly end.
                assert!(!d.join(format!("o{attempt}/sweep.csv")).exists());
                return;
            }
            (None, Some(c @ (130 | 143))) => orderly.push(c),
            _ => panic!(
                "unexpected end: {}: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            ),
        }
    }
    panic!("the sweep ended in order after two signals in every try: {orderly:?}");
}
