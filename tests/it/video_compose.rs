//! Composed video frames: insets where the layout says, vectors drawn in their colours at the
//! mapped grid positions, border colours, "no line", caption and label ink.

use image::{Rgba, RgbaImage};
use pixytrack::output::compose::{
    compose_frame, InsetOverlay, Layout, BORDER_INVALID_RGBA, BORDER_VALID_RGBA, INTERSECTION_RGBA,
    MAIN_VECTOR_RGBA, NO_LINE_RGBA, VECTOR_RGBA,
};
use pixytrack::output::draw::{draw_text, Rect};

const BLUE: Rgba<u8> = Rgba([0, 0, 255, 255]);
const GREY: Rgba<u8> = Rgba([128, 128, 128, 255]);

fn cams() -> [RgbaImage; 3] {
    let g = RgbaImage::from_pixel(316, 208, GREY);
    [g.clone(), g.clone(), g]
}

fn overlays() -> [InsetOverlay; 3] {
    [
        // Front: a horizontal main vector, pointing right, valid.
        InsetOverlay {
            vectors: vec![[10.0, 26.0, 60.0, 26.0]],
            main: Some([10.0, 26.0, 60.0, 26.0]),
            intersections: vec![],
            valid: true,
        },
        // Centre: one thin vertical vector, no main vector, not valid.
        InsetOverlay {
            vectors: vec![[40.0, 5.0, 40.0, 45.0]],
            main: None,
            intersections: vec![],
            valid: false,
        },
        // Rear: a diagonal main vector and an intersection ring.
        InsetOverlay {
            vectors: vec![],
            main: Some([5.0, 45.0, 70.0, 5.0]),
            intersections: vec![[20.0, 20.0]],
            valid: true,
        },
    ]
}

fn frame() -> RgbaImage {
    let overview = RgbaImage::from_pixel(640, 480, BLUE);
    compose_frame(
        &overview,
        &cams(),
        &overlays(),
        "t 3.40 s  e1 0.012 m  e2 -0.034 m  e3 0.021 rad  v 0.71 m/s  w 1.02 rad/s",
    )
}

/// Whether some pixel within `r` px of `(x, y)` has exactly colour `c`.
fn near(img: &RgbaImage, (x, y): (f32, f32), r: i32, c: Rgba<u8>) -> bool {
    let (cx, cy) = (x.round() as i32, y.round() as i32);
    (-r..=r).any(|dy| {
        (-r..=r).any(|dx| {
            let (px, py) = (cx + dx, cy + dy);
            px >= 0
                && py >= 0
                && (px as u32) < img.width()
                && (py as u32) < img.height()
                && *img.get_pixel(px as u32, py as u32) == c
        })
    })
}

fn count(img: &RgbaImage, r: Rect, f: impl Fn(&Rgba<u8>) -> bool) -> usize {
    let mut n = 0;
    for y in r.y.max(0)..(r.y + r.h as i32).min(img.height() as i32) {
        for x in r.x.max(0)..(r.x + r.w as i32).min(img.width() as i32) {
            if f(img.get_pixel(x as u32, y as u32)) {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn frame_keeps_overview_size_and_insets_sit_where_stated() {
    let f = frame();
    assert_eq!(f.dimensions(), (640, 480));
    let l = Layout::new(640, 480);
    // Stated in the docs: 202 x 133 at (9, 339), (219, 339), (429, 339).
    let expect = [(9, 339), (219, 339), (429, 339)];
    for (r, (x, y)) in l.insets.iter().zip(expect) {
        assert_eq!((r.x, r.y, r.w, r.h), (x, y, 202, 133));
    }
    // Camera pixels (grey) inside each inset, away from the drawings; overview (blue) between
    // and above them.
    for r in &l.insets {
        assert_eq!(*f.get_pixel(r.x as u32 + 3, r.y as u32 + r.h - 4), GREY);
        assert_eq!(
            *f.get_pixel(r.x as u32 + r.w - 4, r.y as u32 + r.h - 4),
            GREY
        );
    }
    assert_eq!(*f.get_pixel(4, 470), BLUE); // left of the first inset
    assert_eq!(*f.get_pixel(214, 400), BLUE); // between insets 1 and 2
    assert_eq!(*f.get_pixel(320, 200), BLUE); // the middle of the overview
    assert_eq!(*f.get_pixel(320, 476), BLUE); // below the strip
}

#[test]
fn borders_show_validity() {
    let f = frame();
    let l = Layout::new(640, 480);
    let valid = [true, false, true];
    for (r, v) in l.insets.iter().zip(valid) {
        let c = if v {
            BORDER_VALID_RGBA
        } else {
            BORDER_INVALID_RGBA
        };
        let mid_y = (r.y + r.h as i32 / 2) as u32;
        assert_eq!(*f.get_pixel(r.x as u32 - 1, mid_y), c);
        assert_eq!(*f.get_pixel(r.x as u32 + r.w, mid_y), c);
        assert_eq!(*f.get_pixel(r.x as u32 + 5, r.y as u32 + r.h), c);
    }
}

#[test]
fn vectors_are_drawn_at_their_grid_positions() {
    let f = frame();
    let l = Layout::new(640, 480);
    let [front, centre, rear] = l.insets;

    // Main vector of the front camera along grid row 26, cells 10..60: solid main colour
    // all along (3 px thick), one cell (2.6 px) above/below is the camera image again.
    for gx in [12.0, 20.0, 35.0, 50.0] {
        let p = Layout::grid_to_pixel(&front, gx, 26.0);
        assert_eq!(
            *f.get_pixel(p.0.round() as u32, p.1.round() as u32),
            MAIN_VECTOR_RGBA,
            "main vector at cell x {gx}"
        );
        let below = Layout::grid_to_pixel(&front, gx, 28.0);
        assert_eq!(
            *f.get_pixel(below.0.round() as u32, below.1.round() as u32),
            GREY
        );
    }
    // Its arrow head at (60, 26) is wider than the shaft: main colour 2 cells above the line
    // just behind the tip, none beyond the tip.
    let head = Layout::grid_to_pixel(&front, 58.5, 25.0);
    assert!(near(&f, head, 1, MAIN_VECTOR_RGBA), "arrow head");
    let past = Layout::grid_to_pixel(&front, 62.0, 26.0);
    assert_eq!(
        *f.get_pixel(past.0.round() as u32, past.1.round() as u32),
        GREY
    );
    let shaft_side = Layout::grid_to_pixel(&front, 30.0, 25.0);
    assert!(
        !near(&f, shaft_side, 0, MAIN_VECTOR_RGBA),
        "shaft stays thin"
    );

    // Centre camera: the thin vertical vector in the other-vector colour, no main colour.
    for gy in [10.0, 25.0, 40.0] {
        let p = Layout::grid_to_pixel(&centre, 40.0, gy);
        assert!(near(&f, p, 1, VECTOR_RGBA), "thin vector at cell y {gy}");
    }
    assert_eq!(count(&f, centre, |p| *p == MAIN_VECTOR_RGBA), 0);

    // Rear camera: main vector along its diagonal, ring around (20, 20) with a grey centre.
    for t in [0.2f32, 0.5, 0.8] {
        let (gx, gy) = (5.0 + 65.0 * t, 45.0 - 40.0 * t);
        let p = Layout::grid_to_pixel(&rear, gx, gy);
        assert!(near(&f, p, 1, MAIN_VECTOR_RGBA), "diagonal at t {t}");
    }
    let ring_c = Layout::grid_to_pixel(&rear, 20.0, 20.0);
    assert_eq!(
        *f.get_pixel(ring_c.0.round() as u32, ring_c.1.round() as u32),
        GREY
    );
    let cell = rear.w as f32 / 79.0;
    let radius = (1.5 * cell).max(2.5);
    let on_ring = (ring_c.0 + radius, ring_c.1);
    assert!(near(&f, on_ring, 1, INTERSECTION_RGBA), "intersection ring");
    assert!(count(&f, rear, |p| *p == INTERSECTION_RGBA) > 10);
}

#[test]
fn no_line_only_where_there_is_no_main_vector() {
    let f = frame();
    let l = Layout::new(640, 480);
    let n: Vec<usize> = l
        .insets
        .iter()
        .map(|r| count(&f, *r, is_no_line_ink))
        .collect();
    assert!(n[1] > 15, "'no line' drawn in the centre inset: {n:?}");
    assert_eq!((n[0], n[2]), (0, 0), "{n:?}");
}

/// Close to the "no line" colour (anti-aliased text is rarely fully covered).
fn is_no_line_ink(p: &Rgba<u8>) -> bool {
    (0..3).all(|k| (i32::from(p[k]) - i32::from(NO_LINE_RGBA[k])).abs() < 25)
}

fn is_ink(p: &Rgba<u8>) -> bool {
    p[0] > 200 && p[1] > 200 && p[2] > 200
}

#[test]
fn caption_ink_lies_in_the_caption_band() {
    let f = frame();
    let l = Layout::new(640, 480);
    let band = l.caption;
    assert!(count(&f, band, is_ink) > 300, "caption text drawn");
    // The text starts at the margin and reaches far along the band.
    let left = Rect {
        x: 0,
        y: 0,
        w: 100,
        h: band.h,
    };
    let far = Rect {
        x: 400,
        y: 0,
        w: 100,
        h: band.h,
    };
    assert!(count(&f, left, is_ink) > 30 && count(&f, far, is_ink) > 30);
    // The band darkens the overview; below it the overview is untouched up to the labels.
    let p = f.get_pixel(639, band.h / 2);
    assert!(p[2] < 120 && p[2] > 40, "band darkens blue: {p:?}");
    let between = Rect {
        x: 0,
        y: band.h as i32,
        w: 640,
        h: (l.labels[0].y - band.h as i32) as u32,
    };
    assert_eq!(count(&f, between, |p| *p != BLUE), 0);
}

#[test]
fn labels_are_drawn_above_each_inset() {
    let f = frame();
    let l = Layout::new(640, 480);
    for lab in &l.labels {
        let r = Rect { w: 60, ..*lab };
        assert!(count(&f, r, is_ink) > 20, "label ink at {r:?}");
    }
}

#[test]
fn other_inset_sizes_and_empty_insets() {
    let overview = RgbaImage::from_pixel(640, 480, BLUE);
    let small = RgbaImage::from_pixel(158, 104, GREY);
    let big = RgbaImage::from_pixel(632, 416, GREY);
    let f = compose_frame(
        &overview,
        &[small, big, RgbaImage::new(0, 0)],
        &overlays(),
        "",
    );
    let l = Layout::new(640, 480);
    let r0 = l.insets[0];
    let r1 = l.insets[1];
    assert_eq!(*f.get_pixel(r0.x as u32 + 3, r0.y as u32 + r0.h - 4), GREY);
    assert_eq!(*f.get_pixel(r1.x as u32 + 3, r1.y as u32 + r1.h - 4), GREY);
    // The vectors are placed by grid cell, whatever the camera image size.
    let p = Layout::grid_to_pixel(&r0, 30.0, 26.0);
    assert_eq!(
        *f.get_pixel(p.0.round() as u32, p.1.round() as u32),
        MAIN_VECTOR_RGBA
    );
    // Empty caption: the band is drawn, with no ink.
    assert_eq!(count(&f, l.caption, is_ink), 0);
}

#[test]
fn composing_is_deterministic_and_tolerates_wild_overlays() {
    assert_eq!(frame(), frame());
    let wild = InsetOverlay {
        vectors: vec![
            [f32::NAN, 0.0, 1.0, 1.0],
            [-1e9, -1e9, 1e9, 1e9],
            [500.0, 500.0, 600.0, 600.0],
        ],
        main: Some([f32::INFINITY, 0.0, 3.0, 3.0]),
        intersections: vec![[f32::NAN, 1.0], [-100.0, 1e20]],
        valid: false,
    };
    let overview = RgbaImage::from_pixel(640, 480, BLUE);
    let f = compose_frame(
        &overview,
        &cams(),
        &[wild.clone(), wild.clone(), wild],
        "\u{1F600} \t\n ünïcödé",
    );
    assert_eq!(f.dimensions(), (640, 480));
    // Nothing leaked outside the insets (the huge diagonal is clipped to them).
    let l = Layout::new(640, 480);
    assert_eq!(*f.get_pixel(320, 200), BLUE);
    assert_eq!(*f.get_pixel(214, 400), BLUE);
    let r = l.insets[0];
    assert!(
        count(&f, r, |p| *p == VECTOR_RGBA) > 50,
        "clipped diagonal drawn"
    );
}

#[test]
fn draw_text_on_its_own() {
    let mut img = RgbaImage::from_pixel(120, 30, Rgba([0, 0, 0, 255]));
    let w = draw_text(
        &mut img,
        4,
        4,
        16.0,
        "e1 0.012 m",
        Rgba([255, 255, 255, 255]),
    );
    assert!(w > 50 && w < 110, "{w}");
    let inked = Rect {
        x: 4,
        y: 4,
        w,
        h: 20,
    };
    let total = count(
        &img,
        Rect {
            x: 0,
            y: 0,
            w: 120,
            h: 30,
        },
        |p| p[0] > 0,
    );
    let inside = count(&img, inked, |p| p[0] > 0);
    assert!(total > 40 && inside == total, "{inside} of {total}");
}
