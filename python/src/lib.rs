//! The native core of the `swarmflow` Python package: scenarios, fields
//! and simulations of the Rust core, with NumPy arrays in and out.
//!
//! Every number comes from the same code as the command-line tool's
//! (`swarmflow probe`, `stagnation`, `run`): the scenario crate parses and
//! builds, the core steps. The GIL is released while anything long runs
//! (the exact solve, steps, stagnation searches).

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyReadwriteArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::ops::ControlFlow;
use std::sync::{Arc, OnceLock};
use std::time::Instant;
use swarmflow::Complex64;
use swarmflow::flow::{Field, stagnation};
use swarmflow::geometry::Region;
use swarmflow::sim::{Frame, Metrics, Simulation};
use swarmflow_scenario::{Scenario, ScenarioError as RustScenarioError};

create_exception!(
    swarmflow,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be read, parsed, validated or built; the message is the command-line tool's (file, line, key)."
);
create_exception!(
    swarmflow,
    SimulationError,
    PyRuntimeError,
    "A failure while simulating (a velocity that blew up, a finished run stepped again)."
);

fn scenario_error(e: RustScenarioError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

fn sim_error(source: &str, e: swarmflow::SimError) -> PyErr {
    SimulationError::new_err(format!("{source}: {e}"))
}

/// Runs `work` without the GIL on a thread of its own while this thread
/// looks at Python's signals every 50 ms: at Ctrl-C (or any handler that
/// raises), `interrupted` is told how long ago it came, at every look
/// until `work` returns (so that it can ask `work` to stop, then to give
/// up), and the handler's exception (`KeyboardInterrupt`) is the answer,
/// whatever `work` returned. A panic in `work` is a `RuntimeError`, never a
/// panic across into Python.
fn interruptible<R: Send>(
    py: Python<'_>,
    interrupted: &(dyn Fn(std::time::Duration) + Sync),
    work: impl FnOnce() -> R + Send,
) -> PyResult<R> {
    use std::sync::mpsc::{RecvTimeoutError, channel};
    py.detach(|| {
        let (done, finished) = channel::<()>();
        std::thread::scope(|scope| {
            let handle = scope.spawn(move || {
                let r = work();
                let _ = done.send(());
                r
            });
            let mut signal: Option<(PyErr, Instant)> = None;
            while let Err(RecvTimeoutError::Timeout) = finished.recv_timeout(std::time::Duration::from_millis(50)) {
                if signal.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    signal = Some((e, Instant::now()));
                }
                if let Some((_, at)) = &signal {
                    interrupted(at.elapsed());
                }
            }
            let r = handle.join();
            match (r, signal) {
                (_, Some((e, _))) => Err(e),
                (Ok(r), None) => Ok(r),
                (Err(panic), None) => Err(PyRuntimeError::new_err(format!(
                    "internal error (please report it): {}",
                    panic
                        .downcast_ref::<String>()
                        .map(String::as_str)
                        .or_else(|| panic.downcast_ref::<&str>().copied())
                        .unwrap_or("a panic")
                ))),
            }
        })
    })
}

/// An observer that stops a run when asked (`finish`: at the state under
/// way once its velocities are in; `give_up`: the pass under way too), for
/// [`interruptible`] calls.
#[derive(Default, Clone)]
struct StopFlags {
    finish: Arc<std::sync::atomic::AtomicBool>,
    give_up: Arc<std::sync::atomic::AtomicBool>,
}

impl StopFlags {
    /// Asks the run to stop at once, and to give its pass up after a
    /// second (a pass over many millions of agents takes that long).
    fn interrupt(&self, since: std::time::Duration) {
        use std::sync::atomic::Ordering;
        self.finish.store(true, Ordering::Relaxed);
        if since >= std::time::Duration::from_secs(1) {
            self.give_up.store(true, Ordering::Relaxed);
        }
    }
}

impl swarmflow::sim::Observer for StopFlags {
    fn observe(&mut self, _: &Frame) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }

    fn stop_requested(&mut self) -> bool {
        self.finish.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn cancel(&mut self) -> swarmflow::sim::Cancel {
        swarmflow::sim::Cancel {
            finish: Some(Arc::clone(&self.finish)),
            give_up: Some(Arc::clone(&self.give_up)),
        }
    }
}

/// Anything NumPy reads as an `(N, 2)` array of numbers (float64 or not,
/// a list of pairs, any memory layout), as its two columns.
fn columns(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let py = obj.py();
    let arr = py
        .import("numpy")?
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| PyValueError::new_err(format!("{what}: not an array of numbers: {e}")))?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape.len() != 2 || shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an (N, 2) array, got shape {shape:?}"
        )));
    }
    let a: PyReadonlyArray2<f64> = arr.extract()?;
    let a = a.as_array();
    Ok((a.column(0).to_vec(), a.column(1).to_vec()))
}

/// `(N, 2)` points as complex numbers.
/// Points to evaluate the flow at: finite and within the scenario files'
/// magnitude limit, as `probe --at` holds them (past it the flow's
/// products overflow and a velocity would be NaN without a word).
fn points_of(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Complex64>> {
    let (x, y) = columns(obj, "points")?;
    if let Some(i) =
        (0..x.len()).find(|&i| !(x[i].abs() <= swarmflow_scenario::MAX_MAGNITUDE && y[i].abs() <= swarmflow_scenario::MAX_MAGNITUDE))
    {
        return Err(PyValueError::new_err(format!(
            "points: row {i} is ({}, {}): each coordinate must be finite and at most {:e} in magnitude, as `probe --at`",
            x[i],
            y[i],
            swarmflow_scenario::MAX_MAGNITUDE
        )));
    }
    Ok(x.into_iter().zip(y).map(|(x, y)| Complex64::new(x, y)).collect())
}

/// A finite time.
fn check_time(time: f64) -> PyResult<()> {
    if time.is_finite() {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!("time: {time} is not finite")))
    }
}

/// `set=`: a list of `KEY=VALUE` strings, or one string.
fn overrides_of(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    match set {
        None => Ok(Vec::new()),
        Some(v) if v.is_none() => Ok(Vec::new()),
        Some(v) => match v.extract::<String>() {
            Ok(one) => Ok(vec![one]),
            Err(_) => v
                .extract::<Vec<String>>()
                .map_err(|_| PyValueError::new_err("set: expected a list of \"KEY=VALUE\" strings (or one string)")),
        },
    }
}

fn array_n2(z: impl ExactSizeIterator<Item = (f64, f64)>) -> Array2<f64> {
    let n = z.len();
    let mut flat = Vec::with_capacity(2 * n);
    for (x, y) in z {
        flat.push(x);
        flat.push(y);
    }
    Array2::from_shape_vec((n, 2), flat).expect("two columns")
}

/// `json.loads(text)`.
fn json_to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A scenario (SCENARIO.md): read from a file or a built-in name, or from
/// TOML text, with `--set`-style overrides applied before validation.
#[pyclass(module = "swarmflow._core", name = "Scenario", frozen)]
struct PyScenario {
    scenario: Scenario,
    /// Its text, as read when it was made (a file's or a built-in's),
    /// and the name that stands for it in errors: pickling and
    /// `with_set` parse this again, never the file.
    origin: Origin,
    overrides: Vec<String>,
    field: OnceLock<Arc<Field>>,
}

#[derive(Clone)]
struct Origin {
    text: String,
    name: String,
}

impl PyScenario {
    fn build(origin: Origin, overrides: Vec<String>) -> PyResult<Self> {
        let scenario = swarmflow_scenario::parse(&origin.text, &origin.name, &overrides).map_err(scenario_error)?;
        Ok(PyScenario {
            scenario,
            origin,
            overrides,
            field: OnceLock::new(),
        })
    }

    /// The built field, once (the exact solve runs without the GIL).
    fn field_arc(&self, py: Python<'_>) -> PyResult<Arc<Field>> {
        if let Some(f) = self.field.get() {
            return Ok(Arc::clone(f));
        }
        let built = py.detach(|| self.scenario.field()).map_err(scenario_error)?;
        Ok(Arc::clone(self.field.get_or_init(|| Arc::new(built))))
    }
}

#[pymethods]
impl PyScenario {
    /// Reads a scenario file, or a built-in scenario by name
    /// (`"paper/fig10"`) when no such file exists; `set` holds
    /// `KEY=VALUE` overrides (dotted keys, as `--set` takes them).
    #[staticmethod]
    #[pyo3(signature = (path_or_builtin, set=None))]
    fn load(path_or_builtin: std::path::PathBuf, set: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let Some(path) = path_or_builtin.to_str() else {
            return Err(PyValueError::new_err(format!(
                "path_or_builtin: {}: not valid UTF-8; scenario paths must be",
                path_or_builtin.display()
            )));
        };
        let text = swarmflow_scenario::read_source(path).map_err(scenario_error)?;
        PyScenario::build(
            Origin {
                text,
                name: path.to_string(),
            },
            overrides_of(set)?,
        )
    }

    /// Parses scenario TOML text; `name` stands for the file in errors.
    #[staticmethod]
    #[pyo3(signature = (text, set=None, name="<string>"))]
    fn from_toml(text: &str, set: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Self> {
        PyScenario::build(
            Origin {
                text: text.to_string(),
                name: name.to_string(),
            },
            overrides_of(set)?,
        )
    }

    /// The same scenario with more overrides (applied after this one's).
    fn with_set(&self, set: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mut all = self.overrides.clone();
        all.extend(overrides_of(Some(set))?);
        PyScenario::build(self.origin.clone(), all)
    }

    /// The scenario's `name`.
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.name
    }

    /// The file (or built-in name) it was read from.
    #[getter]
    fn source(&self) -> &str {
        &self.scenario.source
    }

    /// The overrides applied.
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.overrides.clone()
    }

    /// The resolved scenario as TOML, every default filled in (what `run`
    /// writes as `scenario.toml`).
    fn to_toml(&self) -> PyResult<String> {
        self.scenario.to_resolved_toml(None).map_err(ScenarioError::new_err)
    }

    /// The flow field (built once and shared with simulations).
    fn field(&self, py: Python<'_>) -> PyResult<PyField> {
        Ok(PyField {
            field: self.field_arc(py)?,
            region: self.scenario.region(),
        })
    }

    /// The agents' starting positions, `(N, 2)`.
    fn starts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = self.scenario.starts().map_err(scenario_error)?;
        Ok(array_n2(s.iter().map(|z| (z.re, z.im))).into_pyarray(py))
    }

    /// The obstacles, `(K, 4)`: centre x, centre y (at `t = 0` for a
    /// moving one; `Simulation.obstacles()` gives them where they are),
    /// flow radius `a`, body radius.
    fn obstacles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let o = self.scenario.obstacle_list();
        let flat: Vec<f64> = o.iter().flat_map(|o| [o.center.re, o.center.im, o.radius, o.body]).collect();
        Array2::from_shape_vec((o.len(), 4), flat).expect("four columns").into_pyarray(py)
    }

    /// The sinks, `(S, 4)`: x, y, strength, capture radius.
    fn sinks<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let s = &self.scenario.flow.sinks;
        let flat: Vec<f64> = s.iter().flat_map(|s| [s.at.re, s.at.im, s.strength, s.capture]).collect();
        Array2::from_shape_vec((s.len(), 4), flat).expect("four columns").into_pyarray(py)
    }

    /// The uniform flow as `(speed, angle in degrees)`, or `None`.
    #[getter]
    fn uniform(&self) -> Option<(f64, f64)> {
        self.scenario.flow.uniform.map(|u| (u.speed, u.angle_degrees))
    }

    /// The goal line's offset `X` along the flow direction, or `None`.
    #[getter]
    fn goal_x(&self) -> Option<f64> {
        self.scenario.goal
    }

    /// The plot region `((xmin, ymin), (xmax, ymax))`.
    #[getter]
    fn region(&self) -> ((f64, f64), (f64, f64)) {
        let r = self.scenario.region();
        ((r.min.re, r.min.im), (r.max.re, r.max.im))
    }

    /// `[sim] dt`, or `None` without a `[sim]` table.
    #[getter]
    fn dt(&self) -> Option<f64> {
        self.scenario.sim.map(|s| s.dt)
    }

    /// `[sim] duration`, or `None`.
    #[getter]
    fn duration(&self) -> Option<f64> {
        self.scenario.sim.map(|s| s.duration)
    }

    /// `[sense]` as a dict (`delay` in seconds, `dropout`,
    /// `position_noise`, `actuation_noise`), or `None` without one.
    #[getter]
    fn sense<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(f) = &self.scenario.sense else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("delay", f.delay)?;
        d.set_item("delay_steps", f.spec.delay_steps)?;
        d.set_item("dropout", f.spec.dropout)?;
        d.set_item("position_noise", f.spec.position_noise)?;
        d.set_item("actuation_noise", f.spec.actuation_noise)?;
        Ok(Some(d))
    }

    /// `[robot]` as a dict (`model`, `tracking`, the limits (`inf` when
    /// unlimited), gains), or `None` without one.
    #[getter]
    fn robot<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(r) = &self.scenario.robot else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("model", r.model.name())?;
        match r.tracking {
            swarmflow::sim::Tracking::Heading => d.set_item("tracking", "heading")?,
            swarmflow::sim::Tracking::LookAhead(l) => {
                d.set_item("tracking", "look-ahead")?;
                d.set_item("look_ahead", l)?;
            }
        }
        d.set_item("max_speed", r.max_speed)?;
        d.set_item("max_turn_rate", r.max_turn_rate)?;
        d.set_item("max_accel", r.max_accel)?;
        d.set_item("wheelbase", r.wheelbase)?;
        d.set_item("wheel_speed", r.wheel_speed)?;
        d.set_item("k_heading", r.k_heading)?;
        d.set_item("k_velocity", r.k_velocity)?;
        Ok(Some(d))
    }

    /// `[swarm] sensor_range` (`inf` when unlimited), or `None` without a swarm.
    #[getter]
    fn sensor_range(&self) -> Option<f64> {
        self.scenario.swarm.map(|s| s.sensor_range)
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?} from {:?})", self.scenario.name, self.scenario.source)
    }

    /// Pickling (for multiprocessing and Dask): the text it was made from
    /// (a file's as it was read, not the file again), its name and its
    /// overrides, so that an unpickled scenario is this one wherever it is
    /// unpickled and whatever happened to the file since.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let class = py.get_type::<PyScenario>();
        Ok((
            class.getattr("from_toml")?,
            (self.origin.text.clone(), self.overrides.clone(), self.origin.name.clone())
                .into_pyobject(py)?
                .into_any(),
        ))
    }
}

/// Stagnation points and whether each is on a body.
type Stagnation<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>);

/// A built flow field: velocity, stream function and potential at points,
/// and its stagnation points.
#[pyclass(module = "swarmflow._core", name = "Field", frozen)]
struct PyField {
    field: Arc<Field>,
    region: Region,
}

impl PyField {
    /// The field at `time`: moving bodies placed (and the exact flow solved
    /// for them) there, refused where `probe --time` refuses it (a body
    /// past 1e99, bodies that would overlap then).
    fn at(&self, py: Python<'_>, time: f64) -> PyResult<Arc<Field>> {
        check_time(time)?;
        if !self.field.is_moving() {
            return Ok(Arc::clone(&self.field));
        }
        let f = &self.field;
        py.detach(|| swarmflow_run::figure::field_at(f, time, "time"))
            .map(Arc::new)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

#[pymethods]
impl PyField {
    /// The velocity `(u, v)` at each of the `(N, 2)` points at `time`
    /// (non-finite at a singularity: a sink, an obstacle centre). Inside a
    /// flow cylinder the numbers are the image field's, not a flow: a
    /// `RuntimeWarning` says how many points lie there (`inside` says
    /// which).
    #[pyo3(signature = (points, time=0.0))]
    fn velocity<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>, time: f64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let z = points_of(points)?;
        let f = &*self.at(py, time)?;
        let (v, inside) = py.detach(|| {
            let v = z.iter().map(|&z| f.velocity(z, time)).collect::<Vec<_>>();
            (v, z.iter().filter(|&&z| f.inside_at(z, time).is_some()).count())
        });
        if inside > 0 {
            let message = format!(
                "{inside} of {} points lie inside an obstacle's flow cylinder, where the velocity is the image field's, not a flow (Field.inside says which)",
                z.len()
            );
            let message = std::ffi::CString::new(message).unwrap_or_default();
            PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(), &message, 1)?;
        }
        Ok(array_n2(v.iter().map(|v| (v.re, v.im))).into_pyarray(py))
    }

    /// For each point, the index of the obstacle whose flow cylinder holds
    /// it at `time` (moving ones where they are then), or -1 where it lies
    /// in the flow: `probe`'s `obstacle`.
    #[pyo3(signature = (points, time=0.0))]
    fn inside<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>, time: f64) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let z = points_of(points)?;
        check_time(time)?;
        let a: Array1<i64> = z.iter().map(|&z| self.field.inside_at(z, time).map_or(-1, |k| k as i64)).collect();
        Ok(a.into_pyarray(py))
    }

    /// The stream function `psi` at each point (NaN where the potential is
    /// singular: `probe` prints null there).
    #[pyo3(signature = (points, time=0.0))]
    fn psi<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>, time: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.potential(py, points, time, |w| w.im)
    }

    /// The velocity potential `phi` at each point (NaN where singular).
    #[pyo3(signature = (points, time=0.0))]
    fn phi<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>, time: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.potential(py, points, time, |w| w.re)
    }

    /// The stagnation points at `time` inside `region` (default: the
    /// scenario's plot region, as `swarmflow stagnation`): a tuple of the
    /// `(M, 2)` points and an `(M,)` bool array, `True` for those on a
    /// body's circle.
    #[pyo3(signature = (time=0.0, region=None))]
    fn stagnation<'py>(&self, py: Python<'py>, time: f64, region: Option<((f64, f64), (f64, f64))>) -> PyResult<Stagnation<'py>> {
        check_time(time)?;
        let region = match region {
            Some(((x0, y0), (x1, y1))) => {
                if !(x0 < x1 && y0 < y1 && [x0, y0, x1, y1].iter().all(|v| v.is_finite())) {
                    return Err(PyValueError::new_err(
                        "region: expected ((xmin, ymin), (xmax, ymax)) with min < max, finite",
                    ));
                }
                Region::new(Complex64::new(x0, y0), Complex64::new(x1, y1))
            }
            None => self.region,
        };
        let f = &*self.at(py, time)?;
        let pts = py.detach(|| stagnation::find(f, time, region));
        let xy = array_n2(pts.iter().map(|p| (p.z.re, p.z.im))).into_pyarray(py);
        let on: Array1<bool> = pts.iter().map(|p| p.on_boundary.is_some()).collect();
        Ok((xy, on.into_pyarray(py)))
    }

    /// Whether each point is in the flow domain at `time` (outside every
    /// flow cylinder, moving ones where they are then).
    #[pyo3(signature = (points, time=0.0))]
    fn in_domain<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>, time: f64) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let z = points_of(points)?;
        check_time(time)?;
        let t = time;
        let a: Array1<bool> = z.iter().map(|&z| self.field.in_domain_at(z, t)).collect();
        Ok(a.into_pyarray(py))
    }

    /// The method's name: `"exact"`, `"thresholded"` or `"superposed"`.
    #[getter]
    fn method(&self) -> &'static str {
        self.field.method().name()
    }
}

impl PyField {
    fn potential<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        time: f64,
        part: fn(Complex64) -> f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let z = points_of(points)?;
        let f = &*self.at(py, time)?;
        let out: Vec<f64> = py.detach(|| {
            z.iter()
                .map(|&z| {
                    let w = f.w(z, time);
                    if w.re.is_finite() && w.im.is_finite() { part(w) } else { f64::NAN }
                })
                .collect()
        });
        Ok(Array1::from(out).into_pyarray(py))
    }
}

/// The largest magnitude of a coordinate or velocity given from Python:
/// the scenario files' (the model's products must fit in `f64`).
pub(crate) const MAX_MAGNITUDE: f64 = swarmflow_scenario::MAX_MAGNITUDE;

/// Whether `v` is finite and at most [`MAX_MAGNITUDE`] in magnitude.
pub(crate) fn in_range(v: f64) -> bool {
    v.abs() <= MAX_MAGNITUDE
}

/// A count from Python (`n`, `k`, `m`): a negative one is a `ValueError`
/// that names the argument, not an `OverflowError`.
pub(crate) fn count(v: i64, what: &str) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| PyValueError::new_err(format!("{what}: {v}: expected a count >= 0")))
}

/// Refuses observation slots past the limits.
fn check_slots(n: usize, k: usize, m: usize) -> PyResult<()> {
    if k > MAX_SENSED || m > MAX_SENSED {
        return Err(PyValueError::new_err(format!(
            "k = {k} and m = {m}: at most {MAX_SENSED} slots each"
        )));
    }
    if n.saturating_mul(4 + 3 * k + 4 * m) > MAX_SENSED_VALUES {
        return Err(PyValueError::new_err(format!(
            "{n} agents with k = {k}, m = {m} slots each: more than {MAX_SENSED_VALUES} values in all"
        )));
    }
    Ok(())
}

/// The most neighbour or obstacle slots `sensing` gives each agent.
const MAX_SENSED: usize = 4096;
/// The most slots `sensing` fills in all.
const MAX_SENSED_VALUES: usize = 50_000_000;

/// A simulation of a scenario, stepped from Python.
#[pyclass(module = "swarmflow._core", name = "Simulation")]
struct PySimulation {
    sim: Simulation<Field>,
    name: String,
    source: String,
    pool: Arc<rayon::ThreadPool>,
    started: Instant,
    /// The goal's direction where the scenario has no sink (observations).
    towards: Complex64,
    /// The robots, where they have a body.
    robot: Option<swarmflow::sim::RobotSpec>,
}

impl PySimulation {
    fn in_pool<R: Send>(&mut self, py: Python<'_>, f: impl FnOnce(&mut Simulation<Field>) -> R + Send) -> R {
        let (sim, pool) = (&mut self.sim, &self.pool);
        py.detach(|| pool.install(|| f(sim)))
    }

    fn metrics_dict<'py>(&self, py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyAny>> {
        let json = swarmflow_io::metrics_json(&self.name, m, self.sim.config().dt, self.started.elapsed().as_secs_f64());
        json_to_py(py, &json)
    }

    /// An `(N, 2)` input of every agent (`what`: its argument's name),
    /// finite.
    fn extra_of(&self, extra: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let n = self.sim.len();
        let (x, y) = columns(extra, what)?;
        if x.len() != n {
            return Err(PyValueError::new_err(format!(
                "{what}: expected shape ({n}, 2), got ({}, 2)",
                x.len()
            )));
        }
        if let Some(i) = (0..n).find(|&i| !(in_range(x[i]) && in_range(y[i]))) {
            return Err(PyValueError::new_err(format!(
                "{what}: row {i} is ({}, {}): every value must be finite and at most {MAX_MAGNITUDE:e} in magnitude",
                x[i], y[i]
            )));
        }
        Ok((x, y))
    }
}

/// The worker threads of a simulation: its own pool of `threads`, or one
/// pool of every core shared by all that name none. (Running rayon's work
/// from a thread outside any pool sends every parallel loop across threads:
/// 2.5 times slower for small swarms.)
fn pool_of(threads: Option<i64>) -> PyResult<Arc<rayon::ThreadPool>> {
    static DEFAULT: OnceLock<Arc<rayon::ThreadPool>> = OnceLock::new();
    let build = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map(Arc::new)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    };
    match threads {
        None => {
            if let Some(p) = DEFAULT.get() {
                return Ok(Arc::clone(p));
            }
            let p = build(0)?;
            Ok(Arc::clone(DEFAULT.get_or_init(|| p)))
        }
        Some(t) if (1..=1024).contains(&t) => build(t as usize),
        Some(t) => Err(PyValueError::new_err(format!(
            "threads: {t}: expected 1 to 1024 (or None: every core)"
        ))),
    }
}

fn prepare(py: Python<'_>, scenario: &PyScenario) -> PyResult<Simulation<Field>> {
    let s = &scenario.scenario;
    if s.agents.is_none() {
        return Err(ScenarioError::new_err(format!(
            "{}: agents: missing: a simulation needs an [agents] table (and [sim])",
            s.source
        )));
    }
    let field = scenario.field_arc(py)?;
    let prepared = py.detach(|| s.prepare(Some(field))).map_err(scenario_error)?;
    prepared
        .simulation()
        .map_err(|e| ScenarioError::new_err(format!("{}: {e}", s.source)))
}

#[pymethods]
impl PySimulation {
    /// A simulation of `scenario` (it needs `[agents]` and `[sim]`), on
    /// `threads` worker threads (default: every core; results do not
    /// depend on it).
    #[new]
    #[pyo3(signature = (scenario, threads=None))]
    fn new(py: Python<'_>, scenario: PyRef<'_, PyScenario>, threads: Option<i64>) -> PyResult<Self> {
        let pool = pool_of(threads)?;
        let sim = prepare(py, &scenario)?;
        Ok(PySimulation {
            sim,
            name: scenario.scenario.name.clone(),
            source: scenario.scenario.source.clone(),
            pool,
            started: Instant::now(),
            towards: scenario.scenario.uniform().map_or(Complex64::new(1.0, 0.0), |u| u.direction()),
            robot: scenario.scenario.robot.clone().filter(|r| r.model != swarmflow::sim::Model::Point),
        })
    }

    /// Takes `n` steps (fewer if the run ends first; none once it has),
    /// with `extra_velocity` (an `(N, 2)` array) added to every agent's
    /// eq. 12 velocity in each of them; `None`: no extra velocity.
    /// Returns the events of the last step taken: a dict of `step`, `time`,
    /// `inside`, `first_collisions`, `arrived` (agent indices) and
    /// `min_clearance`, `min_agent_distance`, `swarm_on`; `None` if no step
    /// was taken. Ctrl-C interrupts it between steps (`KeyboardInterrupt`),
    /// leaving the simulation at the last whole step.
    #[pyo3(signature = (n=1, extra_velocity=None, drive=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        n: i64,
        extra_velocity: Option<&Bound<'py, PyAny>>,
        drive: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let n = count(n, "n")? as u64;
        if let Some(e) = self.sim.failure() {
            return Err(sim_error(&self.source, e.clone()));
        }
        let extra = extra_velocity
            .filter(|e| !e.is_none())
            .map(|e| self.extra_of(e, "extra_velocity"))
            .transpose()?;
        self.sim
            .set_extra_velocity(extra.as_ref().map(|(x, y)| (&x[..], &y[..])))
            .map_err(|e| sim_error(&self.source, e))?;
        let drive = drive.filter(|e| !e.is_none()).map(|e| self.extra_of(e, "drive")).transpose()?;
        self.sim
            .set_drive(drive.as_ref().map(|(s, w)| (&s[..], &w[..])))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        // Steps in chunks without the GIL, looking at Ctrl-C (and other
        // signals) between them: chunks grow while they take under 25 ms.
        let mut last = None;
        let mut left = n;
        let mut chunk: u64 = 1;
        let outcome: PyResult<()> = loop {
            if left == 0 || self.sim.is_finished() {
                break Ok(());
            }
            let k = chunk.min(left);
            let started = Instant::now();
            let r = self.in_pool(py, |sim| {
                let mut last = None;
                for _ in 0..k {
                    if sim.is_finished() {
                        break;
                    }
                    last = Some(sim.step()?);
                }
                Ok::<_, swarmflow::SimError>(last)
            });
            match r {
                Ok(ev) => last = ev.or(last),
                Err(e) => break Err(sim_error(&self.source, e)),
            }
            left -= k;
            if let Err(e) = py.check_signals() {
                break Err(e);
            }
            if started.elapsed() < std::time::Duration::from_millis(25) {
                chunk = chunk.saturating_mul(2);
            }
        };
        self.sim.set_extra_velocity(None).ok();
        self.sim.set_drive(None).ok();
        outcome?;
        let Some(ev) = last else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("step", ev.step)?;
        d.set_item("time", ev.time)?;
        d.set_item("inside", ev.inside)?;
        d.set_item("first_collisions", ev.first_collisions)?;
        d.set_item("arrived", ev.arrived)?;
        d.set_item("min_clearance", ev.min_clearance)?;
        d.set_item("min_agent_distance", ev.min_agent_distance)?;
        d.set_item("swarm_on", ev.swarm_on)?;
        Ok(Some(d))
    }

    /// The positions of the current state, `(N, 2)` (a copy).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (x, y) = self.sim.positions();
        array_n2(x.iter().copied().zip(y.iter().copied())).into_pyarray(py)
    }

    /// Fills `out`, a writable `(N, 2)` float64 array, with the positions
    /// (no allocation: for reading them every step).
    fn positions_into(&self, mut out: PyReadwriteArray2<'_, f64>) -> PyResult<()> {
        let (x, y) = self.sim.positions();
        let mut a = out.as_array_mut();
        if a.shape() != [x.len(), 2] {
            return Err(PyValueError::new_err(format!(
                "out: expected shape ({}, 2), got {:?}",
                x.len(),
                a.shape()
            )));
        }
        for (i, mut row) in a.rows_mut().into_iter().enumerate() {
            row[0] = x[i];
            row[1] = y[i];
        }
        Ok(())
    }

    /// Moves the agents to `positions` (`(N, 2)`, finite) before the next step.
    #[setter]
    fn set_positions(&mut self, positions: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.sim.len();
        let (x, y) = columns(positions, "positions")?;
        if x.len() != n {
            return Err(PyValueError::new_err(format!(
                "positions: expected shape ({n}, 2), got ({}, 2)",
                x.len()
            )));
        }
        self.sim.set_positions(&x, &y).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Each robot's heading in `(-pi, pi]`, `(N,)`, for the models that
    /// have one (`"unicycle"`, `"diff-drive"`: `theta`; the double
    /// integrator: `arg q`); `None` for points.
    #[getter]
    fn headings<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.sim.headings().map(|h| Array1::from(h).into_pyarray(py))
    }

    /// Sets each robot's heading (radians, finite) before the next step
    /// (`"unicycle"` and `"diff-drive"`).
    #[setter]
    fn set_headings(&mut self, headings: &Bound<'_, PyAny>) -> PyResult<()> {
        let py = headings.py();
        let arr = py
            .import("numpy")?
            .call_method1("asarray", (headings, "float64"))
            .map_err(|e| PyValueError::new_err(format!("headings: not an array of numbers: {e}")))?;
        let h: Vec<f64> = arr.call_method0("ravel")?.extract()?;
        let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
        if shape.len() != 1 || h.len() != self.sim.len() {
            return Err(PyValueError::new_err(format!(
                "headings: expected shape ({},), got {shape:?}",
                self.sim.len()
            )));
        }
        self.sim.set_headings(&h).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The double integrator's velocities `q`, `(N, 2)`; `None` for the
    /// other models (whose body velocity is `velocities`).
    #[getter]
    fn body_velocities<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        let s = self.sim.state();
        (!s.qx.is_empty()).then(|| array_n2(s.qx.iter().copied().zip(s.qy.iter().copied())).into_pyarray(py))
    }

    /// Sets the double integrator's velocities `q` (`(N, 2)`, finite)
    /// before the next step.
    #[setter]
    fn set_body_velocities(&mut self, q: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.sim.len();
        let (x, y) = columns(q, "body_velocities")?;
        if x.len() != n {
            return Err(PyValueError::new_err(format!(
                "body_velocities: expected shape ({n}, 2), got ({}, 2)",
                x.len()
            )));
        }
        self.sim
            .set_body_velocities(&x, &y)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The sensing in force as a dict (`delay_steps`, `dropout`,
    /// `position_noise`, `actuation_noise`), or `None`: exact and instant.
    #[getter]
    fn sensing_spec<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(f) = self.sim.sensing() else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("delay_steps", f.delay_steps)?;
        d.set_item("dropout", f.dropout)?;
        d.set_item("position_noise", f.position_noise)?;
        d.set_item("actuation_noise", f.actuation_noise)?;
        Ok(Some(d))
    }

    /// Which robots touch a body now (inside or on its surface), `(N,)`.
    fn touching<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from(self.sim.touching()).into_pyarray(py)
    }

    /// Which robots have arrived, the current state counted (inside a
    /// capture radius or past the goal line now, or arrived before), `(N,)`.
    fn arrived_now<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from(self.sim.arrived_now()).into_pyarray(py)
    }

    /// The robot's limits `(max_speed, max_turn_rate)` (infinite where
    /// unlimited; `None` for points).
    #[getter]
    fn robot_limits(&self) -> Option<(f64, f64)> {
        self.robot.as_ref().map(|r| (r.max_speed, r.max_turn_rate))
    }

    /// The robot model's name (`"point"`, `"unicycle"`, `"diff-drive"`,
    /// `"double-integrator"`).
    #[getter]
    fn robot_model(&self) -> &'static str {
        self.sim.dynamics().name()
    }

    /// The velocities of the last step taken, `(N, 2)` (the body velocity:
    /// eq. 12 plus the extra velocity for points; RK4's average); zeros
    /// before the first step.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (x, y) = self.sim.velocities();
        array_n2(x.iter().copied().zip(y.iter().copied())).into_pyarray(py)
    }

    /// The current state's time `t_n = n dt`.
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    /// The current state's step index `n`.
    #[getter]
    fn step_index(&self) -> u64 {
        self.sim.step_index()
    }

    /// The run's number of steps, `ceil(duration / dt - 1e-9)`.
    #[getter]
    fn steps(&self) -> u64 {
        self.sim.config().steps
    }

    /// `[sim] dt`.
    #[getter]
    fn dt(&self) -> f64 {
        self.sim.config().dt
    }

    /// The number of agents.
    fn __len__(&self) -> usize {
        self.sim.len()
    }

    /// Whether every step has been taken (or the run was ended).
    #[getter]
    fn finished(&self) -> bool {
        self.sim.is_finished()
    }

    /// The obstacles where they are at the current state, `(K, 6)`:
    /// centre x, centre y, flow radius `a`, body radius, and the body's
    /// velocity vx, vy (zero for fixed obstacles).
    fn obstacles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let t = self.sim.time();
        let o = &self.sim.world().obstacles;
        let flat: Vec<f64> = o
            .iter()
            .flat_map(|o| {
                let (b, v) = (o.center_at(t), o.velocity_at(t));
                [b.re, b.im, o.radius, o.body, v.re, v.im]
            })
            .collect();
        Array2::from_shape_vec((o.len(), 6), flat).expect("six columns").into_pyarray(py)
    }

    /// Which agents are frozen (captured by a sink), `(N,)` bool.
    #[getter]
    fn frozen<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from(self.sim.frozen().to_vec()).into_pyarray(py)
    }

    /// Which agents have arrived (sink capture or goal line), `(N,)` bool.
    #[getter]
    fn arrived<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let a: Array1<bool> = self.sim.arrival_steps().iter().map(Option::is_some).collect();
        a.into_pyarray(py)
    }

    /// Which agents have been inside a body at some state, `(N,)` bool.
    #[getter]
    fn collided<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from(self.sim.collided()).into_pyarray(py)
    }

    /// The metrics so far, as a dict with the keys of `metrics.json`; the
    /// current state counts as the last (`complete` once every step was
    /// taken). Stepping can go on afterwards.
    fn metrics<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.in_pool(py, |sim| sim.metrics()).map_err(|e| sim_error(&self.source, e))?;
        self.metrics_dict(py, &m)
    }

    /// For each agent, what it senses: the `k` nearest neighbours it
    /// follows (in sensor range, in view, in sight, as the swarm's laws
    /// say, and as it senses them: `[sense]`'s delay, dropout and noise;
    /// offsets `(K, 2)` and a mask) and the `m` nearest obstacles (offset
    /// of the centre and flow radius `(M, 3)`, and a mask). A dict of
    /// `neighbors (N, k, 2)`, `neighbor_mask (N, k)`, `obstacles
    /// (N, m, 3)`, `obstacle_mask (N, m)`, `flow (N, 2)`. Through the
    /// neighbour grid (what `observe` packs into one array).
    #[pyo3(signature = (k=4, m=2))]
    fn sensing<'py>(&mut self, py: Python<'py>, k: i64, m: i64) -> PyResult<Bound<'py, PyDict>> {
        let (k, m) = (count(k, "k")?, count(m, "m")?);
        let n = self.sim.len();
        check_slots(n, k, m)?;
        let shape = self.sim.observation_shape(k, m);
        let width = shape.len();
        let mut flat = vec![0.0f64; n * width];
        let towards = self.towards;
        self.in_pool(py, |sim| sim.observe_into(k, m, towards, &mut flat))
            .map_err(|e| sim_error(&self.source, e))?;
        let mut nb = Array3::<f64>::zeros((n, k, 2));
        let mut nb_mask = Array2::<bool>::from_elem((n, k), false);
        let mut ob = Array3::<f64>::zeros((n, m, 3));
        let mut ob_mask = Array2::<bool>::from_elem((n, m), false);
        let mut flow = Array2::<f64>::zeros((n, 2));
        for i in 0..n {
            let row = &flat[i * width..(i + 1) * width];
            flow[[i, 0]] = row[0];
            flow[[i, 1]] = row[1];
            for j in 0..k {
                nb[[i, j, 0]] = row[4 + 2 * j];
                nb[[i, j, 1]] = row[4 + 2 * j + 1];
                nb_mask[[i, j]] = row[4 + 2 * k + j] > 0.5;
            }
            let o = 4 + 3 * k;
            for j in 0..m {
                for c in 0..3 {
                    ob[[i, j, c]] = row[o + 3 * j + c];
                }
                ob_mask[[i, j]] = row[o + 3 * m + j] > 0.5;
            }
        }
        let d = PyDict::new(py);
        d.set_item("neighbors", nb.into_pyarray(py))?;
        d.set_item("neighbor_mask", nb_mask.into_pyarray(py))?;
        d.set_item("obstacles", ob.into_pyarray(py))?;
        d.set_item("obstacle_mask", ob_mask.into_pyarray(py))?;
        d.set_item("flow", flow.into_pyarray(py))?;
        Ok(d)
    }

    /// Every robot's observation, `(N, W)` float32: the flow at it (2),
    /// the direction to its goal (2), the `k` nearest neighbours it
    /// follows as it senses them (`2k` offsets, then a `k` mask), the `m`
    /// nearest obstacles (`3m`: offset of the centre and flow radius, then
    /// an `m` mask), and `cos, sin` of its heading (2) for robots that have
    /// one. The PettingZoo and vector environments observe this.
    #[pyo3(signature = (k=4, m=2))]
    fn observe<'py>(&mut self, py: Python<'py>, k: i64, m: i64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (k, m) = (count(k, "k")?, count(m, "m")?);
        let n = self.sim.len();
        check_slots(n, k, m)?;
        let width = self.sim.observation_shape(k, m).len();
        let mut flat = vec![0.0f32; n * width];
        let towards = self.towards;
        self.in_pool(py, |sim| sim.observe_into(k, m, towards, &mut flat))
            .map_err(|e| sim_error(&self.source, e))?;
        Ok(Array2::from_shape_vec((n, width), flat).expect("n rows").into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation({:?}: {} agents, step {} of {})",
            self.name,
            self.sim.len(),
            self.sim.step_index(),
            self.sim.config().steps
        )
    }
}

/// Runs `scenario` from start to end, as `swarmflow run` does, and returns
/// `(metrics, trajectory)`: the metrics dict (the keys of `metrics.json`)
/// and a dict of the recorded frames (`t` of shape `(F,)`, `positions`
/// and `velocities` of shape `(F, N, 2)`: the rows of `trajectory.csv`).
#[pyfunction]
#[pyo3(signature = (scenario, threads=None))]
fn run<'py>(py: Python<'py>, scenario: PyRef<'_, PyScenario>, threads: Option<i64>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    let pool = pool_of(threads)?;
    let s = &scenario.scenario;
    if s.agents.is_none() {
        return Err(ScenarioError::new_err(format!(
            "{}: agents: missing: a run needs an [agents] table (and [sim])",
            s.source
        )));
    }
    let field = scenario.field_arc(py)?;
    let every = s.sim.map_or(1, |x| x.record_every);
    let mut t = Vec::new();
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    let mut headings = Vec::new();
    let mut n = 0;
    let mut record = |f: &Frame| {
        // A state observed again as the last was recorded the first time.
        let written = f.repeated && f.step.is_multiple_of(every);
        if (f.step.is_multiple_of(every) || f.last) && !written {
            t.push(f.time);
            n = f.x.len();
            for i in 0..f.x.len() {
                pos.extend([f.x[i], f.y[i]]);
                vel.extend([f.vx[i], f.vy[i]]);
            }
            if let Some(h) = f.heading {
                headings.extend_from_slice(h);
            }
        }
        ControlFlow::Continue(())
    };
    let stop = StopFlags::default();
    let mut watch = swarmflow::sim::Both(&mut record, stop.clone());
    let outcome = interruptible(py, &|since| stop.interrupt(since), || {
        pool.install(|| swarmflow_run::simulate(s, &field, None, &mut watch))
    })?;
    let outcome = outcome.map_err(|e| match e {
        swarmflow_run::Error::Input(m) => ScenarioError::new_err(m),
        swarmflow_run::Error::Run(m) => SimulationError::new_err(m),
    })?;
    let frames = t.len();
    let json = swarmflow_io::metrics_json(&s.name, &outcome.metrics, s.sim.map_or(1.0, |x| x.dt), outcome.wall_seconds);
    let traj = PyDict::new(py);
    traj.set_item("t", Array1::from(t).into_pyarray(py))?;
    let shape = |v: Vec<f64>| Array3::from_shape_vec((frames, n, 2), v).map_err(|e| PyRuntimeError::new_err(e.to_string()));
    traj.set_item("positions", shape(pos)?.into_pyarray(py))?;
    traj.set_item("velocities", shape(vel)?.into_pyarray(py))?;
    if !headings.is_empty() {
        let h = Array2::from_shape_vec((frames, n), headings).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        traj.set_item("headings", h.into_pyarray(py))?;
    }
    Ok((json_to_py(py, &json)?, traj))
}

/// The paper's claims, checked on the built-in scenarios as `swarmflow
/// paper` checks them (no file is written): a list of dicts with the keys
/// of `summary.json`'s figures (`figure`, `scenario`, `scenarios`, `claim`,
/// `holds`, `metrics`, `files` (empty)).
#[pyfunction]
#[pyo3(signature = (threads=None))]
fn paper<'py>(py: Python<'py>, threads: Option<i64>) -> PyResult<Bound<'py, PyAny>> {
    let pool = pool_of(threads)?;
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let interrupt = |_| stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _guard = swarmflow_paper::stop_when(Arc::clone(&stop));
    let rows = interruptible(py, &interrupt, || {
        let mut runner = swarmflow_paper::Headless;
        pool.install(|| {
            let mut rows = swarmflow_paper::reproduce(&mut runner)?;
            rows.extend(swarmflow_paper::beyond(&mut runner, swarmflow_paper::ROW_SEEDS)?);
            Ok::<_, swarmflow_paper::PaperError>(rows)
        })
    })?;
    let rows = rows.map_err(|e| SimulationError::new_err(e.to_string()))?;
    json_to_py(py, &swarmflow_paper::summary_json(&rows, &[])["figures"])
}

/// The benchmarks' synthetic scenario as TOML text (what `swarmflow bench`
/// runs): `agents` agents at constant density among tiled obstacles, a
/// uniform flow, sensor range 3, `steps` steps of 0.01.
#[pyfunction]
#[pyo3(signature = (agents, connectivity="line-of-sight", method="thresholded", steps=20, seed=1))]
fn constant_density(agents: i64, connectivity: &str, method: &str, steps: i64, seed: i64) -> PyResult<String> {
    let max = swarmflow_scenario::MAX_AGENTS;
    if !(1..=max).contains(&agents) {
        return Err(PyValueError::new_err(format!("agents: {agents}: expected 1 to {max}")));
    }
    let steps = u64::try_from(steps)
        .ok()
        .filter(|&s| s >= 1 && s as f64 <= swarmflow_scenario::MAX_STEPS)
        .ok_or_else(|| PyValueError::new_err(format!("steps: {steps}: expected 1 to {:e}", swarmflow_scenario::MAX_STEPS)))?;
    let seed = u64::try_from(seed).map_err(|_| PyValueError::new_err(format!("seed: {seed}: expected a seed >= 0")))?;
    Ok(swarmflow_scenario::synthetic::constant_density(
        agents as usize,
        connectivity,
        method,
        steps,
        seed,
    ))
}

/// A sweep file (`swarmflow sweep`'s): its plan, one run, its rows.
/// `swarmflow.sweep` (Python) drives it, on a Dask cluster or not.
#[pyclass(module = "swarmflow._core", name = "Sweep", frozen)]
struct PySweep {
    sweep: swarmflow_study::Sweep,
    plan: Vec<swarmflow_study::RunSpec>,
}

impl PySweep {
    fn spec(&self, id: &str) -> PyResult<&swarmflow_study::RunSpec> {
        self.plan
            .iter()
            .find(|s| s.id == id)
            .ok_or_else(|| PyValueError::new_err(format!("{}: no run `{id}` in this sweep", self.sweep.file)))
    }
}

#[pymethods]
impl PySweep {
    /// Reads a sweep file (raises `ScenarioError` with its line and key).
    #[new]
    fn new(path: std::path::PathBuf) -> PyResult<Self> {
        let sweep = swarmflow_study::Sweep::load(&path).map_err(|e| ScenarioError::new_err(e.to_string()))?;
        let plan = sweep.plan();
        Ok(PySweep { sweep, plan })
    }

    /// The run ids, in the plan's order (as `runs.csv` lists them).
    fn ids(&self) -> Vec<String> {
        self.plan.iter().map(|s| s.id.clone()).collect()
    }

    /// The scenario the sweep runs.
    #[getter]
    fn scenario(&self) -> String {
        self.sweep.scenario.clone()
    }

    /// Runs run `id` (the GIL released) and returns its `metrics.json`
    /// as text; raises `SimulationError` if it fails.
    #[pyo3(signature = (id, threads=None))]
    fn run(&self, py: Python<'_>, id: &str, threads: Option<i64>) -> PyResult<String> {
        let spec = self.spec(id)?;
        let pool = pool_of(threads)?;
        let stop = StopFlags::default();
        let mut watch = stop.clone();
        let m = interruptible(py, &|since| stop.interrupt(since), || {
            pool.install(|| swarmflow_study::run_one_with(&self.sweep, spec, &mut watch))
        })?
        .map_err(SimulationError::new_err)?;
        Ok(serde_json::to_string(&m).unwrap_or_default())
    }

    /// The metrics of run `id` already in the output folder `out`, as
    /// text, or `None`.
    fn finished(&self, out: &str, id: &str) -> PyResult<Option<String>> {
        let spec = self.spec(id)?;
        Ok(swarmflow_study::finished(std::path::Path::new(out), &self.sweep, spec).map(|m| m.to_string()))
    }

    /// Writes why run `id` failed, `runs/<id>/error.txt` under `out` (as
    /// the CLI does; the run is run again by a later call).
    fn write_error(&self, out: &str, id: &str, message: &str) -> PyResult<()> {
        let spec = self.spec(id)?;
        swarmflow_study::write_error(std::path::Path::new(out), spec, message).map_err(|e| PyRuntimeError::new_err(format!("{out}: {e}")))
    }

    /// Writes run `id`'s folder under `out` (`run.json`, `metrics.json`).
    fn write_run(&self, out: &str, id: &str, metrics: &str) -> PyResult<()> {
        let spec = self.spec(id)?;
        let m: serde_json::Value = serde_json::from_str(metrics).map_err(|e| PyValueError::new_err(e.to_string()))?;
        swarmflow_study::write_run(std::path::Path::new(out), &self.sweep, spec, &m)
            .map_err(|e| PyRuntimeError::new_err(format!("{out}: {e}")))
    }

    /// The rows of `runs.csv` for `results` (a list of `(id, metrics
    /// text)`, in any order; put in the plan's): `(columns, rows)`, each
    /// cell a float (NaN for a missing value) or a string. With `out`, also writes
    /// `runs.csv`, `summary.csv` and their Arrow copies there.
    #[pyo3(signature = (results, out=None))]
    fn table<'py>(
        &self,
        py: Python<'py>,
        results: Vec<(String, String)>,
        out: Option<&str>,
    ) -> PyResult<(Vec<String>, Bound<'py, pyo3::types::PyList>)> {
        let mut got: Vec<(swarmflow_study::RunSpec, serde_json::Value)> = Vec::new();
        for spec in &self.plan {
            if let Some((_, m)) = results.iter().find(|(id, _)| *id == spec.id) {
                let m: serde_json::Value = serde_json::from_str(m).map_err(|e| PyValueError::new_err(e.to_string()))?;
                got.push((spec.clone(), m));
            }
        }
        let table = swarmflow_study::runs_table(&self.sweep, &got);
        if let Some(out) = out {
            let out = std::path::Path::new(out);
            let summary = swarmflow_study::summary_table(&self.sweep, &table);
            for (t, stem) in [(&table, "runs"), (&summary, "summary")] {
                let err = |e: std::io::Error| PyRuntimeError::new_err(format!("{}: {e}", out.display()));
                swarmflow_study::write_csv(t, &out.join(format!("{stem}.csv"))).map_err(err)?;
                swarmflow_study::write_arrow(t, &out.join(format!("{stem}.arrow"))).map_err(err)?;
            }
        }
        let rows = pyo3::types::PyList::empty(py);
        for r in &table.rows {
            let row = pyo3::types::PyList::empty(py);
            for c in r {
                match c {
                    swarmflow_study::Cell::Text(t) => row.append(t)?,
                    // A missing value as NaN, as pandas reads an empty field.
                    swarmflow_study::Cell::Number(v) => row.append(v.unwrap_or(f64::NAN))?,
                }
            }
            rows.append(row)?;
        }
        Ok((table.columns.clone(), rows))
    }
}

/// The built-in scenarios: a list of `(name, description)`.
#[pyfunction]
fn builtins() -> Vec<(String, String)> {
    swarmflow_scenario::builtin::SCENARIOS
        .iter()
        .map(|(n, d, _)| (n.to_string(), d.to_string()))
        .collect()
}

mod batch;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // NumPy's C API is looked up once, now: looked up on first use, a
    // Ctrl-C pending at that moment made the lookup fail inside
    // rust-numpy, which panics.
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    m.add_class::<PyScenario>()?;
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<PyField>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PySweep>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(builtins, m)?)?;
    m.add_function(wrap_pyfunction!(paper, m)?)?;
    m.add_function(wrap_pyfunction!(constant_density, m)?)?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
