//! The floor: an RGBA8 image made on the CPU (from the track, or a user's picture), laid on
//! the plane z = 0 of {G}, and its mip chain.
//!
//! Image convention: the image is a map seen from above, north up. Texel (i, j) (column i,
//! row j from the top) covers x in [i s, (i + 1) s] and y in [H - (j + 1) s, H - j s], where s
//! is [`FloorImage::metres_per_texel`] and H = rows * s; the image spans [0, cols s] x [0, H].
//!
//! Painting helpers (rings, arcs, discs, arbitrary per-texel edits) are anti-aliased with a
//! one-texel ramp on the signed distance to the shape's edge, and return the texel rectangle
//! they touched, so that a fault layer can draw into the floor and re-upload only that part
//! (see `Renderer::update_floor_region`).

use std::fmt;
use std::path::Path;

use image::{Rgba, RgbaImage};
use rayon::prelude::*;

use super::RenderError;

/// A rectangle of texels, `x0..x1` by `y0..y1` (exclusive ends), in image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TexelRect {
    /// First column.
    pub x0: u32,
    /// First row (from the top, i.e. the north edge).
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl TexelRect {
    /// True when it holds no texel.
    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }

    /// Width in texels.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    /// Height in texels.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, other: &TexelRect) -> TexelRect {
        if self.is_empty() {
            return *other;
        }
        if other.is_empty() {
            return *self;
        }
        TexelRect {
            x0: self.x0.min(other.x0),
            y0: self.y0.min(other.y0),
            x1: self.x1.max(other.x1),
            y1: self.y1.max(other.y1),
        }
    }

    /// The rectangle of the next (half-size) mip level that depends on this one.
    /// The rectangle cut to a `w` x `h` image.
    pub(crate) fn clamped(&self, w: u32, h: u32) -> TexelRect {
        TexelRect {
            x0: self.x0.min(w),
            y0: self.y0.min(h),
            x1: self.x1.min(w),
            y1: self.y1.min(h),
        }
    }

    fn next_level(&self, w: u32, h: u32) -> TexelRect {
        TexelRect {
            x0: (self.x0 / 2).min(w),
            y0: (self.y0 / 2).min(h),
            x1: self.x1.div_ceil(2).min(w),
            y1: self.y1.div_ceil(2).min(h),
        }
    }
}

/// The floor picture: RGBA8 texels of `metres_per_texel` metres on a side.
#[derive(Clone, PartialEq)]
pub struct FloorImage {
    /// Texels, row 0 at the north edge.
    pub rgba: RgbaImage,
    /// Edge length of one (square) texel, m.
    pub metres_per_texel: f64,
}

impl fmt::Debug for FloorImage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FloorImage")
            .field("texels", &self.rgba.dimensions())
            .field("metres_per_texel", &self.metres_per_texel)
            .finish()
    }
}

fn check_positive(what: &str, v: f64) -> Result<(), RenderError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(RenderError::InvalidFloor(format!(
            "{what} must be a positive finite number, got {v}"
        )))
    }
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), RenderError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(RenderError::InvalidFloor(format!(
            "{what} must be finite, got {v:?}"
        )))
    }
}

/// Largest floor image built on the CPU, texels (16384 x 16384, 1 GiB of RGBA8; the GPU may
/// take a coarser mip level if its texture size limit is lower, see the renderer).
pub const MAX_TEXELS: f64 = 16384.0 * 16384.0;

impl FloorImage {
    /// A uniform floor of `size` (m, x by y) in texels of `metres_per_texel` (m); the image is
    /// rounded up to whole texels, so its extent may exceed `size` by less than one texel.
    pub fn filled(
        size: [f64; 2],
        metres_per_texel: f64,
        rgb: [u8; 3],
    ) -> Result<Self, RenderError> {
        check_positive("floor size x", size[0])?;
        check_positive("floor size y", size[1])?;
        check_positive("metres per texel", metres_per_texel)?;
        let cols = (size[0] / metres_per_texel - 1e-9).ceil().max(1.0);
        let rows = (size[1] / metres_per_texel - 1e-9).ceil().max(1.0);
        if cols * rows > MAX_TEXELS || cols > f64::from(u32::MAX) || rows > f64::from(u32::MAX) {
            return Err(RenderError::InvalidFloor(format!(
                "a {} m x {} m floor at {metres_per_texel} m per texel needs {cols} x {rows} \
                 texels, more than {MAX_TEXELS}; use larger texels",
                size[0], size[1]
            )));
        }
        let (w, h) = (cols as u32, rows as u32);
        // Zeroed memory comes untouched from the system; the rows are then filled in
        // parallel (the stock 4 m floor is 64 MB: a single-threaded fill was a third of the
        // painting's time, most of it page faults).
        let mut raw = vec![0u8; w as usize * h as usize * 4];
        let texel = [rgb[0], rgb[1], rgb[2], 255];
        raw.par_chunks_mut(w as usize * 4)
            .with_min_len(16)
            .for_each(|row| {
                for px in row.chunks_exact_mut(4) {
                    px.copy_from_slice(&texel);
                }
            });
        let rgba = RgbaImage::from_raw(w, h, raw).expect("the buffer holds w x h texels");
        Ok(Self {
            rgba,
            metres_per_texel,
        })
    }

    /// The paper's track: a `floor_rgb` floor of `size` (m) with a circle of centre `center`
    /// (m in {G}), `radius` (m, to the middle of the paint) and `line_width` (m) in `line_rgb`,
    /// anti-aliased, in texels of `metres_per_texel` (m).
    pub fn from_circle(
        size: [f64; 2],
        center: [f64; 2],
        radius: f64,
        line_width: f64,
        floor_rgb: [u8; 3],
        line_rgb: [u8; 3],
        metres_per_texel: f64,
    ) -> Result<Self, RenderError> {
        check_finite("circle centre", &center)?;
        check_positive("circle radius", radius)?;
        check_positive("line width", line_width)?;
        let mut img = Self::filled(size, metres_per_texel, floor_rgb)?;
        img.paint_ring(center, radius, line_width, line_rgb, 1.0);
        Ok(img)
    }

    /// A user's picture (PNG, or JPEG/GIF) of the floor seen from above, north up, at
    /// `metres_per_pixel` (m). Missing or unreadable files give [`RenderError::FloorImage`].
    pub fn from_png(path: &Path, metres_per_pixel: f64) -> Result<Self, RenderError> {
        check_positive("metres per pixel", metres_per_pixel)?;
        let err = |reason: String| RenderError::FloorImage {
            path: path.to_path_buf(),
            reason,
        };
        let reader = image::ImageReader::open(path)
            .map_err(|e| err(e.to_string()))?
            .with_guessed_format()
            .map_err(|e| err(e.to_string()))?;
        let rgba = reader.decode().map_err(|e| err(e.to_string()))?.to_rgba8();
        let (w, h) = rgba.dimensions();
        if w == 0 || h == 0 {
            return Err(err("the image is empty".to_string()));
        }
        Ok(Self {
            rgba,
            metres_per_texel: metres_per_pixel,
        })
    }

    /// Size in texels (columns, rows).
    pub fn dimensions(&self) -> [u32; 2] {
        let (w, h) = self.rgba.dimensions();
        [w, h]
    }

    /// Extent on the floor, m (x, y).
    pub fn extent(&self) -> [f64; 2] {
        let [w, h] = self.dimensions();
        [
            f64::from(w) * self.metres_per_texel,
            f64::from(h) * self.metres_per_texel,
        ]
    }

    /// Centre of texel (column `i`, row `j`) in {G}, m.
    pub fn texel_center(&self, i: u32, j: u32) -> [f64; 2] {
        let s = self.metres_per_texel;
        let h = f64::from(self.rgba.height());
        [(f64::from(i) + 0.5) * s, (h - f64::from(j) - 0.5) * s]
    }

    /// The texels whose centres may lie in the box `min`..`max` (m in {G}), grown by one texel
    /// on each side, clamped to the image (possibly empty).
    pub fn texel_rect(&self, min: [f64; 2], max: [f64; 2]) -> TexelRect {
        let s = self.metres_per_texel;
        let [w, h] = self.dimensions();
        let hm = f64::from(h) * s;
        let clamp = |v: f64, hi: u32| -> u32 {
            if v.is_nan() || v <= 0.0 {
                0
            } else {
                (v.min(f64::from(hi))) as u32
            }
        };
        TexelRect {
            x0: clamp((min[0] / s).floor() - 1.0, w),
            x1: clamp((max[0] / s).ceil() + 1.0, w),
            y0: clamp(((hm - max[1]) / s).floor() - 1.0, h),
            y1: clamp(((hm - min[1]) / s).ceil() + 1.0, h),
        }
    }

    /// Calls `f(centre_m, texel)` for every texel of `rect` (clamped to the image), row by
    /// row; the general hook for faults (gaps, fading, stains) that the helpers do not cover.
    /// Returns the clamped rectangle.
    pub fn map_region(
        &mut self,
        rect: TexelRect,
        mut f: impl FnMut([f64; 2], &mut Rgba<u8>),
    ) -> TexelRect {
        let [w, h] = self.dimensions();
        let r = rect.clamped(w, h);
        for j in r.y0..r.y1 {
            for i in r.x0..r.x1 {
                let c = self.texel_center(i, j);
                f(c, self.rgba.get_pixel_mut(i, j));
            }
        }
        r
    }

    /// Blends `rgb` with opacity `alpha` (0..1) into every texel, weighted by the coverage
    /// given by `signed_distance` (m; negative inside the shape), over `rect`. `annulus`, when
    /// given, bounds the texels the shape can cover (see [`Annulus`]); the others are not
    /// looked at.
    fn paint_sdf(
        &mut self,
        rect: TexelRect,
        rgb: [u8; 3],
        alpha: f64,
        annulus: Option<Annulus>,
        signed_distance: impl Fn([f64; 2]) -> f64 + Sync,
    ) -> TexelRect {
        let s = self.metres_per_texel;
        let alpha = if alpha.is_finite() {
            alpha.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let paint = |p: [f64; 2], px: &mut [u8]| {
            let cover = (0.5 - signed_distance(p) / s).clamp(0.0, 1.0) * alpha;
            blend_texel(px, rgb, cover);
        };
        let [w, h] = self.dimensions();
        let r = rect.clamped(w, h);
        // Each texel on its own (the bytes of `map_region`): a large shape's rows in
        // parallel, a small one's (a path's 8-texel rows) on this thread.
        const PARALLEL_TEXELS: u64 = 1 << 16;
        if u64::from(r.width()) * u64::from(r.height()) < PARALLEL_TEXELS {
            return self.map_region(r, |p, px| paint(p, &mut px.0));
        }
        let pitch = w as usize * 4;
        let (a, b) = (r.x0 as usize * 4, r.x1 as usize * 4);
        let this = &*self;
        let centre = |i: u32, j: u32| this.texel_center(i, j);
        let centres: Vec<[f64; 2]> = (r.x0..r.x1).map(|i| centre(i, 0)).collect();
        let rows_y: Vec<f64> = (r.y0..r.y1).map(|j| centre(r.x0, j)[1]).collect();
        let raw: &mut [u8] = &mut self.rgba;
        raw[r.y0 as usize * pitch..r.y1 as usize * pitch]
            .par_chunks_mut(pitch)
            .with_min_len(8)
            .enumerate()
            .for_each(|(k, row)| {
                // The centres of row k: the first row's x, this row's y.
                let y = rows_y[k];
                let row = &mut row[a..b];
                let spans = match annulus {
                    Some(an) => an.spans(y, s, r.x0, r.x1),
                    None => [(r.x0, r.x1), (r.x1, r.x1)],
                };
                for (i0, i1) in spans {
                    let (k0, k1) = ((i0 - r.x0) as usize, (i1 - r.x0) as usize);
                    for (px, c) in row[4 * k0..4 * k1]
                        .chunks_exact_mut(4)
                        .zip(&centres[k0..k1])
                    {
                        paint([c[0], y], px);
                    }
                }
            });
        r
    }

    /// Paints a full ring (a circular line) of centre `center` (m), mid radius `radius` (m)
    /// and width `width` (m) in `rgb` at opacity `alpha` (0..1). Returns the touched texels.
    pub fn paint_ring(
        &mut self,
        center: [f64; 2],
        radius: f64,
        width: f64,
        rgb: [u8; 3],
        alpha: f64,
    ) -> TexelRect {
        let reach = radius + width / 2.0 + self.metres_per_texel;
        let rect = self.texel_rect(
            [center[0] - reach, center[1] - reach],
            [center[0] + reach, center[1] + reach],
        );
        let hw = width / 2.0;
        let annulus = Annulus::of_ring(center, radius, hw, self.metres_per_texel);
        self.paint_sdf(rect, rgb, alpha, Some(annulus), |p| {
            let r = (p[0] - center[0]).hypot(p[1] - center[1]);
            (r - radius).abs() - hw
        })
    }

    /// Paints the arc of a ring from angle `start` to `end` (rad, counter-clockwise from +x of
    /// {G} around `center`; `end` may exceed `start` by up to 2 pi), e.g. floor colour over a
    /// stretch of line for a gap, or a faded colour for worn paint. Returns the touched texels.
    #[allow(clippy::too_many_arguments)]
    pub fn paint_ring_arc(
        &mut self,
        center: [f64; 2],
        radius: f64,
        width: f64,
        start: f64,
        end: f64,
        rgb: [u8; 3],
        alpha: f64,
    ) -> TexelRect {
        use std::f64::consts::TAU;
        let span = end - start;
        if !(span.is_finite() && span > 0.0) {
            return TexelRect::default();
        }
        let span = span.min(TAU);
        let reach = radius + width / 2.0 + self.metres_per_texel;
        let rect = self.texel_rect(
            [center[0] - reach, center[1] - reach],
            [center[0] + reach, center[1] + reach],
        );
        let hw = width / 2.0;
        // The arc's distance is at least the ring's (`radial` below): the ring's annulus
        // bounds it too.
        let annulus = Annulus::of_ring(center, radius, hw, self.metres_per_texel);
        self.paint_sdf(rect, rgb, alpha, Some(annulus), |p| {
            arc_distance(p, center, radius, hw, start, span)
        })
    }

    /// Paints a line of `width` (m) along `pieces` (lines and arcs in {G}, m) in `rgb` at
    /// opacity `alpha` (0..1), with the same one-texel ramp on the signed distance as
    /// [`FloorImage::paint_ring`] (an open end is round); where pieces meet or cross, the distance is the nearest
    /// piece's, so joins and crossings are painted once. Returns the touched texels.
    ///
    /// The cost follows the paint, not the number of pieces times the floor: the floor is
    /// halved again and again down to blocks of at most 8 x 8 texels, each part keeping only
    /// the pieces that come within reach of it (a texel is painted only within half the width
    /// and half a texel of a piece), and a texel stops looking at pieces once one covers it
    /// fully. The bytes are those of testing every piece at every texel.
    ///
    /// A long painting (a path of many pieces) looks at the run's stop token
    /// ([`crate::stop::requested`]) before each block and each of its rows and ends early
    /// when it is set, leaving the floor part painted: the caller then checks the token
    /// ([`crate::stop::check`]).
    pub fn paint_path(
        &mut self,
        pieces: &[crate::geometry::path::Piece],
        width: f64,
        rgb: [u8; 3],
        alpha: f64,
    ) -> TexelRect {
        /// Largest side of a block painted texel by texel, texels.
        const LEAF: u32 = 8;
        let s = self.metres_per_texel;
        let hw = width / 2.0;
        // A texel's cover is above 0 only within hw + s / 2 of a piece (see `paint_sdf`);
        // a block keeps the pieces within this reach of it, a texel to spare for rounding.
        let reach = hw + 1.5 * s;
        let [w, h] = self.dimensions();
        let hm = f64::from(h) * s;
        let boxes: Vec<([f64; 2], [f64; 2])> = pieces.iter().map(|p| p.bbox()).collect();
        // The block's extent in {G}, m (min, max), its texel centres inside.
        let extent = |r: &TexelRect| {
            (
                [f64::from(r.x0) * s, hm - f64::from(r.y1) * s],
                [f64::from(r.x1) * s, hm - f64::from(r.y0) * s],
            )
        };
        // Whether piece `i` may come within `reach` of the block `lo..hi`: its box does,
        // and its distance from the block's centre is at most the half diagonal plus reach.
        let near = |i: usize, lo: [f64; 2], hi: [f64; 2]| {
            let (blo, bhi) = boxes[i];
            if blo[0] - reach > hi[0]
                || bhi[0] + reach < lo[0]
                || blo[1] - reach > hi[1]
                || bhi[1] + reach < lo[1]
            {
                return false;
            }
            let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
            let half_diagonal = 0.5 * (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
            pieces[i].distance(c) <= half_diagonal + reach
        };
        let root = TexelRect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let (lo, hi) = extent(&root);
        let all: Vec<u32> = (0..pieces.len())
            .filter(|&i| near(i, lo, hi))
            .map(|i| i as u32)
            .collect();
        let mut touched = TexelRect::default();
        let mut todo = vec![(root, all)];
        while let Some((rect, list)) = todo.pop() {
            if crate::stop::requested() {
                return touched;
            }
            if rect.width() <= LEAF && rect.height() <= LEAF {
                // Row by row, so that a stop is seen within a row's work even in a block
                // that every piece reaches (the same texels as the block at once).
                for y in rect.y0..rect.y1 {
                    if y > rect.y0 && crate::stop::requested() {
                        return touched;
                    }
                    let row = TexelRect {
                        y0: y,
                        y1: y + 1,
                        ..rect
                    };
                    // Full cover once a piece is within hw - s / 2: nearer ones change
                    // nothing.
                    let r = self.paint_sdf(row, rgb, alpha, None, |p| {
                        let mut d = f64::INFINITY;
                        for &i in &list {
                            d = d.min(pieces[i as usize].distance(p));
                            if (d - hw) / s <= -0.5 {
                                break;
                            }
                        }
                        d - hw
                    });
                    touched = touched.union(&r);
                }
                continue;
            }
            // Halve the longer side.
            let halves = if rect.width() >= rect.height() {
                let xm = rect.x0 + rect.width() / 2;
                [TexelRect { x1: xm, ..rect }, TexelRect { x0: xm, ..rect }]
            } else {
                let ym = rect.y0 + rect.height() / 2;
                [TexelRect { y1: ym, ..rect }, TexelRect { y0: ym, ..rect }]
            };
            for half in halves {
                let (lo, hi) = extent(&half);
                let keep: Vec<u32> = list
                    .iter()
                    .copied()
                    .filter(|&i| near(i as usize, lo, hi))
                    .collect();
                if !keep.is_empty() {
                    todo.push((half, keep));
                }
            }
        }
        touched
    }

    /// Paints a disc of centre `center` and radius `radius` (m), e.g. a stain or an object.
    pub fn paint_disc(
        &mut self,
        center: [f64; 2],
        radius: f64,
        rgb: [u8; 3],
        alpha: f64,
    ) -> TexelRect {
        let reach = radius + self.metres_per_texel;
        let rect = self.texel_rect(
            [center[0] - reach, center[1] - reach],
            [center[0] + reach, center[1] + reach],
        );
        self.paint_sdf(rect, rgb, alpha, None, |p| {
            (p[0] - center[0]).hypot(p[1] - center[1]) - radius
        })
    }

    /// Paints an axis-aligned rectangle from `min` to `max` (m in {G}), e.g. an object lying on
    /// the floor. Returns the touched texels.
    pub fn paint_rect(
        &mut self,
        min: [f64; 2],
        max: [f64; 2],
        rgb: [u8; 3],
        alpha: f64,
    ) -> TexelRect {
        let s = self.metres_per_texel;
        let (lo, hi) = (
            [min[0].min(max[0]), min[1].min(max[1])],
            [min[0].max(max[0]), min[1].max(max[1])],
        );
        let rect = self.texel_rect([lo[0] - s, lo[1] - s], [hi[0] + s, hi[1] + s]);
        let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let h = [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0];
        self.paint_sdf(rect, rgb, alpha, None, |p| {
            let q = [(p[0] - c[0]).abs() - h[0], (p[1] - c[1]).abs() - h[1]];
            q[0].max(0.0).hypot(q[1].max(0.0)) + q[0].max(q[1]).min(0.0)
        })
    }
}

/// The texels a ring's paint can reach: those whose centre lies between `inner` and `outer`
/// (m) of `center` (m in {G}). A texel's cover is above 0 only within half a texel of the
/// ring's edge, so the bounds keep two texels to spare, and the column spans they give a
/// row one more column on each side: the texels left out are those the painting leaves as
/// they are.
#[derive(Debug, Clone, Copy)]
struct Annulus {
    center: [f64; 2],
    inner: f64,
    outer: f64,
}

impl Annulus {
    /// The annulus of a ring of mid radius `radius` and half width `half_width` (m) painted
    /// in texels of `s` m.
    fn of_ring(center: [f64; 2], radius: f64, half_width: f64, s: f64) -> Self {
        Self {
            center,
            inner: radius - half_width - 2.0 * s,
            outer: radius + half_width + 2.0 * s,
        }
    }

    /// The columns of `x0..x1` (texels of `s` m) whose centres on the row at height `y` (m)
    /// may lie in the annulus: two spans, left and right of the hole (an empty one as
    /// `(x1, x1)`); the whole row when the bounds are not finite.
    fn spans(&self, y: f64, s: f64, x0: u32, x1: u32) -> [(u32, u32); 2] {
        let none = [(x1, x1), (x1, x1)];
        if !(self.inner.is_finite() && self.outer.is_finite() && s > 0.0) {
            return [(x0, x1), (x1, x1)];
        }
        let dy = y - self.center[1];
        let dy2 = dy * dy;
        let o2 = self.outer * self.outer;
        if o2 < dy2 || dy2.is_nan() {
            return none;
        }
        let xo = (o2 - dy2).sqrt();
        // Column of a centre at x: x = (i + 0.5) s.
        let col = |x: f64| x / s - 0.5;
        let clamp = |v: f64| -> u32 {
            if v.is_nan() || v <= f64::from(x0) {
                x0
            } else if v >= f64::from(x1) {
                x1
            } else {
                v as u32
            }
        };
        let lo = clamp(col(self.center[0] - xo).floor() - 1.0);
        let hi = clamp(col(self.center[0] + xo).ceil() + 2.0);
        let i2 = self.inner * self.inner;
        if self.inner > 0.0 && i2 > dy2 {
            let xi = (i2 - dy2).sqrt();
            // The hole's columns, one short on each side.
            let h0 = clamp(col(self.center[0] - xi).ceil() + 1.0).max(lo);
            let h1 = clamp(col(self.center[0] + xi).floor()).min(hi);
            if h0 < h1 {
                return [(lo, h0), (h1, hi)];
            }
        }
        [(lo, hi), (hi, hi)]
    }
}

/// The floor to render: a picture stretched over [0, size x] x [0, size y] of {G} at z = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorSpec {
    /// Extent, m (x, y); must match the image's extent (see [`FloorSpec::validate`]).
    pub size: [f64; 2],
    /// The picture.
    pub image: FloorImage,
}

impl FloorSpec {
    /// The floor covered exactly by `image`.
    pub fn new(image: FloorImage) -> Self {
        Self {
            size: image.extent(),
            image,
        }
    }

    /// A circle track on a plain floor; see [`FloorImage::from_circle`].
    pub fn circle(
        size: [f64; 2],
        center: [f64; 2],
        radius: f64,
        line_width: f64,
        floor_rgb: [u8; 3],
        line_rgb: [u8; 3],
        metres_per_texel: f64,
    ) -> Result<Self, RenderError> {
        FloorImage::from_circle(
            size,
            center,
            radius,
            line_width,
            floor_rgb,
            line_rgb,
            metres_per_texel,
        )
        .map(Self::new)
    }

    /// A user's floor picture at `metres_per_pixel` (m); see [`FloorImage::from_png`].
    pub fn from_png(path: impl AsRef<Path>, metres_per_pixel: f64) -> Result<Self, RenderError> {
        FloorImage::from_png(path.as_ref(), metres_per_pixel).map(Self::new)
    }

    /// Checks that the size is positive and agrees with the image's extent (within 1e-6 of it).
    pub fn validate(&self) -> Result<(), RenderError> {
        check_positive("floor size x", self.size[0])?;
        check_positive("floor size y", self.size[1])?;
        check_positive("metres per texel", self.image.metres_per_texel)?;
        let e = self.image.extent();
        for k in 0..2 {
            if (self.size[k] - e[k]).abs() > 1e-6 * e[k].max(1.0) {
                return Err(RenderError::InvalidFloor(format!(
                    "floor size {:?} m does not match its image, {} x {} texels of {} m = {:?} m",
                    self.size,
                    self.image.rgba.width(),
                    self.image.rgba.height(),
                    self.image.metres_per_texel,
                    e
                )));
            }
        }
        Ok(())
    }
}

/// One 2 x 2 box-filter step: texel (i, j) of the result averages source texels
/// (2i..2i+1, 2j..2j+1), clamped at the edge (an odd last row or column is dropped).
/// Ends early, the rest of `rect` not written, once the run's stop token is set (a large
/// floor's first level takes a second; the caller then ends the run).
fn downsample_into(src: &RgbaImage, dst: &mut RgbaImage, rect: TexelRect) {
    if rect.is_empty() {
        return;
    }
    let (sw, sh) = (src.width() as usize, src.height() as usize);
    let dw = dst.width() as usize;
    let pitch = sw * 4;
    let s = src.as_raw();
    let d: &mut [u8] = dst;
    // Rows in parallel (each texel on its own: the same bytes); the workers look at the
    // caller's stop token, which is the caller thread's.
    let stop = crate::stop::current();
    let rows = &mut d[rect.y0 as usize * dw * 4..rect.y1 as usize * dw * 4];
    rows.par_chunks_mut(dw * 4)
        .with_min_len(16)
        .enumerate()
        .for_each(|(k, drow)| {
            let j = rect.y0 as usize + k;
            if stop.is_requested() {
                return;
            }
            let y0 = (2 * j).min(sh - 1);
            let y1 = (2 * j + 1).min(sh - 1);
            let (r0, r1) = (&s[y0 * pitch..][..pitch], &s[y1 * pitch..][..pitch]);
            let row = &mut drow[rect.x0 as usize * 4..rect.x1 as usize * 4];
            for (i, out) in (rect.x0 as usize..).zip(row.chunks_exact_mut(4)) {
                let x0 = (2 * i).min(sw - 1) * 4;
                let x1 = (2 * i + 1).min(sw - 1) * 4;
                for (k, o) in out.iter_mut().enumerate() {
                    let sum = u16::from(r0[x0 + k])
                        + u16::from(r0[x1 + k])
                        + u16::from(r1[x0 + k])
                        + u16::from(r1[x1 + k]);
                    *o = ((sum + 2) / 4) as u8;
                }
            }
        });
}

/// Number of levels of a full mip chain for a `w` x `h` image.
pub fn mip_level_count(w: u32, h: u32) -> u32 {
    32 - w.max(h).max(1).leading_zeros()
}

/// The size of every level of a full mip chain for a `w` x `h` image, level 0 first: each
/// half the last, at least 1 texel a side.
pub fn mip_sizes(w: u32, h: u32) -> Vec<(u32, u32)> {
    std::iter::successors(Some((w, h)), |&(w, h)| Some(half(w, h)))
        .take(mip_level_count(w, h) as usize)
        .collect()
}

/// The size of the mip level after one of `w` x `h` texels.
fn half(w: u32, h: u32) -> (u32, u32) {
    ((w / 2).max(1), (h / 2).max(1))
}

/// The full mip chain of `base` (level 0 is a copy), made with a 2 x 2 box filter in 8-bit
/// integer arithmetic, so it is the same on every adapter.
pub fn build_mips(base: &RgbaImage) -> Vec<RgbaImage> {
    let mut levels = Vec::with_capacity(mip_level_count(base.width(), base.height()) as usize);
    levels.push(base.clone());
    levels.extend(build_mips_above(base));
    levels
}

/// The mip levels above level 0 of [`build_mips`] (level 1 first), without a copy of `base`.
pub fn build_mips_above(base: &RgbaImage) -> Vec<RgbaImage> {
    let (w, h) = base.dimensions();
    let n = mip_level_count(w, h) as usize;
    let mut levels: Vec<RgbaImage> = Vec::with_capacity(n.saturating_sub(1));
    for _ in 1..n {
        let next = next_mip(levels.last().unwrap_or(base));
        levels.push(next);
    }
    levels
}

/// The mip level after `src` (half its size, at least 1 texel per side): the 2 x 2 box
/// filter of [`build_mips`], one level at a time.
pub fn next_mip(src: &RgbaImage) -> RgbaImage {
    let (sw, sh) = src.dimensions();
    let (dw, dh) = half(sw, sh);
    let mut dst = RgbaImage::new(dw, dh);
    downsample_into(
        src,
        &mut dst,
        TexelRect {
            x0: 0,
            y0: 0,
            x1: dw,
            y1: dh,
        },
    );
    dst
}

/// Blends `rgb` into the texel `px` (RGBA8; alpha kept) with weight `cover` (0..1; nothing
/// at or below 0), each channel rounded to 8 bits.
fn blend_texel(px: &mut [u8], rgb: [u8; 3], cover: f64) {
    if cover > 0.0 {
        for (c, &target) in px.iter_mut().zip(rgb.iter()) {
            let v = f64::from(*c) + (f64::from(target) - f64::from(*c)) * cover;
            *c = v.round().clamp(0.0, 255.0) as u8;
        }
    }
}

/// Signed distance (m) from floor point `p` to the band of half-width `hw` (m) along the arc
/// of `radius` about `center` that starts at angle `start` and spans `span` rad
/// counter-clockwise: the larger of the radial distance to the band and the distance along
/// the circle past the arc's nearer end (negative inside).
fn arc_distance(p: [f64; 2], center: [f64; 2], radius: f64, hw: f64, start: f64, span: f64) -> f64 {
    use std::f64::consts::TAU;
    let (dx, dy) = (p[0] - center[0], p[1] - center[1]);
    let r = dx.hypot(dy);
    let radial = (r - radius).abs() - hw;
    // Angle of p measured from `start`, in [0, 2 pi).
    let a = (dy.atan2(dx) - start).rem_euclid(TAU);
    let angular = if a <= span {
        -(a.min(span - a)) * r
    } else {
        (a - span).min(TAU - a) * r
    };
    radial.max(angular)
}

/// Copies `rect` of `base` into level 0 of `levels` and recomputes the texels of every
/// level that depend on it. Returns the changed rectangle per level. (The renderer keeps no
/// level 0 and calls [`update_mips_above`]; this full-chain form is the tests' reference.)
#[cfg(test)]
fn update_mips(levels: &mut [RgbaImage], base: &RgbaImage, rect: TexelRect) -> Vec<TexelRect> {
    let Some((level0, above)) = levels.split_first_mut() else {
        return Vec::new();
    };
    let (w, h) = level0.dimensions();
    let r = rect.clamped(w, h);
    for j in r.y0..r.y1 {
        for i in r.x0..r.x1 {
            level0.put_pixel(i, j, *base.get_pixel(i, j));
        }
    }
    update_mips_above(above, level0, r)
}

/// Recomputes the texels of the levels above level 0 (`above`, level 1 first, as
/// [`build_mips_above`] makes them) that depend on the texels `rect` of `base`, level 0
/// itself. Returns the changed rectangle per level, level 0 (`rect` clamped to `base`) first.
pub fn update_mips_above(
    above: &mut [RgbaImage],
    base: &RgbaImage,
    rect: TexelRect,
) -> Vec<TexelRect> {
    let mut out = Vec::with_capacity(above.len() + 1);
    let (w, h) = base.dimensions();
    let mut r = rect.clamped(w, h);
    out.push(r);
    for k in 0..above.len() {
        let (lw, lh) = above[k].dimensions();
        r = r.next_level(lw, lh);
        let (before, after) = above.split_at_mut(k);
        let src = before.last().unwrap_or(base);
        downsample_into(src, &mut after[0], r);
        out.push(r);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_track() -> FloorImage {
        // 0.5 m floor, 2 mm texels, circle of radius 0.15 m, 0.02 m line.
        FloorImage::from_circle(
            [0.5, 0.5],
            [0.25, 0.25],
            0.15,
            0.02,
            [200, 200, 200],
            [0, 0, 0],
            0.002,
        )
        .unwrap()
    }

    #[test]
    fn circle_is_where_the_maths_says() {
        let img = small_track();
        assert_eq!(img.dimensions(), [250, 250]);
        let s = img.metres_per_texel;
        for j in 0..250 {
            for i in 0..250 {
                let c = img.texel_center(i, j);
                let r = (c[0] - 0.25).hypot(c[1] - 0.25);
                let d = (r - 0.15).abs() - 0.01;
                let v = img.rgba.get_pixel(i, j).0[0];
                if d < -s {
                    assert_eq!(v, 0, "inside the line at {c:?}");
                } else if d > s {
                    assert_eq!(v, 200, "outside the line at {c:?}");
                }
            }
        }
        // Total paint equals the annulus area within a fraction of a percent.
        let ink: f64 = img
            .rgba
            .pixels()
            .map(|p| f64::from(200 - p.0[0]) / 200.0)
            .sum::<f64>()
            * s
            * s;
        let area = std::f64::consts::TAU * 0.15 * 0.02;
        assert!((ink - area).abs() < 0.005 * area, "ink {ink} vs {area}");
    }

    #[test]
    fn the_circle_painted_as_a_path_is_the_ring() {
        // Two exact half arcs give the ring's distance at every texel: the same bytes.
        let ring = small_track();
        let mut img = FloorImage::filled([0.5, 0.5], 0.002, [200, 200, 200]).unwrap();
        let route = crate::geometry::path::Route::circle([0.25, 0.25], 0.15);
        let r = img.paint_path(route.pieces(), 0.02, [0, 0, 0], 1.0);
        assert!(!r.is_empty());
        assert!(img == ring, "the path painting differs from the ring's");
    }

    #[test]
    fn paths_paint_lines_joins_and_crossings_once() {
        use crate::geometry::path::PathShape;
        let s = 0.002;
        let mut img = FloorImage::filled([1.0, 1.0], s, [200, 200, 200]).unwrap();
        // A plus sign: two lines crossing at (0.5, 0.5), the horizontal one in two pieces.
        let shape = PathShape::parse("M 0.1 0.5 H 0.5 H 0.9 M 0.5 0.1 V 0.9").unwrap();
        let pieces: Vec<_> = shape.pieces().copied().collect();
        img.paint_path(&pieces, 0.02, [0, 0, 0], 1.0);
        let ink: f64 = img
            .rgba
            .pixels()
            .map(|p| f64::from(200 - p.0[0]) / 200.0)
            .sum::<f64>()
            * s
            * s;
        // Two 0.8 m x 0.02 m bands with round ends (a disc of 1 cm radius per band), minus
        // the 0.02 m x 0.02 m square of the crossing, painted once.
        let area = 2.0 * 0.8 * 0.02 + 2.0 * std::f64::consts::PI * 1e-4 - 0.02 * 0.02;
        assert!((ink - area).abs() < 0.002 * area, "ink {ink} vs {area}");
        // Full paint on the centreline at the join and the crossing; none 2 cm away.
        let at = |x: f64, y: f64| img.rgba.get_pixel((x / s) as u32, ((1.0 - y) / s) as u32).0[0];
        assert_eq!(at(0.5, 0.5), 0);
        assert_eq!(at(0.3, 0.5), 0);
        assert_eq!(at(0.3, 0.53), 200);
        assert_eq!(at(0.05, 0.5), 200, "nothing past the line's end");
    }

    /// The painting as [`FloorImage::paint_path`] defines it, the plain way: every piece at
    /// every texel of the floor.
    fn paint_path_plainly(
        img: &mut FloorImage,
        pieces: &[crate::geometry::path::Piece],
        width: f64,
        rgb: [u8; 3],
        alpha: f64,
    ) {
        let [w, h] = img.dimensions();
        let hw = width / 2.0;
        let all = TexelRect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        img.paint_sdf(all, rgb, alpha, None, |p| {
            pieces
                .iter()
                .map(|q| q.distance(p))
                .fold(f64::INFINITY, f64::min)
                - hw
        });
    }

    /// `paint_sdf`'s blend, texel by texel on this thread over the whole floor: the
    /// reference for the row-parallel painter and its annulus spans.
    fn paint_plainly(
        img: &mut FloorImage,
        rgb: [u8; 3],
        alpha: f64,
        signed_distance: impl Fn([f64; 2]) -> f64,
    ) {
        let s = img.metres_per_texel;
        let [w, h] = img.dimensions();
        let all = TexelRect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        img.map_region(all, |p, px| {
            let cover = (0.5 - signed_distance(p) / s).clamp(0.0, 1.0) * alpha;
            blend_texel(&mut px.0, rgb, cover);
        });
    }

    /// Rings and arcs large enough for the row-parallel painter, which looks only at the
    /// texels of each row within the ring's annulus: the bytes of painting every texel on
    /// one thread, for rings inside the floor, cut by its edges, thinner than a texel, and
    /// wider than their radius.
    #[test]
    fn ring_painting_in_parallel_spans_gives_the_plain_bytes() {
        use std::f64::consts::TAU;
        let mut base = FloorImage::filled([0.9, 0.7], 0.002, [200, 190, 180]).unwrap();
        // A floor that is not uniform, so that every blend shows.
        base.map_region(
            TexelRect {
                x0: 0,
                y0: 0,
                x1: 450,
                y1: 350,
            },
            |p, px| px.0[1] = ((p[0] * 997.0 + p[1] * 331.0) as u32 % 251) as u8,
        );
        let rings: [([f64; 2], f64, f64); 5] = [
            ([0.45, 0.35], 0.3, 0.02),
            ([0.1, 0.6], 0.45, 0.03),
            ([0.45, 0.35], 0.28, 0.0013),
            ([0.5, 0.3], 0.2, 0.5),
            ([0.4444, 0.3333], 0.2501, 0.0047),
        ];
        for (center, radius, width) in rings {
            let mut fast = base.clone();
            fast.paint_ring(center, radius, width, [10, 20, 30], 0.8);
            let mut plain = base.clone();
            let hw = width / 2.0;
            paint_plainly(&mut plain, [10, 20, 30], 0.8, |p| {
                ((p[0] - center[0]).hypot(p[1] - center[1]) - radius).abs() - hw
            });
            assert!(fast == plain, "ring {center:?} r {radius} w {width}");
            assert!(
                fast != base,
                "ring {center:?} r {radius} w {width} painted nothing"
            );
            let (start, end) = (1.0, 1.0 + 0.7 * TAU);
            let mut fast = base.clone();
            fast.paint_ring_arc(center, radius, width, start, end, [90, 0, 250], 1.0);
            let mut plain = base.clone();
            let span = end - start;
            paint_plainly(&mut plain, [90, 0, 250], 1.0, |p| {
                arc_distance(p, center, radius, hw, start, span)
            });
            assert!(fast == plain, "arc {center:?} r {radius} w {width}");
        }
    }

    /// Lines and arcs of every size, some off the floor, some crossing, a dense zigzag: the
    /// block painter gives the plain painter's bytes on a floor that is not uniform, and its
    /// rectangle holds every texel it changed.
    #[test]
    fn the_block_painter_paints_the_plain_painters_bytes() {
        use crate::geometry::path::{PathShape, Piece};
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(26);
        // 203 x 117 texels of 2 mm with a pattern, so that blending shows.
        let mut base = FloorImage::filled([0.406, 0.234], 0.002, [0, 0, 0]).unwrap();
        for (i, j, px) in base.rgba.enumerate_pixels_mut() {
            *px = Rgba([
                (i * 7 % 251) as u8,
                (j * 13 % 241) as u8,
                ((i + j) % 256) as u8,
                255,
            ]);
        }
        let mut pieces: Vec<Piece> = Vec::new();
        for _ in 0..40 {
            let a = [rng.gen_range(-0.05..0.45), rng.gen_range(-0.05..0.28)];
            let len = if rng.gen_bool(0.5) { 0.01 } else { 0.3 };
            let b = [
                a[0] + rng.gen_range(-len..len),
                a[1] + rng.gen_range(-len..len),
            ];
            pieces.push(Piece::Line {
                a,
                b,
                curvature: 0.0,
            });
            pieces.push(Piece::Arc {
                center: [rng.gen_range(0.0..0.4), rng.gen_range(0.0..0.23)],
                radius: rng.gen_range(0.001..0.2),
                start: rng.gen_range(-7.0..7.0),
                sweep: rng.gen_range(-6.5..6.5),
            });
        }
        // A zigzag of 400 short chords in a 4 cm square, many pieces per texel.
        let mut zig = String::from("M 0.3 0.1");
        for k in 1..=400 {
            let x = if k % 2 == 1 { 0.34 } else { 0.3 };
            zig.push_str(&format!(" L {x} {}", 0.1 + 0.04 * f64::from(k) / 400.0));
        }
        pieces.extend(PathShape::parse(&zig).unwrap().pieces().copied());
        for (width, alpha) in [(0.02, 1.0), (0.0005, 1.0), (0.011, 0.6), (0.004, 0.0)] {
            let mut fast = base.clone();
            let mut plain = base.clone();
            let rect = fast.paint_path(&pieces, width, [250, 10, 120], alpha);
            paint_path_plainly(&mut plain, &pieces, width, [250, 10, 120], alpha);
            assert!(
                fast == plain,
                "width {width}, alpha {alpha}: the bytes differ"
            );
            let mut changed = 0;
            for (i, j, px) in fast.rgba.enumerate_pixels() {
                if px != base.rgba.get_pixel(i, j) {
                    changed += 1;
                    assert!(
                        (rect.x0..rect.x1).contains(&i) && (rect.y0..rect.y1).contains(&j),
                        "texel ({i}, {j}) changed outside {rect:?}"
                    );
                }
            }
            assert_eq!(changed > 0, alpha > 0.0, "width {width}, alpha {alpha}");
        }
    }

    /// A stop asked for before the painting leaves the floor as it was.
    #[test]
    fn a_requested_stop_ends_the_painting() {
        let mut img = FloorImage::filled([0.5, 0.5], 0.002, [200, 200, 200]).unwrap();
        let before = img.clone();
        let route = crate::geometry::path::Route::circle([0.25, 0.25], 0.15);
        let token = crate::stop::StopToken::new();
        token.request();
        let _scope = crate::stop::enter(token);
        let r = img.paint_path(route.pieces(), 0.02, [0, 0, 0], 1.0);
        assert!(r.is_empty() && img == before);
    }

    #[test]
    fn north_is_up() {
        let img = FloorImage::filled([1.0, 2.0], 0.5, [1, 2, 3]).unwrap();
        assert_eq!(img.dimensions(), [2, 4]);
        assert_eq!(img.texel_center(0, 0), [0.25, 1.75]);
        assert_eq!(img.texel_center(1, 3), [0.75, 0.25]);
        let r = img.texel_rect([0.6, 0.1], [0.9, 0.4]);
        assert!(r.x0 <= 1 && r.x1 == 2 && r.y0 <= 3 && r.y1 == 4, "{r:?}");
    }

    #[test]
    fn arc_paints_only_its_angles() {
        let mut img = small_track();
        let before = img.clone();
        // Erase the quarter from 0 to 90 degrees.
        let rect = img.paint_ring_arc(
            [0.25, 0.25],
            0.15,
            0.03,
            0.0,
            std::f64::consts::FRAC_PI_2,
            [200, 200, 200],
            1.0,
        );
        assert!(!rect.is_empty());
        let probe = |img: &FloorImage, ang: f64| {
            let x = 0.25 + 0.15 * ang.cos();
            let y = 0.25 + 0.15 * ang.sin();
            let i = (x / 0.002) as u32;
            let j = ((0.5 - y) / 0.002) as u32;
            img.rgba.get_pixel(i, j).0[0]
        };
        assert_eq!(probe(&img, 0.7), 200, "gap painted");
        assert_eq!(probe(&img, 2.0), 0, "outside the arc untouched");
        assert_eq!(probe(&img, -0.5), 0, "outside the arc untouched");
        assert_eq!(probe(&before, 0.7), 0);
    }

    #[test]
    fn rect_covers_its_box() {
        let mut img = FloorImage::filled([1.0, 1.0], 0.01, [200, 200, 200]).unwrap();
        let r = img.paint_rect([0.2, 0.6], [0.4, 0.7], [10, 20, 30], 1.0);
        assert!(!r.is_empty());
        // Texel centres well inside / outside.
        let at = |img: &FloorImage, x: f64, y: f64| {
            img.rgba
                .get_pixel((x / 0.01) as u32, ((1.0 - y) / 0.01) as u32)
                .0
        };
        assert_eq!(at(&img, 0.3, 0.65), [10, 20, 30, 255]);
        assert_eq!(at(&img, 0.3, 0.55), [200, 200, 200, 255]);
        assert_eq!(at(&img, 0.45, 0.65), [200, 200, 200, 255]);
        // Exactly 0.2 m x 0.1 m of paint.
        let ink: f64 = img
            .rgba
            .pixels()
            .map(|p| f64::from(200 - p.0[0]) / 190.0)
            .sum::<f64>();
        assert!((ink * 1e-4 - 0.02).abs() < 2e-4, "{ink}");
    }

    #[test]
    fn mips_follow_the_box_filter_texel_by_texel() {
        // Odd sizes (the last row or column is dropped) and every channel.
        let (w, h) = (37u32, 22u32);
        let base = RgbaImage::from_fn(w, h, |x, y| {
            let v = (x * 7919 + y * 104_729) ^ (x * y * 31);
            Rgba([v as u8, (v >> 8) as u8, (v >> 3) as u8, (x * 13 + y) as u8])
        });
        let levels = build_mips(&base);
        for k in 1..levels.len() {
            let (src, dst) = (&levels[k - 1], &levels[k]);
            let (sw, sh) = src.dimensions();
            for j in 0..dst.height() {
                for i in 0..dst.width() {
                    let (x0, x1) = ((2 * i).min(sw - 1), (2 * i + 1).min(sw - 1));
                    let (y0, y1) = ((2 * j).min(sh - 1), (2 * j + 1).min(sh - 1));
                    for c in 0..4 {
                        let sum: u16 = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
                            .iter()
                            .map(|&(x, y)| u16::from(src.get_pixel(x, y).0[c]))
                            .sum();
                        assert_eq!(dst.get_pixel(i, j).0[c], ((sum + 2) / 4) as u8);
                    }
                }
            }
        }
    }

    #[test]
    fn mips_halve_and_average() {
        let mut base = RgbaImage::new(4, 2);
        base.put_pixel(0, 0, Rgba([0, 0, 0, 255]));
        base.put_pixel(1, 0, Rgba([100, 0, 0, 255]));
        base.put_pixel(0, 1, Rgba([100, 0, 0, 255]));
        base.put_pixel(1, 1, Rgba([200, 0, 0, 255]));
        let levels = build_mips(&base);
        assert_eq!(levels.len(), 3);
        assert_eq!(levels[1].dimensions(), (2, 1));
        assert_eq!(levels[2].dimensions(), (1, 1));
        assert_eq!(levels[1].get_pixel(0, 0).0[0], 100);
        assert_eq!(mip_level_count(4096, 4096), 13);
        assert_eq!(mip_level_count(1, 1), 1);
        assert_eq!(mip_level_count(5, 3), 3);
    }

    #[test]
    fn region_update_matches_a_full_rebuild() {
        let mut img = small_track();
        let mut levels = build_mips(&img.rgba);
        let rect = img.paint_disc([0.31, 0.2], 0.03, [90, 40, 10], 0.8);
        update_mips(&mut levels, &img.rgba, rect);
        let full = build_mips(&img.rgba);
        assert_eq!(levels, full);
        // The same without a copy of level 0.
        let mut img = small_track();
        let mut above = build_mips_above(&img.rgba);
        assert_eq!(above[..], build_mips(&img.rgba)[1..]);
        let rect = img.paint_disc([0.12, 0.3], 0.04, [10, 90, 40], 0.6);
        let rects = update_mips_above(&mut above, &img.rgba, rect);
        assert_eq!(rects.len(), above.len() + 1);
        assert_eq!(above[..], build_mips(&img.rgba)[1..]);
    }

    #[test]
    fn rejects_bad_floors() {
        assert!(FloorImage::filled([0.0, 1.0], 0.01, [0; 3]).is_err());
        assert!(FloorImage::filled([1.0, 1.0], f64::NAN, [0; 3]).is_err());
        assert!(FloorImage::filled([1e6, 1.0], 1e-3, [0; 3]).is_err());
        let mut spec = FloorSpec::new(small_track());
        assert!(spec.validate().is_ok());
        spec.size = [0.6, 0.5];
        assert!(spec.validate().is_err());
    }
}
