//! The ideal pinhole's views drawn on the CPU straight from the tiled floor, for adapters
//! whose raster is itself a CPU pass (lavapipe, llvmpipe).
//!
//! The view of a [`PixyCamera`] with nothing but the floor in sight (no obstacle in the
//! scene, no lens overlay) is, per pixel centre, the floor point its ray meets, sampled as the
//! GPU's trilinear sampler samples the floor texture: the bilinear sample of the mip level
//! that matches the pixel's footprint blended with the next coarser one. One homography takes
//! pixel coordinates to floor texel coordinates (see [`sensor::floor_homography`]); the level
//! of detail is the footprint at the image centre ([`sensor::floor_lod_at`]), which is exact
//! across the image for a camera looking straight down (the floor is then parallel to the
//! image plane) and within a hundredth of a level for the chassis' small tilts. The taps are
//! those of the sensor models' floor source ([`sensor::FloorSource`]), so both read one
//! picture the same way.
//!
//! Most of a view is uniform paint. Pixels go in blocks of [`BLOCK`] x [`BLOCK`]: a homography
//! maps the block's convex hull of pixel centres onto the convex quad of its four corners'
//! images, so the box of those four bounds every sample of the block, and when the floor's
//! uniformity pyramid says that every texel those samples read (at both levels) holds one
//! value per channel, the block is that colour with no texel loads, exactly the value the
//! loads would give. A block that is not uniform is split in four down to [`MIN_BLOCK`] x
//! [`MIN_BLOCK`] pixels; such a block in tiles the pyramid calls mixed is told uniform from
//! its texels themselves ([`FloorMap`]'s `uniform_texels`), else taken pixel by pixel. On
//! paper-fig5 a twelfth of the pixels were sampled one by one with the pyramid alone, a
//! twentieth with the texel test (measured: 25,300 and 9,300 of the 197,000 a frame).
//!
//! The frames differ from the GPU raster's by the GPU's own approximations (8-bit filter
//! weights, its level-of-detail arithmetic): within the golden tolerance, see
//! `tests/it/render_fast.rs`.

use image::RgbaImage;
use nalgebra::Matrix3;
use rayon::prelude::*;

use super::camera::{validate_cameras, PixyCamera};
use super::floormap::FloorMap;
use super::sensor::{self, CameraPose, FloorSource, FloorTaps};
use super::RenderError;

/// Side of the blocks whose uniformity is told from the pyramid before any pixel is sampled,
/// pixels.
pub const BLOCK: usize = 16;
/// The smallest block: not split further, told uniform from its texels or taken pixel by
/// pixel (2 and 8 measured no faster on paper-fig5).
pub const MIN_BLOCK: usize = 4;
/// Margin (texels) added to a block's box for the f32 rounding of the sample positions.
const MARGIN: f32 = 0.01;

/// The pose of a camera as the GPU raster places it: straight down with the image top along
/// `yaw`, or its `orientation` (camera axes x = image right, y = image down, z = optical axis).
pub fn camera_pose(cam: &PixyCamera) -> CameraPose {
    match cam.orientation {
        None => CameraPose::straight_down(cam.lens, cam.yaw),
        Some(rotation) => CameraPose {
            position: cam.lens.into(),
            rotation,
        },
    }
}

/// Focal lengths (px) of `cam`'s pinhole: the image half-size over tan of the half field of
/// view, per axis.
fn focal(cam: &PixyCamera) -> [f64; 2] {
    let t = cam.tan_half();
    let [w, h] = cam.resolution.map(f64::from);
    [w / (2.0 * t[0]), h / (2.0 * t[1])]
}

/// The level of detail of `cam`'s view of a floor of `metres_per_texel` (log2 of the level-0
/// texels a pixel covers at the image centre, as [`sensor::floor_lod_at`]): the levels up to
/// its ceiling must be made before [`draw_views`].
pub fn view_lod(cam: &PixyCamera, metres_per_texel: f64) -> f64 {
    sensor::floor_lod_at(focal(cam), &camera_pose(cam), metres_per_texel)
}

/// One view's plan: the taps of its levels and the homography from pixel coordinates
/// (pixel centres at i + 0.5) to texel coordinates of the finer level.
struct ViewPlan<'a> {
    taps: FloorTaps<'a>,
    /// Row-major 3 x 3, homogeneous; the third coordinate is negative where the ray goes
    /// down.
    h: [f32; 9],
    /// Image size, px.
    size: [usize; 2],
    /// The colour beyond the floor, RGBA.
    background: [u8; 4],
}

impl<'a> ViewPlan<'a> {
    /// The plan of `cam`'s view of `map` (its levels made).
    fn new(map: &'a FloorMap, cam: &PixyCamera) -> Self {
        let bg = map.background();
        let pose = camera_pose(cam);
        let f = focal(cam);
        let lod = sensor::floor_lod_at(f, &pose, map.metres_per_texel());
        let source = FloorSource::new(map, lod);
        let size = map.level(source.level).map_or([1, 1], |l| l.size());
        let to_texels = sensor::floor_homography(&pose, map.extent(), size);
        let [w, h] = cam.resolution.map(f64::from);
        // Pixel coordinates to the ray (x_n, y_n, 1): the principal point at the image
        // centre, as the GPU's projection puts it.
        let from_pixels = Matrix3::new(
            1.0 / f[0],
            0.0,
            -w / (2.0 * f[0]),
            0.0,
            1.0 / f[1],
            -h / (2.0 * f[1]),
            0.0,
            0.0,
            1.0,
        );
        let m = to_texels * from_pixels;
        ViewPlan {
            taps: FloorTaps::new(source),
            h: std::array::from_fn(|k| m[(k / 3, k % 3)] as f32),
            size: cam.resolution.map(|v| v as usize),
            background: [bg[0], bg[1], bg[2], 255],
        }
    }
}

impl ViewPlan<'_> {
    /// Texel coordinates and the homogeneous third coordinate of pixel position (`x`, `y`).
    #[inline(always)]
    fn project(&self, x: f32, y: f32) -> (f32, f32, f32) {
        let m = &self.h;
        let qz = m[6] * x + m[7] * y + m[8];
        (
            (m[0] * x + m[1] * y + m[2]) / qz,
            (m[3] * x + m[4] * y + m[5]) / qz,
            qz,
        )
    }

    /// The one colour every sample with positions in the box `bx` x `by` (texel coordinates,
    /// inside the floor) takes, when the pyramid tells it for each channel, or with `texels`
    /// the texels themselves (for the smallest blocks, in tiles the pyramid calls mixed).
    #[inline(always)]
    fn uniform_rgb(&self, bx: [f32; 2], by: [f32; 2], texels: bool) -> Option<[u8; 3]> {
        let one = |ch| {
            if texels {
                self.taps.uniform_box_texels(ch, bx, by)
            } else {
                self.taps.uniform_box(ch, bx, by)
            }
        };
        Some([one(0)?, one(1)?, one(2)?])
    }

    /// Draws the block `r` of `band`.
    fn block(&self, band: &mut Band, r: Rect) {
        let [w, h] = self.taps.size();
        let y0 = band.first + r.y0;
        let (xa, xb) = (r.x0 as f32 + 0.5, (r.x0 + r.w) as f32 - 0.5);
        let (ya, yb) = (y0 as f32 + 0.5, (y0 + r.h) as f32 - 0.5);
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        let mut down = true;
        for (x, y) in [(xa, ya), (xb, ya), (xa, yb), (xb, yb)] {
            let (u, v, qz) = self.project(x, y);
            // NaN fails both.
            down &= qz < 0.0 && u.is_finite() && v.is_finite();
            lo = [lo[0].min(u), lo[1].min(v)];
            hi = [hi[0].max(u), hi[1].max(v)];
        }
        if down {
            let (bx, by) = (
                [lo[0] - MARGIN, hi[0] + MARGIN],
                [lo[1] - MARGIN, hi[1] + MARGIN],
            );
            if bx[1] < 0.0 || bx[0] > w || by[1] < 0.0 || by[0] > h {
                // Every sample misses the floor.
                return band.fill(r, self.background);
            }
            if bx[0] >= 0.0 && bx[1] <= w && by[0] >= 0.0 && by[1] <= h {
                if let Some([cr, cg, cb]) = self.uniform_rgb(bx, by, false) {
                    return band.fill(r, [cr, cg, cb, 255]);
                }
                // The smallest blocks, in mixed tiles: from the texels themselves.
                if r.w <= MIN_BLOCK && r.h <= MIN_BLOCK {
                    if let Some([cr, cg, cb]) = self.uniform_rgb(bx, by, true) {
                        return band.fill(r, [cr, cg, cb, 255]);
                    }
                }
            }
            if r.w > MIN_BLOCK || r.h > MIN_BLOCK {
                for q in r.quarters() {
                    self.block(band, q);
                }
                return;
            }
        }
        self.pixels(band, r);
    }

    /// Samples every pixel of the block `r` of `band` (see [`Self::block`]).
    fn pixels(&self, band: &mut Band, r: Rect) {
        let [w, h] = self.taps.size();
        let bg = self.taps.background();
        let data = [self.taps.data(0), self.taps.data(1), self.taps.data(2)];
        for y in r.y0..r.y0 + r.h {
            let py = (band.first + y) as f32 + 0.5;
            let row = band.row(y);
            for x in r.x0..r.x0 + r.w {
                let (u, v, qz) = self.project(x as f32 + 0.5, py);
                let inside = qz < 0.0 && u >= 0.0 && u <= w && v >= 0.0 && v <= h;
                let px = &mut row[4 * x..4 * x + 4];
                for ch in 0..3 {
                    let s = if inside {
                        self.taps.trilinear(ch, data[ch], u, v)
                    } else {
                        bg[ch]
                    };
                    px[ch] = to_u8(s);
                }
                px[3] = 255;
            }
        }
    }
}

/// A block of pixels: its top-left pixel (`x0` from the image's left, `y0` from its band's
/// first row) and its size, px.
#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
}

impl Rect {
    /// The block cut in four (the halves rounded up first; empty parts left out).
    fn quarters(self) -> impl Iterator<Item = Rect> {
        let (hw, hh) = (self.w.div_ceil(2), self.h.div_ceil(2));
        [
            (0, 0, hw, hh),
            (hw, 0, self.w - hw, hh),
            (0, hh, hw, self.h - hh),
            (hw, hh, self.w - hw, self.h - hh),
        ]
        .into_iter()
        .filter(|&(_, _, w, h)| w > 0 && h > 0)
        .map(move |(dx, dy, w, h)| Rect {
            x0: self.x0 + dx,
            y0: self.y0 + dy,
            w,
            h,
        })
    }
}

/// The image rows of one block row, RGBA.
struct Band<'a> {
    data: &'a mut [u8],
    /// Bytes a row.
    stride: usize,
    /// The image row of the band's first.
    first: usize,
}

impl Band<'_> {
    /// Row `y` of the band (counted from its first).
    #[inline(always)]
    fn row(&mut self, y: usize) -> &mut [u8] {
        &mut self.data[y * self.stride..][..self.stride]
    }

    /// Fills the block `r` with `rgba`.
    fn fill(&mut self, r: Rect, rgba: [u8; 4]) {
        for y in r.y0..r.y0 + r.h {
            for px in self.row(y)[4 * r.x0..][..4 * r.w].chunks_exact_mut(4) {
                px.copy_from_slice(&rgba);
            }
        }
    }
}

/// A sampled value (0..255) as an 8-bit channel, rounded to nearest (halves up) as a unorm
/// target stores it; without a libm call (`f32::round` is one on the baseline x86-64).
#[inline(always)]
fn to_u8(v: f32) -> u8 {
    // NaN and negatives to 0 (`max` takes the number over a NaN), at most 255.
    #[allow(clippy::manual_clamp)]
    let c = v.max(0.0).min(255.0);
    // 0 <= c <= 255: the truncation is the floor and c - floor(c) is exact.
    let i = c as u32;
    (i + u32::from(c - i as f32 >= 0.5)) as u8
}

/// Draws the views of `cams` (looking at the floor only: their overlays are not drawn) from
/// the tiled floor `map` into `out` (RGBA8, opaque, each resized to its camera's resolution),
/// the three in parallel, block rows as the work items. The levels up to the ceiling of each
/// camera's [`view_lod`] must be made ([`FloorMap::ensure_level`]). A camera that fails its
/// checks ([`PixyCamera::validate`]) is an error, as it is for the raster.
pub fn draw_views(
    map: &FloorMap,
    cams: &[PixyCamera],
    out: &mut [RgbaImage],
) -> Result<(), RenderError> {
    validate_cameras(cams)?;
    let plans: Vec<ViewPlan> = cams.iter().map(|cam| ViewPlan::new(map, cam)).collect();
    let mut items: Vec<(&ViewPlan, usize, &mut [u8])> = Vec::new();
    for (plan, img) in plans.iter().zip(out.iter_mut()) {
        let [w, h] = plan.size;
        if img.dimensions() != (w as u32, h as u32) {
            *img = RgbaImage::new(w as u32, h as u32);
        }
        let stride = 4 * w;
        for (k, rows) in img.chunks_mut(stride * BLOCK).enumerate() {
            items.push((plan, k * BLOCK, rows));
        }
    }
    items.into_par_iter().for_each(|(plan, first, data)| {
        let [w, h] = plan.size;
        let mut band = Band {
            data,
            stride: 4 * w,
            first,
        };
        let bh = BLOCK.min(h - first);
        for x0 in (0..w).step_by(BLOCK) {
            let r = Rect {
                x0,
                y0: 0,
                w: BLOCK.min(w - x0),
                h: bh,
            };
            plan.block(&mut band, r);
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::floor::FloorImage;
    use nalgebra::{Rotation3, Vector3};

    /// A floor of 2 mm texels with a ring of line paint, a band, speckles and colour in each
    /// channel, 1.6 m x 1.2 m.
    fn floor() -> FloorImage {
        let rgba = RgbaImage::from_fn(800, 600, |x, y| {
            let (fx, fy) = (f64::from(x) - 400.0, f64::from(y) - 300.0);
            let ring = ((fx * fx + fy * fy).sqrt() - 200.0).abs() < 6.0;
            let band = (x + 2 * y) % 211 < 3;
            let speck = (x * 7 + y * 13) % 389 == 0;
            let v = if ring {
                25
            } else if band {
                90
            } else if speck {
                150
            } else {
                210
            };
            image::Rgba([v, v - 5, v / 2 + 40, 255])
        });
        FloorImage {
            rgba,
            metres_per_texel: 0.002,
        }
    }

    /// Every pixel of the plan sampled one by one (no blocks).
    fn pixel_by_pixel(plan: &ViewPlan, cam: &PixyCamera) -> RgbaImage {
        let [w, h] = cam.resolution;
        let mut img = RgbaImage::new(w, h);
        let mut band = Band {
            data: &mut img,
            stride: 4 * w as usize,
            first: 0,
        };
        let r = Rect {
            x0: 0,
            y0: 0,
            w: w as usize,
            h: h as usize,
        };
        plan.pixels(&mut band, r);
        img
    }

    fn cameras() -> Vec<PixyCamera> {
        let tilted = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.05)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -0.03)
            * CameraPose::straight_down([0.0, 0.0, 0.0], 0.4).rotation;
        let mut cams = vec![
            // Magnified (level 0 alone), blended between two levels, high (coarser levels).
            PixyCamera::new([0.8, 0.6, 0.2], 0.3),
            PixyCamera::new([0.8, 0.2, 0.45], 2.0),
            PixyCamera::new([1.0, 0.7, 1.3], -0.7),
            // Over the floor's edge (the background in view), and an odd image size.
            PixyCamera::new([1.55, 1.15, 0.45], 0.9),
        ];
        cams[3].resolution = [101, 37];
        let mut t = PixyCamera::new([0.7, 0.5, 0.45], 0.4);
        t.orientation = Some(tilted);
        cams.push(t);
        cams
    }

    #[test]
    fn blocks_give_the_bytes_of_sampling_every_pixel() {
        let mut map = FloorMap::new(&floor(), [60, 70, 80]);
        map.ensure_level(8);
        let cams = cameras();
        let mut out = vec![RgbaImage::new(1, 1); cams.len()];
        draw_views(&map, &cams, &mut out).unwrap();
        let mut blended = false;
        for (k, (cam, img)) in cams.iter().zip(&out).enumerate() {
            let plan = ViewPlan::new(&map, cam);
            blended |= plan.taps.size()[0] < 800.0;
            let want = pixel_by_pixel(&plan, cam);
            assert_eq!(img.dimensions(), want.dimensions(), "camera {k}");
            let differing = img
                .pixels()
                .zip(want.pixels())
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(differing, 0, "camera {k}: {differing} pixels differ");
            // Not a blank picture: the ring, the band or the background is in view.
            let first = img.get_pixel(0, 0);
            assert!(
                img.pixels().any(|p| p != first),
                "camera {k} sees one colour"
            );
        }
        assert!(blended, "a view samples a coarser level");
        // The background where the rays miss the floor.
        assert!(out[3].pixels().any(|p| p.0 == [60, 70, 80, 255]));
    }

    #[test]
    fn a_uniform_floor_is_its_colour_everywhere_and_the_levels_are_blended() {
        let flat = FloorImage {
            rgba: RgbaImage::from_pixel(1000, 800, image::Rgba([200, 100, 50, 255])),
            metres_per_texel: 0.001,
        };
        let mut map = FloorMap::new(&flat, [1, 2, 3]);
        map.ensure_level(8);
        let cams = [PixyCamera::new([0.5, 0.4, 0.45], 0.2)];
        let mut out = vec![RgbaImage::new(1, 1)];
        draw_views(&map, &cams, &mut out).unwrap();
        assert!(out[0].pixels().all(|p| p.0 == [200, 100, 50, 255]));
        // Between two levels the view's level of detail is fractional.
        let lod = view_lod(&cams[0], 0.001);
        assert!(lod > 0.0 && lod.fract() > 0.0, "lod {lod}");
    }

    #[test]
    fn a_camera_below_the_floor_is_refused_as_by_the_raster() {
        let mut map = FloorMap::new(&floor(), [0, 0, 0]);
        map.ensure_level(1);
        let cams = [PixyCamera::new([0.5, 0.5, -0.1], 0.0)];
        let mut out = vec![RgbaImage::new(1, 1)];
        let e = draw_views(&map, &cams, &mut out).unwrap_err().to_string();
        assert!(
            e.contains("camera 1") && e.contains("above the floor"),
            "{e}"
        );
    }

    #[test]
    fn to_u8_rounds_halves_up_and_saturates() {
        assert_eq!(to_u8(0.49), 0);
        assert_eq!(to_u8(0.5), 1);
        assert_eq!(to_u8(254.5), 255);
        assert_eq!(to_u8(300.0), 255);
        assert_eq!(to_u8(-3.0), 0);
        assert_eq!(to_u8(f32::NAN), 0);
        assert_eq!(to_u8(127.0), 127);
    }
}
