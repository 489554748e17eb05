//! Obstacles on the floor as rapier colliders: a cable bump crossed at speed, a box that
//! stops the robot (`stuck`), a movable box that is pushed.

use pixytrack::config::{Obstacle, ObstacleShape, Scenario};
use pixytrack::plant::{Plant, RapierPlant};
use pixytrack::run::{run, RunOptions};

fn scenario(sets: &[&str]) -> Scenario {
    let mut all = vec![
        "plant.model=rapier".to_string(),
        "robot.start.theta_deg=0".to_string(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scenario::parse("", "test", &all).expect("valid test scenario")
}

/// A fixed cable across the x axis at (x, y), with a rubber jacket (mu 1 against the tyre's
/// 0.8: 0.9 combined).
fn cable(x: f64, y: f64, diameter: f64) -> Obstacle {
    Obstacle {
        shape: ObstacleShape::Cable,
        center: [x, y],
        size: vec![1.2],
        height: diameter,
        yaw_deg: 90.0,
        color: [20, 20, 20],
        fixed: true,
        mass: None,
        mu: 1.0,
    }
}

#[test]
fn a_cable_crossed_at_half_a_metre_per_second_lifts_and_tilts_the_chassis_where_the_geometry_says()
{
    // A 10 mm cable across the path, 0.5 m ahead; the robot rolls at 0.5 m/s straight over
    // it. Geometry (r = 47 mm wheel, cable radius rc = 5 mm): a wheel touches the cable when
    // its axle is d = sqrt((r + rc)^2 - (r - rc)^2) = 30.7 mm before the cable's axis and
    // leaves it d after, lifting the axle by up to 2 rc = 10 mm over the axis. Its centre
    // then moves on an arc of radius r + rc = 52 mm, which at 0.5 m/s needs a centripetal
    // acceleration v^2 / (r + rc) = 4.8 m/s^2, less than gravity's component along the
    // normal (g cos(phi) >= 7.9 m/s^2 on the arc): the wheel stays on the cable, so it is
    // off the floor for 2 d / v = 0.12 s and never in the air. The casters (ball radius
    // 20 mm) meet it at L = 0.28 m ahead of and behind the axle: the front one tilts the
    // nose up (pitch < 0), the rear one tilts it down (pitch > 0).
    let (r, rc) = (0.047, 0.005);
    let x0 = 1.8;
    let xc = x0 + 0.5;
    let mut sc = scenario(&["motors.start_rolling=true", "floor.mu=0.8"]);
    sc.floor
        .obstacles
        .push(cable(xc, sc.robot.start.y, 2.0 * rc));
    let dt = sc.plant.dt;
    let v = 0.5;
    let w = v / r;
    let mut p = RapierPlant::new(&sc).unwrap();
    p.set_wheel_targets(w, w);
    let mut rows = Vec::new();
    for _ in 0..2200 {
        p.step(dt).unwrap();
        let st = p.state();
        rows.push((st.pose.x, st.z, st.pitch, p.wheels_on_floor()));
    }
    let d = ((r + rc).powi(2) - (r - rc).powi(2)).sqrt();
    if std::env::var("DEBUG_CABLE").is_ok() {
        for (k, row) in rows.iter().enumerate() {
            if (row.0 - xc).abs() < 0.4 && k % 5 == 0 {
                println!("{:.4} {:.5} {:.5} {:?}", row.0 - xc, row.1, row.2, row.3);
            }
        }
    }
    // The wheels meet the cable where the geometry says: z leaves rest height (1 mm) with
    // the axle d before the cable's axis.
    // (From 0.2 m on: the robot starts 1.4 mm high, before its tyres settle.)
    let rise = rows
        .iter()
        .find(|r| r.0 > x0 + 0.2 && r.1 > 1e-3)
        .unwrap()
        .0;
    println!(
        "cable: z rises at x - xc = {:.4} m (geometry {:.4})",
        rise - xc,
        -d
    );
    assert!((rise - (xc - d)).abs() < 0.002, "z rises at {rise}");
    // Height: up to about 2 rc while the axle is over the cable.
    let z_top = rows
        .iter()
        .filter(|r| (r.0 - xc).abs() <= d)
        .map(|r| r.1)
        .fold(f64::MIN, f64::max);
    println!("cable: z max {z_top:.4} m (2 rc = {:.4})", 2.0 * rc);
    assert!(z_top > 1.5 * rc && z_top < 2.5 * rc, "z max {z_top}");
    // And back at rest height once past (the impact sets the chassis bouncing on its tyres
    // and casters for a few centimetres).
    let after: f64 = rows
        .iter()
        .filter(|r| r.0 > xc + d + 0.1 && r.0 < xc + 0.2)
        .map(|r| r.1.abs())
        .fold(0.0, f64::max);
    assert!(after < 2e-3, "z after the cable {after}");
    // Pitch: nose up while the front caster climbs, nose down while the rear one does.
    let l = 0.5 * sc.chassis.size[0] - sc.chassis.caster_radius;
    let pitch_near = |x: f64| {
        rows.iter()
            .filter(|r| (r.0 - x).abs() < 0.03)
            .map(|r| r.2)
            .fold(0.0, |a: f64, b| if b.abs() > a.abs() { b } else { a })
    };
    let (front, rear) = (pitch_near(xc - l), pitch_near(xc + l));
    println!("cable: pitch {front:.4} rad (front caster over), {rear:.4} rad (rear caster over)");
    assert!(front < -0.01, "front caster over the cable: pitch {front}");
    assert!(rear > 0.01, "rear caster over the cable: pitch {rear}");
    // Wheels off the floor: only while the axle is within d of the cable's axis. At a
    // steady 0.5 m/s that would be 2 d / v = 0.12 s; the impact slows the robot (the servo
    // then catches up), so the wheels are off the floor longer than that, and not longer
    // than the axle spends within d (measured: 0.21 s of 0.29 s; the tyres' and the
    // cable's soft contacts let a wheel touch the floor again a few millimetres early).
    let over = rows.iter().filter(|r| (r.0 - xc).abs() < d).count() as f64 * dt;
    for i in 0..2 {
        let off = rows
            .iter()
            .filter(|r| !r.3[i] && (r.0 - xc).abs() < d)
            .count() as f64
            * dt;
        let elsewhere = rows
            .iter()
            .filter(|r| !r.3[i] && (r.0 - xc).abs() >= d)
            .count() as f64
            * dt;
        println!("cable: wheel {i} off the floor elsewhere {elsewhere:.3} s");
        println!(
            "cable: wheel {i} off the floor {off:.3} s, axle within d of the cable {over:.3} s \
             (2 d / v = {:.3} s)",
            2.0 * d / v
        );
        assert!(off >= 2.0 * d / v && off <= over, "wheel {i}: off {off} s");
    }
}

#[test]
fn a_20_mm_cable_stops_the_47_mm_wheels() {
    // Climbing needs the contact on the cable to carry the wheel's load alone: normal N at
    // phi from the vertical, sin(phi) = d / (r + rc), and a friction force F along the
    // tangent with no horizontal resultant, F = N tan(phi). For rc = 10 mm, phi = 49.6 deg
    // and tan(phi) = 1.18, more than the 0.9 friction: the wheels spin against the cable
    // and the robot stays before it, its axle d = 43.4 mm short of the cable's axis.
    let (r, rc) = (0.047, 0.01);
    let xc = 1.8 + 0.5;
    let mut sc = scenario(&["motors.start_rolling=true", "floor.mu=0.8"]);
    sc.floor
        .obstacles
        .push(cable(xc, sc.robot.start.y, 2.0 * rc));
    let w = 0.05 / r;
    let mut p = RapierPlant::new(&sc).unwrap();
    p.set_wheel_targets(w, w);
    p.step_many(sc.plant.dt, 15_000).unwrap();
    let d = ((r + rc).powi(2) - (r - rc).powi(2)).sqrt();
    let x = p.state().pose.x;
    println!(
        "20 mm cable: axle stops at x - xc = {:.4} m (d = {d:.4})",
        x - xc
    );
    assert!((x - (xc - d)).abs() < 0.003, "axle at {x}");
}

#[test]
fn a_box_in_the_path_stops_the_robot_and_the_run_ends_stuck() {
    // A 20 cm high wall across the path of paper-fig5's start (above the chassis' 45 mm
    // ground clearance): the robot drives into it and stays there.
    let mut sc = Scenario::builtin(
        "paper-fig5",
        &["sensors.model=truth".to_string(), "duration=15".to_string()],
    )
    .unwrap();
    sc.floor.obstacles.push(Obstacle {
        shape: ObstacleShape::Box,
        center: [2.6, 0.9],
        size: vec![0.1, 1.6],
        height: 0.2,
        yaw_deg: 0.0,
        color: [120, 60, 40],
        fixed: true,
        mass: None,
        mu: 0.6,
    });
    let r = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap();
    let s = r.summary;
    println!(
        "box: outcome {} after {} ticks, {:?}",
        s.outcome, s.ticks, s.warnings
    );
    assert_eq!(s.outcome, "stuck");
    assert!(s.warnings.iter().any(|w| w.contains("stuck")));
    // It ended early: stuck is detected 3 s after the robot stopped.
    assert!((s.ticks as f64) < 15.0 * 60.0);
    // The same run without the wall is fine.
    sc.floor.obstacles.clear();
    let s = run(&sc, &RunOptions::in_memory(), |_| {}).unwrap().summary;
    assert_eq!(s.outcome, "ok");
}

#[test]
fn a_movable_box_is_pushed() {
    // A 2 kg box (20 x 20 x 15 cm) 0.5 m ahead; the robot drives straight at 0.3 m/s. Its
    // front (0.3 m ahead of the axle) meets the box after (0.5 - 0.1 - 0.3) / 0.3 = 0.33 s,
    // then pushes it: the box moves on by about 0.3 m/s for the rest of the 2 s.
    let mut sc = scenario(&["motors.start_rolling=true"]);
    let (x0, y0) = (sc.robot.start.x, sc.robot.start.y);
    sc.floor.obstacles.push(Obstacle {
        shape: ObstacleShape::Box,
        center: [x0 + 0.5, y0],
        size: vec![0.2, 0.2],
        height: 0.15,
        yaw_deg: 0.0,
        color: [200, 160, 60],
        fixed: false,
        mass: Some(2.0),
        mu: 0.3,
    });
    let w = 0.3 / sc.robot.wheel_radius;
    let mut p = RapierPlant::new(&sc).unwrap();
    p.set_wheel_targets(w, w);
    p.step_many(sc.plant.dt, 2000).unwrap();
    let b = p.obstacle_poses()[0];
    let robot = p.state().pose;
    println!(
        "pushed box: from x = {:.3} to {:.3} m, robot at {:.3} m",
        x0 + 0.5,
        b[0],
        robot.x
    );
    let moved = b[0] - (x0 + 0.5);
    assert!(moved > 0.3 && moved < 0.6, "box moved {moved} m");
    // It stays ahead of the robot's front, on the floor.
    assert!(
        b[0] - robot.x > 0.35 && (b[2] - 0.075).abs() < 0.01,
        "{b:?}"
    );
    // A fixed box does not move, and holds the robot back.
    let mut fixed = sc.clone();
    fixed.floor.obstacles[0].fixed = true;
    fixed.floor.obstacles[0].mass = None;
    let mut p = RapierPlant::new(&fixed).unwrap();
    p.set_wheel_targets(w, w);
    p.step_many(sc.plant.dt, 2000).unwrap();
    assert!((p.obstacle_poses()[0][0] - (x0 + 0.5)).abs() < 1e-5);
    assert!(p.state().pose.x < x0 + 0.5 - 0.35, "{:?}", p.state().pose);
}

#[test]
fn the_overview_draws_obstacles() {
    // A red 30 x 30 cm box beside the robot's start: in the overview its pixels turn from
    // the floor's colour to (lit) red; the robot and the rest of the frame stay as they were.
    let base = crate::render_common::golden_scenario_with(&[]);
    let mut with = base.clone();
    with.floor.obstacles.push(Obstacle {
        shape: ObstacleShape::Box,
        center: [3.0, 3.0],
        size: vec![0.3, 0.3],
        height: 0.2,
        yaw_deg: 30.0,
        color: [220, 30, 30],
        fixed: true,
        mass: None,
        mu: 0.6,
    });
    let pref = crate::render_common::test_preference();
    let pose = pixytrack::geometry::Pose::start_of(&base);
    let frame = |sc: &Scenario| {
        let mut s = pixytrack::scene::Scene::new(sc, pref).unwrap();
        s.render_overview(&pose, 0.0).unwrap()
    };
    let (a, b) = (frame(&base), frame(&with));
    let (w, h) = a.dimensions();
    let diff: Vec<(u32, u32)> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| a.get_pixel(x, y) != b.get_pixel(x, y))
        .collect();
    let changed = diff.len() as f64 / f64::from(w * h);
    let red = diff
        .iter()
        .filter(|&&(x, y)| {
            let p = b.get_pixel(x, y);
            u32::from(p[0]) > 2 * u32::from(p[1]).max(1)
        })
        .count();
    let (x0, x1) = (
        diff.iter().map(|p| p.0).min().unwrap_or(0),
        diff.iter().map(|p| p.0).max().unwrap_or(0),
    );
    let (y0, y1) = (
        diff.iter().map(|p| p.1).min().unwrap_or(0),
        diff.iter().map(|p| p.1).max().unwrap_or(0),
    );
    println!(
        "overview: {changed:.4} of the frame changed, in x {x0}..{x1}, y {y0}..{y1} of {w} x {h}; \
         {red} of {} red",
        diff.len()
    );
    // The box covers 0.09 m^2 of the 16 m^2 floor (0.6 %), a little more with its sides,
    // all on the side of the floor where (3, 3) m is: right of the centre, above it.
    assert!(changed > 0.002 && changed < 0.03, "changed {changed}");
    assert!(
        red as f64 > 0.8 * diff.len() as f64,
        "{red} red of {}",
        diff.len()
    );
    assert!(
        x0 > w / 2 && y1 < h / 2,
        "box drawn at x {x0}..{x1}, y {y0}..{y1}"
    );
}

#[test]
fn the_pixy2_views_draw_obstacles_in_3d() {
    // A red 10 x 10 cm box, 20 cm tall, right under camera 2 of the robot at its start: the
    // camera sees its top face 0.25 m below the lens, so it spans 0.45 / 0.25 = 1.8 times the
    // pixels its footprint painted on the floor would. Without obstacles the views are the
    // earlier frames (the goldens check that). Both scenes take the GPU raster (a CPU adapter
    // would draw the views without obstacles from the floor on the CPU, within tolerance but
    // not byte for byte), so the views that do not see the box are compared exactly.
    let base = crate::render_common::golden_scenario_with(&["render.camera_sampling=pinhole"]);
    let pose = pixytrack::geometry::Pose::start_of(&base);
    let rig = pixytrack::geometry::SensorRig::of(&base);
    let lens = rig.lens_in_world(1, &pose);
    let mut with = base.clone();
    with.floor.obstacles.push(Obstacle {
        shape: ObstacleShape::Box,
        center: [lens[0], lens[1]],
        size: vec![0.1, 0.1],
        height: 0.2,
        yaw_deg: pose.theta.to_degrees(),
        color: [220, 30, 30],
        fixed: true,
        mass: None,
        mu: 0.6,
    });
    let pref = crate::render_common::test_preference();
    let views = |sc: &Scenario| {
        let mut s = pixytrack::scene::Scene::new(sc, pref).unwrap();
        s.render_views(&pose, 0.0, 0).unwrap()
    };
    let (a, b) = (views(&base), views(&with));
    // Cameras 1 and 3 do not see the box (it is under camera 2, 0.25 m from each).
    assert_eq!(a[0], b[0]);
    assert_eq!(a[2], b[2]);
    let img = &b[1];
    let red: Vec<(u32, u32)> = (0..img.height())
        .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = img.get_pixel(x, y);
            u32::from(p[0]) > 2 * u32::from(p[1]).max(1)
        })
        .collect();
    let span = |f: fn(&(u32, u32)) -> u32| {
        let v: Vec<u32> = red.iter().map(f).collect();
        v.iter().max().unwrap_or(&0) - v.iter().min().unwrap_or(&0) + 1
    };
    let (wx, wy) = (span(|p| p.0), span(|p| p.1));
    // Painted on the floor the box would span 0.1 / w * 316 px across and 0.1 / l * 208 px
    // along (footprint w x l = 0.52 x 0.33 m).
    let [w, l] = rig.footprint;
    for (s, fp, n) in [(wx, w, img.width()), (wy, l, img.height())] {
        let floor_px = 0.1 / fp * f64::from(n);
        let top_px = floor_px * 0.45 / 0.25;
        let s = f64::from(s);
        assert!(
            (s - top_px).abs() < 0.1 * top_px,
            "box spans {s} px: its top at 0.25 m from the lens should span {top_px:.1} px (on the floor {floor_px:.1})"
        );
    }
}
