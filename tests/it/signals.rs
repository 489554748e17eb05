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
