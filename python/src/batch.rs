//! `swarmflow.Batch`: many worlds of one scenario, stepped together in
//! Rust on every core without the GIL, their states and every robot's
//! observation as `(worlds, robots, ...)` arrays.

use super::{PyScenario, ScenarioError, SimulationError, json_to_py, pool_of};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadwriteArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::Arc;
use swarmflow_run::Batch;

fn run_error(e: swarmflow_run::Error) -> PyErr {
    match e {
        swarmflow_run::Error::Input(m) => PyValueError::new_err(m),
        swarmflow_run::Error::Run(m) => SimulationError::new_err(m),
    }
}

/// `N` independent worlds of one scenario, each with its own seed.
#[pyclass(module = "swarmflow._core", name = "Batch")]
pub struct PyBatch {
    batch: Batch,
    pool: Arc<rayon::ThreadPool>,
    name: String,
}

impl PyBatch {
    fn detached<R: Send>(&mut self, py: Python<'_>, f: impl FnOnce(&mut Batch) -> R + Send) -> R {
        let (batch, pool) = (&mut self.batch, &self.pool);
        py.detach(|| pool.install(|| f(batch)))
    }

    /// `extra_velocity` as `N * A * 2` values (any float array NumPy reads
    /// as `(N, A, 2)`).
    fn extra_of(&self, extra: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        let arr = extra
            .py()
            .import("numpy")?
            .call_method1("asarray", (extra, "float64"))
            .map_err(|e| PyValueError::new_err(format!("{what}: not an array of numbers: {e}")))?;
        let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
        if shape != [w, a, 2] {
            return Err(PyValueError::new_err(format!(
                "{what}: expected shape ({w}, {a}, 2), got {shape:?}"
            )));
        }
        let arr = extra.py().import("numpy")?.call_method1("ascontiguousarray", (arr, "float64"))?;
        let view: numpy::PyReadonlyArray3<f64> = arr.extract()?;
        let flat: Vec<f64> = view
            .as_slice()
            .map_err(|_| PyValueError::new_err(format!("{what}: not contiguous")))?
            .to_vec();
        if let Some(k) = flat.iter().position(|&v| !crate::in_range(v)) {
            return Err(PyValueError::new_err(format!(
                "{what}: world {}, robot {}: not finite, or more than {:e} in magnitude",
                k / (2 * a.max(1)),
                (k / 2) % a.max(1),
                crate::MAX_MAGNITUDE
            )));
        }
        Ok(flat)
    }
}

/// Which worlds a `reset` names: all (`None`), a bool mask of `N`, or
/// indices.
fn worlds_of(which: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<usize>> {
    let Some(which) = which.filter(|w| !w.is_none()) else {
        return Ok((0..n).collect());
    };
    let arr = which.py().import("numpy")?.call_method1("asarray", (which,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if kind == "b" {
        let mask: Vec<bool> = arr.call_method1("reshape", (-1,))?.extract()?;
        if mask.len() != n {
            return Err(PyValueError::new_err(format!("worlds: a mask of {} for {n} worlds", mask.len())));
        }
        return Ok((0..n).filter(|&i| mask[i]).collect());
    }
    let idx: Vec<i64> = arr
        .call_method1("reshape", (-1,))?
        .extract()
        .map_err(|_| PyValueError::new_err("worlds: expected a bool mask or world indices"))?;
    idx.into_iter()
        .map(|i| {
            usize::try_from(i)
                .ok()
                .filter(|&i| i < n)
                .ok_or_else(|| PyValueError::new_err(format!("worlds: {i} is not a world (0 to {})", n - 1)))
        })
        .collect()
}

#[pymethods]
impl PyBatch {
    /// `worlds` worlds of `scenario` (a `Scenario`, a file or a built-in
    /// name), world `w` with `sim.seed = seeds[w]` (default `0 .. worlds`),
    /// on `threads` worker threads (default: every core). Each world is
    /// bit-identical to a `Simulation` of the scenario with its seed.
    #[new]
    #[pyo3(signature = (scenario, worlds, seeds=None, threads=None))]
    fn new(py: Python<'_>, scenario: &Bound<'_, PyAny>, worlds: i64, seeds: Option<Vec<i64>>, threads: Option<i64>) -> PyResult<Self> {
        let s = match scenario.extract::<PyRef<'_, PyScenario>>() {
            Ok(s) => s.scenario.clone(),
            Err(_) => {
                // A str or any os.PathLike.
                let path: std::path::PathBuf = scenario
                    .extract()
                    .map_err(|_| PyValueError::new_err("scenario: expected a Scenario or a path / built-in name"))?;
                swarmflow_scenario::load(&path.to_string_lossy(), &[]).map_err(|e| ScenarioError::new_err(e.to_string()))?
            }
        };
        if !(1..=1_000_000).contains(&worlds) {
            return Err(PyValueError::new_err(format!("worlds: {worlds}: expected 1 to 1000000")));
        }
        let seeds: Vec<u64> = match seeds {
            None => (0..worlds as u64).collect(),
            Some(v) if v.len() as i64 == worlds => v
                .into_iter()
                .map(|x| u64::try_from(x).map_err(|_| PyValueError::new_err(format!("seeds: {x} is not a seed (>= 0)"))))
                .collect::<PyResult<_>>()?,
            Some(v) => return Err(PyValueError::new_err(format!("seeds: {} seeds for {worlds} worlds", v.len()))),
        };
        let pool = pool_of(threads)?;
        let batch = py
            .detach(|| pool.install(|| Batch::new(&s, &seeds)))
            .map_err(|e| ScenarioError::new_err(e.to_string()))?;
        Ok(PyBatch {
            batch,
            pool,
            name: s.name.clone(),
        })
    }

    /// Takes `n` steps in every unfinished world, with `extra_velocity`
    /// (`(N, A, 2)`) added to every robot's command in each; `drive`
    /// (`(N, A, 2)`: each wheeled robot's own forward speed and turn rate,
    /// within its limits) replaces the tracking of the command. Ctrl-C
    /// stops it between steps (`KeyboardInterrupt`), every world at a
    /// whole step.
    #[pyo3(signature = (n=1, extra_velocity=None, drive=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        n: i64,
        extra_velocity: Option<&Bound<'_, PyAny>>,
        drive: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let n = u64::try_from(n).map_err(|_| PyValueError::new_err(format!("n: {n}: expected a count >= 0")))?;
        let extra = extra_velocity
            .filter(|e| !e.is_none())
            .map(|e| self.extra_of(e, "extra_velocity"))
            .transpose()?;
        let drive = drive.filter(|e| !e.is_none()).map(|e| self.extra_of(e, "drive")).transpose()?;
        for _ in 0..n {
            let r = self.detached(py, |b| b.step_with(1, extra.as_deref(), drive.as_deref()));
            r.map_err(run_error)?;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Which robots of each world touch a body now, `(N, A)` bool.
    fn touching<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        Array2::from_shape_vec((w, a), self.batch.touching())
            .expect("shape")
            .into_pyarray(py)
    }

    /// Which robots of each world have arrived, the current state
    /// counted, `(N, A)` bool.
    fn arrived_now<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        Array2::from_shape_vec((w, a), self.batch.arrived_now())
            .expect("shape")
            .into_pyarray(py)
    }

    /// Starts the worlds `worlds` again (all by default; a bool mask or
    /// indices), with `seeds` (one per world named; default: each its own).
    #[pyo3(signature = (worlds=None, seeds=None))]
    fn reset(&mut self, py: Python<'_>, worlds: Option<&Bound<'_, PyAny>>, seeds: Option<Vec<i64>>) -> PyResult<()> {
        let which = worlds_of(worlds, self.batch.len())?;
        let seeds: Vec<u64> = seeds
            .unwrap_or_default()
            .into_iter()
            .map(|x| u64::try_from(x).map_err(|_| PyValueError::new_err(format!("seeds: {x} is not a seed (>= 0)"))))
            .collect::<PyResult<_>>()?;
        self.detached(py, |b| b.reset(&which, &seeds)).map_err(run_error)
    }

    /// Every world's positions, `(N, A, 2)`.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        let mut flat = vec![0.0; w * a * 2];
        self.batch.positions_into(&mut flat).map_err(run_error)?;
        Ok(Array3::from_shape_vec((w, a, 2), flat).expect("shape").into_pyarray(py))
    }

    /// Fills `out` (a writable float64 `(N, A, 2)` array) with the
    /// positions, without allocating.
    fn positions_into(&self, mut out: PyReadwriteArray3<'_, f64>) -> PyResult<()> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        if out.shape() != [w, a, 2] {
            return Err(PyValueError::new_err(format!(
                "out: expected shape ({w}, {a}, 2), got {:?}",
                out.shape()
            )));
        }
        let slice = c_order(&mut out)?;
        self.batch.positions_into(slice).map_err(run_error)
    }

    /// Every world's velocities of its last step, `(N, A, 2)`.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        let mut flat = vec![0.0; w * a * 2];
        self.batch.velocities_into(&mut flat).map_err(run_error)?;
        Ok(Array3::from_shape_vec((w, a, 2), flat).expect("shape").into_pyarray(py))
    }

    /// Every robot's heading, `(N, A)`, for models that have one; `None`
    /// for points.
    #[getter]
    fn headings<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let (w, a) = (self.batch.len(), self.batch.agents());
        let mut flat = vec![0.0; w * a];
        Ok(self
            .batch
            .headings_into(&mut flat)
            .map_err(run_error)?
            .then(|| Array2::from_shape_vec((w, a), flat).expect("shape").into_pyarray(py)))
    }

    /// Each world's time, `(N,)`.
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.batch.times()).into_pyarray(py)
    }

    /// Whether each world's run is over, `(N,)`.
    #[getter]
    fn finished<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from(self.batch.finished()).into_pyarray(py)
    }

    /// Each world's seed.
    #[getter]
    fn seeds(&self) -> Vec<u64> {
        self.batch.seeds()
    }

    /// Robots per world.
    #[getter]
    fn agents(&self) -> usize {
        self.batch.agents()
    }

    /// The number of worlds.
    fn __len__(&self) -> usize {
        self.batch.len()
    }

    /// World `world`'s metrics so far (the keys of `metrics.json`; its
    /// current state taken as the last).
    fn metrics<'py>(&mut self, py: Python<'py>, world: i64) -> PyResult<Bound<'py, PyAny>> {
        let n = self.batch.len();
        let w = usize::try_from(world)
            .ok()
            .filter(|&w| w < n)
            .ok_or_else(|| PyValueError::new_err(format!("world: {world}: expected 0 to {}", n - 1)))?;
        let m = self.detached(py, |b| b.metrics(w)).map_err(run_error)?;
        let dt = self.batch.scenario().sim.map_or(1.0, |s| s.dt);
        json_to_py(py, &swarmflow_io::metrics_json(&self.name, &m, dt, 0.0))
    }

    /// Every robot's observation, `(N, A, W)` float32, built in Rust
    /// through each world's neighbour grid (`Simulation.observe`'s layout).
    #[pyo3(signature = (k=4, m=2))]
    fn observe<'py>(&mut self, py: Python<'py>, k: i64, m: i64) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (k, m) = (crate::count(k, "k")?, crate::count(m, "m")?);
        let (w, a) = (self.batch.len(), self.batch.agents());
        super::check_slots(w * a, k, m)?;
        let width = self.batch.observation_len(k, m);
        let mut flat = vec![0.0f32; w * a * width];
        self.detached(py, |b| b.observe_into(k, m, &mut flat)).map_err(run_error)?;
        Ok(Array3::from_shape_vec((w, a, width), flat).expect("shape").into_pyarray(py))
    }

    /// [`PyBatch::observe`] into `out` (a writable float32 `(N, A, W)`
    /// array), without allocating.
    #[pyo3(signature = (out, k=4, m=2))]
    fn observe_into(&mut self, py: Python<'_>, mut out: numpy::PyReadwriteArray3<'_, f32>, k: i64, m: i64) -> PyResult<()> {
        let (k, m) = (crate::count(k, "k")?, crate::count(m, "m")?);
        let (w, a) = (self.batch.len(), self.batch.agents());
        super::check_slots(w * a, k, m)?;
        let width = self.batch.observation_len(k, m);
        if out.shape() != [w, a, width] {
            return Err(PyValueError::new_err(format!(
                "out: expected shape ({w}, {a}, {width}), got {:?}",
                out.shape()
            )));
        }
        let slice = c_order(&mut out)?;
        self.detached(py, |b| b.observe_into(k, m, slice)).map_err(run_error)
    }

    /// Values per robot of `observe(k, m)`.
    #[pyo3(signature = (k=4, m=2))]
    fn observation_size(&self, k: i64, m: i64) -> PyResult<usize> {
        let (k, m) = (crate::count(k, "k")?, crate::count(m, "m")?);
        super::check_slots(self.batch.len() * self.batch.agents(), k, m)?;
        Ok(self.batch.observation_len(k, m))
    }

    fn __repr__(&self) -> String {
        format!(
            "Batch({:?}: {} worlds of {} robots)",
            self.name,
            self.batch.len(),
            self.batch.agents()
        )
    }
}

/// The elements of `out` in C order (row-major, contiguous): a Fortran-
/// ordered or strided array is refused (written as a flat slice, its
/// values would land in the wrong places).
fn c_order<'a, T: numpy::Element>(out: &'a mut numpy::PyReadwriteArray3<'_, T>) -> PyResult<&'a mut [T]> {
    if !out.as_array().is_standard_layout() {
        return Err(PyValueError::new_err(
            "out: must be C-contiguous (row-major; e.g. np.zeros(shape) or np.ascontiguousarray)",
        ));
    }
    out.as_slice_mut().map_err(|_| PyValueError::new_err("out: must be C-contiguous"))
}
