//! Files: `profiles.csv`, `centroids.csv`, `steady.csv`, `summary.json`, a sweep's
//! `results.jsonl`, `compare.csv`/`compare.json` of a comparison and the SVG plots.
//! Together with the CLI, the only code that touches the file system.

#[cfg(feature = "plots")]
pub mod plot;

mod compare;
mod sensitivity;

pub use compare::write_compare;
#[cfg(feature = "plots")]
pub use plot::plot_dir;
pub use sensitivity::write_sensitivity;

use crate::model::Coefficients;
use crate::scene::{ProfileOutput, Scene};
use crate::solver::{Failure, Stats};
use crate::sweep::{parse_records, Record};
use crate::{Solution, SteadyState, Warning};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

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
    /// First τ of each progress level reached, keyed by level.
    pub t_progress: BTreeMap<String, f64>,
    /// Integrator counters.
    pub stats: Stats,
    /// Drift of the weighted mean of X (docs/model.md §7), max over output times.
    pub conservation_error: f64,
    /// Smallest X over output times, before the bound projection.
    pub x_min: f64,
    /// Largest X over output times, before the bound projection.
    pub x_max: f64,
    /// Largest change the bound projection made to an output state.
    pub projection_correction: f64,
    /// max |X − X∞| at the end.
    pub steady_state_error: f64,
    /// Cells across the sorted interface (0.05 < X∞ + ½ < 0.95): the resolution achieved.
    pub interface_cells: usize,
    /// Final centroids, when computed.
    pub final_centroids: Option<crate::CentroidRow>,
    /// Integration wall time, seconds.
    pub wall_seconds: f64,
    /// Warnings about the physics or the request.
    pub warnings: &'a [Warning],
    /// The solver failure, if the run ended with one: `{ "kind", "flag", "code", "tau",
    /// "step", "message" }` (see [`Failure`]'s `Serialize`).
    pub failure: Option<Failure>,
}

impl<'a> Summary<'a> {
    /// The summary of a run; `failure` is the solver failure that ended a partial solution.
    pub fn new(solution: &'a Solution, failure: Option<&Failure>) -> Self {
        Summary {
            grainsort: env!("CARGO_PKG_VERSION"),
            sundials: crate::sundials_version(),
            scene: &solution.scene,
            coefficients: solution.coefficients,
            stop_reason: solution.stop.kind().into(),
            tau_end: solution.tau_end,
            t_progress: solution.t_progress(),
            stats: solution.stats,
            conservation_error: solution.conservation_error,
            x_min: solution.x_min,
            x_max: solution.x_max,
            projection_correction: solution.projection_correction,
            steady_state_error: solution.steady_state_error,
            interface_cells: solution.interface_cells,
            final_centroids: solution.centroids.last().copied(),
            wall_seconds: solution.wall_seconds,
            warnings: &solution.warnings,
            failure: failure.cloned(),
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
/// `failure` is the solver failure that ended a partial solution.
pub fn write_run(dir: &Path, solution: &Solution, failure: Option<&Failure>) -> io::Result<Vec<PathBuf>> {
    fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    if solution.scene.output.profiles != ProfileOutput::None {
        let (path, mut w) = create(dir, "profiles.csv")?;
        w.write_record(["tau", "z", "x", "c_a", "c_b"])?;
        for (k, &tau) in solution.tau.iter().enumerate() {
            let (x, c_a, c_b) = (solution.x.row(k), solution.c_a.row(k), solution.c_b.row(k));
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
    written.push(write_json(dir, "summary.json", &Summary::new(solution, failure))?);
    Ok(written)
}

/// Writes `stress.csv`, one row per scene of a stress run, and returns its path.
pub fn write_stress(dir: &Path, reports: &[crate::stress::Report]) -> io::Result<PathBuf> {
    fs::create_dir_all(dir)?;
    let (path, mut w) = create(dir, "stress.csv")?;
    // csv writes the header from the field names.
    #[derive(Serialize)]
    struct Row<'a> {
        model: crate::model::Model,
        slope_deg: f64,
        size_ratio: f64,
        mass_ratio: f64,
        restitution: f64,
        cells: usize,
        spacing: crate::scene::CellSpacing,
        outcome: &'a str,
        t_steady: f64,
        horizon: f64,
        steps: u64,
        wall_seconds: f64,
        conservation_error: f64,
        overshoot: f64,
        steady_state_error: f64,
        interface_cells: usize,
        message: &'a str,
    }
    for r in reports {
        let c = &r.case;
        w.serialize(Row {
            model: c.model,
            slope_deg: c.slope_deg,
            size_ratio: c.size_ratio,
            mass_ratio: c.mass_ratio,
            restitution: c.restitution,
            cells: c.cells,
            spacing: c.spacing,
            outcome: r.outcome.kind(),
            t_steady: r.t_steady,
            horizon: r.horizon,
            steps: r.steps,
            wall_seconds: r.wall_seconds,
            conservation_error: r.conservation_error,
            overshoot: r.overshoot,
            steady_state_error: r.steady_state_error,
            interface_cells: r.interface_cells,
            message: &r.message,
        })?;
    }
    w.flush()?;
    Ok(path)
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
        warnings: &'a [Warning],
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

/// A sweep's `results.jsonl`, opened for appending one line per finished scene.
#[derive(Debug)]
pub struct Results {
    file: std::sync::Mutex<File>,
}

/// The name of a sweep's results file.
pub const RESULTS: &str = "results.jsonl";

pub(crate) fn context(path: &Path) -> impl Fn(io::Error) -> io::Error + '_ {
    move |e| io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// The records of `DIR/results.jsonl` (none when it does not exist).
pub fn read_records(dir: &Path) -> io::Result<Vec<Record>> {
    let path = dir.join(RESULTS);
    match fs::read_to_string(&path) {
        Ok(text) => parse_records(&text)
            .map(|(r, _)| r)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {e}", path.display()))),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(context(&path)(e)),
    }
}

impl Results {
    /// Opens `DIR/results.jsonl` for appending and returns the records already in it. A last
    /// line cut short by an interrupted run is removed.
    pub fn open(dir: &Path) -> io::Result<(Results, Vec<Record>)> {
        fs::create_dir_all(dir).map_err(context(dir))?;
        let path = dir.join(RESULTS);
        let text = match fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(context(&path)(e)),
        };
        let (records, complete) = parse_records(&text)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {e}", path.display())))?;
        let file = fs::OpenOptions::new().create(true).append(true).open(&path).map_err(context(&path))?;
        file.set_len(complete as u64).map_err(context(&path))?;
        Ok((Results { file: std::sync::Mutex::new(file) }, records))
    }

    /// Appends one record as a line, written through at once.
    pub fn append(&self, record: &Record) -> io::Result<()> {
        let mut line = serde_json::to_string(record)?;
        line.push('\n');
        let mut file = self.file.lock().unwrap_or_else(|e| e.into_inner());
        file.write_all(line.as_bytes())?;
        file.flush()
    }
}

/// Where a sweep keeps the files of the scene with this key.
pub fn run_dir(dir: &Path, key: &str) -> PathBuf {
    dir.join("runs").join(key)
}

/// Writes merged records to `OUT/results.jsonl` and copies each scene's files from the
/// first of `dirs` that has them.
pub fn write_merged(out: &Path, dirs: &[PathBuf], records: &[Record]) -> io::Result<()> {
    fs::create_dir_all(out).map_err(context(out))?;
    let path = out.join(RESULTS);
    let mut w = BufWriter::new(File::create(&path).map_err(context(&path))?);
    for r in records {
        serde_json::to_writer(&mut w, r)?;
        w.write_all(b"\n")?;
    }
    w.flush()?;
    for r in records {
        let to = run_dir(out, &r.key);
        let Some(from) = dirs.iter().map(|d| run_dir(d, &r.key)).find(|d| d.is_dir()) else { continue };
        if from == to {
            continue;
        }
        fs::create_dir_all(&to).map_err(context(&to))?;
        for entry in fs::read_dir(&from).map_err(context(&from))? {
            let entry = entry?;
            fs::copy(entry.path(), to.join(entry.file_name())).map_err(context(&entry.path()))?;
        }
    }
    Ok(())
}
