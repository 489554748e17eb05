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
        let px = |x: usize, y: usize| {
            let i = (y.min(sh - 1) * sw + x.min(sw - 1)) * 4;
            (
                i32::from(raw[i]),
                i32::from(raw[i + 1]),
                i32::from(raw[i + 2]),
            )
        };
        let (w, h) = (self.width, self.height);
        for y in 0..h {
            let row = &mut self.y[y * w..(y + 1) * w];
            for (x, out) in row.iter_mut().enumerate() {
                let (r, g, b) = px(x, y);
                *out = (((66 * r + 129 * g + 25 * b + 128) >> 8) + 16) as u8;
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
                let i = cy * cw + cx;
                self.u[i] = (((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128) as u8;
                self.v[i] = (((112 * r - 94 * g - 18 * b + 128) >> 8) + 128) as u8;
            }
        }
    }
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
