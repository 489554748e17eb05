//! The speed work: `pixytrack bench` output, sweeps on cached per-worker set-up against
//! separate runs, and the optimised extractor against its plain reference.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pixytrack"))
}

#[test]
fn bench_json_has_the_rate_stages_and_peak_memory() {
    let st = bin()
        .args([
            "bench",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=truth",
            "--set",
            "duration=2",
            "--repeat",
            "1",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(v["simulated_s"], 2.0);
    assert_eq!(v["plant"], "kinematic");
    assert!(v["simulated_s_per_wall_s"].as_f64().unwrap() > 0.0);
    assert_eq!(v["ticks"], 121);
    let stages: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(
        stages,
        ["physics", "sensing", "control (SMC)", "other (log, setup)"]
    );
    if std::path::Path::new("/proc/self/status").exists() {
        assert!(v["peak_rss_mib"].as_f64().unwrap() > 1.0);
    }
}

#[test]
fn bench_table_prints_a_nonzero_rate() {
    let st = bin()
        .args([
            "bench",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=truth",
            "--set",
            "duration=1",
            "--repeat",
            "1",
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let text = String::from_utf8_lossy(&st.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("simulated "))
        .expect("rate line");
    let rate = line
        .split("wall: ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap();
    // Two decimals at least: never rounded to a bare integer.
    assert!(rate.contains('.'), "{line}");
    assert!(rate.parse::<f64>().unwrap() > 0.0, "{line}");
    assert!(
        text.contains("peak memory") || !cfg!(target_os = "linux"),
        "{text}"
    );
}

/// Three short full-pipeline runs (rapier, rendered ideal cameras, extractor) that differ in
/// a controller gain.
const CAMERA_SWEEP: &str = "scenario = \"paper-fig5\"
set = [\"duration=0.5\", \"sensors.camera.model=ideal\"]
mode = \"grid\"
[[param]]
key = \"controller.gains[0]\"
values = [0.05, 0.1, 0.3]
";

fn camera_sweep() -> pixytrack::sweep::Sweep {
    pixytrack::sweep::Sweep::parse(CAMERA_SWEEP, std::path::Path::new("speed.toml")).unwrap()
}

/// `log.csv` of run `i` of the camera sweep, run on this thread.
fn log_of(sweep: &pixytrack::sweep::Sweep, i: usize, dir: &std::path::Path) -> String {
    let opts = pixytrack::run::RunOptions {
        out_dir: Some(dir.join(format!("run{i}"))),
        plots: false,
        ..pixytrack::run::RunOptions::in_memory()
    };
    pixytrack::run::run(&sweep.scenario(i).unwrap(), &opts, |_| {}).unwrap();
    std::fs::read_to_string(dir.join(format!("run{i}/log.csv"))).unwrap()
}

#[test]
fn a_sweep_on_one_kept_gpu_device_gives_the_rows_and_logs_of_separate_runs() {
    use pixytrack::sweep::{run_indices, run_one, Workers};
    let sweep = camera_sweep();
    let opts = pixytrack::run::RunOptions::in_memory();
    // Each run on a thread of its own: a fresh GPU device every time.
    let fresh: Vec<_> = (0..3)
        .map(|i| {
            let (s, o) = (&sweep, &opts);
            std::thread::scope(|sc| sc.spawn(move || run_one(s, i, o)).join().unwrap())
        })
        .collect();
    if !fresh[0].error.is_empty() {
        crate::skip::cannot_run(
            "a_sweep_on_one_kept_gpu_device_gives_the_rows_and_logs_of_separate_runs",
            &fresh[0].error,
        );
        return;
    }
    // One worker: runs 1 and 2 reuse the device run 0 opened.
    let workers = Workers::for_runs(std::num::NonZeroUsize::new(1), 3);
    let swept = run_indices(&sweep, &[0, 1, 2], &workers, &opts, &|| {}).unwrap();
    let text = |rows: &[pixytrack::sweep::RunRow]| serde_json::to_string(rows).unwrap();
    assert!(swept.iter().all(|r| r.error.is_empty()), "{}", text(&swept));
    assert_eq!(text(&swept), text(&fresh));
    // The runs differ (the gain matters), so equal rows are not a coincidence.
    assert_ne!(swept[0].rms, swept[2].rms);
    // The logs, byte for byte: runs 0 and 1 on a thread that keeps its device, against each
    // on a fresh one.
    let dir = tempfile::tempdir().unwrap();
    let (kept_dir, fresh_dir) = (dir.path().join("kept"), dir.path().join("fresh"));
    let kept: Vec<String> = std::thread::scope(|sc| {
        sc.spawn(|| {
            pixytrack::render::keep_contexts_on_this_thread();
            let logs = (0..2).map(|i| log_of(&sweep, i, &kept_dir)).collect();
            pixytrack::render::release_kept_contexts();
            logs
        })
        .join()
        .unwrap()
    });
    for (i, k) in kept.iter().enumerate() {
        let f = std::thread::scope(|sc| sc.spawn(|| log_of(&sweep, i, &fresh_dir)).join().unwrap());
        assert!(k.lines().count() > 20);
        assert_eq!(*k, f, "run {i}");
    }
}
