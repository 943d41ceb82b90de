//! What the functions return: [`Run`] (a time integration) and [`Steady`] (the closed-form
//! steady state), each built once from the library's result, its arrays moved into NumPy
//! without copying.

use grainsort::output::Summary;
use grainsort::{Failure, Solution, SteadyState};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pythonize::pythonize;

/// A serde value as the Python object of its JSON (dicts, lists, numbers, str, None), so that
/// dicts read as the files do: pairs are lists, not tuples, and a NaN is None.
pub fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    pythonize(py, &json).map_err(PyErr::from)
}

fn dict<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Py<PyDict>> {
    Ok(to_python(py, value)?.cast_into::<PyDict>()?.unbind())
}

/// The result of `grainsort.simulate`: profiles at the kept output times, centroids,
/// progress times and the run's summary.
///
/// `x`, `c_a` and `c_b` are `len(tau) × len(z)` arrays: row k is the profile at `tau[k]`,
/// column i the cell centred at `z[i]`. Which output times keep a profile is the scene's
/// `output.profiles` ("all", "final" or "none"); the centroids are at every output time.
#[pyclass(frozen, module = "grainsort")]
pub struct Run {
    /// τ of each kept profile (1-D float64).
    #[pyo3(get)]
    tau: Py<PyArray1<f64>>,
    /// Cell centres z = y/h (1-D float64).
    #[pyo3(get)]
    z: Py<PyArray1<f64>>,
    /// X = (n_A − n_B)/(2n), `len(tau) × len(z)`.
    #[pyo3(get)]
    x: Py<PyArray2<f64>>,
    /// Volume concentration of A, as `x`.
    #[pyo3(get)]
    c_a: Py<PyArray2<f64>>,
    /// Volume concentration of B, as `x`.
    #[pyo3(get)]
    c_b: Py<PyArray2<f64>>,
    /// 1-D arrays `tau`, `z_a`, `z_b`, `progress` at every output time (NaN where progress
    /// is undefined, K = 0); empty when `output.centroids` is false.
    #[pyo3(get)]
    centroids: Py<PyDict>,
    /// {level: τ}: the first τ at which sorting progress reached each level watched.
    #[pyo3(get)]
    t_progress: Py<PyDict>,
    /// "end-time", "progress", "steady-state", or "solver-failure" for a partial run.
    #[pyo3(get)]
    stop_reason: String,
    /// The integrator's counters, as in summary.json.
    #[pyo3(get)]
    stats: Py<PyDict>,
    /// Everything summary.json holds: resolved scene, coefficients, stop reason, progress
    /// times, counters, conservation error, bounds, wall time, warnings and any failure.
    #[pyo3(get)]
    summary: Py<PyDict>,
    /// Warnings about the physics or the request, one sentence each.
    #[pyo3(get)]
    warnings: Py<PyList>,
}

impl Run {
    /// The run of `solution`; `failure` ended it early (a partial solution).
    pub fn new(py: Python<'_>, solution: Solution, failure: Option<&Failure>) -> PyResult<Run> {
        let summary = dict(py, &Summary::new(&solution, failure))?;
        let stats = dict(py, &solution.stats)?;
        let centroids = PyDict::new(py);
        let c = &solution.centroids;
        centroids.set_item("tau", c.iter().map(|r| r.tau).collect::<Vec<_>>().into_pyarray(py))?;
        centroids.set_item("z_a", c.iter().map(|r| r.z_a).collect::<Vec<_>>().into_pyarray(py))?;
        centroids.set_item("z_b", c.iter().map(|r| r.z_b).collect::<Vec<_>>().into_pyarray(py))?;
        let progress: Vec<f64> = c.iter().map(|r| r.progress.unwrap_or(f64::NAN)).collect();
        centroids.set_item("progress", progress.into_pyarray(py))?;
        let t_progress = PyDict::new(py);
        for p in &solution.progress {
            t_progress.set_item(p.level, p.tau)?;
        }
        let warnings = PyList::new(py, solution.warnings.iter().map(|w| w.to_string()))?;
        Ok(Run {
            stop_reason: solution.stop.kind().to_owned(),
            tau: solution.tau.into_pyarray(py).unbind(),
            z: solution.z.into_pyarray(py).unbind(),
            x: solution.x.into_pyarray(py).unbind(),
            c_a: solution.c_a.into_pyarray(py).unbind(),
            c_b: solution.c_b.into_pyarray(py).unbind(),
            centroids: centroids.unbind(),
            t_progress: t_progress.unbind(),
            stats,
            summary,
            warnings: warnings.unbind(),
        })
    }
}

#[pymethods]
impl Run {
    /// Tidy pandas DataFrames of the run: `profiles` (long format, one row per output time
    /// and cell: tau, z, x, c_a, c_b) and `centroids` (tau, z_a, z_b, progress).
    ///
    /// Needs pandas, which grainsort does not depend on: raises ImportError without it.
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("grainsort._pandas")?.call_method1("run_frames", (slf,))
    }

    /// `Run(stop_reason=…, tau_end=…, profiles=rows x cells)`.
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let x = self.x.bind(py);
        let tau_end = self.summary.bind(py).get_item("tau_end")?.map_or(Ok(f64::NAN), |t| t.extract::<f64>())?;
        let shape = x.shape();
        Ok(format!("Run(stop_reason='{}', tau_end={tau_end}, profiles={}x{})", self.stop_reason, shape[0], shape[1]))
    }
}

/// The result of `grainsort.steady`: the closed-form steady state
/// X∞(z) = ½ tanh(C + (K/2) ln(1 − z)) on the scene's grid, with no time integration.
#[pyclass(frozen, module = "grainsort")]
pub struct Steady {
    /// Cell centres of the scene's grid (1-D float64).
    #[pyo3(get)]
    z: Py<PyArray1<f64>>,
    /// X∞ at `z`.
    #[pyo3(get)]
    x: Py<PyArray1<f64>>,
    /// c_A at `z`.
    #[pyo3(get)]
    c_a: Py<PyArray1<f64>>,
    /// c_B at `z`.
    #[pyo3(get)]
    c_b: Py<PyArray1<f64>>,
    /// The constant C, from the continuous conservation integral.
    #[pyo3(get, name = "C")]
    constant: f64,
    /// The interface height z*, where X∞ = 0, or None when it is outside the domain.
    #[pyo3(get)]
    interface: Option<f64>,
    /// The coefficients J, G, c, H, K, P.
    #[pyo3(get)]
    coefficients: Py<PyDict>,
    /// The centroids z_a, z_b of the steady profile.
    #[pyo3(get)]
    centroids: Py<PyDict>,
    /// The resolved scene.
    #[pyo3(get)]
    scene: Py<PyDict>,
    /// Warnings about the physics, one sentence each.
    #[pyo3(get)]
    warnings: Py<PyList>,
}

impl Steady {
    /// The Python view of `steady`.
    pub fn new(py: Python<'_>, steady: SteadyState) -> PyResult<Steady> {
        Ok(Steady {
            constant: steady.constant,
            interface: steady.interface,
            coefficients: dict(py, &steady.coefficients)?,
            centroids: dict(py, &steady.centroids)?,
            scene: dict(py, &steady.scene)?,
            warnings: PyList::new(py, steady.warnings.iter().map(|w| w.to_string()))?.unbind(),
            z: steady.z.into_pyarray(py).unbind(),
            x: steady.x.into_pyarray(py).unbind(),
            c_a: steady.c_a.into_pyarray(py).unbind(),
            c_b: steady.c_b.into_pyarray(py).unbind(),
        })
    }
}

#[pymethods]
impl Steady {
    /// `Steady(C=…, interface=…)`.
    fn __repr__(&self) -> String {
        let interface = self.interface.map_or("None".to_owned(), |z| z.to_string());
        format!("Steady(C={}, interface={interface})", self.constant)
    }
}
