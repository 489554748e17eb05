//! `pixytrack._pixytrack`: the simulator in process, for Python (the package `pixytrack`
//! wraps it). A thin layer over the library: scenarios load through `config` (with the CLI's
//! `--set` engine), the step API is `sim::Simulation::tick` / `advance` (the loop `run`
//! itself drives), whole runs are `run::run`; nothing of the simulation is computed here.
//!
//! Orders: Python takes wheel commands as `(w_left, w_right)` (the and the log's
//! names); the library's arrays are `[right, left]`. Every public name of this module is
//! re-exported (and documented) by the Python package.

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList, PyString};

use pixytrack::config::Scenario as LibScenario;
use pixytrack::render::AdapterPreference;
use pixytrack::sensing::Reading;
use pixytrack::sim::{Outcome, Simulation as LibSimulation};
use pixytrack::vision::Features;

/// An error and its causes as one line, `context: error: cause`, as the CLI prints it (a cause
/// whose text the line already holds is not repeated; line breaks become spaces).
fn error_line(e: &dyn std::error::Error) -> String {
    let mut line = String::new();
    let mut cause: Option<&dyn std::error::Error> = Some(e);
    while let Some(c) = cause {
        let text = c
            .to_string()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        if !text.is_empty() && !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

/// A bad scenario, `--set` or argument: `ValueError` with the CLI's one-line message.
fn value_error(e: &dyn std::error::Error) -> PyErr {
    PyValueError::new_err(error_line(e))
}

/// A failure of the simulation itself (the GPU, an external controller program).
fn runtime_error(e: &dyn std::error::Error) -> PyErr {
    PyRuntimeError::new_err(error_line(e))
}

/// A TOML literal of a Python value for `--set key=VALUE`: a `str` is passed as typed on the
/// command line (so `"ideal"` is the string ideal and `"[0.05, 0.2, 1]"` an array, as the CLI
/// reads them); `bool`, `int`, `float`, lists and dicts are written as TOML.
fn set_literal(key: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(s.to_cow()?.into_owned());
    }
    let value = toml_value(key, v)?;
    Ok(value.to_string())
}

/// A Python value as a TOML value (for [`set_literal`]).
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyTuple};
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "set[{key:?}]: an integer out of TOML's 64-bit range"
            ))
        })?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .map(|x| toml_value(key, &x?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("set[{key:?}]: table keys must be str"))
            })?;
            t.insert(k, toml_value(key, &x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    // numpy scalars and other numbers: by their float value.
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(PyTypeError::new_err(format!(
        "set[{key:?}]: a {} is not a scenario value (str, bool, int, float, list or dict)",
        v.get_type().name()?
    )))
}

/// The overrides of a `set=` argument as `key=value` strings: a dict of key to value, or an
/// iterable of `"key=value"` strings exactly as `--set` takes them.
fn set_args(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set else {
        return Ok(Vec::new());
    };
    if set.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(d) = set.cast::<PyDict>() {
        let mut out = Vec::with_capacity(d.len());
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err("set: keys must be str (key paths)"))?;
            out.push(format!("{k}={}", set_literal(&k, &v)?));
        }
        return Ok(out);
    }
    if set.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(
            "set: a dict of key to value, or a list of \"key=value\" strings, not one str",
        ));
    }
    let mut out = Vec::new();
    for item in set.try_iter().map_err(|_| {
        PyTypeError::new_err("set: a dict of key to value, or a list of \"key=value\" strings")
    })? {
        let s: String = item?
            .extract()
            .map_err(|_| PyTypeError::new_err("set: each override is a \"key=value\" str"))?;
        out.push(s);
    }
    Ok(out)
}

/// A validated scenario: what `pixytrack run SCENARIO --set ...` would run.
#[pyclass(name = "Scenario", module = "pixytrack", frozen, eq)]
#[derive(Clone, PartialEq)]
struct PyScenario {
    sc: LibScenario,
}

/// Loads a scenario as the CLI does: a file or a built-in name, `--set` overrides, then the
/// checks the plant and the renderer own.
fn load_scenario(arg: &str, sets: &[String]) -> PyResult<LibScenario> {
    pixytrack::input::check_scenario_file(std::path::Path::new(arg))
        .map_err(|e| value_error(&e))?;
    let sc = LibScenario::load_or_builtin(arg, sets).map_err(|e| value_error(&e))?;
    pixytrack::check::scenario(&sc, &pixytrack::config::source_label(arg))
        .map_err(|e| value_error(&e))?;
    Ok(sc)
}

#[pymethods]
impl PyScenario {
    /// Loads a scenario file or a built-in scenario (`paper-fig5`, ...) with overrides:
    /// `set={"sensors.camera.model": "ideal", "duration": 5}` (the CLI's `--set key=value`:
    /// a str value is read as typed after `=`), or a list of `"key=value"` strings. A bad
    /// key or value raises `ValueError` with the CLI's message.
    #[staticmethod]
    #[pyo3(signature = (name_or_path, set=None))]
    fn load(name_or_path: PathBuf, set: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let sets = set_args(set)?;
        let arg = name_or_path.to_string_lossy().into_owned();
        Ok(Self {
            sc: load_scenario(&arg, &sets)?,
        })
    }

    /// Parses scenario TOML text (`name` names it in messages) with overrides.
    #[staticmethod]
    #[pyo3(signature = (text, set=None, name="<string>"))]
    fn from_toml(text: &str, set: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Self> {
        let sets = set_args(set)?;
        let sc = LibScenario::parse(text, name, &sets).map_err(|e| value_error(&e))?;
        pixytrack::check::scenario(&sc, name).map_err(|e| value_error(&e))?;
        Ok(Self { sc })
    }

    /// The names of the built-in scenarios.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        pixytrack::config::BUILTIN_SCENARIOS
            .iter()
            .map(|(n, _)| *n)
            .collect()
    }

    /// This scenario with more overrides (the same `set` as [`Self::load`]).
    fn with_set(&self, set: &Bound<'_, PyAny>) -> PyResult<Self> {
        let sets = set_args(Some(set))?;
        let text = self.toml_text()?;
        let label = self.sc.display_name().to_string();
        let mut sc = LibScenario::parse(&text, &label, &sets).map_err(|e| value_error(&e))?;
        sc.controller.workdir = self.sc.controller.workdir.clone();
        pixytrack::check::scenario(&sc, &label).map_err(|e| value_error(&e))?;
        Ok(Self { sc })
    }

    /// The whole scenario as TOML (every key, defaults included);
    /// `Scenario.from_toml(s.to_toml()) == s`.
    fn to_toml(&self) -> PyResult<String> {
        self.toml_text()
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        self.sc.display_name()
    }

    /// Simulated duration, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.sc.duration
    }

    /// The seed of every random stream of the run.
    #[getter]
    fn seed(&self) -> u64 {
        self.sc.seed
    }

    /// The control rate, Hz (one `Simulation.step` is 1 / rate s).
    #[getter]
    fn control_rate(&self) -> f64 {
        self.sc.controller.rate
    }

    /// `robot.max_wheel_speed`, rad/s.
    #[getter]
    fn max_wheel_speed(&self) -> f64 {
        self.sc.robot.max_wheel_speed
    }

    /// `sensors.model`: `truth`, `geometric` or `camera`.
    #[getter]
    fn sensors_model(&self) -> String {
        format!("{:?}", self.sc.sensors.model).to_lowercase()
    }

    /// Pickles as its TOML text (for Gymnasium's vector environments, which send the
    /// environment's arguments to worker processes).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = py.get_type::<PyScenario>().getattr("from_toml")?;
        Ok((ctor, (self.toml_text()?,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, duration={}, seed={}, sensors={}, plant={:?})",
            self.sc.display_name(),
            self.sc.duration,
            self.sc.seed,
            self.sensors_model(),
            self.sc.plant.model
        )
    }
}

impl PyScenario {
    fn toml_text(&self) -> PyResult<String> {
        toml::to_string(&self.sc)
            .map_err(|e| PyRuntimeError::new_err(format!("writing the scenario as TOML: {e}")))
    }
}

/// What one control tick shows: copied out of the simulation while it is locked, turned into
/// Python objects after.
struct Obs {
    t: f64,
    pose: [f64; 3],
    /// The estimate the next control uses: errors, mode, validity bits.
    estimate: Option<([f64; 3], &'static str, u8)>,
    /// Per camera its main vector (x0, y0, x1, y1 in the grid), if any.
    main: [Option<[u8; 4]>; 3],
    encoder: [i64; 2],
    wheel_speed: [f64; 2],
    gyro: f64,
    odometry: [f64; 3],
    route: [f64; 4],
    progress: f64,
    outcome: Option<&'static str>,
    /// The live outcome (`lost` once the line has been out of sight long enough, ...), for
    /// the Gymnasium environment.
    status: &'static str,
}

fn observe(sim: &LibSimulation, running: bool) -> Obs {
    let st = sim.plant_state();
    let route = sim.route_point().map_or([f64::NAN; 4], |n| {
        [
            n.s,
            n.cross_track,
            pixytrack::geometry::wrap_angle(n.heading - st.pose.theta),
            n.curvature,
        ]
    });
    let reading: Option<&Reading> = sim.current_reading();
    let feats = reading.and_then(|r| r.features.as_deref());
    let main = std::array::from_fn(|i| {
        feats
            .and_then(|f| f[i].main.as_ref())
            .map(|v| [v.x0, v.y0, v.x1, v.y1])
    });
    Obs {
        t: sim.time().min(sim.scenario().duration),
        pose: [st.pose.x, st.pose.y, st.pose.theta],
        estimate: reading.map(|r| {
            (
                r.estimate.e,
                r.estimate.mode.as_str(),
                r.estimate.sensors_valid,
            )
        }),
        main,
        encoder: st.encoder,
        wheel_speed: st.wheel_speed,
        gyro: st.gyro,
        odometry: [st.odometry.x, st.odometry.y, st.odometry.theta],
        route,
        progress: sim.route_progress(),
        outcome: (!running).then(|| sim.outcome().as_str()),
        status: sim.outcome().as_str(),
    }
}

/// The features of one camera as `pixytrack extract --json` prints them (the same keys and
/// values as their serde form; `features_match_their_json` in the tests holds them equal),
/// built by hand with interned keys: a generic serde conversion costs several times more per
/// step.
fn features_py<'py>(py: Python<'py>, f: &Features) -> PyResult<Bound<'py, PyDict>> {
    use pyo3::intern;
    let vector = |v: &pixytrack::vision::Vector| -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item(intern!(py, "x0"), v.x0)?;
        d.set_item(intern!(py, "y0"), v.y0)?;
        d.set_item(intern!(py, "x1"), v.x1)?;
        d.set_item(intern!(py, "y1"), v.y1)?;
        d.set_item(intern!(py, "index"), v.index)?;
        d.set_item(intern!(py, "flags"), v.flags)?;
        Ok(d)
    };
    let intersection = |x: &pixytrack::vision::Intersection| -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item(intern!(py, "x"), x.x)?;
        d.set_item(intern!(py, "y"), x.y)?;
        d.set_item(intern!(py, "n"), x.n)?;
        let branches = PyList::empty(py);
        for b in &x.branches {
            let bd = PyDict::new(py);
            bd.set_item(intern!(py, "index"), b.index)?;
            bd.set_item(intern!(py, "angle"), b.angle)?;
            branches.append(bd)?;
        }
        d.set_item(intern!(py, "branches"), branches)?;
        Ok(d)
    };
    let d = PyDict::new(py);
    d.set_item(intern!(py, "timestamp_ms"), f.timestamp_ms)?;
    d.set_item(
        intern!(py, "main"),
        f.main.as_ref().map(vector).transpose()?,
    )?;
    let vectors = PyList::empty(py);
    for v in &f.vectors {
        vectors.append(vector(v)?)?;
    }
    d.set_item(intern!(py, "vectors"), vectors)?;
    let inters = PyList::empty(py);
    for x in &f.intersections {
        inters.append(intersection(x)?)?;
    }
    d.set_item(intern!(py, "intersections"), inters)?;
    d.set_item(
        intern!(py, "main_intersection"),
        f.main_intersection.as_ref().map(intersection).transpose()?,
    )?;
    let codes = PyList::empty(py);
    for c in &f.barcodes {
        let cd = PyDict::new(py);
        cd.set_item(intern!(py, "x"), c.x)?;
        cd.set_item(intern!(py, "y"), c.y)?;
        cd.set_item(intern!(py, "flags"), c.flags)?;
        cd.set_item(intern!(py, "code"), c.code)?;
        codes.append(cd)?;
    }
    d.set_item(intern!(py, "barcodes"), codes)?;
    Ok(d)
}

/// The observation dict of `sim` now (its features read in place, not copied).
fn obs_dict<'py>(py: Python<'py>, st: &State) -> PyResult<Bound<'py, PyDict>> {
    let feats = st.sim.current_reading().and_then(|r| r.features.as_deref());
    observe(&st.sim, st.running).to_dict(py, feats)
}

impl Obs {
    fn to_dict<'py>(
        &self,
        py: Python<'py>,
        features: Option<&[Features; 3]>,
    ) -> PyResult<Bound<'py, PyDict>> {
        use pyo3::intern;
        let d = PyDict::new(py);
        d.set_item(intern!(py, "t"), self.t)?;
        d.set_item(intern!(py, "x"), self.pose[0])?;
        d.set_item(intern!(py, "y"), self.pose[1])?;
        d.set_item(intern!(py, "theta"), self.pose[2])?;
        let nan = f64::NAN;
        let (e, mode, valid) = match self.estimate {
            Some((e, mode, valid)) => (e, Some(mode), valid),
            None => ([nan; 3], None, 0),
        };
        d.set_item(intern!(py, "e1"), e[0])?;
        d.set_item(intern!(py, "e2"), e[1])?;
        d.set_item(intern!(py, "e3"), e[2])?;
        d.set_item(intern!(py, "mode"), mode)?;
        d.set_item(intern!(py, "sensors_valid"), valid)?;
        let cams = match features {
            Some(f) => Some(PyList::new(
                py,
                f.iter()
                    .map(|f| features_py(py, f))
                    .collect::<PyResult<Vec<_>>>()?,
            )?),
            None => None,
        };
        d.set_item(intern!(py, "cameras"), cams)?;
        d.set_item(intern!(py, "enc_left"), self.encoder[1])?;
        d.set_item(intern!(py, "enc_right"), self.encoder[0])?;
        d.set_item(intern!(py, "w_left_meas"), self.wheel_speed[1])?;
        d.set_item(intern!(py, "w_right_meas"), self.wheel_speed[0])?;
        d.set_item(intern!(py, "gyro"), self.gyro)?;
        d.set_item(intern!(py, "x_odo"), self.odometry[0])?;
        d.set_item(intern!(py, "y_odo"), self.odometry[1])?;
        d.set_item(intern!(py, "theta_odo"), self.odometry[2])?;
        d.set_item(intern!(py, "s"), self.route[0])?;
        d.set_item(intern!(py, "cross_track"), self.route[1])?;
        d.set_item(intern!(py, "heading_error"), self.route[2])?;
        d.set_item(intern!(py, "curvature"), self.route[3])?;
        d.set_item(intern!(py, "progress"), self.progress)?;
        d.set_item(intern!(py, "outcome"), self.outcome)?;
        Ok(d)
    }
}

/// What `_step_env` returns: the observation array, the route progress (m), the cross-track
/// error (m), the time (s), the live outcome and whether the run goes on.
type EnvStep<'py> = (Bound<'py, PyAny>, f64, f64, f64, &'static str, bool);

/// What `_run` returns: the summary JSON, the column names, the cells, the estimate modes.
type RunResult<'py> = (String, Vec<String>, Bound<'py, PyAny>, Vec<&'static str>);

/// Pixels and their array shape.
type Pixels<'py> = (Bound<'py, PyAny>, Vec<usize>);

/// Numbers as the bytes of a native-endian array (numpy reads them without a copy).
fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyAny> {
    let b: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
    PyByteArray::new(py, &b).into_any()
}

/// The simulation and whether it still runs.
struct State {
    sim: LibSimulation,
    /// `advance` has found the next control tick (false once the run has ended).
    running: bool,
    /// The log row of the last tick (for the video frame's caption).
    last_row: Option<pixytrack::output::log::LogRow>,
    /// The scene video frames render with (made on the first `render`).
    scene: Option<pixytrack::scene::SharedScene>,
    /// Video frames rendered so far.
    frames: u64,
}

/// One simulation, stepped one control tick at a time.
#[pyclass(name = "Simulation", module = "pixytrack", subclass)]
struct PySimulation {
    scenario: LibScenario,
    seed: u64,
    state: Mutex<Option<State>>,
}

fn start(sc: &LibScenario) -> Result<State, pixytrack::sim::SimError> {
    let mut sim = LibSimulation::new(sc, AdapterPreference::Auto)?;
    let running = sim.advance()?;
    Ok(State {
        sim,
        running,
        last_row: None,
        scene: None,
        frames: 0,
    })
}

/// The wheel command of a `wheels=(w_left, w_right)` argument, as the library's
/// `[right, left]`, rad/s.
fn wheels_arg(w: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    let bad = || {
        PyValueError::new_err(format!(
            "wheels: expected two finite numbers (w_left, w_right) in rad/s, got {}",
            w.repr().map_or_else(|_| "?".to_string(), |r| r.to_string())
        ))
    };
    if w.is_instance_of::<PyString>() {
        return Err(bad());
    }
    let v: Vec<f64> = match w.extract::<Vec<f64>>() {
        Ok(v) => v,
        Err(_) => {
            // A numpy array of any shape: flattened only if it holds exactly two numbers.
            let flat = w
                .call_method0("tolist")
                .ok()
                .and_then(|l| l.extract::<Vec<f64>>().ok());
            flat.ok_or_else(bad)?
        }
    };
    match v.as_slice() {
        [l, r] if l.is_finite() && r.is_finite() => Ok([*r, *l]),
        _ => Err(bad()),
    }
}

impl PySimulation {
    fn lock(&self) -> PyResult<MutexGuard<'_, Option<State>>> {
        self.state
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the simulation failed in another thread"))
    }

    fn with_scenario_seed(&self, seed: u64) -> LibScenario {
        let mut sc = self.scenario.clone();
        sc.seed = seed;
        sc
    }

    /// Advances one control tick without the GIL and returns what the next tick shows (the
    /// finished tick's log row is kept as `last_row`).
    fn step_inner(&self, py: Python<'_>, wheels: Option<[f64; 2]>) -> PyResult<Obs> {
        py.detach(|| {
            let mut guard = self
                .state
                .lock()
                .map_err(|_| PyRuntimeError::new_err("the simulation failed in another thread"))?;
            let st = guard
                .as_mut()
                .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
            if !st.running {
                return Err(PyRuntimeError::new_err(format!(
                    "the run has ended (outcome {}, t = {} s): call reset() to start again",
                    st.sim.outcome().as_str(),
                    st.sim.time().min(st.sim.scenario().duration)
                )));
            }
            let row = st
                .sim
                .tick(wheels)
                .map_err(|e| runtime_error(&e))?
                .ok_or_else(|| PyRuntimeError::new_err("the run has ended"))?;
            st.running = st.sim.advance().map_err(|e| runtime_error(&e))?;
            if !st.running {
                st.sim.finish_controller();
            }
            st.last_row = Some(row);
            Ok(observe(&st.sim, st.running))
        })
    }
}

#[pymethods]
impl PySimulation {
    /// A simulation of `scenario` at its start, with `seed` in place of the scenario's own
    /// (None: the scenario's `seed`).
    #[new]
    #[pyo3(signature = (scenario, seed=None))]
    fn new(py: Python<'_>, scenario: &PyScenario, seed: Option<u64>) -> PyResult<Self> {
        let seed = seed.unwrap_or(scenario.sc.seed);
        let this = Self {
            scenario: scenario.sc.clone(),
            seed,
            state: Mutex::new(None),
        };
        let sc = this.with_scenario_seed(seed);
        let st = py.detach(|| start(&sc)).map_err(|e| runtime_error(&e))?;
        *this.lock()? = Some(st);
        Ok(this)
    }

    /// Starts again from the start pose (with `seed`, else the seed of the last start) and
    /// returns the first tick's observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyDict>> {
        if let Some(s) = seed {
            self.seed = s;
        }
        let sc = self.with_scenario_seed(self.seed);
        {
            // The old simulation (its GPU device, an external program) goes first.
            let mut g = self.lock()?;
            if let Some(mut old) = g.take() {
                old.sim.finish_controller();
            }
        }
        let st = py.detach(|| start(&sc)).map_err(|e| runtime_error(&e))?;
        let obs = obs_dict(py, &st);
        *self.lock()? = Some(st);
        obs
    }

    /// The features of the current tick as JSON, as `pixytrack extract --json` prints each
    /// camera's (a list of three; for the tests).
    fn _features_json(&self) -> PyResult<String> {
        let g = self.lock()?;
        let st = g
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
        let f = st.sim.current_reading().and_then(|r| r.features.as_deref());
        serde_json::to_string(&f).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The observation at the current control tick (before its control).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = self.lock()?;
        let st = g
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
        obs_dict(py, st)
    }

    /// Advances one control tick (1 / `controller.rate` s) and returns the next tick's
    /// observation: with `wheels=(w_left, w_right)` (rad/s, limited to
    /// `robot.max_wheel_speed`) held over the tick, or with the scenario's own controller
    /// when `wheels` is None. The GIL is released while the simulation steps. With
    /// `observe=False` it returns None (the cheapest step: `observe()` gives the dict later).
    #[pyo3(signature = (wheels=None, observe=true))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        wheels: Option<&Bound<'py, PyAny>>,
        observe: bool,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let w = wheels.map(wheels_arg).transpose()?;
        self.step_inner(py, w)?;
        if !observe {
            return Ok(None);
        }
        let g = self.lock()?;
        let st = g
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
        obs_dict(py, st).map(Some)
    }

    /// As `step`, and returns the finished tick's row of `log.csv` as a dict of column name to
    /// value (the CLI's cells: numbers as float, empty cells NaN, `estimate_mode` a str) with
    /// the observation: `(obs, row)`.
    #[pyo3(signature = (wheels=None))]
    fn step_row<'py>(
        &self,
        py: Python<'py>,
        wheels: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let w = wheels.map(wheels_arg).transpose()?;
        self.step_inner(py, w)?;
        let g = self.lock()?;
        let st = g
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
        let row = st
            .last_row
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("no tick has run"))?;
        Ok((obs_dict(py, st)?, row_dict(py, row, st.sim.ext_columns())?))
    }

    /// The Gymnasium environment's step: `(obs_kind_array, progress, cross_track, t,
    /// status, running)` without building the dict. `kind`: 0 features, 1 state, 2 none.
    #[pyo3(signature = (wheels, kind))]
    fn _step_env<'py>(
        &self,
        py: Python<'py>,
        wheels: Option<&Bound<'py, PyAny>>,
        kind: u8,
    ) -> PyResult<EnvStep<'py>> {
        let w = wheels.map(wheels_arg).transpose()?;
        let obs = self.step_inner(py, w)?;
        let arr = env_array(py, &obs, kind)?;
        Ok((
            arr,
            obs.progress,
            obs.route[1],
            obs.t,
            obs.status,
            obs.outcome.is_none(),
        ))
    }

    /// The observation array of the Gymnasium environment at the current tick (`kind` as in
    /// `_step_env`).
    fn _env_obs<'py>(&self, py: Python<'py>, kind: u8) -> PyResult<Bound<'py, PyAny>> {
        let g = self.lock()?;
        let st = g
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
        let obs = observe(&st.sim, st.running);
        drop(g);
        env_array(py, &obs, kind)
    }

    /// The three Pixy2 views of the last camera frame as bytes and their shape (`uint8`): the
    /// 316 x 208 RGB video frames, (3, 208, 316, 3); with `working=True` the 636 x 104 working
    /// images the line program reads, (3, 104, 636). Copied once out of the simulation into a
    /// fresh `bytearray` (the simulation reuses its buffers), which numpy wraps without a
    /// copy. Needs `sensors.model = "camera"`.
    #[pyo3(signature = (working=false))]
    fn _images<'py>(&self, py: Python<'py>, working: bool) -> PyResult<Pixels<'py>> {
        let g = self.lock()?;
        let st = g
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
        let no_images = || {
            PyValueError::new_err(format!(
                "images: the scenario's sensors.model is {:?}: only \"camera\" renders images",
                format!("{:?}", st.sim.scenario().sensors.model).to_lowercase()
            ))
        };
        if st.sim.scenario().sensors.model != pixytrack::config::SensorModel::Camera {
            return Err(no_images());
        }
        if working {
            // What each line program read (all zero for a dead camera), kept by the sensing.
            let (h, w) = (pixytrack::pixy2::WORK_HEIGHT, pixytrack::pixy2::WORK_WIDTH);
            let mut data = vec![0u8; 3 * h * w];
            for (i, out) in data.chunks_exact_mut(h * w).enumerate() {
                if let Some(img) = st.sim.sensing().working_image(i) {
                    out.copy_from_slice(img.pixels());
                }
            }
            drop(g);
            return Ok((PyByteArray::new(py, &data).into_any(), vec![3, h, w]));
        }
        // The video views are made from the exposure on this first call (runs that keep no
        // frames never make them).
        let frame = st.sim.sensing().camera_frame().ok_or_else(no_images)?;
        let (w, h) = frame.images[0].dimensions();
        let (w, h) = (w as usize, h as usize);
        let mut data = Vec::with_capacity(3 * h * w * 3);
        for img in &frame.images {
            for px in img.as_raw().chunks_exact(4) {
                data.extend_from_slice(&px[..3]);
            }
        }
        drop(g);
        Ok((PyByteArray::new(py, &data).into_any(), vec![3, h, w, 3]))
    }

    /// The video frame of now, as `pixytrack run`'s video shows it: the overview with the
    /// three camera views (and their features) in a strip under it, and the caption of the
    /// last tick; bytes of `uint8` RGB and the shape (H, W, 3). Simulations without camera
    /// sensing open a renderer for it on the first call.
    fn _render<'py>(&self, py: Python<'py>) -> PyResult<Pixels<'py>> {
        let img = py.detach(|| {
            let mut g = self.lock()?;
            let st = g
                .as_mut()
                .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))?;
            let scene = match &st.scene {
                Some(s) => s.clone(),
                None => {
                    let s = pixytrack::run::video_scene(&st.sim, AdapterPreference::Auto)
                        .map_err(|e| runtime_error(&e))?;
                    st.scene = Some(s.clone());
                    s
                }
            };
            let img = pixytrack::run::video_frame(&st.sim, &scene, st.last_row.as_ref(), st.frames)
                .map_err(|e| runtime_error(&e))?;
            st.frames += 1;
            Ok::<_, PyErr>(img)
        })?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let mut data = Vec::with_capacity(w * h * 3);
        for px in img.as_raw().chunks_exact(4) {
            data.extend_from_slice(&px[..3]);
        }
        Ok((PyByteArray::new(py, &data).into_any(), vec![h, w, 3]))
    }

    /// Simulated time now, s.
    #[getter]
    fn t(&self) -> PyResult<f64> {
        let g = self.lock()?;
        Ok(g.as_ref()
            .map_or(0.0, |s| s.sim.time().min(s.sim.scenario().duration)))
    }

    /// Whether the run has ended (then `step` raises until `reset`).
    #[getter]
    fn done(&self) -> PyResult<bool> {
        Ok(self.lock()?.as_ref().is_none_or(|s| !s.running))
    }

    /// How the run stands: `ok` while nothing went wrong, `lost` once the line has been out
    /// of sight for 3 s, ..., as `summary.json` names outcomes.
    #[getter]
    fn outcome(&self) -> PyResult<&'static str> {
        Ok(self
            .lock()?
            .as_ref()
            .map_or(Outcome::Ok.as_str(), |s| s.sim.outcome().as_str()))
    }

    /// The seed of the current episode.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The scenario (with the scenario's own seed).
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            sc: self.scenario.clone(),
        }
    }

    /// Warnings raised so far (as `summary.json` lists them).
    #[getter]
    fn warnings(&self) -> PyResult<Vec<String>> {
        Ok(self
            .lock()?
            .as_ref()
            .map_or_else(Vec::new, |s| s.sim.warnings().to_vec()))
    }
}

/// `log.csv`'s columns with the controller's extra columns `ext_<name>`.
fn log_columns(ext: &[String]) -> Vec<String> {
    let mut c = pixytrack::output::log::columns();
    c.extend(ext.iter().map(|n| format!("ext_{n}")));
    c
}

/// The cells of one row as `log.csv` writes them (the same writer), each as a float (empty
/// = NaN) except `estimate_mode`, a str.
fn row_cells(row: &pixytrack::output::log::LogRow) -> Vec<String> {
    let mut line = String::new();
    row.write_csv(&mut line);
    line.trim_end_matches('\n')
        .split(',')
        .map(str::to_string)
        .collect()
}

fn cell_value(cell: &str) -> f64 {
    if cell.is_empty() {
        f64::NAN
    } else {
        cell.parse().unwrap_or(f64::NAN)
    }
}

fn row_dict<'py>(
    py: Python<'py>,
    row: &pixytrack::output::log::LogRow,
    ext: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, cell) in log_columns(ext).iter().zip(row_cells(row)) {
        if name == "estimate_mode" {
            d.set_item(name, cell)?;
        } else {
            d.set_item(name, cell_value(&cell))?;
        }
    }
    Ok(d)
}

/// The Gymnasium observation arrays. `features` (kind 0): per camera the main vector's
/// validity and its tail and head in the 79 x 52 grid scaled to 0..1, `float32` (3, 5);
/// `state` (kind 1): e1, e2, e3, the fraction of sensors valid, x_odo, y_odo, theta_odo,
/// w_left_meas, w_right_meas, gyro, `float32` (10,); kind 2: None.
fn env_array<'py>(py: Python<'py>, obs: &Obs, kind: u8) -> PyResult<Bound<'py, PyAny>> {
    match kind {
        0 => {
            let gx = (pixytrack::pixy2::GRID_WIDTH - 1) as f32;
            let gy = (pixytrack::pixy2::GRID_HEIGHT - 1) as f32;
            let mut a = [[0.0f32; 5]; 3];
            for (row, m) in a.iter_mut().zip(&obs.main) {
                if let Some([x0, y0, x1, y1]) = *m {
                    *row = [
                        1.0,
                        (f32::from(x0) / gx).min(1.0),
                        (f32::from(y0) / gy).min(1.0),
                        (f32::from(x1) / gx).min(1.0),
                        (f32::from(y1) / gy).min(1.0),
                    ];
                }
            }
            Ok(f32_bytes(py, a.as_flattened()))
        }
        1 => {
            let (e, valid) = obs.estimate.map_or(([0.0; 3], 0), |(e, _, v)| (e, v));
            let v = [
                e[0],
                e[1],
                e[2],
                f64::from(valid.count_ones()) / 3.0,
                obs.odometry[0],
                obs.odometry[1],
                obs.odometry[2],
                obs.wheel_speed[1],
                obs.wheel_speed[0],
                obs.gyro,
            ];
            let a: Vec<f32> = v
                .iter()
                .map(|x| if x.is_finite() { *x as f32 } else { 0.0 })
                .collect();
            Ok(f32_bytes(py, &a))
        }
        _ => Ok(py.None().into_bound(py)),
    }
}

/// Runs `scenario` to its end as `pixytrack run` does. Returns `(summary_json, columns,
/// values, modes)`: the summary as `summary.json` has it (a JSON str), `log.csv`'s column
/// names, the cells as the bytes of a float64 matrix (rows x columns, empty cells NaN;
/// `estimate_mode`'s column NaN) and the `estimate_mode` strings. With `out`, writes the usual folder (plots,
/// and the video with `video=True`); `mcap=True` adds `run.mcap` (needs `out`).
#[pyfunction]
#[pyo3(signature = (scenario, out=None, video=false, mcap=false))]
fn _run<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    out: Option<PathBuf>,
    video: bool,
    mcap: bool,
) -> PyResult<RunResult<'py>> {
    if out.is_none() && (video || mcap) {
        return Err(PyValueError::new_err(
            "run: video=True and mcap=True write files: give an output folder, out=...",
        ));
    }
    let mut sc = scenario.sc.clone();
    sc.output.mcap |= mcap;
    let format = video.then_some(pixytrack::output::video::VideoFormat::Mp4);
    if let Some(f) = format {
        pixytrack::check::video(&sc, sc.display_name(), f).map_err(|e| value_error(&e))?;
    }
    let opts = pixytrack::run::RunOptions {
        out_dir: out.clone(),
        plots: out.is_some(),
        video: format,
        stop: None,
        adapter: AdapterPreference::Auto,
        keep_rows: true,
    };
    let report = py
        .detach(|| pixytrack::run::run(&sc, &opts, |_| {}))
        .map_err(|e| runtime_error(&e))?;
    let summary = serde_json::to_string(&report.summary)
        .map_err(|e| PyRuntimeError::new_err(format!("writing the summary: {e}")))?;
    let ext = &report.ext_columns;
    let columns = log_columns(ext);
    let mode_col = columns.iter().position(|c| c == "estimate_mode");
    let n = report.rows.len();
    let mut values = Vec::with_capacity(n * columns.len());
    let mut modes = Vec::with_capacity(n);
    for row in &report.rows {
        modes.push(row.estimate_mode);
        let cells = row_cells(row);
        for (j, _) in columns.iter().enumerate() {
            let cell = cells.get(j).map_or("", String::as_str);
            values.push(if Some(j) == mode_col {
                f64::NAN
            } else {
                cell_value(cell)
            });
        }
    }
    let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_ne_bytes()).collect();
    Ok((
        summary,
        columns,
        PyByteArray::new(py, &bytes).into_any(),
        modes,
    ))
}

/// The version of the simulator library (the crate's).
fn version() -> &'static str {
    pixytrack::VERSION
}

/// The extension module.
#[pymodule]
fn _pixytrack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", version())?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    Ok(())
}
