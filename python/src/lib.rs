//! `grainsort._grainsort`, the compiled part of the `grainsort` Python package: `simulate`,
//! `steady`, `sweep` and `sensitivity` over the library, with NumPy arrays, the GIL released
//! during every solve, Ctrl-C honoured, and the library's errors as Python exceptions.

mod convert;
mod release;
mod results;

use convert::Refused;
use grainsort::fit::{FitError, FitOptions, FitProblem};
use grainsort::sweep::{run_with, Record, Sweep, SweepError};
use grainsort::verify::{Refined, VerifyError};
use grainsort::{sensitivity_with, simulate_with, steady_state, Error, Parameter, Scene};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use release::{released, Interrupt};
use results::{to_python, Run, Sensitivity, Steady};

create_exception!(
    grainsort,
    SceneError,
    PyValueError,
    "A scene, its overrides or a sweep was refused: the one-line message names the field and its allowed range."
);
create_exception!(
    grainsort,
    SolverError,
    PyRuntimeError,
    "The integrator failed. `run` holds everything computed up to the failure (a Run whose `tau[-1]` is `tau`), \
     `flag` is the readable flag (e.g. CV_TOO_MUCH_WORK), `kind` its kind (e.g. step-budget), `code` SUNDIALS' \
     numeric flag or None, `tau` the time reached and `step` the step size being attempted."
);

create_exception!(
    grainsort,
    AccuracyError,
    PyRuntimeError,
    "A scene's `accuracy` could not be reached within the refinement's limits: `run` holds the last run, with \
     its `summary['error_estimate']` and `summary['accuracy']` (what was tried)."
);

fn refused(e: Refused) -> PyErr {
    match e {
        Refused::Scene(e) => SceneError::new_err(e.to_string()),
        Refused::Python(e) => e,
    }
}

fn scene_of(scene: Option<&Bound<'_, PyAny>>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Scene> {
    let table = convert::scene_table(scene, overrides).map_err(refused)?;
    Scene::from_table(table).map_err(|e| SceneError::new_err(e.to_string()))
}

/// The Python exception of a library error: SceneError, or SolverError with the partial run.
fn error(py: Python<'_>, e: Error) -> PyErr {
    match e {
        Error::Scene(e) => SceneError::new_err(e.to_string()),
        Error::Solver { failure, partial } => {
            let message = format!("solver failed: {failure}");
            let err = SolverError::new_err(message);
            let value = err.value(py);
            let set = || -> PyResult<()> {
                value.setattr("run", Run::new(py, *partial, Some(&failure))?)?;
                value.setattr("flag", failure.flag_name())?;
                value.setattr("kind", failure.kind.name())?;
                value.setattr("code", failure.code())?;
                value.setattr("tau", failure.tau)?;
                value.setattr("step", failure.step)?;
                value.setattr("message", &failure.message)
            };
            match set() {
                Ok(()) => err,
                Err(e) => e,
            }
        }
    }
}

/// Run a scene in time and return its Run.
///
/// `scene` is a dict with the keys of a TOML scene (nested dicts for `grid`, `time`,
/// `solver`, `output`), the path (str or pathlib.Path) of a TOML scene file, or None for the
/// embedded default scene (scenes/default.toml). `overrides` maps dotted keys to values
/// (`{"grid.cells": 400, "slope_deg": 15}`) and is applied as the command line's `--set`.
///
/// With `verify=True` the run's error is estimated, as `grainsort run --verify` does (reruns
/// on N/2, N and 2N cells and at tolerances ÷ 10 and ÷ 100), into `summary["error_estimate"]`.
/// A scene's `accuracy` (as `--accuracy`) refines N and the tolerances until the estimated
/// relative error of every t_p and final centroid is at most it; what was used is in
/// `summary["accuracy"]`, and AccuracyError (a RuntimeError, with the last run) is raised when
/// it cannot be reached.
///
/// The GIL is released while the run integrates, so runs in several threads proceed in
/// parallel; Ctrl-C (KeyboardInterrupt) stops a run, and the reruns of `verify` and
/// `accuracy`, within about 0.1 s.
///
/// Raises SceneError (a ValueError) for a refused scene, SolverError (a RuntimeError,
/// with the partial run) when the integrator fails, and OSError when a file cannot be read.
#[pyfunction]
#[pyo3(signature = (scene=None, *, overrides=None, verify=false))]
fn simulate(
    py: Python<'_>,
    scene: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
    verify: bool,
) -> PyResult<Run> {
    let scene = scene_of(scene, overrides)?;
    if let Some(target) = scene.accuracy {
        return match released(py, move |flag| grainsort::refine_with(&scene, target, &mut Interrupt(flag)))? {
            Ok(r) => Run::verified(py, r.verified.solution, &r.verified.estimate, Some(&r.report)),
            Err(grainsort::verify::AccuracyError::Run { error: VerifyError::Run(e), .. }) => Err(error(py, e)),
            Err(grainsort::verify::AccuracyError::Run { error: VerifyError::Estimate { error: e, .. }, .. }) => {
                Err(error(py, e))
            }
            Err(e @ grainsort::verify::AccuracyError::Unreachable { .. }) => {
                let err = AccuracyError::new_err(e.to_string());
                if let grainsort::verify::AccuracyError::Unreachable { last, .. } = e {
                    let Refined { verified, report } = *last;
                    let run = Run::verified(py, verified.solution, &verified.estimate, Some(&report))?;
                    err.value(py).setattr("run", run)?;
                }
                Err(err)
            }
        };
    }
    let solution = match released(py, move |flag| simulate_with(&scene, &mut Interrupt(flag)))? {
        Ok(solution) => solution,
        Err(e) => return Err(error(py, e)),
    };
    if !verify {
        return Run::new(py, solution, None);
    }
    match released(py, move |flag| grainsort::estimate_with(&solution, &mut Interrupt(flag)).map(|e| (solution, e)))? {
        Ok((solution, estimate)) => Run::verified(py, solution, &estimate, None),
        Err(e) => Err(error(py, e)),
    }
}

/// The closed-form steady state of a scene, without time integration.
///
/// `scene` and `overrides` are as for `simulate`. The result has `z`, `x` (X∞), `c_a`, `c_b`
/// on the scene's grid, the constant `C` of X∞ = ½ tanh(C + (K/2) ln(1 − z)) and the
/// interface height `interface` (z*, or None when it lies outside the domain).
#[pyfunction]
#[pyo3(signature = (scene=None, *, overrides=None))]
fn steady(py: Python<'_>, scene: Option<&Bound<'_, PyAny>>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Steady> {
    let scene = scene_of(scene, overrides)?;
    match py.detach(|| steady_state(&scene)) {
        Ok(s) => Steady::new(py, s),
        Err(e) => Err(error(py, e)),
    }
}

/// Run every scene of a parameter sweep, in parallel, and return one dict per scene.
///
/// `sweep` is a dict `{"base": {...scene...}, "axes": {"slope_deg": [20.0, 25.0], ...}}` or
/// the path of a sweep TOML file. `overrides` (dotted keys, as for `simulate`) are applied to
/// the base scene, so an axis over the same key still varies it. `jobs` is the number of
/// threads (default: one per core). The dicts are the lines of the command line's
/// results.jsonl, in the order of the product (the first axis varies slowest); a scene whose
/// integrator failed has `status` "solver-failure" and its `failure`, one found not computable
/// (a non-finite result) "not-computable", and the others still run. The scenes run in the
/// library's sweep loop (`grainsort::sweep::run_with`), as the command line's do.
///
/// The GIL is released while the scenes run; Ctrl-C stops the sweep within about 0.1 s.
#[pyfunction]
#[pyo3(signature = (sweep, *, jobs=None, overrides=None))]
fn sweep<'py>(
    py: Python<'py>,
    sweep: &Bound<'py, PyAny>,
    jobs: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let bad = |e: SweepError| SceneError::new_err(e.to_string());
    let mut parsed = Sweep::from_table(convert::sweep_table(sweep).map_err(refused)?).map_err(bad)?;
    convert::apply(&mut parsed.base, overrides).map_err(refused)?;
    let plan = parsed.plan(None, &[], false, None).map_err(bad)?;
    if jobs == Some(0) {
        return Err(PyValueError::new_err("jobs = 0: give at least one thread, or None for one per core"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {} threads: {e}", jobs.unwrap_or(0))))?;
    let ran = released(py, move |flag| {
        let each = |point: &grainsort::sweep::Point, result| Record::new(point, &result);
        pool.install(|| run_with(&parsed, &plan.todo, Some(&flag), |_| Interrupt(flag.clone()), each))
    })?;
    let records = ran.map_err(bad)?.results;
    PyList::new(py, records.iter().map(|r| to_python(py, r)).collect::<PyResult<Vec<_>>>()?)
}

/// Run a scene with the forward sensitivities of its results with respect to `params`.
///
/// `scene` and `overrides` are as for `simulate`; `params` lists scene keys of the physics
/// (`slope_deg`, `restitution`, `alpha`, `size_ratio`, `mass_ratio`, `depth_ratio`,
/// `max_concentration`, `mean_x`). CVODES integrates ∂X/∂θ with the state (the command
/// line's `grainsort sensitivity`), so the scene's method must be one of CVODE's, not `erk`
/// or `explicit-fixed`. The result has the run, ∂X/∂θ as a `len(params) × len(tau) ×
/// len(z)` array, and the derivatives and elasticities of the progress times and of the final
/// centroids and separation, as in sensitivity.json.
///
/// The GIL is released while the run integrates; Ctrl-C stops it within about 0.1 s. Raises
/// SceneError for a refused scene or an unknown parameter and SolverError as `simulate` does.
#[pyfunction]
#[pyo3(signature = (scene=None, *, params, overrides=None))]
fn sensitivity(
    py: Python<'_>,
    scene: Option<&Bound<'_, PyAny>>,
    params: Vec<String>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Sensitivity> {
    let params = params
        .iter()
        .map(|p| p.parse::<Parameter>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| SceneError::new_err(e.to_string()))?;
    if params.is_empty() {
        return Err(SceneError::new_err(format!("params is empty: give one or more of {}", Parameter::allowed())));
    }
    let scene = scene_of(scene, overrides)?;
    match released(py, move |flag| sensitivity_with(&scene, &params, &mut Interrupt(flag)))? {
        Ok(sens) => Sensitivity::new(py, sens),
        Err(e) => Err(error(py, e)),
    }
}

/// Fits the `free` parameters of a scene to measurements, as `grainsort fit` does: weighted
/// least squares by projected Levenberg–Marquardt on the forward sensitivities, within each
/// parameter's valid range (docs/calibration.md).
///
/// `data` lists CSV files (str or pathlib.Path) whose header says what they hold:
/// `tau,z,c_a` (optional `c_b`, `sigma`) for concentration profiles, `tau,z_a,z_b` (optional
/// `sigma`) for centroid histories. Returns a dict shaped as fit.json (`params` with each
/// estimate, std_error, ci95, start and on_bound; `correlation`, `residual_rms`, `chi2_reduced`,
/// `converged`, `iterations`, `data_points`, `noise`, `warnings`) plus `scene`, the scene with
/// the estimates. The GIL is released during the fit. Raises SceneError for a refused scene,
/// an unknown parameter or a bad data file (naming file, line and column), and SolverError when
/// the model fails at the starting values.
#[pyfunction]
#[pyo3(signature = (scene=None, *, data, free, overrides=None))]
fn fit<'py>(
    py: Python<'py>,
    scene: Option<&Bound<'py, PyAny>>,
    data: Vec<std::path::PathBuf>,
    free: Vec<String>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let free = free
        .iter()
        .map(|p| p.parse::<Parameter>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| SceneError::new_err(format!("free: {e}")))?;
    let scene = scene_of(scene, overrides)?;
    let data = data
        .iter()
        .map(|path| grainsort::output::read_data(path, &scene))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| SceneError::new_err(e.to_string()))?;
    let problem = FitProblem { scene, data, free };
    let result = match released(py, move |_| grainsort::fit::fit(&problem, &FitOptions::default()))? {
        Ok(result) => result,
        Err(FitError::Run(e)) => return Err(error(py, e)),
        Err(e) => return Err(SceneError::new_err(e.to_string())),
    };
    let record = to_python(py, &grainsort::output::fit_record(&result))?;
    record.set_item("scene", to_python(py, &result.scene)?)?;
    Ok(record)
}

/// For the tests: panics on the solver's worker thread, as a bug in grainsort would, to show
/// that a panic reaches Python as a RuntimeError carrying its message.
#[pyfunction]
fn _panic_in_solver_thread(py: Python<'_>, message: &str) -> PyResult<()> {
    let message = message.to_owned();
    released(py, move |_| -> () { panic!("{message}") })
}

/// grainsort's compiled module; the package `grainsort` re-exports it.
#[pymodule]
fn _grainsort(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(steady, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_in_solver_thread, m)?)?;
    m.add_class::<Run>()?;
    m.add_class::<Steady>()?;
    m.add_class::<Sensitivity>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    m.add("AccuracyError", m.py().get_type::<AccuracyError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("sundials_version", grainsort::sundials_version())?;
    Ok(())
}
