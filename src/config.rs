//! Scenario files: the public schema (TOML, serde, `deny_unknown_fields`).
//!
//! Defaults are Table I of the paper (b = 0.365 m, r = 0.047 m, R = 1 m, w_ref = 1 rad/s,
//! circle centre (2, 2) m) and the first simulation of Section IV (start (1.8, 0.8) m, 1 deg,
//! k = (0.01, 0.5, 1)). Every key can be overridden from the command line with
//! `--set key.path=value`, where `value` is a TOML value (`1.5`, `[0.05, 0.2, 1]`, `"sat"`);
//! a bare word that is not valid TOML is taken as a string (`--set sensors.model=truth`).
//!
//! A bad file is reported once, naming the file, the key and what is allowed; nothing here
//! panics on user input.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::vision::PixyParams;

/// The scenario files shipped in `assets/scenarios/`, embedded so that `pixytrack run` works
/// from any folder. `(name, TOML text)`.
pub const BUILTIN_SCENARIOS: &[(&str, &str)] = &[
    (
        "paper-fig5",
        include_str!("../assets/scenarios/paper-fig5.toml"),
    ),
    (
        "paper-fig9",
        include_str!("../assets/scenarios/paper-fig9.toml"),
    ),
    (
        "paper-fig10",
        include_str!("../assets/scenarios/paper-fig10.toml"),
    ),
    (
        "paper-fig11",
        include_str!("../assets/scenarios/paper-fig11.toml"),
    ),
    (
        "paper-inside",
        include_str!("../assets/scenarios/paper-inside.toml"),
    ),
    (
        "paper-far",
        include_str!("../assets/scenarios/paper-far.toml"),
    ),
    (
        "slip-patch",
        include_str!("../assets/scenarios/slip-patch.toml"),
    ),
    (
        "low-friction",
        include_str!("../assets/scenarios/low-friction.toml"),
    ),
];

/// Everything wrong with a scenario, reported to the user as one line.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read the scenario file: {source}")]
    Io {
        /// The file named by the user.
        file: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{file}: not a valid TOML file: {msg}")]
    Syntax {
        /// The file named by the user.
        file: String,
        /// The parser's message (with line and column).
        msg: String,
    },
    /// A key has a wrong type, an unknown name or a value out of range.
    #[error("{file}: key `{key}`: {msg}")]
    Invalid {
        /// The file named by the user.
        file: String,
        /// Dotted path of the key (`robot.start.x`).
        key: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A `--set` argument is malformed.
    #[error("--set {arg}: {msg}")]
    BadSet {
        /// The argument as typed.
        arg: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A built-in scenario name that does not exist.
    #[error("no built-in scenario named `{0}` (built-in: paper-fig5, paper-fig9, paper-fig10, paper-fig11, paper-inside, paper-far, slip-patch, low-friction)")]
    UnknownBuiltin(String),
}

/// A whole scenario: one run of the simulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name used in outputs; default: the file stem.
    pub name: Option<String>,
    /// Simulated duration, s.
    pub duration: f64,
    /// Seed of every random stream of the run (noise, faults); each source derives its own.
    pub seed: u64,
    /// The robot's geometry and start pose.
    pub robot: Robot,
    /// The line path.
    pub track: Track,
    /// The sliding-mode controller.
    pub controller: Controller,
    /// The three Pixy2 sensors.
    pub sensors: Sensors,
    /// The tracking-error estimator (eqs (2)-(9)).
    pub estimator: EstimatorConfig,
    /// The plant (robot dynamics) model and its time step.
    pub plant: PlantConfig,
    /// Wheel motors (used by the rapier plant; encoders by every plant).
    pub motors: Motors,
    /// Chassis body of the rapier plant.
    pub chassis: Chassis,
    /// The floor: size, friction, friction zones, texture.
    pub floor: Floor,
    /// Rendering and video options.
    pub render: RenderConfig,
    /// Faults injected during the run (`[[faults]]`), each in its own time window.
    pub faults: Vec<Fault>,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: None,
            duration: 20.0,
            seed: 0,
            robot: Robot::default(),
            track: Track::default(),
            controller: Controller::default(),
            sensors: Sensors::default(),
            estimator: EstimatorConfig::default(),
            plant: PlantConfig::default(),
            motors: Motors::default(),
            chassis: Chassis::default(),
            floor: Floor::default(),
            render: RenderConfig::default(),
            faults: Vec::new(),
        }
    }
}

/// `[robot]`: Table I geometry and the start pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Robot {
    /// r: driving wheel radius, m.
    pub wheel_radius: f64,
    /// b: distance from the robot centre to each driving wheel, m.
    pub half_track: f64,
    /// Start pose of the robot centre in {G}.
    pub start: Start,
    /// Wheel speed limit, rad/s; eq (11) commands beyond it are scaled down (both wheels by
    /// the same factor, so the commanded curvature v/w is kept) and the clamp is logged.
    pub max_wheel_speed: f64,
}

impl Default for Robot {
    fn default() -> Self {
        Self {
            wheel_radius: 0.047,
            half_track: 0.365,
            start: Start::default(),
            max_wheel_speed: 40.0,
        }
    }
}

/// Start pose: robot centre (x, y) in {G}, m, and heading in degrees (user-facing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Start {
    /// x of the robot centre in {G}, m.
    pub x: f64,
    /// y of the robot centre in {G}, m.
    pub y: f64,
    /// Heading in {G}, degrees (counter-clockwise from x).
    pub theta_deg: f64,
}

impl Default for Start {
    fn default() -> Self {
        Self {
            x: 1.8,
            y: 0.8,
            theta_deg: 1.0,
        }
    }
}

/// Shape of the line path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackShape {
    /// A circle of `radius` around `center`, travelled counter-clockwise.
    Circle,
}

/// `[track]`: the painted line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Track {
    /// Path shape.
    pub shape: TrackShape,
    /// Circle centre in {G}, m.
    pub center: [f64; 2],
    /// R: circle radius, m.
    pub radius: f64,
    /// Width of the painted band, m.
    pub line_width: f64,
}

impl Default for Track {
    fn default() -> Self {
        Self {
            shape: TrackShape::Circle,
            center: [2.0, 2.0],
            radius: 1.0,
            line_width: 0.02,
        }
    }
}

/// Switching function of the SMC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Switching {
    /// Eq (19): saturation with a unit boundary layer.
    Sat,
    /// Eq (18): the discontinuous sign function.
    Sign,
}

/// `[controller]`: the SMC of eqs (14)-(19).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    /// k1, k2, k3 of K = diag(k1, k2, k3).
    pub gains: [f64; 3],
    /// Reference angular velocity w_ref, rad/s (positive = counter-clockwise).
    pub w_ref: f64,
    /// `sat` (eq 19) or `sign` (eq 18).
    pub switching: Switching,
    /// Control update rate, Hz; commands are held (zero-order hold) between updates.
    pub rate: f64,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            gains: [0.01, 0.5, 1.0],
            w_ref: 1.0,
            switching: Switching::Sat,
            rate: 60.0,
        }
    }
}

/// How the tracking errors are sensed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorModel {
    /// Errors from the ground-truth pose (the paper's own simulation assumption).
    Truth,
    /// Three ideal Pixy2s: exact line segments in each footprint, then the paper's estimator.
    Geometric,
    /// Rendered camera frames, the Pixy2-like extractor, then the paper's estimator.
    Camera,
}

impl SensorModel {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Geometric => "geometric",
            Self::Camera => "camera",
        }
    }
}

/// `[sensors]`: the three Pixy2 cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    /// Sensing model.
    pub model: SensorModel,
    /// d: sensor 1 is this far ahead of sensor 2 (the robot centre), sensor 3 this far behind, m.
    pub spacing: f64,
    /// Lens height above the floor, m.
    pub height: f64,
    /// Field of view (image x, image y), degrees.
    pub fov_deg: [f64; 2],
    /// Rendered image size (width, height), pixels.
    pub resolution: [u32; 2],
    /// Frame rate, Hz.
    pub rate: f64,
    /// Frames between exposure and use; default 0 for `truth`/`geometric`, 1 for `camera`
    /// (the real camera's filtering delay).
    pub latency_frames: Option<u32>,
    /// Parameters of the Pixy2 line-tracking mode.
    pub pixy: PixyParams,
}

impl Default for Sensors {
    fn default() -> Self {
        Self {
            model: SensorModel::Truth,
            spacing: 0.25,
            height: 0.45,
            fov_deg: [60.0, 40.0],
            resolution: [316, 208],
            rate: 60.0,
            latency_frames: None,
            pixy: PixyParams::default(),
        }
    }
}

impl Sensors {
    /// Frames of latency in force for this model.
    pub fn latency(&self) -> u32 {
        self.latency_frames.unwrap_or(match self.model {
            SensorModel::Camera => 1,
            _ => 0,
        })
    }
}

/// `[estimator]`: options of the paper's estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Move each segment centre C out onto the arc before eq (5). The Pixy2 reports C as the
    /// midpoint of the chord A-B, which lies inside the arc by its sagitta
    /// R - sqrt(R^2 - (|AB|/2)^2); eq (5) assumes points on the circle. With the paper's
    /// geometry the uncorrected fit is biased by about 3 cm in e2 even on the circle.
    /// `false` gives the paper's estimator exactly as printed.
    pub chord_correction: bool,
    /// How the circle centre is found: `paper` = eq (5) through the three segment centres;
    /// `known_radius` = then refined by least squares over every segment end (A, B) of the
    /// sensors that see the line, with the radius fixed at R (Table I).
    pub fit: CircleFit,
    /// Where e3 comes from: `sensor2` = eq (9), the angle of sensor 2's segment (the paper);
    /// `circle` = the tangent of the estimated circle at the point nearest the robot centre
    /// (what `truth` reports; used anyway when sensor 2 sees nothing).
    pub heading: HeadingSource,
}

/// Source of the heading error e3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadingSource {
    /// Eq (9) from sensor 2's segment.
    Sensor2,
    /// The tangent of the estimated circle at the point nearest the robot centre.
    Circle,
}

/// Circle fit of the estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CircleFit {
    /// Eq (5): the circle through the three centres C1, C2, C3 (free radius).
    Paper,
    /// Eq (5), then least squares of |p - c| = R over the segment ends A_i, B_i.
    KnownRadius,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            chord_correction: true,
            fit: CircleFit::KnownRadius,
            heading: HeadingSource::Sensor2,
        }
    }
}

/// Which plant integrates the robot's motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantModel {
    /// Eq (10) integrated exactly (unicycle arc per step); wheels follow commands instantly.
    Kinematic,
    /// rapier3d rigid bodies: chassis, motorised wheels, casters, friction and slip.
    Rapier,
}

impl PlantModel {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Kinematic => "kinematic",
            Self::Rapier => "rapier",
        }
    }
}

/// `[plant]`: model and time step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Plant model.
    pub model: PlantModel,
    /// Physics time step, s.
    pub dt: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            model: PlantModel::Kinematic,
            dt: 0.001,
        }
    }
}

/// `[motors]`: velocity-controlled wheel motors and their encoders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Motors {
    /// Stall torque (torque limit) of each wheel motor, N m.
    pub stall_torque: f64,
    /// First-order lag of the speed target, s (0 = none).
    pub time_constant: f64,
    /// Velocity-loop gain of the motor (torque per rad/s of speed error), N m s/rad.
    pub gain: f64,
    /// Encoder counts per wheel revolution.
    pub encoder_cpr: u32,
    /// Start with the robot already rolling at the wheel speeds of the first command, as the
    /// kinematic plant does at t = 0, instead of from rest (rapier plant).
    pub start_rolling: bool,
}

impl Default for Motors {
    fn default() -> Self {
        Self {
            stall_torque: 10.0,
            time_constant: 0.0,
            gain: 50.0,
            encoder_cpr: 4096,
            start_rolling: false,
        }
    }
}

/// `[chassis]`: the rapier plant's body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Chassis {
    /// Chassis mass, kg.
    pub mass: f64,
    /// Chassis box size (length along x_R, width along y_R, height), m.
    pub size: [f64; 3],
    /// Height of the centre of mass above the floor, m.
    pub com_height: f64,
    /// Position of the centre of mass along x_R, m (0 = above the axle, negative = behind it,
    /// towards the rear caster). The chassis box is centred on the centre of mass.
    pub com_x: f64,
    /// Mass of each driving wheel, kg.
    pub wheel_mass: f64,
    /// Width of each driving wheel, m (the tyre's profile is a half circle of this diameter,
    /// so the wheel touches the floor in its mid-plane, at `robot.half_track`).
    pub wheel_width: f64,
    /// Radius of the passive ball casters, m.
    pub caster_radius: f64,
    /// Number of casters (1 = at the rear, 2 = front and rear), each
    /// `size[0] / 2 - caster_radius` from the axle.
    pub casters: u32,
    /// Spring preload of each caster's suspension at ride height, N: the load a caster
    /// carries when the robot stands level (with 2 casters and the centre of mass above the
    /// axle, the driving wheels carry the rest of the weight).
    pub caster_preload: f64,
    /// Stiffness of each caster's suspension spring, N/m.
    pub caster_stiffness: f64,
    /// Damping of each caster's suspension, N s/m.
    pub caster_damping: f64,
}

impl Default for Chassis {
    fn default() -> Self {
        Self {
            mass: 20.0,
            size: [0.6, 0.6, 0.15],
            com_height: 0.12,
            com_x: 0.0,
            wheel_mass: 0.5,
            wheel_width: 0.03,
            caster_radius: 0.02,
            casters: 2,
            caster_preload: 5.0,
            caster_stiffness: 2_000.0,
            caster_damping: 150.0,
        }
    }
}

/// Shape of a friction zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZoneShape {
    /// Axis-aligned rectangle of `size` (x, y) around `center`.
    Rect,
    /// Disc of diameter `size[0]` around `center`.
    Disc,
}

/// `[[floor.zones]]`: a patch of floor with its own friction coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    /// Patch shape.
    pub shape: ZoneShape,
    /// Centre in {G}, m.
    pub center: [f64; 2],
    /// Rect: (x, y) extent, m; disc: `[diameter]` or `[diameter, diameter]`, m.
    pub size: Vec<f64>,
    /// Friction coefficient inside the patch.
    pub mu: f64,
}

impl Zone {
    /// Whether a floor point (x, y) in {G} lies inside this zone.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let dx = p[0] - self.center[0];
        let dy = p[1] - self.center[1];
        match self.shape {
            ZoneShape::Rect => {
                let sx = self.size.first().copied().unwrap_or(0.0);
                let sy = self.size.get(1).copied().unwrap_or(sx);
                dx.abs() <= 0.5 * sx && dy.abs() <= 0.5 * sy
            }
            ZoneShape::Disc => {
                let r = 0.5 * self.size.first().copied().unwrap_or(0.0);
                dx * dx + dy * dy <= r * r
            }
        }
    }
}

/// `[floor]`: size, friction, texture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Floor {
    /// Floor extent from (0, 0) in {G}, m.
    pub size: [f64; 2],
    /// Friction coefficient of the floor outside any zone.
    pub mu: f64,
    /// Friction zones; a later zone wins where zones overlap.
    pub zones: Vec<Zone>,
    /// A user's PNG as the floor texture (path relative to the scenario file).
    pub image: Option<PathBuf>,
    /// Metres per pixel of `image`.
    pub scale: Option<f64>,
    /// Floor colour, 8-bit RGB.
    pub color: [u8; 3],
    /// Line colour, 8-bit RGB.
    pub line_color: [u8; 3],
}

impl Default for Floor {
    fn default() -> Self {
        Self {
            size: [4.0, 4.0],
            mu: 0.8,
            zones: Vec::new(),
            image: None,
            scale: None,
            color: [200, 200, 195],
            line_color: [30, 30, 30],
        }
    }
}

impl Floor {
    /// Friction coefficient at a floor point (x, y) in {G}: the last zone containing it, else
    /// the floor's own.
    pub fn mu_at(&self, p: [f64; 2]) -> f64 {
        self.zones
            .iter()
            .rev()
            .find(|z| z.contains(p))
            .map_or(self.mu, |z| z.mu)
    }
}

/// Overview camera placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverviewMode {
    /// Fixed above the floor centre, showing the whole floor.
    Fixed,
    /// Following the robot from above.
    Follow,
}

/// `[render]`: overview camera and video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Overview camera mode.
    pub overview: OverviewMode,
    /// Overview image size (width, height), pixels.
    pub overview_resolution: [u32; 2],
    /// Video frame rate in simulated time, Hz.
    pub video_fps: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            overview: OverviewMode::Fixed,
            overview_resolution: [640, 480],
            video_fps: 30.0,
        }
    }
}

/// Which sensors a fault affects: `1`, `2`, `3` or `"all"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorSel {
    /// One sensor, 1-based as in the paper.
    One(u8),
    /// All three.
    All,
}

impl SensorSel {
    /// Whether the 0-based sensor index `i` is selected.
    pub fn includes(self, i: usize) -> bool {
        match self {
            Self::All => true,
            Self::One(n) => usize::from(n) == i + 1,
        }
    }
}

impl Serialize for SensorSel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::One(n) => s.serialize_u8(*n),
            Self::All => s.serialize_str("all"),
        }
    }
}

impl<'de> Deserialize<'de> for SensorSel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = SensorSel;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a sensor number 1, 2 or 3, or \"all\"")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<SensorSel, E> {
                if (1..=3).contains(&v) {
                    Ok(SensorSel::One(v as u8))
                } else {
                    Err(E::custom(format!(
                        "sensor {v} does not exist: use 1 (front), 2 (centre), 3 (rear) or \"all\""
                    )))
                }
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<SensorSel, E> {
                self.visit_i64(v.min(i64::MAX as u64) as i64)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SensorSel, E> {
                match v {
                    "all" => Ok(SensorSel::All),
                    "1" | "2" | "3" => self.visit_i64(v.parse().unwrap_or(0)),
                    _ => Err(E::custom(format!(
                        "`{v}`: use 1 (front), 2 (centre), 3 (rear) or \"all\""
                    ))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

fn all_sensors() -> SensorSel {
    SensorSel::All
}

fn one() -> f64 {
    1.0
}

/// What a fault does. Faults that change what a camera sees are rendered (floor texture
/// edits, overlays in the GPU pass, or pixel noise on the read-back image), so the
/// extractor meets them as it would on a real floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultKind {
    /// The sensor reports nothing (power loss, cable).
    CameraDead {
        /// Affected sensor(s).
        sensor: SensorSel,
    },
    /// Dirt or tape on the lens: an opaque blob (or a band across the image) covering
    /// `coverage` of the image area.
    LensOcclusion {
        /// Affected sensor(s).
        sensor: SensorSel,
        /// Fraction of the image covered, 0..1.
        coverage: f64,
        /// `blob` (a disc) or `band` (a horizontal stripe).
        #[serde(default)]
        shape: OcclusionShape,
        /// Centre of the blob/band as a fraction of the image (x right, y down).
        #[serde(default = "image_centre")]
        position: [f64; 2],
    },
    /// Paint missing over an arc of the circle.
    LineGap {
        /// Arc centre, degrees counter-clockwise from +x around the circle centre.
        at_deg: f64,
        /// Arc length, m.
        length: f64,
    },
    /// Worn paint: the line's contrast drops to `contrast` over an arc.
    LineFade {
        /// Arc centre, degrees counter-clockwise from +x around the circle centre.
        at_deg: f64,
        /// Arc length, m.
        length: f64,
        /// Remaining contrast, 0 (gone) .. 1 (intact).
        contrast: f64,
    },
    /// Something lying on the floor (drawn into the floor texture).
    FloorObject {
        /// Centre in {G}, m.
        center: [f64; 2],
        /// Extent (x, y), m.
        size: [f64; 2],
        /// Colour, 8-bit RGB.
        #[serde(default = "object_color")]
        color: [u8; 3],
    },
    /// Gaussian pixel noise, a gain (exposure) change and motion blur on the images.
    CameraNoise {
        /// Affected sensor(s).
        #[serde(default = "all_sensors")]
        sensor: SensorSel,
        /// Standard deviation of the pixel noise, 8-bit units.
        #[serde(default)]
        sigma: f64,
        /// Gain applied to the pixel values (1 = unchanged).
        #[serde(default = "one")]
        gain: f64,
        /// Motion blur length along the image y axis, pixels (0 = none).
        #[serde(default)]
        blur: f64,
    },
    /// A bright spot (reflection of a lamp) on the image.
    Glare {
        /// Affected sensor(s).
        #[serde(default = "all_sensors")]
        sensor: SensorSel,
        /// Centre as a fraction of the image (x right, y down).
        #[serde(default = "image_centre")]
        position: [f64; 2],
        /// Radius as a fraction of the image width.
        radius: f64,
        /// Peak brightness added, 0..1 of full scale.
        #[serde(default = "one")]
        strength: f64,
    },
    /// The room light changes: every camera's image is scaled by `level`.
    LightLevel {
        /// Brightness factor (1 = nominal, 0.3 = dim, 1.5 = bright).
        level: f64,
    },
}

fn image_centre() -> [f64; 2] {
    [0.5, 0.5]
}

fn object_color() -> [u8; 3] {
    [60, 40, 30]
}

/// Shape of a lens occlusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OcclusionShape {
    /// A disc.
    #[default]
    Blob,
    /// A horizontal band across the whole image width.
    Band,
}

/// `[[faults]]`: a fault and its time window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// What it does.
    #[serde(flatten)]
    pub kind: FaultKind,
    /// Start of the window, s (default: the start of the run).
    #[serde(default)]
    pub from: f64,
    /// End of the window, s (default: the end of the run).
    #[serde(default)]
    pub to: Option<f64>,
}

impl Fault {
    /// Whether the fault is active at time `t` (s): from <= t < to.
    pub fn active(&self, t: f64) -> bool {
        t >= self.from && self.to.is_none_or(|to| t < to)
    }

    /// The `kind` name as written in scenario files.
    pub fn name(&self) -> &'static str {
        match self.kind {
            FaultKind::CameraDead { .. } => "camera_dead",
            FaultKind::LensOcclusion { .. } => "lens_occlusion",
            FaultKind::LineGap { .. } => "line_gap",
            FaultKind::LineFade { .. } => "line_fade",
            FaultKind::FloorObject { .. } => "floor_object",
            FaultKind::CameraNoise { .. } => "camera_noise",
            FaultKind::Glare { .. } => "glare",
            FaultKind::LightLevel { .. } => "light_level",
        }
    }
}

impl Scenario {
    /// Loads a scenario file and applies `--set` overrides.
    pub fn load(path: &Path, sets: &[String]) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: file.clone(),
            source,
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into());
        let mut sc = Self::parse(&text, &file, sets)?;
        if sc.name.is_none() {
            sc.name = Some(stem);
        }
        if let Some(img) = &sc.floor.image {
            if img.is_relative() {
                if let Some(dir) = path.parent() {
                    sc.floor.image = Some(dir.join(img));
                }
            }
        }
        Ok(sc)
    }

    /// A built-in scenario by name (`paper-fig5`, ...), with `--set` overrides.
    pub fn builtin(name: &str, sets: &[String]) -> Result<Self, ConfigError> {
        let (n, text) = BUILTIN_SCENARIOS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| ConfigError::UnknownBuiltin(name.to_string()))?;
        let mut sc = Self::parse(text, &format!("built-in {n}"), sets)?;
        if sc.name.is_none() {
            sc.name = Some((*n).to_string());
        }
        Ok(sc)
    }

    /// Loads `arg` as a file if it exists, else as a built-in scenario name.
    pub fn load_or_builtin(arg: &str, sets: &[String]) -> Result<Self, ConfigError> {
        let p = Path::new(arg);
        if p.exists() || arg.ends_with(".toml") || BUILTIN_SCENARIOS.iter().all(|(n, _)| *n != arg)
        {
            Self::load(p, sets)
        } else {
            Self::builtin(arg, sets)
        }
    }

    /// Parses scenario text; `file` names it in messages.
    pub fn parse(text: &str, file: &str, sets: &[String]) -> Result<Self, ConfigError> {
        let mut table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    file: file.to_string(),
                    msg: e.to_string().trim().replace('\n', " "),
                })?;
        if !sets.is_empty() {
            // Lay the file over the defaults so that `--set` can index arrays the file does
            // not list (`controller.gains[0]=0.05` on an empty file).
            let mut full = match toml::Value::try_from(Scenario::default()) {
                Ok(toml::Value::Table(t)) => t,
                _ => toml::Table::new(),
            };
            merge_tables(&mut full, table);
            table = full;
            for s in sets {
                apply_set(&mut table, s)?;
            }
        }
        let sc: Scenario =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                let key = if key == "." || key.is_empty() {
                    "(top level)".to_string()
                } else {
                    key
                };
                ConfigError::Invalid {
                    file: file.to_string(),
                    key,
                    msg: one_line(&e.into_inner().to_string()),
                }
            })?;
        sc.validate().map_err(|(key, msg)| ConfigError::Invalid {
            file: file.to_string(),
            key,
            msg,
        })?;
        Ok(sc)
    }

    /// The scenario's name (never empty).
    pub fn display_name(&self) -> &str {
        self.name.as_deref().unwrap_or("scenario")
    }

    /// Start heading, rad.
    pub fn start_theta(&self) -> f64 {
        self.robot.start.theta_deg.to_radians()
    }

    /// Range checks that serde cannot express. Returns `(key, message)` of the first failure.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        v.positive("duration", self.duration);
        v.max("duration", self.duration, 1.0e6);
        let r = &self.robot;
        v.positive("robot.wheel_radius", r.wheel_radius);
        v.positive("robot.half_track", r.half_track);
        v.finite("robot.start.x", r.start.x);
        v.finite("robot.start.y", r.start.y);
        v.finite("robot.start.theta_deg", r.start.theta_deg);
        v.positive("robot.max_wheel_speed", r.max_wheel_speed);
        let t = &self.track;
        v.finite("track.center", t.center[0]);
        v.finite("track.center", t.center[1]);
        v.positive("track.radius", t.radius);
        v.positive("track.line_width", t.line_width);
        if t.line_width.is_finite() && t.radius.is_finite() && t.line_width >= t.radius {
            v.fail("track.line_width", "must be smaller than track.radius");
        }
        let c = &self.controller;
        for k in c.gains {
            v.non_negative("controller.gains", k);
        }
        v.finite("controller.w_ref", c.w_ref);
        v.positive("controller.rate", c.rate);
        let s = &self.sensors;
        v.positive("sensors.spacing", s.spacing);
        if s.spacing.is_finite() && t.radius.is_finite() && s.spacing >= t.radius {
            v.fail(
                "sensors.spacing",
                "must be smaller than track.radius (Assumption 3 puts the lenses on an arc of radius R)",
            );
        }
        v.positive("sensors.height", s.height);
        for f in s.fov_deg {
            v.positive("sensors.fov_deg", f);
            if f.is_finite() && f >= 170.0 {
                v.fail("sensors.fov_deg", "each angle must be below 170 degrees");
            }
        }
        for n in s.resolution {
            if n == 0 || n > 8192 {
                v.fail("sensors.resolution", "each size must be 1..8192 pixels");
            }
        }
        v.positive("sensors.rate", s.rate);
        if let Some(l) = s.latency_frames {
            if l > 60 {
                v.fail("sensors.latency_frames", "must be 0..60 frames");
            }
        }
        let p = &self.plant;
        v.positive("plant.dt", p.dt);
        if p.dt.is_finite() && p.dt > 0.0 {
            if c.rate.is_finite() && p.dt > 1.0 / c.rate + 1e-12 {
                v.fail(
                    "plant.dt",
                    "must not exceed the control period 1/controller.rate",
                );
            }
            if s.rate.is_finite() && p.dt > 1.0 / s.rate + 1e-12 {
                v.fail(
                    "plant.dt",
                    "must not exceed the frame period 1/sensors.rate",
                );
            }
            if self.duration.is_finite() && self.duration / p.dt > 1.0e9 {
                v.fail("plant.dt", "too small for this duration (over 1e9 steps)");
            }
        }
        let m = &self.motors;
        v.positive("motors.stall_torque", m.stall_torque);
        v.non_negative("motors.time_constant", m.time_constant);
        v.positive("motors.gain", m.gain);
        if m.encoder_cpr == 0 {
            v.fail(
                "motors.encoder_cpr",
                "must be at least 1 count per revolution",
            );
        }
        let ch = &self.chassis;
        v.positive("chassis.mass", ch.mass);
        for x in ch.size {
            v.positive("chassis.size", x);
        }
        v.positive("chassis.com_height", ch.com_height);
        v.positive("chassis.wheel_mass", ch.wheel_mass);
        v.positive("chassis.wheel_width", ch.wheel_width);
        v.positive("chassis.caster_radius", ch.caster_radius);
        if !(1..=2).contains(&ch.casters) {
            v.fail("chassis.casters", "must be 1 or 2");
        }
        v.finite("chassis.com_x", ch.com_x);
        v.non_negative("chassis.caster_preload", ch.caster_preload);
        v.positive("chassis.caster_stiffness", ch.caster_stiffness);
        v.non_negative("chassis.caster_damping", ch.caster_damping);
        let travel = crate::plant::rapier::CASTER_TRAVEL;
        if ch.caster_preload.is_finite()
            && ch.caster_stiffness.is_finite()
            && ch.caster_stiffness > 0.0
            && ch.caster_preload / ch.caster_stiffness >= 0.5 * travel
        {
            v.fail(
                "chassis.caster_preload",
                &format!(
                    "the preload compresses the caster spring by caster_preload / \
                     caster_stiffness, which must stay below {} m (half the caster's travel)",
                    0.5 * travel
                ),
            );
        }
        if ch.wheel_width.is_finite()
            && r.wheel_radius.is_finite()
            && ch.wheel_width >= 2.0 * r.wheel_radius
        {
            v.fail(
                "chassis.wheel_width",
                "must be smaller than 2 * robot.wheel_radius (the tyre profile is a half circle \
                 as wide as the wheel)",
            );
        }
        if ch.caster_radius.is_finite()
            && ch.size[0].is_finite()
            && ch.caster_radius >= 0.5 * ch.size[0]
        {
            v.fail(
                "chassis.caster_radius",
                "must be smaller than half the chassis length chassis.size[0] (casters sit \
                 under the chassis ends)",
            );
        }
        if ch.com_x.is_finite() && ch.size[0].is_finite() && ch.com_x.abs() >= 0.5 * ch.size[0] {
            v.fail(
                "chassis.com_x",
                "must lie within the chassis: |com_x| < chassis.size[0] / 2",
            );
        }
        if ch.casters == 1 && ch.com_x.is_finite() && ch.com_x >= 0.0 {
            v.fail(
                "chassis.com_x",
                "with a single (rear) caster the centre of mass must be behind the axle \
                 (com_x < 0), or the robot tips forward",
            );
        }
        let f = &self.floor;
        for x in f.size {
            v.positive("floor.size", x);
        }
        v.non_negative("floor.mu", f.mu);
        for (i, z) in self.floor.zones.iter().enumerate() {
            let k = format!("floor.zones[{i}]");
            v.finite(&format!("{k}.center"), z.center[0]);
            v.finite(&format!("{k}.center"), z.center[1]);
            let want = match z.shape {
                ZoneShape::Rect => 2..=2,
                ZoneShape::Disc => 1..=2,
            };
            if !want.contains(&z.size.len()) {
                v.fail(
                    &format!("{k}.size"),
                    match z.shape {
                        ZoneShape::Rect => "a rect needs [x, y] extents in metres",
                        ZoneShape::Disc => "a disc needs [diameter] in metres",
                    },
                );
            }
            for s in &z.size {
                v.positive(&format!("{k}.size"), *s);
            }
            v.non_negative(&format!("{k}.mu"), z.mu);
        }
        if let Some(sc) = f.scale {
            v.positive("floor.scale", sc);
        }
        if f.image.is_some() && f.scale.is_none() {
            v.fail(
                "floor.scale",
                "required with floor.image: metres per pixel of the image",
            );
        }
        let rc = &self.render;
        for n in rc.overview_resolution {
            if !(16..=8192).contains(&n) {
                v.fail(
                    "render.overview_resolution",
                    "each size must be 16..8192 pixels",
                );
            }
        }
        if !(rc.video_fps.is_finite()
            && rc.video_fps.fract() == 0.0
            && (1.0..=100.0).contains(&rc.video_fps))
        {
            v.fail(
                "render.video_fps",
                &format!(
                    "must be a whole number of frames per second, 1..100 (got {})",
                    rc.video_fps
                ),
            );
        }
        for (i, f) in self.faults.iter().enumerate() {
            let k = format!("faults[{i}]");
            v.non_negative(&format!("{k}.from"), f.from);
            if let Some(to) = f.to {
                v.finite(&format!("{k}.to"), to);
                if to.is_finite() && to <= f.from {
                    v.fail(&format!("{k}.to"), "must be later than `from`");
                }
            }
            let frac = |v: &mut Validator, key: &str, x: f64| {
                if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
                    v.fail(
                        &format!("{k}.{key}"),
                        &format!("must be within 0..1 (got {x})"),
                    );
                }
            };
            match &f.kind {
                FaultKind::CameraDead { .. } => {}
                FaultKind::LensOcclusion {
                    coverage, position, ..
                } => {
                    frac(&mut v, "coverage", *coverage);
                    frac(&mut v, "position", position[0]);
                    frac(&mut v, "position", position[1]);
                }
                FaultKind::LineGap { at_deg, length } => {
                    v.finite(&format!("{k}.at_deg"), *at_deg);
                    v.positive(&format!("{k}.length"), *length);
                }
                FaultKind::LineFade {
                    at_deg,
                    length,
                    contrast,
                } => {
                    v.finite(&format!("{k}.at_deg"), *at_deg);
                    v.positive(&format!("{k}.length"), *length);
                    frac(&mut v, "contrast", *contrast);
                }
                FaultKind::FloorObject { center, size, .. } => {
                    v.finite(&format!("{k}.center"), center[0]);
                    v.finite(&format!("{k}.center"), center[1]);
                    v.positive(&format!("{k}.size"), size[0]);
                    v.positive(&format!("{k}.size"), size[1]);
                }
                FaultKind::CameraNoise {
                    sigma, gain, blur, ..
                } => {
                    v.non_negative(&format!("{k}.sigma"), *sigma);
                    v.non_negative(&format!("{k}.gain"), *gain);
                    v.non_negative(&format!("{k}.blur"), *blur);
                    v.max(&format!("{k}.blur"), *blur, 100.0);
                }
                FaultKind::Glare {
                    position,
                    radius,
                    strength,
                    ..
                } => {
                    frac(&mut v, "position", position[0]);
                    frac(&mut v, "position", position[1]);
                    v.positive(&format!("{k}.radius"), *radius);
                    frac(&mut v, "strength", *strength);
                }
                FaultKind::LightLevel { level } => {
                    v.non_negative(&format!("{k}.level"), *level);
                    v.max(&format!("{k}.level"), *level, 10.0);
                }
            }
        }
        v.result()
    }
}

/// A parser message on one line, without the trailing "in `key`" that repeats the key.
fn one_line(msg: &str) -> String {
    msg.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("in `"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Collects the first range failure.
#[derive(Default)]
struct Validator {
    first: Option<(String, String)>,
}

impl Validator {
    fn fail(&mut self, key: &str, msg: &str) {
        if self.first.is_none() {
            self.first = Some((key.to_string(), msg.to_string()));
        }
    }
    fn finite(&mut self, key: &str, x: f64) {
        if !x.is_finite() {
            self.fail(key, &format!("must be a finite number (got {x})"));
        }
    }
    fn positive(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.fail(key, &format!("must be a finite number > 0 (got {x})"));
        }
    }
    fn non_negative(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x >= 0.0) {
            self.fail(key, &format!("must be a finite number >= 0 (got {x})"));
        }
    }
    fn max(&mut self, key: &str, x: f64, m: f64) {
        if x.is_finite() && x > m {
            self.fail(key, &format!("must be at most {m} (got {x})"));
        }
    }
    fn result(self) -> Result<(), (String, String)> {
        match self.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// Lays `over` onto `base`: tables merge key by key, anything else replaces.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Applies one `key.path=value` override to a TOML table, creating tables on the way.
/// A path part may index an existing array: `controller.gains[0]=0.05`,
/// `floor.zones[1].mu=0.2`.
pub fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let bad = |msg: &str| ConfigError::BadSet {
        arg: arg.to_string(),
        msg: msg.to_string(),
    };
    let (path, raw) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected key.path=value, e.g. robot.start.x=1.9"))?;
    let path = path.trim();
    if path.is_empty() || path.split('.').any(|p| p.trim().is_empty()) {
        return Err(bad("the key path is empty or has an empty part"));
    }
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    // Split into steps: a key, then any number of [index].
    enum Step<'a> {
        Key(&'a str),
        Index(usize),
    }
    let mut steps = Vec::new();
    for part in path.split('.').map(str::trim) {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() {
            return Err(bad(&format!("`{part}`: an index must follow a key name")));
        }
        steps.push(Step::Key(key));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .ok_or_else(|| bad(&format!("`{part}`: missing `]`")))?;
            let idx: usize = rest[1..close].trim().parse().map_err(|_| {
                bad(&format!(
                    "`{part}`: an index must be a non-negative integer"
                ))
            })?;
            steps.push(Step::Index(idx));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(bad(&format!("`{part}`: unexpected text after `]`")));
            }
        }
    }
    // Work on a copy so that a failed override leaves `table` as it was.
    let mut root = toml::Value::Table(table.clone());
    let mut cur = &mut root;
    let n = steps.len();
    let mut shown = String::new();
    for (k, step) in steps.iter().enumerate() {
        let last = k + 1 == n;
        match step {
            Step::Key(key) => {
                let toml::Value::Table(t) = cur else {
                    return Err(bad(&format!(
                        "`{shown}` is not a table, so it has no key `{key}`"
                    )));
                };
                if last {
                    t.insert((*key).to_string(), value);
                    break;
                }
                cur = t
                    .entry((*key).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if !shown.is_empty() {
                    shown.push('.');
                }
                shown.push_str(key);
            }
            Step::Index(i) => {
                let toml::Value::Array(a) = cur else {
                    return Err(bad(&format!(
                        "`{shown}` is not an array, so it has no [{i}]"
                    )));
                };
                let len = a.len();
                let Some(slot) = a.get_mut(*i) else {
                    return Err(bad(&format!(
                        "`{shown}` has {len} element(s), so [{i}] does not exist"
                    )));
                };
                if last {
                    *slot = value;
                    break;
                }
                cur = slot;
                shown.push_str(&format!("[{i}]"));
            }
        }
    }
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_one() {
        let s = Scenario::default();
        assert_eq!(s.robot.half_track, 0.365);
        assert_eq!(s.robot.wheel_radius, 0.047);
        assert_eq!(s.track.radius, 1.0);
        assert_eq!(s.controller.w_ref, 1.0);
        assert_eq!(s.track.center, [2.0, 2.0]);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn set_overrides_nested_and_arrays() {
        let sets = vec![
            "controller.gains=[0.05,0.2,1]".to_string(),
            "robot.start.x=1.9".to_string(),
            "controller.rate=1000".to_string(),
            "sensors.model=geometric".to_string(),
        ];
        let s = Scenario::parse("", "t.toml", &sets).unwrap();
        assert_eq!(s.controller.gains, [0.05, 0.2, 1.0]);
        assert_eq!(s.robot.start.x, 1.9);
        assert_eq!(s.controller.rate, 1000.0);
        assert_eq!(s.sensors.model, SensorModel::Geometric);
    }

    #[test]
    fn set_indexes_arrays() {
        let text = "[controller]\ngains = [0.01, 0.5, 1.0]\n[[floor.zones]]\nshape = \"disc\"\ncenter = [1.0, 1.0]\nsize = [0.2]\nmu = 0.1\n";
        let s = Scenario::parse(
            text,
            "t.toml",
            &[
                "controller.gains[1]=0.2".into(),
                "floor.zones[0].mu=0.3".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.controller.gains, [0.01, 0.2, 1.0]);
        assert_eq!(s.floor.zones[0].mu, 0.3);
        let e = Scenario::parse(text, "t.toml", &["controller.gains[3]=1".into()]).unwrap_err();
        assert!(
            e.to_string()
                .contains("has 3 element(s), so [3] does not exist"),
            "{e}"
        );
        let e = Scenario::parse(text, "t.toml", &["robot[0]=1".into()]).unwrap_err();
        assert!(e.to_string().contains("`robot` is not an array"), "{e}");
        // An array the file does not list is indexed in its default value.
        let s = Scenario::parse("", "t.toml", &["controller.gains[0]=0.05".into()]).unwrap();
        assert_eq!(s.controller.gains, [0.05, 0.5, 1.0]);
    }

    #[test]
    fn set_without_equals_is_an_error() {
        let e = Scenario::parse("", "t.toml", &["robot.start.x".into()]).unwrap_err();
        assert!(e.to_string().contains("expected key.path=value"), "{e}");
    }

    #[test]
    fn rapier_chassis_keys_are_validated() {
        let bad = |sets: &[&str], key: &str| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            let e = Scenario::parse("", "t.toml", &sets)
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("key `{key}`")), "{sets:?}: {e}");
        };
        bad(&["chassis.casters=1"], "chassis.com_x");
        bad(&["chassis.com_x=0.4"], "chassis.com_x");
        bad(&["chassis.wheel_width=0.1"], "chassis.wheel_width");
        bad(&["chassis.caster_radius=0.3"], "chassis.caster_radius");
        bad(&["chassis.caster_preload=50"], "chassis.caster_preload");
        bad(&["chassis.caster_stiffness=0"], "chassis.caster_stiffness");
        bad(&["chassis.caster_damping=-1"], "chassis.caster_damping");
        let ok = Scenario::parse(
            "",
            "t.toml",
            &["chassis.casters=1".into(), "chassis.com_x=-0.05".into()],
        );
        assert!(ok.is_ok(), "{ok:?}");
    }

    #[test]
    fn zone_membership_and_mu() {
        let mut f = Floor::default();
        f.zones.push(Zone {
            shape: ZoneShape::Rect,
            center: [3.0, 2.0],
            size: vec![0.4, 0.6],
            mu: 0.1,
        });
        f.zones.push(Zone {
            shape: ZoneShape::Disc,
            center: [1.0, 1.0],
            size: vec![0.2],
            mu: 0.3,
        });
        assert_eq!(f.mu_at([3.1, 2.25]), 0.1);
        assert_eq!(f.mu_at([3.3, 2.0]), 0.8);
        assert_eq!(f.mu_at([1.05, 1.05]), 0.3);
        assert_eq!(f.mu_at([1.1, 1.1]), 0.8);
    }
}
