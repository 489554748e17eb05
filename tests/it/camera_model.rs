//! The Pixy2 camera model (`sensors.camera`): distortion where the convention puts it, the
//! lens calibration, motion blur and rolling shutter from the chassis' motion, noise,
//! vignetting, the lamp, the 3D mount under braking pitch, and the goldens of the `pixy2`
//! preset. Frames are rendered through `Scene::render_frame` on the golden set-up's floor
//! (floor green 220, line green 20), measured on the raw Bayer frame.

use std::path::{Path, PathBuf};

use crate::render_common::*;
use image::RgbaImage;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use pixytrack::geometry::Pose;
use pixytrack::render::golden::{self, GoldenMode, Tolerance};
use pixytrack::render::sensor::{bayer_channel, lamp_irradiance, CameraPose};
use pixytrack::scene::{flat_chassis, Scene, SensorFrame};
use pixytrack::vision::calib::{self, Distortion};

const W: usize = 632;
const H: usize = 416;

fn open(extra: &[&str]) -> Scene {
    let sc = golden_scenario_with(extra);
    Scene::new(&sc, test_preference()).unwrap_or_else(|e| panic!("{e}"))
}

/// A frame of a scene for a chassis standing at `pose`.
fn still(scene: &mut Scene, pose: &Pose) -> SensorFrame {
    let iso = flat_chassis(pose);
    scene.render_frame(&|_| iso, 1.0, 0).unwrap()
}

fn raw(f: &SensorFrame, cam: usize) -> &[u8] {
    &f.raw.as_ref().expect("a sensor model gives the raw frame")[cam]
}

/// Positions (sensor px, continuous) along `values` (sampled at `coords`) where the profile
/// crosses `level`.
fn crossings(coords: &[f64], values: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..values.len() {
        let (a, b) = (values[k - 1] - level, values[k] - level);
        if (a < 0.0) != (b < 0.0) && a != b {
            out.push(coords[k - 1] + (coords[k] - coords[k - 1]) * a / (a - b));
        }
    }
    out
}

/// The green samples of sensor row `row`: (column centres, values).
fn green_row(raw: &[u8], row: usize) -> (Vec<f64>, Vec<f64>) {
    (0..W)
        .filter(|&c| bayer_channel(c, row) == 1)
        .map(|c| (c as f64 + 0.5, f64::from(raw[row * W + c])))
        .unzip()
}

/// Red and green samples (equal on the grey golden floor without chromatic aberration) of
/// sensor column `col`: (row centres, values).
fn column(raw: &[u8], col: usize) -> (Vec<f64>, Vec<f64>) {
    (0..H)
        .filter(|&r| bayer_channel(col, r) != 2)
        .map(|r| (r as f64 + 0.5, f64::from(raw[r * W + col])))
        .unzip()
}

const MID: f64 = 120.0;

/// The ideal optics through the sensor path (raw frame, no blur, no noise): a k3 of 1e-12
/// moves nothing by more than 1e-12 px at this field of view, but makes the camera no longer
/// the plain pinhole.
const SENSOR_PATH: &str = "sensors.camera.distortion=[0.0,0.0,0.0,0.0,1e-12]";

/// Where the convention puts the edges of the painted band in sensor row `row` of a camera
/// at `pose`: each edge circle (radius R +- w/2) projected through x_n = x / z, the
/// Brown-Conrady model and u = W/2 + f_x x_d, v = H/2 + f_y y_d.
fn predicted_edges(pose: &CameraPose, lens: &Distortion, focal: [f64; 2], row: usize) -> Vec<f64> {
    let c = circle();
    let inv = pose.rotation.inverse();
    let project = |p: [f64; 2]| -> Option<[f64; 2]> {
        let q = inv * (Vector3::new(p[0], p[1], 0.0) - pose.position);
        if q.z <= 0.0 {
            return None;
        }
        let d = lens.distort([q.x / q.z, q.y / q.z]);
        Some([
            W as f64 / 2.0 + focal[0] * d[0],
            H as f64 / 2.0 + focal[1] * d[1],
        ])
    };
    let target = row as f64 + 0.5;
    let mut out = Vec::new();
    for rho in [c.radius - c.line_width / 2.0, c.radius + c.line_width / 2.0] {
        let at = |phi: f64| project([c.center[0] + rho * phi.cos(), c.center[1] + rho * phi.sin()]);
        let n = 20000;
        for k in 0..n {
            let (a, b) = (
                std::f64::consts::TAU * k as f64 / n as f64,
                std::f64::consts::TAU * (k + 1) as f64 / n as f64,
            );
            let (Some(pa), Some(pb)) = (at(a), at(b)) else {
                continue;
            };
            if (pa[1] - target).signum() != (pb[1] - target).signum() {
                let (mut lo, mut hi) = (a, b);
                for _ in 0..60 {
                    let m = 0.5 * (lo + hi);
                    let pm = at(m).expect("between two visible points");
                    if (pm[1] - target).signum() == (pa[1] - target).signum() {
                        lo = m;
                    } else {
                        hi = m;
                    }
                }
                let u = at(lo).expect("visible")[0];
                if (0.0..W as f64).contains(&u) {
                    out.push(u);
                }
            }
        }
    }
    out
}

/// A rendered circle lands where the distortion convention puts it, within 0.5 px, on
/// several rows, for barrel (k1 < 0) and pincushion (k1 > 0); where the distortion moves
/// the edge by more than 2 px from the pinhole position, so a wrong convention would fail.
#[test]
fn distortion_puts_the_circle_where_the_convention_says() {
    // 18 cm inside the circle: the band runs down the image's right part, x_n about 0.4.
    let p = on_circle_pose();
    let pose = Pose::new(
        p.x - 0.18 * p.theta.sin(),
        p.y + 0.18 * p.theta.cos(),
        p.theta,
    );
    let mut worst: f64 = 0.0;
    let mut moved: f64 = 0.0;
    for k in [
        [-0.15, 0.02, 0.0, 0.0, 0.0],
        [0.10, 0.0, 0.001, -0.001, 0.0],
    ] {
        let set = format!("sensors.camera.distortion={k:?}").replace(' ', "");
        let mut scene = open(&[&set]);
        let f = still(&mut scene, &pose);
        let cam = scene.camera_pose(1, &flat_chassis(&pose));
        let focal = scene.sensor_geometry().unwrap().focal;
        let lens = Distortion { k };
        for row in [10usize, 60, 150, 208, 270, 360, 405] {
            let (xs, vs) = green_row(raw(&f, 1), row);
            let seen = crossings(&xs, &vs, MID);
            let want = predicted_edges(&cam, &lens, focal, row);
            let pinhole = predicted_edges(&cam, &Distortion::NONE, focal, row);
            assert_eq!(
                seen.len(),
                want.len(),
                "k {k:?} row {row}: {seen:?} vs {want:?}"
            );
            for (s, w) in seen.iter().zip(&want) {
                worst = worst.max((s - w).abs());
            }
            for (w, p) in want.iter().zip(&pinhole) {
                moved = moved.max((w - p).abs());
            }
        }
    }
    eprintln!(
        "distortion: worst edge error {worst:.3} px; distortion moves edges up to {moved:.1} px"
    );
    assert!(worst < 0.5, "worst edge error {worst} px");
    assert!(
        moved > 2.0,
        "the test poses must show the distortion ({moved} px)"
    );
}

/// The lens calibration returns every grid point to its pinhole position within 0.3 cell,
/// for both presets' lenses; the linear calibration does not (its error at the corners is
/// the distortion).
#[test]
fn lens_calibration_undistorts_grid_points() {
    let fp = rig().footprint;
    for (fov, k) in [
        ([60.0f64, 40.0f64], [-0.06, 0.0, 0.0, 0.0, 0.0]),
        ([80.0, 58.0], [-0.18, 0.03, 0.0, 0.0, 0.0]),
    ] {
        let th = fov.map(|f| (0.5 * f.to_radians()).tan());
        let lens = Distortion { k };
        let fpk = [
            fp[0] / (30f64.to_radians().tan()) * th[0],
            fp[1] / (20f64.to_radians().tan()) * th[1],
        ];
        let (mut worst_lens, mut worst_linear): (f64, f64) = (0.0, 0.0);
        for gx in (0..79).step_by(6) {
            for gy in (0..52).step_by(5) {
                // The floor point at grid point g of the pinhole, seen through the lens.
                let p = calib::grid_to_sensor(f64::from(gx), f64::from(gy), fpk);
                let n = [
                    (2.0 * p[0] / fpk[0] - 1.0) * th[0],
                    (2.0 * p[1] / fpk[1] - 1.0) * th[1],
                ];
                let d = lens.distort(n);
                let g = [
                    (d[0] / th[0] + 1.0) / 2.0 * calib::CELLS_ACROSS - 0.5,
                    (d[1] / th[1] + 1.0) / 2.0 * calib::CELLS_ALONG - 0.5,
                ];
                let back = calib::grid_to_sensor_lens(g[0], g[1], fpk, th, &lens);
                let lin = calib::grid_to_sensor(g[0], g[1], fpk);
                let cell = [fpk[0] / calib::CELLS_ACROSS, fpk[1] / calib::CELLS_ALONG];
                let err = |q: [f64; 2]| ((q[0] - p[0]) / cell[0]).hypot((q[1] - p[1]) / cell[1]);
                worst_lens = worst_lens.max(err(back));
                worst_linear = worst_linear.max(err(lin));
            }
        }
        eprintln!(
            "fov {fov:?}: lens calibration {worst_lens:.2e} cells, linear {worst_linear:.2} cells"
        );
        assert!(worst_lens < 0.3, "{worst_lens}");
        assert!(worst_linear > 0.3, "the lens must matter: {worst_linear}");
    }
}

/// Sensor px per metre on the floor along image y at the centre (pinhole, nominal height).
fn px_per_m_y(scene: &Scene) -> f64 {
    scene.sensor_geometry().unwrap().focal[1] / rig().height
}

/// The line spread of the falling edge in a column profile: the mean and variance (px^2) of
/// the positions weighted by the drop between neighbouring samples, within `half` px of the
/// edge's 50 % point `at`.
fn spread(coords: &[f64], values: &[f64], at: f64, half: f64) -> (f64, f64) {
    let (mut w, mut m, mut m2) = (0.0, 0.0, 0.0);
    for k in 1..values.len() {
        let x = 0.5 * (coords[k - 1] + coords[k]);
        if (x - at).abs() > half {
            continue;
        }
        let d = (values[k - 1] - values[k]).max(0.0);
        w += d;
        m += d * x;
        m2 += d * x * x;
    }
    let mean = m / w;
    (mean, m2 / w - mean * mean)
}

/// Driving straight at 0.5 m/s with a 20 ms exposure smears the line's edge over
/// L = speed * exposure / (metres per pixel) = 12.7 px: the edge's line spread gains the
/// variance of a box of length L, L^2 / 12 (variances add under convolution), so
/// sqrt(12 (var_blurred - var_sharp)) recovers L; its centroid lies where the edge was at
/// mid-exposure, L / 2 back.
#[test]
fn motion_blur_length_is_speed_times_exposure() {
    let (v, exposure) = (0.5, 0.020);
    // South of the circle's bottom, heading north: camera 2 sees the band across the image.
    let start = Pose::new(2.0, 0.93, std::f64::consts::FRAC_PI_2);
    let moving =
        move |t: f64| flat_chassis(&Pose::new(start.x, start.y + v * (t - 1.0), start.theta));
    // Gain 0.5 keeps the brightness of the 10 ms reference exposure.
    let mut blur = open(&[
        "sensors.camera.motion_blur=true",
        "sensors.camera.exposure_ms=20",
        "sensors.camera.gain=0.5",
    ]);
    let mut sharp = open(&[SENSOR_PATH]);
    let b = blur.render_frame(&moving, 1.0, 0).unwrap();
    let s = sharp.render_frame(&moving, 1.0, 0).unwrap();
    let col = 317;
    let (ys, vb) = column(raw(&b, 1), col);
    let (_, vs) = column(raw(&s, 1), col);
    let at = |vals: &[f64]| crossings(&ys, vals, MID)[0];
    let (mean_b, var_b) = spread(&ys, &vb, at(&vb), 12.0);
    let (mean_s, var_s) = spread(&ys, &vs, at(&vs), 12.0);
    let measured = (12.0 * (var_b - var_s)).sqrt();
    let length = v * exposure * px_per_m_y(&blur);
    eprintln!(
        "blur: {} sub-exposures per row; length {measured:.2} px (expected {length:.2}); centroid moved {:.2} px (expected {:.2})",
        b.subexposures[1],
        mean_s - mean_b,
        length / 2.0
    );
    assert!(b.subexposures[1] > 5, "{:?}", b.subexposures);
    assert!((measured - length).abs() < 1.0, "{measured} vs {length}");
    // Earlier the robot was farther back, so the line sat higher in the image.
    assert!(
        ((mean_s - mean_b) - length / 2.0).abs() < 0.5,
        "{mean_s} {mean_b}"
    );
}

/// Turning on the spot at 2 rad/s with a 30 ms readout: camera 1 (0.25 m ahead of the turn
/// centre) sweeps sideways at 0.5 m/s while its image turns. Each row sees the band where a
/// global-shutter frame at that row's own time sees it (within 1 px), and the band leans
/// against the global shutter's frame by the image motion over each row's delay: the column
/// of row r moves by u' tau_r, u' = yaw rate (L f_x / h - y_r f_x / f_y) (lever L, row offset
/// y_r from the centre, tau_r = -readout (1 - r / (rows - 1))), to first order: checked within
/// 15 % between the first and last rows measured.
#[test]
fn rolling_shutter_skew_is_yaw_rate_times_readout() {
    let (w, readout) = (2.0, 0.030);
    let base = on_circle_pose();
    let turning =
        move |t: f64| flat_chassis(&Pose::new(base.x, base.y, base.theta + w * (t - 1.0)));
    let mut rs = open(&["sensors.camera.rolling_shutter_ms=30"]);
    let mut gs = open(&[SENSOR_PATH]);
    let f = rs.render_frame(&turning, 1.0, 0).unwrap();
    let centre = |raw: &[u8], row: usize| {
        let (xs, vs) = green_row(raw, row);
        let c = crossings(&xs, &vs, MID);
        assert_eq!(c.len(), 2, "row {row}: {c:?}");
        0.5 * (c[0] + c[1])
    };
    let end = gs.render_frame(&turning, 1.0, 0).unwrap();
    let focal = rs.sensor_geometry().unwrap().focal;
    let (lever, h) = (rig().lens[0][0], rig().height);
    let rows = [30usize, 120, 208, 300, 385];
    let mut worst: f64 = 0.0;
    let mut shift = Vec::new();
    let mut model = Vec::new();
    for &r in &rows {
        let tau = -readout * (1.0 - r as f64 / (H - 1) as f64);
        let g = gs.render_frame(&turning, 1.0 + tau, 0).unwrap();
        let x = centre(raw(&f, 0), r);
        worst = worst.max((x - centre(raw(&g, 0), r)).abs());
        shift.push(x - centre(raw(&end, 0), r));
        let y = r as f64 + 0.5 - H as f64 / 2.0;
        model.push(w * (lever * focal[0] / h - y * focal[0] / focal[1]) * tau);
    }
    let skew = shift[0] - shift[4];
    let expected = model[0] - model[4];
    eprintln!(
        "rolling shutter: {} sub-exposures; worst row vs its own time {worst:.2} px; shifts {shift:.2?} px (model {model:.2?}); skew {skew:.2} px (model {expected:.2})",
        f.subexposures[0]
    );
    assert!(worst < 1.0, "{worst}");
    // The first-order model leaves out the image's turn over the readout (3.4 degrees) and the
    // band's own slope: measured 11 % above it.
    assert!(
        (skew - expected).abs() < 0.15 * expected.abs(),
        "{skew} vs {expected}"
    );
    assert!(expected.abs() > 5.0, "the test must show a skew");
}

/// A pose whose camera 2 sees only floor.
fn floor_only() -> Pose {
    Pose::new(0.6, 3.4, 0.0)
}

fn greens(raw: &[u8], cols: std::ops::Range<usize>, rows: std::ops::Range<usize>) -> Vec<f64> {
    rows.flat_map(|r| cols.clone().map(move |c| (c, r)))
        .filter(|&(c, r)| bayer_channel(c, r) == 1)
        .map(|(c, r)| f64::from(raw[r * W + c]))
        .collect()
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

/// Over a flat floor the raw green has mean gain * exposure / 10 ms * 220 and standard
/// deviation gain * sqrt(shot^2 S + read^2) (S the signal at gain 1), within 1 % and 3 %;
/// the same seed repeats the frame, another frame index changes it.
#[test]
fn noise_follows_shot_and_read_parameters() {
    let mut scene = open(&[
        "sensors.camera.noise=[0.5,2.0]",
        "sensors.camera.gain=1.2",
        "sensors.camera.exposure_ms=8",
    ]);
    let iso = flat_chassis(&floor_only());
    let f = scene.render_frame(&|_| iso, 1.0, 0).unwrap();
    let g = greens(raw(&f, 1), 0..W, 0..H);
    let (m, sd) = mean_sd(&g);
    let s = 220.0 * 0.8;
    let want_m = 1.2 * s;
    let want_sd = 1.2 * (0.25 * s + 4.0f64).sqrt();
    eprintln!("noise: mean {m:.2} (want {want_m:.2}), sigma {sd:.3} (want {want_sd:.3})");
    assert!((m - want_m).abs() < 0.01 * want_m, "{m}");
    assert!((sd - want_sd).abs() < 0.03 * want_sd, "{sd}");
    let again = scene.render_frame(&|_| iso, 1.0, 0).unwrap();
    assert_eq!(raw(&f, 1), raw(&again, 1));
    let next = scene.render_frame(&|_| iso, 1.0, 1).unwrap();
    assert_ne!(raw(&f, 1), raw(&next, 1));
}

/// Vignetting 0.3: the corner blocks keep 1 - 0.3 (r / r_corner)^2 of the centre's light.
#[test]
fn vignetting_darkens_the_corners() {
    let mut scene = open(&["sensors.camera.vignetting=0.3"]);
    let f = still(&mut scene, &floor_only());
    let r = raw(&f, 1);
    let (centre, _) = mean_sd(&greens(r, W / 2 - 4..W / 2 + 4, H / 2 - 4..H / 2 + 4));
    let (corner, _) = mean_sd(&greens(r, 0..6, 0..6));
    // Corner block centre at (3, 3) px: (r / r_corner)^2 = ((316-3)^2 + (208-3)^2) / (316^2 + 208^2).
    let r2 = ((316.0f64 - 3.0).powi(2) + (208.0f64 - 3.0).powi(2))
        / (316.0f64.powi(2) + 208.0f64.powi(2));
    let want = 1.0 - 0.3 * r2;
    eprintln!(
        "vignetting: corner/centre {:.4} (want {want:.4})",
        corner / centre
    );
    assert!((corner / centre - want).abs() < 0.01);
}

/// The lamp adds the LEDs' light: with the room dimmed to 0.3, the centre gets
/// (0.3 + E_centre) / 0.3 times the light of the lamp-off frame, and the corner falls off as
/// the irradiance model says.
#[test]
fn lamp_lights_the_floor_below() {
    let pose = floor_only();
    let mut off = open(&["sensors.camera.ambient=0.3"]);
    let mut on = open(&["sensors.camera.ambient=0.3", "sensors.camera.lamp=true"]);
    let (a, b) = (still(&mut off, &pose), still(&mut on, &pose));
    let cam = on.camera_pose(1, &flat_chassis(&pose));
    let e_centre = lamp_irradiance(&cam, cam.floor_point([0.0, 0.0]).unwrap());
    let geom = on.sensor_geometry().unwrap();
    let e_corner = lamp_irradiance(&cam, cam.floor_point(geom.ray(3, 3)).unwrap());
    let block = |f: &SensorFrame, c: std::ops::Range<usize>, r: std::ops::Range<usize>| {
        mean_sd(&greens(raw(f, 1), c, r)).0
    };
    let ratio_c = block(&b, W / 2 - 4..W / 2 + 4, H / 2 - 4..H / 2 + 4)
        / block(&a, W / 2 - 4..W / 2 + 4, H / 2 - 4..H / 2 + 4);
    let ratio_k = block(&b, 0..6, 0..6) / block(&a, 0..6, 0..6);
    let want_c = (0.3 + e_centre) / 0.3;
    let want_k = (0.3 + e_corner) / 0.3;
    eprintln!("lamp: E centre {e_centre:.4}, corner {e_corner:.4}; ratios {ratio_c:.4} / {ratio_k:.4} (want {want_c:.4} / {want_k:.4})");
    assert!(e_centre > e_corner && e_centre > 0.05);
    assert!((ratio_c - want_c).abs() < 0.015, "{ratio_c} vs {want_c}");
    assert!((ratio_k - want_k).abs() < 0.02, "{ratio_k} vs {want_k}");
}

/// Braking pitches the chassis nose down; the cameras ride it, so the line moves in the
/// frame. The rapier plant brakes from 1 m/s; at its peak pitch the optical axes tilt back
/// (a mast above the axle leans forward when the nose dips), which moves the footprint
/// back by h tan(pitch), while the lens swings forward about the axle (height a) by
/// (h - a) sin(pitch): the two nearly cancel, to about -a pitch. The band rendered in camera 2
/// moves by that net shift within 1 mm.
#[test]
fn braking_pitch_shifts_the_footprint() {
    let sc = golden_scenario_with(&["plant.model=rapier"]);
    let mut plant = pixytrack::plant::create(&sc).unwrap();
    let wheel = 1.0 / sc.robot.wheel_radius;
    let dt = sc.plant.dt;
    for _ in 0..(1.5 / dt) as usize {
        plant.set_wheel_targets(wheel, wheel);
        plant.step(dt).unwrap();
    }
    let mut best = plant.state().clone();
    for _ in 0..(0.6 / dt) as usize {
        plant.set_wheel_targets(0.0, 0.0);
        plant.step(dt).unwrap();
        if plant.state().pitch > best.pitch {
            best = plant.state().clone();
        }
    }
    let pitch = best.pitch;
    assert!(pitch > 0.005, "braking must pitch the nose down: {pitch}");
    // Render at a pose where camera 2 sees the band across the image: the pitched chassis and
    // the same chassis level.
    let pose = Pose::new(2.0, 0.95, std::f64::consts::FRAC_PI_2);
    let level = flat_chassis(&pose);
    // The plant's own chassis frame (see `PlantState::chassis`) moved to `pose`: rotation
    // Rz(theta) Ry(pitch) Rx(roll) about the axle, the axle midpoint above (x, y).
    let rot = UnitQuaternion::from_euler_angles(best.roll, pitch, pose.theta);
    let a = best.axle_height;
    let ra = rot * Vector3::new(0.0, 0.0, a);
    let pitched =
        Isometry3::from_parts(Translation3::new(pose.x - ra.x, pose.y - ra.y, best.z), rot);
    let mut scene = open(&[SENSOR_PATH]);
    let f_level = scene.render_frame(&|_| level, 1.0, 0).unwrap();
    let f_pitch = scene.render_frame(&|_| pitched, 1.0, 0).unwrap();
    let col = 317;
    let band = |f: &SensorFrame| {
        let (ys, vs) = column(raw(f, 1), col);
        let c = crossings(&ys, &vs, MID);
        assert_eq!(c.len(), 2, "{c:?}");
        0.5 * (c[0] + c[1])
    };
    let (row_level, row_pitch) = (band(&f_level), band(&f_pitch));
    let cam_l = scene.camera_pose(1, &level);
    let cam_p = scene.camera_pose(1, &pitched);
    // The footprint centre (optical axis on the floor) of each mount.
    let fc_l = cam_l.floor_point([0.0, 0.0]).unwrap();
    let fc_p = cam_p.floor_point([0.0, 0.0]).unwrap();
    let fwd = [pose.theta.cos(), pose.theta.sin()];
    let shift = (fc_p[0] - fc_l[0]) * fwd[0] + (fc_p[1] - fc_l[1]) * fwd[1];
    let h = rig().height;
    let lever = cam_l.position.z - a;
    let lens_z = cam_p.position.z;
    let model = lever * pitch.sin() - lens_z * pitch.tan();
    // Measured in the frame: the band moved down the image by the footprint shift (rows are
    // -x_R), at the level camera's scale.
    let measured = (row_pitch - row_level) / px_per_m_y(&scene);
    eprintln!(
        "braking: pitch {pitch:.4} rad, z {:.2e} m; footprint shift {:.2} mm (tilt -h tan(pitch) {:.2} mm, swing {:.2} mm), band moved {:.2} px = {:.2} mm",
        best.z,
        shift * 1e3,
        -h * pitch.tan() * 1e3,
        lever * pitch.sin() * 1e3,
        row_pitch - row_level,
        measured * 1e3
    );
    assert!((shift - model).abs() < 2e-4, "{shift} vs {model}");
    assert!((measured - shift).abs() < 1e-3, "{measured} vs {shift}");
    // The footprint moved back, so the line sits higher in the image.
    assert!(row_pitch < row_level - 1.0, "{row_pitch} vs {row_level}");
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("golden")
}

/// The `pixy2` preset's video views (debayered raw frames with its noise, vignetting,
/// distortion and chromatic aberration) at the golden poses, against `tests/golden/pixy2-*`
/// under the default tolerance. `ideal`'s goldens are checked unchanged by `render_golden`.
#[test]
fn pixy2_golden_frames_match() {
    let mut named: Vec<(String, RgbaImage)> = Vec::new();
    // The default samples the floor directly; `pinhole` keeps the pass-1 raster of earlier
    // versions (its goldens are those versions' frames, unchanged).
    for (sampling, prefix) in [("auto", "pixy2"), ("pinhole", "pixy2-pinhole")] {
        let set = format!("render.camera_sampling={sampling}");
        let mut scene = open(&["sensors.camera.model=pixy2", &set]);
        assert_eq!(scene.samples_floor(), sampling == "auto");
        for (name, pose) in [("start", start_pose()), ("oncircle", on_circle_pose())] {
            let views = scene.render_views(&pose, 0.0, 0).unwrap();
            for (k, v) in views.into_iter().enumerate() {
                named.push((format!("{prefix}-{name}-pixy{}", k + 1), v));
            }
        }
    }
    let set: Vec<(&str, &RgbaImage)> = named.iter().map(|(n, i)| (n.as_str(), i)).collect();
    let outcomes = golden::check_set(
        &set,
        &golden_dir(),
        &Tolerance::default(),
        GoldenMode::from_env(),
    )
    .unwrap();
    let failed: Vec<String> = outcomes
        .iter()
        .filter(|o| !o.passed())
        .map(|o| o.summary())
        .collect();
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

/// Rolling in a turn tilts the mount sideways: positive roll (left side up) leans the mast to
/// the right, so the optical axes turn left and the footprint centre moves left (+y_R) by
/// h tan(roll), less the lens' swing to the right about the axle, (h - a) sin(roll).
#[test]
fn roll_moves_the_footprint_sideways() {
    let scene = open(&[SENSOR_PATH]);
    let pose = on_circle_pose();
    let (roll, a) = (0.02f64, 0.045);
    let rot = UnitQuaternion::from_euler_angles(roll, 0.0, pose.theta);
    let ra = rot * Vector3::new(0.0, 0.0, a);
    let rolled = Isometry3::from_parts(Translation3::new(pose.x - ra.x, pose.y - ra.y, 0.0), rot);
    let level = flat_chassis(&pose);
    let h = rig().height;
    for i in 0..3 {
        let fc_l = scene
            .camera_pose(i, &level)
            .floor_point([0.0, 0.0])
            .unwrap();
        let fc_r = scene
            .camera_pose(i, &rolled)
            .floor_point([0.0, 0.0])
            .unwrap();
        let left = [-pose.theta.sin(), pose.theta.cos()];
        let shift = (fc_r[0] - fc_l[0]) * left[0] + (fc_r[1] - fc_l[1]) * left[1];
        let model = h * roll.tan() - (h - a) * roll.sin();
        assert!(
            (shift - model).abs() < 5e-5,
            "camera {i}: {shift} vs {model}"
        );
    }
}
