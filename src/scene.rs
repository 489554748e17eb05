//! The rendered world of a scenario: the floor (with its line and floor faults), the three
//! Pixy2 cameras at a robot pose (with lens faults), the overview camera and robot body.
//!
//! This maps scenario data onto the renderer's plain inputs; the GPU work itself stays in
//! `render`. One `Scene` (one GPU device) serves both the camera sensing and the video.

use std::sync::{Arc, Mutex};

use image::RgbaImage;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::config::{CameraParams, FaultKind, OcclusionShape, OverviewMode, Scenario};
use crate::faults::{apply_pixel_effects, FaultSet, PixelEffects};
use crate::geometry::{Circle, Pose, SensorRig};
use crate::render::floormap::FloorMap;
use crate::render::floorview;
use crate::render::sensor::{
    self, CameraPose, ExposeInput, FloorSource, SensorGeometry, Source, SubExposure,
};
use crate::render::{
    paint_floor_barcodes, paint_smudge, AdapterInfo, AdapterPreference, FloorImage, FloorSpec,
    GpuContext, Overlay, OverviewCamera, PixyCamera, RenderError, Renderer, RobotDraw, TexelRect,
};

/// The three cameras' frames of one exposure.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// The video views (316 x 208 for the stock frame): the pinhole render for the ideal
    /// camera, else the 2 x 2 debayered raw frame (what PixyMon shows).
    pub video: [RgbaImage; 3],
    /// The raw Bayer frames (one byte per sensor pixel, row-major, B G / G R), for the
    /// sensor models; `None` for the ideal pinhole.
    pub raw: Option<[Vec<u8>; 3]>,
    /// Size of each raw frame, sensor px (columns, rows): twice the video size.
    pub raw_size: [u32; 2],
    /// Exposure each camera used, ms.
    pub exposure_ms: [f64; 3],
    /// Sub-exposures each camera integrated per row (1 without motion blur).
    pub subexposures: [usize; 3],
}

/// One exposure of the three cameras as the line programs take it: the working images when
/// they were computed straight from the sensor samples, and the full frame (made now, or on
/// demand).
#[derive(Debug)]
pub struct WorkingFrame {
    /// The three 636 x 104 working images (the greens the grabbers read), or `None` when only
    /// the full frame was made (capture it from [`Self::full`]).
    pub working: Option<[Vec<u8>; 3]>,
    /// The full frame: raw Bayer frames and video views.
    pub full: FullFrame,
}

/// A full frame, made already or on demand from the exposure's pass-1 pictures.
// One per camera frame, moved once: boxing the ready frame would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum FullFrame {
    /// Made with the exposure.
    Ready(SensorFrame),
    /// Made on demand from the pass-1 pictures ([`DeferredFrame::frame`]).
    Deferred(Box<DeferredFrame>),
    /// Not made, nor makeable: the scene was told that no full frame would be asked for
    /// ([`Scene::set_full_frames`]), so only the sensor rows the working images read got
    /// their sub-exposure poses.
    Dropped,
}

impl FullFrame {
    /// The full frame (making it if it is deferred); `None` when it was dropped.
    pub fn into_frame(self) -> Option<SensorFrame> {
        match self {
            Self::Ready(f) => Some(f),
            Self::Deferred(d) => Some(d.frame()),
            Self::Dropped => None,
        }
    }
}

/// One camera's exposure plan: the pass-1 view (or the floor's level of detail), the
/// sub-exposures and what the sensor pass needs besides the picture.
#[derive(Debug, Clone)]
struct ExposurePlan {
    /// The pass-1 view; `None` when the floor is sampled directly.
    view: Option<sensor::PinholeView>,
    /// Level of detail of the floor at the image centre ([`sensor::floor_lod`]), when the
    /// floor is sampled directly.
    lod: f64,
    subs: Vec<SubExposure>,
    ranges: Vec<std::ops::Range<usize>>,
    end: CameraPose,
    n: usize,
    overlays: Vec<Overlay>,
    seed: u64,
    exposure_ms: f64,
}

/// A sensor-model exposure whose raw frames and video views are made only when asked for:
/// everything the sensor pass needs (lookup, camera model, pass-1 pictures, plans, the
/// pixel-effect faults of the frame). Only exposures without auto exposure or a faulted
/// motion blur are deferred, so making the frame later changes nothing in the scene and
/// gives the same bytes as making it at once.
pub struct DeferredFrame {
    geom: Arc<SensorGeometry>,
    params: CameraParams,
    source: FrameSource,
    plans: Vec<ExposurePlan>,
    raw_size: [u32; 2],
    exposure_ms: [f64; 3],
    effects: [PixelEffects; 3],
}

impl std::fmt::Debug for DeferredFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeferredFrame")
            .field("raw_size", &self.raw_size)
            .field("exposure_ms", &self.exposure_ms)
            .finish_non_exhaustive()
    }
}

/// What a frame's sensor pass samples: the three pass-1 pictures, or the floor.
enum FrameSource {
    /// Pass-1 pictures, one per camera.
    Pictures([RgbaImage; 3]),
    /// The floor as it was at the exposure.
    Floor(Arc<FloorMap>),
}

impl DeferredFrame {
    fn input(&self, i: usize) -> ExposeInput<'_> {
        let plan = &self.plans[i];
        ExposeInput {
            params: &self.params,
            exposure_ms: plan.exposure_ms,
            subs: &plan.subs,
            rows: &plan.ranges,
            lamp_pose: plan.end,
            overlays: &plan.overlays,
            seed: plan.seed,
        }
    }

    /// Camera `i`'s sample source.
    fn source(&self, i: usize) -> Source<'_> {
        let plan = &self.plans[i];
        match (&self.source, &plan.view) {
            (FrameSource::Pictures(p), Some(view)) => Source::Pinhole {
                view,
                picture: &p[i],
            },
            (FrameSource::Floor(map), _) => Source::Floor(FloorSource::new(map, plan.lod)),
            (FrameSource::Pictures(_), None) => unreachable!("pictures come with their views"),
        }
    }

    fn expose(&self, i: usize) -> Vec<u8> {
        sensor::expose_from(&self.geom, self.source(i), &self.input(i))
    }

    fn expose_working(&self, i: usize) -> Option<Vec<u8>> {
        sensor::expose_working_from(&self.geom, self.source(i), &self.input(i))
    }

    fn frame_of(&self, raws: [Vec<u8>; 3]) -> SensorFrame {
        let size = self.geom.size;
        SensorFrame {
            video: std::array::from_fn(|i| sensor::debayer(&raws[i], size)),
            raw: Some(raws),
            raw_size: self.raw_size,
            exposure_ms: self.exposure_ms,
            subexposures: std::array::from_fn(|i| self.plans[i].n),
        }
    }

    /// The full frame: the raw Bayer frames (with the pixel-effect faults) and their video
    /// views.
    pub fn frame(&self) -> SensorFrame {
        self.frame_with([None; 3])
    }

    /// [`Self::frame`] given the working images the line programs took of this exposure
    /// (`working[i]` for camera `i`, as [`WorkingFrame::working`] gave them): a camera
    /// without pixel-effect faults copies the quarter of its raw samples that its working
    /// image holds ([`sensor::expose_from_known`]), the same bytes.
    pub fn frame_with(&self, working: [Option<&[u8]>; 3]) -> SensorFrame {
        self.frame_of(std::array::from_fn(|i| {
            let fx = &self.effects[i];
            let known = working[i].filter(|_| fx.is_identity());
            let mut raw =
                sensor::expose_from_known(&self.geom, self.source(i), &self.input(i), known);
            apply_pixel_effects_raw(&mut raw, self.geom.size, fx);
            raw
        }))
    }
}

/// Largest side of a pass-1 pinhole view, px.
const PASS1_MAX_SIDE: u32 = 2048;

/// The rotation of every camera of the rig (camera axes to {G}) for a chassis pose ({R} in
/// {G}): the cameras differ only in their lens positions.
fn camera_rotation(chassis: &Isometry3<f64>) -> Rotation3<f64> {
    chassis.rotation.to_rotation_matrix() * camera_in_robot()
}

/// [`Scene::camera_pose`] of camera `i` of `rig` given the cameras' common rotation for
/// `chassis` ([`camera_rotation`]): the same bytes, the rotation made once for the three
/// cameras.
fn camera_pose_on(
    rig: &SensorRig,
    i: usize,
    chassis: &Isometry3<f64>,
    rotation: &Rotation3<f64>,
) -> CameraPose {
    let l = rig.lens[i];
    let p = chassis * nalgebra::Point3::new(l[0], l[1], rig.height);
    CameraPose {
        position: p.coords,
        rotation: *rotation,
    }
}

/// One chassis pose ({R} in {G}) and the cameras' rotation for it ([`camera_rotation`]).
type ChassisAt = (Isometry3<f64>, Rotation3<f64>);

/// The sub-exposures of camera `i` of `rig` at `times` (a [`sensor::schedule`] ending at
/// `t`): each time's pose, the previous one's where a time repeats, `end` at `t` itself, and
/// otherwise the camera's pose on the chassis pose `chassis_at` gives there. `shared` holds,
/// per time, that chassis pose and the cameras' rotation once made, for the next camera with
/// the same times (the three cameras' times are the same when their exposures and
/// sub-exposure counts are): the chassis pose is interpolated once per time instead of once
/// per camera, with the bytes of [`Scene::camera_pose`] on `chassis_at(time)`.
fn subexposures(
    rig: &SensorRig,
    i: usize,
    times: &[f64],
    t: f64,
    end: CameraPose,
    chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
    shared: &mut Vec<Option<ChassisAt>>,
) -> Vec<SubExposure> {
    shared.resize(times.len(), None);
    let mut subs: Vec<SubExposure> = Vec::with_capacity(times.len());
    for (&tk, slot) in times.iter().zip(shared.iter_mut()) {
        let pose = match subs.last() {
            Some(last) if last.t == tk => last.pose,
            _ if tk == t => end,
            _ => {
                let (chassis, rotation) = slot.get_or_insert_with(|| {
                    let chassis = chassis_at(tk);
                    (chassis, camera_rotation(&chassis))
                });
                camera_pose_on(rig, i, chassis, rotation)
            }
        };
        subs.push(SubExposure { t: tk, pose });
    }
    subs
}

/// The robot frame {R} as a 3D isometry of a flat pose (origin on the floor, z up).
pub fn flat_chassis(pose: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(pose.x, pose.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pose.theta),
    )
}

/// The camera axes (x = image right = -y_R, y = image down = -x_R, z = optical axis = -z_R)
/// in {R}.
fn camera_in_robot() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0))
}

/// The flat pose (x, y, heading) under a 3D chassis pose ({R}'s origin and the heading of its
/// x axis).
pub fn flat_pose(iso: &Isometry3<f64>) -> Pose {
    flat_of(iso).0
}

/// The flat pose (x, y, heading) under a 3D chassis pose, and whether the chassis is exactly
/// level on the floor (z = 0, no roll or pitch).
fn flat_of(iso: &Isometry3<f64>) -> (Pose, bool) {
    let t = iso.translation.vector;
    let x_axis = iso.rotation * Vector3::x();
    let z_axis = iso.rotation * Vector3::z();
    let pose = Pose::new(t.x, t.y, x_axis.y.atan2(x_axis.x));
    let level = t.z == 0.0 && z_axis.x == 0.0 && z_axis.y == 0.0;
    (pose, level)
}

/// A scene shared by the camera sensing and the video writer of one run.
pub type SharedScene = Arc<Mutex<Scene>>;

/// Floor texels: 1 mm is finer than a Pixy2 pixel at 0.45 m (1.6 mm).
pub const FLOOR_TEXEL_M: f64 = 0.001;

/// Whether a fault of this kind is painted into the floor picture while it is active.
/// Readies the tiled floor for a frame whose views have the levels of detail `lods`: the
/// coarser levels a footprint needs are made once, on first need, and the colour beyond the
/// floor follows the renderer's `background`.
fn prepare_floor_map(
    map: &mut Arc<FloorMap>,
    lods: impl Iterator<Item = f64>,
    background: [u8; 3],
) {
    let top = lods.map(f64::ceil).fold(0.0, f64::max);
    let need = if top > 0.0 { top as usize } else { 0 };
    if map.level(need.min(map.level_count() - 1)).is_none() {
        Arc::make_mut(map).ensure_level(need);
    }
    if map.background() != background {
        Arc::make_mut(map).set_background(background);
    }
}

/// Whether the ideal pinhole of `sc` may draw its views from the tiled floor (on a CPU
/// adapter): `render.camera_sampling = "auto"` and no obstacle in the scene (`obstacles`, the
/// scenario's drawn obstacles), so that nothing but the floor can be in view.
fn ideal_samples_floor(sc: &Scenario, obstacles: &[crate::render::ObstacleDraw]) -> bool {
    obstacles.is_empty() && sc.render.camera_sampling == crate::config::CameraSampling::Auto
}

fn paints_floor(kind: &FaultKind) -> bool {
    matches!(
        kind,
        FaultKind::LineGap { .. }
            | FaultKind::LineFade { .. }
            | FaultKind::FloorObject { .. }
            | FaultKind::BarcodeSmudge { .. }
    )
}

/// Colour of tape or dirt on a lens.
pub const OCCLUSION_RGB: [u8; 3] = [25, 22, 20];

/// The renderer plus everything needed to turn a pose and a time into images.
pub struct Scene {
    renderer: Renderer,
    /// The floor picture without faults, kept only when a fault paints the floor (it is
    /// repainted from this when one starts or ends): 64 MB for the stock 4 m floor.
    base_floor: Option<FloorImage>,
    applied: Vec<usize>,
    /// Texels the applied floor faults painted (the union of their rectangles).
    painted: TexelRect,
    rig: SensorRig,
    circle: Circle,
    /// The track section and its route (for line faults placed along a path).
    track: crate::config::Track,
    track_shape: crate::config::TrackShape,
    route: crate::geometry::path::Route,
    floor_rgb: [u8; 3],
    line_rgb: [u8; 3],
    faults: FaultSet,
    robot: RobotDraw,
    overview: OverviewCamera,
    /// The floor's barcodes (for `barcode_smudge`).
    barcodes: Vec<crate::config::FloorBarcode>,
    camera: CameraParams,
    geometry: Option<Arc<SensorGeometry>>,
    exposure_ms: [f64; 3],
    seed: u64,
    /// Wall time of the CPU sensor pass since the last [`Scene::take_sensor_seconds`], s.
    sensor_s: f64,
    /// Pass-1 pictures of a frame done with, for the next frame to render into.
    spare: Option<[RgbaImage; 3]>,
    /// Whether a frame's full raw frames and video views may be asked for after its working
    /// images ([`Self::set_full_frames`]).
    full_frames: bool,
    /// The floor, tiled, when the sensor models sample it directly (`render.camera_sampling
    /// = "auto"` and nothing but the floor in view: no obstacles), or the ideal pinhole draws
    /// its views from it (the same, on a CPU adapter).
    floor_map: Option<Arc<FloorMap>>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("adapter", self.renderer.adapter_info())
            .finish_non_exhaustive()
    }
}

impl Scene {
    /// Builds the floor of a scenario and opens the GPU on the adapter `adapter` picks.
    pub fn new(sc: &Scenario, adapter: AdapterPreference) -> Result<Self, RenderError> {
        let camera = sc.sensors.camera.effective();
        let rig = SensorRig::of(sc);
        // The GPU context (a tenth of a second on a software adapter, mostly on one core)
        // and the sensor geometry open on their own thread while the floor is painted and
        // tiled.
        let (floor, (ctx, geometry)) = std::thread::scope(|scope| {
            let other = scope.spawn(|| {
                let ctx = GpuContext::new(adapter);
                let geometry = (!camera.is_pinhole() && ctx.is_ok())
                    .then(|| Arc::new(SensorGeometry::new(rig.resolution, rig.fov_deg, &camera)));
                (ctx, geometry)
            });
            let floor = Self::floor_of(sc, &camera);
            let other = other
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (floor, other)
        });
        // A bad floor is reported before a GPU that failed to open, as before.
        let (spec, mut floor_map, faults, repaints, obstacles) = floor?;
        let ctx = ctx?;
        // The ideal pinhole's views are drawn from the tiled floor on the CPU where the
        // adapter's raster is itself a CPU pass (a sixth of its time: `render::floorview`);
        // a hardware GPU keeps the raster.
        if camera.is_pinhole()
            && ctx.info().device_type == "Cpu"
            && ideal_samples_floor(sc, &obstacles)
        {
            floor_map = Some(Arc::new(FloorMap::new(
                &spec.image,
                crate::render::DEFAULT_BACKGROUND_RGB,
            )));
        }
        // The picture is kept only when a fault will repaint the floor (the renderer takes a
        // copy to upload); otherwise the renderer takes it. Either way it is uploaded at the
        // first render that samples it: never, when the sensor models sample the floor
        // directly and no video is drawn.
        let (mut renderer, base_floor) = if repaints {
            let copy = FloorSpec {
                size: spec.size,
                image: spec.image.clone(),
            };
            let renderer = Renderer::with_context_taking_floor(ctx, copy)?;
            (renderer, Some(spec.image))
        } else {
            (Renderer::with_context_taking_floor(ctx, spec)?, None)
        };
        renderer.set_obstacles(&obstacles);
        let ch = &sc.chassis;
        let robot = RobotDraw {
            pose: Pose::default(),
            chassis: ch.size,
            wheel_radius: sc.robot.wheel_radius,
            half_track: sc.robot.half_track,
            wheel_width: ch.wheel_width,
            footprints: Vec::new(),
        };
        let res = sc.render.overview_resolution;
        let overview = match sc.render.overview {
            OverviewMode::Fixed => OverviewCamera {
                resolution: res,
                ..OverviewCamera::default()
            },
            OverviewMode::Follow => OverviewCamera::follow(res),
        };
        let mut s = Self {
            camera,
            geometry,
            exposure_ms: [camera.exposure_ms; 3],
            seed: sc.seed,
            sensor_s: 0.0,
            spare: None,
            full_frames: true,
            floor_map,
            renderer,
            base_floor,
            applied: Vec::new(),
            painted: TexelRect::default(),
            rig,
            circle: Circle::from_track(&sc.track),
            track: sc.track.clone(),
            track_shape: sc.track.shape,
            route: crate::track::route_of(sc),
            floor_rgb: sc.floor.color,
            line_rgb: sc.floor.line_color,
            faults,
            robot,
            overview,
            barcodes: sc.floor.barcodes.clone(),
        };
        s.update_floor(0.0)?;
        crate::stop::check()?;
        Ok(s)
    }

    /// The floor of a scenario, its tiled map when the sensor models sample the floor
    /// directly (for `camera`, the effective camera), its faults, whether one repaints the
    /// floor, and its obstacles.
    #[allow(clippy::type_complexity)]
    fn floor_of(
        sc: &Scenario,
        camera: &CameraParams,
    ) -> Result<
        (
            FloorSpec,
            Option<Arc<FloorMap>>,
            FaultSet,
            bool,
            Vec<crate::render::ObstacleDraw>,
        ),
        RenderError,
    > {
        let base_floor = base_floor(sc)?;
        let floor_size = base_floor.extent();
        let faults = FaultSet::new(sc);
        let spec = FloorSpec {
            size: floor_size,
            image: base_floor,
        };
        let repaints = faults.iter().any(|(_, f)| paints_floor(&f.kind));
        let obstacles = crate::render::ObstacleDraw::of_scenario(sc);
        // The ideal pinhole's map is made once the adapter is known (see `Scene::new`).
        let floor_map = (!camera.is_pinhole()
            && obstacles.is_empty()
            && sc.render.camera_sampling == crate::config::CameraSampling::Auto)
            .then(|| {
                Arc::new(FloorMap::new(
                    &spec.image,
                    crate::render::DEFAULT_BACKGROUND_RGB,
                ))
            });
        Ok((spec, floor_map, faults, repaints, obstacles))
    }

    /// Wraps the scene for sharing.
    pub fn shared(self) -> SharedScene {
        Arc::new(Mutex::new(self))
    }

    /// The graphics adapter in use.
    pub fn adapter(&self) -> &AdapterInfo {
        self.renderer.adapter_info()
    }

    /// The sensor rig.
    pub fn rig(&self) -> &SensorRig {
        &self.rig
    }

    /// The renderer under the scene, for views a run does not make (cameras with hand-made
    /// overlays, debug renders). A floor set through it stays until the set of active floor
    /// faults next changes.
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// Where a line fault sits: on a circle, the arc around `at_deg` (an `at_s` or `at` turned
    /// into that angle); on a path, the route's pieces over `length` m around the place.
    fn line_stretch(
        &self,
        at_deg: Option<f64>,
        at_s: Option<f64>,
        at: Option<[f64; 2]>,
        length: f64,
    ) -> Stretch {
        match (self.track_shape, at_deg) {
            (crate::config::TrackShape::Circle, Some(d)) => Stretch::Arc(d),
            (crate::config::TrackShape::Circle, None) => {
                let s = crate::config::line_place_s(&self.track, &self.route, None, at_s, at);
                Stretch::Arc((s / self.circle.radius - std::f64::consts::FRAC_PI_2).to_degrees())
            }
            (crate::config::TrackShape::Path, _) => {
                let s = crate::config::line_place_s(&self.track, &self.route, at_deg, at_s, at);
                Stretch::Pieces(self.route.stretch(s - 0.5 * length, s + 0.5 * length))
            }
        }
    }

    /// Redraws the floor when the set of active floor faults changes at time `t`.
    fn update_floor(&mut self, t: f64) -> Result<(), RenderError> {
        let active: Vec<usize> = self
            .faults
            .active(t)
            .filter(|(_, f)| paints_floor(&f.kind))
            .map(|(i, _)| i)
            .collect();
        if active == self.applied {
            return Ok(());
        }
        // Kept whenever a fault paints the floor, so whenever `active` can change.
        let Some(base) = &self.base_floor else {
            return Ok(());
        };
        let mut img = base.clone();
        let mut painted = TexelRect::default();
        let c = self.circle;
        for &i in &active {
            let (_, f) = self.faults.iter().nth(i).expect("index from iter");
            match f.kind {
                FaultKind::LineGap {
                    at_deg,
                    at_s,
                    at,
                    length,
                } => match self.line_stretch(at_deg, at_s, at, length) {
                    Stretch::Arc(deg) => {
                        let (_, r) = erase_arc(&mut img, &c, deg, length, self.floor_rgb);
                        painted = painted.union(&r);
                    }
                    Stretch::Pieces(p) => {
                        let r = erase_path(&mut img, &p, c.line_width, self.floor_rgb);
                        painted = painted.union(&r);
                    }
                },
                FaultKind::LineFade {
                    at_deg,
                    at_s,
                    at,
                    length,
                    contrast,
                } => match self.line_stretch(at_deg, at_s, at, length) {
                    Stretch::Arc(deg) => {
                        let ((a0, a1), r) = erase_arc(&mut img, &c, deg, length, self.floor_rgb);
                        painted = painted.union(&r);
                        let r = img.paint_ring_arc(
                            c.center,
                            c.radius,
                            c.line_width,
                            a0,
                            a1,
                            self.line_rgb,
                            contrast,
                        );
                        painted = painted.union(&r);
                    }
                    Stretch::Pieces(p) => {
                        let r = erase_path(&mut img, &p, c.line_width, self.floor_rgb);
                        painted = painted.union(&r);
                        let r = img.paint_path(&p, c.line_width, self.line_rgb, contrast);
                        painted = painted.union(&r);
                    }
                },
                FaultKind::FloorObject {
                    center,
                    size,
                    color,
                    ..
                } => {
                    let r = img.paint_rect(
                        [center[0] - 0.5 * size[0], center[1] - 0.5 * size[1]],
                        [center[0] + 0.5 * size[0], center[1] + 0.5 * size[1]],
                        color,
                        1.0,
                    );
                    painted = painted.union(&r);
                }
                FaultKind::BarcodeSmudge { barcode, coverage } => {
                    if let Some(b) = self.barcodes.get(barcode) {
                        let r = paint_smudge(&mut img, b, coverage, self.line_rgb);
                        painted = painted.union(&r);
                    }
                }
                _ => {}
            }
        }
        // Outside the faults painted before and now, `img` is the floor on the GPU: only
        // that region is uploaded and its mips recomputed (the same texels as a full upload).
        let rect = self.painted.union(&painted);
        self.renderer.update_floor_region(&img, rect)?;
        if let Some(map) = self.floor_map.as_mut() {
            Arc::make_mut(map).update(&img, rect);
        }
        self.painted = painted;
        self.applied = active;
        Ok(())
    }

    /// The three Pixy2 cameras of the rig at a pose ({G}), with the lens faults active at `t`.
    pub fn cameras(&self, pose: &Pose, t: f64) -> [PixyCamera; 3] {
        let resolution = self.rig.resolution;
        let [w, h] = resolution.map(f64::from);
        let mut cams = PixyCamera::from_rig(&self.rig, pose);
        for (i, cam) in cams.iter_mut().enumerate() {
            let overlays = &mut cam.overlays;
            for (_, f) in self.faults.active(t) {
                match f.kind {
                    FaultKind::LensOcclusion {
                        sensor,
                        coverage,
                        shape,
                        position,
                    } if sensor.includes(i) => {
                        let c = [position[0] * w, position[1] * h];
                        overlays.push(match shape {
                            OcclusionShape::Blob => Overlay::blob(
                                c,
                                (coverage * w * h / std::f64::consts::PI).sqrt(),
                                OCCLUSION_RGB,
                            ),
                            OcclusionShape::Band => {
                                let half = 0.5 * coverage * h;
                                Overlay::band(
                                    c[1] - half,
                                    c[1] + half,
                                    resolution[0],
                                    OCCLUSION_RGB,
                                )
                            }
                        });
                    }
                    FaultKind::Glare {
                        sensor,
                        position,
                        radius,
                        strength,
                    } if sensor.includes(i) => {
                        overlays.push(Overlay::glare(
                            [position[0] * w, position[1] * h],
                            radius * w,
                            strength,
                        ));
                    }
                    _ => {}
                }
            }
        }
        cams
    }

    /// Renders the three Pixy2 views at a flat pose and time, with every visual fault applied
    /// (floor, lens, then pixel effects seeded by `frame`): the video views of
    /// [`Self::render_frame`] for a chassis standing still and level at `pose`.
    pub fn render_views(
        &mut self,
        pose: &Pose,
        t: f64,
        frame: u64,
    ) -> Result<[RgbaImage; 3], RenderError> {
        let iso = flat_chassis(pose);
        Ok(self.render_frame(&|_| iso, t, frame)?.video)
    }

    /// Wall time of the CPU sensor pass (raw samples from the pass-1 pictures) since the
    /// last call, s (for the benchmark's stage table).
    pub fn take_sensor_seconds(&mut self) -> f64 {
        std::mem::take(&mut self.sensor_s)
    }

    /// Whether the full raw frames and video views of a frame may be asked for after its
    /// working images (`true` when a scene is made). A run that writes no video and no
    /// `run.mcap` and serves no live view sets `false`: the sensor models then make the
    /// sub-exposure poses of only the sensor rows the line programs read (the working
    /// images keep their bytes), and camera sensing has no [`crate::sensing::Sensing::camera_frame`].
    pub fn set_full_frames(&mut self, on: bool) {
        self.full_frames = on;
    }

    /// Hands back a deferred frame that is done with: the next frame renders its pass-1
    /// pictures into the same memory.
    pub fn recycle(&mut self, frame: DeferredFrame) {
        if let FrameSource::Pictures(p) = frame.source {
            self.spare = Some(p);
        }
    }

    /// True when the sensor models sample the floor directly (no pass-1 raster), or the ideal
    /// pinhole draws its views from the tiled floor on the CPU (on a CPU adapter, with
    /// `render.camera_sampling = "auto"` and no obstacles; a view with a lens overlay still
    /// takes the raster).
    pub fn samples_floor(&self) -> bool {
        self.floor_map.is_some()
    }

    /// The effective camera model.
    pub fn camera(&self) -> &CameraParams {
        &self.camera
    }

    /// The per-model sensor lookup (`None` for the ideal pinhole).
    pub fn sensor_geometry(&self) -> Option<&SensorGeometry> {
        self.geometry.as_deref()
    }

    /// The pose of camera `i` for a chassis pose: lens at (x_i, y_i, `sensors.height`) in {R},
    /// looking down -z_R, image right = -y_R, image down = -x_R.
    pub fn camera_pose(&self, i: usize, chassis: &Isometry3<f64>) -> CameraPose {
        camera_pose_on(&self.rig, i, chassis, &camera_rotation(chassis))
    }

    /// Renders the three cameras' frames of the exposure that ends at `t` (s), the chassis
    /// pose at any time given by `chassis_at` ({R} in {G}, for the past exposure and readout),
    /// with every visual fault applied; `frame` seeds the noise.
    ///
    /// The ideal pinhole renders each view straight from the chassis pose at `t` (a level
    /// chassis gives today's frames exactly). The sensor models render the raw Bayer frame
    /// (see [`crate::render::sensor`]): motion blur averages sub-exposures over
    /// `[t_r - exposure, t_r]` for each row r, and the rolling shutter ends row r's exposure at
    /// `t_r = t - readout (1 - r / (rows - 1))`, each row from the poses of its own times; the
    /// number of sub-exposures per row is one per 2 sensor px of image motion over the
    /// exposure ([`sensor::subexposures_for`]).
    pub fn render_frame(
        &mut self,
        chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
        t: f64,
        frame: u64,
    ) -> Result<SensorFrame, RenderError> {
        // A render for the full frame never drops it (only working-image renders do).
        self.render(chassis_at, t, frame, false)?
            .full
            .into_frame()
            .ok_or_else(|| RenderError::InvalidInput("the full frame was dropped".into()))
    }

    /// The exposure of [`Self::render_frame`] for the line programs: with a sensor model on
    /// the stock 632 x 416 sensor, no auto exposure and no faulted motion blur, only the
    /// samples each grabber reads are computed ([`sensor::expose_working`], byte-identical to
    /// capturing the full raw frame), and the raw frames and video views are made only when
    /// [`WorkingFrame::full`] asks for them; a faulted gain, noise or light level is applied
    /// to those samples ([`apply_pixel_effects_working`]). Otherwise the full frame is made at
    /// once and `working` is `None`.
    pub fn render_working(
        &mut self,
        chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
        t: f64,
        frame: u64,
    ) -> Result<WorkingFrame, RenderError> {
        self.render(chassis_at, t, frame, true)
    }

    fn render(
        &mut self,
        chassis_at: &dyn Fn(f64) -> Isometry3<f64>,
        t: f64,
        frame: u64,
        working_only: bool,
    ) -> Result<WorkingFrame, RenderError> {
        self.update_floor(t)?;
        let now = chassis_at(t);
        let (pose, level) = flat_of(&now);
        let mut cams = self.cameras(&pose, t);
        let raw_size = [2 * self.rig.resolution[0], 2 * self.rig.resolution[1]];
        let Some(geom) = self.geometry.clone() else {
            if !level {
                for (i, c) in cams.iter_mut().enumerate() {
                    let cp = self.camera_pose(i, &now);
                    c.lens = cp.position.into();
                    c.orientation = Some(cp.rotation);
                }
            }
            let mut video = match self.floor_map.as_mut() {
                Some(map) => {
                    let mpt = map.metres_per_texel();
                    let lods = cams.iter().map(|c| floorview::view_lod(c, mpt));
                    prepare_floor_map(map, lods, self.renderer.background());
                    // Lens overlays are the raster's to draw: a view with one takes it, the
                    // others are drawn from the floor.
                    let plain: Vec<usize> =
                        (0..3).filter(|&i| cams[i].overlays.is_empty()).collect();
                    let mut out: [RgbaImage; 3] = if plain.len() < 3 {
                        self.renderer.render_pixy(&cams)?
                    } else {
                        Default::default()
                    };
                    let sub: Vec<PixyCamera> = plain.iter().map(|&i| cams[i].clone()).collect();
                    let mut imgs: Vec<RgbaImage> =
                        plain.iter().map(|&i| std::mem::take(&mut out[i])).collect();
                    floorview::draw_views(map, &sub, &mut imgs)?;
                    for (&i, img) in plain.iter().zip(imgs) {
                        out[i] = img;
                    }
                    out
                }
                None => self.renderer.render_pixy(&cams)?,
            };
            for (i, img) in video.iter_mut().enumerate() {
                let fx = self.faults.pixel_effects(i, t, frame);
                apply_pixel_effects(img, &fx);
            }
            return Ok(WorkingFrame {
                working: None,
                full: FullFrame::Ready(SensorFrame {
                    video,
                    raw: None,
                    raw_size,
                    exposure_ms: self.exposure_ms,
                    subexposures: [1; 3],
                }),
            });
        };
        let p = self.camera;
        let readout = p.rolling_shutter_ms / 1000.0;
        let rows = geom.size[1];
        let effects: [PixelEffects; 3] =
            std::array::from_fn(|i| self.faults.pixel_effects(i, t, frame));
        // A faulted gain or noise acts sample by sample (the working image's samples get
        // exactly their raw frame's values); a faulted blur needs the rows in between.
        let fast = working_only && !p.auto_exposure && effects.iter().all(|f| f.blur < 1.0);
        // No full frame will be asked for: the working images' rows alone get sub-exposure
        // poses (from the floor; a pass-1 view is sized from every row's poses).
        let lean = fast
            && !self.full_frames
            && self.floor_map.is_some()
            && sensor::working_supported(&geom);
        let mut plans = Vec::with_capacity(3);
        let now_rotation = camera_rotation(&now);
        // The chassis at the exposure's start and at each sub-exposure time, shared by the
        // cameras whose exposure (and sub-exposure count) is the one these were made for.
        let mut at_start: Option<(f64, ChassisAt)> = None;
        let mut shared: Option<(f64, usize, Vec<Option<ChassisAt>>)> = None;
        for (i, cam) in cams.iter_mut().enumerate() {
            let exposure = if p.motion_blur {
                self.exposure_ms[i] / 1000.0
            } else {
                0.0
            };
            let end = camera_pose_on(&self.rig, i, &now, &now_rotation);
            let n = if exposure > 0.0 {
                let (chassis, rotation) = match at_start {
                    Some((e, cr)) if e.to_bits() == exposure.to_bits() => cr,
                    _ => {
                        let c = chassis_at(t - exposure);
                        let cr = (c, camera_rotation(&c));
                        at_start = Some((exposure, cr));
                        cr
                    }
                };
                let start = camera_pose_on(&self.rig, i, &chassis, &rotation);
                sensor::subexposures_for(sensor::motion_px(&geom, &start, &end))
            } else {
                1
            };
            let (times, ranges) = if lean {
                sensor::schedule_rows(t, exposure, readout, rows, n, sensor::is_working_row)
            } else {
                sensor::schedule(t, exposure, readout, rows, n)
            };
            let mut cache = match shared.take() {
                Some((e, m, c)) if e.to_bits() == exposure.to_bits() && m == n => c,
                _ => Vec::new(),
            };
            let subs = subexposures(&self.rig, i, &times, t, end, chassis_at, &mut cache);
            shared = Some((exposure, n, cache));
            let (view, lod) = match &self.floor_map {
                Some(map) => (None, sensor::floor_lod(&geom, &end, map.metres_per_texel())),
                None => {
                    // The pinhole view must cover every pose: the first and last rows'
                    // windows and a few in between bound them.
                    let probes: Vec<CameraPose> = ranges
                        .iter()
                        .step_by((rows / 8).max(1))
                        .chain(ranges.last())
                        .flat_map(|r| [subs[r.start].pose, subs[r.end - 1].pose])
                        .collect();
                    let view = sensor::pinhole_for(&geom, &end, &probes, PASS1_MAX_SIDE);
                    (Some(view), 0.0)
                }
            };
            plans.push(ExposurePlan {
                view,
                lod,
                subs,
                ranges,
                end,
                n,
                overlays: std::mem::take(&mut cam.overlays),
                seed: sensor::noise_seed(self.seed, frame, i),
                exposure_ms: self.exposure_ms[i],
            });
        }
        let source = match self.floor_map.as_mut() {
            Some(map) => {
                prepare_floor_map(map, plans.iter().map(|p| p.lod), self.renderer.background());
                FrameSource::Floor(Arc::clone(map))
            }
            None => {
                let pass1: [PixyCamera; 3] = std::array::from_fn(|i| {
                    let ExposurePlan { view, end, .. } = &plans[i];
                    let view = view.as_ref().expect("a pass-1 plan has its view");
                    let th = view.tan_half();
                    PixyCamera {
                        lens: end.position.into(),
                        yaw: pose.theta,
                        fov_deg: [
                            2.0 * th[0].atan().to_degrees(),
                            2.0 * th[1].atan().to_degrees(),
                        ],
                        resolution: view.size,
                        overlays: Vec::new(),
                        orientation: Some(end.rotation),
                    }
                });
                let mut pictures = self.spare.take().unwrap_or_default();
                self.renderer.render_pixy_into(&pass1, &mut pictures)?;
                FrameSource::Pictures(pictures)
            }
        };
        let used = self.exposure_ms;
        let deferred = DeferredFrame {
            geom,
            params: p,
            source,
            plans,
            raw_size,
            exposure_ms: used,
            effects: effects.clone(),
        };
        let t0 = std::time::Instant::now();
        if fast {
            let mut working: Option<Vec<Vec<u8>>> =
                (0..3).map(|i| deferred.expose_working(i)).collect();
            if let Some(w) = working.as_mut() {
                // One noise stream per camera: the three in parallel.
                use rayon::prelude::*;
                w.par_iter_mut()
                    .zip(effects.par_iter())
                    .for_each(|(w, fx)| {
                        apply_pixel_effects_working(w, deferred.geom.size, fx);
                    });
            }
            self.sensor_s += t0.elapsed().as_secs_f64();
            let working = working.and_then(|w| <[Vec<u8>; 3]>::try_from(w).ok());
            if lean {
                // The stock sensor always has its working images.
                return Ok(WorkingFrame {
                    working,
                    full: FullFrame::Dropped,
                });
            }
            if let Some(w) = working {
                return Ok(WorkingFrame {
                    working: Some(w),
                    full: FullFrame::Deferred(Box::new(deferred)),
                });
            }
        }
        let mut raws: [Vec<u8>; 3] = Default::default();
        for (i, raw) in raws.iter_mut().enumerate() {
            *raw = deferred.expose(i);
            apply_pixel_effects_raw(raw, deferred.geom.size, &effects[i]);
            if p.auto_exposure {
                let mean = raw.iter().map(|&v| f64::from(v)).sum::<f64>() / raw.len() as f64;
                self.exposure_ms[i] = sensor::auto_exposure_step(self.exposure_ms[i], mean);
            }
        }
        let full = FullFrame::Ready(deferred.frame_of(raws));
        self.sensor_s += t0.elapsed().as_secs_f64();
        Ok(WorkingFrame {
            working: None,
            full,
        })
    }

    /// Renders the overview at a pose and time (floor faults included).
    pub fn render_overview(&mut self, pose: &Pose, t: f64) -> Result<RgbaImage, RenderError> {
        self.update_floor(t)?;
        let cams = self.cameras(pose, t);
        let robot = RobotDraw {
            pose: *pose,
            footprints: cams.iter().map(PixyCamera::footprint_corners).collect(),
            ..self.robot.clone()
        };
        self.renderer.render_overview(&self.overview, &robot)
    }
}

/// The pixel-effect faults on a raw Bayer frame of `size` sensor px, as
/// [`apply_pixel_effects`] does on a video view: motion blur along image y over `blur` video
/// rows (the same-colour samples of the rows above, two sensor rows apart), then gain, then
/// Gaussian noise per sample, clamped to 0..255.
pub fn apply_pixel_effects_raw(raw: &mut [u8], size: [usize; 2], fx: &PixelEffects) {
    if fx.is_identity() {
        return;
    }
    let [w, h] = size;
    if fx.blur >= 1.0 && h > 2 {
        let n = (fx.blur.round() as usize).clamp(1, h / 2);
        let src = raw.to_vec();
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0u32;
                for k in 0..n {
                    let mut yy = y as isize - 2 * k as isize;
                    if yy < 0 {
                        yy = (y % 2) as isize;
                    }
                    acc += u32::from(src[yy as usize * w + x]);
                }
                raw[y * w + x] = ((acc + n as u32 / 2) / n as u32) as u8;
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(fx.seed);
    let normal = Normal::new(0.0, fx.sigma.max(0.0)).ok();
    for v in raw.iter_mut() {
        let mut x = f64::from(*v) * fx.gain;
        if fx.sigma > 0.0 {
            if let Some(n) = &normal {
                x += n.sample(&mut rng);
            }
        }
        *v = x.round().clamp(0.0, 255.0) as u8;
    }
}

/// [`apply_pixel_effects_raw`] without its blur (`fx.blur < 1`), on the working image of a
/// stock 632 x 416 raw frame of `size` (see [`sensor::expose_working`]): every sample gets
/// the value it has in the raw frame after the effects. The noise is one seeded stream over
/// the raw frame in row order, so it is drawn for every raw sample and kept for the working
/// ones.
pub fn apply_pixel_effects_working(working: &mut [u8], size: [usize; 2], fx: &PixelEffects) {
    if fx.is_identity() {
        return;
    }
    let [w, h] = size;
    let ww = sensor::WORKING_WIDTH;
    let mut rng = ChaCha8Rng::seed_from_u64(fx.seed);
    let normal = Normal::new(0.0, fx.sigma.max(0.0)).ok();
    let noisy = normal.filter(|_| fx.sigma > 0.0);
    let apply = |v: &mut u8, n: f64| {
        *v = (f64::from(*v) * fx.gain + n).round().clamp(0.0, 255.0) as u8;
    };
    for y in 0..h {
        let line = &mut working[(y / 4) * ww..(y / 4) * ww + w];
        // Sensor row 4r holds the greens at odd columns, row 4r + 1 at even ones.
        let first = match y % 4 {
            0 => Some(1),
            1 => Some(0),
            _ => None,
        };
        match (&noisy, first) {
            (Some(n), Some(f)) => {
                for (x, v) in line.iter_mut().enumerate() {
                    let d = n.sample(&mut rng);
                    if x % 2 == f {
                        apply(v, d);
                    }
                }
            }
            (Some(n), None) => (0..w).for_each(|_| {
                n.sample(&mut rng);
            }),
            (None, Some(f)) => line
                .iter_mut()
                .skip(f)
                .step_by(2)
                .for_each(|v| apply(v, 0.0)),
            (None, None) => {}
        }
    }
    for line in working.chunks_exact_mut(ww) {
        let (even, odd) = (line[w - 2], line[w - 1]);
        for (c, o) in line.iter_mut().enumerate().skip(w) {
            *o = if c % 2 == 1 { odd } else { even };
        }
    }
}

/// Where a line fault is drawn: an arc of the circle centred at an angle (degrees), or
/// pieces of a path's route.
enum Stretch {
    Arc(f64),
    Pieces(Vec<crate::geometry::path::Piece>),
}

/// Paints the floor colour over the line (and its anti-aliased edge) along the arc of
/// `length` m centred at `at_deg`; returns the arc's (start, end) angles, rad, and the
/// texels painted.
fn erase_arc(
    img: &mut FloorImage,
    c: &Circle,
    at_deg: f64,
    length: f64,
    floor: [u8; 3],
) -> ((f64, f64), TexelRect) {
    let (a0, a1) = arc(at_deg, length, c.radius);
    let r = img.paint_ring_arc(
        c.center,
        c.radius,
        c.line_width + 2.0 * FLOOR_TEXEL_M,
        a0,
        a1,
        floor,
        1.0,
    );
    ((a0, a1), r)
}

/// Paints the floor colour over a path's line of width `line_width` m (and its anti-aliased
/// edge) along `pieces`; returns the texels painted.
fn erase_path(
    img: &mut FloorImage,
    pieces: &[crate::geometry::path::Piece],
    line_width: f64,
    floor: [u8; 3],
) -> TexelRect {
    img.paint_path(pieces, line_width + 2.0 * FLOOR_TEXEL_M, floor, 1.0)
}

/// The arc of `length` m centred at `at_deg` on a circle of radius `r`: (start, end), rad.
fn arc(at_deg: f64, length: f64, r: f64) -> (f64, f64) {
    let half = 0.5 * length / r;
    let a = at_deg.to_radians();
    (a - half, a + half)
}

/// The floor image of a scenario without faults: the user's PNG, or the track drawn at
/// 1 mm texels.
pub fn base_floor(sc: &Scenario) -> Result<FloorImage, RenderError> {
    let mut img = match (&sc.floor.image, sc.floor.scale) {
        (Some(path), Some(scale)) => FloorImage::from_png(path, scale),
        _ => match sc.track.shape() {
            None => FloorImage::from_circle(
                sc.floor.size,
                sc.track.center,
                sc.track.radius,
                sc.track.line_width,
                sc.floor.color,
                sc.floor.line_color,
                FLOOR_TEXEL_M,
            ),
            Some(shape) => {
                let shape =
                    shape.map_err(|e| RenderError::InvalidFloor(format!("track.path: {e}")))?;
                let mut img = FloorImage::filled(sc.floor.size, FLOOR_TEXEL_M, sc.floor.color)?;
                let pieces: Vec<_> = shape.pieces().copied().collect();
                img.paint_path(&pieces, sc.track.line_width, sc.floor.line_color, 1.0);
                Ok(img)
            }
        },
    }?;
    // A run asked to stop while the floor was painted ends here (the painting ended early).
    crate::stop::check()?;
    let f = &sc.floor;
    paint_floor_barcodes(&mut img, &f.barcodes, f.color, f.line_color);
    crate::stop::check()?;
    Ok(img)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// The pose of camera `i` as the per-camera path made it before the poses were shared:
    /// the chassis interpolated for this camera, its rotation made for this camera.
    fn own_pose(rig: &SensorRig, i: usize, chassis: &Isometry3<f64>) -> CameraPose {
        let l = rig.lens[i];
        let p = chassis * nalgebra::Point3::new(l[0], l[1], rig.height);
        CameraPose {
            position: p.coords,
            rotation: chassis.rotation.to_rotation_matrix() * camera_in_robot(),
        }
    }

    #[test]
    fn shared_subexposure_poses_are_each_cameras_own_bytes() {
        let rig = SensorRig {
            lens: [[0.25, 0.01], [0.0, -0.02], [-0.25, 0.03]],
            height: 0.45,
            fov_deg: [60.0, 40.0],
            resolution: [316, 208],
            footprint: [0.52, 0.33],
        };
        // A tilting, turning chassis, slerped between two poses like the plant's history.
        let a = Isometry3::from_parts(
            Translation3::new(1.8, 0.8, 0.01),
            UnitQuaternion::from_euler_angles(0.01, -0.02, 0.3),
        );
        let b = Isometry3::from_parts(
            Translation3::new(1.83, 0.84, 0.012),
            UnitQuaternion::from_euler_angles(-0.015, 0.01, 0.37),
        );
        let calls = Cell::new(0usize);
        let chassis_at = |tk: f64| {
            calls.set(calls.get() + 1);
            chassis_at_uncounted(&a, &b, tk)
        };
        let t = 1.0;
        for (exposure, readout, n) in [(0.010, 0.012, 8), (0.004, 0.0, 3), (0.0, 0.02, 1)] {
            let (times, _) = sensor::schedule(t, exposure, readout, 416, n);
            let now = chassis_at(t);
            let mut shared = Vec::new();
            calls.set(0);
            for i in 0..3 {
                let end = own_pose(&rig, i, &now);
                let subs = subexposures(&rig, i, &times, t, end, &chassis_at, &mut shared);
                assert_eq!(subs.len(), times.len());
                for (k, (sub, &tk)) in subs.iter().zip(&times).enumerate() {
                    let want = if k > 0 && times[k - 1] == tk {
                        subs[k - 1].pose
                    } else if tk == t {
                        end
                    } else {
                        own_pose(&rig, i, &chassis_at_uncounted(&a, &b, tk))
                    };
                    assert_eq!(sub.t.to_bits(), tk.to_bits());
                    assert_eq!(sub.pose, want, "camera {i}, sub-exposure {k} at {tk}");
                    let bits = |p: &CameraPose| {
                        let m = p.rotation.matrix();
                        (0..3)
                            .map(|c| p.position[c].to_bits())
                            .chain(m.iter().map(|v| v.to_bits()))
                            .collect::<Vec<u64>>()
                    };
                    assert_eq!(bits(&sub.pose), bits(&want));
                }
            }
            // One interpolation per distinct time for the three cameras together.
            let distinct = times
                .iter()
                .enumerate()
                .filter(|&(k, &tk)| tk != t && (k == 0 || times[k - 1] != tk))
                .count();
            assert_eq!(calls.get(), distinct, "exposure {exposure}, n {n}");
        }
    }

    fn chassis_at_uncounted(a: &Isometry3<f64>, b: &Isometry3<f64>, tk: f64) -> Isometry3<f64> {
        let s = ((tk - 0.95) / 0.05).clamp(0.0, 1.0);
        let q = a.rotation.try_slerp(&b.rotation, s, 1e-12).unwrap();
        let p = a.translation.vector.lerp(&b.translation.vector, s);
        Isometry3::from_parts(Translation3::from(p), q)
    }
}
