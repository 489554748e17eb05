//! Cameras: the downward-looking Pixy2 pinholes, their screen-space overlays, and the overview
//! camera. All geometry is in {G} (x east, y north, z up, floor z = 0), metres and radians.
//!
//! A Pixy2 image, seen from above, is not mirrored: image x to the right = -y_R, image y down
//! = -x_R, so the top of the image is the robot's forward direction and its right the robot's
//! right. Pixel coordinates are continuous, origin at the image's top-left corner, pixel (i, j)
//! covering [i, i + 1] x [j, j + 1] (its centre at (i + 0.5, j + 0.5)).

use nalgebra::{Matrix4, Rotation3, Vector3};
use serde::Serialize;

use super::RenderError;
use crate::geometry::{Pose, SensorRig};
use crate::pixy2;

/// The shape of a screen-space overlay, in pixels of the camera's image (see module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum OverlayShape {
    /// A disc; `radius` is where the edge transition is half way, px.
    Disc {
        /// Centre, px.
        center: [f64; 2],
        /// Radius, px.
        radius: f64,
    },
    /// An axis-aligned rectangle (a band across the image is a rectangle wider than it).
    Rect {
        /// Top-left corner, px.
        min: [f64; 2],
        /// Bottom-right corner, px.
        max: [f64; 2],
    },
}

/// How an overlay combines with the image under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OverlayBlend {
    /// Paint over: `out = dst + (rgb - dst) * a` (occlusion, dirt).
    #[default]
    Over,
    /// Add light: `out = min(dst + rgb * a, 255)` (glare, reflections).
    Add,
}

/// A shape blended over one camera's image in the same render pass as the floor: lens
/// occlusion (an opaque blob or band), glare (a bright soft spot), and the like. `a` below is
/// `alpha` times the shape's coverage of the pixel (1 inside, easing to 0 across the edge).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Overlay {
    /// Where.
    pub shape: OverlayShape,
    /// Colour, 8-bit RGB.
    pub rgb: [u8; 3],
    /// Opacity in 0..1 at the shape's core.
    pub alpha: f64,
    /// Width of the soft edge, px (values below 1 are treated as 1: a one-pixel anti-aliased
    /// edge). Pixels farther than `max(feather, 1) / 2` outside the shape are never touched.
    pub feather: f64,
    /// Paint over or add light.
    pub blend: OverlayBlend,
}

impl Overlay {
    /// An opaque disc with a one-pixel anti-aliased edge (dirt or an object on the lens).
    pub fn blob(center: [f64; 2], radius: f64, rgb: [u8; 3]) -> Self {
        Self {
            shape: OverlayShape::Disc { center, radius },
            rgb,
            alpha: 1.0,
            feather: 1.0,
            blend: OverlayBlend::Over,
        }
    }

    /// An opaque horizontal band over image rows `y0..y1` (px) of an image `width` px wide.
    pub fn band(y0: f64, y1: f64, width: u32, rgb: [u8; 3]) -> Self {
        Self {
            shape: OverlayShape::Rect {
                min: [-1.0, y0],
                max: [f64::from(width) + 1.0, y1],
            },
            rgb,
            alpha: 1.0,
            feather: 1.0,
            blend: OverlayBlend::Over,
        }
    }

    /// A bright glare spot (px): adds `strength` (0..1 of full scale) of white light at the
    /// centre, fading out smoothly to nothing at `2 * radius`, half strength at `radius`.
    pub fn glare(center: [f64; 2], radius: f64, strength: f64) -> Self {
        Self {
            shape: OverlayShape::Disc { center, radius },
            rgb: [255, 255, 255],
            alpha: strength,
            feather: 2.0 * radius,
            blend: OverlayBlend::Add,
        }
    }

    /// Transition width actually used, px.
    pub fn transition(&self) -> f64 {
        self.feather.max(1.0)
    }

    /// The pixel box outside of which this overlay changes nothing: (min, max), px.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let m = self.transition() / 2.0;
        match self.shape {
            OverlayShape::Disc { center, radius } => (
                [center[0] - radius - m, center[1] - radius - m],
                [center[0] + radius + m, center[1] + radius + m],
            ),
            OverlayShape::Rect { min, max } => ([min[0] - m, min[1] - m], [max[0] + m, max[1] + m]),
        }
    }

    fn validate(&self) -> Result<(), RenderError> {
        let nums: Vec<f64> = match self.shape {
            OverlayShape::Disc { center, radius } => {
                if radius < 0.0 {
                    return Err(RenderError::InvalidInput(format!(
                        "overlay disc radius must be >= 0 px, got {radius}"
                    )));
                }
                vec![center[0], center[1], radius]
            }
            OverlayShape::Rect { min, max } => vec![min[0], min[1], max[0], max[1]],
        };
        if nums
            .iter()
            .chain([self.alpha, self.feather].iter())
            .any(|v| !v.is_finite())
        {
            return Err(RenderError::InvalidInput(format!(
                "overlay has a non-finite number: {self:?}"
            )));
        }
        Ok(())
    }
}

/// One downward-looking Pixy2 pinhole camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PixyCamera {
    /// Lens centre in {G}, m; `lens[2]` is the height above the floor (> 0).
    pub lens: [f64; 3],
    /// Heading of the robot carrying it, rad (the image top points along it).
    pub yaw: f64,
    /// Field of view, degrees, along image x and image y (each in (0, 180)).
    pub fov_deg: [f64; 2],
    /// Image size, pixels (x, y).
    pub resolution: [u32; 2],
    /// Shapes blended over this camera's image, in order.
    pub overlays: Vec<Overlay>,
    /// A general attitude instead of straight down: the rotation from the camera's axes
    /// (x = image right, y = image down, z = optical axis) to {G}. `None` looks straight down
    /// with the image top along `yaw` (the footprint methods assume that case).
    pub orientation: Option<Rotation3<f64>>,
}

impl PixyCamera {
    /// A stock Pixy2 ([`pixy2::FOV_DEG`], [`pixy2::FRAME_SIZE`]) at `lens` (m in {G}) on a
    /// robot heading `yaw` (rad), without overlays.
    pub fn new(lens: [f64; 3], yaw: f64) -> Self {
        Self {
            lens,
            yaw,
            fov_deg: pixy2::FOV_DEG,
            resolution: pixy2::FRAME_SIZE,
            overlays: Vec::new(),
            orientation: None,
        }
    }

    /// The three cameras of `rig` on a robot at `pose` ({G}), without overlays: each lens at
    /// [`SensorRig::lens_in_world`], looking straight down, the image top along the heading.
    pub fn from_rig(rig: &SensorRig, pose: &Pose) -> [Self; 3] {
        std::array::from_fn(|i| Self {
            lens: rig.lens_in_world(i, pose),
            yaw: pose.theta,
            fov_deg: rig.fov_deg,
            resolution: rig.resolution,
            overlays: Vec::new(),
            orientation: None,
        })
    }

    /// tan of the half field of view (x, y).
    pub fn tan_half(&self) -> [f64; 2] {
        [
            (self.fov_deg[0].to_radians() / 2.0).tan(),
            (self.fov_deg[1].to_radians() / 2.0).tan(),
        ]
    }

    /// Ground footprint, m: w across image x (2 h tan(fov_x / 2)), l along image y.
    pub fn footprint_size(&self) -> [f64; 2] {
        let t = self.tan_half();
        [2.0 * self.lens[2] * t[0], 2.0 * self.lens[2] * t[1]]
    }

    /// Image right (+x_img = -y_R) and image down (+y_img = -x_R) as unit vectors in {G}.
    fn image_axes(&self) -> ([f64; 2], [f64; 2]) {
        let (s, c) = self.yaw.sin_cos();
        ([s, -c], [-c, -s])
    }

    /// Pixel coordinates of floor point `p` (m in {G}), continuous (see module docs).
    pub fn project(&self, p: [f64; 2]) -> [f64; 2] {
        let (right, down) = self.image_axes();
        let d = [p[0] - self.lens[0], p[1] - self.lens[1]];
        let [w, l] = self.footprint_size();
        let [nx, ny] = self.resolution.map(f64::from);
        let a = d[0] * right[0] + d[1] * right[1];
        let b = d[0] * down[0] + d[1] * down[1];
        [nx / 2.0 + a / w * nx, ny / 2.0 + b / l * ny]
    }

    /// The floor point (m in {G}) seen at pixel coordinates `px`; inverse of [`Self::project`].
    pub fn unproject(&self, px: [f64; 2]) -> [f64; 2] {
        let (right, down) = self.image_axes();
        let [w, l] = self.footprint_size();
        let [nx, ny] = self.resolution.map(f64::from);
        let a = (px[0] - nx / 2.0) / nx * w;
        let b = (px[1] - ny / 2.0) / ny * l;
        [
            self.lens[0] + a * right[0] + b * down[0],
            self.lens[1] + a * right[1] + b * down[1],
        ]
    }

    /// Footprint corners on the floor, m in {G}: image top-left (the origin of {Ci}),
    /// top-right, bottom-right, bottom-left.
    pub fn footprint_corners(&self) -> [[f64; 2]; 4] {
        let [nx, ny] = self.resolution.map(f64::from);
        [
            self.unproject([0.0, 0.0]),
            self.unproject([nx, 0.0]),
            self.unproject([nx, ny]),
            self.unproject([0.0, ny]),
        ]
    }

    /// Checks the numbers before they reach the GPU.
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |msg: String| Err(RenderError::InvalidInput(msg));
        if !(self.lens.iter().all(|v| v.is_finite()) && self.yaw.is_finite()) {
            return bad(format!(
                "camera lens {:?} / yaw {} must be finite",
                self.lens, self.yaw
            ));
        }
        if self.lens[2] <= 0.0 {
            return bad(format!(
                "camera lens height must be above the floor (> 0 m), got {} m: the chassis' \
                 tilt brought the lens of sensors.height to the floor; raise sensors.height",
                self.lens[2]
            ));
        }
        if !self
            .fov_deg
            .iter()
            .all(|f| f.is_finite() && *f > 0.0 && *f < 180.0)
        {
            return bad(format!(
                "camera fov_deg must lie in (0, 180) degrees, got {:?}",
                self.fov_deg
            ));
        }
        if self.resolution.contains(&0) {
            return bad(format!(
                "camera resolution must be at least 1 x 1 px, got {:?}",
                self.resolution
            ));
        }
        self.overlays.iter().try_for_each(Overlay::validate)
    }

    /// World -> clip matrix (wgpu clip space: z in 0..1).
    pub(crate) fn view_proj(&self) -> Matrix4<f64> {
        let (s, c) = self.yaw.sin_cos();
        let eye = Vector3::from(self.lens);
        let (right, up, back) = match &self.orientation {
            None => (
                Vector3::new(s, -c, 0.0),
                Vector3::new(c, s, 0.0),
                Vector3::new(0.0, 0.0, 1.0),
            ),
            Some(r) => {
                let m = r.matrix();
                (
                    m.column(0).into_owned(),
                    -m.column(1).into_owned(),
                    -m.column(2).into_owned(),
                )
            }
        };
        let view = view_matrix(eye, right, up, back);
        let t = self.tan_half();
        let h = self.lens[2];
        perspective(t[0], t[1], 0.1 * h, 10.0 * h) * view
    }
}

/// Checks three (or any number of) cameras before they are drawn; the message names the
/// camera (1-based).
pub(crate) fn validate_cameras(cams: &[PixyCamera]) -> Result<(), RenderError> {
    for (i, c) in cams.iter().enumerate() {
        c.validate().map_err(|e| match e {
            RenderError::InvalidInput(m) => {
                RenderError::InvalidInput(format!("camera {}: {m}", i + 1))
            }
            other => other,
        })?;
    }
    Ok(())
}

/// Where the overview camera is and how it looks (the scenario's `render.overview` choice,
/// `config::OverviewMode`, is mapped onto one of these by the scene).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum OverviewPlacement {
    /// Orthographic, straight down at the whole floor, north up, with `margin` (m) around it.
    TopDown {
        /// Border around the floor, m.
        margin: f64,
    },
    /// A fixed perspective camera at `eye` looking at `target` (m in {G}), z up.
    Fixed {
        /// Camera position, m.
        eye: [f64; 3],
        /// Point looked at, m.
        target: [f64; 3],
        /// Vertical field of view, degrees.
        fov_y_deg: f64,
    },
    /// A chase camera `back` m behind the robot and `height` m above the floor, looking at the
    /// floor point `ahead` m in front of the robot centre.
    Follow {
        /// Distance behind the robot centre, m.
        back: f64,
        /// Height above the floor, m.
        height: f64,
        /// Look-at point ahead of the robot centre, m.
        ahead: f64,
        /// Vertical field of view, degrees.
        fov_y_deg: f64,
    },
}

/// The overview camera for videos: floor, line, robot body and camera footprints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OverviewCamera {
    /// Where the camera is.
    pub placement: OverviewPlacement,
    /// Image size, pixels (x, y).
    pub resolution: [u32; 2],
    /// Width of the footprint outlines, px (at the robot's distance).
    pub outline_px: f64,
}

impl Default for OverviewCamera {
    /// 640 x 480, top-down over the whole floor with a 0.1 m margin, 2 px outlines.
    fn default() -> Self {
        Self {
            placement: OverviewPlacement::TopDown { margin: 0.1 },
            resolution: [640, 480],
            outline_px: 2.0,
        }
    }
}

impl OverviewCamera {
    /// A camera following the robot: 1.2 m behind, 1.5 m up, looking 0.6 m ahead, 50 deg.
    pub fn follow(resolution: [u32; 2]) -> Self {
        Self {
            placement: OverviewPlacement::Follow {
                back: 1.2,
                height: 1.5,
                ahead: 0.6,
                fov_y_deg: 50.0,
            },
            resolution,
            outline_px: 2.0,
        }
    }

    /// A camera `height` m straight above the robot, north up, 50 deg vertical field of view.
    pub fn follow_above(resolution: [u32; 2], height: f64) -> Self {
        Self {
            placement: OverviewPlacement::Follow {
                back: 0.0,
                height,
                ahead: 0.0,
                fov_y_deg: 50.0,
            },
            resolution,
            outline_px: 2.0,
        }
    }

    /// Checks the numbers before they reach the GPU.
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |msg: String| Err(RenderError::InvalidInput(msg));
        if self.resolution.contains(&0) {
            return bad(format!(
                "overview resolution must be at least 1 x 1 px, got {:?}",
                self.resolution
            ));
        }
        if !(self.outline_px.is_finite() && self.outline_px >= 0.0) {
            return bad(format!(
                "overview outline_px must be >= 0, got {}",
                self.outline_px
            ));
        }
        let fov_ok = |f: f64| f.is_finite() && f > 0.0 && f < 180.0;
        match &self.placement {
            OverviewPlacement::TopDown { margin } => {
                if !(margin.is_finite() && *margin >= 0.0) {
                    return bad(format!("overview margin must be >= 0 m, got {margin}"));
                }
            }
            OverviewPlacement::Fixed {
                eye,
                target,
                fov_y_deg,
            } => {
                if !eye.iter().chain(target.iter()).all(|v| v.is_finite()) || eye == target {
                    return bad(format!(
                        "overview eye {eye:?} and target {target:?} must be finite and distinct"
                    ));
                }
                if !fov_ok(*fov_y_deg) {
                    return bad(format!(
                        "overview fov_y_deg must lie in (0, 180), got {fov_y_deg}"
                    ));
                }
            }
            OverviewPlacement::Follow {
                back,
                height,
                ahead,
                fov_y_deg,
            } => {
                if ![back, height, ahead].iter().all(|v| v.is_finite()) || *height <= 0.0 {
                    return bad(format!(
                        "overview follow back {back}, height {height} (> 0), ahead {ahead} must be finite"
                    ));
                }
                if !fov_ok(*fov_y_deg) {
                    return bad(format!(
                        "overview fov_y_deg must lie in (0, 180), got {fov_y_deg}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// World -> clip matrix for a floor of `floor_size` (m) and a robot at `pose` ({G}), and
    /// the size of one pixel at the robot, m.
    pub(crate) fn view_proj(&self, floor_size: [f64; 2], pose: &Pose) -> (Matrix4<f64>, f64) {
        let [nx, ny] = self.resolution.map(f64::from);
        match &self.placement {
            OverviewPlacement::TopDown { margin } => {
                let ext = [floor_size[0] + 2.0 * margin, floor_size[1] + 2.0 * margin];
                let mpp = (ext[0] / nx).max(ext[1] / ny);
                let (hw, hh) = (mpp * nx / 2.0, mpp * ny / 2.0);
                let top = 10.0;
                let eye = Vector3::new(floor_size[0] / 2.0, floor_size[1] / 2.0, top);
                let view = view_matrix(eye, Vector3::x(), Vector3::y(), Vector3::z());
                (orthographic(hw, hh, 0.0, top + 1.0) * view, mpp)
            }
            OverviewPlacement::Fixed {
                eye,
                target,
                fov_y_deg,
            } => {
                let robot = Vector3::new(pose.x, pose.y, 0.0);
                look_at(
                    Vector3::from(*eye),
                    Vector3::from(*target),
                    *fov_y_deg,
                    nx / ny,
                    ny,
                    robot,
                )
            }
            OverviewPlacement::Follow {
                back,
                height,
                ahead,
                fov_y_deg,
            } => {
                let eye_in_world = pose.point_in_world([-back, 0.0]);
                let target_in_world = pose.point_in_world([*ahead, 0.0]);
                let eye = Vector3::new(eye_in_world[0], eye_in_world[1], *height);
                let target = Vector3::new(target_in_world[0], target_in_world[1], 0.0);
                let robot = Vector3::new(pose.x, pose.y, 0.0);
                look_at(eye, target, *fov_y_deg, nx / ny, ny, robot)
            }
        }
    }
}

fn look_at(
    eye: Vector3<f64>,
    target: Vector3<f64>,
    fov_y_deg: f64,
    aspect: f64,
    rows: f64,
    robot: Vector3<f64>,
) -> (Matrix4<f64>, f64) {
    let back = (eye - target).normalize();
    // Looking straight down, z is no use as "up": take north instead.
    let world_up = if back.cross(&Vector3::z()).norm() < 1e-6 {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let right = world_up.cross(&back).normalize();
    let up = back.cross(&right);
    let ty = (fov_y_deg.to_radians() / 2.0).tan();
    let view = view_matrix(eye, right, up, back);
    let dist = (eye - robot).norm().max(1e-3);
    let mpp = 2.0 * dist * ty / rows;
    (perspective(ty * aspect, ty, 0.02, 100.0) * view, mpp)
}

/// World -> view matrix of a camera at `eye` with orthonormal `right`, `up`, `back` axes.
fn view_matrix(
    eye: Vector3<f64>,
    right: Vector3<f64>,
    up: Vector3<f64>,
    back: Vector3<f64>,
) -> Matrix4<f64> {
    Matrix4::new(
        right.x,
        right.y,
        right.z,
        -right.dot(&eye),
        up.x,
        up.y,
        up.z,
        -up.dot(&eye),
        back.x,
        back.y,
        back.z,
        -back.dot(&eye),
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Right-handed perspective (looking down -z) with tan of the half fields of view `tx`, `ty`,
/// into wgpu's clip space (depth 0 at `near`, 1 at `far`).
fn perspective(tx: f64, ty: f64, near: f64, far: f64) -> Matrix4<f64> {
    Matrix4::new(
        1.0 / tx,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0 / ty,
        0.0,
        0.0,
        0.0,
        0.0,
        far / (near - far),
        near * far / (near - far),
        0.0,
        0.0,
        -1.0,
        0.0,
    )
}

/// Orthographic projection of the view box +-hw x +-hh, depths `near`..`far` along -z.
fn orthographic(hw: f64, hh: f64, near: f64, far: f64) -> Matrix4<f64> {
    Matrix4::new(
        1.0 / hw,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0 / hh,
        0.0,
        0.0,
        0.0,
        0.0,
        -1.0 / (far - near),
        -near / (far - near),
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;

    fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
        (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol
    }

    #[test]
    fn image_top_is_forward_and_right_is_right() {
        // Robot heading north (theta = 90 deg): forward = +y_G, robot right = +x_G.
        let cam = PixyCamera::new([1.0, 1.0, 0.45], std::f64::consts::FRAC_PI_2);
        let c = cam.project([1.0, 1.0]);
        assert!(close(c, [158.0, 104.0], 1e-9), "{c:?}");
        let ahead = cam.project([1.0, 1.1]);
        assert!(ahead[1] < 104.0 && (ahead[0] - 158.0).abs() < 1e-9);
        let right = cam.project([1.1, 1.0]);
        assert!(right[0] > 158.0 && (right[1] - 104.0).abs() < 1e-9);
        // Footprint w = 2 h tan 30, l = 2 h tan 20.
        let [w, l] = cam.footprint_size();
        assert!((w - 0.9 * 30f64.to_radians().tan()).abs() < 1e-12);
        assert!((l - 0.9 * 20f64.to_radians().tan()).abs() < 1e-12);
        // Top-left corner of the footprint is ahead-left of the lens.
        let tl = cam.footprint_corners()[0];
        assert!(close(tl, [1.0 - w / 2.0, 1.0 + l / 2.0], 1e-12), "{tl:?}");
    }

    #[test]
    fn project_and_unproject_agree_with_the_matrix() {
        let cam = PixyCamera::new([2.3, 1.7, 0.45], 0.7);
        let m = cam.view_proj();
        for p in [[2.3, 1.7], [2.4, 1.65], [2.1, 1.8]] {
            let px = cam.project(p);
            assert!(close(cam.unproject(px), p, 1e-12));
            let clip = m * Vector4::new(p[0], p[1], 0.0, 1.0);
            let ndc = [clip.x / clip.w, clip.y / clip.w];
            let from_ndc = [(ndc[0] + 1.0) / 2.0 * 316.0, (1.0 - ndc[1]) / 2.0 * 208.0];
            assert!(close(px, from_ndc, 1e-9), "{px:?} vs {from_ndc:?}");
            let depth = clip.z / clip.w;
            assert!(depth > 0.0 && depth < 1.0);
        }
    }

    #[test]
    fn cameras_from_the_rig_agree_with_eqs_2_to_4() {
        let rig = SensorRig::on_track_arc(0.25, 1.0, 0.45, pixy2::FOV_DEG, pixy2::FRAME_SIZE);
        let pose = Pose::new(1.0, 2.0, 2.1);
        let cams = PixyCamera::from_rig(&rig, &pose);
        let [w, l] = rig.footprint;
        for (i, cam) in cams.iter().enumerate() {
            assert_eq!(cam.lens, rig.lens_in_world(i, &pose));
            assert_eq!(cam.footprint_size(), rig.footprint);
            // The camera's footprint corners are the corners of {Ci} mapped to {G} by
            // eqs (2)-(4) and eq (1): the renderer and the estimator share one geometry.
            let corners_in_sensor = [[0.0, 0.0], [w, 0.0], [w, l], [0.0, l]];
            for (k, c) in corners_in_sensor.iter().enumerate() {
                let point_in_world = pose.point_in_world(rig.robot_from_sensor(i, *c));
                let seen = cam.footprint_corners()[k];
                assert!(
                    close(seen, point_in_world, 1e-12),
                    "{seen:?} {point_in_world:?}"
                );
            }
        }
    }

    #[test]
    fn top_down_overview_fits_the_floor() {
        let cam = OverviewCamera::default();
        let (m, mpp) = cam.view_proj([4.0, 4.0], &Pose::default());
        assert!((mpp - 4.2 / 480.0).abs() < 1e-12);
        let clip = m * Vector4::new(0.0, 4.0, 0.0, 1.0);
        // North-west corner maps into the upper-left quadrant, inside the image.
        assert!(clip.x < 0.0 && clip.y > 0.0 && clip.x > -1.0 && clip.y < 1.0);
        let follow = OverviewCamera::follow([640, 480]);
        let (m, _) = follow.view_proj([4.0, 4.0], &Pose::new(2.0, 1.0, 0.0));
        let clip = m * Vector4::new(2.6, 1.0, 0.0, 1.0);
        assert!((clip.x / clip.w).abs() < 1e-9 && (clip.y / clip.w).abs() < 1e-9);
        // Straight above: the robot at the centre, north up, east right.
        let above = OverviewCamera::follow_above([640, 480], 2.0);
        let (m, mpp) = above.view_proj([4.0, 4.0], &Pose::new(1.0, 3.0, 2.0));
        let ndc = |x: f64, y: f64| {
            let c = m * Vector4::new(x, y, 0.0, 1.0);
            [c.x / c.w, c.y / c.w]
        };
        assert!(close(ndc(1.0, 3.0), [0.0, 0.0], 1e-9));
        assert!(ndc(1.0, 3.1)[1] > 0.0 && ndc(1.1, 3.0)[0] > 0.0);
        assert!((mpp - 2.0 * 2.0 * 25f64.to_radians().tan() / 480.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_cameras() {
        let mut cam = PixyCamera::new([1.0, 1.0, 0.45], 0.0);
        assert!(cam.validate().is_ok());
        cam.lens[2] = 0.0;
        assert!(cam.validate().is_err());
        let mut cam = PixyCamera::new([1.0, 1.0, 0.45], 0.0);
        cam.fov_deg = [180.0, 40.0];
        assert!(cam.validate().is_err());
        let mut cam = PixyCamera::new([1.0, 1.0, 0.45], f64::NAN);
        assert!(cam.validate().is_err());
        cam.yaw = 0.0;
        cam.overlays
            .push(Overlay::blob([1.0, 1.0], f64::INFINITY, [0; 3]));
        assert!(cam.validate().is_err());
        let ov = OverviewCamera {
            resolution: [0, 10],
            ..OverviewCamera::default()
        };
        assert!(ov.validate().is_err());
    }
}
