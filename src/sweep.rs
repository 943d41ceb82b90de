//! Parameter sweeps: a base scene and parameter axes, run as their Cartesian product.
//!
//! ```toml
//! [base]                       # a scene, with the same keys as a scene file
//! size_ratio = 1.1
//! [axes]                       # scene key → list of values, or a range
//! slope_deg = { from = 20.0, to = 30.0, count = 6 }
//! "grid.cells" = [100, 400]    # nested keys are quoted dotted names
//! ```
//!
//! Each scene of a sweep is identified by [`Point::key`], a hash of its resolved scene, so
//! that an interrupted sweep resumes by skipping the keys already in its results, and
//! shards run on different machines merge without duplicates.
//!
//! [`run`] computes points in parallel ([`run_with`] with an observer per run) and [`Record::new`] turns each result into the line
//! `results.jsonl` holds, without touching a file: `output` keeps the files.
//!
//! ```
//! use grainsort::sweep::{self, Record, Sweep};
//!
//! let sweep = Sweep::from_toml("[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\nslope_deg = [24.0, 26.0]")?;
//! let points = sweep.expand()?;
//! let records: Vec<Record> = sweep::run(&points, |point, result| Record::new(point, &result));
//! assert!(records.iter().all(|r| r.is_ok()));
//! assert_eq!(records[1].parameters["slope_deg"], 26.0);
//! # Ok::<(), grainsort::sweep::SweepError>(())
//! ```

use crate::model::interface_width;
use crate::scene::{set_dotted, toml_error, Scene, SceneError};
use crate::solver::{Observer, Stats};
use crate::{simulate_with, CentroidRow, Error, Solution};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::borrow::Borrow;
use std::collections::{BTreeMap, HashMap, HashSet};

/// Why a sweep file was refused. Each message is one line naming the table or axis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// The text is not valid TOML.
    #[error("sweep is not valid TOML: {0}")]
    Syntax(String),
    /// A top-level table is missing, unknown or of the wrong type.
    #[error("sweep table `{table}`: {why}")]
    Table {
        /// `base`, `axes` or the unknown key.
        table: String,
        /// What is wrong.
        why: String,
    },
    /// An axis is malformed.
    #[error("sweep axis `{axis}`: {why}")]
    Axis {
        /// The axis key.
        axis: String,
        /// What is wrong.
        why: String,
    },
    /// One scene of the product is invalid.
    #[error("sweep scene {assignment}: {source}")]
    Scene {
        /// The axis values that gave it, `key = value, …`.
        assignment: String,
        /// The scene's error.
        source: SceneError,
    },
    /// A `--shard K/N` that is not one.
    #[error("shard `{0}`: expected K/N with 1 ≤ K ≤ N, or auto in a SLURM array job")]
    Shard(String),
    /// `--shard auto` outside a SLURM array job, or with an array it cannot split evenly.
    #[error("--shard auto: {0}")]
    Slurm(String),
}

/// One parameter axis: a scene key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted scene key, e.g. `slope_deg` or `grid.cells`.
    pub key: String,
    /// Its values, in order.
    pub values: Vec<toml::Value>,
}

/// A parsed sweep file.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The base scene table.
    pub base: toml::Table,
    /// The axes; the first varies slowest.
    pub axes: Vec<Axis>,
}

/// One scene of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Position in the full product, from 0.
    pub index: usize,
    /// The axis values of this scene, in the order of the axes.
    pub parameters: serde_json::Map<String, serde_json::Value>,
    /// The validated scene.
    pub scene: Scene,
    /// Stable identity: a hash of the resolved scene.
    pub key: String,
}

/// True when a TOML text is a sweep (it has `[base]` or `[axes]`) rather than a scene.
pub fn is_sweep(table: &toml::Table) -> bool {
    table.contains_key("base") || table.contains_key("axes")
}

impl Sweep {
    /// Parses a sweep file; [`Sweep::expand`] validates its scenes.
    pub fn from_toml(text: &str) -> Result<Sweep, SweepError> {
        Sweep::from_table(text.parse().map_err(|e: toml::de::Error| SweepError::Syntax(toml_error(text, &e)))?)
    }

    /// A sweep from the table of a sweep file, with `base` and `axes`; [`Sweep::expand`]
    /// validates its scenes.
    pub fn from_table(mut table: toml::Table) -> Result<Sweep, SweepError> {
        let mut take = |name: &str| match table.remove(name) {
            None => Ok(toml::Table::new()),
            Some(toml::Value::Table(t)) => Ok(t),
            Some(v) => {
                Err(SweepError::Table { table: name.into(), why: format!("expected a table, got {}", v.type_str()) })
            }
        };
        let base = take("base")?;
        let axes_table = take("axes")?;
        if let Some(key) = table.keys().next() {
            return Err(SweepError::Table {
                table: key.clone(),
                why: "unknown; a sweep has only [base] and [axes]".into(),
            });
        }
        if axes_table.is_empty() {
            return Err(SweepError::Table {
                table: "axes".into(),
                why: "missing or empty: give at least one axis".into(),
            });
        }
        let axes = axes_table.into_iter().map(|(key, v)| Axis::parse(key, v)).collect::<Result<_, _>>()?;
        Ok(Sweep { base, axes })
    }

    /// Number of scenes in the product.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Never true: every axis has at least one value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every scene of the product, validated, in order (the first axis varies slowest).
    pub fn expand(&self) -> Result<Vec<Point>, SweepError> {
        let mut points = Vec::with_capacity(self.len());
        let mut seen = HashSet::new();
        for index in 0..self.len() {
            let mut table = self.base.clone();
            let mut parameters = serde_json::Map::new();
            let mut assignment = Vec::new();
            let mut rest = index;
            for (a, stride) in self.axes.iter().zip(self.strides()) {
                let value = &a.values[rest / stride];
                rest %= stride;
                set_dotted(&mut table, &a.key, value.clone())
                    .map_err(|why| SweepError::Axis { axis: a.key.clone(), why })?;
                parameters.insert(a.key.clone(), serde_json::to_value(value).expect("TOML values are JSON values"));
                assignment.push(format!("{} = {value}", a.key));
            }
            let assignment = assignment.join(", ");
            let scene = Scene::from_table(table)
                .map_err(|source| SweepError::Scene { assignment: assignment.clone(), source })?;
            let key = scene_key(&scene);
            if !seen.insert(key.clone()) {
                return Err(SweepError::Scene {
                    assignment,
                    source: SceneError::Field {
                        field: ".".into(),
                        message: "the same scene as an earlier one of the sweep".into(),
                    },
                });
            }
            points.push(Point { index, parameters, scene, key });
        }
        Ok(points)
    }

    fn strides(&self) -> Vec<usize> {
        let mut strides: Vec<usize> =
            self.axes.iter().rev().scan(1, |s, a| Some(std::mem::replace(s, *s * a.values.len()))).collect();
        strides.reverse();
        strides
    }
}

impl Axis {
    fn parse(key: String, value: toml::Value) -> Result<Axis, SweepError> {
        let bad = |why: String| SweepError::Axis { axis: key.clone(), why };
        let values = match value {
            toml::Value::Array(list) if list.is_empty() => return Err(bad("empty list of values".into())),
            toml::Value::Array(list) => list,
            toml::Value::Table(range) => range_values(range).map_err(bad)?,
            v => return Err(bad(format!("expected a list of values or {{ from, to, count }}, got {}", v.type_str()))),
        };
        Ok(Axis { key, values })
    }
}

/// The values of `{ from, to, count[, spacing = "linear" | "log"] }`. Integer ends give
/// rounded integers (for keys such as `grid.cells`).
fn range_values(mut range: toml::Table) -> Result<Vec<toml::Value>, String> {
    let mut number = |name: &str| match range.remove(name) {
        Some(toml::Value::Float(v)) if v.is_finite() => Ok((v, false)),
        Some(toml::Value::Integer(v)) => Ok((v as f64, true)),
        Some(v) => Err(format!("range `{name}` must be a finite number, got {v}")),
        None => Err(format!("range needs `{name}`")),
    };
    let (from, from_int) = number("from")?;
    let (to, to_int) = number("to")?;
    let count = match range.remove("count") {
        Some(toml::Value::Integer(n)) if (1..=1_000_000).contains(&n) => n as usize,
        Some(v) => return Err(format!("range `count` = {v} is out of range: allowed an integer in [1, 1000000]")),
        None => return Err("range needs `count`".into()),
    };
    let log = match range.remove("spacing") {
        None => false,
        Some(toml::Value::String(s)) if s == "linear" => false,
        Some(toml::Value::String(s)) if s == "log" => true,
        Some(v) => return Err(format!("range `spacing` = {v}: allowed \"linear\" or \"log\"")),
    };
    if let Some(k) = range.keys().next() {
        return Err(format!("unknown range key `{k}`: allowed from, to, count, spacing"));
    }
    if count == 1 && from != to {
        return Err("range with count = 1 needs from = to".into());
    }
    if log && (from <= 0.0 || to <= 0.0) {
        return Err("log spacing needs from > 0 and to > 0".into());
    }
    let at = |k: usize| {
        let s = if count == 1 { 0.0 } else { k as f64 / (count - 1) as f64 };
        if log {
            from * (to / from).powf(s)
        } else {
            from + (to - from) * s
        }
    };
    let values: Vec<toml::Value> = (0..count)
        .map(
            |k| if from_int && to_int { toml::Value::Integer(at(k).round() as i64) } else { toml::Value::Float(at(k)) },
        )
        .collect();
    if values.windows(2).any(|w| w[0] == w[1]) {
        return Err(format!("integer range from {from} to {to} has fewer than {count} distinct values"));
    }
    Ok(values)
}

/// A stable identity of a scene: FNV-1a (64 bit) of its resolved scene as JSON, in hex.
/// `output.plots` is left out: plots do not change the results.
pub fn scene_key(scene: &Scene) -> String {
    let mut scene = scene.resolved();
    scene.output.plots = false;
    let text = serde_json::to_string(&scene).expect("a scene serialises");
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    format!("{hash:016x}")
}

/// A shard `K/N` (1 ≤ K ≤ N): the points whose index is K − 1 modulo N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub k: usize,
    /// N.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = SweepError;
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::Shard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if k < 1 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    /// Whether this shard runs `point`.
    pub fn contains(&self, point: &Point) -> bool {
        point.index % self.n == self.k - 1
    }

    /// The shard of this task of a SLURM job array, from the variables SLURM sets in each
    /// task (`var` reads one, e.g. `|v| std::env::var(v).ok()`): task `SLURM_ARRAY_TASK_ID`
    /// of the array `SLURM_ARRAY_TASK_MIN`–`SLURM_ARRAY_TASK_MAX` in steps of
    /// `SLURM_ARRAY_TASK_STEP` (1 when unset) is shard (ID − MIN)/STEP + 1 of
    /// (MAX − MIN)/STEP + 1, so `--array=1-16` gives K = ID of N = 16, as `--shard ID/16`.
    /// Without MIN and MAX, `SLURM_ARRAY_TASK_COUNT` gives N and MIN is taken as 1 when
    /// ID ≥ 1, else 0. An array given as a list (`--array=1,4,9`) is refused unless it is
    /// such a range, since its tasks would not cover every scene.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Shard, SweepError> {
        let bad = |why: String| SweepError::Slurm(why);
        let number = |name: &str| -> Result<Option<usize>, SweepError> {
            match var(name) {
                None => Ok(None),
                Some(v) => {
                    v.trim().parse().map(Some).map_err(|_| bad(format!("{name} = {v:?} is not a non-negative integer")))
                }
            }
        };
        let Some(id) = number("SLURM_ARRAY_TASK_ID")? else {
            return Err(bad("SLURM_ARRAY_TASK_ID is not set: not a SLURM array job (use --shard K/N)".into()));
        };
        let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let count = number("SLURM_ARRAY_TASK_COUNT")?;
        let (min, n) = match (number("SLURM_ARRAY_TASK_MIN")?, number("SLURM_ARRAY_TASK_MAX")?, count) {
            (Some(min), Some(max), _) if min <= id && id <= max => (min, (max - min) / step + 1),
            (Some(min), Some(max), _) => {
                return Err(bad(format!("SLURM_ARRAY_TASK_ID = {id} is outside {min}-{max}")));
            }
            (_, _, Some(count)) if count >= 1 => (usize::from(id >= 1), count),
            _ => {
                return Err(bad(
                    "SLURM_ARRAY_TASK_MIN/MAX or SLURM_ARRAY_TASK_COUNT is not set: not a SLURM array job".into()
                ))
            }
        };
        if (id - min) % step != 0 || count.is_some_and(|c| c != n) || (id - min) / step >= n {
            return Err(bad(format!(
                "the array (task {id}, from {min} in steps of {step}, {} tasks) is not a plain range: \
                 use --array=1-N, or --shard K/N",
                count.unwrap_or(n)
            )));
        }
        Ok(Shard { k: (id - min) / step + 1, n })
    }
}

/// One line of `results.jsonl`: what a sweep scene gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// [`Point::key`].
    pub key: String,
    /// [`Point::index`].
    pub index: usize,
    /// The axis values, in the order of the axes.
    pub parameters: serde_json::Map<String, serde_json::Value>,
    /// The scene's files, relative to the sweep directory: `runs/` and [`run_name`] (the
    /// key instead of the name in records written before names); `None` when no files were
    /// written, as by [`Record::new`].
    #[serde(default)]
    pub run_dir: Option<String>,
    /// How the run ended; when not [`RecordStatus::Ok`], `failure` says why.
    pub status: RecordStatus,
    /// "end-time", "progress" or "steady-state"; `None` after a failure.
    pub stop_reason: Option<String>,
    /// τ at which the run ended.
    pub tau_end: f64,
    /// First τ of each progress level reached.
    pub t_progress: BTreeMap<String, f64>,
    /// Centroids at `tau_end`.
    pub final_centroids: Option<CentroidRow>,
    /// z_A − z_B at `tau_end`.
    pub separation: Option<f64>,
    /// Interface width of the final profile, X from −0.4 to 0.4 (`model::interface_width`); `None` without saturation.
    pub interface_width: Option<f64>,
    /// max |X − X∞| at `tau_end`.
    pub steady_state_error: f64,
    /// Drift of the weighted mean of X.
    pub conservation_error: f64,
    /// Integrator counters.
    pub stats: Stats,
    /// Integration wall time, seconds.
    pub wall_seconds: f64,
    /// When the scene finished, RFC 3339 in UTC (`2026-12-15T09:44:39.520Z`): of two records
    /// of one scene, joins keep the one that finished last. `None` in records written before
    /// this field, which count as older than any other.
    #[serde(default)]
    pub finished: Option<String>,
    /// The solver failure, if any.
    pub failure: Option<String>,
    /// Warnings about the physics or the request.
    pub warnings: Vec<String>,
}

impl Record {
    /// The record of a point's run. A point is a validated scene, but a run can still find its
    /// numbers not computable (a non-finite solution): that record has the status
    /// [`RecordStatus::NotComputable`], the reason in `failure`, and no figures (zeros, empty progress).
    pub fn new(point: &Point, result: &Result<Solution, Error>) -> Record {
        let (solution, stop_reason, failure) = match result {
            Ok(s) => (s, Some(s.stop.kind().to_string()), None),
            Err(e @ Error::Solver { partial, .. }) => (&**partial, None, Some(e.to_string())),
            Err(e @ Error::Scene(_)) => return Record::not_computable(point, e.to_string()),
        };
        let final_centroids = solution.centroids.last().copied();
        Record {
            key: point.key.clone(),
            index: point.index,
            parameters: point.parameters.clone(),
            run_dir: None,
            status: if failure.is_none() { RecordStatus::Ok } else { RecordStatus::SolverFailure },
            stop_reason,
            tau_end: solution.tau_end,
            t_progress: solution.t_progress(),
            final_centroids,
            separation: final_centroids.map(|c| c.z_a - c.z_b),
            interface_width: interface_width(&solution.final_state.to_vec(), &solution.z.to_vec()),
            steady_state_error: solution.steady_state_error,
            conservation_error: solution.conservation_error,
            stats: solution.stats,
            wall_seconds: solution.wall_seconds,
            finished: now(),
            failure,
            warnings: solution.warnings.iter().map(|w| w.to_string()).collect(),
        }
    }

    fn not_computable(point: &Point, why: String) -> Record {
        Record {
            key: point.key.clone(),
            index: point.index,
            parameters: point.parameters.clone(),
            run_dir: None,
            status: RecordStatus::NotComputable,
            stop_reason: None,
            tau_end: 0.0,
            t_progress: Default::default(),
            final_centroids: None,
            separation: None,
            interface_width: None,
            steady_state_error: 0.0,
            conservation_error: 0.0,
            stats: Stats::default(),
            wall_seconds: 0.0,
            finished: now(),
            failure: Some(why),
            warnings: Vec::new(),
        }
    }

    /// Whether the scene ran to its stop without a solver failure.
    pub fn is_ok(&self) -> bool {
        self.status == RecordStatus::Ok
    }

    /// Whether this record finished after `other` (see [`Record::finished`]); a time that
    /// does not parse counts as none.
    pub fn is_newer(&self, other: &Record) -> bool {
        let at = |r: &Record| r.finished.as_deref().and_then(|t| t.parse::<jiff::Timestamp>().ok());
        at(self) > at(other)
    }
}

/// How a sweep's scene ended, [`Record::status`]; in `results.jsonl` as "ok", "solver-failure"
/// or "not-computable".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum RecordStatus {
    /// The scene ran to its stop.
    Ok,
    /// A solver failure: the record's figures are those of the partial solution.
    SolverFailure,
    /// The solution was not finite: a failure that a rerun repeats, and a record without figures.
    NotComputable,
}

/// The time a record is finished, with fixed precision so that the text sorts as the time does.
fn now() -> Option<String> {
    Some(format!("{:.3}", jiff::Timestamp::now()))
}

/// Longest [`run_name`], in bytes: far below the 255 of common file systems, so that the
/// path of a file in it stays short too.
pub const MAX_RUN_NAME: usize = 120;

/// The name of a scene's folder: its index, zero-padded to the digits of `total` (at least
/// 4), and its axis values, `0007-slope_deg=20.0,size_ratio=1.3`. Characters other than
/// ASCII letters, digits and `._=,+-` become `_`, so the name has no `/` and needs no
/// quoting; a name longer than [`MAX_RUN_NAME`] is cut and ends with the key, which keeps it
/// unique. Two different scenes can still share a name (two sweeps into one directory);
/// `output` then appends the key to the later one.
pub fn run_name(point: &Point, total: usize) -> String {
    let width = total.saturating_sub(1).to_string().len().max(4);
    let values: Vec<String> = point
        .parameters
        .iter()
        .map(|(k, v)| match v {
            serde_json::Value::String(s) => format!("{k}={s}"),
            v => format!("{k}={v}"),
        })
        .collect();
    let name = format!("{:0width$}-{}", point.index, values.join(","));
    let mut name: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || "._=,+-".contains(c) { c } else { '_' }).collect();
    if name.len() > MAX_RUN_NAME {
        name.truncate(MAX_RUN_NAME - point.key.len() - 1);
        name.push('-');
        name.push_str(&point.key);
    }
    name
}

/// Computes `points` in parallel on rayon's current thread pool (run it inside
/// `ThreadPoolBuilder::build()?.install` to choose the number of threads). `each` receives
/// every point with its result as soon as that is computed, on the thread that computed it,
/// so it can store or report it at once; what it returns comes back in the order of `points`.
pub fn run<P, T>(points: &[P], each: impl Fn(&Point, Result<Solution, Error>) -> T + Sync) -> Vec<T>
where
    P: Borrow<Point> + Sync,
    T: Send,
{
    run_with(points, |_| (), each)
}

/// [`run`], with each point's run watched by the observer `observer` makes for it, e.g. one
/// whose [`Observer::interrupt`] flag stops the whole sweep.
pub fn run_with<P, T, O>(
    points: &[P],
    observer: impl Fn(&Point) -> O + Sync,
    each: impl Fn(&Point, Result<Solution, Error>) -> T + Sync,
) -> Vec<T>
where
    P: Borrow<Point> + Sync,
    T: Send,
    O: Observer,
{
    points
        .par_iter()
        .map(|p| {
            let p = p.borrow();
            each(p, simulate_with(&p.scene, &mut observer(p)))
        })
        .collect()
}

/// A line of `results.jsonl` that is not a record.
#[derive(Debug, Clone, PartialEq)]
pub struct Damaged {
    /// Line number, from 1.
    pub line: usize,
    /// Why it is not a record; "cut short" for a last line without its newline.
    pub why: String,
}

/// The contents of a `results.jsonl`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Parsed {
    /// The records, in the order of the file (a scene can occur twice: see [`join`]).
    pub records: Vec<Record>,
    /// Complete lines that are not records.
    pub damaged: Vec<Damaged>,
    /// A last line without its newline: a write that was interrupted (the process was
    /// killed, or the disk filled) and never finished. Its scene is not done.
    pub cut: Option<Damaged>,
    /// Length in bytes of the complete lines, up to the cut line.
    pub complete: usize,
}

/// Parses `results.jsonl` text. Every complete line is a record or damaged; a record must
/// keep its files in a folder of `runs/`, and its key, the folder of records without
/// `run_dir`, must be one plain name too.
pub fn parse_records(text: &str) -> Parsed {
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let mut parsed = Parsed { complete, ..Parsed::default() };
    for (i, line) in text[..complete].lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let record = serde_json::from_str::<Record>(line).map_err(|e| e.to_string()).and_then(|r| match &r.run_dir {
            Some(d) if !is_run_dir(d) => Err(format!("run_dir {:?} is not runs/NAME", crate::text::echo(d))),
            _ if !is_run_dir(&format!("runs/{}", r.key)) => {
                Err(format!("key {:?} is not a plain name", crate::text::echo(&r.key)))
            }
            _ => Ok(r),
        });
        match record {
            Ok(r) => parsed.records.push(r),
            Err(why) => parsed.damaged.push(Damaged { line: i + 1, why }),
        }
    }
    if complete < text.len() {
        parsed.cut = Some(Damaged { line: text[..complete].lines().count() + 1, why: "cut short".into() });
    }
    parsed
}

/// `runs/NAME` with one plain component, so that a record cannot point outside its sweep.
fn is_run_dir(dir: &str) -> bool {
    dir.strip_prefix("runs/").is_some_and(|name| {
        !name.is_empty() && name != "." && name != ".." && name.chars().all(|c| c != '/' && c != '\\' && c != '\0')
    })
}

/// The points not yet in `done`; with `retry_failed`, also those whose record is a failure.
pub fn remaining<'a>(points: &'a [Point], done: &[Record], retry_failed: bool) -> Vec<&'a Point> {
    let keys: HashSet<&str> = done.iter().filter(|r| !retry_failed || r.is_ok()).map(|r| r.key.as_str()).collect();
    points.iter().filter(|p| !keys.contains(p.key.as_str())).collect()
}

/// The union of record sets, one record per key: the newest (see [`Record::is_newer`]), and
/// of equally new ones (copies of one record, as two merges of one shard give) the first. Each comes with the position of its set; they are in product order
/// (index, then key, since sets from different sweeps can share indices).
pub fn join(sets: impl IntoIterator<Item = Vec<Record>>) -> Vec<(usize, Record)> {
    let mut by_key: HashMap<String, (usize, Record)> = HashMap::new();
    for (set, records) in sets.into_iter().enumerate() {
        for r in records {
            match by_key.get(&r.key) {
                Some((_, kept)) if !r.is_newer(kept) => {}
                _ => {
                    by_key.insert(r.key.clone(), (set, r));
                }
            }
        }
    }
    let mut all: Vec<(usize, Record)> = by_key.into_values().collect();
    all.sort_by(|(_, a), (_, b)| a.index.cmp(&b.index).then_with(|| a.key.cmp(&b.key)));
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error(text: &str) -> String {
        match Sweep::from_toml(text).and_then(|s| s.expand()) {
            Ok(_) => panic!("{text:?} was accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_scene_found_not_computable_is_a_failed_record_not_a_panic() {
        let point = Sweep::from_toml("[axes]\nslope_deg = [25.0]").unwrap().expand().unwrap().remove(0);
        let error = Error::Scene(SceneError::not_computable("the solution's z_a is NaN".into(), "the physics"));
        let r = Record::new(&point, &Err(error));
        assert_eq!((r.status, r.is_ok()), (RecordStatus::NotComputable, false));
        assert!(r.failure.as_deref().is_some_and(|f| f.contains("z_a is NaN")), "{:?}", r.failure);
        let back: Record = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(back.key, point.key);
    }

    #[test]
    fn product_varies_the_first_axis_slowest() {
        let s = Sweep::from_toml(
            "[base]\nsize_ratio = 1.2\n[axes]\nslope_deg = [20.0, 25.0]\n\"grid.cells\" = { from = 10, to = 30, count = 3 }",
        )
        .unwrap();
        let p = s.expand().unwrap();
        let got: Vec<(f64, usize, f64)> =
            p.iter().map(|p| (p.scene.physics.slope_deg, p.scene.grid.cells, p.scene.physics.size_ratio)).collect();
        let want =
            [(20.0, 10, 1.2), (20.0, 20, 1.2), (20.0, 30, 1.2), (25.0, 10, 1.2), (25.0, 20, 1.2), (25.0, 30, 1.2)];
        assert_eq!(got, want);
        assert_eq!(p[4].parameters["grid.cells"], serde_json::json!(20));
        assert!(p.iter().enumerate().all(|(i, p)| p.index == i));
    }

    #[test]
    fn ranges_are_linear_or_geometric() {
        let s = Sweep::from_toml("[axes]\nslope_deg = { from = 10.0, to = 30.0, count = 5 }\nmass_ratio = { from = 1, to = 100.0, count = 3, spacing = \"log\" }").unwrap();
        let f = |a: &Axis| a.values.iter().map(|v| v.as_float().unwrap()).collect::<Vec<_>>();
        assert_eq!(f(&s.axes[0]), [10.0, 15.0, 20.0, 25.0, 30.0]);
        let m = f(&s.axes[1]);
        assert!((m[1] - 10.0).abs() < 1e-12 && m[2] == 100.0, "{m:?}");
    }

    #[test]
    fn keys_are_stable_and_tell_scenes_apart() {
        let a = Scene::default();
        let mut b = Scene::default();
        b.physics.slope_deg = 25.000001;
        assert_eq!(scene_key(&a), scene_key(&a.clone()));
        assert_ne!(scene_key(&a), scene_key(&b));
        // A default filled in explicitly is the same scene.
        assert_eq!(scene_key(&a), scene_key(&a.resolved()));
    }

    /// Bad axes give one-line errors naming the axis or field, and the allowed values.
    #[test]
    fn bad_sweeps_name_their_axis() {
        for (text, names) in [
            ("[axes]\nslope_deg = []", &["`slope_deg`", "empty"][..]),
            ("[axes]\nslope_deg = 20", &["`slope_deg`", "list of values"]),
            ("[axes]\nslope_deg = { from = 10, to = 20 }", &["`slope_deg`", "count"]),
            ("[axes]\nslope_deg = { from = 10, to = 20, count = 0 }", &["`slope_deg`", "[1, 1000000]"]),
            (
                "[axes]\nslope_deg = { from = 10, to = 20, count = 3, step = 1 }",
                &["`slope_deg`", "unknown range key `step`"],
            ),
            ("[axes]\n\"grid.cells\" = { from = 10, to = 11, count = 5 }", &["`grid.cells`", "distinct"]),
            ("[axes]\nslope_deg = [20.0, 95.0]", &["slope_deg = 95.0", "`slope_deg`", "(0, 90)"]),
            ("[axes]\nslope = [20.0]", &["slope = 20.0", "unknown field `slope`"]),
            ("[axes]\n\"grid.cells\" = [1.5]", &["grid.cells = 1.5", "`grid.cells`"]),
            ("[base]\nmodel = \"dry\"\n[axes]\n\"model.x\" = [1]", &["`model.x`", "`model` is not a table"]),
            ("[axes]\n\"model.x\" = [1]", &["model.x = 1", "`model`", "dry"]),
            ("[axes]\nslope_deg = [20.0, 20.0]", &["slope_deg = 20.0", "same scene"]),
            ("[base]\nslope_deg = 20.0", &["`axes`", "missing"]),
            ("base = 3\n[axes]\nslope_deg = [20.0]", &["`base`", "expected a table"]),
            ("[axis]\nslope_deg = [20.0]", &["`axis`", "unknown"]),
            ("[base]\nrestitution = 2.0\n[axes]\nslope_deg = [20.0]", &["`restitution`"]),
        ] {
            let e = error(text);
            for n in names {
                assert!(e.contains(n), "{text:?} gave {e:?}, which does not contain {n:?}");
            }
            assert!(!e.contains('\n'), "{e:?} is not one line");
        }
    }

    #[test]
    fn shards_partition_the_points() {
        let s = Sweep::from_toml("[axes]\nslope_deg = { from = 20.0, to = 30.0, count = 7 }").unwrap();
        let p = s.expand().unwrap();
        let mut seen: Vec<usize> = (1..=3)
            .flat_map(|k| {
                let shard: Shard = format!("{k}/3").parse().unwrap();
                p.iter().filter(move |q| shard.contains(q)).map(|q| q.index)
            })
            .collect();
        seen.sort();
        assert_eq!(seen, (0..7).collect::<Vec<_>>());
        for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().unwrap_err().to_string().contains("1 ≤ K ≤ N"));
        }
    }

    fn record(key: &str, index: usize, finished: Option<&str>) -> Record {
        Record {
            key: key.into(),
            index,
            parameters: serde_json::Map::new(),
            run_dir: Some(format!("runs/{index:04}-x")),
            status: RecordStatus::Ok,
            stop_reason: Some("end-time".into()),
            tau_end: 1.0,
            t_progress: BTreeMap::new(),
            final_centroids: None,
            separation: None,
            interface_width: None,
            steady_state_error: 0.0,
            conservation_error: 0.0,
            stats: Stats::default(),
            wall_seconds: 0.0,
            finished: finished.map(String::from),
            failure: None,
            warnings: vec![],
        }
    }

    #[test]
    fn an_interrupted_last_line_is_cut_and_a_bad_line_damaged() {
        let r = record("k", 3, Some("2026-12-15T09:44:39.52Z"));
        let line = serde_json::to_string(&r).unwrap() + "\n";
        let parsed = parse_records(&format!("{line}{}", &line[..10]));
        assert_eq!((parsed.records, parsed.complete), (vec![r.clone()], line.len()));
        assert_eq!(parsed.cut, Some(Damaged { line: 2, why: "cut short".into() }));
        assert!(parsed.damaged.is_empty());

        let outside = line.replace("runs/0003-x", "runs/../../etc");
        let parsed = parse_records(&format!("{{\n{line}\n{outside}"));
        assert_eq!(parsed.records, vec![r.clone()]);
        let lines: Vec<usize> = parsed.damaged.iter().map(|d| d.line).collect();
        assert_eq!(lines, [1, 4], "{:?}", parsed.damaged);
        assert!(parsed.damaged[1].why.contains("not runs/NAME"));
        assert_eq!(parsed.cut, None);

        // Without run_dir the key names the folder: it cannot lead outside either.
        let mut keyed = serde_json::to_value(&r).unwrap();
        keyed["key"] = "../../etc".into();
        keyed.as_object_mut().unwrap().remove("run_dir");
        let parsed = parse_records(&format!("{keyed}\n"));
        assert!(parsed.records.is_empty() && parsed.damaged[0].why.contains("not a plain name"), "{parsed:?}");
    }

    /// A record written before `run_dir` and `finished` existed still reads, as the oldest.
    #[test]
    fn old_records_read_and_lose_to_timed_ones() {
        let mut old = serde_json::to_value(record("k", 0, None)).unwrap();
        old.as_object_mut().unwrap().remove("run_dir");
        old.as_object_mut().unwrap().remove("finished");
        let parsed = parse_records(&format!("{old}\n"));
        assert_eq!(parsed.records.len(), 1);
        let old = &parsed.records[0];
        assert_eq!((old.run_dir.as_deref(), old.finished.as_deref()), (None, None));
        let new = record("k", 0, Some("2020-01-01T00:00:00Z"));
        assert!(new.is_newer(old) && !old.is_newer(&new) && !new.is_newer(&new));
    }

    /// Finishing times have a fixed form, so that they also sort as text.
    #[test]
    fn finishing_times_are_utc_to_the_millisecond() {
        let p = Sweep::from_toml("[base]\ngrid.cells = 20\ntime.end = 10.0\n[axes]\nslope_deg = [25.0]").unwrap();
        let records = run(&p.expand().unwrap(), |point, result| Record::new(point, &result));
        let t = records[0].finished.clone().unwrap();
        let digits = |r: std::ops::Range<usize>| t[r].bytes().all(|b| b.is_ascii_digit());
        assert!(t.len() == 24 && &t[19..20] == "." && digits(20..23) && t.ends_with('Z'), "{t}");
        assert!(t.parse::<jiff::Timestamp>().is_ok());
    }

    /// The newest record of a scene wins whatever set it is in; of equally new ones, the first.
    #[test]
    fn a_join_keeps_the_newest_record_of_each_scene() {
        let t = |s: &str| Some(format!("2026-12-15T10:00:{s}Z"));
        let a = vec![record("x", 1, t("05").as_deref()), record("y", 0, t("01").as_deref())];
        let b = vec![record("x", 1, t("03").as_deref()), record("y", 0, t("01").as_deref())];
        let c = vec![record("z", 0, None), record("x", 1, t("04.999").as_deref())];
        let joined = join([a, b, c]);
        let got: Vec<(usize, &str, Option<&str>)> =
            joined.iter().map(|(s, r)| (*s, r.key.as_str(), r.finished.as_deref())).collect();
        let (f1, f5) = (t("01"), t("05"));
        assert_eq!(got, [(0, "y", f1.as_deref()), (2, "z", None), (0, "x", f5.as_deref())]);
    }

    #[test]
    fn failed_scenes_are_rerun_only_when_asked() {
        let s = Sweep::from_toml("[axes]\nslope_deg = [20.0, 21.0, 22.0]").unwrap();
        let p = s.expand().unwrap();
        let mut failed = record(&p[1].key, 1, None);
        failed.status = RecordStatus::SolverFailure;
        let done = [record(&p[0].key, 0, None), failed];
        let left = |retry| remaining(&p, &done, retry).iter().map(|p| p.index).collect::<Vec<_>>();
        assert_eq!((left(false), left(true)), (vec![2], vec![1, 2]));
    }

    #[test]
    fn run_names_are_readable_plain_and_bounded() {
        let s = Sweep::from_toml(
            "[base]\nmodel = \"wet\"\n[axes]\nslope_deg = [20.0, 21.5]\nsize_ratio = [1.3]\n\"time.outputs\" = [[1.0, 2.0]]",
        )
        .unwrap();
        let p = s.expand().unwrap();
        assert_eq!(run_name(&p[1], 2), "0001-slope_deg=21.5,size_ratio=1.3,time.outputs=_1.0,2.0_");
        assert_eq!(run_name(&p[1], 123_456), "000001-slope_deg=21.5,size_ratio=1.3,time.outputs=_1.0,2.0_");
        let mut odd = p[0].clone();
        odd.parameters.insert("label".into(), serde_json::json!("a/../b c:*"));
        assert!(run_name(&odd, 2).ends_with(",label=a_.._b_c__"), "{}", run_name(&odd, 2));
        let long = format!(
            "[axes]\n\"time.outputs\" = [[{}]]",
            (1..60).map(|k| format!("{k}.0")).collect::<Vec<_>>().join(",")
        );
        let p = Sweep::from_toml(&long).unwrap().expand().unwrap();
        let name = run_name(&p[0], 1);
        assert_eq!(name.len(), MAX_RUN_NAME);
        assert!(name.starts_with("0000-time.outputs=_1.0,2.0,") && name.ends_with(&format!("-{}", p[0].key)), "{name}");
    }

    /// `--shard auto` picks the shard `--shard K/N` names for the same task.
    #[test]
    fn slurm_array_variables_give_the_shard() {
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        };
        let shard = |vars| Shard::from_slurm(env(vars));
        let s = |k, n| Ok(Shard { k, n });
        assert_eq!(
            shard(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "16")]),
            s(3, 16)
        );
        assert_eq!(
            shard(&[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_ARRAY_TASK_MAX", "3")]),
            s(1, 4)
        );
        assert_eq!(shard(&[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")]), s(4, 4));
        assert_eq!(shard(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4")]), s(3, 4));
        assert_eq!(
            shard(&[
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_MAX", "6"),
                ("SLURM_ARRAY_TASK_STEP", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]),
            s(3, 4)
        );
        for (vars, says) in [
            (&[][..], "not a SLURM array job"),
            (&[("SLURM_ARRAY_TASK_ID", "2")][..], "not a SLURM array job"),
            (&[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "4")][..], "not a non-negative integer"),
            (
                &[("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "4")][..],
                "outside",
            ),
            // --array=1,4,9: MIN 1, MAX 9, COUNT 3.
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "4"),
                    ("SLURM_ARRAY_TASK_MIN", "1"),
                    ("SLURM_ARRAY_TASK_MAX", "9"),
                    ("SLURM_ARRAY_TASK_COUNT", "3"),
                ][..],
                "not a plain range",
            ),
        ] {
            let e = Shard::from_slurm(env(vars)).unwrap_err().to_string();
            assert!(e.contains(says) && !e.contains('\n'), "{vars:?} gave {e}");
        }
    }
}
