//! `pixytrack._pixytrack`: the simulator in process, for Python (the package `pixytrack`
//! wraps it). A thin layer over the library: scenarios load through `config` (with the CLI's
//! `--set` engine), the step API is `sim::Simulation::tick` / `advance` (the loop `run`
//! itself drives), whole runs are `run::run`; nothing of the simulation is computed here.
//!
//! Orders: Python takes wheel commands as `(w_left, w_right)` (the and the log's
//! names); the library's arrays are `[right, left]`. Every public name of this module is
//! re-exported (and documented) by the Python package.

mod observation;

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList, PyString, PyTuple};

use pixytrack::config::Scenario as LibScenario;
use pixytrack::render::AdapterPreference;
use pixytrack::sim::{Outcome, Simulation as LibSimulation};

use observation::{observe, CameraFeatures, Obs, PyObservation};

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

/// What `_env_step` returns: the observation array, the route progress (m), the cross-track
/// error (m), the time (s), the live outcome and whether the run goes on.
type EnvStep<'py> = (Bound<'py, PyAny>, f64, f64, f64, &'static str, bool);

/// What `_env_obs` returns: as [`EnvStep`] without whether the run goes on.
type EnvObs<'py> = (Bound<'py, PyAny>, f64, f64, f64, &'static str);

/// What `_run` returns: the summary JSON, the column names, the cells, the estimate modes.
type RunResult<'py> = (String, Vec<String>, Bound<'py, PyAny>, Vec<&'static str>);

/// Pixels (a `bytearray`, which numpy wraps without a copy) and their array shape.
type Pixels<'py> = (Bound<'py, PyByteArray>, Vec<usize>);

/// RGBA pixels (`rgba`, 4 bytes a pixel, one buffer after another) as the RGB bytes of an
/// array of `shape`: one copy, straight into the `bytearray` the array will wrap.
fn rgb_pixels<'a, 'py>(
    py: Python<'py>,
    rgba: impl IntoIterator<Item = &'a [u8]>,
    shape: Vec<usize>,
) -> PyResult<Pixels<'py>> {
    let n: usize = shape.iter().product();
    let data = PyByteArray::new_with(py, n, |out| {
        let mut rgb = out.chunks_exact_mut(3);
        for buf in rgba {
            for (px, o) in buf.chunks_exact(4).zip(&mut rgb) {
                o.copy_from_slice(&px[..3]);
            }
        }
        Ok(())
    })?;
    Ok((data, shape))
}

/// The three working images the line programs read at the last camera frame, one after
/// another (all zero for a dead camera), as the sensing keeps them: copied once, into the
/// `bytearray` numpy wraps.
fn working_pixels<'py>(py: Python<'py>, st: &State) -> PyResult<Pixels<'py>> {
    if st.sim.scenario().sensors.model != pixytrack::config::SensorModel::Camera {
        return Err(no_images(st));
    }
    let n = pixytrack::pixy2::WORK_HEIGHT * pixytrack::pixy2::WORK_WIDTH;
    let data = PyByteArray::new_with(py, 3 * n, |out| {
        for (i, o) in out.chunks_exact_mut(n).enumerate() {
            if let Some(img) = st.sim.sensing().working_image(i) {
                o.copy_from_slice(img.pixels());
            }
        }
        Ok(())
    })?;
    Ok((data, WORKING_SHAPE.to_vec()))
}

/// Numbers as the bytes of a native-endian `float32` array (numpy wraps them without a copy).
fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> PyResult<Bound<'py, PyByteArray>> {
    PyByteArray::new_with(py, 4 * v.len(), |out| {
        for (o, x) in out.chunks_exact_mut(4).zip(v) {
            o.copy_from_slice(&x.to_ne_bytes());
        }
        Ok(())
    })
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
    /// The exposure time (s) and the features of the camera frame the last observation
    /// showed (the next shares them while the controller reads the same frame).
    features: Option<(f64, CameraFeatures)>,
}

impl State {
    /// What the simulation shows now.
    fn observe(&mut self) -> Obs {
        observe(&self.sim, self.running, Some(&mut self.features))
    }

    /// What the simulation shows now without the cameras' features (each camera's main
    /// vector only: what the Gymnasium arrays need).
    fn observe_lean(&self) -> Obs {
        observe(&self.sim, self.running, None)
    }

    /// Advances one control tick (with `wheels`, `[right, left]` rad/s, or the scenario's
    /// controller) to the next control tick, keeping the finished tick's log row.
    fn tick(&mut self, wheels: Option<[f64; 2]>) -> PyResult<()> {
        if !self.running {
            return Err(PyRuntimeError::new_err(format!(
                "the run has ended (outcome {}, t = {} s): call reset() to start again",
                self.sim.outcome().as_str(),
                self.sim.time().min(self.sim.scenario().duration)
            )));
        }
        let row = self
            .sim
            .tick(wheels)
            .map_err(|e| runtime_error(&e))?
            .ok_or_else(|| PyRuntimeError::new_err("the run has ended"))?;
        self.running = self.sim.advance().map_err(|e| runtime_error(&e))?;
        if !self.running {
            self.sim.finish_controller();
        }
        self.last_row = Some(row);
        Ok(())
    }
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
        features: None,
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
    // The common case first: a tuple or list of two numbers.
    if let Ok(t) = w.cast::<PyTuple>() {
        if t.len() == 2 {
            if let (Ok(l), Ok(r)) = (
                t.get_item(0)?.extract::<f64>(),
                t.get_item(1)?.extract::<f64>(),
            ) {
                return if l.is_finite() && r.is_finite() {
                    Ok([r, l])
                } else {
                    Err(bad())
                };
            }
        }
    }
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

/// The shape of the three working images, (3, 104, 636).
const WORKING_SHAPE: [usize; 3] = [
    3,
    pixytrack::pixy2::WORK_HEIGHT,
    pixytrack::pixy2::WORK_WIDTH,
];

/// The error of asking a simulation without camera sensing for images.
fn no_images(st: &State) -> PyErr {
    PyValueError::new_err(format!(
        "images: the scenario's sensors.model is {:?}: only \"camera\" renders images",
        format!("{:?}", st.sim.scenario().sensors.model).to_lowercase()
    ))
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

    /// Advances one control tick without the GIL and returns what the next tick shows, if
    /// `want` (the finished tick's log row is kept as `last_row`).
    fn step_inner(
        &self,
        py: Python<'_>,
        wheels: Option<[f64; 2]>,
        want: bool,
    ) -> PyResult<Option<Obs>> {
        py.detach(|| {
            let mut guard = self.lock()?;
            let st = started(&mut guard)?;
            st.tick(wheels)?;
            Ok(want.then(|| st.observe()))
        })
    }
}

/// The state of a started simulation.
fn started<'a>(g: &'a mut MutexGuard<'_, Option<State>>) -> PyResult<&'a mut State> {
    g.as_mut()
        .ok_or_else(|| PyRuntimeError::new_err("the simulation was not started"))
}

/// The Gymnasium action `(left, right)`, fractions of the maximum wheel speed: a numpy array
/// or a sequence of shape (2,), finite; clipped to [-1, 1].
fn env_action(a: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    use pyo3::intern;
    let py = a.py();
    let shape_error = || {
        let shape = py
            .import("numpy")
            .and_then(|np| np.getattr("shape")?.call1((a,)))
            .and_then(|s| Ok(s.repr()?.to_string()))
            .unwrap_or_else(|_| "an unknown shape".to_string());
        PyValueError::new_err(format!("action: expected shape (2,), got {shape}"))
    };
    let seq = if a.is_instance_of::<PyTuple>() || a.is_instance_of::<PyList>() {
        a.clone()
    } else if let Ok(ndim) = a.getattr(intern!(py, "ndim")) {
        // A numpy array: one dimension, read as Python floats.
        if ndim.extract::<i64>().ok() != Some(1) {
            return Err(shape_error());
        }
        a.call_method0(intern!(py, "tolist"))?
    } else {
        a.clone()
    };
    let v = match seq.extract::<Vec<f64>>().as_deref() {
        Ok([l, r]) => [*l, *r],
        _ => return Err(shape_error()),
    };
    if !(v[0].is_finite() && v[1].is_finite()) {
        return Err(PyValueError::new_err(format!(
            "action: must be finite, got [{}, {}]",
            py_float(v[0]),
            py_float(v[1])
        )));
    }
    Ok(v.map(|x| x.clamp(-1.0, 1.0)))
}

/// A float as Python prints it (`nan`, `inf`, `-inf`, `0.5`).
fn py_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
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
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<PyObservation> {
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
        let mut st = py.detach(|| start(&sc)).map_err(|e| runtime_error(&e))?;
        let obs = st.observe();
        *self.lock()? = Some(st);
        Ok(PyObservation::new(obs))
    }

    /// The features of the current tick as JSON, as `pixytrack extract --json` prints each
    /// camera's (a list of three; for the tests).
    fn _features_json(&self) -> PyResult<String> {
        let mut g = self.lock()?;
        let st = started(&mut g)?;
        let f = st.sim.current_reading().and_then(|r| r.features.as_deref());
        serde_json::to_string(&f).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The observation at the current control tick (before its control).
    fn observe(&self) -> PyResult<PyObservation> {
        let mut g = self.lock()?;
        Ok(PyObservation::new(started(&mut g)?.observe()))
    }

    /// Advances one control tick (1 / `controller.rate` s) and returns the next tick's
    /// observation: with `wheels=(w_left, w_right)` (rad/s, limited to
    /// `robot.max_wheel_speed`) held over the tick, or with the scenario's own controller
    /// when `wheels` is None. The GIL is released while the simulation steps. With
    /// `observe=False` it returns None (`observe()` gives the observation later).
    #[pyo3(signature = (wheels=None, observe=true))]
    fn step(
        &self,
        py: Python<'_>,
        wheels: Option<&Bound<'_, PyAny>>,
        observe: bool,
    ) -> PyResult<Option<PyObservation>> {
        let w = wheels.map(wheels_arg).transpose()?;
        Ok(self.step_inner(py, w, observe)?.map(PyObservation::new))
    }

    /// As `step`, and returns the finished tick's row of `log.csv` as a dict of column name to
    /// value (the CLI's cells: numbers as float, empty cells NaN, `estimate_mode` a str) with
    /// the observation: `(obs, row)`.
    #[pyo3(signature = (wheels=None))]
    fn step_row<'py>(
        &self,
        py: Python<'py>,
        wheels: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(PyObservation, Bound<'py, PyDict>)> {
        let w = wheels.map(wheels_arg).transpose()?;
        let obs = self.step_inner(py, w, true)?;
        let mut g = self.lock()?;
        let st = started(&mut g)?;
        let obs = obs.unwrap_or_else(|| st.observe());
        let row = st
            .last_row
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("no tick has run"))?;
        Ok((
            PyObservation::new(obs),
            row_dict(py, row, st.sim.ext_columns())?,
        ))
    }

    /// The Gymnasium environment's step, with its action (`(left, right)` in [-1, 1] of
    /// `robot.max_wheel_speed`, checked and clipped here): `(obs_array, progress,
    /// cross_track, t, status, running)`. `kind`: 0 features, 1 state, 2 the working images.
    #[pyo3(signature = (action, kind))]
    fn _env_step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        kind: u8,
    ) -> PyResult<EnvStep<'py>> {
        let [l, r] = env_action(action)?;
        let m = self.scenario.robot.max_wheel_speed;
        let obs = py.detach(|| {
            let mut g = self.lock()?;
            let st = started(&mut g)?;
            st.tick(Some([r * m, l * m]))?;
            PyResult::Ok(st.observe_lean())
        })?;
        let arr = if kind == 2 {
            // Copied straight into the array's memory, with the GIL (the images are read
            // after the tick, as `images(working=True)` would).
            working_pixels(py, started(&mut self.lock()?)?)?
                .0
                .into_any()
        } else {
            env_array(py, &obs, kind)?
        };
        Ok((
            arr,
            obs.progress,
            obs.route[1],
            obs.t,
            obs.status,
            obs.outcome.is_none(),
        ))
    }

    /// The Gymnasium environment's first observation: `(obs_array, progress, cross_track,
    /// t, status)` at the current tick (`kind` as in `_env_step`).
    fn _env_obs<'py>(&self, py: Python<'py>, kind: u8) -> PyResult<EnvObs<'py>> {
        let mut g = self.lock()?;
        let st = started(&mut g)?;
        let obs = st.observe_lean();
        let arr = if kind == 2 {
            working_pixels(py, st)?.0.into_any()
        } else {
            env_array(py, &obs, kind)?
        };
        Ok((arr, obs.progress, obs.route[1], obs.t, obs.status))
    }

    /// Runs `ticks` control ticks (fewer if the run ends first) as `step` does, all in Rust:
    /// the simulation's own cost of a step, for the benchmark. `wheels` as in `step`; with
    /// `observe`, each tick's observation is also copied out of the simulation (not turned
    /// into Python objects). Returns `(ticks run, wall seconds)`.
    #[pyo3(signature = (ticks, wheels=None, observe=false))]
    fn _tick_loop(
        &self,
        py: Python<'_>,
        ticks: u64,
        wheels: Option<&Bound<'_, PyAny>>,
        observe: bool,
    ) -> PyResult<(u64, f64)> {
        let w = wheels.map(wheels_arg).transpose()?;
        py.detach(|| {
            let mut g = self.lock()?;
            let st = started(&mut g)?;
            let t0 = std::time::Instant::now();
            let mut n = 0;
            while n < ticks && st.running {
                st.tick(w)?;
                if observe {
                    std::hint::black_box(st.observe());
                }
                n += 1;
            }
            Ok((n, t0.elapsed().as_secs_f64()))
        })
    }

    /// The three Pixy2 views of the last camera frame as bytes and their shape (`uint8`): the
    /// 316 x 208 RGB video frames, (3, 208, 316, 3); with `working=True` the 636 x 104 working
    /// images the line program reads, (3, 104, 636). Copied once out of the simulation (which
    /// reuses its buffers) into a fresh `bytearray`, which numpy wraps without a copy. Needs
    /// `sensors.model = "camera"`.
    #[pyo3(signature = (working=false))]
    fn _images<'py>(&self, py: Python<'py>, working: bool) -> PyResult<Pixels<'py>> {
        let mut g = self.lock()?;
        let st = started(&mut g)?;
        if working {
            return working_pixels(py, st);
        }
        if st.sim.scenario().sensors.model != pixytrack::config::SensorModel::Camera {
            return Err(no_images(st));
        }
        // The video views are made from the exposure on this first call (runs that keep no
        // frames never make them).
        let frame = st
            .sim
            .sensing()
            .camera_frame()
            .ok_or_else(|| no_images(st))?;
        let (w, h) = frame.images[0].dimensions();
        let shape = vec![3, h as usize, w as usize, 3];
        rgb_pixels(
            py,
            frame.images.iter().map(|i| i.as_raw().as_slice()),
            shape,
        )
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
        let shape = vec![img.height() as usize, img.width() as usize, 3];
        rgb_pixels(py, [img.as_raw().as_slice()], shape)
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
            Ok(f32_bytes(py, a.as_flattened())?.into_any())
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
            let a = v.map(|x| if x.is_finite() { x as f32 } else { 0.0 });
            Ok(f32_bytes(py, &a)?.into_any())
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
        stage_times: false,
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
    m.add_class::<PyObservation>()?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    Ok(())
}
