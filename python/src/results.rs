//! What the functions return: [`Run`] (a time integration), [`Steady`] (the closed-form
//! steady state) and [`Sensitivity`] (a run with its forward sensitivities), each built once
//! from the library's result, its arrays moved into NumPy without copying.
//!
//! Each pickles as its attributes (`__reduce__` gives `_restore(class name, attributes)`), so
//! that `multiprocessing` can return them, and the exceptions that carry them.

use grainsort::model::Evolution;
use grainsort::ndarray::{self, Axis};
use grainsort::output::SummaryFile;
use grainsort::run::Summary;
use grainsort::{Failure, Outcome, Sensitivities, Solution, SteadyState};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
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

/// What `__reduce__` gives pickle: the function that rebuilds, and its arguments.
type Reduced<'py> = (Bound<'py, PyAny>, (&'static str, Bound<'py, PyDict>));

/// The attributes of a result class as a dict and back, for pickling: every field by name.
macro_rules! attributes {
    ($class:ident { $($field:ident),+ $(,)? }) => {
        impl $class {
            /// Every field, by name.
            fn attributes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                $( d.set_item(stringify!($field), &self.$field)?; )+
                Ok(d)
            }

            /// The object whose [`Self::attributes`] are `d`.
            fn from_attributes(d: &Bound<'_, PyDict>) -> PyResult<$class> {
                let get = |name: &str| d.get_item(name)?.ok_or_else(|| PyKeyError::new_err(name.to_string()));
                Ok($class { $( $field: get(stringify!($field))?.extract()?, )+ })
            }

            /// `(_restore, (class name, attributes))`, how pickle rebuilds it.
            fn reduce<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py>> {
                let restore = py.import("grainsort._grainsort")?.getattr("_restore")?;
                Ok((restore, (stringify!($class), self.attributes(py)?)))
            }
        }
    };
}

attributes!(Run {
    tau,
    z,
    x,
    c_a,
    c_b,
    u,
    t,
    y,
    transport,
    centroids,
    t_progress,
    evolution,
    stop_reason,
    stats,
    summary,
    warnings
});
attributes!(Steady { z, x, c_a, c_b, constant, interface, coefficients, centroids, scene, warnings });
attributes!(Sensitivity {
    run,
    params,
    values,
    tau,
    z,
    dx,
    dz_a,
    dz_b,
    dprogress,
    t_progress,
    final_centroids,
    final_separation
});

/// Rebuilds a pickled Run, Steady or Sensitivity from its class name and attributes.
#[pyfunction]
pub fn _restore(py: Python<'_>, class: &str, attributes: &Bound<'_, PyDict>) -> PyResult<Py<PyAny>> {
    Ok(match class {
        "Run" => Py::new(py, Run::from_attributes(attributes)?)?.into_any(),
        "Steady" => Py::new(py, Steady::from_attributes(attributes)?)?.into_any(),
        "Sensitivity" => Py::new(py, Sensitivity::from_attributes(attributes)?)?.into_any(),
        _ => return Err(PyValueError::new_err(format!("no grainsort class {class:?} to restore"))),
    })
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
    /// Grain velocity u' in units of √(g r_AB) (docs/model.md §9), as `x`.
    #[pyo3(get)]
    u: Py<PyArray2<f64>>,
    /// Time in seconds of each kept profile, τ·√(r_AB/g) (docs/model.md §10); None unless the
    /// scene gives `[grains]`.
    #[pyo3(get)]
    t: Option<Py<PyArray1<f64>>>,
    /// Cell centres in metres above the bed, z·h; None unless the scene gives `[grains]`.
    #[pyo3(get)]
    y: Option<Py<PyArray1<f64>>>,
    /// 1-D arrays `tau`, `q_a`, `q_b`, `mean_velocity` and `distance` (NaN where not integrated)
    /// at every output time, as transport.csv; empty when `output.transport` is false.
    #[pyo3(get)]
    transport: Py<PyDict>,
    /// 1-D arrays `tau`, `z_a`, `z_b`, `progress` at every output time (NaN where progress
    /// is undefined, K = 0); empty when `output.centroids` is false.
    #[pyo3(get)]
    centroids: Py<PyDict>,
    /// {level: τ}: the first τ at which sorting progress reached each level watched.
    #[pyo3(get)]
    t_progress: Py<PyDict>,
    /// "time", or "downstream" for a run in distance x' (docs/model.md §11): then `tau`,
    /// `t_progress` and `t` are distances (x', L_p, x in m), also named `distance`,
    /// `l_progress` and `distance_m`.
    #[pyo3(get)]
    evolution: String,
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
    /// The run of an outcome, with the summary of everything it computed (its estimate and
    /// accuracy record where asked), as summary.json has it.
    pub fn of(py: Python<'_>, outcome: Outcome) -> PyResult<Run> {
        let summary = Summary::new(&outcome);
        Run::with_summary(py, outcome.solution, summary)
    }

    /// The run of `solution` alone, ended early by `failure` (a comparison run's).
    pub fn partial(py: Python<'_>, solution: Solution, failure: &Failure) -> PyResult<Run> {
        let summary = Summary::of(&solution, Some(failure));
        Run::with_summary(py, solution, summary)
    }

    fn with_summary(py: Python<'_>, solution: Solution, summary: Summary) -> PyResult<Run> {
        let summary = dict(py, &SummaryFile::new(&solution, summary))?;
        let stats = dict(py, &solution.stats)?;
        let centroids = PyDict::new(py);
        let c = &solution.centroids;
        let evolution = solution.scene.physics.evolution;
        centroids.set_item(evolution.variable(), c.iter().map(|r| r.tau).collect::<Vec<_>>().into_pyarray(py))?;
        centroids.set_item("z_a", c.iter().map(|r| r.z_a).collect::<Vec<_>>().into_pyarray(py))?;
        centroids.set_item("z_b", c.iter().map(|r| r.z_b).collect::<Vec<_>>().into_pyarray(py))?;
        let progress: Vec<f64> = c.iter().map(|r| r.progress.unwrap_or(f64::NAN)).collect();
        centroids.set_item("progress", progress.into_pyarray(py))?;
        let grains = solution.scene.physics.grains;
        if let Some(g) = grains {
            let si: Vec<f64> = c.iter().map(|r| r.tau * evolution.scale(&g)).collect();
            centroids.set_item(evolution.physical(), si.into_pyarray(py))?;
        }
        let seconds = grains.map(|g| solution.tau.mapv(|tau| tau * evolution.scale(&g)).into_pyarray(py).unbind());
        let metres = grains.map(|g| solution.z.mapv(|z| z * g.depth).into_pyarray(py).unbind());
        let t_progress = PyDict::new(py);
        for p in &solution.progress {
            t_progress.set_item(p.level, p.tau)?;
        }
        let warnings = PyList::new(py, solution.warnings.iter().map(|w| w.to_string()))?;
        let u = solution.velocity_profiles();
        let transport = PyDict::new(py);
        let t = &solution.transport;
        transport.set_item(evolution.variable(), t.iter().map(|r| r.tau).collect::<Vec<_>>().into_pyarray(py))?;
        transport.set_item("q_a", t.iter().map(|r| r.q_a).collect::<Vec<_>>().into_pyarray(py))?;
        transport.set_item("q_b", t.iter().map(|r| r.q_b).collect::<Vec<_>>().into_pyarray(py))?;
        transport.set_item("mean_velocity", t.iter().map(|r| r.mean_velocity).collect::<Vec<_>>().into_pyarray(py))?;
        if solution.scene.physics.distance_integrated() {
            let distance: Vec<f64> = t.iter().map(|r| r.distance.unwrap_or(f64::NAN)).collect();
            transport.set_item("distance", distance.into_pyarray(py))?;
        }
        Ok(Run {
            u: u.into_pyarray(py).unbind(),
            t: seconds,
            y: metres,
            transport: transport.unbind(),
            evolution: match evolution {
                Evolution::Time => "time",
                Evolution::Downstream => "downstream",
            }
            .to_owned(),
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
    /// Downstream, the distance x' of each kept profile (`tau`); None for a run in time.
    #[getter]
    fn distance(&self, py: Python<'_>) -> Option<Py<PyArray1<f64>>> {
        (self.evolution == "downstream").then(|| self.tau.clone_ref(py))
    }

    /// Downstream, {level: L_p}: the sorting length of each level reached (`t_progress`);
    /// None for a run in time.
    #[getter]
    fn l_progress(&self, py: Python<'_>) -> Option<Py<PyDict>> {
        (self.evolution == "downstream").then(|| self.t_progress.clone_ref(py))
    }

    /// Downstream with `[grains]`, the distance in metres of each kept profile (`t`); else None.
    #[getter]
    fn distance_m(&self, py: Python<'_>) -> Option<Py<PyArray1<f64>>> {
        self.t.as_ref().filter(|_| self.evolution == "downstream").map(|t| t.clone_ref(py))
    }

    /// Tidy pandas DataFrames of the run: `profiles` (long format, one row per output time
    /// and cell: tau, z, x, c_a, c_b) and `centroids` (tau, z_a, z_b, progress).
    ///
    /// Needs pandas, which grainsort does not depend on: raises ImportError without it.
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("grainsort._pandas")?.call_method1("run_frames", (slf,))
    }

    /// Pickles as its attributes.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py>> {
        self.reduce(py)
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
    /// Pickles as its attributes.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py>> {
        self.reduce(py)
    }

    /// `Steady(C=…, interface=…)`.
    fn __repr__(&self) -> String {
        let interface = self.interface.map_or("None".to_owned(), |z| z.to_string());
        format!("Steady(C={}, interface={interface})", self.constant)
    }
}

/// The result of `grainsort.sensitivity`: the run and the forward sensitivities of its
/// results with respect to the parameters `params`.
///
/// The dicts hold what sensitivity.json holds, `{param: {"derivative": dQ/dθ, "elasticity":
/// ∂ln Q/∂ln θ}}` per quantity Q, the elasticity None where θ = 0 or Q = 0.
#[pyclass(frozen, module = "grainsort")]
pub struct Sensitivity {
    /// The run itself, as `grainsort.simulate` gives it.
    #[pyo3(get)]
    run: Py<Run>,
    /// The parameters θ_j (scene keys), in the order of every per-parameter axis.
    #[pyo3(get)]
    params: Py<PyList>,
    /// Their values θ_j (1-D float64).
    #[pyo3(get)]
    values: Py<PyArray1<f64>>,
    /// The output times of the sensitivities, the stop included (1-D float64).
    #[pyo3(get)]
    tau: Py<PyArray1<f64>>,
    /// Cell centres z = y/h (1-D float64).
    #[pyo3(get)]
    z: Py<PyArray1<f64>>,
    /// ∂X/∂θ_j: `len(params) × len(tau) × len(z)`.
    #[pyo3(get)]
    dx: Py<PyArray3<f64>>,
    /// dz_A/dθ_j at each output time: `len(tau) × len(params)`.
    #[pyo3(get)]
    dz_a: Py<PyArray2<f64>>,
    /// dz_B/dθ_j, as `dz_a`.
    #[pyo3(get)]
    dz_b: Py<PyArray2<f64>>,
    /// dp/dθ_j of sorting progress (total: z_A(0) and z_A(∞) move with θ), as `dz_a`; None
    /// when nothing sorts.
    #[pyo3(get)]
    dprogress: Option<Py<PyArray2<f64>>>,
    /// {level: {param: {"derivative", "elasticity"}}} of each progress time t_p reached.
    #[pyo3(get)]
    t_progress: Py<PyDict>,
    /// {"z_a": {param: …}, "z_b": {param: …}}: the centroids at the stop.
    #[pyo3(get)]
    final_centroids: Py<PyDict>,
    /// {param: …}: z_A − z_B at the stop.
    #[pyo3(get)]
    final_separation: Py<PyDict>,
}

impl Sensitivity {
    /// The Python view of `sens`.
    pub fn new(py: Python<'_>, solution: Solution, sens: Sensitivities) -> PyResult<Sensitivity> {
        let summary = Summary::of(&solution, None);
        let t_progress = PyDict::new(py);
        for p in &sens.t_progress {
            t_progress.set_item(p.level, to_python(py, &sens.by_param(&p.tau))?)?;
        }
        let final_centroids = PyDict::new(py);
        final_centroids.set_item("z_a", to_python(py, &sens.by_param(&sens.final_z_a))?)?;
        final_centroids.set_item("z_b", to_python(py, &sens.by_param(&sens.final_z_b))?)?;
        let final_separation = dict(py, &sens.by_param(&sens.final_separation))?;
        let views: Vec<_> = sens.dx.iter().map(|d| d.view()).collect();
        let dx = ndarray::stack(Axis(0), &views).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(Sensitivity {
            params: PyList::new(py, sens.params.iter().map(|p| p.key()))?.unbind(),
            values: sens.values.into_pyarray(py).unbind(),
            tau: sens.tau.into_pyarray(py).unbind(),
            z: solution.z.clone().into_pyarray(py).unbind(),
            dx: dx.into_pyarray(py).unbind(),
            dz_a: sens.dz_a.into_pyarray(py).unbind(),
            dz_b: sens.dz_b.into_pyarray(py).unbind(),
            dprogress: sens.dprogress.map(|d| d.into_pyarray(py).unbind()),
            t_progress: t_progress.unbind(),
            final_centroids: final_centroids.unbind(),
            final_separation,
            run: Py::new(py, Run::with_summary(py, solution, summary)?)?,
        })
    }
}

#[pymethods]
impl Sensitivity {
    /// Pickles as its attributes.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py>> {
        self.reduce(py)
    }

    /// `Sensitivity(params=[…], tau_end=…)`.
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let tau = self.tau.bind(py).readonly();
        let tau_end = tau.as_slice()?.last().copied().unwrap_or(f64::NAN);
        Ok(format!("Sensitivity(params={}, tau_end={tau_end})", self.params.bind(py).repr()?))
    }
}
