//! `grainsort._grainsort`, the compiled part of the `grainsort` Python package: `simulate`,
//! `steady`, `sweep` and `sensitivity` over the library, with NumPy arrays, the GIL released
//! during every solve, Ctrl-C honoured, and the library's errors as Python exceptions.

mod convert;
mod release;
mod results;
mod sweep;

use convert::Refused;
use grainsort::fit::{FitError, FitOptions, FitProblem};
use grainsort::scene::Scope;
use grainsort::{steady_state, AccuracyReport, Error, EstimateFailure, FailureRecord, Mode, Outcome, Parameter, Scene};
use pyo3::create_exception;
use pyo3::exceptions::{PyBaseException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use release::released;
use results::{to_python, Run, Sensitivity, Steady};
use std::path::PathBuf;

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
    EstimateError,
    PyRuntimeError,
    "A run completed, but a comparison run of its error estimate failed (`verify=True`, or the first run of a \
     scene's `accuracy`). `run` is the completed run (without `summary['error_estimate']`), `rerun` the failed \
     comparison run (a Run up to its failure, or None when it was refused or not computable), and `flag`, `kind`, \
     `code`, `tau`, `step` and `message` are the comparison run's failure, as SolverError's (`tau` and `step` None \
     when it did not run)."
);

create_exception!(
    grainsort,
    AccuracyError,
    PyRuntimeError,
    "A scene's `accuracy` was not reached: the refinement reached its limits, or a later run of it failed. `run` \
     holds the last run whose estimate completed, with its `summary['error_estimate']` and `summary['accuracy']` \
     (what was tried); `cause` (also `__cause__`) is None when the limits stopped it, else the SolverError of the \
     refined run that failed or the EstimateError of the refined run whose estimate failed, with their runs."
);

fn refused(e: Refused) -> PyErr {
    match e {
        Refused::Scene(e) => SceneError::new_err(e.to_string()),
        Refused::Python(e) => e,
    }
}

fn scene_of(scene: Option<&Bound<'_, PyAny>>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Scene> {
    scene_for(scene, overrides, Scope::Run)
}

/// The scene, validated for what `scope` computes.
fn scene_for(scene: Option<&Bound<'_, PyAny>>, overrides: Option<&Bound<'_, PyDict>>, scope: Scope) -> PyResult<Scene> {
    let table = convert::scene_table(scene, overrides).map_err(refused)?;
    Scene::from_table_for(table, scope).map_err(|e| SceneError::new_err(e.to_string()))
}

/// Sets the typed attributes of a failure on an exception.
fn set_failure(value: &Bound<'_, PyBaseException>, f: &FailureRecord) -> PyResult<()> {
    value.setattr("flag", &f.flag)?;
    value.setattr("kind", &f.kind)?;
    value.setattr("code", f.code)?;
    value.setattr("tau", f.tau)?;
    value.setattr("step", f.step)?;
    value.setattr("message", &f.message)
}

/// `err` with the attributes `set` gives it, or the error met while setting them.
fn with<'py>(py: Python<'py>, err: PyErr, set: impl FnOnce(&Bound<'py, PyBaseException>) -> PyResult<()>) -> PyErr {
    match set(err.value(py)) {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// The Python exception of a library error: SceneError, or SolverError with the partial run.
fn error(py: Python<'_>, e: Error) -> PyErr {
    match e {
        Error::Scene(e) => SceneError::new_err(e.to_string()),
        Error::Solver(failure) => solver_error(py, &failure, None),
    }
}

/// SolverError: `failure`, with the run up to it where there is one.
fn solver_error(py: Python<'_>, failure: &grainsort::Failure, run: Option<Outcome>) -> PyErr {
    let err = SolverError::new_err(format!("solver failed: {failure}"));
    with(py, err, |value| {
        value.setattr("run", run.map(|o| Run::of(py, o)).transpose()?)?;
        set_failure(value, &failure.into())
    })
}

/// The Run of an outcome that gave what was asked, else its exception, which keeps everything
/// computed: SolverError (a failure, with the partial run), EstimateError (the run completed,
/// a comparison run of its estimate did not), AccuracyError (the refinement stopped short of
/// its target, with the last verified run and, as `cause`, the exception of a later round
/// that failed).
fn returned(py: Python<'_>, mut outcome: Outcome) -> PyResult<Run> {
    if let Some(failure) = outcome.failure.clone() {
        return Err(solver_error(py, &failure, Some(outcome)));
    }
    if let Some(Err(e)) = &outcome.estimate {
        let e = e.clone();
        let err = EstimateError::new_err(format!("error estimate failed: {e}; the run itself completed (it is .run)"));
        return Err(with(py, err, |value| {
            set_failure(value, &FailureRecord::from(&e))?;
            let rerun = match e {
                EstimateFailure::Failed { failure, partial, .. } => Some(Run::partial(py, *partial, &failure)?),
                _ => None,
            };
            value.setattr("rerun", rerun)?;
            value.setattr("run", Run::of(py, outcome)?)
        }));
    }
    let Some(shortfall) = outcome.accuracy.as_ref().and_then(AccuracyReport::shortfall) else {
        return Run::of(py, outcome);
    };
    let cause = outcome.failed_round.take().and_then(|round| returned(py, *round).err());
    let message = match (&cause, &outcome.accuracy) {
        (Some(_), Some(report)) => format!(
            "{shortfall}; .run is the last run whose estimate completed (N = {}, rtol {:e})",
            report.cells, report.rtol
        ),
        _ => shortfall,
    };
    Err(with(py, AccuracyError::new_err(message), |value| {
        value.setattr("run", Run::of(py, outcome)?)?;
        value.setattr("cause", cause.as_ref().map(|c| c.value(py)))?;
        if let Some(cause) = cause {
            value.setattr("__cause__", cause.value(py))?;
        }
        Ok(())
    }))
}

/// A str (or, with `paths`, an os.PathLike) as a one-item list, or a list or tuple of them, of
/// at most `most` items: `what` names the argument in errors.
fn items_of<'py>(obj: &Bound<'py, PyAny>, what: &str, most: usize, paths: bool) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let one = obj.is_instance_of::<PyString>() || (paths && obj.hasattr("__fspath__")?);
    let items: Vec<Bound<'py, PyAny>> = if one {
        vec![obj.clone()]
    } else if let Ok(list) = obj.cast::<PyList>().map(|l| l.to_tuple()).or_else(|_| obj.cast::<PyTuple>().cloned()) {
        if list.len() > most {
            return Err(SceneError::new_err(format!("{what} lists {} items: at most {most}", list.len())));
        }
        list.iter().collect()
    } else {
        let kind = if paths { "a path (str or os.PathLike) or a list of paths" } else { "a str or a list of str" };
        return Err(SceneError::new_err(format!("{what}: expected {kind}, got a {}", convert::kind(obj))));
    };
    Ok(items)
}

/// `params` or `free`: parameter names, one str or a list.
fn parameters_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Parameter>> {
    let bad = |e: &dyn std::fmt::Display| SceneError::new_err(format!("{what}: {e}"));
    items_of(obj, what, Parameter::ALL.len(), false)?
        .iter()
        .map(|item| {
            let name =
                item.cast::<PyString>().map_err(|_| bad(&format!("expected a str, got a {}", convert::kind(item))))?;
            name.to_str()?.parse::<Parameter>().map_err(|e| bad(&e))
        })
        .collect()
}

/// Most data files of one fit: each is read and held whole.
const MAX_DATA_FILES: usize = 1024;

/// Run a scene in time and return its Run.
///
/// `scene` is a dict with the keys of a TOML scene (nested dicts for `grid`, `time`,
/// `solver`, `output`), the path (str or pathlib.Path) of a TOML scene file, or None for the
/// embedded default scene (scenes/default.toml). `overrides` maps dotted keys to values
/// (`{"grid.cells": 400, "slope_deg": 15}`) and is applied as the command line's `--set`.
///
/// With `verify=True` the run's error is estimated, as `grainsort run --verify` does (reruns
/// on N cells at tolerances × 10 and on N/2 and N/4 cells, 2N where needed), into
/// `summary["error_estimate"]`.
/// A scene's `accuracy` (as `--accuracy`) refines N and the tolerances until the estimated
/// relative error of every t_p and final centroid is at most it; what was used is in
/// `summary["accuracy"]`, and AccuracyError (a RuntimeError, with the last verified run and the
/// cause) is raised when it cannot be reached.
///
/// Nothing computed is lost: when a comparison run of the estimate fails, EstimateError (a
/// RuntimeError) carries the completed run as `run`, the failed comparison run as `rerun`, and
/// that failure's `flag`, `kind`, `code`, `tau`, `step` and `message`; a refinement that fails
/// after an estimate completed raises AccuracyError with that verified run and the failure as
/// its `cause`.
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
    // The scene's `accuracy`, when it has one, else a plain run or its estimate.
    let mode = if scene.accuracy.is_some() || !verify { None } else { Some(Mode::Verify) };
    let outcome = released(py, move |flag| {
        let run = grainsort::Run::new(&scene).interrupt(flag);
        match mode {
            Some(mode) => run.mode(mode),
            None => run,
        }
        .execute()
    })?;
    returned(py, outcome.map_err(|e| SceneError::new_err(e.to_string()))?)
}

/// The closed-form steady state of a scene, without time integration.
///
/// `scene` and `overrides` are as for `simulate`. The result has `z`, `x` (X∞), `c_a`, `c_b`
/// on the scene's grid, the constant `C` of X∞ = ½ tanh(C + (K/2) ln(1 − z)) and the
/// interface height `interface` (z*, or None when it lies outside the domain).
#[pyfunction]
#[pyo3(signature = (scene=None, *, overrides=None))]
fn steady(py: Python<'_>, scene: Option<&Bound<'_, PyAny>>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Steady> {
    // Its times, solver and profiles over time are not used, so not checked.
    let scene = scene_for(scene, overrides, Scope::Steady)?;
    match py.detach(|| steady_state(&scene)) {
        Ok(s) => Steady::new(py, s),
        Err(e) => Err(SceneError::new_err(e.to_string())),
    }
}

/// Run a scene with the forward sensitivities of its results with respect to `params`.
///
/// `scene` and `overrides` are as for `simulate`; `params` lists scene keys of the physics,
/// each once: those `grainsort sensitivity --help` lists (the top-level keys, and with
/// `[grains]` its fields). CVODES integrates ∂X/∂θ with the state (the command
/// line's `grainsort sensitivity`), so the scene's method must be one of CVODE's, not `erk`
/// or `explicit-fixed`. The result has the run, ∂X/∂θ as a `len(params) × len(tau) ×
/// len(z)` array, and the derivatives and elasticities of the progress times and of the final
/// centroids and separation, as in sensitivity.json.
///
/// The GIL is released while the run integrates; Ctrl-C stops it within about 0.1 s. Raises
/// SceneError for a refused scene or an unknown parameter and SolverError as `simulate` does.
/// One parameter may be given alone, as a str.
#[pyfunction]
#[pyo3(signature = (scene=None, *, params, overrides=None))]
fn sensitivity(
    py: Python<'_>,
    scene: Option<&Bound<'_, PyAny>>,
    params: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Sensitivity> {
    let params = parameters_of(params, "params")?;
    if params.is_empty() {
        return Err(SceneError::new_err(format!("params is empty: give one or more of {}", Parameter::allowed())));
    }
    let scene = scene_of(scene, overrides)?;
    let outcome = released(py, move |flag| {
        grainsort::Run::new(&scene).mode(Mode::Plain).interrupt(flag).sensitivities(&params).execute()
    })?
    .map_err(|e| SceneError::new_err(e.to_string()))?;
    match outcome.sensitivities {
        Some(sens) if outcome.failure.is_none() => Sensitivity::new(py, outcome.solution, sens),
        _ => returned(py, outcome).and(Err(PyRuntimeError::new_err("a completed run without its sensitivities"))),
    }
}

/// Fits the `free` parameters of a scene to measurements, as `grainsort fit` does: weighted
/// least squares by projected Levenberg–Marquardt on the forward sensitivities, within each
/// parameter's valid range (docs/calibration.md).
///
/// `data` lists CSV files (str or pathlib.Path) whose header says what they hold:
/// `tau,z,c_a` (optional `c_b`, `sigma`) for concentration profiles, `tau,z_a,z_b` (optional
/// `sigma`) for centroid histories, with `t` in seconds for `tau` when the scene gives
/// `[grains]`. Returns a dict shaped as fit.json (`params` with each estimate, std_error,
/// ci95, start, on_bound, identifiable and visibility; `correlation`, `residual_rms`,
/// `chi2_reduced`, `status`, `converged`, `iterations`, `data_points`, `noise`, `warnings` and
/// `scene`, the scene with the estimates, which `simulate` runs as it is). A parameter the data
/// cannot see is left at its start with `identifiable` False, std_error None and ci95 [None,
/// None] (unbounded), and `status` is "not-identifiable". The GIL is released during the fit.
/// Raises SceneError for a refused scene,
/// an unknown parameter or a bad data file (naming file, line and column), and SolverError when
/// the model fails at the starting values.
///
/// One data file (a str or path) or one free parameter (a str) may be given alone.
#[pyfunction]
#[pyo3(signature = (scene=None, *, data, free, overrides=None))]
fn fit<'py>(
    py: Python<'py>,
    scene: Option<&Bound<'py, PyAny>>,
    data: &Bound<'py, PyAny>,
    free: &Bound<'py, PyAny>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let data = items_of(data, "data", MAX_DATA_FILES, true)?
        .iter()
        .map(|p| {
            p.extract::<PathBuf>().map_err(|_| {
                SceneError::new_err(format!("data: expected a path (str or os.PathLike), got a {}", convert::kind(p)))
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let free = parameters_of(free, "free")?;
    let scene = scene_of(scene, overrides)?;
    let data = data
        .iter()
        .map(|path| grainsort::output::read_data(path, &scene))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| SceneError::new_err(e.to_string()))?;
    let problem = FitProblem { scene, data, free };
    let result = match released(py, move |flag| grainsort::fit::fit(&problem, &FitOptions::default(), Some(&flag)))? {
        Ok(result) => result,
        Err(FitError::Run(e)) => return Err(error(py, e)),
        Err(e) => return Err(SceneError::new_err(e.to_string())),
    };
    to_python(py, &grainsort::output::fit_record(&result))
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
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_in_solver_thread, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::_sweep_chunks, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::_sweep_chunk, m)?)?;
    m.add_class::<Run>()?;
    m.add_class::<Steady>()?;
    m.add_class::<Sensitivity>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    m.add("AccuracyError", m.py().get_type::<AccuracyError>())?;
    m.add("EstimateError", m.py().get_type::<EstimateError>())?;
    m.add_function(wrap_pyfunction!(results::_restore, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("sundials_version", grainsort::sundials_version())?;
    Ok(())
}
