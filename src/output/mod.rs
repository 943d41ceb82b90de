//! Files: `profiles.csv`, `centroids.csv`, `transport.csv`, `steady.csv`, `summary.json`, a sweep's
//! `results.jsonl`, `compare.csv`/`compare.json` of a comparison, the files of sensitivities and
//! of fits (and the data files a fit reads) and the SVG plots.
//! Together with the CLI, the only code that touches the file system.

#[cfg(feature = "plots")]
pub mod plot;

mod compare;
mod fit;
mod results;
mod sensitivity;
mod sweep_dir;
mod temporary;

pub use compare::write_compare;
pub use fit::{fit_record, read_data, write_fit};
#[cfg(feature = "plots")]
pub use plot::{plot_dir, Plotted};
pub use results::{
    read_records, run_dir, write_merged, DirLock, MergeReport, Opened, Results, ResultsError, COMMIT_INTERVAL, LOCK,
    RESULTS,
};
pub use sensitivity::write_sensitivity;
pub use sweep_dir::{Finished, Stored, SweepDir, SweepDirError};
pub use temporary::{remove_stale, remove_temporaries};

use crate::model::{Coefficients, Ratios};
use crate::run;
use crate::scene::{ProfileOutput, Scene};
use crate::{Outcome, Solution, SteadyState, Warning};
use serde::Serialize;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The contents of a run's `summary.json`: the versions, the resolved scene and its
/// coefficients, then the run's [`run::Summary`].
#[derive(Debug, Clone, Serialize)]
pub struct SummaryFile<'a> {
    /// grainsort version.
    pub grainsort: &'static str,
    /// SUNDIALS version linked.
    pub sundials: &'static str,
    /// The resolved scene.
    pub scene: &'a Scene,
    /// With `[grains]`, the ratios they give (which `scene` leaves out, as a scene file does).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratios: Option<Ratios>,
    /// J, G, c, H, K, P.
    pub coefficients: Coefficients,
    /// The run's figures.
    #[serde(flatten, serialize_with = "run::summary::named")]
    pub summary: run::Summary,
}

impl<'a> SummaryFile<'a> {
    /// `summary.json` of `solution`, summarised in `summary`.
    pub fn new(solution: &'a Solution, summary: run::Summary) -> Self {
        SummaryFile {
            grainsort: env!("CARGO_PKG_VERSION"),
            sundials: crate::sundials_version(),
            scene: &solution.scene,
            ratios: solution.scene.physics.grains.map(|g| g.ratios()),
            coefficients: solution.coefficients,
            summary,
        }
    }
}

/// Files a single result writes at the top of its directory: a run, a steady state, a
/// comparison or a stress grid.
const SINGLE: [&str; 15] = [
    "profiles.csv",
    "centroids.csv",
    "transport.csv",
    "summary.json",
    "sensitivity.json",
    "sensitivity.csv",
    "tornado.svg",
    "fit.json",
    "fitted.toml",
    "fit.svg",
    "steady.csv",
    "compare.csv",
    "compare.json",
    "stress.csv",
    "stress.svg",
];

/// The plots `grainsort plot` draws from a run's or a sweep's files.
pub const PLOTS: [&str; 3] = ["profiles.svg", "centroids.svg", "sweep.svg"];

/// What a command writes into its output directory, which decides what else there is stale.
///
/// A directory never holds the files of two commands: when a command has written its files,
/// the files grainsort writes that it did not write are removed. Nothing else in the
/// directory is touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contents {
    /// One result (a run, a steady state, a comparison or a stress grid): refuses a directory
    /// that holds a sweep's `results.jsonl`, and replaces every other result and plot.
    Single,
    /// A sweep's `results.jsonl` and `runs/`: replaces any single result and the plots.
    Sweep,
    /// Plots drawn from the files in the directory: replaces the other plots only.
    Plots,
}

impl Contents {
    /// The files of other commands (or of this one, earlier) that this command replaces.
    fn replaces(self) -> Vec<&'static str> {
        match self {
            Contents::Single | Contents::Sweep => SINGLE.iter().chain(&PLOTS).copied().collect(),
            Contents::Plots => PLOTS.to_vec(),
        }
    }
}

/// Makes sure a command can write `dir` before it computes anything: creates the directory,
/// removes the temporaries of killed writers there ([`remove_stale`]), refuses a sweep's
/// directory for a single result, and tries a file in it.
pub fn prepare(dir: &Path, contents: Contents) -> io::Result<()> {
    fs::create_dir_all(dir).map_err(context(dir))?;
    remove_stale(dir);
    if contents == Contents::Single && dir.join(RESULTS).exists() {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!("{}: holds a sweep's {RESULTS}, which a single result would mix with", dir.display()),
        ));
    }
    temporary::file(dir, false).map(drop).map_err(context(dir))
}

/// Writes the file at `path` whole or not at all: `write` fills a temporary file beside it
/// (`output::temporary`: removed on SIGINT and SIGTERM by the command line, and after a kill
/// by the next command there), which is synced and renamed over `path`. When anything fails,
/// the temporary file is removed and whatever was at `path` is left as it was. Errors name `path`.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    write_whole(path, false, write, || ())
}

/// [`write_atomic`] for a shell script `text`: executable from the moment it has its name.
pub fn write_script(path: &Path, text: &str) -> io::Result<()> {
    write_whole(path, true, |w| w.write_all(text.as_bytes()), || ())
}

/// [`write_atomic`], calling `before_rename` once the file is whole, just before it takes its name.
fn write_whole(
    path: &Path,
    script: bool,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    before_rename: impl FnOnce(),
) -> io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let fail = cannot_write(path);
    let mut file = temporary::file(dir, script).map_err(fail)?;
    let mut w = BufWriter::new(file.as_file_mut().map_err(fail)?);
    write(&mut w).and_then(|()| w.flush()).map_err(fail)?;
    drop(w);
    file.as_file_mut().and_then(|f| f.sync_all()).map_err(fail)?;
    before_rename();
    file.persist(path).map_err(fail)
}

/// An error writing `path`, saying so.
fn cannot_write(path: &Path) -> impl Fn(io::Error) -> io::Error + Copy + '_ {
    move |e| io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display()))
}

/// The files one command writes into its directory, each whole or not at all. The files of the
/// command before are removed just before the first new file takes its name, so that the
/// directory holds the files of one command at every moment, however this one ends.
struct OutDir<'a> {
    dir: &'a Path,
    contents: Contents,
    /// A temporary folder that becomes the directory whole: its files are written as they are,
    /// and not synced.
    staged: bool,
    written: Vec<PathBuf>,
    errors: Vec<io::Error>,
}

impl<'a> OutDir<'a> {
    fn new(dir: &'a Path, contents: Contents) -> io::Result<Self> {
        prepare(dir, contents)?;
        Ok(OutDir { dir, contents, staged: false, written: Vec::new(), errors: Vec::new() })
    }

    /// The temporary folder `dir`, to be renamed into place once its files are written.
    fn staged(dir: &'a Path) -> Self {
        OutDir { dir, contents: Contents::Single, staged: true, written: Vec::new(), errors: Vec::new() }
    }

    /// Writes `name`; a failure is kept for [`OutDir::finish`] and the other files are still written.
    fn write(&mut self, name: &str, write: impl FnOnce(&mut dyn Write) -> io::Result<()>) {
        let path = self.dir.join(name);
        // With nothing written the directory still holds one whole earlier result: it stays
        // until a new file is whole.
        let first = self.written.is_empty();
        let mut removed = Ok(());
        let written = if self.staged {
            let written =
                fs::File::create(&path).map(BufWriter::new).and_then(|mut w| write(&mut w).and_then(|()| w.flush()));
            written.map_err(cannot_write(&path))
        } else {
            write_whole(&path, false, write, || {
                if first {
                    removed = remove_replaced(self.dir, self.contents, std::slice::from_ref(&path));
                }
            })
        };
        self.errors.extend(removed.err());
        match written {
            Ok(()) => self.written.push(path),
            Err(e) => self.errors.push(e),
        }
    }

    /// The paths of the files written, or the first error with the files that were written
    /// all the same.
    fn finish(self) -> io::Result<Vec<PathBuf>> {
        match self.errors.first() {
            None => Ok(self.written),
            Some(e) if self.written.is_empty() => Err(io::Error::new(e.kind(), e.to_string())),
            Some(e) => {
                let names: Vec<String> = self.written.iter().map(|p| p.display().to_string()).collect();
                Err(io::Error::new(e.kind(), format!("{e} (written: {})", names.join(", "))))
            }
        }
    }
}

/// Removes the files of `dir` that `contents` replaces, except `keep`.
pub fn remove_replaced(dir: &Path, contents: Contents, keep: &[PathBuf]) -> io::Result<()> {
    for name in contents.replaces() {
        let path = dir.join(name);
        if keep.contains(&path) {
            continue;
        }
        match fs::remove_file(&path) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => {
                return Err(io::Error::new(e.kind(), format!("cannot remove {}: {e}", path.display())))
            }
            _ => {}
        }
    }
    Ok(())
}

/// A CSV writer's error as the I/O error it carries, so that a full disk stays a full disk.
fn csv_io(e: csv::Error) -> io::Error {
    let text = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        _ => io::Error::new(io::ErrorKind::InvalidData, text),
    }
}

fn write_json(w: &mut dyn Write, value: &impl Serialize) -> io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, value)?;
    w.write_all(b"\n")
}

/// `profiles.csv`: one row per kept profile time and cell, with u' (docs/model.md §9), and with
/// `[grains]` t in s and y in m (§10); downstream, distance x' and x in m for τ and t (§11).
fn write_profiles(w: &mut dyn Write, solution: &Solution) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    let evolution = solution.scene.physics.evolution;
    let grains = solution.scene.physics.grains;
    let header = [evolution.variable(), "z", "x", "c_a", "c_b", "u", evolution.physical(), "y"];
    w.write_record(&header[..if grains.is_some() { 8 } else { 6 }]).map_err(csv_io)?;
    let velocities = solution.velocity_profiles();
    for (k, &tau) in solution.tau.iter().enumerate() {
        let (x, c_a, c_b, u) = (solution.x.row(k), solution.c_a.row(k), solution.c_b.row(k), velocities.row(k));
        for i in 0..x.len() {
            let row = (tau, solution.z[i], x[i], c_a[i], c_b[i], u[i]);
            match grains {
                Some(g) => w.serialize((row, tau * evolution.scale(&g), solution.z[i] * g.depth)),
                None => w.serialize(row),
            }
            .map_err(csv_io)?;
        }
    }
    w.flush()
}

/// `centroids.csv`: one row per output time, with `[grains]` t in s (downstream x in m).
fn write_centroids(w: &mut dyn Write, solution: &Solution) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    let evolution = solution.scene.physics.evolution;
    let scale = solution.scene.physics.grains.map(|g| evolution.scale(&g));
    let header = [evolution.variable(), "z_a", "z_b", "progress", evolution.physical()];
    w.write_record(&header[..if scale.is_some() { 5 } else { 4 }]).map_err(csv_io)?;
    for c in &solution.centroids {
        let row = (c.tau, c.z_a, c.z_b, c.progress);
        match scale {
            Some(s) => w.serialize((row, c.tau * s)),
            None => w.serialize(row),
        }
        .map_err(csv_io)?;
    }
    w.flush()
}

/// `transport.csv`: q_A, q_B and ū at every output time (docs/model.md §9), and in time the
/// distance a column travelled; downstream, at every station x'.
fn write_transport(w: &mut dyn Write, solution: &Solution) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    let evolution = solution.scene.physics.evolution;
    let header = [evolution.variable(), "q_a", "q_b", "mean_velocity", "distance"];
    let integrated = solution.scene.physics.distance_integrated();
    w.write_record(&header[..if integrated { 5 } else { 4 }]).map_err(csv_io)?;
    for r in &solution.transport {
        let row = (r.tau, r.q_a, r.q_b, r.mean_velocity);
        if integrated { w.serialize((row, r.distance)) } else { w.serialize(row) }.map_err(csv_io)?;
    }
    w.flush()
}

/// Writes the files a run's scene asks for, and `summary.json` last (with the outcome's
/// failure, estimate and accuracy report); returns their paths. Each file is whole or
/// absent; the files of an earlier result in `dir` are removed once any of these is written.
pub fn write_run(dir: &Path, outcome: &Outcome) -> io::Result<Vec<PathBuf>> {
    let mut out = OutDir::new(dir, Contents::Single)?;
    run_files(&mut out, &outcome.solution, run::Summary::new(outcome));
    out.finish()
}

/// The files of a run with its summary, `summary.json` last.
fn run_files(out: &mut OutDir, solution: &Solution, summary: run::Summary) {
    let output = &solution.scene.output;
    if output.profiles != ProfileOutput::None {
        out.write("profiles.csv", |w| write_profiles(w, solution));
    }
    if output.centroids {
        out.write("centroids.csv", |w| write_centroids(w, solution));
    }
    if output.transport {
        out.write("transport.csv", |w| write_transport(w, solution));
    }
    out.write("summary.json", |w| write_json(w, &SummaryFile::new(solution, summary)));
}

/// Writes the files of a sweep's scene ([`write_run`]'s, with its record's `summary`) into a
/// temporary folder beside `dir` (whose parent exists), which then takes the place of `dir` whole
/// by one rename: a scene's folder holds the files of one run of it, or none. Nothing is synced
/// here: [`Results`] syncs the file system before it writes the records that point at these
/// folders, a batch at a time.
pub(crate) fn write_scene_folder(dir: &Path, outcome: &Outcome, summary: run::Summary) -> io::Result<()> {
    let parent = dir.parent().unwrap_or(Path::new("."));
    let temp = temporary::folder(parent).map_err(context(parent))?;
    let mut out = OutDir::staged(temp.path());
    run_files(&mut out, &outcome.solution, summary);
    out.finish()?;
    temp.replace(dir).map_err(context(dir))
}

/// Writes `stress.csv`, one row per scene of a stress run, and returns its path.
pub fn write_stress(dir: &Path, reports: &[crate::stress::Report]) -> io::Result<PathBuf> {
    let mut out = OutDir::new(dir, Contents::Single)?;
    out.write("stress.csv", |w| write_stress_rows(w, reports));
    let mut written = out.finish()?;
    written.pop().ok_or_else(|| io::Error::other("stress.csv was not written"))
}

fn write_stress_rows(w: &mut dyn Write, reports: &[crate::stress::Report]) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(w);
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
        })
        .map_err(csv_io)?;
    }
    w.flush()
}

/// Writes `steady.csv` and `summary.json` for a closed-form steady state.
pub fn write_steady(dir: &Path, steady: &SteadyState) -> io::Result<Vec<PathBuf>> {
    let mut out = OutDir::new(dir, Contents::Single)?;
    out.write("steady.csv", |w| {
        let mut w = csv::Writer::from_writer(w);
        w.write_record(["z", "x", "c_a", "c_b"]).map_err(csv_io)?;
        for i in 0..steady.z.len() {
            w.serialize((steady.z[i], steady.x[i], steady.c_a[i], steady.c_b[i])).map_err(csv_io)?;
        }
        w.flush()
    });
    #[derive(Serialize)]
    struct SteadySummary<'a> {
        grainsort: &'static str,
        scene: &'a Scene,
        #[serde(skip_serializing_if = "Option::is_none")]
        ratios: Option<Ratios>,
        coefficients: Coefficients,
        constant: f64,
        interface: Option<f64>,
        centroids: crate::model::Centroids,
        warnings: &'a [Warning],
    }
    let summary = SteadySummary {
        grainsort: env!("CARGO_PKG_VERSION"),
        scene: &steady.scene,
        ratios: steady.scene.physics.grains.map(|g| g.ratios()),
        coefficients: steady.coefficients,
        constant: steady.constant,
        interface: steady.interface,
        centroids: steady.centroids,
        warnings: &steady.warnings,
    };
    out.write("summary.json", |w| write_json(w, &summary));
    out.finish()
}

/// Largest scene or sweep file read: 256 MiB, where 10⁶ listed output times (`scene::MAX_OUTPUTS`)
/// take about 25 MB and a sweep that lists every value of a [`crate::sweep::MAX_SCENES`]-value
/// axis by hand about 140 MB. A larger file is refused before it is read into memory.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// The text of a scene or sweep file, at most [`MAX_INPUT_BYTES`] long (`InvalidData` beyond it,
/// or when it is not UTF-8); errors name the file. A device or a pipe that never ends, whose
/// length is not known before, is cut at the limit and refused.
pub fn read_input(path: &Path) -> io::Result<String> {
    let file = fs::File::open(path).map_err(context(path))?;
    let len = file.metadata().map_err(context(path))?.len();
    let too_large = |len: u64| {
        let what = format!("{len} bytes, more than the {MAX_INPUT_BYTES} a scene or sweep file may have");
        io::Error::new(io::ErrorKind::InvalidData, format!("{}: {what}", path.display()))
    };
    if len > MAX_INPUT_BYTES {
        return Err(too_large(len));
    }
    let mut text = String::new();
    io::Read::read_to_string(&mut io::Read::take(file, MAX_INPUT_BYTES + 1), &mut text).map_err(context(path))?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_large(text.len() as u64));
    }
    Ok(text)
}

pub(crate) fn context(path: &Path) -> impl Fn(io::Error) -> io::Error + '_ {
    // A path given by a user can be long: its echo is bounded as every input's is.
    move |e| io::Error::new(e.kind(), format!("{}: {e}", crate::text::echo(&path.display().to_string())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs::File;

    /// A device that takes `room` bytes, then fails as a full disk does.
    struct Full<'a> {
        inner: &'a mut dyn Write,
        room: usize,
    }

    impl Write for Full<'_> {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.room == 0 {
                return Err(io::Error::new(io::ErrorKind::StorageFull, "No space left on device"));
            }
            let n = buf.len().min(self.room);
            self.room -= n;
            self.inner.write(&buf[..n])
        }

        fn flush(&mut self) -> io::Result<()> {
            self.inner.flush()
        }
    }

    fn small_run() -> Solution {
        let mut scene = Scene::default();
        scene.grid.cells = 20;
        scene.time.end = Some(100.0);
        scene.time.output_count = Some(5);
        crate::simulate(&scene).unwrap()
    }

    pub(crate) fn names(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        n.sort();
        n
    }

    #[test]
    fn a_full_disk_leaves_no_partial_file_and_the_old_one_intact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("profiles.csv");
        let solution = small_run();
        let mut whole = Vec::new();
        write_profiles(&mut whole, &solution).unwrap();
        assert!(whole.len() > 1000);

        // The disk fills up half-way through a new file: the error names it, nothing is left.
        let e = write_atomic(&path, |w| write_profiles(&mut Full { inner: w, room: 600 }, &solution)).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::StorageFull);
        assert!(e.to_string().starts_with(&format!("cannot write {}: ", path.display())), "{e}");
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));

        // Over an old file: the old file is left as it was.
        fs::write(&path, "the old run's profiles\n").unwrap();
        write_atomic(&path, |w| write_profiles(&mut Full { inner: w, room: 600 }, &solution)).unwrap_err();
        assert_eq!(fs::read_to_string(&path).unwrap(), "the old run's profiles\n");
        assert_eq!(names(dir.path()), ["profiles.csv"]);

        // With room, the new file replaces it whole, readable as a plain file would be.
        write_atomic(&path, |w| write_profiles(w, &solution)).unwrap();
        assert_eq!(fs::read(&path).unwrap(), whole);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let plain = dir.path().join("plain");
            File::create(&plain).unwrap();
            let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode(&path), mode(&plain), "the umask's mode, not a temporary file's 0600");
        }
    }

    #[test]
    fn every_writer_passes_a_write_error_on() {
        let solution = small_run();
        let mut sink = Vec::new();
        for room in [0, 10, 100] {
            assert!(write_profiles(&mut Full { inner: &mut sink, room }, &solution).is_err());
            assert!(write_centroids(&mut Full { inner: &mut sink, room }, &solution).is_err());
            let summary = SummaryFile::new(&solution, run::Summary::of(&solution, None));
            assert!(write_json(&mut Full { inner: &mut sink, room }, &summary).is_err());
        }
    }

    #[test]
    fn a_run_replaces_the_files_of_the_one_before_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for name in ["profiles.csv", "steady.csv", "sweep.svg", "notes.txt"] {
            fs::write(d.join(name), "old").unwrap();
        }
        let mut out = OutDir::new(d, Contents::Single).unwrap();
        out.write("centroids.csv", |w| w.write_all(b"new"));
        out.write("summary.json", |w| w.write_all(b"new"));
        let written = out.finish().unwrap();
        assert_eq!(written, [d.join("centroids.csv"), d.join("summary.json")]);
        assert_eq!(names(d), ["centroids.csv", "notes.txt", "summary.json"]);

        // One file fails: it is absent (its old version belonged to the run before), the rest is written.
        fs::write(d.join("profiles.csv"), "old").unwrap();
        let mut out = OutDir::new(d, Contents::Single).unwrap();
        out.write("profiles.csv", |w| w.write_all(b"part").and(Err(io::Error::other("disk full"))));
        out.write("summary.json", |w| w.write_all(b"newer"));
        let e = out.finish().unwrap_err().to_string();
        assert!(e.contains("profiles.csv: disk full") && e.contains("(written: "), "{e}");
        assert_eq!(names(d), ["notes.txt", "summary.json"]);
        assert_eq!(fs::read_to_string(d.join("summary.json")).unwrap(), "newer");

        // Nothing could be written: the earlier result stays whole.
        let mut out = OutDir::new(d, Contents::Single).unwrap();
        out.write("summary.json", |_| Err(io::Error::other("disk full")));
        out.finish().unwrap_err();
        assert_eq!(names(d), ["notes.txt", "summary.json"]);
        assert_eq!(fs::read_to_string(d.join("summary.json")).unwrap(), "newer");

        // Plots replace plots only.
        let mut out = OutDir::new(d, Contents::Plots).unwrap();
        out.write("centroids.svg", |w| w.write_all(b"<svg/>"));
        out.finish().unwrap();
        assert_eq!(names(d), ["centroids.svg", "notes.txt", "summary.json"]);
    }

    /// Issue 22, item 9: killed between two files, a command leaves its own files only, never
    /// some of its own beside the rest of the result before (the old files go just before the
    /// first new one takes its name), and until then the old result whole.
    #[test]
    fn the_directory_holds_one_commands_files_at_every_moment() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for name in ["profiles.csv", "centroids.csv", "summary.json", "notes.txt"] {
            fs::write(d.join(name), "old").unwrap();
        }
        let mut out = OutDir::new(d, Contents::Single).unwrap();
        out.write("profiles.csv", |w| {
            // Being written: the old result is whole.
            assert_eq!(names(d).iter().filter(|n| !n.starts_with(".grainsort-")).count(), 4);
            w.write_all(b"new")
        });
        out.write("summary.json", |w| {
            let seen: Vec<String> = names(d).into_iter().filter(|n| !n.starts_with(".grainsort-")).collect();
            assert_eq!(seen, ["notes.txt", "profiles.csv"], "no old centroids or summary beside the new profiles");
            w.write_all(b"new")
        });
        out.finish().unwrap();
        assert_eq!(names(d), ["notes.txt", "profiles.csv", "summary.json"]);
    }

    /// A device that never ends is refused at the limit, not read until memory runs out.
    #[test]
    fn an_endless_file_is_refused_at_the_limit() {
        let e = read_input(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("/dev/zero: 268435457 bytes, more than the 268435456"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        fs::write(&path, "slope_deg = 20.0\n").unwrap();
        assert_eq!(read_input(&path).unwrap(), "slope_deg = 20.0\n");
    }

    #[test]
    fn a_single_result_refuses_a_sweep_directory() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(RESULTS), "").unwrap();
        let e = prepare(dir.path(), Contents::Single).unwrap_err();
        assert!(e.to_string().contains("holds a sweep's results.jsonl"), "{e}");
        prepare(dir.path(), Contents::Sweep).unwrap();
        prepare(dir.path(), Contents::Plots).unwrap();
        // A path through a regular file is found before anything is computed.
        let file = dir.path().join("file");
        fs::write(&file, "").unwrap();
        assert!(prepare(&file.join("x"), Contents::Single).is_err());
        assert!(prepare(&file, Contents::Single).is_err());
    }
}
