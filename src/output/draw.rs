//! The anti-aliased drawing and text toolkit of the outputs (video frames, plots, debug frames,
//! tests): lines, rings, triangles, arrows, rectangles and one line of text in the embedded
//! font (DejaVu Sans).
//!
//! Every helper takes coordinates in pixels, with integer coordinates `(i, j)` at the *centre*
//! of pixel `(i, j)`, anti-aliases its edges, blends source-over with the colour's alpha, clips
//! to the image, and quietly draws nothing for non-finite or degenerate input: none of them
//! panics.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use image::{Rgba, RgbaImage};

/// An axis-aligned rectangle of pixels: columns `x .. x + w`, rows `y .. y + h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rect {
    /// Left column, in pixels.
    pub x: i32,
    /// Top row, in pixels.
    pub y: i32,
    /// Width, in pixels.
    pub w: u32,
    /// Height, in pixels.
    pub h: u32,
}

impl Rect {
    /// Whether pixel `(px, py)` lies inside.
    pub fn contains(&self, px: i32, py: i32) -> bool {
        px >= self.x
            && py >= self.y
            && i64::from(px) < i64::from(self.x) + i64::from(self.w)
            && i64::from(py) < i64::from(self.y) + i64::from(self.h)
    }
}

/// Blends `c` over pixel `(x, y)` with coverage `cov` in 0..=1 (source-over).
#[inline]
fn blend(img: &mut RgbaImage, x: u32, y: u32, c: Rgba<u8>, cov: f32) {
    let a = cov.clamp(0.0, 1.0) * f32::from(c[3]) / 255.0;
    if a <= 0.0 {
        return;
    }
    let p = img.get_pixel_mut(x, y);
    if a >= 1.0 {
        *p = c;
        return;
    }
    for k in 0..3 {
        let d = f32::from(p[k]);
        p[k] = (d + (f32::from(c[k]) - d) * a).round() as u8;
    }
    let da = f32::from(p[3]) / 255.0;
    p[3] = ((a + da * (1.0 - a)) * 255.0).round() as u8;
}

/// Fills `rect` with `rgba` (blended by its alpha), clipped to the image.
pub fn fill_rect(img: &mut RgbaImage, rect: Rect, rgba: Rgba<u8>) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    let x0 = i64::from(rect.x).clamp(0, w);
    let y0 = i64::from(rect.y).clamp(0, h);
    let x1 = (i64::from(rect.x) + i64::from(rect.w)).clamp(0, w);
    let y1 = (i64::from(rect.y) + i64::from(rect.h)).clamp(0, h);
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    // What `blend` makes of each byte value of a channel under this colour: a channel's
    // result depends on its own byte only (the alpha's on the alpha's), so a table of the 256
    // values, made by `blend` itself, gives every pixel its bits without the float maths.
    let mut table = RgbaImage::from_fn(256, 1, |v, _| Rgba([v as u8; 4]));
    for v in 0..256 {
        blend(&mut table, v, 0, rgba, 1.0);
    }
    let table = table.into_raw();
    let pitch = img.width() as usize * 4;
    let (a, b) = (x0 as usize * 4, x1 as usize * 4);
    let raw: &mut [u8] = img.as_mut();
    for y in y0 as usize..y1 as usize {
        for px in raw[y * pitch + a..y * pitch + b].chunks_exact_mut(4) {
            for k in 0..4 {
                px[k] = table[usize::from(px[k]) * 4 + k];
            }
        }
    }
}

/// Distance from `p` to segment `a`-`b` (all in pixels).
#[inline]
fn dist_to_segment(p: (f32, f32), a: (f32, f32), b: (f32, f32)) -> f32 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.0 + t * dx, a.1 + t * dy);
    ((p.0 - qx).powi(2) + (p.1 - qy).powi(2)).sqrt()
}

/// Draws an anti-aliased line from `from` to `to` (pixels, pixel centres at integers),
/// `thickness` pixels wide with round caps, in `rgba`. A zero-length line draws a dot; a
/// non-finite coordinate or a thickness that is not positive draws nothing.
pub fn draw_line(
    img: &mut RgbaImage,
    from: (f32, f32),
    to: (f32, f32),
    thickness: f32,
    rgba: Rgba<u8>,
) {
    let finite = from.0.is_finite() && from.1.is_finite() && to.0.is_finite() && to.1.is_finite();
    if !finite || !thickness.is_finite() || thickness <= 0.0 {
        return;
    }
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return;
    }
    let r = thickness / 2.0;
    // Reach of a pixel that gets any coverage: r + 0.5 from the segment (plus slack).
    let reach = r + 1.0;
    // Clip to the image grown by `reach` first, so far-away endpoints lose no precision.
    let Some((from, to)) = clip_segment(
        from,
        to,
        reach,
        w as f32 - 1.0 + reach,
        h as f32 - 1.0 + reach,
    ) else {
        return;
    };
    let ymin = (from.1.min(to.1) - reach).floor().max(0.0);
    let ymax = (from.1.max(to.1) + reach).ceil().min(h as f32 - 1.0);
    if ymin > ymax {
        return;
    }
    for y in ymin as u32..=ymax as u32 {
        let yf = y as f32;
        // The part of the segment within `reach` rows of this row bounds the columns to visit.
        let Some((xa, xb)) = segment_x_range_in_band(from, to, yf - reach, yf + reach) else {
            continue;
        };
        let x0 = (xa - reach).floor().max(0.0);
        let x1 = (xb + reach).ceil().min(w as f32 - 1.0);
        if x0 > x1 {
            continue;
        }
        for x in x0 as u32..=x1 as u32 {
            let d = dist_to_segment((x as f32, yf), from, to);
            let cov = r + 0.5 - d;
            if cov > 0.0 {
                blend(img, x, y, rgba, cov);
            }
        }
    }
}

/// Clips segment `a`-`b` to the box `[-m, xmax] x [-m, ymax]` (Liang-Barsky, in f64).
fn clip_segment(
    a: (f32, f32),
    b: (f32, f32),
    m: f32,
    xmax: f32,
    ymax: f32,
) -> Option<((f32, f32), (f32, f32))> {
    let (ax, ay) = (f64::from(a.0), f64::from(a.1));
    let (dx, dy) = (f64::from(b.0) - ax, f64::from(b.1) - ay);
    let (lo_x, lo_y, hi_x, hi_y) = (
        -f64::from(m),
        -f64::from(m),
        f64::from(xmax),
        f64::from(ymax),
    );
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, ax - lo_x),
        (dx, hi_x - ax),
        (-dy, ay - lo_y),
        (dy, hi_y - ay),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| ((ax + t * dx) as f32, (ay + t * dy) as f32);
    Some((at(t0), at(t1)))
}

/// The x extent of the part of segment `a`-`b` with `y0 <= y <= y1`, if any.
fn segment_x_range_in_band(a: (f32, f32), b: (f32, f32), y0: f32, y1: f32) -> Option<(f32, f32)> {
    let (dy, dx) = (b.1 - a.1, b.0 - a.0);
    let (t0, t1) = if dy.abs() < 1e-12 {
        if a.1 < y0 || a.1 > y1 {
            return None;
        }
        (0.0, 1.0)
    } else {
        let ta = (y0 - a.1) / dy;
        let tb = (y1 - a.1) / dy;
        let (lo, hi) = if ta < tb { (ta, tb) } else { (tb, ta) };
        let (lo, hi) = (lo.max(0.0), hi.min(1.0));
        if lo > hi {
            return None;
        }
        (lo, hi)
    };
    let xa = a.0 + t0 * dx;
    let xb = a.0 + t1 * dx;
    Some((xa.min(xb), xa.max(xb)))
}

/// Draws an anti-aliased ring of radius `radius` (to the middle of the stroke) and stroke
/// `thickness` around `centre`, all in pixels.
pub fn draw_circle(
    img: &mut RgbaImage,
    centre: (f32, f32),
    radius: f32,
    thickness: f32,
    rgba: Rgba<u8>,
) {
    if !(centre.0.is_finite()
        && centre.1.is_finite()
        && radius.is_finite()
        && thickness.is_finite())
        || thickness <= 0.0
        || radius < 0.0
    {
        return;
    }
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return;
    }
    let half = thickness / 2.0;
    let reach = radius + half + 1.0;
    let x0 = (centre.0 - reach).floor().max(0.0);
    let x1 = (centre.0 + reach).ceil().min(w as f32 - 1.0);
    let y0 = (centre.1 - reach).floor().max(0.0);
    let y1 = (centre.1 + reach).ceil().min(h as f32 - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    for y in y0 as u32..=y1 as u32 {
        for x in x0 as u32..=x1 as u32 {
            let d = ((x as f32 - centre.0).powi(2) + (y as f32 - centre.1).powi(2)).sqrt();
            let cov = half + 0.5 - (d - radius).abs();
            if cov > 0.0 {
                blend(img, x, y, rgba, cov);
            }
        }
    }
}

/// Fills the triangle `a`, `b`, `c` (pixels) with anti-aliased edges.
pub fn fill_triangle(
    img: &mut RgbaImage,
    a: (f32, f32),
    b: (f32, f32),
    c: (f32, f32),
    rgba: Rgba<u8>,
) {
    let pts = [a, b, c];
    if pts.iter().any(|p| !(p.0.is_finite() && p.1.is_finite())) {
        return;
    }
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return;
    }
    // Orient counter-clockwise in image coordinates (y down): positive signed area.
    let area = (b.0 - a.0) * (c.1 - a.1) - (c.0 - a.0) * (b.1 - a.1);
    if area.abs() < 1e-6 {
        return;
    }
    let pts = if area > 0.0 { [a, b, c] } else { [a, c, b] };
    // Inward unit normals and offsets of the three edges.
    let mut edges = [(0.0f32, 0.0f32, 0.0f32); 3];
    for i in 0..3 {
        let p = pts[i];
        let q = pts[(i + 1) % 3];
        let (ex, ey) = (q.0 - p.0, q.1 - p.1);
        let len = (ex * ex + ey * ey).sqrt();
        // For positive area (y down), the interior is to the right of p->q: normal (-ey, ex).
        let (nx, ny) = (-ey / len, ex / len);
        edges[i] = (nx, ny, -(nx * p.0 + ny * p.1));
    }
    let x0 = (a.0.min(b.0).min(c.0) - 1.0).floor().max(0.0);
    let x1 = (a.0.max(b.0).max(c.0) + 1.0).ceil().min(w as f32 - 1.0);
    let y0 = (a.1.min(b.1).min(c.1) - 1.0).floor().max(0.0);
    let y1 = (a.1.max(b.1).max(c.1) + 1.0).ceil().min(h as f32 - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    for y in y0 as u32..=y1 as u32 {
        for x in x0 as u32..=x1 as u32 {
            let (px, py) = (x as f32, y as f32);
            let d = edges
                .iter()
                .map(|&(nx, ny, k)| nx * px + ny * py + k)
                .fold(f32::INFINITY, f32::min);
            let cov = d + 0.5;
            if cov > 0.0 {
                blend(img, x, y, rgba, cov);
            }
        }
    }
}

/// Draws a line from `from` to `to` with a filled arrow head of length `head` pixels whose
/// tip is at `to` (pixels). The shaft stops at the head's base so the tip stays sharp.
pub fn draw_arrow(
    img: &mut RgbaImage,
    from: (f32, f32),
    to: (f32, f32),
    thickness: f32,
    head: f32,
    rgba: Rgba<u8>,
) {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = (dx * dx + dy * dy).sqrt();
    if !len.is_finite() || !head.is_finite() || head <= 0.0 {
        return;
    }
    if len < 1e-3 {
        draw_line(img, from, to, thickness, rgba);
        return;
    }
    let (ux, uy) = (dx / len, dy / len);
    let head = head.min(len);
    let half_w = head * 0.5;
    let base = (to.0 - ux * head, to.1 - uy * head);
    draw_line(img, from, base, thickness, rgba);
    let l = (base.0 - uy * half_w, base.1 + ux * half_w);
    let r = (base.0 + uy * half_w, base.1 - ux * half_w);
    fill_triangle(img, to, l, r, rgba);
}

/// The embedded font (DejaVu Sans), parsed once. `None` only if the embedded file were bad.
fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(include_bytes!("../../assets/fonts/DejaVuSans.ttf")).ok()
    })
    .as_ref()
}

/// Height of one line of text of font size `size_px` (ascent - descent), in pixels.
pub fn line_height(size_px: f32) -> f32 {
    match font() {
        Some(f) if size_px.is_finite() && size_px > 0.0 => {
            let s = f.as_scaled(PxScale::from(size_px));
            s.ascent() - s.descent()
        }
        _ => 0.0,
    }
}

/// Width of `text` in the embedded font at `size_px` (advances and kerning), in whole pixels
/// rounded up. Control characters take no space.
pub fn text_width(size_px: f32, text: &str) -> u32 {
    let Some(f) = font() else { return 0 };
    if !size_px.is_finite() || size_px <= 0.0 {
        return 0;
    }
    let s = f.as_scaled(PxScale::from(size_px));
    let mut x = 0.0f32;
    let mut prev = None;
    for ch in text.chars().filter(|c| !c.is_control()) {
        let id = s.glyph_id(ch);
        if let Some(p) = prev {
            x += s.kern(p, id);
        }
        x += s.h_advance(id);
        prev = Some(id);
    }
    x.max(0.0).ceil() as u32
}

/// Draws one line of `text` with the embedded font (DejaVu Sans) at `size_px` pixels (em
/// height), its line box's top-left corner at pixel `(x, y)` (the baseline is one ascent
/// below `y`), anti-aliased, blended in `rgba`, clipped to the image. Control characters
/// (including newlines) are skipped. Returns the advance width drawn, in pixels (as
/// [`text_width`]).
pub fn draw_text(
    img: &mut RgbaImage,
    x: i32,
    y: i32,
    size_px: f32,
    text: &str,
    rgba: Rgba<u8>,
) -> u32 {
    let Some(f) = font() else { return 0 };
    if !size_px.is_finite() || size_px <= 0.0 || size_px > 4096.0 {
        return 0;
    }
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    let s = f.as_scaled(PxScale::from(size_px));
    let baseline = y as f32 + s.ascent();
    let mut pen = x as f32;
    let mut prev = None;
    for ch in text.chars().filter(|c| !c.is_control()) {
        let id = s.glyph_id(ch);
        if let Some(p) = prev {
            pen += s.kern(p, id);
        }
        let glyph = id.with_scale_and_position(s.scale(), ab_glyph::point(pen, baseline));
        pen += s.h_advance(id);
        prev = Some(id);
        let Some(outlined) = f.outline_glyph(glyph) else {
            continue;
        };
        let bounds = outlined.px_bounds();
        let (gx, gy) = (bounds.min.x as i64, bounds.min.y as i64);
        if gx >= w || gy >= h || bounds.max.x < 0.0 || bounds.max.y < 0.0 {
            continue;
        }
        outlined.draw(|dx, dy, cov| {
            let px = gx + i64::from(dx);
            let py = gy + i64::from(dy);
            if px >= 0 && py >= 0 && px < w && py < h {
                blend(img, px as u32, py as u32, rgba, cov);
            }
        });
    }
    (pen - x as f32).max(0.0).ceil() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_rect_is_blend_at_every_pixel() {
        let mut seed = 99u32;
        let img = RgbaImage::from_fn(13, 9, |_, _| {
            let mut c = [0u8; 4];
            for v in &mut c {
                seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                *v = (seed >> 16) as u8;
            }
            Rgba(c)
        });
        let rect = Rect {
            x: -2,
            y: 3,
            w: 9,
            h: 10,
        };
        for c in [
            [10, 200, 90, 0],
            [10, 200, 90, 1],
            [250, 3, 77, 140],
            [1, 2, 3, 255],
        ] {
            let c = Rgba(c);
            let mut want = img.clone();
            for y in 3..9 {
                for x in 0..7 {
                    blend(&mut want, x, y, c, 1.0);
                }
            }
            let mut got = img.clone();
            fill_rect(&mut got, rect, c);
            assert_eq!(got, want, "colour {c:?}");
        }
    }

    fn blank(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_pixel(w, h, Rgba([0, 0, 0, 255]))
    }

    #[test]
    fn horizontal_line_covers_its_row() {
        let mut img = blank(20, 10);
        let c = Rgba([200, 100, 50, 255]);
        draw_line(&mut img, (2.0, 5.0), (17.0, 5.0), 3.0, c);
        for x in 2..=17 {
            assert_eq!(*img.get_pixel(x, 5), c, "x {x}");
            assert_eq!(*img.get_pixel(x, 4), c);
            assert_eq!(*img.get_pixel(x, 6), c);
            assert_eq!(*img.get_pixel(x, 8), Rgba([0, 0, 0, 255]));
        }
        assert_eq!(*img.get_pixel(0, 5), Rgba([0, 0, 0, 255]));
    }

    #[test]
    fn diagonal_line_is_antialiased_and_symmetric() {
        let mut img = blank(32, 32);
        let c = Rgba([255, 255, 255, 255]);
        draw_line(&mut img, (4.0, 4.0), (27.0, 27.0), 1.0, c);
        assert_eq!(*img.get_pixel(15, 15), c);
        let off = img.get_pixel(16, 15)[0];
        assert!(off > 0 && off < 255, "edge pixel partly covered: {off}");
        assert_eq!(img.get_pixel(16, 15), img.get_pixel(15, 16));
        assert_eq!(img.get_pixel(20, 4)[0], 0);
    }

    #[test]
    fn degenerate_draws_do_not_panic() {
        let mut img = blank(10, 10);
        let c = Rgba([255, 0, 0, 255]);
        draw_line(&mut img, (f32::NAN, 0.0), (3.0, 3.0), 2.0, c);
        draw_line(&mut img, (0.0, 0.0), (3.0, 3.0), -1.0, c);
        draw_line(&mut img, (-1e30, -1e30), (1e30, 1e30), 2.0, c);
        draw_line(&mut img, (-50.0, -50.0), (-40.0, -45.0), 2.0, c);
        draw_line(&mut img, (5.0, 5.0), (5.0, 5.0), 2.0, c);
        assert_eq!(*img.get_pixel(5, 5), c);
        draw_circle(&mut img, (5.0, 5.0), f32::INFINITY, 1.0, c);
        draw_circle(&mut img, (1e9, 5.0), 3.0, 1.0, c);
        fill_triangle(&mut img, (0.0, 0.0), (1.0, 1.0), (2.0, 2.0), c);
        draw_arrow(&mut img, (1.0, 1.0), (1.0, 1.0), 2.0, 4.0, c);
        draw_arrow(&mut img, (1.0, 1.0), (8.0, 8.0), 2.0, f32::NAN, c);
        fill_rect(
            &mut img,
            Rect {
                x: -5,
                y: 8,
                w: u32::MAX,
                h: u32::MAX,
            },
            c,
        );
        assert_eq!(*img.get_pixel(9, 9), c);
        let mut empty = RgbaImage::new(0, 0);
        draw_line(&mut empty, (0.0, 0.0), (3.0, 3.0), 2.0, c);
        draw_text(&mut empty, 0, 0, 12.0, "abc", c);
        assert_eq!(draw_text(&mut img, 0, 0, f32::NAN, "abc", c), 0);
    }

    #[test]
    fn ring_has_hole() {
        let mut img = blank(21, 21);
        let c = Rgba([255, 255, 0, 255]);
        draw_circle(&mut img, (10.0, 10.0), 6.0, 1.5, c);
        assert_eq!(*img.get_pixel(16, 10), c);
        assert_eq!(*img.get_pixel(10, 4), c);
        assert_eq!(img.get_pixel(10, 10)[0], 0);
    }

    #[test]
    fn triangle_fills_inside_only() {
        let mut img = blank(20, 20);
        let c = Rgba([0, 0, 255, 255]);
        fill_triangle(&mut img, (2.0, 2.0), (17.0, 2.0), (2.0, 17.0), c);
        assert_eq!(*img.get_pixel(5, 5), c);
        assert_eq!(img.get_pixel(16, 16)[2], 0);
        // Either winding gives the same result.
        let mut img2 = blank(20, 20);
        fill_triangle(&mut img2, (2.0, 2.0), (2.0, 17.0), (17.0, 2.0), c);
        assert_eq!(img, img2);
    }

    #[test]
    fn text_width_grows_with_text_and_size() {
        let a = text_width(16.0, "t 3.40 s");
        let b = text_width(16.0, "t 3.40 s  e1 0.012 m");
        let c = text_width(32.0, "t 3.40 s");
        assert!(a > 20 && b > a && c > a + a / 2, "{a} {b} {c}");
        assert_eq!(text_width(16.0, ""), 0);
        assert_eq!(text_width(16.0, "\n\t"), 0);
        let mut img = blank(200, 40);
        let drawn = draw_text(&mut img, 2, 2, 16.0, "t 3.40 s", Rgba([255, 255, 255, 255]));
        assert_eq!(drawn, a);
    }

    #[test]
    fn alpha_blend_halfway() {
        let mut img = blank(4, 4);
        fill_rect(
            &mut img,
            Rect {
                x: 0,
                y: 0,
                w: 4,
                h: 4,
            },
            Rgba([255, 255, 255, 128]),
        );
        let p = img.get_pixel(1, 1);
        assert!((127..=129).contains(&p[0]), "{p:?}");
        assert_eq!(p[3], 255);
    }
}
