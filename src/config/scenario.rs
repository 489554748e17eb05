//! The whole scenario: its sections, and loading it from a file, a built-in name or text.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::{clip, one_line, syntax_message, tame, ConfigError, InvalidKey, MAX_ECHO_CHARS};
use super::overrides::{apply_set, merge_tables};
use super::{builtin, validate};
use super::{
    Chassis, Controller, EstimatorConfig, Fault, Floor, Imu, Motors, OutputConfig, PlantConfig,
    RenderConfig, Robot, Sensors, Track,
};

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
    /// The chassis' yaw-rate gyro.
    pub imu: Imu,
    /// Optional outputs (`[output]`).
    pub output: OutputConfig,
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
            imu: Imu::default(),
            output: OutputConfig::default(),
        }
    }
}

/// Where a scenario named on the command line comes from.
enum Source<'a> {
    /// A file.
    File(&'a Path),
    /// A built-in scenario, by name.
    Builtin(&'static str),
}

impl<'a> Source<'a> {
    /// `arg` as a file if it exists (or ends in `.toml`, or is no built-in name), else as a
    /// built-in scenario.
    fn of(arg: &'a str) -> Self {
        let p = Path::new(arg);
        if p.exists() || arg.ends_with(".toml") {
            return Self::File(p);
        }
        match builtin::BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == arg) {
            Some((n, _)) => Self::Builtin(n),
            None => Self::File(p),
        }
    }
}

/// How messages name the scenario that `arg` (a file or a built-in name, as given to
/// [`Scenario::load_or_builtin`]) loads: the file as given, or `built-in NAME`.
pub fn source_label(arg: &str) -> String {
    match Source::of(arg) {
        Source::File(p) => p.display().to_string(),
        Source::Builtin(n) => builtin_label(n),
    }
}

/// How messages name a built-in scenario.
fn builtin_label(name: &str) -> String {
    format!("built-in {name}")
}

impl Scenario {
    /// Loads a scenario file and applies `--set` overrides. A relative `floor.image` is taken
    /// relative to the file's folder, and must be a readable image.
    pub fn load(path: &Path, sets: &[String]) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        // Capped: a device (`/dev/zero`) or a huge file is refused, never read to the end.
        let text = crate::input::read_to_string_capped(
            path,
            crate::input::MAX_SCENARIO_BYTES,
            "a scenario file",
        )
        .map_err(|e| match e {
            crate::input::InputError::Io { source, .. } => ConfigError::Io {
                file: file.clone(),
                source,
            },
            other => ConfigError::Input(other),
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into());
        let mut sc = Self::parse(&text, &file, sets)?;
        if sc.name.is_none() {
            validate::name(&stem).map_err(|e| {
                InvalidKey::new(
                    "name",
                    format!("{} (it defaults to the file name; set `name`)", e.msg),
                )
                .in_file(&file)
            })?;
            sc.name = Some(stem);
        }
        if let Some(img) = &sc.floor.image {
            if img.is_relative() {
                if let Some(dir) = path.parent() {
                    sc.floor.image = Some(dir.join(img));
                }
            }
        }
        validate::floor_image(&sc.floor).map_err(|e| e.in_file(&file))?;
        sc.controller.workdir = super::controller::WorkDir(
            path.parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map(Path::to_path_buf),
        );
        Ok(sc)
    }

    /// A built-in scenario by name (`paper-fig5`, ...), with `--set` overrides.
    pub fn builtin(name: &str, sets: &[String]) -> Result<Self, ConfigError> {
        let text =
            builtin::text(name).ok_or_else(|| ConfigError::UnknownBuiltin(clip(name, 100)))?;
        let file = builtin_label(name);
        let mut sc = Self::parse(text, &file, sets)?;
        if sc.name.is_none() {
            sc.name = Some(name.to_string());
        }
        validate::floor_image(&sc.floor).map_err(|e| e.in_file(&file))?;
        Ok(sc)
    }

    /// Loads `arg` as a file if it exists, else as a built-in scenario name (see
    /// [`source_label`] for how messages name it).
    pub fn load_or_builtin(arg: &str, sets: &[String]) -> Result<Self, ConfigError> {
        match Source::of(arg) {
            Source::File(p) => Self::load(p, sets),
            Source::Builtin(n) => Self::builtin(n, sets),
        }
    }

    /// Parses scenario text; `file` names it in messages.
    pub fn parse(text: &str, file: &str, sets: &[String]) -> Result<Self, ConfigError> {
        let mut table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    file: file.to_string(),
                    msg: syntax_message(text, &e),
                })?;
        if !sets.is_empty() {
            // Lay the file over the defaults so that `--set` can index arrays the file does
            // not list (`controller.gains[0]=0.05` on an empty file).
            let mut full = match toml::Value::try_from(Self::default()) {
                Ok(toml::Value::Table(t)) => t,
                _ => toml::Table::new(),
            };
            merge_tables(&mut full, table);
            table = full;
            for s in sets {
                apply_set(&mut table, s)?;
            }
        }
        let mut sc: Self =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                let key = if key == "." || key.is_empty() {
                    "(top level)".to_string()
                } else {
                    clip(&tame(&key), 2 * MAX_ECHO_CHARS)
                };
                ConfigError::Invalid {
                    file: file.to_string(),
                    key,
                    msg: tame(&one_line(&e.into_inner().to_string())),
                }
            })?;
        super::track::place_barcodes(&mut sc).map_err(|e| e.in_file(file))?;
        sc.validate().map_err(|e| e.in_file(file))?;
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
}
