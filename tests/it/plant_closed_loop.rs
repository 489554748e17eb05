//! The rapier plant in the closed loop: against the kinematic plant, determinism, and the
//! shipped scenarios that use it.

use std::path::Path;

use pixytrack::config::Scenario;
use pixytrack::run::{run, RunOptions, RunReport};

fn run_to(sc: &Scenario, dir: &Path) -> RunReport {
    let opts = RunOptions {
        out_dir: Some(dir.to_path_buf()),
        ..RunOptions::with_rows()
    };
    run(sc, &opts, |_| {}).expect("run")
}

/// (t, x, y) of every row of a `log.csv`.
fn read_xy(path: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(path).expect("log.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (it, ix, iy) = (col("t"), col("x"), col("y"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().expect("number");
            [num(it), num(ix), num(iy)]
        })
        .collect()
}

fn scenario_file(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&path, &[]).expect("shipped scenario")
}

#[test]
fn paper_fig5_on_rapier_stays_within_3cm_of_kinematic() {
    // Truth sensing, mu = 1 (high friction), 20 s, both logs written and compared row by
    // row. The robot starts rolling at the first command (`motors.start_rolling`), as the
    // kinematic plant does at t = 0: from rest, the jump of eq (11)'s first command to
    // 0.69 m/s needs infinite acceleration, and any physical limit (traction mu g, or
    // 23 m/s^2 before this chassis rears up on its rear caster) puts the robot centimetres
    // behind; the controller then amplifies that about 12-fold (36 cm after 20 s from rest).
    let dir = tempfile::tempdir().unwrap();
    let kin = Scenario::builtin(
        "paper-fig5",
        &["plant.model=kinematic".into(), "sensors.model=truth".into()],
    )
    .unwrap();
    let rap = Scenario::builtin(
        "paper-fig5",
        &[
            "sensors.model=truth".into(),
            "plant.model=rapier".into(),
            "floor.mu=1.0".into(),
            "motors.start_rolling=true".into(),
        ],
    )
    .unwrap();
    run_to(&kin, &dir.path().join("kinematic"));
    let report = run_to(&rap, &dir.path().join("rapier"));
    let a = read_xy(&dir.path().join("kinematic/log.csv"));
    let b = read_xy(&dir.path().join("rapier/log.csv"));
    assert_eq!(a.len(), b.len());
    assert_eq!(a.len(), 1201, "20 s at 60 Hz");
    let mut max: f64 = 0.0;
    for (p, q) in a.iter().zip(&b) {
        assert_eq!(p[0], q[0], "row times");
        max = max.max((p[1] - q[1]).hypot(p[2] - q[2]));
    }
    assert!(max < 0.03, "max deviation {max} m");
    assert_eq!(report.summary.outcome, "ok");
    assert!(
        report.summary.max_slip < 0.05,
        "slipped: {}",
        report.summary.max_slip
    );
    println!("kinematic vs rapier over 20 s: max deviation {max:.4} m");
}

#[test]
fn two_rapier_runs_give_byte_identical_logs() {
    // The slip patch exercises the contact hook and friction zones; 6 s reach the patch.
    let mut sc = scenario_file("slip-patch");
    sc.duration = 6.0;
    let dir = tempfile::tempdir().unwrap();
    run_to(&sc, &dir.path().join("a"));
    run_to(&sc, &dir.path().join("b"));
    let a = std::fs::read(dir.path().join("a/log.csv")).unwrap();
    let b = std::fs::read(dir.path().join("b/log.csv")).unwrap();
    assert!(a.len() > 1000);
    assert!(a == b, "the two logs differ");
}

#[test]
fn slip_patch_scenario_slides_only_on_the_patch() {
    // paper-fig5 with a mu = 0.1 patch across the circle. At ~1.1 m/s on the 1 m circle the
    // robot needs 1.2 m/s^2 of centripetal force, more than mu g = 0.98 m/s^2 on the patch:
    // it slides sideways there, and nowhere else.
    let sc = scenario_file("slip-patch");
    let r = run(&sc, &RunOptions::with_rows(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "ok");
    let on_patch = |mu: f64| (mu - 0.1).abs() < 1e-6;
    let mut max_on: f64 = 0.0;
    let mut max_off: f64 = 0.0;
    // After the start (the first command's jump slips on any floor).
    for row in r.rows.iter().filter(|r| r.t > 1.0) {
        for i in 0..2 {
            let lat = row.lat_slip[i].abs();
            if on_patch(row.mu[i]) {
                max_on = max_on.max(lat);
            } else if !on_patch(row.mu[1 - i]) {
                max_off = max_off.max(lat);
            }
        }
    }
    assert!(max_on > 0.05, "sideways slip on the patch {max_on} m/s");
    assert!(max_off < 0.01, "sideways slip off the patch {max_off} m/s");
    println!("slip-patch: lateral slip on the patch {max_on:.3} m/s, off it {max_off:.4} m/s");
}

#[test]
fn low_friction_scenario_runs_and_slips_at_the_start() {
    let sc = scenario_file("low-friction");
    assert!(sc.floor.zones.is_empty() && sc.floor.mu == 0.2);
    let r = run(&sc, &RunOptions::with_rows(), |_| {}).unwrap();
    assert_eq!(r.summary.outcome, "ok");
    assert!(r.rows.iter().all(|row| (row.mu[0] - 0.2).abs() < 1e-6));
    // The first command asks for 0.69 m/s at once; traction allows 0.2 g.
    assert!(r.summary.time_slipping > 0.1, "{}", r.summary.time_slipping);
    assert!(r.summary.max_slip > 0.5, "{}", r.summary.max_slip);
}
