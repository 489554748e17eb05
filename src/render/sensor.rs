//! The Pixy2's optics and sensor on top of the pinhole renderer: lens distortion, lateral
//! chromatic aberration, vignetting, the lamp, room light, exposure and gain, auto exposure,
//! shot and read noise, motion blur and the rolling shutter, sampled into the raw Bayer
//! mosaic the firmware reads, and the 2 x 2 debayered video view PixyMon shows.
//!
//! How a frame is made (two passes):
//! 1. the GPU renders one pinhole view per camera (a [`PixyCamera`](super::PixyCamera) with
//!    the camera's attitude) wide enough for every ray of the distorted field at every pose
//!    of the exposure, at the sensor's own pixel density;
//! 2. on the CPU, every sensor pixel (632 x 416 for the stock frame, Bayer B G / G R: row 0
//!    blue at even columns and green at odd, row 1 green at even and red at odd) takes the
//!    undistorted ray of its colour from a lookup table computed once per camera model
//!    ([`SensorGeometry`], Newton undistortion of the convention in
//!    [`crate::vision::calib::Distortion`]), follows it to the floor from the camera pose of
//!    each sub-exposure that falls inside its row's exposure window (the floor is a plane, so
//!    each sub-exposure is one homography into the pass-1 view), and averages the bilinear
//!    samples of its colour channel. Then light (vignetting x (ambient + lamp)), exposure x gain,
//!    lens overlays, seeded noise, and 8-bit rounding.
//!
//! The line program reads only the greens of sensor rows 4r and 4r + 1 (`vision::capture`):
//! [`expose_working`] makes just those samples, straight into the 636 x 104 working image, with
//! the same per-pixel kernel as the full frame ([`expose`]), so the bytes are those of capturing
//! the full frame. [`expose_reference`] is the plain per-pixel loop both are tested against.
//!
//! Lens overlays (occlusion, glare) are drawn in the sensor image here, at the same positions
//! (video pixels) and with the same edge profile as the pinhole renderer's overlay shader.
//! Noise is a counter-based hash of (seed, frame, camera, pixel), so it is deterministic and
//! independent of the thread split.

use image::RgbaImage;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use super::camera::{Overlay, OverlayBlend, OverlayShape};
use super::floormap::{FloorMap, MapLevel, Quad};
use crate::config::{CameraParams, REFERENCE_EXPOSURE_MS};
use crate::vision::calib::Distortion;

/// Where a camera is: the lens position in {G} (m) and the rotation from the camera's axes
/// (x = image right, y = image down, z = optical axis) to {G}.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraPose {
    /// Lens centre in {G}, m.
    pub position: Vector3<f64>,
    /// Camera axes to {G}.
    pub rotation: Rotation3<f64>,
}

impl CameraPose {
    /// A camera looking straight down from `lens` (m in {G}) with the image top along `yaw`
    /// (rad), as [`super::PixyCamera::new`] places it.
    pub fn straight_down(lens: [f64; 3], yaw: f64) -> Self {
        let (s, c) = yaw.sin_cos();
        let m = Matrix3::new(s, -c, 0.0, -c, -s, 0.0, 0.0, 0.0, -1.0);
        Self {
            position: Vector3::from(lens),
            rotation: Rotation3::from_matrix_unchecked(m),
        }
    }

    /// Floor point (z = 0, m in {G}) along the camera ray `(x_n, y_n, 1)`, or `None` when the
    /// ray does not go down.
    pub fn floor_point(&self, ray: [f64; 2]) -> Option<[f64; 2]> {
        let d = self.rotation * Vector3::new(ray[0], ray[1], 1.0);
        if d.z >= -1e-9 {
            return None;
        }
        let s = -self.position.z / d.z;
        Some([self.position.x + s * d.x, self.position.y + s * d.y])
    }
}

/// Bayer colour of sensor pixel (column, row): 0 red, 1 green, 2 blue (B G / G R).
pub fn bayer_channel(col: usize, row: usize) -> usize {
    match (row % 2, col % 2) {
        (0, 0) => 2,
        (1, 1) => 0,
        _ => 1,
    }
}

/// The per-model lookup: the undistorted ray of every sensor pixel for its colour, and the
/// vignetting factor. Made once per camera model and image size.
#[derive(Debug, Clone)]
pub struct SensorGeometry {
    /// Sensor size (columns, rows): twice the video frame.
    pub size: [usize; 2],
    /// Sensor focal lengths, px: `(W / 2) / tan(fov_x / 2)`, likewise y.
    pub focal: [f64; 2],
    rays: Vec<[f64; 2]>,
    rays32: Vec<[f32; 2]>,
    /// Per group of four sensor rows 4r .. 4r + 4: the rays of the greens of row 4r (odd
    /// columns), then those of row 4r + 1 (even columns), `size[0] / 2` each; the samples
    /// the line program's grabber reads, contiguous.
    green_rays: Vec<[f32; 2]>,
    /// [`splitmix`] of the sensor index of every sample of `green_rays`, in its order: the
    /// frame-independent half of [`gaussian`]'s hash, made once.
    green_hash: Vec<u64>,
    /// Per sensor row and column parity (`2 row + parity`), per block of [`BLOCK`] rays of
    /// that row's colour (`rays32` of the row's columns of that parity): how far the block's
    /// rays stray from the chord between its end rays ([`block_stray`]).
    strays: Vec<f32>,
    vignette: Vec<f32>,
    /// `vignette` per sensor row and column parity (`2 row + parity`), the row's columns of
    /// that parity one after the other, `size[0].div_ceil(2)` a run (the loops over one
    /// colour of a row then read it contiguously).
    vignette_runs: Vec<f32>,
    /// Largest |x_n|, |y_n| over all rays.
    pub extent: [f64; 2],
}

impl SensorGeometry {
    /// The lookup for a video frame of `video` px with pinhole field of view `fov_deg` and
    /// the effective camera `p`.
    pub fn new(video: [u32; 2], fov_deg: [f64; 2], p: &CameraParams) -> Self {
        let size = [2 * video[0] as usize, 2 * video[1] as usize];
        let th = [
            (0.5 * fov_deg[0].to_radians()).tan(),
            (0.5 * fov_deg[1].to_radians()).tan(),
        ];
        let focal = [size[0] as f64 / 2.0 / th[0], size[1] as f64 / 2.0 / th[1]];
        let lens = Distortion { k: p.distortion };
        let ca = p.chromatic_aberration;
        let scale = [1.0 + ca, 1.0, 1.0 - ca];
        let half = [size[0] as f64 / 2.0, size[1] as f64 / 2.0];
        let corner2 = half[0] * half[0] + half[1] * half[1];
        let mut rays = Vec::with_capacity(size[0] * size[1]);
        let mut vignette = Vec::with_capacity(size[0] * size[1]);
        let mut extent = [0f64; 2];
        for row in 0..size[1] {
            for col in 0..size[0] {
                let u = col as f64 + 0.5 - half[0];
                let v = row as f64 + 0.5 - half[1];
                let s = scale[bayer_channel(col, row)];
                let d = [u / focal[0] / s, v / focal[1] / s];
                let n = lens.undistort(d);
                extent[0] = extent[0].max(n[0].abs());
                extent[1] = extent[1].max(n[1].abs());
                rays.push(n);
                let r2 = (u * u + v * v) / corner2;
                vignette.push((1.0 - p.vignetting * r2) as f32);
            }
        }
        let rays32: Vec<[f32; 2]> = rays.iter().map(|r| [r[0] as f32, r[1] as f32]).collect();
        let mut green_rays = Vec::with_capacity(size[0] * size[1] / 4);
        let mut green_hash = Vec::with_capacity(size[0] * size[1] / 4);
        for r in 0..size[1] / 4 {
            let (top, bottom) = (4 * r, 4 * r + 1);
            let cols = (1..size[0])
                .step_by(2)
                .map(|c| top * size[0] + c)
                .chain((0..size[0]).step_by(2).map(|c| bottom * size[0] + c));
            for i in cols {
                green_rays.push(rays32[i]);
                green_hash.push(splitmix(i as u64));
            }
        }
        let mut strays = Vec::new();
        for row in 0..size[1] {
            for parity in 0..2 {
                let line: Vec<[f32; 2]> = rays32[row * size[0]..(row + 1) * size[0]]
                    .iter()
                    .skip(parity)
                    .step_by(2)
                    .copied()
                    .collect();
                strays.extend(line.chunks(BLOCK).map(block_stray));
            }
        }
        let half = size[0].div_ceil(2);
        let mut vignette_runs = vec![0f32; 2 * half * size[1]];
        for (i, &v) in vignette.iter().enumerate() {
            let (row, col) = (i / size[0], i % size[0]);
            vignette_runs[(2 * row + col % 2) * half + col / 2] = v;
        }
        Self {
            size,
            focal,
            rays,
            rays32,
            green_rays,
            green_hash,
            strays,
            vignette,
            vignette_runs,
            extent,
        }
    }

    /// The block strays of the rays of sensor row `row`'s columns of parity `parity`.
    fn row_strays(&self, row: usize, parity: usize) -> &[f32] {
        let per = self.size[0].div_ceil(2).div_ceil(BLOCK);
        let at = (2 * row + parity) * per;
        &self.strays[at.min(self.strays.len())..(at + per).min(self.strays.len())]
    }

    /// The undistorted ray `(x_n, y_n)` of sensor pixel (column, row).
    pub fn ray(&self, col: usize, row: usize) -> [f64; 2] {
        self.rays[row * self.size[0] + col]
    }

    /// Rays along the border of the sensor (and its centre), for bounds and motion.
    fn border_rays(&self) -> Vec<[f64; 2]> {
        let [w, h] = self.size;
        let mut out = vec![self.ray(w / 2, h / 2)];
        for k in 0..=16 {
            let c = (k * (w - 1)) / 16;
            let r = (k * (h - 1)) / 16;
            out.extend([
                self.ray(c, 0),
                self.ray(c, h - 1),
                self.ray(0, r),
                self.ray(w - 1, r),
            ]);
        }
        out
    }
}

/// The pass-1 pinhole view of one camera: its pose and intrinsics, and the picture.
#[derive(Debug, Clone)]
pub struct PinholeView {
    /// Pose the view was rendered from.
    pub pose: CameraPose,
    /// Focal lengths, px.
    pub focal: [f64; 2],
    /// Size, px.
    pub size: [u32; 2],
}

impl PinholeView {
    /// tan of the half fields of view (x, y) of this view.
    pub fn tan_half(&self) -> [f64; 2] {
        [
            f64::from(self.size[0]) / 2.0 / self.focal[0],
            f64::from(self.size[1]) / 2.0 / self.focal[1],
        ]
    }

    /// The homography from a ray `(x_n, y_n, 1)` of a camera at `pose` to this view's pixel
    /// coordinates (homogeneous), through the floor plane z = 0.
    fn homography(&self, pose: &CameraPose) -> Matrix3<f64> {
        let r1t = self.pose.rotation.inverse();
        let dc = r1t * (pose.position - self.pose.position);
        let rk = pose.rotation.matrix();
        // q ~ [R1^T (C_k - C_1) e_z^T - C_k,z R1^T] R_k r
        let ez_rk = rk.row(2).into_owned();
        let m = dc * ez_rk - r1t.matrix() * rk * pose.position.z;
        let k = Matrix3::new(
            self.focal[0],
            0.0,
            f64::from(self.size[0]) / 2.0,
            0.0,
            self.focal[1],
            f64::from(self.size[1]) / 2.0,
            0.0,
            0.0,
            1.0,
        );
        k * m
    }
}

/// Where a sensor pass takes its samples from.
#[derive(Debug, Clone, Copy)]
pub enum Source<'a> {
    /// The pass-1 pinhole view and its picture (the path with obstacles or overlays drawn
    /// in 3D, and the reference [`expose_reference`] reads).
    Pinhole {
        /// The view.
        view: &'a PinholeView,
        /// Its picture.
        picture: &'a RgbaImage,
    },
    /// The floor itself, through the floor homography of each sub-exposure (only the floor
    /// is in view).
    Floor(FloorSource<'a>),
}

/// The floor as a sensor pass samples it: the tiled picture and the mip level(s) that match
/// the footprint of a sensor pixel, as the GPU's trilinear sampler picks them.
#[derive(Debug, Clone, Copy)]
pub struct FloorSource<'a> {
    /// The tiled floor.
    pub map: &'a FloorMap,
    /// Level sampled (the finer of the two blended when `blend > 0`).
    pub level: usize,
    /// Weight of level `level + 1`, 0..1 (0: one bilinear sample of `level`).
    pub blend: f32,
}

impl<'a> FloorSource<'a> {
    /// The level(s) for a camera at `pose`: `lod` = log2 of the level-0 texels a sensor pixel
    /// covers at the image centre (see [`floor_lod`]); at or below 0 (magnification) level 0
    /// alone, else the two levels around it, blended by its fraction. The levels must be
    /// made ([`FloorMap::ensure_level`] of `lod.ceil()`).
    pub fn new(map: &'a FloorMap, lod: f64) -> Self {
        let top = map.level_count() - 1;
        if lod.is_nan() || lod <= 0.0 {
            return Self {
                map,
                level: 0,
                blend: 0.0,
            };
        }
        let level = (lod.floor() as usize).min(top);
        let blend = if level >= top {
            0.0
        } else {
            (lod - lod.floor()) as f32
        };
        Self { map, level, blend }
    }

    /// The homography from a ray `(x_n, y_n, 1)` of a camera at `pose` through the floor
    /// plane to texel coordinates of level `level` (homogeneous; texel centres at i + 0.5;
    /// the third coordinate is the ray's z in {G}, negative for a ray going down).
    fn homography(&self, pose: &CameraPose, level: usize) -> Matrix3<f64> {
        let size = self.map.level(level).map_or([1, 1], MapLevel::size);
        floor_homography(pose, self.map.extent(), size)
    }
}

/// The homography from a ray `(x_n, y_n, 1)` of a camera at `pose` through the floor plane
/// z = 0 to the texel coordinates of a floor picture of `size` texels covering
/// `extent` (m) of {G} from the origin, row 0 at the north edge (homogeneous; texel centres
/// at i + 0.5; the third coordinate is the ray's z in {G}, negative for a ray going down).
pub fn floor_homography(pose: &CameraPose, extent: [f64; 2], size: [usize; 2]) -> Matrix3<f64> {
    let r = pose.rotation.matrix();
    let c = pose.position;
    // p = C + s d, d = R r, s = -C_z / d_z: (X, Y) = (C_x d_z - C_z d_x, C_y d_z - C_z d_y) / d_z.
    let m = Matrix3::from_rows(&[
        r.row(2) * c.x - r.row(0) * c.z,
        r.row(2) * c.y - r.row(1) * c.z,
        r.row(2).into_owned(),
    ]);
    let (w, h) = (size[0] as f64, size[1] as f64);
    let [ex, ey] = extent;
    let t = Matrix3::new(w / ex, 0.0, 0.0, 0.0, -h / ey, h, 0.0, 0.0, 1.0);
    t * m
}

/// log2 of the level-0 floor texels that one sensor pixel of `geom` covers at the image
/// centre, for a camera at `pose` over a floor of `metres_per_texel`: the level of detail a
/// GPU's trilinear sampler computes there (the larger of the two pixel axes).
pub fn floor_lod(geom: &SensorGeometry, pose: &CameraPose, metres_per_texel: f64) -> f64 {
    floor_lod_at(geom.focal, pose, metres_per_texel)
}

/// [`floor_lod`] for a camera of focal lengths `focal` (px).
pub fn floor_lod_at(focal: [f64; 2], pose: &CameraPose, metres_per_texel: f64) -> f64 {
    let Some(c) = pose.floor_point([0.0, 0.0]) else {
        return 0.0;
    };
    let step = |ray: [f64; 2]| {
        pose.floor_point(ray)
            .map_or(f64::INFINITY, |p| (p[0] - c[0]).hypot(p[1] - c[1]))
    };
    let dx = step([1.0 / focal[0], 0.0]);
    let dy = step([0.0, 1.0 / focal[1]]);
    (dx.max(dy) / metres_per_texel).log2()
}

/// A pass-1 view size and field of view that covers every ray of `geom` seen from every pose
/// of `poses`, rendered from `reference`, at the sensor's pixel density (at most `max_side`
/// px a side).
pub fn pinhole_for(
    geom: &SensorGeometry,
    reference: &CameraPose,
    poses: &[CameraPose],
    max_side: u32,
) -> PinholeView {
    let unit = PinholeView {
        pose: *reference,
        focal: [1.0, 1.0],
        size: [0, 0],
    };
    let mut ext = geom.extent;
    let rays = geom.border_rays();
    for p in poses {
        let h = unit.homography(p);
        for r in &rays {
            let q = h * Vector3::new(r[0], r[1], 1.0);
            if q.z.abs() > 1e-12 {
                ext[0] = ext[0].max((q.x / q.z).abs());
                ext[1] = ext[1].max((q.y / q.z).abs());
            }
        }
    }
    // Two sensor pixels of margin for the bilinear footprint.
    let ext = [ext[0] + 2.0 / geom.focal[0], ext[1] + 2.0 / geom.focal[1]];
    let mut focal = geom.focal;
    let mut size = [0u32; 2];
    for a in 0..2 {
        let want = (2.0 * ext[a] * focal[a]).ceil();
        let side = want.min(f64::from(max_side)).max(2.0);
        size[a] = side as u32;
        focal[a] = f64::from(size[a]) / 2.0 / ext[a];
    }
    PinholeView {
        pose: *reference,
        focal,
        size,
    }
}

/// One sub-exposure: a time and the camera pose then.
#[derive(Debug, Clone, Copy)]
pub struct SubExposure {
    /// Time, s.
    pub t: f64,
    /// Camera pose at that time.
    pub pose: CameraPose,
}

/// The light of the Pixy2's two white LEDs, in units of the room light at `ambient = 1`.
/// The LEDs sit [`LAMP_OFFSET_M`] either side of the lens along the image x axis and emit as
/// Lambertian sources along the optical axis: irradiance on the floor
/// `E = I cos(emission) cos(incidence) / d^2`, each LED with intensity [`LAMP_INTENSITY`].
/// (Estimate: about 3 cd per LED against a 300 lx room gives 0.1 of the room light at 0.45 m,
/// 1.7 at 0.1 m.)
pub const LAMP_INTENSITY: f64 = 0.01;
/// Distance of each LED from the lens centre, m (estimate from the board's layout).
pub const LAMP_OFFSET_M: f64 = 0.012;

/// The lamp's irradiance at floor point `p` (m in {G}) for a camera at `pose`.
pub fn lamp_irradiance(pose: &CameraPose, p: [f64; 2]) -> f64 {
    let axis = pose.rotation * Vector3::z();
    let side = pose.rotation * Vector3::x();
    let mut e = 0.0;
    for s in [-1.0, 1.0] {
        let led = pose.position + side * (s * LAMP_OFFSET_M);
        let to = Vector3::new(p[0], p[1], 0.0) - led;
        let d2 = to.norm_squared();
        if d2 <= 1e-12 {
            continue;
        }
        let d = d2.sqrt();
        let cos_emit = (axis.dot(&to) / d).max(0.0);
        let cos_inc = (-to.z / d).max(0.0);
        e += LAMP_INTENSITY * cos_emit * cos_inc / d2;
    }
    e
}

/// Target mean of the raw frame for auto exposure, 8-bit units.
pub const AE_TARGET: f64 = 110.0;
/// Exposure limits of auto exposure, ms (at 60 frames/s the exposure cannot exceed a frame).
pub const AE_LIMITS_MS: [f64; 2] = [0.05, 16.0];

/// The next exposure of the auto-exposure loop: a damped multiplicative step toward
/// [`AE_TARGET`] from the frame's mean `mean` taken at `exposure_ms`.
pub fn auto_exposure_step(exposure_ms: f64, mean: f64) -> f64 {
    let ratio = (AE_TARGET / mean.max(1.0)).sqrt().clamp(0.8, 1.25);
    (exposure_ms * ratio).clamp(AE_LIMITS_MS[0], AE_LIMITS_MS[1])
}

/// Everything one camera's exposure needs besides the lookup and the pass-1 picture.
#[derive(Debug, Clone)]
pub struct ExposeInput<'a> {
    /// Effective camera.
    pub params: &'a CameraParams,
    /// Exposure in force, ms (auto exposure changes it frame to frame).
    pub exposure_ms: f64,
    /// Sub-exposures in time order.
    pub subs: &'a [SubExposure],
    /// Per sensor row, the indices into `subs` averaged for that row.
    pub rows: &'a [std::ops::Range<usize>],
    /// Pose for the lamp's light (end of the exposure).
    pub lamp_pose: CameraPose,
    /// Lens overlays, in video pixels.
    pub overlays: &'a [Overlay],
    /// Noise seed of this camera and frame.
    pub seed: u64,
}

/// One colour channel of the pass-1 picture: sample (x, y) is `px[(y * width + x) * step +
/// offset]`.
#[derive(Debug, Clone, Copy)]
struct Plane<'p> {
    px: &'p [u8],
    step: usize,
    offset: usize,
}

/// One camera's exposure, prepared once per frame: the sub-exposure homographies and the
/// folded light factors. [`Exposer::accumulate`] (the sub-exposure sums of a batch of rays
/// from one colour channel) and [`Exposer::finish`] (light, overlays, noise, rounding) are the
/// one definition of a raw sample that both the full raw frame ([`expose`]) and the working
/// image ([`expose_working`]) take, so they agree byte for byte.
struct Exposer<'a> {
    geom: &'a SensorGeometry,
    input: &'a ExposeInput<'a>,
    /// Homographies of the sub-exposures (row-major 3 x 3, f32: a sample position to 1e-4 px
    /// is plenty): into the pass-1 view, or into the floor's texels.
    homs: Vec<[f32; 9]>,
    /// The pass-1 picture (empty when sampling the floor).
    px: &'a [u8],
    pw: usize,
    ph: usize,
    lim: [f32; 2],
    /// The floor's taps when sampling the floor.
    floor: Option<FloorTaps<'a>>,
    /// Room light x exposure x gain.
    ambient: f32,
    /// Exposure x gain, for the lamp's light.
    lamp_gain: f32,
    shot2: f64,
    read2: f64,
    noisy: bool,
}

/// The floor levels one exposure (or one ideal view, [`super::floorview`]) samples.
pub(super) struct FloorTaps<'a> {
    level: &'a MapLevel,
    /// Level size, texels, as f32 (the floor quad is [0, w] x [0, h] in texel coordinates).
    size: [f32; 2],
    /// Largest texel index, per axis.
    lim: [f32; 2],
    /// The next coarser level, the scale from this level's texel coordinates to its, and
    /// its weight.
    next: Option<(&'a MapLevel, [f32; 2], [f32; 2], f32)>,
    /// Colour beyond the floor's edge, per channel.
    background: [f32; 3],
}

impl<'a> FloorTaps<'a> {
    /// The taps of a floor source (its levels must be made).
    pub(super) fn new(f: FloorSource<'a>) -> Self {
        let level = f
            .map
            .level(f.level)
            .expect("the floor source's levels are made");
        let [w, h] = level.size();
        let next = (f.blend > 0.0).then(|| f.map.level(f.level + 1)).flatten();
        let next = next.map(|n| {
            let [nw, nh] = n.size();
            (
                n,
                [nw as f32 / w as f32, nh as f32 / h as f32],
                [(nw - 1) as f32, (nh - 1) as f32],
                f.blend,
            )
        });
        Self {
            level,
            size: [w as f32, h as f32],
            lim: [(w - 1) as f32, (h - 1) as f32],
            next,
            background: f.map.background().map(f32::from),
        }
    }

    /// [`Exposer::accumulate`] from the floor: for each ray of `rays`, the sum over the
    /// sub-exposures `hs` (floor homographies) of its bilinear samples of colour channel `ch`
    /// of the floor's level (blended with the next level when the footprint lies between
    /// two), or the background where the ray misses the floor.
    ///
    /// Whenever the floor's uniformity pyramid says that every texel a run of rays reads over
    /// every sub-exposure holds one value v, each of their sums is `n v` with no texel loads
    /// (exactly what the loads would give: the blend of equal values is that value, and sums
    /// of at most 16 integers of 8 bits are exact in f32). Rays go in blocks of [`BLOCK`]:
    /// the box of a block's samples is bounded from its two end rays at every sub-exposure
    /// (a homography maps the chord between them to the segment between their images) grown
    /// by how far the block's rays stray from that chord (lens distortion bends a row of
    /// rays) times the homography's largest stretch there, with a margin. A block that is not
    /// uniform goes in batches of [`BATCH`], whose box is taken from every sample position;
    /// a batch that is not uniform either takes every sample. Where the pyramid cannot tell (a
    /// box that touches a tile the line or its edge crosses), a block or batch whose box is
    /// small enough ([`uniform_texels_cheap`]) is told from its texels instead, the same sums.
    #[inline(always)]
    fn accumulate(
        &self,
        ch: usize,
        rays: &[[f32; 2]],
        strays: &[f32],
        hs: &[[f32; 9]],
        acc: &mut [f32],
    ) {
        let n = rays.len().min(acc.len());
        let (rays, acc) = (&rays[..n], &mut acc[..n]);
        let nsub = hs.len() as f32;
        for (b, (accs, rs)) in acc.chunks_mut(BLOCK).zip(rays.chunks(BLOCK)).enumerate() {
            if rs.len() > BATCH && !hs.is_empty() {
                let stray = strays.get(b).copied().unwrap_or_else(|| block_stray(rs));
                if let Some(v) = self.block_uniform(ch, rs, stray, hs) {
                    accs.iter_mut().for_each(|a| *a = nsub * f32::from(v));
                    continue;
                }
            }
            self.accumulate_batches(ch, rs, hs, accs);
        }
    }

    /// The one value every texel that the rays `rs` read over the sub-exposures `hs` holds,
    /// when the pyramid can tell (see [`Self::accumulate`]); `None` otherwise.
    #[inline(always)]
    fn block_uniform(&self, ch: usize, rs: &[[f32; 2]], stray: f32, hs: &[[f32; 9]]) -> Option<u8> {
        let (r0, r1) = (rs[0], rs[rs.len() - 1]);
        let [w, h] = self.size;
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        let mut stretch = 0f32;
        for m in hs {
            for r in [r0, r1] {
                let qz = m[6] * r[0] + m[7] * r[1] + m[8];
                if qz.is_nan() || qz >= 0.0 {
                    return None;
                }
                let u = (m[0] * r[0] + m[1] * r[1] + m[2]) / qz;
                let v = (m[3] * r[0] + m[4] * r[1] + m[5]) / qz;
                lo = [lo[0].min(u), lo[1].min(v)];
                hi = [hi[0].max(u), hi[1].max(v)];
                // |d(u, v) / d(ray)| (the sum of the Jacobian's absolute entries bounds it).
                let j = ((m[0] - u * m[6]).abs()
                    + (m[1] - u * m[7]).abs()
                    + (m[3] - v * m[6]).abs()
                    + (m[4] - v * m[7]).abs())
                    / qz.abs();
                stretch = stretch.max(j);
            }
        }
        // Twice the stretch at the ends bounds it over the block; a hundredth of a texel for
        // the rounding of the positions.
        let grow = 2.0 * stretch * stray + 0.01;
        let (bx, by) = ([lo[0] - grow, hi[0] + grow], [lo[1] - grow, hi[1] + grow]);
        let inside = bx[0] >= 0.0 && bx[1] <= w && by[0] >= 0.0 && by[1] <= h;
        if !inside {
            return None;
        }
        self.uniform_box(ch, bx, by).or_else(|| {
            uniform_texels_cheap(bx, by, rs.len() * hs.len())
                .then(|| self.uniform_box_texels(ch, bx, by))
                .flatten()
        })
    }

    /// The one value of every texel the bilinear samples with positions in the box `bx` x
    /// `by` (texel coordinates of the level, inside the floor) read, at the level and at the
    /// next one when blended, when the pyramid can tell.
    #[inline(always)]
    pub(super) fn uniform_box(&self, ch: usize, bx: [f32; 2], by: [f32; 2]) -> Option<u8> {
        self.uniform_box_by(ch, bx, by, MapLevel::uniform_over)
    }

    /// [`Self::uniform_box`] told from the texels where the pyramid cannot tell
    /// ([`MapLevel::uniform_texels`]): for small boxes.
    #[inline(always)]
    pub(super) fn uniform_box_texels(&self, ch: usize, bx: [f32; 2], by: [f32; 2]) -> Option<u8> {
        self.uniform_box_by(ch, bx, by, MapLevel::uniform_texels)
    }

    /// [`Self::uniform_box`] with `test` the per-level test of a box of top-left texel
    /// indices (`ch`, `x0`, `x1`, `y0`, `y1`).
    #[inline(always)]
    fn uniform_box_by(
        &self,
        ch: usize,
        bx: [f32; 2],
        by: [f32; 2],
        test: impl Fn(&MapLevel, usize, usize, usize, usize, usize) -> Option<u8>,
    ) -> Option<u8> {
        let [xmax, ymax] = self.lim;
        // Texel indices of the samples' top-left texels, as `bilinear` takes them.
        let ix = |u: f32, lim: f32| (u - 0.5).clamp(0.0, lim) as usize;
        let v = test(
            self.level,
            ch,
            ix(bx[0], xmax),
            ix(bx[1], xmax),
            ix(by[0], ymax),
            ix(by[1], ymax),
        )?;
        if let Some((next, scale, lim, _)) = self.next {
            let other = test(
                next,
                ch,
                ix(bx[0] * scale[0], lim[0]),
                ix(bx[1] * scale[0], lim[0]),
                ix(by[0] * scale[1], lim[1]),
                ix(by[1] * scale[1], lim[1]),
            );
            if other != Some(v) {
                return None;
            }
        }
        Some(v)
    }

    /// The sample of channel `ch` at texel coordinates (`u`, `v`) of the level (inside the
    /// floor; `data` is the level's [`MapLevel::data`] of `ch`): its bilinear sample, blended
    /// with the next level's by the level-of-detail fraction when there is one, as the GPU's
    /// trilinear filter does (values 0..255, unrounded).
    #[inline(always)]
    pub(super) fn trilinear(&self, ch: usize, data: &[u8], u: f32, v: f32) -> f32 {
        let [xmax, ymax] = self.lim;
        let mut s = bilinear(self.level, data, ch, u, v, xmax, ymax);
        if let Some((next, scale, lim, blend)) = self.next {
            let c = bilinear(
                next,
                next.data(ch),
                ch,
                u * scale[0],
                v * scale[1],
                lim[0],
                lim[1],
            );
            s += (c - s) * blend;
        }
        s
    }

    /// The level's texel data of channel `ch` (see [`Self::trilinear`]).
    #[inline(always)]
    pub(super) fn data(&self, ch: usize) -> &'a [u8] {
        self.level.data(ch)
    }

    /// Level size, texels, as f32: the floor is [0, w] x [0, h] in texel coordinates.
    #[inline(always)]
    pub(super) fn size(&self) -> [f32; 2] {
        self.size
    }

    /// The colour beyond the floor's edge (values 0..255).
    #[inline(always)]
    pub(super) fn background(&self) -> [f32; 3] {
        self.background
    }

    /// [`Self::accumulate`] batch by batch.
    #[inline(always)]
    fn accumulate_batches(&self, ch: usize, rays: &[[f32; 2]], hs: &[[f32; 9]], acc: &mut [f32]) {
        acc.fill(0.0);
        let f = self;
        let n = rays.len().min(acc.len());
        let (rays, acc) = (&rays[..n], &mut acc[..n]);
        let data = f.level.data(ch);
        let bg = f.background[ch];
        let [w, h] = f.size;
        let nsub = hs.len() as f32;
        // Sample positions of a batch, per sub-exposure (kept for pass 2 when there are at
        // most MAX_SUBEXPOSURES; pass 2 reads only what pass 1 wrote).
        let mut pu = [[0f32; BATCH]; MAX_SUBEXPOSURES];
        let mut pv = [[0f32; BATCH]; MAX_SUBEXPOSURES];
        let mut pin = [[false; BATCH]; MAX_SUBEXPOSURES];
        let kept = hs.len() <= MAX_SUBEXPOSURES;
        for (accs, rs) in acc.chunks_mut(BATCH).zip(rays.chunks(BATCH)) {
            let k = rs.len();
            // Lanes past the end repeat the last ray (their sums are not kept).
            let lane: [[f32; 2]; BATCH] = std::array::from_fn(|j| rs[j.min(k - 1)]);
            // Pass 1: the box of the batch's positions over every sub-exposure.
            let mut lo = [[f32::INFINITY; BATCH]; 2];
            let mut hi = [[f32::NEG_INFINITY; BATCH]; 2];
            let mut all_in = [true; BATCH];
            let mut all_out = [true; BATCH];
            for (s, m) in hs.iter().enumerate() {
                let (mut us, mut vs, mut ins) = ([0f32; BATCH], [0f32; BATCH], [false; BATCH]);
                for j in 0..BATCH {
                    let [rx, ry] = lane[j];
                    let qz = m[6] * rx + m[7] * ry + m[8];
                    let u = (m[0] * rx + m[1] * ry + m[2]) / qz;
                    let v = (m[3] * rx + m[4] * ry + m[5]) / qz;
                    let inside = qz < 0.0 && u >= 0.0 && u <= w && v >= 0.0 && v <= h;
                    all_in[j] &= inside;
                    all_out[j] &= !inside;
                    lo[0][j] = lo[0][j].min(u);
                    hi[0][j] = hi[0][j].max(u);
                    lo[1][j] = lo[1][j].min(v);
                    hi[1][j] = hi[1][j].max(v);
                    (us[j], vs[j], ins[j]) = (u, v, inside);
                }
                if kept {
                    (pu[s], pv[s], pin[s]) = (us, vs, ins);
                }
            }
            if all_out.iter().all(|&o| o) {
                accs.iter_mut().for_each(|a| *a = nsub * bg);
                continue;
            }
            if all_in.iter().all(|&i| i) {
                let fold = |a: &[f32; BATCH], min: bool| {
                    a.iter()
                        .copied()
                        .fold(a[0], |x, y| if min { x.min(y) } else { x.max(y) })
                };
                let bx = [fold(&lo[0], true), fold(&hi[0], false)];
                let by = [fold(&lo[1], true), fold(&hi[1], false)];
                let uniform = f.uniform_box(ch, bx, by).or_else(|| {
                    uniform_texels_cheap(bx, by, k * hs.len())
                        .then(|| f.uniform_box_texels(ch, bx, by))
                        .flatten()
                });
                if let Some(v) = uniform {
                    accs.iter_mut().for_each(|a| *a = nsub * f32::from(v));
                    continue;
                }
            }
            // Pass 2: every sample.
            for (s, m) in hs.iter().enumerate() {
                for j in 0..k {
                    let (u, v, inside) = if kept {
                        (pu[s][j], pv[s][j], pin[s][j])
                    } else {
                        let [rx, ry] = lane[j];
                        let qz = m[6] * rx + m[7] * ry + m[8];
                        let u = (m[0] * rx + m[1] * ry + m[2]) / qz;
                        let v = (m[3] * rx + m[4] * ry + m[5]) / qz;
                        (u, v, qz < 0.0 && u >= 0.0 && u <= w && v >= 0.0 && v <= h)
                    };
                    accs[j] += if inside {
                        f.trilinear(ch, data, u, v)
                    } else {
                        bg
                    };
                }
            }
        }
    }
}

impl<'a> Exposer<'a> {
    /// Prepares the exposure; the homographies are made only for the sensor rows `rows`
    /// takes (the others are never sampled).
    fn new(
        geom: &'a SensorGeometry,
        source: Source<'a>,
        input: &'a ExposeInput<'a>,
        rows: impl Fn(usize) -> bool,
    ) -> Self {
        let p = input.params;
        let mut wanted = vec![false; input.subs.len()];
        for (r, range) in input.rows.iter().enumerate() {
            if rows(r) {
                wanted[range.clone()].iter_mut().for_each(|w| *w = true);
            }
        }
        let homs = input
            .subs
            .par_iter()
            .zip(wanted.par_iter())
            .map(|(s, &w)| {
                if !w {
                    return [0.0; 9];
                }
                let m = match source {
                    Source::Pinhole { view, .. } => view.homography(&s.pose),
                    Source::Floor(f) => f.homography(&s.pose, f.level),
                };
                std::array::from_fn(|k| m[(k / 3, k % 3)] as f32)
            })
            .collect();
        let scale = input.exposure_ms / REFERENCE_EXPOSURE_MS;
        let (px, pw, ph, floor): (&[u8], usize, usize, _) = match source {
            Source::Pinhole { picture, .. } => {
                let (w, h) = picture.dimensions();
                (picture.as_raw(), w as usize, h as usize, None)
            }
            Source::Floor(f) => {
                let taps = FloorTaps::new(f);
                let [w, h] = taps.level.size();
                (&[][..], w, h, Some(taps))
            }
        };
        let (shot2, read2) = (p.noise[0] * p.noise[0], p.noise[1] * p.noise[1]);
        // Light without the lamp and vignetting, and the gain, folded into one factor.
        let base = (scale * p.gain) as f32;
        Self {
            geom,
            input,
            homs,
            px,
            pw,
            ph,
            lim: [(pw - 1) as f32, (ph - 1) as f32],
            floor,
            ambient: p.ambient as f32 * base,
            lamp_gain: base,
            shot2,
            read2,
            noisy: shot2 > 0.0 || read2 > 0.0,
        }
    }

    /// The sub-exposure homographies of sensor row `row`.
    fn row_homs(&self, row: usize) -> &[[f32; 9]] {
        &self.homs[self.input.rows[row].clone()]
    }

    /// Channel `ch` of the pass-1 picture as a [`Plane`].
    #[inline(always)]
    fn channel(&self, ch: usize) -> Plane<'a> {
        Plane {
            px: self.px,
            step: 4,
            offset: ch,
        }
    }

    /// Bilinear sample of one channel of the pass-1 picture, laid out as `plane`, at (u, v) px
    /// (pixel centres at i + 0.5; clamped to the edge).
    #[inline(always)]
    fn sample_plane(&self, plane: Plane<'_>, u: f32, v: f32) -> f32 {
        let Plane { px, step, offset } = plane;
        let x = (u - 0.5).clamp(0.0, self.lim[0]);
        let y = (v - 0.5).clamp(0.0, self.lim[1]);
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(self.pw - 1), (y0 + 1).min(self.ph - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        // One bounds check for the four texels: (x0, y0) .. (x1, y1).
        let i00 = (y0 * self.pw + x0) * step + offset;
        let (dx, dy) = ((x1 - x0) * step, (y1 - y0) * self.pw * step);
        let quad = &px[i00..=i00 + dx + dy];
        let (a, b) = (f32::from(quad[0]), f32::from(quad[dx]));
        let (c, d) = (f32::from(quad[dy]), f32::from(quad[dx + dy]));
        let top = a + (b - a) * fx;
        let bot = c + (d - c) * fx;
        top + (bot - top) * fy
    }

    /// For each ray of `rays`, the sum over the sub-exposures `hs` of its samples of the
    /// channel `plane`, into `acc` (summed in the order of `hs`, from 0, as
    /// `expose_reference` does).
    ///
    /// The homography and the bilinear sample in batches of [`BATCH`] rays split into
    /// three loops (positions, texel loads, interpolation) so that the first and the last
    /// run on vector registers; every operation and its order per sample are unchanged, so
    /// the sums are bit for bit those of the plain loop.
    #[inline(always)]
    fn accumulate(&self, plane: Plane<'_>, rays: &[[f32; 2]], hs: &[[f32; 9]], acc: &mut [f32]) {
        acc.fill(0.0);
        let Plane { px, step, offset } = plane;
        let n = rays.len().min(acc.len());
        let whole = n - n % BATCH;
        let (rays, acc) = (&rays[..n], &mut acc[..n]);
        let (pw, ph) = (self.pw, self.ph);
        let [xmax, ymax] = self.lim;
        for m in hs {
            for (accs, rs) in acc[..whole]
                .chunks_exact_mut(BATCH)
                .zip(rays[..whole].chunks_exact(BATCH))
            {
                let mut xi = [0i32; BATCH];
                let mut yi = [0i32; BATCH];
                let mut fx = [0f32; BATCH];
                let mut fy = [0f32; BATCH];
                for j in 0..BATCH {
                    let [rx, ry] = rs[j];
                    let qz = m[6] * rx + m[7] * ry + m[8];
                    let qx = m[0] * rx + m[1] * ry + m[2];
                    let qy = m[3] * rx + m[4] * ry + m[5];
                    let x = (qx / qz - 0.5).clamp(0.0, xmax);
                    let y = (qy / qz - 0.5).clamp(0.0, ymax);
                    // 0 <= x <= xmax (or NaN, which both casts take to 0): as `as usize`.
                    xi[j] = x as i32;
                    yi[j] = y as i32;
                    fx[j] = x - xi[j] as f32;
                    fy[j] = y - yi[j] as f32;
                }
                let mut q = [[0f32; BATCH]; 4];
                for j in 0..BATCH {
                    let (x0, y0) = (xi[j] as usize, yi[j] as usize);
                    let (x1, y1) = ((x0 + 1).min(pw - 1), (y0 + 1).min(ph - 1));
                    let i00 = (y0 * pw + x0) * step + offset;
                    let (dx, dy) = ((x1 - x0) * step, (y1 - y0) * pw * step);
                    let quad = &px[i00..=i00 + dx + dy];
                    q[0][j] = f32::from(quad[0]);
                    q[1][j] = f32::from(quad[dx]);
                    q[2][j] = f32::from(quad[dy]);
                    q[3][j] = f32::from(quad[dx + dy]);
                }
                for j in 0..BATCH {
                    let top = q[0][j] + (q[1][j] - q[0][j]) * fx[j];
                    let bot = q[2][j] + (q[3][j] - q[2][j]) * fx[j];
                    accs[j] += top + (bot - top) * fy[j];
                }
            }
            for (a, &[rx, ry]) in acc[whole..].iter_mut().zip(&rays[whole..]) {
                let qz = m[6] * rx + m[7] * ry + m[8];
                let qx = m[0] * rx + m[1] * ry + m[2];
                let qy = m[3] * rx + m[4] * ry + m[5];
                *a += self.sample_plane(plane, qx / qz, qy / qz);
            }
        }
    }

    /// [`Self::accumulate`] from the floor ([`FloorTaps::accumulate`]), for rays of sensor
    /// row `row`'s columns of parity `parity` (whose block strays the lookup holds).
    #[inline(always)]
    fn accumulate_floor(
        &self,
        ch: usize,
        (row, parity): (usize, usize),
        rays: &[[f32; 2]],
        hs: &[[f32; 9]],
        acc: &mut [f32],
    ) {
        match self.floor.as_ref() {
            Some(f) => f.accumulate(ch, rays, self.geom.row_strays(row, parity), hs, acc),
            None => acc.fill(0.0),
        }
    }

    /// The raw sample of sensor pixel (`col`, `row`) from the sum `acc` of its `n`
    /// sub-exposure samples: light, overlays, noise, 8-bit rounding.
    #[inline(always)]
    fn finish(&self, col: usize, row: usize, acc: f32, n: usize) -> u8 {
        let geom = self.geom;
        let input = self.input;
        let p = input.params;
        let i = row * geom.size[0] + col;
        let albedo = acc * (1.0 / n.max(1) as f32);
        let mut light = self.ambient;
        if p.lamp {
            if let Some(fp) = input.lamp_pose.floor_point(geom.rays[i]) {
                light += lamp_irradiance(&input.lamp_pose, fp) as f32 * self.lamp_gain;
            }
        }
        let mut v = f64::from(albedo * light * geom.vignette[i]);
        if !input.overlays.is_empty() {
            let ch = bayer_channel(col, row);
            let video = [(col as f64 + 0.5) / 2.0, (row as f64 + 0.5) / 2.0];
            for ov in input.overlays {
                v = blend_overlay(ov, video, ch, v);
            }
        }
        if self.noisy {
            let var = self.shot2 * (v / p.gain).max(0.0) + self.read2;
            v += p.gain * var.sqrt() * gaussian(input.seed, i as u64);
        }
        round_u8(v)
    }

    /// [`Self::finish`] of the pixels (`col0 + 2 j`, `row`) from the sums `acc[j]`, into
    /// `out[j]`: the same operations in the same order, so the same bytes, done in passes
    /// over short runs of pixels (light, noise, rounding) that the compiler can keep on
    /// vector registers.
    /// `hashes`, when given, holds `splitmix` of each pixel's sensor index
    /// ([`SensorGeometry::green_hash`]), the frame-independent half of the noise's hash.
    #[inline(always)]
    fn finish_run(
        &self,
        row: usize,
        col0: usize,
        acc: &[f32],
        n: usize,
        hashes: Option<&[u64]>,
        out: &mut [u8],
    ) {
        let k = acc.len().min(out.len());
        let input = self.input;
        let p = input.params;
        if p.lamp || !input.overlays.is_empty() {
            for j in 0..k {
                out[j] = self.finish(col0 + 2 * j, row, acc[j], n);
            }
            return;
        }
        const RUN: usize = 64;
        let first = row * self.geom.size[0] + col0;
        let half = self.geom.size[0].div_ceil(2);
        let vig = &self.geom.vignette_runs[(2 * row + col0 % 2) * half..][..half];
        let inv = 1.0 / n.max(1) as f32;
        let light = self.ambient;
        let gain = p.gain;
        for (c, (accs, outs)) in acc[..k]
            .chunks(RUN)
            .zip(out[..k].chunks_mut(RUN))
            .enumerate()
        {
            let m = accs.len();
            let at = c * RUN;
            let mut v = [0f64; RUN];
            for j in 0..m {
                let albedo = accs[j] * inv;
                v[j] = f64::from(albedo * light * vig[at + j]);
            }
            if self.noisy {
                let mut g = [0f64; RUN];
                match hashes {
                    Some(hs) => {
                        let hs = &hs[at..at + m];
                        for (g, &h) in g.iter_mut().zip(hs) {
                            *g = gaussian_hashed(input.seed, h);
                        }
                    }
                    None => {
                        for (j, g) in g.iter_mut().enumerate().take(m) {
                            *g = gaussian(input.seed, (first + 2 * (at + j)) as u64);
                        }
                    }
                }
                if gain == 1.0 {
                    // x / 1 and 1 x are x exactly: the same values without the division.
                    for j in 0..m {
                        let var = self.shot2 * v[j].max(0.0) + self.read2;
                        v[j] += var.sqrt() * g[j];
                    }
                } else {
                    for j in 0..m {
                        let var = self.shot2 * (v[j] / gain).max(0.0) + self.read2;
                        v[j] += gain * var.sqrt() * g[j];
                    }
                }
            }
            for j in 0..m {
                outs[j] = round_u8(v[j]);
            }
        }
    }
}

/// Bilinear sample of channel `ch` of a tiled floor level at texel coordinates (`u`, `v`)
/// (texel centres at i + 0.5; clamped to the edge, `xmax`, `ymax` the largest indices).
#[inline(always)]
fn bilinear(level: &MapLevel, data: &[u8], ch: usize, u: f32, v: f32, xmax: f32, ymax: f32) -> f32 {
    let x = (u - 0.5).clamp(0.0, xmax);
    let y = (v - 0.5).clamp(0.0, ymax);
    // 0 <= x <= xmax < 2^24 (or NaN, which both casts take to 0): as `as usize`.
    let (x0, y0) = (x as i32 as usize, y as i32 as usize);
    match level.quad(ch, x0, y0) {
        Quad::Uniform(c) => f32::from(c),
        Quad::Mixed(i) => {
            const S: usize = super::floormap::TILE + 1;
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let quad = &data[i..=i + S + 1];
            let (a, b) = (f32::from(quad[0]), f32::from(quad[1]));
            let (c, d) = (f32::from(quad[S]), f32::from(quad[S + 1]));
            let top = a + (b - a) * fx;
            let bot = c + (d - c) * fx;
            top + (bot - top) * fy
        }
    }
}

/// Whether reading the texels of the box `bx` x `by` (texel coordinates) to tell whether they
/// hold one value ([`FloorTaps::uniform_box_texels`]) costs less than the `samples` bilinear
/// samples it would spare: each reads four texels, at two levels when blended. Asked where the
/// pyramid cannot tell, i.e. where the box touches a tile that the line or its edge crosses:
/// texels of one value there give the very sums the samples would (see
/// [`FloorTaps::accumulate`]).
#[inline(always)]
fn uniform_texels_cheap(bx: [f32; 2], by: [f32; 2], samples: usize) -> bool {
    (bx[1] - bx[0] + 2.0) * (by[1] - by[0] + 2.0) <= (8 * samples) as f32
}

/// Rays per block of [`FloorTaps::accumulate`], whose box is bounded from its end rays.
const BLOCK: usize = 32;

/// How far the rays `rs` stray from the chord between the first and the last (normalised
/// image units, the larger |dx| + |dy| of a ray from its nearest point on the chord): lens
/// distortion bends a row of rays. 0 for fewer than three rays.
fn block_stray(rs: &[[f32; 2]]) -> f32 {
    let (Some(&r0), Some(&r1)) = (rs.first(), rs.last()) else {
        return 0.0;
    };
    let d = [r1[0] - r0[0], r1[1] - r0[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let mut stray = 0f32;
    for r in rs.iter().skip(1).take(rs.len().saturating_sub(2)) {
        let e = [r[0] - r0[0], r[1] - r0[1]];
        let t = if len2 > 0.0 {
            ((e[0] * d[0] + e[1] * d[1]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (ox, oy) = (e[0] - t * d[0], e[1] - t * d[1]);
        stray = stray.max(ox.abs() + oy.abs());
    }
    stray
}

/// Rays per batch of [`Exposer::accumulate`]: eight f32 lanes.
const BATCH: usize = 8;

/// `v.round().clamp(0.0, 255.0) as u8` (halves away from zero, NaN to 0) without the
/// library call `round` is on the baseline x86-64 target.
#[inline(always)]
fn round_u8(v: f64) -> u8 {
    // NaN and negatives to 0 (`f64::max` takes the number over a NaN, where `clamp` would
    // keep the NaN), at most 255.
    #[allow(clippy::manual_clamp)]
    let c = v.max(0.0).min(255.0);
    // 0 <= c <= 255: the truncation is the floor, c - floor(c) is exact, and c >= 254.5
    // rounds to 255 either way.
    let i = c as u32;
    (i + u32::from(c - f64::from(i) >= 0.5)) as u8
}

/// The raw Bayer frame (one byte per sensor pixel, row-major, `geom.size`) of one camera,
/// from its pass-1 view.
pub fn expose(
    geom: &SensorGeometry,
    view: &PinholeView,
    picture: &RgbaImage,
    input: &ExposeInput<'_>,
) -> Vec<u8> {
    expose_from(geom, Source::Pinhole { view, picture }, input)
}

/// [`expose`] from any [`Source`].
pub fn expose_from(geom: &SensorGeometry, source: Source<'_>, input: &ExposeInput<'_>) -> Vec<u8> {
    expose_from_known(geom, source, input, None)
}

/// [`expose_from`] given `working`, the working image [`expose_working_from`] made of the
/// same exposure (636 x 104 bytes): the quarter of the raw samples it holds (the greens of
/// sensor rows 4r and 4r + 1) are copied from it instead of computed, the same bytes. Without
/// it, or when it or the sensor is not of the stock size, every sample is computed.
pub fn expose_from_known(
    geom: &SensorGeometry,
    source: Source<'_>,
    input: &ExposeInput<'_>,
    working: Option<&[u8]>,
) -> Vec<u8> {
    expose_from_in(Kernel::detect(), geom, source, input, working)
}

/// [`expose_from_known`] with the kernels' form `kernel`.
fn expose_from_in(
    kernel: Kernel,
    geom: &SensorGeometry,
    source: Source<'_>,
    input: &ExposeInput<'_>,
    working: Option<&[u8]>,
) -> Vec<u8> {
    let [w, h] = geom.size;
    let stock = working_supported(geom);
    let working = working.filter(|k| stock && k.len() == WORKING_WIDTH * WORKING_HEIGHT);
    let ex = Exposer::new(geom, source, input, |_| true);
    let mut out = vec![0u8; w * h];
    out.par_chunks_mut(w)
        .enumerate()
        .for_each_init(RowScratch::default, |scratch, (row, line)| {
            kernel.raw_row(&ex, working, row, line, scratch)
        });
    out
}

/// Reusable buffers of [`raw_row`].
#[derive(Default)]
struct RowScratch {
    rays: Vec<[f32; 2]>,
    acc: Vec<f32>,
    px: Vec<u8>,
}

/// Sensor row `row` of the raw frame into `line` (see [`expose_from_known`]).
#[inline(always)]
fn raw_row(
    ex: &Exposer<'_>,
    working: Option<&[u8]>,
    row: usize,
    line: &mut [u8],
    scratch: &mut RowScratch,
) {
    let geom = ex.geom;
    let w = geom.size[0];
    let RowScratch { rays, acc, px } = scratch;
    let hs = ex.row_homs(row);
    let row_rays = &geom.rays32[row * w..(row + 1) * w];
    // A row holds two colours, one on the even and one on the odd columns: each in
    // batches of rays from its own channel (the sums of `Exposer::pixel`, bit for
    // bit), then finished pixel by pixel.
    for parity in 0..2 {
        // Raw column c of sensor row 4r + parity ^ 1 (greens: odd columns of row 4r,
        // even ones of row 4r + 1) is working column c of working row r.
        if let Some(k) = working.filter(|_| is_working_row(row) && row % 2 != parity) {
            let known = &k[(row / 4) * WORKING_WIDTH..][..w];
            for c in (parity..w).step_by(2) {
                line[c] = known[c];
            }
            continue;
        }
        rays.clear();
        rays.extend(row_rays.iter().skip(parity).step_by(2));
        acc.clear();
        acc.resize(rays.len(), 0.0f32);
        let ch = bayer_channel(parity, row);
        if ex.floor.is_some() {
            ex.accumulate_floor(ch, (row, parity), rays, hs, acc);
        } else {
            ex.accumulate(ex.channel(ch), rays, hs, acc);
        }
        px.clear();
        px.resize(acc.len(), 0);
        ex.finish_run(row, parity, acc, hs.len(), None, px);
        for (j, &v) in px.iter().enumerate() {
            line[2 * j + parity] = v;
        }
    }
}

/// The compiled form of the per-row kernels ([`raw_row`], [`working_row`]) that runs: the
/// portable one, or the same code compiled for AVX2 where the CPU has it. Both make the same
/// operations in the same order (Rust never fuses a multiply and an add on its own, and the
/// wider registers change no rounding), so they give the same bytes; tests run every form
/// the machine has against the references.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kernel {
    /// Baseline instructions of the target.
    Portable,
    /// x86-64 with AVX2, FMA and BMI1/2 (checked at run time).
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Kernel {
    /// The fastest form this CPU runs.
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") && has!("bmi1") && has!("bmi2") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// Every form this CPU runs (for the tests).
    #[cfg(test)]
    fn available() -> Vec<Self> {
        let mut k = vec![Self::Portable];
        if Self::detect() != Self::Portable {
            k.push(Self::detect());
        }
        k
    }

    /// [`raw_row`] in this form.
    #[inline(always)]
    fn raw_row(
        self,
        ex: &Exposer<'_>,
        working: Option<&[u8]>,
        row: usize,
        line: &mut [u8],
        scratch: &mut RowScratch,
    ) {
        match self {
            Self::Portable => raw_row(ex, working, row, line, scratch),
            #[cfg(target_arch = "x86_64")]
            #[allow(unsafe_code)]
            // SAFETY: `Avx2` is made only by `detect`, on a CPU that reports AVX2, FMA,
            // BMI1 and BMI2, the features `raw_row_avx2` is compiled for.
            Self::Avx2 => unsafe { raw_row_avx2(ex, working, row, line, scratch) },
        }
    }

    /// [`working_row`] in this form.
    #[inline(always)]
    fn working_row(self, ex: &Exposer<'_>, green: Plane<'_>, r: usize, line: &mut [u8]) {
        match self {
            Self::Portable => working_row(ex, green, r, line),
            #[cfg(target_arch = "x86_64")]
            #[allow(unsafe_code)]
            // SAFETY: as in `raw_row`: made only on a CPU with the features compiled for.
            Self::Avx2 => unsafe { working_row_avx2(ex, green, r, line) },
        }
    }
}

/// [`raw_row`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
fn raw_row_avx2(
    ex: &Exposer<'_>,
    working: Option<&[u8]>,
    row: usize,
    line: &mut [u8],
    scratch: &mut RowScratch,
) {
    raw_row(ex, working, row, line, scratch);
}

/// [`working_row`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
fn working_row_avx2(ex: &Exposer<'_>, green: Plane<'_>, r: usize, line: &mut [u8]) {
    working_row(ex, green, r, line);
}

/// The raw Bayer frame of one camera as the plain reference implementation computes it: one
/// straightforward loop per pixel, in the order the module docs describe. [`expose`] and
/// [`expose_working`] are its optimised forms and are tested to give the same bytes.
pub fn expose_reference(
    geom: &SensorGeometry,
    view: &PinholeView,
    picture: &RgbaImage,
    input: &ExposeInput<'_>,
) -> Vec<u8> {
    let [w, h] = geom.size;
    let p = input.params;
    // The inner loop runs in f32 (a sample position to 1e-4 px is plenty).
    let homs: Vec<[f32; 9]> = input
        .subs
        .iter()
        .map(|s| {
            let m = view.homography(&s.pose);
            std::array::from_fn(|k| m[(k / 3, k % 3)] as f32)
        })
        .collect();
    let scale = input.exposure_ms / REFERENCE_EXPOSURE_MS;
    let (pw, ph) = picture.dimensions();
    let (pwu, phu) = (pw as usize, ph as usize);
    let px = picture.as_raw();
    let (xmax, ymax) = ((pw - 1) as f32, (ph - 1) as f32);
    let sample = |u: f32, v: f32, ch: usize| -> f32 {
        // Pixel centres at i + 0.5; clamp to the edge.
        let x = (u - 0.5).clamp(0.0, xmax);
        let y = (v - 0.5).clamp(0.0, ymax);
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(pwu - 1), (y0 + 1).min(phu - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let at = |xx: usize, yy: usize| f32::from(px[(yy * pwu + xx) * 4 + ch]);
        let (a, b) = (at(x0, y0), at(x1, y0));
        let (c, d) = (at(x0, y1), at(x1, y1));
        let top = a + (b - a) * fx;
        let bot = c + (d - c) * fx;
        top + (bot - top) * fy
    };
    let (shot2, read2) = (p.noise[0] * p.noise[0], p.noise[1] * p.noise[1]);
    let noisy = shot2 > 0.0 || read2 > 0.0;
    let mut out = vec![0u8; w * h];
    // Light without the lamp and vignetting, and the gain, folded into one factor.
    let base = (scale * p.gain) as f32;
    let lamp_gain = (scale * p.gain) as f32;
    out.par_chunks_mut(w).enumerate().for_each(|(row, line)| {
        let range = input.rows[row].clone();
        let inv_n = 1.0 / range.len().max(1) as f32;
        let hs = &homs[range];
        let rays = &geom.rays32[row * w..(row + 1) * w];
        let vig = &geom.vignette[row * w..(row + 1) * w];
        for (col, o) in line.iter_mut().enumerate() {
            let ch = bayer_channel(col, row);
            let [rx, ry] = rays[col];
            let mut acc = 0.0f32;
            for m in hs {
                let qz = m[6] * rx + m[7] * ry + m[8];
                let qx = m[0] * rx + m[1] * ry + m[2];
                let qy = m[3] * rx + m[4] * ry + m[5];
                acc += sample(qx / qz, qy / qz, ch);
            }
            let albedo = acc * inv_n;
            let mut light = p.ambient as f32 * base;
            if p.lamp {
                let r = geom.rays[row * w + col];
                if let Some(fp) = input.lamp_pose.floor_point(r) {
                    light += lamp_irradiance(&input.lamp_pose, fp) as f32 * lamp_gain;
                }
            }
            let mut v = f64::from(albedo * light * vig[col]);
            if !input.overlays.is_empty() {
                let video = [(col as f64 + 0.5) / 2.0, (row as f64 + 0.5) / 2.0];
                for ov in input.overlays {
                    v = blend_overlay(ov, video, ch, v);
                }
            }
            if noisy {
                let var = shot2 * (v / p.gain).max(0.0) + read2;
                v += p.gain * var.sqrt() * gaussian(input.seed, (row * w + col) as u64);
            }
            *o = v.round().clamp(0.0, 255.0) as u8;
        }
    });
    out
}

/// The raw Bayer frame of one camera sampling the floor directly, as a plain per-pixel
/// loop over the floor's mip pictures (`levels`, level 0 first, as [`super::build_mips`]
/// makes them, covering `extent` m, `background` beyond): the reference that the tiled
/// [`Source::Floor`] passes ([`expose_from`], [`expose_working_from`]) are tested to match
/// byte for byte. `lod` picks the levels as [`FloorSource::new`] does.
pub fn expose_floor_reference(
    geom: &SensorGeometry,
    levels: &[RgbaImage],
    extent: [f64; 2],
    background: [u8; 3],
    lod: f64,
    input: &ExposeInput<'_>,
) -> Vec<u8> {
    let [w, h] = geom.size;
    let p = input.params;
    let top = levels.len() - 1;
    let (level, blend) = if lod > 0.0 {
        let l = (lod.floor() as usize).min(top);
        (
            l,
            if l >= top {
                0.0
            } else {
                (lod - lod.floor()) as f32
            },
        )
    } else {
        (0, 0.0)
    };
    let dims = |l: usize| [levels[l].width() as usize, levels[l].height() as usize];
    let homs: Vec<[f32; 9]> = input
        .subs
        .iter()
        .map(|s| {
            let m = floor_homography(&s.pose, extent, dims(level));
            std::array::from_fn(|k| m[(k / 3, k % 3)] as f32)
        })
        .collect();
    let sample = |pic: &RgbaImage, u: f32, v: f32, ch: usize| -> f32 {
        let (pw, ph) = (pic.width() as usize, pic.height() as usize);
        let x = (u - 0.5).clamp(0.0, (pw - 1) as f32);
        let y = (v - 0.5).clamp(0.0, (ph - 1) as f32);
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(pw - 1), (y0 + 1).min(ph - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let at = |xx: usize, yy: usize| f32::from(pic.as_raw()[(yy * pw + xx) * 4 + ch]);
        let (a, b) = (at(x0, y0), at(x1, y0));
        let (c, d) = (at(x0, y1), at(x1, y1));
        let top = a + (b - a) * fx;
        let bot = c + (d - c) * fx;
        top + (bot - top) * fy
    };
    let [lw, lh] = dims(level);
    let scale = (blend > 0.0).then(|| {
        let [nw, nh] = dims(level + 1);
        [nw as f32 / lw as f32, nh as f32 / lh as f32]
    });
    let (shot2, read2) = (p.noise[0] * p.noise[0], p.noise[1] * p.noise[1]);
    let base = (input.exposure_ms / REFERENCE_EXPOSURE_MS * p.gain) as f32;
    let mut out = vec![0u8; w * h];
    for (row, line) in out.chunks_mut(w).enumerate() {
        let range = input.rows[row].clone();
        let inv_n = 1.0 / range.len().max(1) as f32;
        for (col, o) in line.iter_mut().enumerate() {
            let ch = bayer_channel(col, row);
            let [rx, ry] = geom.rays32[row * w + col];
            let mut acc = 0.0f32;
            for m in &homs[range.clone()] {
                let qz = m[6] * rx + m[7] * ry + m[8];
                let u = (m[0] * rx + m[1] * ry + m[2]) / qz;
                let v = (m[3] * rx + m[4] * ry + m[5]) / qz;
                let inside = qz < 0.0 && u >= 0.0 && u <= lw as f32 && v >= 0.0 && v <= lh as f32;
                let mut s = f32::from(background[ch]);
                if inside {
                    s = sample(&levels[level], u, v, ch);
                    if let Some(k) = scale {
                        let c = sample(&levels[level + 1], u * k[0], v * k[1], ch);
                        s += (c - s) * blend;
                    }
                }
                acc += s;
            }
            let albedo = acc * inv_n;
            let mut light = p.ambient as f32 * base;
            if p.lamp {
                if let Some(fp) = input.lamp_pose.floor_point(geom.rays[row * w + col]) {
                    light += lamp_irradiance(&input.lamp_pose, fp) as f32 * base;
                }
            }
            let mut v = f64::from(albedo * light * geom.vignette[row * w + col]);
            let video = [(col as f64 + 0.5) / 2.0, (row as f64 + 0.5) / 2.0];
            for ov in input.overlays {
                v = blend_overlay(ov, video, ch, v);
            }
            if shot2 > 0.0 || read2 > 0.0 {
                let var = shot2 * (v / p.gain).max(0.0) + read2;
                v += p.gain * var.sqrt() * gaussian(input.seed, (row * w + col) as u64);
            }
            *o = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// Columns of the line program's working image (see `vision::capture`).
pub const WORKING_WIDTH: usize = 636;
/// Rows of the line program's working image.
pub const WORKING_HEIGHT: usize = 104;

/// Only the raw samples the line program's grabber reads, already in its working image
/// (636 x 104, row-major): stored row r, column c takes the green of sensor row 4r at odd c
/// and of sensor row 4r + 1 at even c; columns 632..636 repeat the last green of the same
/// parity (column 631 for odd c, 630 for even c), as `vision::capture` does. A quarter of
/// the sensor's samples; each byte equals the raw frame's ([`expose`]) at that pixel, so the
/// result is byte-identical to capturing the full frame. `None` when the sensor is not the
/// stock 632 x 416.
pub fn expose_working(
    geom: &SensorGeometry,
    view: &PinholeView,
    picture: &RgbaImage,
    input: &ExposeInput<'_>,
) -> Option<Vec<u8>> {
    expose_working_from(geom, Source::Pinhole { view, picture }, input)
}

/// [`expose_working`] from any [`Source`].
pub fn expose_working_from(
    geom: &SensorGeometry,
    source: Source<'_>,
    input: &ExposeInput<'_>,
) -> Option<Vec<u8>> {
    expose_working_in(Kernel::detect(), geom, source, input)
}

/// [`expose_working_from`] with the kernels' form `kernel`.
fn expose_working_in(
    kernel: Kernel,
    geom: &SensorGeometry,
    source: Source<'_>,
    input: &ExposeInput<'_>,
) -> Option<Vec<u8>> {
    if !working_supported(geom) {
        return None;
    }
    let ex = Exposer::new(geom, source, input, is_working_row);
    // Only greens are read: from the pass-1 picture, a plane of them is a quarter of the
    // picture for the caches.
    let greens: Vec<u8> = match source {
        Source::Pinhole { picture, .. } => picture
            .as_raw()
            .iter()
            .skip(1)
            .step_by(4)
            .copied()
            .collect(),
        Source::Floor(_) => Vec::new(),
    };
    let green = Plane {
        px: &greens,
        step: 1,
        offset: 0,
    };
    let mut out = vec![0u8; WORKING_WIDTH * WORKING_HEIGHT];
    out.par_chunks_mut(WORKING_WIDTH)
        .enumerate()
        .for_each(|(r, line)| kernel.working_row(&ex, green, r, line));
    Some(out)
}

/// Working row `r` into `line` (see [`expose_working_from`]); `green` is the pass-1
/// picture's green plane when sampling a picture.
#[inline(always)]
fn working_row(ex: &Exposer<'_>, green: Plane<'_>, r: usize, line: &mut [u8]) {
    let geom = ex.geom;
    let w = geom.size[0];
    // Sensor row 4r: greens at odd columns; row 4r + 1: greens at even columns.
    const HALF: usize = 316;
    let (top, bottom) = (4 * r, 4 * r + 1);
    let rays = &geom.green_rays[r * 2 * HALF..(r + 1) * 2 * HALF];
    let (ht, hb) = (ex.row_homs(top), ex.row_homs(bottom));
    let mut acc = [[0f32; HALF]; 2];
    if ex.floor.is_some() {
        ex.accumulate_floor(1, (top, 1), &rays[..HALF], ht, &mut acc[0]);
        ex.accumulate_floor(1, (bottom, 0), &rays[HALF..], hb, &mut acc[1]);
    } else {
        ex.accumulate(green, &rays[..HALF], ht, &mut acc[0]);
        ex.accumulate(green, &rays[HALF..], hb, &mut acc[1]);
    }
    let mut px = [[0u8; HALF]; 2];
    let hash = &geom.green_hash[r * 2 * HALF..(r + 1) * 2 * HALF];
    ex.finish_run(top, 1, &acc[0], ht.len(), Some(&hash[..HALF]), &mut px[0]);
    ex.finish_run(
        bottom,
        0,
        &acc[1],
        hb.len(),
        Some(&hash[HALF..]),
        &mut px[1],
    );
    for j in 0..HALF {
        line[2 * j] = px[1][j];
        line[2 * j + 1] = px[0][j];
    }
    let (even, odd) = (line[w - 2], line[w - 1]);
    for (c, o) in line.iter_mut().enumerate().skip(w) {
        *o = if c % 2 == 1 { odd } else { even };
    }
}

/// The overlay shader's blend at video pixel `px` for colour channel `ch`.
fn blend_overlay(o: &Overlay, px: [f64; 2], ch: usize, dst: f64) -> f64 {
    let d = match o.shape {
        OverlayShape::Disc { center, radius } => {
            (px[0] - center[0]).hypot(px[1] - center[1]) - radius
        }
        OverlayShape::Rect { min, max } => {
            let c = [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0];
            let half = [(max[0] - min[0]).abs() / 2.0, (max[1] - min[1]).abs() / 2.0];
            let q = [
                (px[0] - c[0]).abs() - half[0],
                (px[1] - c[1]).abs() - half[1],
            ];
            q[0].max(0.0).hypot(q[1].max(0.0)) + q[0].max(q[1]).min(0.0)
        }
    };
    let w = o.transition();
    let t = ((d + 0.5 * w) / w).clamp(0.0, 1.0);
    let cover = 1.0 - t * t * (3.0 - 2.0 * t);
    let a = cover * o.alpha.clamp(0.0, 1.0);
    if a <= 0.0 {
        return dst;
    }
    let rgb = f64::from(o.rgb[ch]);
    match o.blend {
        OverlayBlend::Over => dst + (rgb - dst) * a,
        OverlayBlend::Add => (dst + rgb * a).min(255.0),
    }
}

/// SplitMix64: a fast, well-mixed 64-bit hash step.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A standard normal deviate from (seed, counter): the Irwin-Hall sum of four uniforms taken
/// from one 64-bit hash, scaled to unit variance (exact mean and variance, tails cut at
/// 3.46 sigma; cheap enough for every sensor pixel of every frame).
pub fn gaussian(seed: u64, counter: u64) -> f64 {
    gaussian_hashed(seed, splitmix(counter))
}

/// [`gaussian`] from `splitmix(counter)` (`hashed`), which does not change from frame to
/// frame.
#[inline(always)]
fn gaussian_hashed(seed: u64, hashed: u64) -> f64 {
    let a = splitmix(seed ^ hashed);
    // The four 16-bit uniforms, summed in 32 bits (at most 4 x 65535 < 2^31): converted
    // through i32, which vector units convert directly, the same value as through u64, and
    // the centring (all integers below 2^53) exact either way.
    let lo = (a & 0xFFFF_FFFF) as u32;
    let hi = (a >> 32) as u32;
    let sum = ((lo & 0xFFFF) + (lo >> 16) + (hi & 0xFFFF) + (hi >> 16)) as i32;
    // Each 16-bit uniform has mean 32767.5 and variance (65536^2 - 1) / 12.
    let var = 4.0 * (65536.0f64 * 65536.0 - 1.0) / 12.0;
    f64::from(sum - 4 * 32767 - 2) / var.sqrt()
}

/// Mixes a frame's noise seed from the scenario seed, the frame index and the camera.
pub fn noise_seed(seed: u64, frame: u64, camera: usize) -> u64 {
    splitmix(splitmix(seed ^ 0x5049_5859) ^ splitmix(frame.wrapping_mul(3) + camera as u64))
}

/// The 2 x 2 debayered video view of a raw frame (`size` sensor px): per block, red = R,
/// green = the mean of the two greens (rounded half up), blue = B; alpha 255.
pub fn debayer(raw: &[u8], size: [usize; 2]) -> RgbaImage {
    let [w, h] = size;
    let (vw, vh) = (w / 2, h / 2);
    let mut img = RgbaImage::new(vw as u32, vh as u32);
    for (y, row) in img.rows_mut().enumerate() {
        let r0 = &raw[2 * y * w..(2 * y + 1) * w];
        let r1 = &raw[(2 * y + 1) * w..(2 * y + 2) * w];
        for (x, p) in row.enumerate() {
            let b = r0[2 * x];
            let g = (u16::from(r0[2 * x + 1]) + u16::from(r1[2 * x])).div_ceil(2) as u8;
            let r = r1[2 * x + 1];
            p.0 = [r, g, b, 255];
        }
    }
    img
}

/// Sub-exposure times of every sensor row for a frame whose last row ends its exposure at `t`
/// (s): row r ends its exposure at `t_r = t - readout (1 - r / (rows - 1))` (row 0 is read
/// first) and integrates over `[t_r - exposure, t_r]`, sampled at the middles of `n` equal
/// parts of that window (one sample at `t_r` without exposure). Returns the times, row after
/// row, and each row's range in them.
pub fn schedule(
    t: f64,
    exposure: f64,
    readout: f64,
    rows: usize,
    n: usize,
) -> (Vec<f64>, Vec<std::ops::Range<usize>>) {
    schedule_rows(t, exposure, readout, rows, n, |_| true)
}

/// [`schedule`] of only the rows `keep` keeps: their times are those [`schedule`] gives
/// them; every other row gets an empty range (at the place its times would start).
pub fn schedule_rows(
    t: f64,
    exposure: f64,
    readout: f64,
    rows: usize,
    n: usize,
    keep: impl Fn(usize) -> bool,
) -> (Vec<f64>, Vec<std::ops::Range<usize>>) {
    let n = if exposure > 0.0 { n.max(1) } else { 1 };
    let kept = (0..rows).filter(|&r| keep(r)).count();
    let mut times = Vec::with_capacity(kept * n);
    let mut ranges = Vec::with_capacity(rows);
    for r in 0..rows {
        let start = times.len();
        if keep(r) {
            let frac = if rows > 1 {
                r as f64 / (rows - 1) as f64
            } else {
                1.0
            };
            let end = t - readout * (1.0 - frac);
            for k in 0..n {
                times.push(end - exposure + exposure * (k as f64 + 0.5) / n as f64);
            }
            if exposure == 0.0 {
                times[start] = end;
            }
        }
        ranges.push(start..times.len());
    }
    (times, ranges)
}

/// Whether sensor row `r` of the stock sensor holds samples the working image reads: the
/// greens of rows 4k and 4k + 1 (see [`expose_working`]).
pub fn is_working_row(r: usize) -> bool {
    r % 4 < 2
}

/// Whether [`expose_working`] serves a sensor of `geom`: the stock 632 x 416 one.
pub fn working_supported(geom: &SensorGeometry) -> bool {
    geom.size == [632, 4 * WORKING_HEIGHT]
}

/// Sensor pixels the image moves between two camera poses: the largest shift of the floor
/// points of the border rays, over the size of a sensor pixel on the floor.
pub fn motion_px(geom: &SensorGeometry, a: &CameraPose, b: &CameraPose) -> f64 {
    let mpp = a.position.z.abs().max(1e-6) / geom.focal[0];
    geom.border_rays()
        .iter()
        .filter_map(|r| {
            let p = a.floor_point(*r)?;
            let q = b.floor_point(*r)?;
            Some((p[0] - q[0]).hypot(p[1] - q[1]) / mpp)
        })
        .fold(0.0, f64::max)
}

/// Sub-exposures per row for an image motion of `px` sensor pixels over the exposure: one per
/// [`SUBEXPOSURE_SPACING_PX`] of motion (bilinear samples that close average to a smooth
/// trail), at least 1, at most [`MAX_SUBEXPOSURES`].
pub fn subexposures_for(px: f64) -> usize {
    ((px / SUBEXPOSURE_SPACING_PX).ceil() as usize + 1).clamp(1, MAX_SUBEXPOSURES)
}

/// Image motion between two sub-exposures, sensor px at most (below [`MAX_SUBEXPOSURES`]).
pub const SUBEXPOSURE_SPACING_PX: f64 = 2.0;

/// Most sub-exposures of one row.
pub const MAX_SUBEXPOSURES: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 ms exposure of camera `p` over `subs` (rows `rows`), lit by the lamp at
    /// `lamp_pose`, with `overlays` and noise seed `seed`.
    fn input_of<'a>(
        p: &'a CameraParams,
        subs: &'a [SubExposure],
        rows: &'a [std::ops::Range<usize>],
        lamp_pose: CameraPose,
        overlays: &'a [Overlay],
        seed: u64,
    ) -> ExposeInput<'a> {
        ExposeInput {
            params: p,
            exposure_ms: 10.0,
            subs,
            rows,
            lamp_pose,
            overlays,
            seed,
        }
    }

    /// The sub-exposures at `times` of a camera whose pose at time t is `at(t)`.
    fn subs_at(times: &[f64], at: impl Fn(f64) -> CameraPose) -> Vec<SubExposure> {
        times
            .iter()
            .map(|&t| SubExposure { t, pose: at(t) })
            .collect()
    }
    use crate::config::CameraModel;

    #[test]
    fn bayer_pattern_is_bg_gr() {
        assert_eq!(bayer_channel(0, 0), 2);
        assert_eq!(bayer_channel(1, 0), 1);
        assert_eq!(bayer_channel(0, 1), 1);
        assert_eq!(bayer_channel(1, 1), 0);
        let raw: Vec<u8> = vec![10, 20, 30, 40];
        let img = debayer(&raw, [2, 2]);
        assert_eq!(img.get_pixel(0, 0).0, [40, 25, 10, 255]);
    }

    #[test]
    fn homography_of_the_reference_pose_is_its_projection() {
        let pose = CameraPose::straight_down([1.0, 2.0, 0.45], 0.3);
        let view = PinholeView {
            pose,
            focal: [500.0, 480.0],
            size: [600, 400],
        };
        let h = view.homography(&pose);
        for r in [[0.0, 0.0], [0.3, -0.2], [-0.5, 0.35]] {
            let q = h * Vector3::new(r[0], r[1], 1.0);
            let u = [q.x / q.z, q.y / q.z];
            assert!((u[0] - (300.0 + 500.0 * r[0])).abs() < 1e-9, "{u:?}");
            assert!((u[1] - (200.0 + 480.0 * r[1])).abs() < 1e-9, "{u:?}");
        }
        // Straight down: image right = -y_R; with yaw 0 that is -y_G.
        let p0 = CameraPose::straight_down([0.0, 0.0, 1.0], 0.0);
        let fp = p0.floor_point([0.1, 0.0]).unwrap();
        assert!(
            (fp[0]).abs() < 1e-12 && (fp[1] + 0.1).abs() < 1e-12,
            "{fp:?}"
        );
        let fp = p0.floor_point([0.0, 0.1]).unwrap();
        assert!((fp[0] + 0.1).abs() < 1e-12 && fp[1].abs() < 1e-12, "{fp:?}");
    }

    #[test]
    fn schedule_gives_each_row_its_window() {
        let (times, rows) = schedule(1.0, 0.010, 0.012, 416, 5);
        assert_eq!(times.len(), 416 * 5);
        // Row 0 ends 12 ms early, the last row at t; samples at the middles of 2 ms parts.
        assert!((times[rows[0].start] - (1.0 - 0.022 + 0.001)).abs() < 1e-12);
        assert!((times[rows[415].end - 1] - (1.0 - 0.001)).abs() < 1e-12);
        // A global, instantaneous shutter: one sample at t for every row.
        let (times, rows) = schedule(1.0, 0.0, 0.0, 4, 7);
        assert_eq!(times, vec![1.0; 4]);
        assert!(rows.iter().enumerate().all(|(i, r)| *r == (i..i + 1)));
        // A rolling shutter without exposure: each row at its own time.
        let (times, _) = schedule(1.0, 0.0, 0.03, 3, 1);
        assert_eq!(times, vec![0.97, 0.985, 1.0]);
        // The working rows alone: their own times, every other row empty.
        for (exposure, n) in [(0.010, 5), (0.0, 1)] {
            let (all, all_rows) = schedule(1.0, exposure, 0.012, 416, n);
            let (some, some_rows) = schedule_rows(1.0, exposure, 0.012, 416, n, is_working_row);
            assert_eq!(some.len(), 208 * n);
            for r in 0..416 {
                let got = &some[some_rows[r].clone()];
                if is_working_row(r) {
                    assert_eq!(got, &all[all_rows[r].clone()], "row {r}");
                } else {
                    assert!(got.is_empty(), "row {r}");
                }
            }
        }
    }

    #[test]
    fn noise_is_the_plain_sum_of_four_uniforms() {
        // The definition: the 16-bit fields of the hash summed in 64 bits, centred in f64.
        let plain = |seed: u64, counter: u64| {
            let a = splitmix(seed ^ splitmix(counter));
            let sum: u64 = (0..4).map(|k| (a >> (16 * k)) & 0xFFFF).sum();
            let var = 4.0 * (65536.0f64 * 65536.0 - 1.0) / 12.0;
            (sum as f64 - 4.0 * 32767.5) / var.sqrt()
        };
        for seed in [0, 7, u64::MAX, 0x5049_5859] {
            for counter in (0..100_000u64).chain([u64::MAX, 1 << 63]) {
                let (a, b) = (gaussian(seed, counter), plain(seed, counter));
                assert_eq!(a.to_bits(), b.to_bits(), "seed {seed} counter {counter}");
            }
        }
    }

    #[test]
    fn noise_is_standard_normal() {
        let n = 200_000u64;
        let xs: Vec<f64> = (0..n).map(|i| gaussian(7, i)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "{mean} {var}"
        );
        assert!(xs.iter().all(|x| x.abs() < 3.47));
    }

    #[test]
    fn lookup_matches_the_convention() {
        let p = CameraParams {
            chromatic_aberration: 0.0,
            ..CameraParams::preset(CameraModel::Pixy2)
        };
        let g = SensorGeometry::new([316, 208], [60.0, 40.0], &p);
        let lens = p.lens();
        for (c, r) in [(0usize, 0usize), (100, 300), (631, 415), (316, 208)] {
            let n = g.ray(c, r);
            let d = lens.distort(n);
            let u = 316.0 + g.focal[0] * d[0];
            let v = 208.0 + g.focal[1] * d[1];
            assert!((u - (c as f64 + 0.5)).abs() < 1e-6 && (v - (r as f64 + 0.5)).abs() < 1e-6);
        }
        // Barrel distortion widens the field.
        assert!(g.extent[0] > 30f64.to_radians().tan());
    }

    /// A pass-1 picture of seeded noise with smooth stripes, a view over it, and a moving
    /// camera: the optimised sensor passes against the plain reference, byte for byte.
    #[test]
    fn optimised_passes_match_the_reference() {
        let mut p = CameraParams::preset(CameraModel::Pixy2);
        let g = SensorGeometry::new([316, 208], [60.0, 40.0], &p);
        let end = CameraPose::straight_down([1.0, 2.0, 0.45], 0.3);
        let at = |t: f64| CameraPose::straight_down([1.0 + 0.5 * t, 2.0, 0.45], 0.3 + 1.5 * t);
        let (times, rows) = schedule(0.0, 0.010, 0.012, 416, 5);
        let subs = subs_at(&times, at);
        let probes: Vec<CameraPose> = subs.iter().map(|s| s.pose).collect();
        let view = pinhole_for(&g, &end, &probes, 2048);
        let picture = RgbaImage::from_fn(view.size[0], view.size[1], |x, y| {
            let h = splitmix(u64::from(x) << 32 | u64::from(y));
            let stripe = if (x / 37 + y / 23) % 2 == 0 { 200 } else { 30 };
            let n = |k: u32| stripe + (h >> (8 * k)) as u8 % 25;
            image::Rgba([n(0), n(1), n(2), 255])
        });
        let overlays = [
            Overlay::blob([100.0, 80.0], 30.0, [25, 22, 20]),
            Overlay::glare([250.0, 150.0], 40.0, 0.8),
            Overlay::band(170.0, 190.0, 316, [25, 22, 20]),
        ];
        for (lamp, ov) in [(false, &overlays[..0]), (true, &overlays[..])] {
            p.lamp = lamp;
            let input = input_of(&p, &subs, &rows, end, ov, 99);
            let reference = expose_reference(&g, &view, &picture, &input);
            let want = crate::vision::WorkingImage::from_bayer(632, 416, &reference).unwrap();
            let src = Source::Pinhole {
                view: &view,
                picture: &picture,
            };
            for k in Kernel::available() {
                let full = expose_from_in(k, &g, src, &input, None);
                let differ = reference.iter().zip(&full).filter(|(a, b)| a != b).count();
                assert_eq!(differ, 0, "{k:?} lamp {lamp}: {differ} samples differ");
                let working = expose_working_in(k, &g, src, &input).expect("stock sensor");
                assert_eq!(&working[..], want.pixels(), "{k:?} lamp {lamp}");
            }
            assert_eq!(expose(&g, &view, &picture, &input), reference);
        }
    }

    /// The tiled floor passes against the plain floor loop, byte for byte: a floor with a
    /// line, speckles and an edge beyond which the background shows, a moving camera (blur,
    /// rolling shutter), lamp and overlays, at a footprint on level 0 and between two levels.
    #[test]
    fn floor_passes_match_the_floor_reference() {
        use crate::render::floormap::FloorMap;
        use crate::render::{build_mips, FloorImage};
        let mut p = CameraParams::preset(CameraModel::Pixy2);
        let g = SensorGeometry::new([316, 208], [60.0, 40.0], &p);
        // 1.2 m x 0.8 m of 2 mm texels: a dark band, a few specks, uniform elsewhere.
        let rgba = RgbaImage::from_fn(600, 400, |x, y| {
            let band = (x as i64 - 300 - (y as i64) / 3).abs() < 9;
            let speck = splitmix(u64::from(x) << 32 | u64::from(y)).is_multiple_of(4000);
            let v = if band {
                30
            } else if speck {
                120
            } else {
                200
            };
            image::Rgba([v, v - 10, v / 2, 255])
        });
        let floor = FloorImage {
            rgba,
            metres_per_texel: 0.002,
        };
        let levels = build_mips(&floor.rgba);
        let bg = [96, 90, 80];
        let mut map = FloorMap::new(&floor, bg);
        map.ensure_level(levels.len() - 1);
        let (times, rows) = schedule(0.0, 0.010, 0.012, 416, 5);
        let overlays = [
            Overlay::blob([100.0, 80.0], 30.0, [25, 22, 20]),
            Overlay::glare([250.0, 150.0], 40.0, 0.8),
        ];
        // Near the floor's edge (background in view), low (level 0) and high (blended).
        for (x0, z, lamp, ov) in [
            (0.95, 0.45, false, &overlays[..0]),
            (0.6, 0.45, true, &overlays[..]),
            (0.6, 1.3, false, &overlays[..0]),
        ] {
            p.lamp = lamp;
            let at = |t: f64| CameraPose::straight_down([x0 + 0.8 * t, 0.4, z], 0.3 + 1.5 * t);
            let subs = subs_at(&times, at);
            let input = input_of(&p, &subs, &rows, at(0.0), ov, 7);
            let lod = floor_lod(&g, &at(0.0), floor.metres_per_texel);
            assert_eq!(lod > 0.0, z > 1.0, "lod {lod} at height {z}");
            let reference = expose_floor_reference(&g, &levels, floor.extent(), bg, lod, &input);
            let src = Source::Floor(FloorSource::new(&map, lod));
            let want = crate::vision::WorkingImage::from_bayer(632, 416, &reference).unwrap();
            for k in Kernel::available() {
                let full = expose_from_in(k, &g, src, &input, None);
                let differ = reference.iter().zip(&full).filter(|(a, b)| a != b).count();
                assert_eq!(differ, 0, "{k:?} x {x0} z {z}: {differ} samples differ");
                // The frame shows the band, the floor and (at the edge) the background.
                let values: std::collections::BTreeSet<u8> = full.iter().copied().collect();
                assert!(values.len() > 50, "x {x0} z {z}: {} values", values.len());
                let working = expose_working_in(k, &g, src, &input).expect("stock sensor");
                assert_eq!(&working[..], want.pixels(), "{k:?} x {x0} z {z}");
            }
        }
    }

    /// The full frame made with the working image of its exposure copies the quarter of
    /// its samples that the working image holds, and gives the bytes of computing them all.
    #[test]
    fn the_full_frame_reuses_the_working_samples() {
        use crate::render::floormap::FloorMap;
        use crate::render::FloorImage;
        let p = CameraParams::preset(CameraModel::Pixy2);
        let g = SensorGeometry::new([316, 208], [60.0, 40.0], &p);
        let rgba = RgbaImage::from_fn(600, 400, |x, y| {
            let v = if (x as i64 - 300 - (y as i64) / 3).abs() < 9 {
                30
            } else {
                200
            };
            image::Rgba([v, v, v, 255])
        });
        let floor = FloorImage {
            rgba,
            metres_per_texel: 0.002,
        };
        let map = FloorMap::new(&floor, [96, 90, 80]);
        let (times, rows) = schedule(0.0, 0.010, 0.012, 416, 4);
        let at = |t: f64| CameraPose::straight_down([0.6 + 0.8 * t, 0.4, 0.45], 0.3 + 1.5 * t);
        let subs = subs_at(&times, at);
        let input = input_of(&p, &subs, &rows, at(0.0), &[], 3);
        let src = Source::Floor(FloorSource::new(&map, 0.0));
        let all = expose_from(&g, src, &input);
        let working = expose_working_from(&g, src, &input).expect("stock sensor");
        assert_eq!(expose_from_known(&g, src, &input, Some(&working)), all);
        // A working image of another exposure shows which samples are copied: exactly the
        // greens of rows 4r and 4r + 1.
        let zeros = vec![0u8; working.len()];
        let mixed = expose_from_known(&g, src, &input, Some(&zeros));
        for (i, (&a, &b)) in all.iter().zip(&mixed).enumerate() {
            let (row, col) = (i / 632, i % 632);
            let copied = (row % 4 == 0 && col % 2 == 1) || (row % 4 == 1 && col % 2 == 0);
            assert_eq!(b, if copied { 0 } else { a }, "row {row} col {col}");
        }
        // A working image of the wrong size is not used.
        assert_eq!(expose_from_known(&g, src, &input, Some(&zeros[1..])), all);
    }

    #[test]
    fn rounding_matches_the_library() {
        let mut xs = vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.5,
            -0.4,
            -0.0,
            0.0,
            0.49999999999999994,
            0.5,
            1.5,
            2.5,
            254.49999999999997,
            254.5,
            254.9,
            255.0,
            255.5,
            1e300,
        ];
        xs.extend((0..200_000).map(|k| k as f64 * 0.001371 - 20.0));
        xs.extend((0..=510).map(|k| k as f64 * 0.5));
        for x in xs {
            assert_eq!(round_u8(x), x.round().clamp(0.0, 255.0) as u8, "{x}");
        }
    }

    #[test]
    fn auto_exposure_moves_toward_the_target() {
        assert!(auto_exposure_step(10.0, 200.0) < 10.0);
        assert!(auto_exposure_step(10.0, 50.0) > 10.0);
        assert!((auto_exposure_step(10.0, AE_TARGET) - 10.0).abs() < 1e-12);
    }
}
