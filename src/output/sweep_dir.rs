//! A sweep run into its directory: the plan against the records already there, each scene's
//! files and record written as it finishes, then the records joined and the plots drawn. The
//! command line's `grainsort sweep` and Python's `grainsort.sweep(…, out=DIR)` are this one
//! path, so that either resumes what the other left.
//!
//! ```
//! use grainsort::output::SweepDir;
//! use grainsort::sweep::Sweep;
//!
//! let dir = tempfile::tempdir()?;
//! let sweep = Sweep::from_toml(
//!     "[base]\ngrid.cells = 20\ntime.end = 50.0\noutput.plots = false\n[axes]\nslope_deg = [24.0, 26.0]",
//! )?;
//! let first = SweepDir::open(dir.path(), &sweep, None, false, None, "example")?;
//! assert_eq!(first.plan().todo, [0, 1]);
//! let ran = first.run(None, |_| (), |_, _, _| ())?;
//! assert!(first.finish(&ran.results).problems.is_empty());
//! drop(first);
//!
//! // The same sweep again: both scenes are done, and their records come back.
//! let again = SweepDir::open(dir.path(), &sweep, None, false, None, "example")?;
//! assert!(again.plan().todo.is_empty());
//! assert_eq!(again.records()?.len(), 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::{prepare, remove_replaced, write_scene_folder, Contents, Results, ResultsError, PLOTS};
use crate::solver::Observer;
use crate::sweep::{run_with, Damaged, Keyed, Plan, Point, Ran, Record, Shard, Sweep, SweepError};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Why a sweep could not be run into its directory.
#[derive(Debug, thiserror::Error)]
pub enum SweepDirError {
    /// The sweep, or the shard of it, was refused before anything was written.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// The directory cannot be created or written, or the path is empty.
    #[error("cannot use the sweep directory: {source}")]
    Unusable {
        /// The directory.
        dir: PathBuf,
        /// Why, naming the directory.
        source: io::Error,
    },
    /// The directory is another sweep's now, or its `results.jsonl` is damaged.
    #[error(transparent)]
    Results(#[from] ResultsError),
}

/// How one scene of a sweep ended in its directory.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Stored {
    /// It ran to its stop; its files and its record are written.
    Ok,
    /// A solver failure, not computable, or refused when it was validated: its record (and the
    /// files of its partial solution, if it ran) are written.
    Failed,
    /// Its files or its record could not be written: why, naming the scene.
    Unwritten(String),
}

/// What [`SweepDir::finish`] found and did.
#[derive(Debug, Default)]
pub struct Finished {
    /// Scenes of this run that ran to their stop.
    pub ok: usize,
    /// Scenes of this run that failed ([`Stored::Failed`]).
    pub failed: usize,
    /// Why scenes of this run were not written, one line each.
    pub unwritten: Vec<String>,
    /// What else went wrong: joining the records, removing stale files, drawing the plots.
    pub problems: Vec<String>,
    /// The plots drawn.
    pub plots: Vec<PathBuf>,
}

/// A shard of a sweep, planned against its locked directory: [`SweepDir::open`]. The directory
/// stays locked until this is dropped.
#[derive(Debug)]
pub struct SweepDir<'s> {
    sweep: &'s Sweep,
    keyed: Keyed<'s>,
    results: Results,
    plan: Plan,
    cut: Option<Damaged>,
}

impl<'s> SweepDir<'s> {
    /// Checks and keys `shard` of `sweep` (every scene without one) on rayon's current pool
    /// ([`Sweep::keyed`]), then creates and locks `dir` (for `command`, which the lock file
    /// names to anyone refused) and plans the scenes left against the records in its
    /// `results.jsonl` ([`Keyed::plan`]; failed ones run again with `retry_failed`). A sweep
    /// refused leaves no directory behind.
    pub fn open(
        dir: &Path,
        sweep: &'s Sweep,
        shard: Option<Shard>,
        retry_failed: bool,
        interrupt: Option<&AtomicBool>,
        command: &str,
    ) -> Result<SweepDir<'s>, SweepDirError> {
        let keyed = sweep.keyed(shard, interrupt)?;
        let unusable = |source| SweepDirError::Unusable { dir: dir.to_path_buf(), source };
        // An empty path would put the records into whatever directory the process is in.
        if dir.as_os_str().is_empty() {
            return Err(unusable(io::Error::new(io::ErrorKind::InvalidInput, "an empty path names no directory")));
        }
        prepare(dir, Contents::Sweep).map_err(unusable)?;
        let (results, opened) = Results::open(dir, command)?;
        let runs = dir.join("runs");
        std::fs::create_dir_all(&runs).map_err(super::context(&runs)).map_err(unusable)?;
        let plan = keyed.plan(&opened.records, retry_failed, interrupt)?;
        Ok(SweepDir { sweep, keyed, results, plan, cut: opened.cut })
    }

    /// What is left to run, and what was done before.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The last line of `results.jsonl`, cut short by an interrupted write, that [`open`]
    /// removed: its scene runs again.
    ///
    /// [`open`]: SweepDir::open
    pub fn cut(&self) -> Option<&Damaged> {
        self.cut.as_ref()
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        self.results.dir()
    }

    /// Runs the scenes of [`plan`](SweepDir::plan) in parallel on rayon's current pool
    /// ([`run_with`], with the same `interrupt` and `observer`), writing each scene's files
    /// into `runs/NAME/` and then its record, whole, into `results.jsonl`: a record is there
    /// only when its files are. `each` sees every scene, its record and how it was stored, on
    /// the thread that ran it, once both are written.
    pub fn run<O: Observer>(
        &self,
        interrupt: Option<&Arc<AtomicBool>>,
        observer: impl Fn(&Point) -> O + Sync,
        each: impl Fn(&Point, &Record, &Stored) + Sync,
    ) -> Result<Ran<Stored>, SweepError> {
        let total = self.plan.total;
        run_with(self.sweep, &self.plan.todo, interrupt, observer, |point, result| {
            let mut record = Record::new(point, &result);
            // A scene refused, or one that asks for no tables, has no files: its record holds its summary.
            let with_files = result.as_ref().ok().filter(|o| o.solution.scene.output.tables());
            let written = with_files.map_or(Ok(()), |outcome| {
                let place = self.results.place(point, total);
                write_scene_folder(&self.dir().join(&place), outcome, record.summary.clone())?;
                record.run_dir = Some(place);
                Ok(())
            });
            let stored = match written.and_then(|()| self.results.append(&record)) {
                Err(e) => Stored::Unwritten(format!("scene {}: {e}", point.index)),
                Ok(()) if record.is_ok() => Stored::Ok,
                Ok(()) => Stored::Failed,
            };
            each(point, &record, &stored);
            stored
        })
    }

    /// After [`run`](SweepDir::run) gave `stored`: joins the two records of a scene run again,
    /// removes the files a sweep replaces, and draws the plots from every record when the
    /// sweep's first scene asks for them (those already there are kept when nothing ran).
    pub fn finish(&self, stored: &[Stored]) -> Finished {
        let mut finished = Finished::default();
        for s in stored {
            match s {
                Stored::Ok => finished.ok += 1,
                Stored::Failed => finished.failed += 1,
                Stored::Unwritten(why) => finished.unwritten.push(why.clone()),
            }
        }
        // Before the plots read the records: no scene has two then.
        if let Err(e) = self.results.compact() {
            finished.problems.push(e.to_string());
        }
        let keep: Vec<PathBuf> =
            if self.plan.todo.is_empty() { PLOTS.iter().map(|p| self.dir().join(p)).collect() } else { Vec::new() };
        if let Err(e) = remove_replaced(self.dir(), Contents::Sweep, &keep) {
            finished.problems.push(e.to_string());
        }
        self.plot(&mut finished);
        finished
    }

    #[cfg(feature = "plots")]
    fn plot(&self, finished: &mut Finished) {
        // The plan validated the first scene.
        if let Some(first) = self.sweep.point(0).ok().filter(|p| p.scene.output.plots) {
            let log_tau = first.scene.time.spacing.is_geometric();
            match super::plot_dir(self.dir(), None, log_tau) {
                Ok(plotted) => finished.plots = plotted.written,
                Err(e) => finished.problems.push(e.to_string()),
            }
        }
    }

    #[cfg(not(feature = "plots"))]
    fn plot(&self, _: &mut Finished) {}

    /// Every record of the shard's scenes in the directory (those done before and those of
    /// this run), one per scene, in product order.
    pub fn records(&self) -> io::Result<Vec<Record>> {
        let records = super::read_records(self.dir())?.records;
        Ok(self.keyed.select(records))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(axis: &str) -> Sweep {
        Sweep::from_toml(&format!(
            "[base]\ngrid.cells = 20\ntime.end = 50.0\noutput.plots = false\n[axes]\nslope_deg = {axis}"
        ))
        .unwrap()
    }

    #[test]
    fn a_second_sweep_runs_only_its_new_scenes_and_returns_only_its_own_records() {
        let dir = tempfile::tempdir().unwrap();
        let first = sweep("[24.0, 26.0]");
        let open = SweepDir::open(dir.path(), &first, None, false, None, "test").unwrap();
        let ran = open.run(None, |_| (), |_, _, _| ()).unwrap();
        assert_eq!(ran.results, [Stored::Ok, Stored::Ok]);
        let finished = open.finish(&ran.results);
        assert_eq!((finished.ok, finished.failed), (2, 0));
        drop(open);

        let second = sweep("[26.0, 28.0]");
        let open = SweepDir::open(dir.path(), &second, None, false, None, "test").unwrap();
        // 26° is done; 24° is a stranger to this sweep.
        assert_eq!((open.plan().todo.as_slice(), open.plan().done, open.plan().strangers), (&[1][..], 1, 1));
        let ran = open.run(None, |_| (), |_, _, _| ()).unwrap();
        open.finish(&ran.results);
        let records = open.records().unwrap();
        let slopes: Vec<f64> = records.iter().map(|r| r.parameters["slope_deg"].as_f64().unwrap()).collect();
        assert_eq!(slopes, [26.0, 28.0]);
        assert!(records.iter().all(|r| dir.path().join(r.run_dir.as_ref().unwrap()).join("summary.json").is_file()));
    }

    #[test]
    fn a_directory_in_use_is_refused_naming_its_holder() {
        let dir = tempfile::tempdir().unwrap();
        let s = sweep("[24.0]");
        let _held = SweepDir::open(dir.path(), &s, None, false, None, "first").unwrap();
        match SweepDir::open(dir.path(), &s, None, false, None, "second") {
            Err(SweepDirError::Results(ResultsError::Busy { holder, .. })) => {
                assert!(holder.contains("first"), "{holder}")
            }
            other => panic!("expected Busy, got {other:?}"),
        }
    }

    #[test]
    fn an_empty_path_is_refused() {
        let e = SweepDir::open(Path::new(""), &sweep("[24.0]"), None, false, None, "test").unwrap_err();
        assert_eq!(e.to_string(), "cannot use the sweep directory: an empty path names no directory");
    }

    #[test]
    fn a_refused_sweep_leaves_no_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let s = sweep("[24.0, 95.0]");
        assert!(matches!(SweepDir::open(&dir, &s, None, false, None, "test"), Err(SweepDirError::Sweep(_))));
        assert!(!dir.exists());
    }

    /// The records of a [`Results`] reach the file by [`Results::commit`], when it is dropped,
    /// and without either by its committer within a few [`COMMIT_INTERVAL`]s.
    #[test]
    fn records_are_written_by_commit_by_drop_and_by_the_committer() {
        use crate::output::{read_records, COMMIT_INTERVAL};
        let s = sweep("[24.0, 26.0, 28.0]");
        let record = |k: usize| {
            let point = s.point(k).unwrap();
            let outcome = crate::Run::new(&point.scene).execute();
            Record::new(&point, &outcome)
        };
        let dir = tempfile::tempdir().unwrap();
        let count = || read_records(dir.path()).unwrap().records.len();
        let (results, _) = Results::open(dir.path(), "test").unwrap();
        results.append(&record(0)).unwrap();
        results.commit().unwrap();
        assert_eq!(count(), 1);
        results.append(&record(1)).unwrap();
        let start = std::time::Instant::now();
        while count() < 2 {
            assert!(start.elapsed() < 10 * COMMIT_INTERVAL, "the committer wrote nothing");
            std::thread::sleep(COMMIT_INTERVAL / 20);
        }
        results.append(&record(2)).unwrap();
        drop(results);
        let records = read_records(dir.path()).unwrap().records;
        let slopes: Vec<f64> = records.iter().map(|r| r.parameters["slope_deg"].as_f64().unwrap()).collect();
        assert_eq!(slopes, [24.0, 26.0, 28.0]);
    }

    /// A scene's folder is replaced whole when it runs again: what the earlier run left goes.
    #[test]
    fn a_scene_run_again_gets_a_new_folder_whole() {
        let dir = tempfile::tempdir().unwrap();
        let s = sweep("[24.0]");
        let run = || {
            let open = SweepDir::open(dir.path(), &s, None, true, None, "test").unwrap();
            let ran = open.run(None, |_| (), |_, _, _| ()).unwrap();
            assert!(open.finish(&ran.results).problems.is_empty());
            open.records().unwrap().remove(0)
        };
        let folder = dir.path().join(run().run_dir.unwrap());
        let names = || {
            let mut n: Vec<String> =
                std::fs::read_dir(&folder).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
            n.sort();
            n
        };
        let written = names();
        assert!(written.contains(&"summary.json".to_string()), "{written:?}");
        std::fs::remove_file(dir.path().join(crate::output::RESULTS)).unwrap();
        std::fs::write(folder.join("left.csv"), "an earlier run's").unwrap();
        assert_eq!(dir.path().join(run().run_dir.unwrap()), folder);
        assert_eq!(names(), written);
        let runs: Vec<_> = std::fs::read_dir(dir.path().join("runs")).unwrap().collect();
        assert_eq!(runs.len(), 1, "no temporary folder is left");
    }

    /// A scene that asks for no tables gets no folder: its record is all there is of it.
    #[test]
    fn a_scene_without_tables_gets_its_record_only() {
        let dir = tempfile::tempdir().unwrap();
        let s = Sweep::from_toml(
            "[base]\ngrid.cells = 20\ntime.end = 50.0\n[base.output]\nprofiles = \"none\"\ncentroids = false\n\
             transport = false\n[axes]\nslope_deg = [24.0, 26.0]",
        )
        .unwrap();
        let open = SweepDir::open(dir.path(), &s, None, false, None, "test").unwrap();
        let ran = open.run(None, |_| (), |_, _, _| ()).unwrap();
        assert_eq!(ran.results, [Stored::Ok, Stored::Ok]);
        assert!(open.finish(&ran.results).problems.is_empty());
        let records = open.records().unwrap();
        assert!(records.iter().all(|r| r.run_dir.is_none() && r.summary.transport.is_some()), "{records:?}");
        assert_eq!(std::fs::read_dir(dir.path().join("runs")).unwrap().count(), 0);
    }
}
