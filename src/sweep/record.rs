//! The records of `results.jsonl`: one per finished scene, and how they are read and joined.

use super::Point;
use crate::run::{self, Outcome};
use crate::scene::SceneError;
use crate::solver::FailureKind;
use crate::Error;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// One line of `results.jsonl`: what a sweep scene gave, its [`run::Summary`] beside the
/// scene's identity in the sweep.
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
    /// How the run ended; when not [`RecordStatus::Ok`], the summary's `failure` says why.
    pub status: RecordStatus,
    /// When the scene finished, RFC 3339 in UTC (`2026-12-15T09:44:39.520Z`): of two records
    /// of one scene, joins keep the one that finished last. `None` in records written before
    /// this field, which count as older than any other.
    #[serde(default)]
    pub finished: Option<String>,
    /// The run's figures, as `summary.json` holds them; zeros for a scene refused before it ran.
    #[serde(flatten, serialize_with = "run::summary::named")]
    pub summary: run::Summary,
}

impl Record {
    /// The record of a point's run: its outcome, or why its scene was refused when it was
    /// validated (status [`RecordStatus::InvalidScene`], the typed reason in `failure`, and no
    /// figures). A run whose numbers were not computable (a non-finite solution) has the status
    /// [`RecordStatus::NotComputable`].
    pub fn new(point: &Point, result: &Result<Outcome, SceneError>) -> Record {
        let (status, summary) = match result {
            Ok(outcome) => {
                let status = match outcome.failure.as_ref().map(|f| f.kind) {
                    None => RecordStatus::Ok,
                    Some(FailureKind::NonFinite { .. }) => RecordStatus::NotComputable,
                    Some(_) => RecordStatus::SolverFailure,
                };
                (status, run::Summary::new(outcome))
            }
            Err(e) => {
                let status = match e {
                    SceneError::NotComputable { .. } => RecordStatus::NotComputable,
                    _ => RecordStatus::InvalidScene,
                };
                (status, run::Summary::refused(&Error::Scene(e.clone())))
            }
        };
        Record {
            key: point.key.clone(),
            index: point.index,
            parameters: point.parameters.clone(),
            run_dir: None,
            status,
            finished: now(),
            summary,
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

/// How a sweep's scene ended, [`Record::status`]; in `results.jsonl` as "ok", "solver-failure",
/// "not-computable" or "invalid-scene".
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
    /// The scene was refused when it was validated, before it ran (a combination of axis values
    /// that is invalid together): a record without figures.
    InvalidScene,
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
