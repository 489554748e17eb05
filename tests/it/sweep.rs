//! Sweeps: a sweep run whole and the merge of its shards give the same `sweep.csv` (and
//! plots); a failing run is a row, not an abort.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pixytrack"))
}

const SWEEP: &str = "scenario = \"paper-fig5\"
set = [\"duration=4\", \"sensors.model=geometric\", \"plant.model=kinematic\"]
mode = \"grid\"
plot = [\"controller.gains[0]\", \"robot.start.x\"]
[[param]]
key = \"controller.gains[0]\"
values = [0.01, 0.1, 0.3]
[[param]]
key = \"robot.start.x\"
linspace = [1.7, 2.1, 3]
";

fn run_ok(args: &[&str], cwd: &Path) {
    let out = bin().args(args).current_dir(cwd).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn whole_and_three_merged_shards_are_identical() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), SWEEP).unwrap();
    run_ok(&["sweep", "s.toml", "--out", "whole", "-q"], d);
    for i in 0..3 {
        let shard = format!("{i}/3");
        let out = format!("shard{i}");
        run_ok(
            &["sweep", "s.toml", "--shard", &shard, "--out", &out, "-q"],
            d,
        );
    }
    run_ok(
        &[
            "sweep", "merge", "shard0", "shard1", "shard2", "--out", "merged",
        ],
        d,
    );
    let whole = std::fs::read_to_string(d.join("whole/sweep.csv")).unwrap();
    let merged = std::fs::read_to_string(d.join("merged/sweep.csv")).unwrap();
    assert_eq!(whole, merged);
    // 9 runs + header, sorted by run index.
    let lines: Vec<&str> = whole.lines().collect();
    assert_eq!(lines.len(), 10);
    assert!(lines[0].starts_with("run,controller.gains[0],robot.start.x,outcome,success"));
    for (i, l) in lines[1..].iter().enumerate() {
        assert!(l.starts_with(&format!("{i},")), "{l}");
    }
    // A shard holds only its own runs.
    let s1 = std::fs::read_to_string(d.join("shard1/sweep.csv")).unwrap();
    let idx: Vec<&str> = s1
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(idx, ["1", "4", "7"]);
    for p in ["success_rate.png", "settle_time.png"] {
        let a = std::fs::read(d.join("whole/plots").join(p)).unwrap();
        let b = std::fs::read(d.join("merged/plots").join(p)).unwrap();
        assert_eq!(a, b, "{p}");
    }
    assert!(
        !d.join("shard0/plots").exists(),
        "a partial shard draws no plots"
    );
    // Merging an incomplete set names what is missing.
    let out = bin()
        .args(["sweep", "merge", "shard0", "shard2", "--out", "bad"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("3 of 9 runs are missing"));
}

#[test]
fn a_failing_run_is_a_row() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Starting at the floor's edge, the robot with near-zero gains drives off it: that run
    // ends cleanly as `left_floor` and the sweep goes on. Array values sweep whole arrays.
    // (A floor smaller than the track, the earlier way off it, is refused by check now.)
    let text = "scenario = \"paper-fig5\"\nset = [\"duration=5\", \"plant.model=kinematic\", \"sensors.model=truth\", \"robot.start.x=0.05\", \"robot.start.y=2.0\", \"robot.start.theta_deg=0\"]\n[[param]]\nkey = \"controller.gains\"\nvalues = [[0.01, 0.5, 1.0], [1e-6, 1e-6, 1e-6]]\n";
    std::fs::write(d.join("s.toml"), text).unwrap();
    run_ok(&["sweep", "s.toml", "--out", "o", "-q"], d);
    let csv = std::fs::read_to_string(d.join("o/sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3);
    assert!(
        rows[1].starts_with("0,\"[0.01, 0.5, 1.0]\",ok,"),
        "{}",
        rows[1]
    );
    assert!(
        rows[2].starts_with("1,\"[") && rows[2].contains("]\",left_floor,0,"),
        "{}",
        rows[2]
    );
}

fn run_out(args: &[&str], cwd: &Path) -> std::process::Output {
    bin().args(args).current_dir(cwd).output().unwrap()
}

/// Every run quick: 0.5 s, ideal sensing, kinematic plant.
const QUICK: &str =
    "set = [\"duration=0.5\", \"sensors.model=truth\", \"plant.model=kinematic\"]\n";

#[test]
fn a_run_that_cannot_be_made_is_a_row_not_an_aborted_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Runs 2 and 3 have no zones, so `floor.zones[0].mu` does not exist in them.
    let zones = format!(
        "scenario = \"slip-patch\"\n{QUICK}\
         [[param]]\nkey = \"floor.zones\"\n\
         values = [[{{ shape = \"rect\", center = [3.0, 2.0], size = [1.0, 0.4], mu = 0.1 }}], []]\n\
         [[param]]\nkey = \"floor.zones[0].mu\"\nvalues = [0.2, 0.05]\n"
    );
    // Run 1 has a value the scenario refuses.
    let radius = format!(
        "scenario = \"paper-fig5\"\n{QUICK}[[param]]\nkey = \"track.radius\"\nvalues = [1.0, -1.0]\n"
    );
    for (name, text, bad, msg) in [
        ("zones", zones, &[2usize, 3][..], "floor.zones"),
        ("radius", radius, &[1][..], "track.radius"),
    ] {
        std::fs::write(d.join(format!("{name}.toml")), text).unwrap();
        let out = run_out(&["sweep", &format!("{name}.toml"), "--out", name], d);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{name}: {stderr}");
        assert!(
            stderr.contains(msg),
            "{name}: the failure is reported: {stderr}"
        );
        let csv = std::fs::read_to_string(d.join(name).join("sweep.csv")).unwrap();
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        for (i, row) in rows.iter().enumerate() {
            let outcome = if bad.contains(&i) { "error" } else { "ok" };
            let cells: Vec<&str> = row.split(',').collect();
            assert!(
                cells.contains(&outcome),
                "{name}: run {i} should be {outcome}: {row}"
            );
            if outcome == "error" {
                assert!(
                    row.contains(&format!("run {i}: ")) && row.contains(msg),
                    "{row}"
                );
            }
        }
        assert_eq!(
            rows.len(),
            if name == "zones" { 4 } else { 2 },
            "{name}: {csv}"
        );
    }
    // A malformed sweep file still stops before any run: nothing is written.
    std::fs::write(
        d.join("bad.toml"),
        format!("scenario = \"no-such-scenario\"\n{QUICK}[[param]]\nkey = \"floor.mu\"\nvalues = [0.5]\n"),
    )
    .unwrap();
    let out = run_out(&["sweep", "bad.toml", "--out", "bad"], d);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bad.toml") && stderr.contains("key `scenario`"),
        "{stderr}"
    );
    assert!(!d.join("bad").exists());
}

#[test]
fn jobs_are_capped_at_the_runs_and_zero_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = format!(
        "scenario = \"paper-fig5\"\n{QUICK}[[param]]\nkey = \"robot.start.x\"\nvalues = [1.9, 2.0]\n"
    );
    std::fs::write(d.join("s.toml"), &text).unwrap();
    let out = run_out(&["sweep", "s.toml", "--jobs", "10000", "--out", "o"], d);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("note: --jobs 10000 capped at 2") && stderr.contains("(2 to do)"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("o/sweep.csv"))
            .unwrap()
            .lines()
            .count(),
        3
    );
    // No note when the jobs fit.
    let out = run_out(&["sweep", "s.toml", "--jobs", "2", "--out", "o2"], d);
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("note:"));
    for zero in ["0", "-j0"] {
        let args: Vec<&str> = if zero == "0" {
            vec!["sweep", "s.toml", "--jobs", "0", "--out", "z"]
        } else {
            vec!["sweep", "s.toml", "-j0", "--out", "z"]
        };
        let out = run_out(&args, d);
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("--jobs") && stderr.contains("at least 1"),
            "{stderr}"
        );
        assert!(!d.join("z").exists());
    }
    // The pool really has no more threads than runs.
    let sweep = pixytrack::sweep::Sweep::parse(&text, &d.join("s.toml")).unwrap();
    let workers = pixytrack::sweep::Workers::for_runs(std::num::NonZeroUsize::new(10_000), 2);
    let seen = std::sync::Mutex::new(Vec::new());
    let opts = pixytrack::run::RunOptions::in_memory();
    let rows = pixytrack::sweep::run_indices(&sweep, &[0, 1], &workers, &opts, &|| {
        seen.lock().unwrap().push(rayon::current_num_threads());
    })
    .unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(*seen.lock().unwrap(), vec![2, 2]);
}

#[test]
fn huge_values_are_written_with_an_exponent() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Whatever the runs make of them, the swept values are written as typed, not as
    // 309-digit numbers.
    let text = format!(
        "scenario = \"paper-fig5\"\n{QUICK}[[param]]\nkey = \"controller.gains\"\n\
         values = [[1e308, 0.2, 1.0], [1e-300, 0.2, 1.0]]\n"
    );
    std::fs::write(d.join("s.toml"), text).unwrap();
    run_ok(&["sweep", "s.toml", "--out", "o", "-q"], d);
    let csv = std::fs::read_to_string(d.join("o/sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(
        rows[1].starts_with("0,\"[1e308, 0.2, 1.0]\","),
        "{}",
        rows[1]
    );
    assert!(
        rows[2].starts_with("1,\"[1e-300, 0.2, 1.0]\","),
        "{}",
        rows[2]
    );
    let longest_number = csv
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(
        longest_number <= 17,
        "a {longest_number}-digit number in {csv}"
    );
}

#[test]
fn shipped_sweeps_are_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sweeps");
    let toml_in = |d: &Path| -> Vec<std::path::PathBuf> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect()
    };
    let severity = toml_in(&dir.join("severity"));
    // One severity curve per fault kind of the robustness campaign.
    assert_eq!(severity.len(), 9, "{severity:?}");
    let mut files = toml_in(&dir);
    files.extend(severity);
    files.extend(toml_in(&dir.join("compare")));
    files.sort();
    assert!(files.len() >= 19, "{files:?}");
    for p in files {
        let s = pixytrack::sweep::Sweep::load(&p).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.total >= 2, "{}", p.display());
        // Loading checks only the sweep file; every shipped run must also be one that can
        // be made.
        for i in 0..s.total {
            s.scenario(i)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        }
    }
}

#[test]
fn severity_curves_pool_starts_and_give_the_half_success_point() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The floor shrinks until the robot starting at (1.8, 0.8) drives off it: success 1, 1,
    // then 0 at the smallest floor, for both starts and both groups.
    let text = "scenario = \"paper-fig5\"
set = [\"duration=4\", \"sensors.model=geometric\", \"plant.model=kinematic\"]
success_radius = 1.0
severity = \"floor.size[1]\"
group = \"estimator.heading\"
[[param]]
key = \"floor.size[1]\"
values = [4.0, 3.5, 0.85]
[[param]]
key = \"estimator.heading\"
values = [\"sensor2\", \"circle\"]
[[param]]
key = \"robot.start.theta_deg\"
values = [1.0, 10.0]
";
    std::fs::write(d.join("s.toml"), text).unwrap();
    run_ok(&["sweep", "s.toml", "--out", "o", "-q"], d);
    let csv = std::fs::read_to_string(d.join("o/severity.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "group,severity,runs,successes,success_rate");
    assert_eq!(lines.len(), 7, "{csv}");
    assert_eq!(lines[1], "\"\"\"sensor2\"\"\",4.0,2,2,1");
    assert!(lines[3].ends_with(",0.85,2,0,0"), "{csv}");
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/severity.json")).unwrap()).unwrap();
    // Rate 1 at 3.5 and 0 at 0.85: one half is crossed half way between them.
    let t = js["curves"][0]["below_half_at"].as_f64().unwrap();
    assert!((t - (3.5 + 0.85) / 2.0).abs() < 1e-9, "{js}");
    assert_eq!(js["curves"].as_array().unwrap().len(), 2);
    assert!(d.join("o/plots/severity.png").exists());
    // A severity key that is not swept is refused before any run.
    std::fs::write(
        d.join("bad.toml"),
        text.replace("severity = \"floor.size[1]\"", "severity = \"duration\""),
    )
    .unwrap();
    let out = run_out(&["sweep", "bad.toml", "--out", "b", "-q"], d);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("key `severity`"));
}

/// `sweep` exits 0 when at least one run was made (whatever its outcome) and 2 when none
/// could be.
#[test]
fn a_sweep_of_which_no_run_could_be_made_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (name, values, code) in [("none", "[-1.0, -2.0]", 2), ("one", "[1.0, -1.0]", 0)] {
        std::fs::write(
            d.join(format!("{name}.toml")),
            format!(
                "scenario = \"paper-fig5\"\n{QUICK}[[param]]\nkey = \"track.radius\"\nvalues = {values}\n"
            ),
        )
        .unwrap();
        let out = run_out(&["sweep", &format!("{name}.toml"), "--out", name, "-q"], d);
        assert_eq!(
            out.status.code(),
            Some(code),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // The table is written either way.
        let csv = std::fs::read_to_string(d.join(name).join("sweep.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3, "{csv}");
    }
}

/// `sweep merge` refuses a row out of the sweep's range (naming it, not "0 of 4 runs are
/// missing"), and a `sweep.json` whose values do not fit its table or the sweep.
#[test]
fn merge_refuses_out_of_range_rows_and_tampered_shard_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = format!(
        "scenario = \"paper-fig5\"\n{QUICK}[[param]]\nkey = \"robot.start.x\"\nvalues = [1.8, 1.9, 2.0, 2.1]\n"
    );
    std::fs::write(d.join("s.toml"), text).unwrap();
    for i in 0..2 {
        let shard = format!("{i}/2");
        run_ok(
            &[
                "sweep",
                "s.toml",
                "--shard",
                &shard,
                "--out",
                &format!("s{i}"),
                "-q",
            ],
            d,
        );
    }
    let merge = |a: &str, b: &str| -> String {
        let out = run_out(&["sweep", "merge", a, b, "--out", "m"], d);
        assert!(!out.status.success(), "{a} + {b} merged");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let copy = |name: &str| {
        let to = d.join(name);
        std::fs::create_dir_all(&to).unwrap();
        for f in ["sweep.csv", "sweep.json"] {
            std::fs::copy(d.join("s1").join(f), to.join(f)).unwrap();
        }
        to
    };
    // Shard 1 holds runs 1 and 3: run 1 replaced by a run 7 (4 rows in all, one missing).
    let t = copy("range");
    let csv = std::fs::read_to_string(t.join("sweep.csv")).unwrap();
    let csv = csv.replacen("\n1,", "\n7,", 1);
    std::fs::write(t.join("sweep.csv"), &csv).unwrap();
    let e = merge("s0", "range");
    assert!(
        e.contains("run 7 is out of range: the sweep has 4 runs (0 to 3)"),
        "{e}"
    );
    // A row of another shard.
    let t = copy("foreign");
    let csv = std::fs::read_to_string(t.join("sweep.csv")).unwrap();
    std::fs::write(t.join("sweep.csv"), csv.replacen("\n1,", "\n2,", 1)).unwrap();
    let e = merge("s0", "foreign");
    assert!(e.contains("run 2 is not a run of shard 1/2"), "{e}");
    // Values of sweep.json edited by hand.
    for (name, from, to, want) in [
        (
            "keys",
            "\"robot.start.x\"",
            "\"robot.start.y\"",
            "key `keys`",
        ),
        (
            "sev",
            "\"severity\": null",
            "\"severity\": \"duration\"",
            "key `severity`: `duration` is not a swept key",
        ),
        ("shard", "\"shard\": 1", "\"shard\": 5", "key `shard`"),
        ("total", "\"total\": 4", "\"total\": 0", "key `total`"),
        (
            "interrupted",
            "\"group\": null",
            "\"group\": null, \"interrupted\": 7",
            "key `interrupted`: 7 runs, but sweep.csv holds 0 interrupted rows",
        ),
    ] {
        let t = copy(name);
        let js = std::fs::read_to_string(t.join("sweep.json")).unwrap();
        assert!(js.contains(from), "{js}");
        std::fs::write(t.join("sweep.json"), js.replacen(from, to, 1)).unwrap();
        let e = merge("s0", name);
        assert!(e.contains(want) && e.contains("sweep.json"), "{name}: {e}");
    }
    // The untouched shards still merge.
    run_ok(&["sweep", "merge", "s0", "s1", "--out", "m"], d);
}

/// A metric cell of `sweep.csv` says what the run's `summary.json` says: the same number,
/// or an empty cell where the summary has `null` (on a path track `rms_radius_error`, which
/// is about the circle, was `NaN` in the table and `null` in the summary).
#[test]
fn metric_cells_are_empty_where_the_summary_says_null() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let oval = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/tracks/oval.toml");
    let sets = [
        "duration=1",
        "sensors.model=geometric",
        "plant.model=kinematic",
    ];
    let quoted: Vec<String> = sets.iter().map(|s| format!("\"{s}\"")).collect();
    std::fs::write(
        d.join("s.toml"),
        format!(
            "scenario = {:?}\nset = [{}]\n[[param]]\nkey = \"seed\"\nvalues = [3, 4]\n",
            oval.display().to_string(),
            quoted.join(", ")
        ),
    )
    .unwrap();
    run_ok(&["sweep", "s.toml", "--out", "sw", "-q"], d);
    let mut args = vec!["run".to_string(), oval.display().to_string()];
    for s in sets.iter().chain(&["seed=3"]) {
        args.extend(["--set".to_string(), s.to_string()]);
    }
    args.extend(["--no-video", "--quiet", "--out", "r"].map(String::from));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    run_ok(&args, d);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r/summary.json")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(d.join("sw/sweep.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(row[0], "0", "{csv}");
    let mut nulls = 0;
    for (name, cell) in header.iter().zip(&row) {
        let Some(v) = summary.get(*name) else {
            continue;
        };
        if !v.is_number() && !v.is_null() {
            continue;
        }
        match v.as_f64() {
            None => {
                assert_eq!(*cell, "", "{name}: summary null, cell {cell:?}");
                nulls += 1;
            }
            Some(x) => assert_eq!(cell.parse::<f64>().ok(), Some(x), "{name}: {cell:?}"),
        }
    }
    assert!(
        nulls >= 1,
        "rms_radius_error is null on a path track: {summary}"
    );
}
