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
    // On a floor of 2 m x 1 m the robot starting at (1.8, 0.8) drives off it: that run ends
    // cleanly as `left_floor` and the sweep goes on. Array values sweep whole arrays.
    let text = "scenario = \"paper-fig5\"\nset = [\"duration=5\"]\n[[param]]\nkey = \"floor.size\"\nvalues = [[4.0, 4.0], [2.0, 1.0]]\n";
    std::fs::write(d.join("s.toml"), text).unwrap();
    run_ok(&["sweep", "s.toml", "--out", "o", "-q"], d);
    let csv = std::fs::read_to_string(d.join("o/sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3);
    assert!(rows[1].starts_with("0,\"[4.0, 4.0]\",ok,"), "{}", rows[1]);
    assert!(
        rows[2].starts_with("1,\"[2.0, 1.0]\",left_floor,0,"),
        "{}",
        rows[2]
    );
}

#[test]
fn shipped_sweeps_are_valid() {
    for f in ["gains-start.toml", "friction-monte-carlo.toml"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/sweeps")
            .join(f);
        let s = pixytrack::sweep::Sweep::load(&p).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.total >= 8);
    }
}
