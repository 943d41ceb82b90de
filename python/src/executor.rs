//! Sweeps on the caller's `concurrent.futures.Executor`: the parent expands and checks the sweep
//! once and cuts its scenes into chunks, plain text that pickles as it is; a worker process turns
//! a chunk back into its points and returns their records. The Python side (`grainsort._sweep`)
//! submits the chunks and gathers the records as the tasks complete.
//!
//! A chunk carries the base scene and, per scene, its index, key and axis values: the worker
//! rebuilds each point as a sweep of that one scene (`Sweep::expand`, the parent's own
//! validation and key), so no scene needs a round trip through its serialised form, and the
//! key the parent computed proves that the worker ran the same scene.

use crate::convert;
use crate::release::{released, Interrupt};
use crate::results::to_python;
use crate::{refused, SceneError};
use grainsort::simulate_with;
use grainsort::sweep::{Axis, Point, Record, Sweep, SweepError};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::{Deserialize, Serialize};

/// The scenes of one task, as JSON text.
#[derive(Serialize, Deserialize)]
struct Chunk {
    /// The sweep's base scene, overrides applied.
    base: toml::Table,
    /// The chunk's scenes, in product order.
    points: Vec<Item>,
}

/// One scene of a chunk: what identifies it in the sweep, and the axis values that make it.
#[derive(Serialize, Deserialize)]
struct Item {
    index: usize,
    key: String,
    parameters: serde_json::Map<String, serde_json::Value>,
}

impl Item {
    /// The point this item names: the base with its axis values set, validated and keyed as
    /// the parent's expansion did.
    fn point(&self, base: &toml::Table) -> Result<Point, String> {
        let axes = self
            .parameters
            .iter()
            .map(|(key, value)| {
                let value = toml::Value::try_from(value).map_err(|e| format!("axis `{key}`: {e}"))?;
                Ok(Axis { key: key.clone(), values: vec![value] })
            })
            .collect::<Result<_, String>>()?;
        let sweep = Sweep { base: base.clone(), axes };
        let mut point = sweep.expand().map_err(|e| e.to_string())?.pop().ok_or("no scene")?;
        if point.key != self.key {
            return Err(format!(
                "scene {} has key {} here, {} where the sweep was expanded",
                self.index, point.key, self.key
            ));
        }
        point.index = self.index;
        Ok(point)
    }
}

/// The chunks of a sweep for an executor, and the number of its scenes: a list of str, each
/// `chunksize` scenes in product order (the last may have fewer), or without `chunksize` the
/// sweep cut into `tasks` chunks or fewer. The sweep is refused here, before anything is
/// submitted, as `sweep(jobs=…)` refuses it (SceneError).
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
    let bad = |e: SweepError| SceneError::new_err(e.to_string());
    let mut parsed = Sweep::from_table(convert::sweep_table(sweep).map_err(refused)?).map_err(bad)?;
    convert::apply(&mut parsed.base, overrides).map_err(refused)?;
    let base = parsed.base.clone();
    let points = released(py, move |_| parsed.expand())?.map_err(bad)?;
    let total = points.len();
    let chunksize = chunksize.unwrap_or(total.div_ceil(tasks)).max(1);
    let items: Vec<Item> =
        points.into_iter().map(|p| Item { index: p.index, key: p.key, parameters: p.parameters }).collect();
    let mut chunks = Vec::with_capacity(total.div_ceil(chunksize));
    let mut items = items.into_iter().peekable();
    while items.peek().is_some() {
        let chunk = Chunk { base: base.clone(), points: items.by_ref().take(chunksize).collect() };
        chunks.push(serde_json::to_string(&chunk).map_err(|e| PyRuntimeError::new_err(e.to_string()))?);
    }
    Ok((chunks, total))
}

/// Runs the scenes of a chunk of `_sweep_chunks` one after the other and returns their records
/// (dicts, as `sweep` returns them), with the GIL released and Ctrl-C honoured as in `simulate`.
#[pyfunction]
pub fn _sweep_chunk<'py>(py: Python<'py>, chunk: &str) -> PyResult<Bound<'py, PyList>> {
    let chunk: Chunk = serde_json::from_str(chunk)
        .map_err(|e| PyValueError::new_err(format!("not a chunk of grainsort._sweep_chunks: {e}")))?;
    let records = released(py, move |flag| {
        chunk
            .points
            .iter()
            .map(|item| {
                let point = item.point(&chunk.base)?;
                Ok(Record::new(&point, &simulate_with(&point.scene, &mut Interrupt(flag.clone()))))
            })
            .collect::<Result<Vec<Record>, String>>()
    })?
    .map_err(|e| PyRuntimeError::new_err(format!("a sweep chunk does not match its sweep: {e}")))?;
    PyList::new(py, records.iter().map(|r| to_python(py, r)).collect::<PyResult<Vec<_>>>()?)
}
