//! `grainsort.sweep`: a parameter study on grainsort's own threads, into a sweep directory, or
//! on the caller's `concurrent.futures.Executor`.
//!
//! On an executor, the parent checks and keys the sweep once and cuts its scenes into chunks,
//! plain text that pickles as it is; a worker process runs a chunk's scenes in the library's
//! sweep loop and returns their records. The Python side (`grainsort._sweep`) submits the
//! chunks and gathers the records as the tasks complete. A chunk carries the sweep's table (its
//! base with the overrides applied) and the indices of its scenes: the worker makes each scene
//! as the parent's plan would, so no scene needs a round trip through its serialised form.

use crate::convert;
use crate::release::{released, Interrupt};
use crate::results::to_python;
use crate::{refused, SceneError};
use grainsort::output::{SweepDir, SweepDirError};
use grainsort::scene::apply_overrides;
use grainsort::sweep::{run_with, Point, Record, Sweep, SweepError, MAX_JOBS};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyList};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// `jobs`: None for one thread per core, else an int in [1, MAX_JOBS] (the command line's rule).
fn jobs_of(jobs: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    let Some(jobs) = jobs.filter(|j| !j.is_none()) else { return Ok(None) };
    if jobs.is_instance_of::<PyBool>() || !jobs.is_instance_of::<PyInt>() {
        return Err(PyTypeError::new_err(format!("jobs must be an int or None, not a {}", convert::kind(jobs))));
    }
    match jobs.extract::<i64>() {
        Ok(n) if n >= 1 && n as u64 <= MAX_JOBS as u64 => Ok(Some(n as usize)),
        _ => Err(PyValueError::new_err(format!(
            "jobs = {} is out of range: give a number of threads in [1, {MAX_JOBS}], or None for one per core",
            convert::shown(jobs)
        ))),
    }
}

/// Most scenes of one `grainsort.sweep`, which returns every record as a dict (about 4.4 kB each
/// in Python, measured with tracemalloc): 4.4 GB at this size. The command line's `grainsort
/// sweep` writes each record as it comes and runs up to the library's `MAX_SCENES`.
const MAX_RETURNED: usize = 1_000_000;

/// Refuses a sweep of more than [`MAX_RETURNED`] scenes, whose records would come back in memory.
fn returnable(sweep: &Sweep) -> PyResult<()> {
    let scenes = sweep.scenes().map_err(|e| SceneError::new_err(e.to_string()))?;
    if scenes > MAX_RETURNED {
        return Err(SceneError::new_err(format!(
            "sweep axes {} give {scenes} scenes, more than the {MAX_RETURNED} grainsort.sweep returns in memory (about \
             4.4 kB a record): run it with `grainsort sweep`, which writes each record as it comes, or split its axes",
            sweep.counts()
        )));
    }
    Ok(())
}

/// Run every scene of a parameter sweep, in parallel, and return one dict per scene.
///
/// `sweep` is a dict `{"base": {...scene...}, "axes": {"slope_deg": [20.0, 25.0], ...}}` or
/// the path of a sweep TOML file, of at most 10⁶ scenes (they come back in memory, about 4.4 kB
/// a record; the command line's `grainsort sweep` runs up to 10⁷). `overrides`
/// (dotted keys, as for `simulate`) are applied to the base scene, so an axis over the same key
/// still varies it. `jobs` is the number of threads, 1 to 4096 (default None: one per core), as
/// the command line's `--jobs`. The dicts are the lines of the command line's results.jsonl, in
/// the order of the product (the first axis varies slowest); a scene whose integrator failed
/// has `status` "solver-failure" and its `failure` (a dict as summary.json's: `kind`, `flag`,
/// `code`, `tau`, `step`, `message`), one found not computable (a non-finite result)
/// "not-computable", one refused when its turn came (axis values invalid together)
/// "invalid-scene", and the others still run. The scenes run in the library's sweep loop
/// (`grainsort::sweep::run_with`), as the command line's do: before the first, the first scene
/// and the last value of each axis are validated and every scene is keyed (a repeated scene is
/// refused), about 5 µs of CPU a scene.
///
/// With `out`, a directory, the sweep is the command line's `grainsort sweep --out DIR`
/// (`grainsort::output::SweepDir`): each scene's files go into `DIR/runs/NAME/` and its record
/// into `DIR/results.jsonl` as it finishes, the scenes whose record is already there are not run
/// again (a failed one is with `retry_failed`), and the dicts returned are every record of the
/// sweep's scenes in the directory, those of earlier calls or commands included. A directory in
/// use by another sweep, or whose results.jsonl is damaged, raises OSError; so does a file that
/// could not be written, after every other scene ran. The package draws no plots (`grainsort
/// plot DIR` does), and those of an earlier command there are removed when new scenes ran.
///
/// The GIL is released while the sweep is planned and its scenes run; Ctrl-C stops it within
/// about 0.1 s (with `out`, the records written by then stay, and the next call resumes).
#[pyfunction]
#[pyo3(signature = (sweep, *, jobs=None, overrides=None, out=None, retry_failed=false))]
pub fn sweep<'py>(
    py: Python<'py>,
    sweep: &Bound<'py, PyAny>,
    jobs: Option<&Bound<'py, PyAny>>,
    overrides: Option<&Bound<'py, PyDict>>,
    out: Option<PathBuf>,
    retry_failed: bool,
) -> PyResult<Bound<'py, PyList>> {
    let jobs = jobs_of(jobs)?;
    if retry_failed && out.is_none() {
        return Err(PyValueError::new_err("retry_failed reruns the failed scenes of a sweep directory: give out= too"));
    }
    let table = convert::sweep_table(sweep).map_err(refused)?;
    let overrides = convert::overrides_of(overrides).map_err(refused)?;
    let records = released(py, move |flag| -> PyResult<Vec<Record>> {
        let (_, sweep) = parsed(table, &overrides)?;
        returnable(&sweep)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs.unwrap_or(0))
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start {} threads: {e}", jobs.unwrap_or(0))))?;
        pool.install(|| match out {
            Some(dir) => into_dir(&dir, &sweep, retry_failed, &flag),
            None => in_memory(&sweep, &flag),
        })
    })??;
    PyList::new(py, records.iter().map(|r| to_python(py, r)).collect::<PyResult<Vec<_>>>()?)
}

fn sweep_error(e: SweepError) -> PyErr {
    SceneError::new_err(e.to_string())
}

/// The records of every scene, held in memory only.
fn in_memory(sweep: &Sweep, flag: &Arc<AtomicBool>) -> PyResult<Vec<Record>> {
    let plan = sweep.plan(None, &[], false, Some(flag)).map_err(sweep_error)?;
    let each = |point: &Point, result| Record::new(point, &result);
    let ran = run_with(sweep, &plan.todo, Some(flag), |_| Interrupt(flag.clone()), each).map_err(sweep_error)?;
    Ok(ran.results)
}

/// The sweep run into `dir` as `grainsort sweep --out DIR` runs it, and every record of its
/// scenes there.
fn into_dir(dir: &Path, sweep: &Sweep, retry_failed: bool, flag: &Arc<AtomicBool>) -> PyResult<Vec<Record>> {
    let open =
        SweepDir::open(dir, sweep, None, retry_failed, Some(flag), "grainsort.sweep (Python)").map_err(
            |e| match e {
                SweepDirError::Sweep(e) => sweep_error(e),
                SweepDirError::Unusable { source, .. } => PyOSError::new_err(format!("cannot use out: {source}")),
                e => PyOSError::new_err(e.to_string()),
            },
        )?;
    let ran = open.run(Some(flag), |_| Interrupt(flag.clone()), |_, _, _| ()).map_err(sweep_error)?;
    let finished = open.finish(&ran.results);
    if let Some(first) = finished.unwritten.first() {
        let count = finished.unwritten.len();
        return Err(PyOSError::new_err(format!("{count} of {} scenes not written ({first})", ran.results.len())));
    }
    if let Some(problem) = finished.problems.first() {
        return Err(PyOSError::new_err(problem.clone()));
    }
    open.records().map_err(|e| PyOSError::new_err(e.to_string()))
}

/// The scenes of one task, as JSON text.
#[derive(Serialize, Deserialize)]
struct Chunk {
    /// The sweep's table, its base with the overrides applied.
    sweep: toml::Table,
    /// The chunk's scenes, by index in the product, in product order.
    indices: Vec<usize>,
}

/// The sweep of `table` with `overrides` applied to its base, refused as `sweep(jobs=…)` refuses it.
fn parsed(mut table: toml::Table, overrides: &[(String, toml::Value)]) -> PyResult<(toml::Table, Sweep)> {
    let bad = |e: SweepError| SceneError::new_err(e.to_string());
    // Applied to the table that is sent, so that every worker makes the scenes the plan made.
    let base = table.entry("base").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(base) = base {
        apply_overrides(base, overrides.iter().map(|(k, v)| (k.as_str(), v.clone())))
            .map_err(|e| SceneError::new_err(e.to_string()))?;
    }
    let sweep = Sweep::from_table(table.clone()).map_err(bad)?;
    Ok((table, sweep))
}

/// The chunks of a sweep for an executor, and the number of its scenes: a list of str, each
/// `chunksize` scenes in product order (the last may have fewer), or without `chunksize` the
/// sweep cut into `tasks` chunks or fewer. The sweep is planned here (checked and keyed, with
/// the GIL released and Ctrl-C honoured), before anything is submitted, as `sweep(jobs=…)`
/// plans it; a refused sweep is a SceneError.
#[pyfunction]
#[pyo3(signature = (sweep, *, chunksize, tasks, overrides=None))]
pub fn _sweep_chunks<'py>(
    py: Python<'py>,
    sweep: &Bound<'py, PyAny>,
    chunksize: Option<usize>,
    tasks: usize,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Vec<String>, usize)> {
    if chunksize == Some(0) || tasks == 0 {
        return Err(PyValueError::new_err("chunksize = 0: give at least one scene per task, or None"));
    }
    let table = convert::sweep_table(sweep).map_err(refused)?;
    let overrides = convert::overrides_of(overrides).map_err(refused)?;
    released(py, move |flag| -> PyResult<(Vec<String>, usize)> {
        let (table, sweep) = parsed(table, &overrides)?;
        returnable(&sweep)?;
        let plan = sweep.plan(None, &[], false, Some(&flag)).map_err(|e| SceneError::new_err(e.to_string()))?;
        let total = plan.todo.len();
        let chunksize = chunksize.unwrap_or(total.div_ceil(tasks)).max(1);
        plan.todo
            .chunks(chunksize)
            .map(|indices| {
                let chunk = Chunk { sweep: table.clone(), indices: indices.to_vec() };
                serde_json::to_string(&chunk).map_err(|e| PyRuntimeError::new_err(e.to_string()))
            })
            .collect::<PyResult<Vec<String>>>()
            .map(|chunks| (chunks, total))
    })?
}

/// Runs the scenes of a chunk of `_sweep_chunks` one after the other, in the library's sweep
/// loop, and returns their records (dicts, as `sweep` returns them), with the GIL released and
/// Ctrl-C honoured as in `simulate`.
#[pyfunction]
pub fn _sweep_chunk<'py>(py: Python<'py>, chunk: &str) -> PyResult<Bound<'py, PyList>> {
    let chunk: Chunk = serde_json::from_str(chunk)
        .map_err(|e| PyValueError::new_err(format!("not a chunk of grainsort._sweep_chunks: {e}")))?;
    let records = released(py, move |flag| -> PyResult<Vec<Record>> {
        let sweep = Sweep::from_table(chunk.sweep).map_err(|e| SceneError::new_err(e.to_string()))?;
        // One scene at a time: the executor's workers are the parallelism.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start the chunk's thread: {e}")))?;
        let each = |point: &grainsort::sweep::Point, result| Record::new(point, &result);
        let ran = pool
            .install(|| run_with(&sweep, &chunk.indices, Some(&flag), |_| Interrupt(flag.clone()), each))
            .map_err(|e| PyRuntimeError::new_err(format!("a sweep chunk does not match its sweep: {e}")))?;
        Ok(ran.results)
    })??;
    PyList::new(py, records.iter().map(|r| to_python(py, r)).collect::<PyResult<Vec<_>>>()?)
}
