//! Video frame composition: overview with the three Pixy2 views inset, vectors and caption.
//!
//! [`compose_frame`] draws, onto a copy of the overview image (so the composed frame has the
//! overview's size, 640 x 480 by default):
//!
//! - a caption band along the top edge (a translucent dark band with one line of white text);
//! - a strip of three camera insets along the bottom edge, left to right "1 front",
//!   "2 centre", "3 rear", each labelled just above its top-left corner and framed by a
//!   1 px border (light grey while the sensor is valid, red while it is not);
//! - on each inset, that camera's line features in Pixy2 grid units (79 x 52 cells over the
//!   whole view, 4 px of the 316 x 208 image per cell), drawn like PixyMon: the main vector
//!   thick with an arrow head at its head `(x1, y1)`, the other vectors thin, intersections as
//!   small rings, and the words "no line" when there is no main vector.
//!
//! Where everything goes is given by [`Layout::new`]; the colours are the `pub const`s below,
//! so tests and other modules can find them in a frame.
//!
//! The drawing itself (anti-aliased lines, rings, arrows, rectangles, text) is the toolkit in
//! [`super::draw`].

use image::{imageops, Rgba, RgbaImage};

use super::draw::{
    draw_arrow, draw_circle, draw_line, draw_text, fill_rect, line_height, text_width, Rect,
};
use crate::pixy2;

/// Width of the Pixy2 line-feature grid as the insets scale it, cells.
const GRID_WIDTH: f32 = pixy2::GRID_WIDTH as f32;
/// Height of the Pixy2 line-feature grid as the insets scale it, cells.
const GRID_HEIGHT: f32 = pixy2::GRID_HEIGHT as f32;

/// Inset labels, left to right.
pub const INSET_LABELS: [&str; 3] = ["1 front", "2 centre", "3 rear"];

/// Colour of the main vector and its arrow head.
pub const MAIN_VECTOR_RGBA: Rgba<u8> = Rgba([255, 40, 40, 255]);
/// Colour of the other (non-main) vectors.
pub const VECTOR_RGBA: Rgba<u8> = Rgba([40, 220, 40, 255]);
/// Colour of the intersection rings.
pub const INTERSECTION_RGBA: Rgba<u8> = Rgba([255, 220, 0, 255]);
/// Colour of the "no line" notice.
pub const NO_LINE_RGBA: Rgba<u8> = Rgba([255, 160, 0, 255]);
/// Inset border while the sensor is valid.
pub const BORDER_VALID_RGBA: Rgba<u8> = Rgba([230, 230, 230, 255]);
/// Inset border while the sensor is not valid.
pub const BORDER_INVALID_RGBA: Rgba<u8> = Rgba([230, 0, 0, 255]);
/// Colour of the caption and label text.
pub const TEXT_RGBA: Rgba<u8> = Rgba([255, 255, 255, 255]);
/// Translucent background of the caption band and of the labels.
pub const BAND_RGBA: Rgba<u8> = Rgba([0, 0, 0, 170]);
/// Fill of an inset slot whose camera image is empty (0 x 0).
pub const EMPTY_INSET_RGBA: Rgba<u8> = Rgba([40, 40, 40, 255]);

/// Main vector thickness, in output pixels.
pub const MAIN_VECTOR_THICKNESS: f32 = 3.0;
/// Other vectors' thickness, in output pixels.
pub const VECTOR_THICKNESS: f32 = 1.5;

/// One camera's line features, in Pixy2 grid units (x in 0..79 to the right, y in 0..52
/// down the image; a value `v` names the centre of cell `v`).
///
/// Plain data: the caller maps the extractor's types onto it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InsetOverlay {
    /// All vectors as `[x0, y0, x1, y1]`, tail then head, in grid cells. The main vector may
    /// be among them; it is drawn again on top in the main colour.
    pub vectors: Vec<[f32; 4]>,
    /// The main (tracked) vector `[x0, y0, x1, y1]`, if any; its arrow head is at `(x1, y1)`.
    pub main: Option<[f32; 4]>,
    /// Intersections `[x, y]`, in grid cells.
    pub intersections: Vec<[f32; 2]>,
    /// Whether this sensor's reading is valid (used by the estimator); sets the border colour.
    pub valid: bool,
}

/// Where [`compose_frame`] puts things in a frame of a given size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// The caption band along the top edge (full width).
    pub caption: Rect,
    /// Caption font size, in pixels (em height).
    pub caption_px: f32,
    /// The three inset image areas (inside their 1 px borders), left to right: front, centre,
    /// rear. All three have the same size and the 316 : 208 aspect of a Pixy2 view.
    pub insets: [Rect; 3],
    /// The label band just above each inset, left-aligned with it.
    pub labels: [Rect; 3],
    /// Label font size, in pixels.
    pub label_px: f32,
    /// Margin between the insets and around the strip, in pixels.
    pub margin: u32,
}

impl Layout {
    /// The layout for a `width` x `height` frame (pixels).
    ///
    /// Margin `m = max(2, round(min(width, height) / 60))` (8 px at 640 x 480). The caption font is
    /// `clamp(min(height / 30, width / 40), 8, 32)` px (16 px at 640 x 480), in a band `round(1.4 x font)` high at
    /// the top. The insets are scaled by `s = min((width - 4m) / (3 x 316), 0.34 height / 208,
    /// 1)`, spaced `m` apart, centred horizontally, their bottom edge `m` above the frame's
    /// (1 px borders lie outside the inset rectangles). At 640 x 480 each inset is
    /// 202 x 133 px at (9, 339), (219, 339) and (429, 339).
    pub fn new(width: u32, height: u32) -> Self {
        let wf = width as f32;
        let hf = height as f32;
        let margin = (wf.min(hf) / 60.0).round().max(2.0);
        let caption_px = (hf / 30.0).min(wf / 40.0).clamp(8.0, 32.0);
        let caption_h = (caption_px * 1.4).round().min(hf);
        let label_px = (caption_px * 0.8).max(8.0);
        let label_h = (label_px * 1.3).round();

        let (pixy_w, pixy_h) = (pixy2::FRAME_WIDTH as f32, pixy2::FRAME_HEIGHT as f32);
        let s = ((wf - 4.0 * margin) / (3.0 * pixy_w))
            .min(0.34 * hf / pixy_h)
            .clamp(0.0, 1.0);
        let mut iw = (pixy_w * s).floor().max(0.0);
        let mut ih = (pixy_h * s).floor().max(0.0);
        let total = 3.0 * iw + 2.0 * margin;
        let left = ((wf - total) / 2.0).floor();
        let top = hf - margin - ih;
        if left < 1.0 || top < 1.0 {
            // No room for the insets (and their borders) in so small a frame.
            iw = 0.0;
            ih = 0.0;
        }

        let mut insets = [Rect::default(); 3];
        let mut labels = [Rect::default(); 3];
        for i in 0..3 {
            let x = (left + i as f32 * (iw + margin)) as i32;
            insets[i] = Rect {
                x,
                y: top as i32,
                w: iw as u32,
                h: ih as u32,
            };
            labels[i] = Rect {
                x: x - 1,
                y: (top - 1.0 - label_h) as i32,
                w: 0, // set from the text width when drawn
                h: label_h as u32,
            };
        }
        Layout {
            caption: Rect {
                x: 0,
                y: 0,
                w: width,
                h: caption_h as u32,
            },
            caption_px,
            insets,
            labels,
            label_px,
            margin: margin as u32,
        }
    }

    /// Maps a point in Pixy2 grid cells onto pixel coordinates of the frame (centre-of-pixel
    /// convention of the drawing helpers) inside inset `rect`: cell `g` covers
    /// `[g, g + 1) x rect.w / 79` pixels from the inset's left edge, and `g` names its centre.
    pub fn grid_to_pixel(rect: &Rect, gx: f32, gy: f32) -> (f32, f32) {
        let cw = rect.w as f32 / GRID_WIDTH;
        let ch = rect.h as f32 / GRID_HEIGHT;
        (
            rect.x as f32 + (gx + 0.5) * cw - 0.5,
            rect.y as f32 + (gy + 0.5) * ch - 0.5,
        )
    }
}

/// Composes one video frame: `overview` with the three camera views `insets` (front, centre,
/// rear; any size, normally 316 x 208, scaled to fit with a triangle filter) inset along the
/// bottom, each with its `overlays` drawn on it, and `caption` along the top.
///
/// The result has the overview's size; see [`Layout::new`] for where things go. An empty
/// (0 x 0) camera image leaves its slot dark grey; an empty overview gives an empty frame.
pub fn compose_frame(
    overview: &RgbaImage,
    insets: &[RgbaImage; 3],
    overlays: &[InsetOverlay; 3],
    caption: &str,
) -> RgbaImage {
    let mut frame = overview.clone();
    let (w, h) = frame.dimensions();
    if w == 0 || h == 0 {
        return frame;
    }
    let layout = Layout::new(w, h);

    // Caption band and text, vertically centred on the band.
    let cap = layout.caption;
    fill_rect(&mut frame, cap, BAND_RGBA);
    let margin = layout.margin as i32;
    let text_top = cap.y + ((cap.h as f32 - line_height(layout.caption_px)) / 2.0).round() as i32;
    draw_text(
        &mut frame,
        margin,
        text_top,
        layout.caption_px,
        caption,
        TEXT_RGBA,
    );

    for i in 0..3 {
        let rect = layout.insets[i];
        if rect.w == 0 || rect.h == 0 {
            continue;
        }
        draw_inset(&mut frame, rect, &insets[i], &overlays[i]);

        // Label above the inset, on its own translucent box.
        let label = layout.labels[i];
        let tw = text_width(layout.label_px, INSET_LABELS[i]);
        let pad = 3;
        fill_rect(
            &mut frame,
            Rect {
                w: tw + 2 * pad as u32,
                ..label
            },
            BAND_RGBA,
        );
        let ty = label.y + ((label.h as f32 - line_height(layout.label_px)) / 2.0).round() as i32;
        draw_text(
            &mut frame,
            label.x + pad,
            ty,
            layout.label_px,
            INSET_LABELS[i],
            TEXT_RGBA,
        );
    }
    frame
}

/// Draws one camera view into `rect` of `frame`, with its border and overlay.
fn draw_inset(frame: &mut RgbaImage, rect: Rect, inset: &RgbaImage, overlay: &InsetOverlay) {
    if inset.width() == 0 || inset.height() == 0 {
        fill_rect(frame, rect, EMPTY_INSET_RGBA);
    } else {
        let scaled = if inset.dimensions() == (rect.w, rect.h) {
            inset.clone()
        } else {
            resize_triangle(inset, rect.w, rect.h)
        };
        // The camera image is opaque: copy it rather than blending.
        replace(frame, &scaled, i64::from(rect.x), i64::from(rect.y));
    }

    // 1 px border just outside the image area.
    let border = if overlay.valid {
        BORDER_VALID_RGBA
    } else {
        BORDER_INVALID_RGBA
    };
    let (x0, y0) = (rect.x - 1, rect.y - 1);
    let (bw, bh) = (rect.w + 2, rect.h + 2);
    fill_rect(
        frame,
        Rect {
            x: x0,
            y: y0,
            w: bw,
            h: 1,
        },
        border,
    );
    fill_rect(
        frame,
        Rect {
            x: x0,
            y: y0 + bh as i32 - 1,
            w: bw,
            h: 1,
        },
        border,
    );
    fill_rect(
        frame,
        Rect {
            x: x0,
            y: y0,
            w: 1,
            h: bh,
        },
        border,
    );
    fill_rect(
        frame,
        Rect {
            x: x0 + bw as i32 - 1,
            y: y0,
            w: 1,
            h: bh,
        },
        border,
    );

    // "no line" first, so vectors stay visible over it.
    if overlay.main.is_none() {
        let size = (rect.h as f32 / 8.0).clamp(8.0, 24.0);
        let tw = text_width(size, "no line") as i32;
        let x = rect.x + (rect.w as i32 - tw) / 2;
        let y = rect.y + ((rect.h as f32 - line_height(size)) / 2.0).round() as i32;
        let pad = 3;
        fill_rect(
            frame,
            Rect {
                x: x - pad,
                y,
                w: (tw + 2 * pad).max(0) as u32,
                h: line_height(size).ceil() as u32,
            },
            BAND_RGBA,
        );
        draw_text(frame, x, y, size, "no line", NO_LINE_RGBA);
    }

    // Vectors, clipped to the inset.
    let mut sub = SubImage::new(frame, rect);
    let cell = rect.w as f32 / GRID_WIDTH;
    for v in &overlay.vectors {
        let a = Layout::grid_to_pixel(&rect, v[0], v[1]);
        let b = Layout::grid_to_pixel(&rect, v[2], v[3]);
        sub.line(a, b, VECTOR_THICKNESS, VECTOR_RGBA);
    }
    let ring_r = (1.5 * cell).max(2.5);
    for p in &overlay.intersections {
        let c = Layout::grid_to_pixel(&rect, p[0], p[1]);
        sub.circle(c, ring_r, 1.5, INTERSECTION_RGBA);
    }
    if let Some(v) = overlay.main {
        let a = Layout::grid_to_pixel(&rect, v[0], v[1]);
        let b = Layout::grid_to_pixel(&rect, v[2], v[3]);
        sub.arrow(
            a,
            b,
            MAIN_VECTOR_THICKNESS,
            (2.5 * cell).max(6.0),
            MAIN_VECTOR_RGBA,
        );
    }
    sub.finish();
}

/// `imageops::resize(src, w, h, FilterType::Triangle)`, to the bit, without its per-pixel
/// accessors: the same separable filter (rows first, into f32, then columns, rounded), the
/// same weights and the same sums in the same order, on rows of the raw buffers. It was a
/// twentieth of a video run's time. `src` must not be empty.
fn resize_triangle(src: &RgbaImage, w: u32, h: u32) -> RgbaImage {
    let (sw, sh) = src.dimensions();
    // For each output position: the first input one and the normalised weights (image's
    // `vertical_sample` and `horizontal_sample`, whose kernel is the triangle of support 1).
    let taps = |n_in: u32, n_out: u32| -> Vec<(usize, Vec<f32>)> {
        let ratio = n_in as f32 / n_out as f32;
        let sratio = if ratio < 1.0 { 1.0 } else { ratio };
        let support = sratio;
        (0..n_out)
            .map(|o| {
                let centre = (o as f32 + 0.5) * ratio;
                let left = ((centre - support).floor() as i64).clamp(0, i64::from(n_in) - 1);
                let right = ((centre + support).ceil() as i64).clamp(left + 1, i64::from(n_in));
                let centre = centre - 0.5;
                let mut ws: Vec<f32> = (left..right)
                    .map(|i| {
                        let x = ((i as f32 - centre) / sratio).abs();
                        if x < 1.0 {
                            1.0 - x
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let sum = ws.iter().fold(0.0f32, |a, &b| a + b);
                ws.iter_mut().for_each(|w| *w /= sum);
                (left as usize, ws)
            })
            .collect()
    };
    let (sw_px, w_px) = (sw as usize * 4, w as usize * 4);
    let raw = src.as_raw();
    // Rows first: h rows of sw pixels, f32.
    let mut tmp = vec![0.0f32; sw_px * h as usize];
    for (row, (left, ws)) in tmp.chunks_exact_mut(sw_px).zip(taps(sh, h)) {
        for (i, &wt) in ws.iter().enumerate() {
            let src_row = &raw[(left + i) * sw_px..][..sw_px];
            for (t, &v) in row.iter_mut().zip(src_row) {
                *t += f32::from(v) * wt;
            }
        }
    }
    // Then columns, rounded to 8 bits.
    let cols = taps(sw, w);
    let mut out = vec![0u8; w_px * h as usize];
    for (out_row, row) in out.chunks_exact_mut(w_px).zip(tmp.chunks_exact(sw_px)) {
        for (px, (left, ws)) in out_row.chunks_exact_mut(4).zip(&cols) {
            let mut t = [0.0f32; 4];
            for (i, &wt) in ws.iter().enumerate() {
                let p = &row[(left + i) * 4..][..4];
                for k in 0..4 {
                    t[k] += p[k] * wt;
                }
            }
            for k in 0..4 {
                px[k] = t[k].clamp(0.0, 255.0).round() as u8;
            }
        }
    }
    RgbaImage::from_raw(w, h, out).expect("the buffer is w x h pixels")
}

/// `imageops::replace(frame, src, x, y)`, to the bit: `src` copied into `frame` at (x, y) px,
/// clipped to the frame, a row slice at a time rather than a pixel at a time.
fn replace(frame: &mut RgbaImage, src: &RgbaImage, x: i64, y: i64) {
    let (fw, fh) = (i64::from(frame.width()), i64::from(frame.height()));
    let (sw, sh) = (i64::from(src.width()), i64::from(src.height()));
    // The source's columns and rows that land inside the frame.
    let (sx0, sx1) = ((-x).clamp(0, sw), (fw - x).clamp(0, sw));
    let (sy0, sy1) = ((-y).clamp(0, sh), (fh - y).clamp(0, sh));
    if sx0 >= sx1 || sy0 >= sy1 {
        return;
    }
    let (fwu, swu) = (fw as usize * 4, sw as usize * 4);
    let len = (sx1 - sx0) as usize * 4;
    let dst = frame.as_mut();
    let raw = src.as_raw();
    for sy in sy0..sy1 {
        let d = (sy + y) as usize * fwu + (sx0 + x) as usize * 4;
        let s = sy as usize * swu + sx0 as usize * 4;
        dst[d..d + len].copy_from_slice(&raw[s..s + len]);
    }
}

/// Draws onto a rectangle of a frame through a scratch image, so lines are clipped to the
/// rectangle (the helpers clip to their image).
struct SubImage<'a> {
    frame: &'a mut RgbaImage,
    rect: Rect,
    img: RgbaImage,
}

impl<'a> SubImage<'a> {
    fn new(frame: &'a mut RgbaImage, rect: Rect) -> Self {
        let img = imageops::crop_imm(
            frame,
            rect.x.max(0) as u32,
            rect.y.max(0) as u32,
            rect.w,
            rect.h,
        )
        .to_image();
        SubImage { frame, rect, img }
    }

    fn shift(&self, p: (f32, f32)) -> (f32, f32) {
        (p.0 - self.rect.x as f32, p.1 - self.rect.y as f32)
    }

    fn line(&mut self, a: (f32, f32), b: (f32, f32), t: f32, c: Rgba<u8>) {
        let (a, b) = (self.shift(a), self.shift(b));
        draw_line(&mut self.img, a, b, t, c);
    }

    fn circle(&mut self, p: (f32, f32), r: f32, t: f32, c: Rgba<u8>) {
        let p = self.shift(p);
        draw_circle(&mut self.img, p, r, t, c);
    }

    fn arrow(&mut self, a: (f32, f32), b: (f32, f32), t: f32, head: f32, c: Rgba<u8>) {
        let (a, b) = (self.shift(a), self.shift(b));
        draw_arrow(&mut self.img, a, b, t, head, c);
    }

    fn finish(self) {
        replace(
            self.frame,
            &self.img,
            i64::from(self.rect.x.max(0)),
            i64::from(self.rect.y.max(0)),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An image of pseudo-random pixels (every channel, alpha too).
    fn noise(w: u32, h: u32, seed: u32) -> RgbaImage {
        let mut s = seed;
        RgbaImage::from_fn(w, h, |_, _| {
            let mut c = [0u8; 4];
            for v in &mut c {
                s = s.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                *v = (s >> 16) as u8;
            }
            Rgba(c)
        })
    }

    #[test]
    fn resize_triangle_is_images_resize_to_the_bit() {
        // Down (the insets: 316 x 208 into a 640 x 480 frame's strip), up, one way only, odd.
        for (k, (sw, sh, w, h)) in [
            (316, 208, 200, 132),
            (316, 208, 97, 64),
            (50, 30, 151, 93),
            (40, 40, 40, 17),
            (33, 7, 8, 7),
            (1, 1, 5, 3),
        ]
        .into_iter()
        .enumerate()
        {
            let src = noise(sw, sh, k as u32 + 1);
            let want = imageops::resize(&src, w, h, imageops::FilterType::Triangle);
            assert_eq!(
                resize_triangle(&src, w, h).as_raw(),
                want.as_raw(),
                "{sw} x {sh} -> {w} x {h}"
            );
        }
    }

    #[test]
    fn replace_is_images_replace_clipped_on_every_side() {
        let frame = noise(20, 12, 7);
        let src = noise(6, 5, 8);
        for (x, y) in [
            (0, 0),
            (3, 4),
            (-2, -3),
            (17, 9),
            (-6, 0),
            (20, 12),
            (-10, -10),
            (15, -4),
        ] {
            let mut want = frame.clone();
            imageops::replace(&mut want, &src, x, y);
            let mut got = frame.clone();
            replace(&mut got, &src, x, y);
            assert_eq!(got, want, "at ({x}, {y})");
        }
    }

    fn blank(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_pixel(w, h, Rgba([0, 0, 0, 255]))
    }

    #[test]
    fn layout_640x480_matches_docs() {
        let l = Layout::new(640, 480);
        assert_eq!(
            l.caption,
            Rect {
                x: 0,
                y: 0,
                w: 640,
                h: 22
            }
        );
        let xs: Vec<i32> = l.insets.iter().map(|r| r.x).collect();
        assert_eq!(xs, vec![9, 219, 429]);
        for r in &l.insets {
            assert_eq!((r.y, r.w, r.h), (339, 202, 133));
            // Inside the frame, borders included, and below the caption.
            assert!(r.x >= 1 && r.x + (r.w as i32) < 640);
            assert!(r.y + (r.h as i32) < 480);
            assert!(l.labels[0].y > l.caption.h as i32);
        }
    }

    #[test]
    fn layout_tiny_frames_do_not_panic() {
        for (w, h) in [(1, 1), (2, 3), (7, 5), (31, 17), (100, 4000), (4000, 20)] {
            let l = Layout::new(w, h);
            for r in &l.insets {
                assert!(r.w <= w && r.h <= h);
            }
            let ov = blank(w, h);
            let cam = blank(316, 208);
            let f = compose_frame(
                &ov,
                &[cam.clone(), cam.clone(), cam],
                &Default::default(),
                "t 0.00 s",
            );
            assert_eq!(f.dimensions(), (w, h));
        }
        let empty = RgbaImage::new(0, 0);
        let f = compose_frame(&empty, &Default::default(), &Default::default(), "x");
        assert_eq!(f.dimensions(), (0, 0));
    }
}
