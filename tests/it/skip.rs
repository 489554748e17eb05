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
