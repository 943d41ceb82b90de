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
//! A sweep has at most [`MAX_SCENES`] scenes, and none of them is held before it runs: a range
//! axis keeps its four numbers, not its values, and [`Sweep::point`] makes the scene of one
//! index. [`Sweep::plan`] ([`Sweep::keyed`], then [`Keyed::plan`]) checks what can be checked before the first scene (the first scene
//! and the last value of every axis validated, and every scene of the shard deserialised and
//! keyed, about 5 µs of CPU each: a repeated scene is refused there) and finds what is left to run;
//! [`run()`] validates each scene when its turn comes and computes the scenes in parallel
//! ([`run_with`] with an observer per run). [`Record::new`] turns each result into the line
//! `results.jsonl` holds, without touching a file: `output` keeps the files.
//!
//! ```
//! use grainsort::sweep::{self, Record, Sweep};
//!
//! let sweep = Sweep::from_toml("[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\nslope_deg = [24.0, 26.0]")?;
//! let plan = sweep.plan(None, &[], false, None)?;
//! let ran = sweep::run(&sweep, &plan.todo, |point, result| Record::new(point, &result))?;
//! assert!(ran.results.iter().all(|r| r.is_ok()));
//! assert_eq!(ran.results[1].parameters["slope_deg"], 26.0);
//! # Ok::<(), grainsort::sweep::SweepError>(())
//! ```

mod axis;
mod record;
mod run;
mod shard;

pub use axis::{Axis, Range, Values};
pub use record::{join, parse_records, run_name, Damaged, Parsed, Record, RecordStatus, MAX_RUN_NAME};
pub use run::{run, run_with, Ran};
pub use shard::Shard;

use crate::scene::{set_dotted, toml_error, Scene, SceneError};
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Most scenes one sweep may have. Before its first scene a sweep keys every scene it will run
/// (about 5 µs of CPU and 16 bytes each: 50 s and 160 MB at this size), and each scene leaves a
/// line of `results.jsonl` (about 1 kB) and a folder, which a merge reads back whole: 10 GB and
/// 10⁷ folders at this size, as much as one node's disk and memory sensibly hold. It covers the
/// 10⁶–10⁷ scenes of the largest cluster studies; a larger study is several sweep files.
pub const MAX_SCENES: usize = 10_000_000;

/// Most threads a sweep (or `grainsort stress`) runs on, the `jobs` of the command line and of
/// Python: as many as the largest nodes have cores. At least 1; absent means one per core.
pub const MAX_JOBS: usize = 4096;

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
    /// The product of the axes has more than [`MAX_SCENES`] scenes.
    #[error(
        "sweep axes {axes} give {scenes} scenes, more than the {MAX_SCENES} one sweep may have: split the study \
         into several sweep files"
    )]
    TooLarge {
        /// Each axis with its count, `slope_deg (1000000) × alpha (1000000)`.
        axes: String,
        /// The product, or `more than 3.4e38`.
        scenes: String,
    },
    /// One scene of the product is invalid, or repeats an earlier one.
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
    /// The interrupt flag given to [`Sweep::plan`] was set.
    #[error("sweep interrupted")]
    Interrupted,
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
    /// The validated scene; not validated only where [`run_with`] hands a point over with the
    /// result `Err(Error::Scene(_))`, the scene's refusal.
    pub scene: Scene,
    /// Stable identity: a hash of the resolved scene.
    pub key: String,
}

/// True when a TOML text is a sweep (it has `[base]` or `[axes]`) rather than a scene.
pub fn is_sweep(table: &toml::Table) -> bool {
    table.contains_key("base") || table.contains_key("axes")
}

/// What is left to do of a sweep, or of one shard of it: [`Sweep::plan`].
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Scenes in the sweep.
    pub total: usize,
    /// Scenes in the shard (every scene without one).
    pub shard_scenes: usize,
    /// The indices of the shard's scenes to run, in order.
    pub todo: Vec<usize>,
    /// Scenes of the shard whose record is kept: done, not run again.
    pub done: usize,
    /// Of those, the scenes whose record is a failure.
    pub failed: usize,
    /// Records given that belong to no scene of the sweep.
    pub strangers: usize,
}

impl Sweep {
    /// Parses a sweep file; [`Sweep::plan`] and [`Sweep::point`] validate its scenes.
    pub fn from_toml(text: &str) -> Result<Sweep, SweepError> {
        Sweep::from_table(text.parse().map_err(|e: toml::de::Error| SweepError::Syntax(toml_error(text, &e)))?)
    }

    /// A sweep from the table of a sweep file, with `base` and `axes`, of at most
    /// [`MAX_SCENES`] scenes; [`Sweep::plan`] and [`Sweep::point`] validate its scenes.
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
        let sweep = Sweep { base, axes };
        sweep.scenes()?;
        Ok(sweep)
    }

    /// The number of scenes, the product of the axes' counts; an error naming each axis with
    /// its count when it is more than [`MAX_SCENES`].
    pub fn scenes(&self) -> Result<usize, SweepError> {
        let product = self.axes.iter().try_fold(1usize, |n, a| n.checked_mul(a.values.len()));
        match product {
            Some(n) if n <= MAX_SCENES => Ok(n),
            _ => {
                let exact = self.axes.iter().try_fold(1u128, |n, a| n.checked_mul(a.values.len() as u128));
                Err(SweepError::TooLarge {
                    axes: self.counts(),
                    scenes: exact.map_or(format!("more than {:.1e}", u128::MAX as f64), |n| n.to_string()),
                })
            }
        }
    }

    /// Each axis with its count, `slope_deg (1000000) × alpha (1000000)`, for messages.
    pub fn counts(&self) -> String {
        self.axes.iter().map(|a| format!("{} ({})", a.key, a.values.len())).collect::<Vec<_>>().join(" × ")
    }

    /// The scene at `index` of the product (the first axis varies slowest), validated.
    pub fn point(&self, index: usize) -> Result<Point, SweepError> {
        let (point, assignment) = self.unvalidated(index)?;
        point.scene.validate().map_err(|source| SweepError::Scene { assignment, source })?;
        Ok(point)
    }

    /// The point at `index`, its scene deserialised but not validated, and its assignment
    /// (`key = value, …`) for errors.
    fn unvalidated(&self, index: usize) -> Result<(Point, String), SweepError> {
        let mut parameters = serde_json::Map::new();
        let mut assignment = Vec::new();
        let table = self.table(index, |key, value| {
            assignment.push(format!("{key} = {value}"));
            parameters.insert(key.to_string(), serde_json::to_value(value).expect("TOML values are JSON values"));
        })?;
        let assignment = assignment.join(", ");
        let scene = Scene::deserialize_table(table)
            .map_err(|source| SweepError::Scene { assignment: assignment.clone(), source })?;
        let key = format!("{:016x}", scene_hash(&scene));
        Ok((Point { index, parameters, scene, key }, assignment))
    }

    /// The scene table at `index`, each axis key and value shown to `label` as it is set.
    fn table(&self, index: usize, mut label: impl FnMut(&str, &toml::Value)) -> Result<toml::Table, SweepError> {
        let total = self.scenes()?;
        let mut table = self.base.clone();
        let mut rest = index;
        for (a, stride) in self.axes.iter().zip(self.strides()) {
            let value = a.values.get(rest / stride).ok_or_else(|| SweepError::Axis {
                axis: a.key.clone(),
                why: format!("no scene {index} in a sweep of {total}"),
            })?;
            rest %= stride;
            label(&a.key, &value);
            set_dotted(&mut table, &a.key, value).map_err(|why| SweepError::Axis { axis: a.key.clone(), why })?;
        }
        Ok(table)
    }

    /// The hash of [`Point::key`] of the scene at `index`, without validating it; the error
    /// names the scene's axis values.
    fn key_hash(&self, index: usize) -> Result<u64, SweepError> {
        match Scene::deserialize_table(self.table(index, |_, _| ())?) {
            Ok(scene) => Ok(scene_hash(&scene)),
            Err(_) => self.unvalidated(index).map(|(point, _)| scene_hash(&point.scene)),
        }
    }

    /// How many scenes of the product each value of each axis spans.
    fn strides(&self) -> Vec<usize> {
        let mut strides: Vec<usize> =
            self.axes.iter().rev().scan(1, |s, a| Some(std::mem::replace(s, *s * a.values.len()))).collect();
        strides.reverse();
        strides
    }

    /// What is left to run of `shard` (every scene without one), given the records already
    /// `done`: [`Sweep::keyed`], then [`Keyed::plan`].
    pub fn plan(
        &self,
        shard: Option<Shard>,
        done: &[Record],
        retry_failed: bool,
        interrupt: Option<&AtomicBool>,
    ) -> Result<Plan, SweepError> {
        self.keyed(shard, interrupt)?.plan(done, retry_failed, interrupt)
    }

    /// The scenes of `shard` (every scene without one), checked as far as they can be without
    /// running them, on rayon's current pool:
    ///
    /// - the first scene and the last value of every axis (the other axes at their first) are
    ///   validated, so that a bad base or a value out of range is refused at once;
    /// - every scene of the shard is deserialised and keyed (about 5 µs of CPU each, on all
    ///   the pool's threads): a scene that repeats an earlier one of the shard, or whose values
    ///   do not make a scene, is refused naming its axis values. The other scenes are validated
    ///   when they run ([`run_with`]).
    ///
    /// Setting `interrupt` stops it with [`SweepError::Interrupted`] within one scene per thread.
    pub fn keyed(&self, shard: Option<Shard>, interrupt: Option<&AtomicBool>) -> Result<Keyed<'_>, SweepError> {
        let total = self.scenes()?;
        let mut edges: Vec<usize> =
            self.strides().iter().zip(&self.axes).map(|(s, a)| s * a.values.len().saturating_sub(1)).collect();
        edges.push(0);
        edges.sort_unstable();
        edges.dedup();
        for &i in &edges {
            self.point(i)?;
        }
        let shard = shard.unwrap_or(Shard { k: 1, n: 1 });
        let keys = key_pass(shard.count(total), interrupt, |j| self.key_hash(shard.index(j)))?;
        if let Some((first, again)) = first_repeat(&keys) {
            let (_, assignment) = self.unvalidated(shard.index(again))?;
            let (_, earlier) = self.unvalidated(shard.index(first))?;
            return Err(SweepError::Scene {
                assignment,
                source: SceneError::Field {
                    field: ".".into(),
                    message: format!("the same scene as scene {} ({earlier})", shard.index(first)),
                },
            });
        }
        Ok(Keyed { sweep: self, shard, total, keys })
    }
}

/// The scenes of a shard of a sweep, checked and keyed: [`Sweep::keyed`].
#[derive(Debug, Clone)]
pub struct Keyed<'s> {
    sweep: &'s Sweep,
    shard: Shard,
    total: usize,
    /// The hash of each scene's key, in the shard's order.
    keys: Vec<u64>,
}

impl Keyed<'_> {
    /// Scenes in the sweep.
    pub fn total(&self) -> usize {
        self.total
    }

    /// Of `records`, those of the shard's scenes, one per scene (the newest), in the order of
    /// this sweep's product (a record written by another sweep keeps that sweep's index).
    pub fn select(&self, records: Vec<Record>) -> Vec<Record> {
        let position: HashMap<u64, usize> = self.keys.iter().enumerate().map(|(j, &k)| (k, j)).collect();
        let own = records.into_iter().filter(|r| parse_key(&r.key).is_some_and(|k| position.contains_key(&k)));
        let mut own: Vec<(usize, Record)> = join([own.collect()])
            .into_iter()
            .filter_map(|(_, r)| parse_key(&r.key).and_then(|k| position.get(&k)).map(|&j| (j, r)))
            .collect();
        own.sort_by_key(|(j, _)| *j);
        own.into_iter().map(|(_, r)| r).collect()
    }

    /// What is left to run, given the records already `done` (those that are failures run again
    /// with `retry_failed`). A record belongs to the sweep when its key is a scene's; the other
    /// shards' scenes are keyed only while some record has not been found among the shard's.
    pub fn plan(
        &self,
        done: &[Record],
        retry_failed: bool,
        interrupt: Option<&AtomicBool>,
    ) -> Result<Plan, SweepError> {
        let (shard, total) = (self.shard, self.total);
        // The newest record of each key.
        let mut records: HashMap<u64, &Record> = HashMap::new();
        for r in done {
            let Some(key) = parse_key(&r.key) else { continue };
            match records.get(&key) {
                Some(kept) if !r.is_newer(kept) => {}
                _ => {
                    records.insert(key, r);
                }
            }
        }
        let (mut todo, mut kept, mut failed) = (Vec::new(), 0, 0);
        let mut belong: HashSet<u64> = HashSet::new();
        for (j, key) in self.keys.iter().enumerate() {
            match records.get(key) {
                Some(r) if r.is_ok() || !retry_failed => {
                    kept += 1;
                    failed += usize::from(!r.is_ok());
                    belong.insert(*key);
                }
                Some(_) => {
                    belong.insert(*key);
                    todo.push(shard.index(j));
                }
                None => todo.push(shard.index(j)),
            }
        }
        // The other shards' scenes, a slice at a time, while a record has not been found.
        let mut start = 0;
        while shard.n > 1 && start < total && belong.len() < records.len() {
            let slice: Vec<usize> = (start..total.min(start + (1 << 16))).filter(|&i| !shard.has(i)).collect();
            start += 1 << 16;
            let found = key_pass(slice.len(), interrupt, |j| self.sweep.key_hash(slice[j]))?;
            belong.extend(found.into_iter().filter(|k| records.contains_key(k)));
        }
        let strangers = done.iter().filter(|r| !parse_key(&r.key).is_some_and(|k| belong.contains(&k))).count();
        Ok(Plan { total, shard_scenes: self.keys.len(), todo, done: kept, failed, strangers })
    }
}

/// `key(j)` for every j in 0..count, on rayon's current pool; the error of the lowest `j` that
/// fails (every lower one computed, as a loop would), or [`SweepError::Interrupted`].
fn key_pass(
    count: usize,
    interrupt: Option<&AtomicBool>,
    key: impl Fn(usize) -> Result<u64, SweepError> + Sync,
) -> Result<Vec<u64>, SweepError> {
    let mut keys = vec![0u64; count];
    let lowest = AtomicUsize::new(usize::MAX);
    let errors = std::sync::Mutex::new(Vec::new());
    let stopped = || interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
    keys.par_iter_mut().enumerate().for_each(|(j, out)| {
        if j > lowest.load(Ordering::Relaxed) || stopped() {
            return;
        }
        match key(j) {
            Ok(k) => *out = k,
            Err(e) => {
                lowest.fetch_min(j, Ordering::Relaxed);
                errors.lock().unwrap_or_else(|e| e.into_inner()).push((j, e));
            }
        }
    });
    if stopped() {
        return Err(SweepError::Interrupted);
    }
    let errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    match errors.into_iter().min_by_key(|(j, _)| *j) {
        Some((_, e)) => Err(e),
        None => Ok(keys),
    }
}

/// The hash a [`Point::key`] is the hex of: 16 lower-case hex digits.
fn parse_key(key: &str) -> Option<u64> {
    let hex = key.len() == 16 && key.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
    hex.then(|| u64::from_str_radix(key, 16).ok()).flatten()
}

/// The first position that repeats an earlier key, with that earlier one's.
fn first_repeat(keys: &[u64]) -> Option<(usize, usize)> {
    let mut sorted = keys.to_vec();
    sorted.par_sort_unstable();
    let repeated: HashSet<u64> = sorted.windows(2).filter(|w| w[0] == w[1]).map(|w| w[0]).collect();
    if repeated.is_empty() {
        return None;
    }
    let mut first: HashMap<u64, usize> = HashMap::new();
    for (j, k) in keys.iter().enumerate().filter(|(_, k)| repeated.contains(k)) {
        if let Some(&i) = first.get(k) {
            return Some((i, j));
        }
        first.insert(*k, j);
    }
    None
}

/// A stable identity of a scene: FNV-1a (64 bit) of its resolved scene as JSON, in hex.
/// `output.plots` is left out: plots do not change the results.
pub fn scene_key(scene: &Scene) -> String {
    format!("{:016x}", scene_hash(scene))
}

/// The hash of [`scene_key`], written into as the JSON is, without holding the text.
fn scene_hash(scene: &Scene) -> u64 {
    struct Fnv(u64);
    impl std::io::Write for Fnv {
        fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
            self.0 = bytes.iter().fold(self.0, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
            Ok(bytes.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut scene = scene.resolved();
    scene.output.plots = false;
    let mut hash = Fnv(0xcbf2_9ce4_8422_2325);
    serde_json::to_writer(&mut hash, &scene).expect("a scene serialises");
    hash.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// Every point of a small sweep, planned and validated.
    fn expand(s: &Sweep) -> Result<Vec<Point>, SweepError> {
        s.plan(None, &[], false, None)?;
        (0..s.scenes()?).map(|i| s.point(i)).collect()
    }

    fn points(text: &str) -> Vec<Point> {
        expand(&Sweep::from_toml(text).unwrap()).unwrap()
    }

    fn error(text: &str) -> String {
        match Sweep::from_toml(text).and_then(|s| expand(&s)) {
            Ok(_) => panic!("{text:?} was accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_scene_found_not_computable_is_a_failed_record_not_a_panic() {
        let point = points("[axes]\nslope_deg = [25.0]").remove(0);
        let error = SceneError::not_computable("the solution's z_a is NaN".into(), "the physics");
        let r = Record::new(&point, &Err(error));
        assert_eq!((r.status, r.is_ok()), (RecordStatus::NotComputable, false));
        let failure = r.summary.failure.clone().unwrap();
        assert_eq!((failure.kind.as_str(), failure.flag.as_str()), ("not-computable", "NOT_COMPUTABLE"));
        assert!(failure.message.contains("z_a is NaN"), "{failure:?}");
        let back: Record = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn product_varies_the_first_axis_slowest() {
        let s = Sweep::from_toml(
            "[base]\nsize_ratio = 1.2\n[axes]\nslope_deg = [20.0, 25.0]\n\"grid.cells\" = { from = 10, to = 30, count = 3 }",
        )
        .unwrap();
        let p = expand(&s).unwrap();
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
        let f =
            |a: &Axis| (0..a.values.len()).map(|k| a.values.get(k).unwrap().as_float().unwrap()).collect::<Vec<_>>();
        assert_eq!(f(&s.axes[0]), [10.0, 15.0, 20.0, 25.0, 30.0]);
        let m = f(&s.axes[1]);
        assert!((m[1] - 10.0).abs() < 1e-12 && m[2] == 100.0, "{m:?}");
    }

    /// A product beyond MAX_SCENES is refused with the axes and their counts, before anything is
    /// made; checked arithmetic, so that many axes do not overflow.
    #[test]
    fn a_product_beyond_the_limit_names_its_axes() {
        let range = |key: &str| format!("{key} = {{ from = 1.0, to = 2.0, count = 1000000 }}\n");
        let keys = ["slope_deg", "alpha", "size_ratio", "mass_ratio", "restitution", "depth_ratio", "mean_x"];
        for (axes, scenes) in [(2, "1000000000000"), (4, "1000000000000000000000000"), (7, "more than 3.4e38")] {
            let text = format!("[axes]\n{}", keys[..axes].iter().map(|k| range(k)).collect::<String>());
            let e = Sweep::from_toml(&text).unwrap_err().to_string();
            assert!(e.starts_with("sweep axes slope_deg (1000000) × alpha (1000000)"), "{e}");
            assert!(e.contains(&format!("give {scenes} scenes, more than the 10000000 one sweep may have")), "{e}");
        }
        // At the limit, nothing is made until asked for: the last point is the last values.
        let s = Sweep::from_toml(&format!(
            "[axes]\n{}{}",
            range("slope_deg").replace("1000000", "10000"),
            range("alpha").replace("1000000", "1000")
        ))
        .unwrap();
        assert_eq!(s.scenes(), Ok(MAX_SCENES));
        let last = s.point(MAX_SCENES - 1).unwrap();
        assert_eq!((last.scene.physics.slope_deg, last.scene.physics.alpha), (2.0, 2.0));
        assert!(s.point(MAX_SCENES).unwrap_err().to_string().contains("no scene 10000000 in a sweep of 10000000"));
    }

    /// The plan of a shard: every scene of the shard once, those with a kept record left out,
    /// and the records of the other shards' scenes not counted as strangers.
    #[test]
    fn a_plan_finds_what_is_left_and_what_belongs() {
        let s = Sweep::from_toml("[axes]\nslope_deg = [20.0, 21.0, 22.0, 23.0, 24.0]").unwrap();
        let p = expand(&s).unwrap();
        let shard = Shard { k: 2, n: 2 };
        let mut stranger = record("0123456789abcdef", 0, None);
        stranger.parameters.insert("slope_deg".into(), serde_json::json!(19.0));
        let done = [record(&p[1].key, 1, None), record(&p[4].key, 4, None), stranger, record("not-a-key", 9, None)];
        let plan = s.plan(Some(shard), &done, false, None).unwrap();
        assert_eq!((plan.total, plan.shard_scenes, plan.todo.clone(), plan.done), (5, 2, vec![3], 1));
        // p[4] is shard 1's: it belongs, but is not this shard's to skip.
        assert_eq!(plan.strangers, 2);
        let all = s.plan(None, &done, false, None).unwrap();
        assert_eq!((all.todo, all.done, all.strangers), (vec![0, 2, 3], 2, 2));
        // A set interrupt flag stops the keying.
        let stop = AtomicBool::new(true);
        assert_eq!(s.plan(None, &[], false, Some(&stop)), Err(SweepError::Interrupted));
    }

    /// A scene validated only when it runs: refused there, it is a typed record without
    /// figures, and the others run; an interrupt leaves the scenes not started.
    #[test]
    fn a_scene_is_validated_when_it_runs() {
        let s = Sweep::from_toml("[base]\ngrid.cells = 20\ntime.end = 20.0\n[axes]\nslope_deg = [20.0, 95.0, 25.0]")
            .unwrap();
        let plan = s.plan(None, &[], false, None).unwrap();
        let ran = run(&s, &plan.todo, |point, result| Record::new(point, &result)).unwrap();
        let status: Vec<RecordStatus> = ran.results.iter().map(|r| r.status).collect();
        assert_eq!(status, [RecordStatus::Ok, RecordStatus::InvalidScene, RecordStatus::Ok]);
        let failure = ran.results[1].summary.failure.clone().unwrap();
        assert_eq!((failure.kind.as_str(), failure.tau), ("invalid-scene", None));
        assert!(failure.message.contains("`slope_deg` = 95.0"), "{failure:?}");
        assert_eq!(ran.results[1].key, s.unvalidated(1).unwrap().0.key);
        assert!(!ran.interrupted);
        let stop = Arc::new(AtomicBool::new(true));
        let ran = run_with(&s, &plan.todo, Some(&stop), |_| (), |p, r| Record::new(p, &r)).unwrap();
        assert!(ran.results.is_empty() && ran.interrupted);
    }

    #[test]
    fn keys_are_stable_and_tell_scenes_apart() {
        // The hash of the resolved scene's JSON text, as results.jsonl files have always keyed it.
        let mut resolved = Scene::default().resolved();
        resolved.output.plots = false;
        let text = serde_json::to_string(&resolved).unwrap();
        let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
        assert_eq!(scene_key(&Scene::default()), format!("{hash:016x}"));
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
            ("[axes]\nslope_deg = { from = 10, to = 20, count = 0 }", &["`slope_deg`", "[1, 10000000]"]),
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
        let p = points("[axes]\nslope_deg = { from = 20.0, to = 30.0, count = 7 }");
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
            finished: finished.map(String::from),
            summary: crate::run::Summary {
                stop_reason: Some("end-time".into()),
                tau_end: 1.0,
                ..crate::run::Summary::default()
            },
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
        let records = run(&p, &[0], |point, result| Record::new(point, &result)).unwrap().results;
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
        let p = expand(&s).unwrap();
        let mut failed = record(&p[1].key, 1, None);
        failed.status = RecordStatus::SolverFailure;
        let done = [record(&p[0].key, 0, None), failed];
        let plan = |retry| s.plan(None, &done, retry, None).unwrap();
        assert_eq!((plan(false).todo, plan(true).todo), (vec![2], vec![1, 2]));
        assert_eq!((plan(false).done, plan(false).failed, plan(true).done, plan(true).failed), (2, 1, 1, 0));
    }

    #[test]
    fn run_names_are_readable_plain_and_bounded() {
        let s = Sweep::from_toml(
            "[base]\nmodel = \"wet\"\n[axes]\nslope_deg = [20.0, 21.5]\nsize_ratio = [1.3]\n\"time.outputs\" = [[1.0, 2.0]]",
        )
        .unwrap();
        let p = expand(&s).unwrap();
        assert_eq!(run_name(&p[1], 2), "0001-slope_deg=21.5,size_ratio=1.3,time.outputs=_1.0,2.0_");
        assert_eq!(run_name(&p[1], 123_456), "000001-slope_deg=21.5,size_ratio=1.3,time.outputs=_1.0,2.0_");
        let mut odd = p[0].clone();
        odd.parameters.insert("label".into(), serde_json::json!("a/../b c:*"));
        assert!(run_name(&odd, 2).ends_with(",label=a_.._b_c__"), "{}", run_name(&odd, 2));
        let long = format!(
            "[axes]\n\"time.outputs\" = [[{}]]",
            (1..60).map(|k| format!("{k}.0")).collect::<Vec<_>>().join(",")
        );
        let p = points(&long);
        let name = run_name(&p[0], 1);
        assert_eq!(name.len(), MAX_RUN_NAME);
        assert!(name.starts_with("0000-time.outputs=_1.0,2.0,") && name.ends_with(&format!("-{}", p[0].key)), "{name}");
    }
}
