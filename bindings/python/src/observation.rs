//! What one control tick shows: [`Obs`], copied out of the simulation while it is locked, and
//! the Python object `pixytrack.Observation` that holds it.
//!
//! An observation is a read-only mapping with the keys of [`KEYS`] (the documented dict:
//! `obs["t"]`, `dict(obs)`, `obs.keys()`, `==` with a dict of the same items) and the same
//! values as attributes (`obs.t`). Its values become Python objects only when read, and each
//! camera's features (the nested dicts of `pixytrack extract --json`) only on the first
//! read of `cameras`: a step that builds the whole dict costs several times the simulation's
//! own tick on the kinematic plant.

use std::sync::Arc;

use pyo3::exceptions::{PyAttributeError, PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use pyo3::IntoPyObjectExt;

use pixytrack::sim::Simulation as LibSimulation;
use pixytrack::vision::Features;

/// Each camera's features at one tick (shared by the observations of ticks that read the
/// same camera frame).
pub type CameraFeatures = Arc<[Features; 3]>;

/// What one control tick shows (all that an observation and the Gymnasium arrays hold).
#[derive(Clone, PartialEq)]
pub struct Obs {
    /// Simulated time, s.
    pub t: f64,
    /// True pose: x, y (m), theta (rad).
    pub pose: [f64; 3],
    /// The estimate the next control uses: errors, mode, validity bits.
    pub estimate: Option<([f64; 3], &'static str, u8)>,
    /// Per camera the line program's features (`None` for truth sensing, and where they
    /// were not asked for).
    pub features: Option<CameraFeatures>,
    /// Per camera its main vector (x0, y0, x1, y1 in the grid), if any.
    pub main: [Option<[u8; 4]>; 3],
    /// Encoder counts, `[right, left]`.
    pub encoder: [i64; 2],
    /// Measured wheel speeds, `[right, left]`, rad/s.
    pub wheel_speed: [f64; 2],
    /// Gyro rate, rad/s.
    pub gyro: f64,
    /// Odometry x, y (m), theta (rad).
    pub odometry: [f64; 3],
    /// Route errors: s (m), cross-track (m), heading error (rad), curvature (1/m).
    pub route: [f64; 4],
    /// Route distance travelled since the start, m.
    pub progress: f64,
    /// How the run ended; `None` while it goes on.
    pub outcome: Option<&'static str>,
    /// The live outcome (`lost` once the line has been out of sight long enough, ...), for
    /// the Gymnasium environment.
    pub status: &'static str,
}

/// The features of the reading the controller uses now, shared with the last observation's
/// when they come from the same camera frame (`cache`: that frame's exposure time and its
/// features).
fn features_now(
    sim: &LibSimulation,
    cache: &mut Option<(f64, CameraFeatures)>,
) -> Option<CameraFeatures> {
    let r = sim.current_reading()?;
    let f = r.features.as_deref()?;
    match cache {
        Some((t, shared)) if t.to_bits() == r.t.to_bits() => Some(shared.clone()),
        _ => {
            let shared: CameraFeatures = Arc::new(f.clone());
            *cache = Some((r.t, shared.clone()));
            Some(shared)
        }
    }
}

/// What `sim` shows now (`running`: whether the run goes on), with each camera's features
/// if `cache` is given (as in [`features_now`]; the Gymnasium arrays need only the main
/// vectors).
pub fn observe(
    sim: &LibSimulation,
    running: bool,
    cache: Option<&mut Option<(f64, CameraFeatures)>>,
) -> Obs {
    let st = sim.plant_state();
    let route = sim.route_point().map_or([f64::NAN; 4], |n| {
        [
            n.s,
            n.cross_track,
            pixytrack::geometry::wrap_angle(n.heading - st.pose.theta),
            n.curvature,
        ]
    });
    let reading = sim.current_reading();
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
        features: cache.and_then(|c| features_now(sim, c)),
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

/// The keys of an observation, in order (the order of `dict(obs)`).
pub const KEYS: [&str; 24] = [
    "t",
    "x",
    "y",
    "theta",
    "e1",
    "e2",
    "e3",
    "mode",
    "sensors_valid",
    "cameras",
    "enc_left",
    "enc_right",
    "w_left_meas",
    "w_right_meas",
    "gyro",
    "x_odo",
    "y_odo",
    "theta_odo",
    "s",
    "cross_track",
    "heading_error",
    "curvature",
    "progress",
    "outcome",
];

/// The index of `cameras` in [`KEYS`].
const CAMERAS: usize = 9;

/// [`KEYS`] as interned Python strings (a key written as a literal in Python is the same
/// object, so most look-ups are a pointer comparison).
fn py_keys(py: Python<'_>) -> &Bound<'_, PyTuple> {
    static KEYS_PY: PyOnceLock<Py<PyTuple>> = PyOnceLock::new();
    KEYS_PY
        .get_or_init(py, || {
            PyTuple::new(py, KEYS.iter().map(|k| PyString::intern(py, k)))
                .expect("a tuple of str")
                .unbind()
        })
        .bind(py)
}

/// The index in [`KEYS`] of `key`, if it is one.
fn key_index(py: Python<'_>, key: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    let keys = py_keys(py);
    if let Some(i) = keys.iter().position(|k| k.is(key)) {
        return Ok(Some(i));
    }
    let Ok(s) = key.cast::<PyString>() else {
        return Ok(None);
    };
    let s = s.to_cow()?;
    Ok(KEYS.iter().position(|k| *k == s))
}

/// The features of one camera as `pixytrack extract --json` prints them (the same keys and
/// values as their serde form; `features_match_their_json` in the tests holds them equal),
/// built by hand with interned keys: a generic serde conversion costs several times more.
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

/// What the simulation shows at one control tick: a read-only mapping with the keys `t` (s),
/// `x`, `y` (m), `theta` (rad), `e1`, `e2` (m), `e3` (rad), `mode`, `sensors_valid`,
/// `cameras`, `enc_left`, `enc_right`, `w_left_meas`, `w_right_meas`, `gyro`, `x_odo`,
/// `y_odo`, `theta_odo`, `s`, `cross_track`, `heading_error`, `curvature`, `progress` and
/// `outcome`, each also an attribute (`obs["t"] == obs.t`). `dict(obs)` (or
/// `obs.to_dict()`) makes a dict of it; it equals a dict of the same items; it pickles as
/// that dict.
#[pyclass(name = "Observation", module = "pixytrack", frozen, mapping)]
pub struct PyObservation {
    obs: Obs,
    /// The `cameras` list, made on its first read (and then the same list each read).
    cameras: PyOnceLock<Py<PyAny>>,
}

impl PyObservation {
    /// The observation of `obs`.
    pub fn new(obs: Obs) -> Self {
        Self {
            obs,
            cameras: PyOnceLock::new(),
        }
    }

    fn cameras<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let Some(f) = &self.obs.features else {
            return Ok(py.None().into_bound(py));
        };
        let list = self.cameras.get_or_try_init(py, || {
            let cams = f
                .iter()
                .map(|c| features_py(py, c))
                .collect::<PyResult<Vec<_>>>()?;
            PyResult::Ok(PyList::new(py, cams)?.into_any().unbind())
        })?;
        Ok(list.bind(py).clone())
    }

    /// The value of the key `KEYS[i]`.
    fn value<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let o = &self.obs;
        let e = o.estimate.map_or([f64::NAN; 3], |(e, _, _)| e);
        match i {
            0 => o.t.into_bound_py_any(py),
            1..=3 => o.pose[i - 1].into_bound_py_any(py),
            4..=6 => e[i - 4].into_bound_py_any(py),
            7 => o.estimate.map(|(_, m, _)| m).into_bound_py_any(py),
            8 => o.estimate.map_or(0, |(_, _, v)| v).into_bound_py_any(py),
            CAMERAS => self.cameras(py),
            10 => o.encoder[1].into_bound_py_any(py),
            11 => o.encoder[0].into_bound_py_any(py),
            12 => o.wheel_speed[1].into_bound_py_any(py),
            13 => o.wheel_speed[0].into_bound_py_any(py),
            14 => o.gyro.into_bound_py_any(py),
            15..=17 => o.odometry[i - 15].into_bound_py_any(py),
            18..=21 => o.route[i - 18].into_bound_py_any(py),
            22 => o.progress.into_bound_py_any(py),
            _ => o.outcome.into_bound_py_any(py),
        }
    }

    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (i, k) in py_keys(py).iter().enumerate() {
            d.set_item(k, self.value(py, i)?)?;
        }
        Ok(d)
    }
}

#[pymethods]
impl PyObservation {
    fn __getitem__<'py>(
        &self,
        py: Python<'py>,
        key: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match key_index(py, key)? {
            Some(i) => self.value(py, i),
            None => Err(PyKeyError::new_err(key.clone().unbind())),
        }
    }

    fn __getattr__<'py>(
        &self,
        py: Python<'py>,
        name: &Bound<'py, PyString>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match key_index(py, name.as_any())? {
            Some(i) => self.value(py, i),
            None => Err(PyAttributeError::new_err(format!(
                "'Observation' object has no attribute {:?}; its keys: {}",
                name.to_cow()?,
                KEYS.join(", ")
            ))),
        }
    }

    fn __len__(&self) -> usize {
        KEYS.len()
    }

    fn __contains__(&self, py: Python<'_>, key: &Bound<'_, PyAny>) -> PyResult<bool> {
        Ok(key_index(py, key)?.is_some())
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(py_keys(py).try_iter()?.into_any())
    }

    /// The keys, in order (a list).
    fn keys<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, py_keys(py).iter())
    }

    /// The values, in the keys' order (a list).
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let v = (0..KEYS.len())
            .map(|i| self.value(py, i))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, v)
    }

    /// The `(key, value)` pairs, in order (a list).
    fn items<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let v = py_keys(py)
            .iter()
            .enumerate()
            .map(|(i, k)| Ok((k, self.value(py, i)?)))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, v)
    }

    /// The value of `key`, else `default`.
    #[pyo3(signature = (key, default=None))]
    fn get<'py>(
        &self,
        py: Python<'py>,
        key: &Bound<'py, PyAny>,
        default: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match key_index(py, key)? {
            Some(i) => self.value(py, i),
            None => Ok(default.unwrap_or_else(|| py.None().into_bound(py))),
        }
    }

    /// A dict of the same items (`cameras`: the same list).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.dict(py)
    }

    /// Equal to another observation or a mapping of the same items (as two dicts are).
    fn __eq__<'py>(&self, py: Python<'py>, other: &Bound<'py, PyAny>) -> PyResult<Py<PyAny>> {
        if let Ok(o) = other.cast::<PyObservation>() {
            let o = o.get();
            // Without a cameras list read (and perhaps changed) on either side, the Rust
            // values decide (the same as comparing the dicts, NaN unequal to NaN).
            let eq = if self.cameras.get(py).is_none() && o.cameras.get(py).is_none() {
                self.obs == o.obs
            } else {
                self.dict(py)?.eq(o.dict(py)?)?
            };
            return eq.into_py_any(py);
        }
        if other.cast::<PyDict>().is_ok() || other.hasattr("keys")? {
            return self.dict(py)?.eq(other)?.into_py_any(py);
        }
        Ok(py.NotImplemented())
    }

    fn __hash__(&self) -> PyResult<isize> {
        Err(PyTypeError::new_err("unhashable type: 'Observation'"))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("Observation({})", self.dict(py)?.repr()?))
    }

    /// Pickles (and copies) as the dict of its items.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let ctor = py.get_type::<PyDict>().into_any();
        Ok((ctor, (self.dict(py)?,)))
    }
}
