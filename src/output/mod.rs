//! Files: `profiles.csv`, `centroids.csv`, `steady.csv`, `summary.json`, and
//! `compare.csv`/`compare.json` of a comparison.
//! Together with the CLI, the only code that touches the file system.

mod compare;

pub use compare::write_compare;

use crate::model::Coefficients;
use crate::scene::{ProfileOutput, Scene};
use crate::solver::{Failure, Stats};
use crate::{Solution, SteadyState, StopReason};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The solver failure as written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct FailureRecord {
    /// CVODE flag name.
    pub flag: &'static str,
    /// Numeric flag.
    pub code: i32,
    /// τ at the failure.
    pub tau: f64,
    /// Step size attempted.
    pub step: f64,
    /// CVODE's message.
    pub message: String,
}

impl From<&Failure> for FailureRecord {
    fn from(f: &Failure) -> Self {
        FailureRecord { flag: f.flag, code: f.code, tau: f.tau, step: f.step, message: f.message.clone() }
    }
}

/// The contents of a run's `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary<'a> {
    /// grainsort version.
    pub grainsort: &'static str,
    /// SUNDIALS version linked.
    pub sundials: &'static str,
    /// The resolved scene.
    pub scene: &'a Scene,
    /// J, G, c, H, K, P.
    pub coefficients: Coefficients,
    /// "end-time", "progress", "steady-state" or "solver-failure".
    pub stop_reason: String,
    /// τ at which the run ended.
    pub tau_end: f64,
    /// First τ of each progress level reached.
    pub t_progress: &'a BTreeMap<String, f64>,
    /// Integrator counters.
    pub stats: Stats,
    /// Drift of the weighted mean of X (MODEL.md §7), max over output times.
    pub conservation_error: f64,
    /// Smallest X over output times.
    pub x_min: f64,
    /// Largest X over output times.
    pub x_max: f64,
    /// max |X − X∞| at the end.
    pub steady_state_error: f64,
    /// Final centroids, when computed.
    pub final_centroids: Option<crate::CentroidRow>,
    /// Integration wall time, seconds.
    pub wall_seconds: f64,
    /// Warnings about the physics or the request.
    pub warnings: &'a [String],
    /// The solver failure, if the run ended with one.
    pub failure: Option<FailureRecord>,
}

impl<'a> Summary<'a> {
    /// The summary of a finished run (`reason`) or of a failed one (`failure`).
    pub fn new(solution: &'a Solution, outcome: Result<StopReason, &Failure>) -> Self {
        Summary {
            grainsort: env!("CARGO_PKG_VERSION"),
            sundials: crate::sundials_version(),
            scene: &solution.scene,
            coefficients: solution.coefficients,
            stop_reason: match outcome {
                Ok(StopReason::EndTime) => "end-time".into(),
                Ok(StopReason::Progress { .. }) => "progress".into(),
                Ok(StopReason::SteadyState { .. }) => "steady-state".into(),
                Err(_) => "solver-failure".into(),
            },
            tau_end: solution.tau_end,
            t_progress: &solution.t_progress,
            stats: solution.stats,
            conservation_error: solution.conservation_error,
            x_min: solution.x_min,
            x_max: solution.x_max,
            steady_state_error: solution.steady_state_error,
            final_centroids: solution.centroids.last().copied(),
            wall_seconds: solution.wall_seconds,
            warnings: &solution.warnings,
            failure: outcome.err().map(FailureRecord::from),
        }
    }
}

fn create(dir: &Path, name: &str) -> io::Result<(PathBuf, csv::Writer<BufWriter<File>>)> {
    let path = dir.join(name);
    let file = File::create(&path).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    Ok((path, csv::Writer::from_writer(BufWriter::new(file))))
}

fn write_json(dir: &Path, name: &str, value: &impl Serialize) -> io::Result<PathBuf> {
    let path = dir.join(name);
    let mut w = BufWriter::new(File::create(&path)?);
    serde_json::to_writer_pretty(&mut w, value)?;
    w.write_all(b"\n")?;
    w.flush()?;
    Ok(path)
}

/// Writes the files a run's scene asks for, and `summary.json`; returns their paths.
pub fn write_run(dir: &Path, solution: &Solution, outcome: Result<StopReason, &Failure>) -> io::Result<Vec<PathBuf>> {
    fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    if solution.scene.output.profiles != ProfileOutput::None {
        let (path, mut w) = create(dir, "profiles.csv")?;
        w.write_record(["tau", "z", "x", "c_a", "c_b"])?;
        for (row, &tau) in solution.profiles.rows().into_iter().zip(&solution.profile_times) {
            let x = row.as_slice().expect("rows of a standard-layout array are contiguous");
            let (c_a, c_b) = solution.concentrations(x);
            for i in 0..x.len() {
                w.serialize((tau, solution.z[i], x[i], c_a[i], c_b[i]))?;
            }
        }
        w.flush()?;
        written.push(path);
    }
    if solution.scene.output.centroids {
        let (path, mut w) = create(dir, "centroids.csv")?;
        w.write_record(["tau", "z_a", "z_b", "progress"])?;
        for c in &solution.centroids {
            w.serialize((c.tau, c.z_a, c.z_b, c.progress))?;
        }
        w.flush()?;
        written.push(path);
    }
    written.push(write_json(dir, "summary.json", &Summary::new(solution, outcome))?);
    Ok(written)
}

/// Writes `steady.csv` and `summary.json` for a closed-form steady state.
pub fn write_steady(dir: &Path, steady: &SteadyState) -> io::Result<Vec<PathBuf>> {
    fs::create_dir_all(dir)?;
    let (path, mut w) = create(dir, "steady.csv")?;
    w.write_record(["z", "x", "c_a", "c_b"])?;
    for i in 0..steady.z.len() {
        w.serialize((steady.z[i], steady.x[i], steady.c_a[i], steady.c_b[i]))?;
    }
    w.flush()?;
    #[derive(Serialize)]
    struct SteadySummary<'a> {
        grainsort: &'static str,
        scene: &'a Scene,
        coefficients: Coefficients,
        constant: f64,
        interface: Option<f64>,
        centroids: crate::model::Centroids,
        warnings: &'a [String],
    }
    let summary = SteadySummary {
        grainsort: env!("CARGO_PKG_VERSION"),
        scene: &steady.scene,
        coefficients: steady.coefficients,
        constant: steady.constant,
        interface: steady.interface,
        centroids: steady.centroids,
        warnings: &steady.warnings,
    };
    Ok(vec![path, write_json(dir, "summary.json", &summary)?])
}
