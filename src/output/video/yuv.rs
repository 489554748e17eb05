//! RGB -> YUV: the I420 (4:2:0 planar) pictures fed to the H.264 encoder, BT.601 limited
//! range, integer maths.

use image::RgbaImage;
use openh264::formats::YUVSource;

/// An I420 (YUV 4:2:0 planar) picture of even size.
pub(super) struct I420 {
    /// Width, in pixels (even).
    pub(super) width: usize,
    /// Height, in pixels (even).
    pub(super) height: usize,
    /// Luma plane, `width` x `height`.
    pub(super) y: Vec<u8>,
    /// Cb plane, `width / 2` x `height / 2`.
    pub(super) u: Vec<u8>,
    /// Cr plane, `width / 2` x `height / 2`.
    pub(super) v: Vec<u8>,
}

impl I420 {
    /// A black-level picture of `width` x `height` (both even).
    pub(super) fn new(width: usize, height: usize) -> Self {
        I420 {
            width,
            height,
            y: vec![0; width * height],
            u: vec![0; width * height / 4],
            v: vec![0; width * height / 4],
        }
    }

    /// Fills the picture from `src` (at most one column and one row smaller: those are padded
    /// by repeating the last column/row), BT.601 limited range, integer maths.
    pub(super) fn fill_from(&mut self, src: &RgbaImage) {
        let (sw, sh) = (src.width() as usize, src.height() as usize);
        let raw = src.as_raw();
        let (w, h) = (self.width, self.height);
        if sw == 0 || sh == 0 || w == 0 || h == 0 {
            return;
        }
        // Source row `y`, the last one repeated below the picture.
        let row = |y: usize| &raw[y.min(sh - 1) * sw * 4..][..sw * 4];
        // The source's columns that the picture holds; a padded last column repeats the
        // source's last one.
        let n = w.min(sw);
        for y in 0..h {
            let src = row(y);
            let out = &mut self.y[y * w..(y + 1) * w];
            for (o, p) in out[..n].iter_mut().zip(src.chunks_exact(4)) {
                *o = luma(p);
            }
            let last = luma(&src[(sw - 1) * 4..]);
            out[n..].fill(last);
        }
        let cw = w / 2;
        // Chroma blocks whose two columns are both in the source.
        let pairs = cw.min(sw / 2);
        for cy in 0..h / 2 {
            let (r0, r1) = (row(2 * cy), row(2 * cy + 1));
            let (u, v) = (
                &mut self.u[cy * cw..(cy + 1) * cw],
                &mut self.v[cy * cw..(cy + 1) * cw],
            );
            for (cx, (a, b)) in r0
                .chunks_exact(8)
                .zip(r1.chunks_exact(8))
                .take(pairs)
                .enumerate()
            {
                (u[cx], v[cx]) = chroma([&a[..4], &a[4..], &b[..4], &b[4..]]);
            }
            for cx in pairs..cw {
                let px = |r: &'_ [u8], x: usize| {
                    let i = x.min(sw - 1) * 4;
                    [r[i], r[i + 1], r[i + 2]]
                };
                let (x0, x1) = (2 * cx, 2 * cx + 1);
                let q = [px(r0, x0), px(r0, x1), px(r1, x0), px(r1, x1)];
                (u[cx], v[cx]) = chroma([&q[0], &q[1], &q[2], &q[3]]);
            }
        }
    }
}

/// BT.601 limited-range luma of an RGB(A) pixel, integer maths.
#[inline(always)]
fn luma(p: &[u8]) -> u8 {
    let (r, g, b) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
    (((66 * r + 129 * g + 25 * b + 128) >> 8) + 16) as u8
}

/// BT.601 limited-range (Cb, Cr) of the rounded mean of four RGB(A) pixels, integer maths.
#[inline(always)]
fn chroma(p: [&[u8]; 4]) -> (u8, u8) {
    let mean = |k: usize| {
        (i32::from(p[0][k]) + i32::from(p[1][k]) + i32::from(p[2][k]) + i32::from(p[3][k]) + 2) >> 2
    };
    let (r, g, b) = (mean(0), mean(1), mean(2));
    (
        (((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128) as u8,
        (((112 * r - 94 * g - 18 * b + 128) >> 8) + 128) as u8,
    )
}

impl YUVSource for I420 {
    fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn strides(&self) -> (usize, usize, usize) {
        (self.width, self.width / 2, self.width / 2)
    }

    fn y(&self) -> &[u8] {
        &self.y
    }

    fn u(&self) -> &[u8] {
        &self.u
    }

    fn v(&self) -> &[u8] {
        &self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first form: every pixel read through one clamping accessor.
    fn reference(pic: &mut I420, src: &RgbaImage) {
        let (sw, sh) = (src.width() as usize, src.height() as usize);
        let raw = src.as_raw();
        let px = |x: usize, y: usize| {
            let i = (y.min(sh - 1) * sw + x.min(sw - 1)) * 4;
            (
                i32::from(raw[i]),
                i32::from(raw[i + 1]),
                i32::from(raw[i + 2]),
            )
        };
        let (w, h) = (pic.width, pic.height);
        for y in 0..h {
            for x in 0..w {
                let (r, g, b) = px(x, y);
                pic.y[y * w + x] = (((66 * r + 129 * g + 25 * b + 128) >> 8) + 16) as u8;
            }
        }
        let cw = w / 2;
        for cy in 0..h / 2 {
            for cx in 0..cw {
                let (x, y) = (2 * cx, 2 * cy);
                let p = [px(x, y), px(x + 1, y), px(x, y + 1), px(x + 1, y + 1)];
                let r = (p.iter().map(|q| q.0).sum::<i32>() + 2) >> 2;
                let g = (p.iter().map(|q| q.1).sum::<i32>() + 2) >> 2;
                let b = (p.iter().map(|q| q.2).sum::<i32>() + 2) >> 2;
                pic.u[cy * cw + cx] = (((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128) as u8;
                pic.v[cy * cw + cx] = (((112 * r - 94 * g - 18 * b + 128) >> 8) + 128) as u8;
            }
        }
    }

    #[test]
    fn i420_is_the_per_pixel_reference_on_even_and_padded_sizes() {
        // Pseudo-random colours, so that every channel and neighbour counts.
        let mut seed = 12345u32;
        for (sw, sh, w, h) in [
            (8, 6, 8, 6),
            (7, 5, 8, 6),
            (7, 6, 8, 6),
            (8, 5, 8, 6),
            (1, 1, 2, 2),
        ] {
            let img = RgbaImage::from_fn(sw, sh, |_, _| {
                let mut c = [0u8; 4];
                for v in &mut c {
                    seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                    *v = (seed >> 16) as u8;
                }
                image::Rgba(c)
            });
            let (mut fast, mut slow) = (I420::new(w, h), I420::new(w, h));
            fast.fill_from(&img);
            reference(&mut slow, &img);
            assert_eq!(fast.y, slow.y, "{sw} x {sh} into {w} x {h}: luma");
            assert_eq!(fast.u, slow.u, "{sw} x {sh} into {w} x {h}: Cb");
            assert_eq!(fast.v, slow.v, "{sw} x {sh} into {w} x {h}: Cr");
        }
    }

    #[test]
    fn i420_of_known_colours() {
        let mut img = RgbaImage::new(3, 3);
        for p in img.pixels_mut() {
            *p = image::Rgba([255, 255, 255, 255]);
        }
        img.put_pixel(0, 0, image::Rgba([0, 0, 0, 255]));
        let mut pic = I420::new(4, 4);
        pic.fill_from(&img);
        assert_eq!(pic.y[0], 16);
        assert_eq!(pic.y[1], 235);
        // Padding repeats the last column/row (white).
        assert_eq!(pic.y[3], 235);
        assert_eq!(pic.y[15], 235);
        assert!(pic.u.iter().chain(&pic.v).all(|&c| c == 128));
        let red = RgbaImage::from_pixel(2, 2, image::Rgba([255, 0, 0, 255]));
        let mut pic = I420::new(2, 2);
        pic.fill_from(&red);
        assert_eq!((pic.y[0], pic.u[0], pic.v[0]), (82, 90, 240));
    }
}
