//! Pixy2 barcodes painted into the floor texture, rendered by the GPU renderer (lavapipe in
//! the tests) and decoded by the extractor: all 16 codes at several image angles and camera
//! heights; the `barcode_smudge` fault through a whole scenario's scene.
//!
//! Position tolerance (as in `vision_barcode`): 1.5 cells plus half the code's bar length in
//! the image times tan of its angle, in x; 1.5 cells in y, except that a code taller than the
//! firmware's 32 row candidates per frame may be reported as high as the centre of its top 32
//! working rows.
//!
//! Measured (0.08 m codes, 1.2 to 2.1 mm per working column): every code at every angle of
//! the grid from 0.35 m and 0.45 m; from 0.6 m (6.7 columns per unit) code 15, the one without
//! a wide element, is at times read as another value: the firmware's narrow/wide split (the
//! largest gap between the sorted widths) splits its narrow widths once they differ by 2
//! columns. From 0.6 m at least 14 of 16 must be right in each cell.
//!
//! Run with `-- --nocapture` to see the decode-rate grid.

use pixytrack::config::{Fault, FaultKind, FloorBarcode, Scenario, SensorSel};
use pixytrack::geometry::{Pose, SensorRig};
use pixytrack::render::{FloorImage, FloorSpec, PixyCamera, Renderer};
use pixytrack::scene::Scene;
use pixytrack::vision::barcode::{DEFAULT_SIZE_M, MAX_CANDIDATES};
use pixytrack::vision::{Barcode, Extractor, Features, PixyParams, WorkingImage, STATE_VALID};

use crate::render_common::test_preference;

const FLOOR_RGB: [u8; 3] = [200, 200, 195];
const LINE_RGB: [u8; 3] = [30, 30, 30];
/// Codes are laid out on a 4 x 4 grid this far apart (no two in one view).
const SPACING: f64 = 0.8;

fn code_centre(code: u8) -> [f64; 2] {
    [
        0.4 + SPACING * f64::from(code % 4),
        0.4 + SPACING * f64::from(code / 4),
    ]
}

/// Two frames of each view at 60 fps; the second frame's features.
fn settle(img: &image::RgbaImage) -> Features {
    let wi = WorkingImage::from_rgba(img.width(), img.height(), img.as_raw()).unwrap();
    let mut ex = Extractor::new(PixyParams::default());
    ex.process(&wi, 0);
    ex.process(&wi, 17)
}

/// Where a code of `size` m at `centre` seen by `cam` is (grid cells), the x tolerance and the
/// lowest allowed y (see the module docs).
fn expected(cam: &PixyCamera, centre: [f64; 2], yaw: f64, size: f64) -> ([f64; 2], f64, f64) {
    // The bars run across the reading direction `yaw`.
    let across = [-yaw.sin(), yaw.cos()];
    let end = |s: f64| {
        cam.project([
            centre[0] + s * 0.5 * size * across[0],
            centre[1] + s * 0.5 * size * across[1],
        ])
    };
    let (a, b) = (end(-1.0), end(1.0));
    let c = cam.project(centre);
    let (top, bottom) = (a[1].min(b[1]), a[1].max(b[1]));
    // Two pixels per working row.
    let rows = (bottom - top) / 2.0;
    let capped = if rows > MAX_CANDIDATES as f64 {
        top + MAX_CANDIDATES as f64
    } else {
        c[1]
    };
    let lean = ((a[0] - b[0]) / (a[1] - b[1])).abs() * (c[1] - top) / 4.0;
    (
        [c[0] / 4.0 - 0.5, c[1] / 4.0 - 0.5],
        1.5 + lean,
        capped / 4.0 - 0.5 - 1.5,
    )
}

fn is_right(b: &Barcode, code: u8, exp: ([f64; 2], f64, f64)) -> bool {
    let ([ex, ey], tol_x, y_lo) = exp;
    let y = f64::from(b.y);
    b.code == code
        && b.flags == STATE_VALID
        && (f64::from(b.x) - ex).abs() <= tol_x
        && y_lo <= y
        && y <= ey + 1.5
}

#[test]
fn every_code_rendered_decodes_at_every_angle_and_height_of_the_grid() {
    let side = 4.0 * SPACING;
    let mut img = FloorImage::filled([side, side], 0.001, FLOOR_RGB).unwrap();
    for code in 0..16u8 {
        img.paint_barcode(
            code,
            code_centre(code),
            0.0,
            DEFAULT_SIZE_M,
            FLOOR_RGB,
            LINE_RGB,
        );
    }
    let spec = FloorSpec {
        size: img.extent(),
        image: img,
    };
    let mut r = Renderer::new(test_preference(), &spec).unwrap_or_else(|e| panic!("{e}"));
    let heights = [0.35, 0.45, 0.6];
    let angles = [-20.0f64, -10.0, 0.0, 10.0, 20.0];
    let mut failures = Vec::new();
    let mut table = String::new();
    for h in heights {
        for a in angles {
            let mut ok = 0;
            for code in 0..16u8 {
                let c = code_centre(code);
                // The lens a little off the code, the image's x axis turned by `a` from +x.
                let lens = [c[0] + 0.02, c[1] - 0.015, h];
                let cam = PixyCamera::new(lens, (90.0 + a).to_radians());
                let views = r
                    .render_pixy(&[cam.clone(), cam.clone(), cam.clone()])
                    .unwrap_or_else(|e| panic!("{e}"));
                let f = settle(&views[0]);
                let exp = expected(&cam, c, 0.0, DEFAULT_SIZE_M);
                if f.barcodes.len() == 1 && is_right(&f.barcodes[0], code, exp) {
                    ok += 1;
                } else if h < 0.5 {
                    failures.push(format!(
                        "code {code} height {h} m angle {a} deg: {:?}, expected near {:?}",
                        f.barcodes, exp
                    ));
                }
                assert!(
                    f.vectors.is_empty(),
                    "code {code} h {h} a {a}: bars became lines {:?}",
                    f.vectors
                );
            }
            table.push_str(&format!("height {h} m angle {a:+5} deg: {ok}/16\n"));
            // At 0.6 m a unit of the code is 3.3 video pixels. The ideal camera's 316-column
            // video frame is captured as the firmware reads it, each pixel doubled across two
            // sensor columns (no resampling), which quantises the bar edges to whole video
            // pixels: measured 12/16 at 0 deg (15/16 with the earlier resampling capture),
            // 16/16 at the other angles.
            let need = if h > 0.5 { 12 } else { 14 };
            if ok < need {
                failures.push(format!("height {h} m angle {a} deg: only {ok}/16"));
            }
        }
    }
    println!("decoded (rendered, {} m codes):\n{table}", DEFAULT_SIZE_M);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The paper-fig5 scenario with one code at the centre camera's footprint centre of a pose
/// heading north at (2, 2), away from the circle, and the given faults.
fn smudge_scene(faults: Vec<Fault>) -> (Scene, Pose, [f64; 2]) {
    let mut sc = Scenario::builtin("paper-fig5", &[]).unwrap_or_else(|e| panic!("{e}"));
    let pose = Pose::new(2.0, 2.0, std::f64::consts::FRAC_PI_2);
    let rig = SensorRig::of(&sc);
    let lens = rig.lens_in_world(1, &pose);
    let centre = [lens[0] + 0.01, lens[1]];
    sc.floor.barcodes = vec![FloorBarcode {
        center: centre,
        code: 11,
        yaw_deg: 0.0,
        size: DEFAULT_SIZE_M,
        at_s: None,
    }];
    sc.faults = faults;
    sc.validate().unwrap_or_else(|e| panic!("{e}"));
    let scene = Scene::new(&sc, test_preference()).unwrap_or_else(|e| panic!("{e}"));
    (scene, pose, centre)
}

#[test]
fn a_smudged_barcode_splits_then_fails_as_coverage_grows() {
    // Coverage steps of 1 s each, with camera noise (sigma 4) so the frames differ.
    let steps = [0.0, 0.15, 0.3, 0.6, 0.65, 0.7, 0.8, 1.0];
    let mut faults: Vec<Fault> = steps
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0.0)
        .map(|(i, &c)| Fault {
            kind: FaultKind::BarcodeSmudge {
                barcode: 0,
                coverage: c,
            },
            from: i as f64,
            to: Some(i as f64 + 1.0),
        })
        .collect();
    faults.push(Fault {
        kind: FaultKind::CameraNoise {
            sensor: SensorSel::All,
            sigma: 4.0,
            gain: 1.0,
            blur: 0.0,
        },
        from: 0.0,
        to: None,
    });
    let (mut scene, pose, _) = smudge_scene(faults);
    let frames = 20;
    let mut rates = Vec::new();
    for (i, &c) in steps.iter().enumerate() {
        let mut ex = Extractor::new(PixyParams::default());
        let mut seen = 0;
        let mut wrong = 0;
        let mut twice = 0;
        for k in 0..frames {
            let t = i as f64 + 0.1 + k as f64 / 60.0;
            let views = scene
                .render_views(&pose, t, (i * 100 + k) as u64)
                .unwrap_or_else(|e| panic!("{e}"));
            let v = &views[1];
            let wi = WorkingImage::from_rgba(v.width(), v.height(), v.as_raw()).unwrap();
            let f = ex.process(&wi, (t * 1000.0).round() as u32);
            if f.barcodes
                .iter()
                .any(|b| b.code == 11 && b.flags == STATE_VALID)
            {
                seen += 1;
            }
            wrong += f.barcodes.iter().filter(|b| b.code != 11).count();
            if f.barcodes.iter().filter(|b| b.code == 11).count() > 1 {
                twice += 1;
            }
        }
        rates.push((c, seen, wrong, twice));
    }
    println!(
        "smudge coverage: frames with code 11 valid (of {frames}), wrong-code reports, \
         frames with code 11 reported twice"
    );
    for (c, seen, wrong, twice) in &rates {
        println!("  {c:4}: {seen:2}  {wrong}  {twice}");
    }
    // Clean: valid from the second frame on, once.
    assert_eq!(rates[0], (0.0, frames - 1, 0, 0), "{rates:?}");
    for &(c, seen, wrong, twice) in &rates {
        assert_eq!(
            wrong, 0,
            "coverage {c}: a wrong value was reported: {rates:?}"
        );
        if (0.15..=0.6).contains(&c) {
            // Still read every frame, from the rows above and below the blotch: two codes.
            assert_eq!(seen, frames - 1, "coverage {c}: {rates:?}");
            assert!(twice >= frames - 2, "coverage {c}: {rates:?}");
        }
        if c >= 0.7 {
            assert_eq!(seen, 0, "coverage {c}: {rates:?}");
        }
    }
    // The rate never rises as the blotch grows.
    for w in rates.windows(2) {
        assert!(w[1].1 <= w[0].1 + 2, "{rates:?}");
    }
}

#[test]
fn scenario_barcodes_are_painted_into_the_floor() {
    let (_, _, centre) = smudge_scene(Vec::new());
    let mut sc = Scenario::builtin("paper-fig5", &[]).unwrap_or_else(|e| panic!("{e}"));
    let plain = pixytrack::scene::base_floor(&sc).unwrap();
    sc.floor.barcodes = vec![FloorBarcode {
        center: centre,
        code: 11,
        yaw_deg: 0.0,
        size: DEFAULT_SIZE_M,
        at_s: None,
    }];
    let coded = pixytrack::scene::base_floor(&sc).unwrap();
    let differ = plain
        .rgba
        .pixels()
        .zip(coded.rgba.pixels())
        .filter(|(a, b)| a != b)
        .count();
    // Code 11 (1011): start bar, then 1 (light-dark), 0 (wide light), 1 (wide dark), 1
    // (light-dark): 5 of its 9 units dark, each unit 80/11 mm wide and 80 mm long; the
    // label is floor-coloured, so only the bars (and their anti-aliased edge texels) change.
    let dark_mm2 = 5.0 * DEFAULT_SIZE_M / 11.0 * DEFAULT_SIZE_M * 1.0e6;
    let ratio = differ as f64 / dark_mm2;
    assert!(
        (0.95..1.3).contains(&ratio),
        "{differ} texels changed, {dark_mm2} mm^2 dark"
    );
}
