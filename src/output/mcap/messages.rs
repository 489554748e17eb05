//! What each channel of `run.mcap` carries: the run's data as Foxglove's well-known messages
//! (protobuf) and as plain JSON objects. Pure functions of the data, so every message is
//! determined by the run (no wall clock, no map iteration order).
//!
//! Frames (Foxglove's transform tree, `/tf`):
//! - `world` is {G} (x east, y north, z up, the floor at z = 0);
//! - `robot` is {R} (origin at the robot centre on the floor, x forward, y left, z up), the
//!   chassis pose from [`chassis_pose`];
//! - `pixy1`..`pixy3` are the cameras' optical frames as Foxglove and ROS define them
//!   (x right in the image, y down the image, z along the optical axis): the lens centre at
//!   `sensors.height`, looking straight down, so x = -y_R and y = -x_R, as the sensor frames
//!   {Ci} of the paper.

use std::f64::consts::FRAC_1_SQRT_2;

use foxglove::messages::{
    line_primitive, log, points_annotation, CameraCalibration, CircleAnnotation, Color,
    CompressedImage, CubePrimitive, FrameTransform, FrameTransforms, ImageAnnotations,
    LinePrimitive, Log, Point2, Point3, PointsAnnotation, Pose as FxPose, Quaternion, RawImage,
    SceneEntity, SceneUpdate, TextAnnotation, Timestamp, Vector3,
};
use nalgebra::{Isometry3, UnitQuaternion};
use serde::Serialize;

use crate::config::{Scenario, TrackShape};
use crate::geometry::SensorRig;
use crate::output::log::LogRow;
use crate::vision::{calib, Features, Vector};

/// Frame id of {G}.
pub const WORLD_FRAME: &str = "world";
/// Frame id of {R}.
pub const ROBOT_FRAME: &str = "robot";

/// Frame id (and topic prefix) of camera `i` (0-based): `pixy1`..`pixy3`.
pub fn camera_frame_id(i: usize) -> String {
    format!("pixy{}", i + 1)
}

/// Simulated time `t` (s) as MCAP log time, ns (negative and NaN times as 0).
pub fn nanos(t: f64) -> u64 {
    if t.is_nan() || t <= 0.0 {
        0
    } else {
        (t * 1e9).round() as u64
    }
}

/// Simulated time `t` (s) as a protobuf timestamp (seconds since the start of the run).
pub fn stamp(t: f64) -> Timestamp {
    let ns = nanos(t);
    Timestamp::new(
        (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32,
        (ns % 1_000_000_000) as u32,
    )
}

/// The pose of the chassis, {R} in {G}, at a log row: the robot centre (x, y), its height
/// change z and the attitude (roll, pitch, heading) the plant logs. This is the one place
/// where `/tf` gets the chassis pose.
pub fn chassis_pose(row: &LogRow) -> Isometry3<f64> {
    // The plant's attitude convention (`PlantState::attitude`): Rz(theta) Ry(pitch) Rx(roll).
    // The frame turns about the axle in the plant; the log has no axle height, so the
    // translation here is the logged (x, y, z), which differs from `PlantState::chassis` by
    // axle_height * sin(pitch or roll), under a millimetre at the pitches a run reaches.
    Isometry3::from_parts(
        nalgebra::Translation3::new(row.x, row.y, row.z),
        nalgebra::UnitQuaternion::from_euler_angles(row.roll, row.pitch, row.theta),
    )
}

/// The rotation from camera `i`'s optical frame to {R}: a half turn about (1, -1, 0) / sqrt 2,
/// taking the optical x (image right) to -y_R, y (image down) to -x_R and z (the optical
/// axis) to -z_R (straight down).
pub fn camera_rotation() -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
        0.0,
        FRAC_1_SQRT_2,
        -FRAC_1_SQRT_2,
        0.0,
    ))
}

/// The mount of camera `i` (0-based) on the robot: its optical frame in {R} (lens centre at
/// `rig.height` above the floor).
pub fn camera_mount(rig: &SensorRig, i: usize) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::new(rig.lens[i][0], rig.lens[i][1], rig.height),
        camera_rotation(),
    )
}

fn transform(t: f64, parent: &str, child: &str, iso: &Isometry3<f64>) -> FrameTransform {
    let p = iso.translation.vector;
    let q = iso.rotation.quaternion();
    FrameTransform {
        timestamp: Some(stamp(t)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        rotation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

/// `/tf` at a control tick: world -> robot (the chassis pose) and robot -> pixy1..3.
pub fn transforms(row: &LogRow, rig: &SensorRig) -> FrameTransforms {
    let mut transforms = vec![transform(
        row.t,
        WORLD_FRAME,
        ROBOT_FRAME,
        &chassis_pose(row),
    )];
    for i in 0..3 {
        transforms.push(transform(
            row.t,
            ROBOT_FRAME,
            &camera_frame_id(i),
            &camera_mount(rig, i),
        ));
    }
    FrameTransforms { transforms }
}

/// Focal lengths (f_x, f_y) of camera images of `resolution` px over the pinhole field of
/// view `fov_deg` (degrees): f = (W / 2) / tan(fov / 2), px.
pub fn focal_lengths(resolution: [u32; 2], fov_deg: [f64; 2]) -> [f64; 2] {
    std::array::from_fn(|k| 0.5 * f64::from(resolution[k]) / (0.5 * fov_deg[k].to_radians()).tan())
}

/// `/pixyN/calibration`: the pinhole model of an undistorted view of `width` x `height` px,
/// so Foxglove can project the image and its annotations into the 3D scene.
pub fn calibration(
    t: f64,
    i: usize,
    width: u32,
    height: u32,
    fov_deg: [f64; 2],
) -> CameraCalibration {
    let [fx, fy] = focal_lengths([width, height], fov_deg);
    let (cx, cy) = (0.5 * f64::from(width), 0.5 * f64::from(height));
    CameraCalibration {
        timestamp: Some(stamp(t)),
        frame_id: camera_frame_id(i),
        width,
        height,
        distortion_model: "plumb_bob".to_string(),
        d: vec![0.0; 5],
        k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

/// `/pixyN/image`: a view as `rgb8`, row-major, the top row first (alpha dropped).
pub fn raw_image(t: f64, i: usize, img: &image::RgbaImage) -> RawImage {
    let mut data = Vec::with_capacity(img.as_raw().len() / 4 * 3);
    for px in img.as_raw().chunks_exact(4) {
        data.extend_from_slice(&px[..3]);
    }
    RawImage {
        timestamp: Some(stamp(t)),
        frame_id: camera_frame_id(i),
        width: img.width(),
        height: img.height(),
        encoding: "rgb8".to_string(),
        step: 3 * img.width(),
        data: data.into(),
    }
}

/// `/pixyN/image` with `[output] images = "jpeg"` or `"png"`: a view compressed (alpha
/// dropped); JPEG at [`crate::config::JPEG_QUALITY`].
pub fn compressed_image(
    t: f64,
    i: usize,
    img: &image::RgbaImage,
    format: crate::config::ImageFormat,
) -> Result<CompressedImage, image::ImageError> {
    use crate::config::ImageFormat;
    use image::ImageEncoder as _;
    let mut rgb = Vec::with_capacity(img.as_raw().len() / 4 * 3);
    for px in img.as_raw().chunks_exact(4) {
        rgb.extend_from_slice(&px[..3]);
    }
    let (w, h) = img.dimensions();
    let mut data = Vec::new();
    let name = match format {
        ImageFormat::Png => {
            image::codecs::png::PngEncoder::new(&mut data).write_image(
                &rgb,
                w,
                h,
                image::ExtendedColorType::Rgb8,
            )?;
            "png"
        }
        _ => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(
                &mut data,
                crate::config::JPEG_QUALITY,
            )
            .write_image(&rgb, w, h, image::ExtendedColorType::Rgb8)?;
            "jpeg"
        }
    };
    Ok(CompressedImage {
        timestamp: Some(stamp(t)),
        frame_id: camera_frame_id(i),
        data: data.into(),
        format: name.to_string(),
    })
}

/// A grid point (cells) in image pixels of an image of `size` (px), Foxglove's convention
/// (origin at the top-left corner of the top-left pixel): the cell's centre, with the grid
/// spread over the image as the calibration spreads it over the footprint
/// ([`calib::grid_to_sensor`]).
pub fn grid_to_image(gx: f64, gy: f64, size: [u32; 2]) -> Point2 {
    Point2 {
        x: (gx + 0.5) * f64::from(size[0]) / calib::CELLS_ACROSS,
        y: (gy + 0.5) * f64::from(size[1]) / calib::CELLS_ALONG,
    }
}

/// Colour of the main vector (red, as PixyMon and the video draw it).
pub const MAIN_COLOR: [f64; 4] = [1.0, 40.0 / 255.0, 40.0 / 255.0, 1.0];
/// Colour of the other vectors (green).
pub const VECTOR_COLOR: [f64; 4] = [40.0 / 255.0, 220.0 / 255.0, 40.0 / 255.0, 1.0];
/// Colour of intersections (yellow).
pub const INTERSECTION_COLOR: [f64; 4] = [1.0, 220.0 / 255.0, 0.0, 1.0];
/// Colour of barcodes and of the "no line" label (orange).
pub const LABEL_COLOR: [f64; 4] = [1.0, 160.0 / 255.0, 0.0, 1.0];

fn color(c: [f64; 4]) -> Color {
    Color {
        r: c[0],
        g: c[1],
        b: c[2],
        a: c[3],
    }
}

fn polyline(t: f64, points: Vec<Point2>, c: [f64; 4], thickness: f64) -> PointsAnnotation {
    PointsAnnotation {
        timestamp: Some(stamp(t)),
        r#type: points_annotation::Type::LineStrip as i32,
        points,
        outline_color: Some(color(c)),
        thickness,
        ..Default::default()
    }
}

/// A barcode as the annotations draw it: position in grid cells and its code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BarcodeMark {
    /// x, cells.
    pub x: u8,
    /// y, cells.
    pub y: u8,
    /// The decoded code (0..15).
    pub code: u8,
}

/// The barcodes in a frame's features (every tracked code, as getAllFeatures reports them).
pub fn barcodes(f: &Features) -> Vec<BarcodeMark> {
    f.barcodes
        .iter()
        .map(|b| BarcodeMark {
            x: b.x,
            y: b.y,
            code: b.code,
        })
        .collect()
}

/// `/pixyN/annotations`: a frame's features drawn over its image as PixyMon draws them: the
/// main vector first (a red line from tail to head, then its arrow head as a second line
/// strip: wing, head, wing), then every other vector (green lines), intersections (yellow
/// rings), barcodes (their code as text) and "no line" when there is no main vector.
/// `size` is the image size, px.
pub fn annotations(t: f64, f: &Features, size: [u32; 2]) -> ImageAnnotations {
    let g = |x: u8, y: u8| grid_to_image(f64::from(x), f64::from(y), size);
    let cell = f64::from(size[0]) / calib::CELLS_ACROSS;
    let mut points = Vec::new();
    let mut circles = Vec::new();
    let mut texts = Vec::new();
    if let Some(m) = &f.main {
        let (a, b) = (g(m.x0, m.y0), g(m.x1, m.y1));
        points.push(polyline(t, vec![a, b], MAIN_COLOR, 2.0));
        points.push(polyline(t, arrow_head(a, b, 2.5 * cell), MAIN_COLOR, 2.0));
    } else {
        texts.push(TextAnnotation {
            timestamp: Some(stamp(t)),
            position: Some(Point2 {
                x: 0.4 * f64::from(size[0]),
                y: 0.5 * f64::from(size[1]),
            }),
            text: "no line".to_string(),
            font_size: 14.0,
            text_color: Some(color(LABEL_COLOR)),
            background_color: Some(color([0.0, 0.0, 0.0, 0.66])),
            ..Default::default()
        });
    }
    let is_main = |v: &Vector| f.main.as_ref().is_some_and(|m| m.index == v.index);
    for v in f.vectors.iter().filter(|v| !is_main(v)) {
        points.push(polyline(
            t,
            vec![g(v.x0, v.y0), g(v.x1, v.y1)],
            VECTOR_COLOR,
            1.5,
        ));
    }
    for x in &f.intersections {
        circles.push(CircleAnnotation {
            timestamp: Some(stamp(t)),
            position: Some(g(x.x, x.y)),
            diameter: 3.0 * cell,
            thickness: 1.5,
            fill_color: Some(color([0.0; 4])),
            outline_color: Some(color(INTERSECTION_COLOR)),
            ..Default::default()
        });
    }
    for b in barcodes(f) {
        texts.push(TextAnnotation {
            timestamp: Some(stamp(t)),
            position: Some(g(b.x, b.y)),
            text: format!("code {}", b.code),
            font_size: 12.0,
            text_color: Some(color(LABEL_COLOR)),
            background_color: Some(color([0.0, 0.0, 0.0, 0.66])),
            ..Default::default()
        });
    }
    ImageAnnotations {
        circles,
        points,
        texts,
        ..Default::default()
    }
}

/// The two wings of an arrow head at `b` for a shaft from `a`: `len` px long, 30 degrees off
/// the shaft, as a line strip wing -> head -> wing.
fn arrow_head(a: Point2, b: Point2, len: f64) -> Vec<Point2> {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let n = dx.hypot(dy);
    if n == 0.0 {
        return vec![b, b, b];
    }
    let (ux, uy) = (dx / n, dy / n);
    let (s, c) = (30f64.to_radians()).sin_cos();
    let wing = |sgn: f64| Point2 {
        x: b.x - len * (c * ux - sgn * s * uy),
        y: b.y - len * (sgn * s * ux + c * uy),
    };
    vec![wing(1.0), b, wing(-1.0)]
}

fn pose_at(x: f64, y: f64, z: f64) -> FxPose {
    FxPose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

/// Points of the circular line path, closed (the last point is the first), in {G}.
fn circle_points(center: [f64; 2], radius: f64, z: f64) -> Vec<Point3> {
    const N: usize = 256;
    (0..=N)
        .map(|k| {
            let a = std::f64::consts::TAU * (k % N) as f64 / N as f64;
            let (s, c) = a.sin_cos();
            Point3 {
                x: center[0] + radius * c,
                y: center[1] + radius * s,
                z,
            }
        })
        .collect()
}

/// Spacing of the points drawn along a path route, m.
const ROUTE_STEP: f64 = 0.01;

/// Points of the line the robot follows, in {G}: the circle as today for `shape = "circle"`;
/// for `shape = "path"` the route sampled every [`ROUTE_STEP`] m along it (closed routes end on
/// their first point). A route that does not parse (checked at load) draws nothing.
fn track_points(sc: &Scenario, z: f64) -> Vec<Point3> {
    if sc.track.shape == TrackShape::Circle {
        return circle_points(sc.track.center, sc.track.radius, z);
    }
    let Ok(route) = sc.track.route() else {
        return Vec::new();
    };
    let len = route.length();
    let n = ((len / ROUTE_STEP).ceil() as usize).max(1);
    (0..=n)
        .map(|k| {
            let s = if route.closed() && k == n {
                0.0
            } else {
                len * k as f64 / n as f64
            };
            let ([x, y], _, _) = route.at(s);
            Point3 { x, y, z }
        })
        .collect()
}

/// `/scene`: the floor (a thin slab, top at z = 0) and the line path in `world`; the robot
/// body and the three camera footprints in `robot`, locked to it so they ride along with
/// `/tf`. Written once at the start: nothing in it changes.
pub fn scene(sc: &Scenario, rig: &SensorRig) -> SceneUpdate {
    let [fx, fy] = sc.floor.size;
    let c = sc.floor.color.map(|v| f64::from(v) / 255.0);
    let lc = sc.floor.line_color.map(|v| f64::from(v) / 255.0);
    let floor = SceneEntity {
        timestamp: Some(stamp(0.0)),
        frame_id: WORLD_FRAME.to_string(),
        id: "floor".to_string(),
        cubes: vec![CubePrimitive {
            pose: Some(pose_at(0.5 * fx, 0.5 * fy, -0.005)),
            size: Some(Vector3 {
                x: fx,
                y: fy,
                z: 0.01,
            }),
            color: Some(color([c[0], c[1], c[2], 1.0])),
        }],
        ..Default::default()
    };
    let line = SceneEntity {
        timestamp: Some(stamp(0.0)),
        frame_id: WORLD_FRAME.to_string(),
        id: "line".to_string(),
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(pose_at(0.0, 0.0, 0.0)),
            thickness: sc.track.line_width,
            scale_invariant: false,
            points: track_points(sc, 0.001),
            color: Some(color([lc[0], lc[1], lc[2], 1.0])),
            ..Default::default()
        }],
        ..Default::default()
    };
    let [len, wid, hgt] = sc.chassis.size;
    let body = SceneEntity {
        timestamp: Some(stamp(0.0)),
        frame_id: ROBOT_FRAME.to_string(),
        id: "robot".to_string(),
        frame_locked: true,
        cubes: vec![CubePrimitive {
            pose: Some(pose_at(sc.chassis.com_x, 0.0, 0.5 * hgt + 0.02)),
            size: Some(Vector3 {
                x: len,
                y: wid,
                z: hgt,
            }),
            color: Some(color([0.25, 0.35, 0.6, 0.45])),
        }],
        ..Default::default()
    };
    let footprints = SceneEntity {
        timestamp: Some(stamp(0.0)),
        frame_id: ROBOT_FRAME.to_string(),
        id: "footprints".to_string(),
        frame_locked: true,
        lines: (0..3)
            .map(|i| {
                let [w, l] = rig.footprint;
                let corners = [[0.0, 0.0], [w, 0.0], [w, l], [0.0, l], [0.0, 0.0]];
                LinePrimitive {
                    r#type: line_primitive::Type::LineStrip as i32,
                    pose: Some(pose_at(0.0, 0.0, 0.0)),
                    thickness: 0.005,
                    scale_invariant: false,
                    points: corners
                        .iter()
                        .map(|p| {
                            let r = rig.robot_from_sensor(i, *p);
                            Point3 {
                                x: r[0],
                                y: r[1],
                                z: 0.002,
                            }
                        })
                        .collect(),
                    color: Some(color(MAIN_COLOR)),
                    ..Default::default()
                }
            })
            .collect(),
        ..Default::default()
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![floor, line, body, footprints],
    }
}

/// Severity of a `/log` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Mode changes, sensors losing or finding the line, start and end of the run.
    Info,
    /// Warnings of the run and faults starting or ending.
    Warning,
}

/// `/log`: one message at simulated time `t`.
pub fn log_message(t: f64, level: Level, message: &str) -> Log {
    Log {
        timestamp: Some(stamp(t)),
        level: match level {
            Level::Info => log::Level::Info,
            Level::Warning => log::Level::Warning,
        } as i32,
        message: message.to_string(),
        name: "pixytrack".to_string(),
        file: String::new(),
        line: 0,
    }
}

/// `/errors`: the tracking errors the controller used and their true values, the sliding
/// variables and the SMC output (names as the `log.csv` columns).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorsMsg {
    /// Simulated time, s.
    pub t: f64,
    /// e1 (estimated), m.
    pub e1: f64,
    /// e2 (estimated), m.
    pub e2: f64,
    /// e3 (estimated), rad.
    pub e3: f64,
    /// e1 from the ground-truth pose, m.
    pub e1_true: f64,
    /// e2 from the ground-truth pose, m.
    pub e2_true: f64,
    /// e3 from the ground-truth pose, rad.
    pub e3_true: f64,
    /// Sliding variable s1 (eq (14)).
    pub s1: f64,
    /// Sliding variable s2.
    pub s2: f64,
    /// Sliding variable s3.
    pub s3: f64,
    /// SMC linear velocity, m/s.
    pub v: f64,
    /// SMC angular velocity, rad/s.
    pub w: f64,
    /// Estimator case: truth, three, two, one, hold.
    pub estimate_mode: &'static str,
    /// Bit i set when sensor i + 1 saw the line.
    pub sensors_valid: u8,
}

impl ErrorsMsg {
    /// The `/errors` message of a row.
    pub fn of(r: &LogRow) -> Self {
        Self {
            t: r.t,
            e1: r.e[0],
            e2: r.e[1],
            e3: r.e[2],
            e1_true: r.e_true[0],
            e2_true: r.e_true[1],
            e3_true: r.e_true[2],
            s1: r.s[0],
            s2: r.s[1],
            s3: r.s[2],
            v: r.v,
            w: r.w,
            estimate_mode: r.estimate_mode,
            sensors_valid: r.sensors_valid,
        }
    }
}

/// `/wheels`: commanded and measured wheel speeds, slip, friction and encoder counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WheelsMsg {
    /// Simulated time, s.
    pub t: f64,
    /// Commanded right wheel speed after the limit, rad/s.
    pub w_right: f64,
    /// Commanded left wheel speed after the limit, rad/s.
    pub w_left: f64,
    /// Whether the command was clamped to the wheel-speed limit.
    pub clamped: bool,
    /// Measured right wheel speed, rad/s.
    pub w_right_meas: f64,
    /// Measured left wheel speed, rad/s.
    pub w_left_meas: f64,
    /// Longitudinal slip ratio, right.
    pub slip_right: f64,
    /// Longitudinal slip ratio, left.
    pub slip_left: f64,
    /// Lateral slip speed, right, m/s.
    pub lat_slip_right: f64,
    /// Lateral slip speed, left, m/s.
    pub lat_slip_left: f64,
    /// Friction coefficient under the right wheel.
    pub mu_right: f64,
    /// Friction coefficient under the left wheel.
    pub mu_left: f64,
    /// Encoder counts, right.
    pub enc_right: i64,
    /// Encoder counts, left.
    pub enc_left: i64,
}

impl WheelsMsg {
    /// The `/wheels` message of a row.
    pub fn of(r: &LogRow) -> Self {
        Self {
            t: r.t,
            w_right: r.w_cmd[0],
            w_left: r.w_cmd[1],
            clamped: r.clamped,
            w_right_meas: r.w_meas[0],
            w_left_meas: r.w_meas[1],
            slip_right: r.slip[0],
            slip_left: r.slip[1],
            lat_slip_right: r.lat_slip[0],
            lat_slip_left: r.lat_slip[1],
            mu_right: r.mu[0],
            mu_left: r.mu[1],
            enc_right: r.encoder[0],
            enc_left: r.encoder[1],
        }
    }
}

/// `/odometry`: the ground-truth pose and speeds beside the dead-reckoned pose, and the
/// estimated circle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OdometryMsg {
    /// Simulated time, s.
    pub t: f64,
    /// Ground-truth robot centre x in {G}, m.
    pub x: f64,
    /// Ground-truth robot centre y in {G}, m.
    pub y: f64,
    /// Ground-truth heading, rad.
    pub theta: f64,
    /// Dead-reckoned x, m.
    pub x_odo: f64,
    /// Dead-reckoned y, m.
    pub y_odo: f64,
    /// Dead-reckoned heading, rad.
    pub theta_odo: f64,
    /// Ground-truth forward speed, m/s.
    pub v_true: f64,
    /// Ground-truth yaw rate, rad/s.
    pub w_true: f64,
    /// Estimated circle centre x in {R}, m.
    pub x_line: f64,
    /// Estimated circle centre y in {R}, m.
    pub y_line: f64,
    /// Radius of the three-point fit, m (`null` when no fit was made).
    pub radius_fit: Option<f64>,
}

impl OdometryMsg {
    /// The `/odometry` message of a row.
    pub fn of(r: &LogRow) -> Self {
        Self {
            t: r.t,
            x: r.x,
            y: r.y,
            theta: r.theta,
            x_odo: r.odo[0],
            y_odo: r.odo[1],
            theta_odo: r.odo[2],
            v_true: r.v_true,
            w_true: r.w_true,
            x_line: r.center_r[0],
            y_line: r.center_r[1],
            radius_fit: r.radius_fit,
        }
    }
}

/// A JSON Schema (draft 2020-12) of an object whose properties are all numbers, except those
/// named in `others` (with their JSON type); `title` names it.
pub fn json_schema(title: &str, numbers: &[&str], others: &[(&str, &str)]) -> Vec<u8> {
    let mut props = serde_json::Map::new();
    for n in numbers {
        props.insert(n.to_string(), serde_json::json!({ "type": "number" }));
    }
    for (n, ty) in others {
        props.insert(n.to_string(), serde_json::json!({ "type": ty }));
    }
    let s = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
    });
    serde_json::to_vec(&s).unwrap_or_default()
}

/// The JSON Schema of `/pixyN/features` (the extractor's `Features`, as `extract --json`).
pub fn features_schema() -> Vec<u8> {
    let vector = serde_json::json!({
        "type": "object",
        "properties": {
            "x0": {"type": "integer"}, "y0": {"type": "integer"},
            "x1": {"type": "integer"}, "y1": {"type": "integer"},
            "index": {"type": "integer"}, "flags": {"type": "integer"}
        }
    });
    let intersection = serde_json::json!({
        "type": "object",
        "properties": {
            "x": {"type": "integer"}, "y": {"type": "integer"}, "n": {"type": "integer"},
            "branches": {"type": "array", "items": {
                "type": "object",
                "properties": {"index": {"type": "integer"}, "angle": {"type": "integer"}}
            }}
        }
    });
    let s = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "pixytrack.Features",
        "type": "object",
        "properties": {
            "timestamp_ms": {"type": "integer"},
            "main": {"anyOf": [vector.clone(), {"type": "null"}]},
            "vectors": {"type": "array", "items": vector},
            "intersections": {"type": "array", "items": intersection.clone()},
            "main_intersection": {"anyOf": [intersection, {"type": "null"}]}
        }
    });
    serde_json::to_vec(&s).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::log::test_row;

    fn rig() -> SensorRig {
        SensorRig::of(&Scenario::default())
    }

    #[test]
    fn camera_axes_look_down_with_image_axes_as_the_sensor_frames() {
        let q = camera_rotation();
        let x = q * nalgebra::Vector3::x();
        let y = q * nalgebra::Vector3::y();
        let z = q * nalgebra::Vector3::z();
        // Image right is -y_R, image down is -x_R, the optical axis points at the floor.
        for (a, b) in [
            (x, [0.0, -1.0, 0.0]),
            (y, [-1.0, 0.0, 0.0]),
            (z, [0.0, 0.0, -1.0]),
        ] {
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-15, "{a:?} vs {b:?}");
            }
        }
        assert!((q.quaternion().norm() - 1.0).abs() < 1e-15);
    }

    /// The transform tree and the calibration together put each footprint corner of {Ci}
    /// where the image puts it: the origin of {Ci} at pixel (0, 0), the far corner at (W, H).
    #[test]
    fn tf_and_calibration_project_the_footprint_onto_the_image_corners() {
        let sc = Scenario::default();
        let rig = rig();
        let [w, h] = sc.sensors.resolution;
        let mut row = test_row(1.0);
        (row.x, row.y, row.theta) = (1.3, 0.7, 0.4);
        let world_from_robot = chassis_pose(&row);
        for i in 0..3 {
            let cal = calibration(0.0, i, w, h, sc.sensors.fov_deg);
            let cam = world_from_robot * camera_mount(&rig, i);
            for (c, px) in [
                ([0.0, 0.0], [0.0, 0.0]),
                (rig.footprint, [f64::from(w), f64::from(h)]),
            ] {
                let r = rig.robot_from_sensor(i, c);
                let g = world_from_robot * nalgebra::Point3::new(r[0], r[1], 0.0);
                let p = cam.inverse() * g;
                let u = cal.k[0] * p.x / p.z + cal.k[2];
                let v = cal.k[4] * p.y / p.z + cal.k[5];
                assert!(
                    (u - px[0]).abs() < 1e-9 && (v - px[1]).abs() < 1e-9,
                    "{u} {v}"
                );
            }
        }
    }

    #[test]
    fn a_path_scenario_draws_its_route_and_a_circle_its_circle() {
        // The oval: two 2 m straights and two half circles of 0.8 m radius.
        let mut sc = Scenario::default();
        sc.track.shape = TrackShape::Path;
        sc.track.path =
            "M 1.5 1.2 L 3.5 1.2 A 0.8 0.8 0 0 1 3.5 2.8 L 1.5 2.8 A 0.8 0.8 0 0 1 1.5 1.2 Z"
                .to_string();
        sc.track.closed = true;
        let line_of = |sc: &Scenario| {
            let s = scene(sc, &rig());
            let e = s.entities.iter().find(|e| e.id == "line").unwrap();
            e.lines[0].points.clone()
        };
        let pts = line_of(&sc);
        let route = sc.track.route().unwrap();
        let len = 4.0 + 2.0 * std::f64::consts::PI * 0.8;
        assert!((route.length() - len).abs() < 1e-6, "{}", route.length());
        assert!(pts.len() > 900, "{} points", pts.len());
        // Every point lies on the oval, starts at its start and closes the loop.
        for p in &pts {
            let n = route.nearest([p.x, p.y]);
            assert!(
                n.cross_track.abs() < 1e-9,
                "{p:?} off the route by {}",
                n.cross_track
            );
            assert_eq!(p.z, 0.001);
        }
        let (a, b) = (&pts[0], pts.last().unwrap());
        assert_eq!((a.x, a.y), (1.5, 1.2));
        assert_eq!((b.x, b.y), (a.x, a.y));
        // The drawing spans the oval, not the default circle.
        let xmax = pts.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        let ymax = pts.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!(
            (xmax - 4.3).abs() < 1e-3 && (ymax - 2.8).abs() < 1e-9,
            "{xmax} {ymax}"
        );
        // Consecutive points are at most a step apart along the line.
        for w in pts.windows(2) {
            let d = (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
            assert!(d <= ROUTE_STEP + 1e-9, "{d}");
        }
        // A circle track keeps its 257-point circle.
        let circle = line_of(&Scenario::default());
        let d = Scenario::default();
        assert_eq!(circle.len(), 257);
        for p in &circle {
            let r = (p.x - d.track.center[0]).hypot(p.y - d.track.center[1]);
            assert!((r - d.track.radius).abs() < 1e-9);
        }
    }

    #[test]
    fn times_are_nanoseconds() {
        assert_eq!(nanos(0.0), 0);
        assert_eq!(nanos(1.0 / 60.0), 16_666_667);
        assert_eq!(nanos(-1.0), 0);
        assert_eq!(nanos(f64::NAN), 0);
        let s = stamp(2.5);
        assert_eq!((s.sec(), s.nsec()), (2, 500_000_000));
    }

    #[test]
    fn the_main_vector_is_an_arrow_from_tail_to_head() {
        let main = Vector {
            x0: 40,
            y0: 50,
            x1: 40,
            y1: 10,
            index: 3,
            flags: 0,
        };
        let other = Vector {
            x0: 5,
            y0: 5,
            x1: 20,
            y1: 5,
            index: 4,
            flags: 0,
        };
        let f = Features {
            timestamp_ms: 0,
            main: Some(main),
            vectors: vec![main, other],
            intersections: vec![],
            main_intersection: None,
            barcodes: vec![],
        };
        let a = annotations(0.5, &f, [316, 208]);
        assert_eq!(a.points.len(), 3, "main, its head, the other vector");
        let shaft = &a.points[0].points;
        assert_eq!(shaft[0], grid_to_image(40.0, 50.0, [316, 208]));
        assert_eq!(shaft[1], grid_to_image(40.0, 10.0, [316, 208]));
        // The head's wings are behind the head (larger y for an upward vector), on both sides.
        let head = &a.points[1].points;
        assert_eq!(head[1], shaft[1]);
        assert!(head[0].y > shaft[1].y && head[2].y > shaft[1].y);
        assert!((head[0].x - shaft[1].x) * (head[2].x - shaft[1].x) < 0.0);
        assert!(a.texts.is_empty());
        let none = Features { main: None, ..f };
        assert_eq!(annotations(0.5, &none, [316, 208]).texts[0].text, "no line");
    }

    #[test]
    fn images_are_rgb8_rows() {
        let mut img = image::RgbaImage::new(3, 2);
        img.put_pixel(2, 1, image::Rgba([10, 20, 30, 255]));
        let m = raw_image(0.0, 1, &img);
        assert_eq!(
            (m.width, m.height, m.step, m.encoding.as_str()),
            (3, 2, 9, "rgb8")
        );
        assert_eq!(&m.data[15..18], &[10, 20, 30]);
        assert_eq!(m.frame_id, "pixy2");
    }
}
