//! Geometry of the rendered Pixy2 views (rendered through the scene a run uses) against the
//! analytic projection of the circle.
//!
//! The projection here is written out from ARCHITECTURE.md's conventions on purpose, not taken
//! from the library: a pinhole at height h looking straight down, footprint w = 2 h tan 30 deg
//! across image x, l = 2 h tan 20 deg along image y, image x to the right = -y_R, image y down
//! = -x_R.

use crate::render_common::*;
use pixytrack::geometry::Pose;
use pixytrack::render::PixyCamera;

const W: f64 = 316.0;
const H: f64 = 208.0;

/// World point (m in {G}) seen at continuous pixel coordinates (px, py) by a camera whose lens
/// is at `lens` on a robot heading `yaw`.
fn pixel_to_world(lens: [f64; 3], yaw: f64, px: f64, py: f64) -> [f64; 2] {
    let w = 2.0 * lens[2] * 30f64.to_radians().tan();
    let l = 2.0 * lens[2] * 20f64.to_radians().tan();
    let right = (px - W / 2.0) / W * w; // along -y_R
    let down = (py - H / 2.0) / H * l; // along -x_R
    let (xr, yr) = (-down, -right);
    let (s, c) = yaw.sin_cos();
    [lens[0] + c * xr - s * yr, lens[1] + s * xr + c * yr]
}

/// Where along the row through pixel centres y = `py` the circle of radius `r` about the track's centre is
/// crossed, px (both roots, unsorted, if any).
fn row_crossings(cam: &PixyCamera, py: f64, r: f64) -> Vec<f64> {
    let p0 = pixel_to_world(cam.lens, cam.yaw, 0.0, py);
    let p1 = pixel_to_world(cam.lens, cam.yaw, 1.0, py);
    let d = [p1[0] - p0[0], p1[1] - p0[1]];
    let center = circle().center;
    let f = [p0[0] - center[0], p0[1] - center[1]];
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (f[0] * d[0] + f[1] * d[1]);
    let c = f[0] * f[0] + f[1] * f[1] - r * r;
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return vec![];
    }
    let q = disc.sqrt();
    vec![(-b - q) / (2.0 * a), (-b + q) / (2.0 * a)]
}

/// Analytic band edges (left, right) in the row, px, if the whole band lies well inside.
fn analytic_band(cam: &PixyCamera, py: f64) -> Option<(f64, f64)> {
    let c = circle();
    let inner = row_crossings(cam, py, c.radius - c.line_width / 2.0);
    let outer = row_crossings(cam, py, c.radius + c.line_width / 2.0);
    let inside = |v: &f64| *v > 4.0 && *v < W - 4.0;
    let ins: Vec<f64> = inner.into_iter().filter(inside).collect();
    let outs: Vec<f64> = outer.into_iter().filter(inside).collect();
    if ins.len() != 1 || outs.len() != 1 {
        return None;
    }
    let (a, b) = (ins[0], outs[0]);
    Some((a.min(b), a.max(b)))
}

/// Measured dark band of a row of luminances sampled at pixel centres: the 50 % crossings
/// between floor and line levels, interpolated linearly, px. None unless exactly one band.
fn measured_band(row: &[f64], floor: f64, line: f64) -> Option<(f64, f64)> {
    let t = (floor + line) / 2.0;
    let mut edges = Vec::new();
    for i in 1..row.len() {
        let (a, b) = (row[i - 1], row[i]);
        if (a - t) * (b - t) < 0.0 || (b == t && a != t) {
            // Pixel centres at i - 0.5 and i + 0.5.
            edges.push((i as f64 - 0.5) + (a - t) / (a - b));
        }
    }
    if edges.len() == 2 {
        Some((edges[0], edges[1]))
    } else {
        None
    }
}

fn luminance(img: &image::RgbaImage, x: u32, y: u32) -> f64 {
    let p = img.get_pixel(x, y).0;
    (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0
}

/// Checks every usable row of every camera; returns (rows checked, worst centre error px,
/// worst width error px, worst radial width error m).
fn check_pose(name: &str, pose: Pose) -> (usize, f64, f64, f64) {
    let (cams, imgs) = {
        let mut s = scene();
        (
            s.cameras(&pose, 0.0),
            s.render_views(&pose, 0.0, 0).unwrap(),
        )
    };
    let grey = |rgb: [u8; 3]| f64::from(rgb.iter().map(|&v| u32::from(v)).sum::<u32>()) / 3.0;
    let floor = grey(scenario().floor.color);
    let line = grey(scenario().floor.line_color);
    let (center, line_width) = (circle().center, circle().line_width);
    let (mut rows, mut worst_c, mut worst_w, mut worst_r) = (0usize, 0f64, 0f64, 0f64);
    for (k, (cam, img)) in cams.iter().zip(imgs.iter()).enumerate() {
        let mut cam_rows = 0;
        for y in 0..img.height() {
            let py = f64::from(y) + 0.5;
            let Some((a0, a1)) = analytic_band(cam, py) else {
                continue;
            };
            let lum: Vec<f64> = (0..img.width()).map(|x| luminance(img, x, y)).collect();
            let (m0, m1) = measured_band(&lum, floor, line).unwrap_or_else(|| {
                panic!(
                    "{name} camera {}: row {y}: no single dark band (analytic {a0:.2}..{a1:.2})",
                    k + 1
                )
            });
            let dc = ((m0 + m1) / 2.0 - (a0 + a1) / 2.0).abs();
            let dw = ((m1 - m0) - (a1 - a0)).abs();
            // Width in metres: the radial distance between the measured edges.
            let r = |px: f64| {
                let p = pixel_to_world(cam.lens, cam.yaw, px, py);
                (p[0] - center[0]).hypot(p[1] - center[1])
            };
            let dr = ((r(m1) - r(m0)).abs() - line_width).abs();
            assert!(
                dc <= 1.0,
                "{name} camera {}: row {y}: band centre {:.2} px vs analytic {:.2} px",
                k + 1,
                (m0 + m1) / 2.0,
                (a0 + a1) / 2.0
            );
            assert!(
                dw <= 1.0,
                "{name} camera {}: row {y}: band width {:.2} px vs analytic {:.2} px",
                k + 1,
                m1 - m0,
                a1 - a0
            );
            // One pixel along the row is w / 316 m.
            let px_m = 2.0 * cam.lens[2] * 30f64.to_radians().tan() / W;
            assert!(
                dr <= px_m,
                "{name} camera {}: row {y}: line width {:.4} m vs {line_width} m",
                k + 1,
                (r(m1) - r(m0)).abs()
            );
            worst_c = worst_c.max(dc);
            worst_w = worst_w.max(dw);
            worst_r = worst_r.max(dr);
            cam_rows += 1;
        }
        // The band crosses the whole view in these poses: most rows must have been checked.
        assert!(
            cam_rows >= 150,
            "{name} camera {}: only {cam_rows} rows checked",
            k + 1
        );
        rows += cam_rows;
    }
    eprintln!(
        "{name}: {rows} rows, worst centre error {worst_c:.3} px, width error {worst_w:.3} px, \
         radial width error {:.2} mm",
        worst_r * 1000.0
    );
    (rows, worst_c, worst_w, worst_r)
}

#[test]
fn band_on_circle_heading_tangentially() {
    check_pose("on circle", on_circle_pose());
}

#[test]
fn band_5cm_left_of_the_circle() {
    let (rows, ..) = check_pose("5 cm left", left_5cm_pose());
    assert!(rows > 0);
    // Sensor 2 sits 5 cm inside the circle: the line is about 5 cm to its right,
    // 0.05 / (2 h tan 30 / 316) = 30 px right of the image centre.
    let img = &scene().render_views(&left_5cm_pose(), 0.0, 0).unwrap()[1];
    let mid = 104;
    let dark: Vec<f64> = (0..img.width())
        .filter(|&x| img.get_pixel(x, mid).0[0] < 120)
        .map(|x| f64::from(x) + 0.5)
        .collect();
    let centre = dark.iter().sum::<f64>() / dark.len().max(1) as f64;
    let want = 158.0 + 0.05 / (0.9 * 30f64.to_radians().tan() / 316.0);
    assert!(
        !dark.is_empty() && (centre - want).abs() <= 1.0,
        "dark run centred at {centre:.2} px vs {want:.2} px"
    );
}

#[test]
fn band_rotated_20_degrees() {
    check_pose("rotated 20 deg", rotated_pose());
}

#[test]
fn library_projection_matches_the_conventions() {
    // The library's own project/unproject (used by callers) agree with the maths above.
    for cam in cams(rotated_pose()) {
        for (px, py) in [(0.0, 0.0), (316.0, 0.0), (100.5, 50.25), (158.0, 104.0)] {
            let p = pixel_to_world(cam.lens, cam.yaw, px, py);
            let q = cam.unproject([px, py]);
            assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12);
            let back = cam.project(p);
            assert!((back[0] - px).abs() < 1e-9 && (back[1] - py).abs() < 1e-9);
        }
    }
}
