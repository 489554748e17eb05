//! The paper's six scenarios run to completion, and their summary figures are compared with
//! stored reference values, so a regression in the maths fails CI.
//!
//! The runs are forced to the kinematic plant with `truth` and `geometric` sensing (the
//! paper's own simulation, and ideal Pixy2s) so that the reference does not move when the
//! shipped files select richer models. Regenerate with `UPDATE_REFERENCE=1` after a change
//! that is meant to move these numbers, and say why in the commit.
//!
//! Tolerance: 1e-6 on every figure (m, rad, s). The runs are deterministic, so on one build
//! the values are identical; the slack only absorbs libm differences between platforms.

use std::collections::BTreeMap;
use std::path::Path;

use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions};

const TOL: f64 = 1e-6;
const CASES: [&str; 6] = [
    "paper-fig5",
    "paper-fig9",
    "paper-fig10",
    "paper-fig11",
    "paper-inside",
    "paper-far",
];

fn figures(name: &str, sensors: &str, duration: f64) -> BTreeMap<String, f64> {
    let sets = vec![
        format!("sensors.model={sensors}"),
        "plant.model=kinematic".to_string(),
        format!("duration={duration}"),
    ];
    let sc = Scenario::builtin(name, &sets).unwrap();
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    let s = r.summary;
    assert_eq!(s.outcome, "ok", "{name} {sensors}");
    assert_eq!(s.ticks as f64, (duration * 60.0).round() + 1.0);
    let mut m = BTreeMap::new();
    m.insert("settle_time".into(), s.settle_time.unwrap_or(-1.0));
    m.insert("rms_e1".into(), s.rms_e1);
    m.insert("rms_e2".into(), s.rms_e2);
    m.insert("rms_e3".into(), s.rms_e3);
    m.insert("max_abs_e2".into(), s.max_abs_e2);
    m.insert("final_radius_error".into(), s.final_radius_error);
    m.insert("time_line_lost".into(), s.time_line_lost);
    m
}

#[test]
fn paper_scenarios_match_the_reference() {
    let mut got: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    for name in CASES {
        for sensors in ["truth", "geometric"] {
            got.insert(
                format!("{name}/{sensors}/20s"),
                figures(name, sensors, 20.0),
            );
        }
        // The paper's gains converge slowly: 120 s shows when each case does settle.
        got.insert(format!("{name}/truth/120s"), figures(name, "truth", 120.0));
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/paper.json");
    if std::env::var("UPDATE_REFERENCE").as_deref() == Ok("1") {
        let text = serde_json::to_string_pretty(&got).unwrap() + "\n";
        std::fs::write(&path, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (generate it with UPDATE_REFERENCE=1 cargo test --release)",
            path.display()
        )
    });
    let want: BTreeMap<String, BTreeMap<String, f64>> = serde_json::from_str(&text).unwrap();
    assert_eq!(
        want.keys().collect::<Vec<_>>(),
        got.keys().collect::<Vec<_>>()
    );
    let mut bad = Vec::new();
    for (case, w) in &want {
        for (k, wv) in w {
            let gv = got[case][k];
            if (gv - wv).abs() > TOL {
                bad.push(format!("{case} {k}: reference {wv}, now {gv}"));
            }
        }
    }
    assert!(bad.is_empty(), "summary figures moved:\n{}", bad.join("\n"));
}
