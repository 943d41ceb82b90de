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

use crate::model::interface_width;
use crate::scene::{one_line, set_dotted, Scene, SceneError};
use crate::solver::Stats;
use crate::{CentroidRow, Error, Solution};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};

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
    #[error("shard `{0}`: expected K/N with 1 ≤ K ≤ N")]
    Shard(String),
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
        Sweep::from_table(text.parse().map_err(|e: toml::de::Error| SweepError::Syntax(one_line(&e)))?)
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
    /// "ok", or "solver-failure" (then `failure` says why and the rest is partial).
    pub status: String,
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
    /// The solver failure, if any.
    pub failure: Option<String>,
    /// Warnings about the physics or the request.
    pub warnings: Vec<String>,
}

impl Record {
    /// The record of a point's run. A scene error cannot occur: points are validated.
    pub fn new(point: &Point, result: &Result<Solution, Error>) -> Record {
        let (solution, stop_reason, failure) = match result {
            Ok(s) => (s, Some(s.stop.kind().to_string()), None),
            Err(e @ Error::Solver { partial, .. }) => (&**partial, None, Some(e.to_string())),
            Err(e @ Error::Scene(_)) => unreachable!("sweep points are validated: {e}"),
        };
        let final_centroids = solution.centroids.last().copied();
        Record {
            key: point.key.clone(),
            index: point.index,
            parameters: point.parameters.clone(),
            status: if failure.is_none() { "ok" } else { "solver-failure" }.into(),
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
            failure,
            warnings: solution.warnings.iter().map(|w| w.to_string()).collect(),
        }
    }
}

/// Parses `results.jsonl` text. A last line without its newline is an interrupted write and
/// is ignored; the returned length is that of the complete lines.
pub fn parse_records(text: &str) -> Result<(Vec<Record>, usize), String> {
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let records = text[..complete]
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| format!("line {}: {e}", i + 1)))
        .collect::<Result<_, _>>()?;
    Ok((records, complete))
}

/// The points not yet in `done`.
pub fn remaining<'a>(points: &'a [Point], done: &[Record]) -> Vec<&'a Point> {
    let keys: HashSet<&str> = done.iter().map(|r| r.key.as_str()).collect();
    points.iter().filter(|p| !keys.contains(p.key.as_str())).collect()
}

/// The union of record sets by key, the first of duplicates kept, in product order.
pub fn merge(sets: impl IntoIterator<Item = Vec<Record>>) -> Vec<Record> {
    let mut seen = HashSet::new();
    let mut all: Vec<Record> = sets.into_iter().flatten().filter(|r| seen.insert(r.key.clone())).collect();
    all.sort_by_key(|r| r.index);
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

    #[test]
    fn an_interrupted_last_line_is_ignored() {
        let r = Record {
            key: "k".into(),
            index: 3,
            parameters: serde_json::Map::new(),
            status: "ok".into(),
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
            failure: None,
            warnings: vec![],
        };
        let line = serde_json::to_string(&r).unwrap() + "\n";
        let text = format!("{line}{}", &line[..10]);
        let (records, len) = parse_records(&text).unwrap();
        assert_eq!((records, len), (vec![r], line.len()));
        assert!(parse_records("{\n").unwrap_err().starts_with("line 1"));
    }
}
