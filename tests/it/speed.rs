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
