//! Sweeps on the caller's `concurrent.futures.Executor`: the parent checks and keys the sweep
//! once and cuts its scenes into chunks, plain text that pickles as it is; a worker process runs
//! a chunk's scenes in the library's sweep loop and returns their records. The Python side
//! (`grainsort._sweep`) submits the chunks and gathers the records as the tasks complete.
//!
//! A chunk carries the sweep's table (its base with the overrides applied) and the indices of
//! its scenes: the worker makes each scene as the parent's plan would, so no scene needs a round
//! trip through its serialised form.

use crate::convert;
use crate::release::{released, Interrupt};
use crate::results::to_python;
use crate::{refused, returnable, SceneError};
use grainsort::scene::apply_overrides;
use grainsort::sweep::{run_with, Record, Sweep, SweepError};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::{Deserialize, Serialize};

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
