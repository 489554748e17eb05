//! Tests that cannot run on a machine say so where a person reads the test output, and fail
//! under CI, where `.ci/run` installs everything they need (both Mesa software drivers).

use std::io::Write as _;

/// Reports that `test` cannot run here because of `reason`. Under CI (`CI` set) that is a
/// failure; elsewhere the test returns after a `SKIPPED` line written straight to the
/// process's stderr, past the test harness's output capture, so it shows in the summary
/// output of `cargo test`.
pub fn cannot_run(test: &str, reason: &str) {
    if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
        panic!("{test} cannot run on this CI machine: {reason}");
    }
    let _ = writeln!(std::io::stderr().lock(), "SKIPPED {test}: {reason}");
}

/// Whether `python3` runs here (CI installs it); elsewhere `test` says it is skipped.
pub fn have_python(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        cannot_run(test, "python3 is not installed");
    }
    ok
}

/// Live processes whose command line holds `marker` (Linux: read from `/proc`).
pub fn marked_processes(marker: &str) -> Vec<i32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<i32>().ok()) else {
            continue;
        };
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            if String::from_utf8_lossy(&cmd).contains(marker) {
                out.push(pid);
            }
        }
    }
    out
}
