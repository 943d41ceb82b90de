//! A sweep directory: `results.jsonl` with one JSON record per finished scene, each scene's
//! files in `runs/NAME/`, and `grainsort.lock`.
//!
//! One process at a time writes a sweep directory. [`DirLock`] takes an advisory lock
//! (`flock`) on `grainsort.lock` and writes its pid and host into it; a second sweep or merge
//! on the same directory is refused with [`ResultsError::Busy`], which names the holder. The
//! kernel drops the lock when its process ends, however it ends, so a killed sweep leaves no
//! stale lock behind. The lock file stays: removing it would let a process that had opened
//! it lock a file nobody else sees.
//!
//! Under the lock, records are written in batches, one every [`COMMIT_INTERVAL`] (and when the
//! sweep ends): the file system is synced first, so that the files of a scene's folder are on
//! disk before the record that says they are there, and then the batch is appended by one
//! write to the file opened with `O_APPEND`. A process killed before a batch is written loses
//! those records, and their scenes run again; one killed during the write can leave a last
//! line without its newline, which the next [`Results::open`] removes (its scene runs again).
//! A file rewritten as a whole (after a rerun of failed scenes, or by a merge) is written to
//! a temporary file in the directory and renamed over `results.jsonl`, so that it is always
//! either the old file or the new one.

use super::{context, remove_stale, temporary, write_atomic};
use crate::sweep::{join, parse_records, run_name, Damaged, Parsed, Point, Record};
use std::collections::{HashMap, HashSet};
use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

/// The name of a sweep's results file.
pub const RESULTS: &str = "results.jsonl";
/// The name of a sweep directory's lock file.
pub const LOCK: &str = "grainsort.lock";
/// How long a record waits at most before it is written with the others of its batch: a sweep
/// killed outright loses at most this much of its work. A batch costs one sync of the file
/// system; a sync for every scene cost a quarter of a 2 ms scene (docs/benchmarks/sweep.md).
pub const COMMIT_INTERVAL: Duration = Duration::from_secs(1);
/// The most bytes of records held while their batches cannot be written (about 40 000 records):
/// beyond, [`Results::append`] refuses more, and the scenes are reported not written.
const MAX_PENDING: usize = 64 << 20;

/// Why a sweep directory cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// Another process holds the directory's lock.
    #[error("{} is in use by {holder}; wait for it to finish, or use another directory", dir.display())]
    Busy {
        /// The directory.
        dir: PathBuf,
        /// What the holder wrote into the lock file: its pid, host, command and start.
        holder: String,
    },
    /// A complete line of a results file is not a record: it was edited or the disk
    /// damaged it. Nothing is written until it is mended or removed.
    #[error("{} line {}: not a record ({}); mend or remove that line", path.display(), damaged.line, damaged.why)]
    Damaged {
        /// The results file.
        path: PathBuf,
        /// The line.
        damaged: Damaged,
    },
    /// Reading, writing or locking failed.
    #[error(transparent)]
    Io(#[from] io::Error),
}

/// The lock of a sweep directory, held until dropped.
#[derive(Debug)]
pub struct DirLock {
    file: File,
}

impl DirLock {
    /// Creates `dir` if needed and locks it for `command` (e.g. "grainsort sweep"), without
    /// waiting: a directory locked by another process gives [`ResultsError::Busy`].
    pub fn acquire(dir: &Path, command: &str) -> Result<DirLock, ResultsError> {
        fs::create_dir_all(dir).map_err(context(dir))?;
        let path = dir.join(LOCK);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(context(&path))?;
        // A holder writes its line right after locking and empties the file before it lets go,
        // so an empty file or a line not yet whole means a holder that is starting or ending:
        // try again for up to half a second before refusing without its details.
        let mut tries = 0;
        loop {
            match file.try_lock() {
                Ok(()) => break,
                Err(TryLockError::WouldBlock) => match holder(&path) {
                    Some(holder) => return Err(ResultsError::Busy { dir: dir.to_path_buf(), holder }),
                    None if tries < 50 => {
                        tries += 1;
                        std::thread::sleep(std::time::Duration::from_millis(10));
                    }
                    None => {
                        let holder = "another process".to_string();
                        return Err(ResultsError::Busy { dir: dir.to_path_buf(), holder });
                    }
                },
                Err(TryLockError::Error(e)) => {
                    return Err(ResultsError::Io(io::Error::new(
                        e.kind(),
                        format!("{}: cannot lock ({e}); does this file system support flock?", path.display()),
                    )))
                }
            }
        }
        let host = gethostname::gethostname();
        let line = format!(
            "{command}, pid {} on {}, since {}\n",
            std::process::id(),
            host.to_string_lossy(),
            jiff::Timestamp::now().round(jiff::Unit::Second).unwrap_or_else(|_| jiff::Timestamp::now())
        );
        file.set_len(0).and_then(|()| (&file).write_all(line.as_bytes())).map_err(context(&path))?;
        Ok(DirLock { file })
    }
}

impl Drop for DirLock {
    /// Empties the lock file before the lock goes, so that its next holder's details are the only
    /// ones a refused process can read (a killed holder's stay until then).
    fn drop(&mut self) {
        let _ = self.file.set_len(0);
    }
}

/// The holder's line of a lock file, if it is there whole.
fn holder(path: &Path) -> Option<String> {
    fs::read_to_string(path).ok().filter(|text| text.ends_with('\n')).map(|text| text.trim().to_string())
}

/// The text of `path`, empty when there is no such file.
fn read_text(path: &Path) -> io::Result<String> {
    match fs::read_to_string(path) {
        Ok(text) => Ok(text),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(String::new()),
        Err(e) => Err(context(path)(e)),
    }
}

/// The records of `DIR/results.jsonl`, one per scene (the newest), in product order; none
/// when it does not exist. A last line cut short (by an interrupted write, or one still being
/// written) is left out, and returned as [`Opened::cut`]; any other line that is not a record
/// is an error naming it. Takes no lock: a sweep may be appending.
pub fn read_records(dir: &Path) -> io::Result<Opened> {
    let path = dir.join(RESULTS);
    let parsed = parse_records(&read_text(&path)?);
    if let Some(damaged) = parsed.damaged.into_iter().next() {
        let e = ResultsError::Damaged { path, damaged };
        return Err(io::Error::new(io::ErrorKind::InvalidData, e.to_string()));
    }
    Ok(Opened { records: join([parsed.records]).into_iter().map(|(_, r)| r).collect(), cut: parsed.cut })
}

/// Where the files of `record` are in the sweep directory `dir`.
pub fn run_dir(dir: &Path, record: &Record) -> PathBuf {
    match &record.run_dir {
        Some(d) => dir.join(d),
        None => dir.join("runs").join(&record.key),
    }
}

/// Writes `records` as `dir/results.jsonl`, replacing it whole ([`write_atomic`]).
fn rewrite(dir: &Path, records: &[Record]) -> io::Result<()> {
    write_atomic(&dir.join(RESULTS), |w| {
        for r in records {
            serde_json::to_writer(&mut *w, r)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    })
}

/// A sweep directory opened by [`Results::open`]: locked, with `results.jsonl` open for
/// appending, and a thread that writes the records appended, a batch every [`COMMIT_INTERVAL`].
#[derive(Debug)]
pub struct Results {
    dir: PathBuf,
    shared: Arc<Shared>,
    /// Writes the batches; joined when this is dropped.
    committer: Option<JoinHandle<()>>,
    _lock: DirLock,
}

#[derive(Debug)]
struct Shared {
    /// `results.jsonl`.
    path: PathBuf,
    /// The directory, open: what the file system is synced through.
    dir: File,
    state: Mutex<State>,
    /// Held while a batch is synced and written, so that batches go one at a time, in order.
    commit: Mutex<()>,
    /// Wakes the committer to end.
    wake: Condvar,
}

#[derive(Debug)]
struct State {
    file: File,
    /// Length of the file: what a failed write is cut back to.
    len: u64,
    /// The lines appended and not yet written.
    pending: Vec<u8>,
    /// Whether records were written since the last sync of [`Results::commit`].
    unsynced: bool,
    /// Why the last batch could not be written, if it could not (it is tried again with the next).
    failing: Option<String>,
    /// Whether the committer is to end.
    ending: bool,
    /// Folder names in use, with the key of their scene.
    names: HashMap<String, String>,
    /// Keys with a record in the file.
    keys: HashSet<String>,
    /// Whether a key now has two records, which [`Results::compact`] joins.
    doubled: bool,
}

impl Shared {
    fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Syncs the file system, so that the folders of the records pending are on disk, and then
    /// appends those records by one write. A write that fails or falls short is cut back, and
    /// its records are tried again with the next batch.
    fn commit(&self) -> io::Result<()> {
        let _one = self.commit.lock().unwrap_or_else(|e| e.into_inner());
        let batch = std::mem::take(&mut self.state().pending);
        if batch.is_empty() {
            return Ok(());
        }
        let synced = rustix::fs::syncfs(&self.dir).map_err(io::Error::from);
        let mut state = self.state();
        let written = synced.and_then(|()| (&state.file).write_all(&batch));
        if let Err(e) = written {
            let len = state.len;
            // If this fails too, the next open removes the cut line.
            let _ = state.file.set_len(len);
            let later = std::mem::replace(&mut state.pending, batch);
            state.pending.extend_from_slice(&later);
            return Err(context(&self.path)(e));
        }
        state.len += batch.len() as u64;
        state.unsynced = true;
        Ok(())
    }

    /// Commits every [`COMMIT_INTERVAL`] until told to end.
    fn commit_until_ended(&self) {
        loop {
            let state = self.state();
            let (mut state, _) =
                self.wake.wait_timeout_while(state, COMMIT_INTERVAL, |s| !s.ending).unwrap_or_else(|e| e.into_inner());
            if state.ending {
                return;
            }
            drop(state);
            let committed = self.commit();
            state = self.state();
            match committed {
                Ok(()) => state.failing = None,
                Err(e) => {
                    // Said once, not every second.
                    if state.failing.is_none() {
                        log::warn!("{e}; the records are kept and written with the next batch");
                    }
                    state.failing = Some(e.to_string());
                }
            }
        }
    }
}

/// What [`Results::open`] or [`read_records`] found.
#[derive(Debug)]
pub struct Opened {
    /// The records, one per scene.
    pub records: Vec<Record>,
    /// The last line, cut short, that was left out ([`Results::open`] removes it).
    pub cut: Option<Damaged>,
}

impl Results {
    /// Locks the sweep directory `dir` (creating it) and opens its `results.jsonl` for
    /// appending. A cut last line is removed; a scene with two records (a rerun of a failed
    /// scene that was killed before [`Results::compact`]) keeps the newer, and the file is rewritten.
    pub fn open(dir: &Path, command: &str) -> Result<(Results, Opened), ResultsError> {
        let lock = DirLock::acquire(dir, command)?;
        let path = dir.join(RESULTS);
        let text = read_text(&path)?;
        let Parsed { records, damaged, cut, complete } = parse_records(&text);
        remove_stale_in_sweep(dir, &records);
        if let Some(damaged) = damaged.into_iter().next() {
            return Err(ResultsError::Damaged { path, damaged });
        }
        let count = records.len();
        let records: Vec<Record> = join([records]).into_iter().map(|(_, r)| r).collect();
        if records.len() < count {
            rewrite(dir, &records)?;
        }
        let file = OpenOptions::new().create(true).append(true).open(&path).map_err(context(&path))?;
        // Only a cut line follows the complete ones, and after a rewrite there is none.
        let len = if records.len() < count { file.metadata().map_err(context(&path))?.len() } else { complete as u64 };
        file.set_len(len).map_err(context(&path))?;
        let names = records.iter().map(|r| (run_dir_name(r), r.key.clone())).collect();
        let keys = records.iter().map(|r| r.key.clone()).collect();
        let state = State {
            file,
            len,
            pending: Vec::new(),
            unsynced: false,
            failing: None,
            ending: false,
            names,
            keys,
            doubled: false,
        };
        let dir_file = File::open(dir).map_err(context(dir))?;
        let shared = Arc::new(Shared {
            path,
            dir: dir_file,
            state: Mutex::new(state),
            commit: Mutex::new(()),
            wake: Condvar::new(),
        });
        let committer = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("grainsort-records".into())
                .spawn(move || shared.commit_until_ended())
                .map_err(context(dir))?
        };
        let results = Results { dir: dir.to_path_buf(), shared, committer: Some(committer), _lock: lock };
        Ok((results, Opened { records, cut }))
    }

    fn state(&self) -> MutexGuard<'_, State> {
        self.shared.state()
    }

    /// The folder for the files of `point` of a sweep of `total` scenes, relative to the
    /// directory: `runs/` and [`run_name`], with `-KEY` appended when another scene's record
    /// already has that name.
    pub fn place(&self, point: &Point, total: usize) -> String {
        let mut state = self.state();
        let name = unique_name(&mut state.names, run_name(point, total), &point.key);
        format!("runs/{name}")
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends one record as a line, to be written with the next batch ([`COMMIT_INTERVAL`]):
    /// the files it points at must be written by then. Refused while batches cannot be written
    /// and 64 MiB of records wait.
    pub fn append(&self, record: &Record) -> io::Result<()> {
        let mut line = serde_json::to_vec(record)?;
        line.push(b'\n');
        let mut state = self.state();
        if let Some(why) = state.failing.as_ref().filter(|_| state.pending.len() > MAX_PENDING) {
            let held = state.pending.len() >> 20;
            return Err(io::Error::other(format!(
                "{why}; {held} MiB of records wait to be written, and no more are taken"
            )));
        }
        state.pending.extend_from_slice(&line);
        if !state.keys.insert(record.key.clone()) {
            state.doubled = true;
        }
        Ok(())
    }

    /// Writes the records appended so far and syncs them: when it returns, each is on disk with
    /// its files. An error names the file; its records stay pending, and are written by the
    /// next commit (or the next one of the committer's).
    pub fn commit(&self) -> io::Result<()> {
        self.shared.commit()?;
        let mut state = self.state();
        if state.unsynced {
            rustix::fs::syncfs(&self.shared.dir).map_err(|e| context(&self.shared.path)(e.into()))?;
            state.unsynced = false;
        }
        Ok(())
    }

    /// Commits, and leaves one record per scene: a scene that was run again has two, of which
    /// the newer is kept, and the file is rewritten. Call it when no more records come;
    /// dropping the `Results` releases the lock.
    pub fn compact(&self) -> io::Result<()> {
        self.commit()?;
        let mut state = self.state();
        if state.doubled {
            let records = read_records(&self.dir)?.records;
            rewrite(&self.dir, &records)?;
            // Appends would go to the file that was replaced.
            let path = self.dir.join(RESULTS);
            state.file = OpenOptions::new().append(true).open(&path).map_err(context(&path))?;
            state.len = state.file.metadata().map_err(context(&path))?.len();
            state.doubled = false;
        }
        Ok(())
    }
}

impl Drop for Results {
    /// Ends the committer and writes what is pending: the records of a sweep that ended by an
    /// error or an interrupt are kept as those of one that finished.
    fn drop(&mut self) {
        self.state().ending = true;
        self.shared.wake.notify_all();
        if let Some(committer) = self.committer.take() {
            let _ = committer.join();
        }
        if let Err(e) = self.commit() {
            log::warn!("{e}: the records not written are lost, and their scenes run again in the next sweep");
        }
    }
}

/// Removes the temporaries of killed writers in a sweep directory ([`remove_stale`]): in it
/// (a rewrite of `results.jsonl`), in `runs/` (a merge's folders) and in the folders of `runs/`
/// (a scene's files) but those of the scenes `records` holds as done, whose files were all in
/// place before their record was written (a failed scene's folder is written again when it
/// is run again, so it is looked at).
fn remove_stale_in_sweep(dir: &Path, records: &[Record]) {
    remove_stale(dir);
    let runs = dir.join("runs");
    remove_stale(&runs);
    let done: HashSet<PathBuf> = records.iter().filter(|r| r.is_ok()).map(|r| run_dir(dir, r)).collect();
    for entry in fs::read_dir(&runs).into_iter().flatten().flatten() {
        if entry.file_type().is_ok_and(|t| t.is_dir()) && !done.contains(&entry.path()) {
            remove_stale(&entry.path());
        }
    }
}

/// The folder name of a record, as [`run_dir`] has it.
fn run_dir_name(record: &Record) -> String {
    match record.run_dir.as_deref().and_then(|d| d.strip_prefix("runs/")) {
        Some(name) => name.to_string(),
        None => record.key.clone(),
    }
}

/// `name`, or `name-KEY` when another key has it; recorded as taken by `key`.
fn unique_name(names: &mut HashMap<String, String>, name: String, key: &str) -> String {
    let name = match names.get(&name) {
        Some(k) if k != key => format!("{name}-{key}"),
        _ => name,
    };
    names.insert(name.clone(), key.to_string());
    name
}

/// What a merge did.
#[derive(Debug, Default)]
pub struct MergeReport {
    /// Records in the merged `results.jsonl`.
    pub scenes: usize,
    /// Scenes that were not in it before.
    pub new: usize,
    /// Scenes whose record was replaced by a newer one.
    pub replaced: usize,
    /// Records of the inputs identical to the one kept for their scene (all but their
    /// folder): already in `out` from an earlier merge, or in several inputs.
    pub identical: usize,
    /// Records of the inputs left out because their scene had a newer record (or an equally
    /// new, different one, of which the first is kept).
    pub older: usize,
    /// Lines of the inputs that were not records, or were cut short, with their files.
    pub dropped: Vec<(PathBuf, Damaged)>,
}

/// Joins the sweep directories `dirs` into `out`, which may hold results already: one
/// record per scene, the newest (see [`join`]), each with its files copied into `out`.
/// Every directory is locked while this runs, so none may be in use by a sweep. Damaged and
/// cut lines of the inputs are left out and listed in the report; `out`'s own must be mended
/// first. `results.jsonl` is replaced whole, after the files, so that an interrupted merge
/// leaves `out` as it was but for extra folders.
pub fn write_merged(out: &Path, dirs: &[PathBuf]) -> Result<MergeReport, ResultsError> {
    let _lock = DirLock::acquire(out, "grainsort merge")?;
    let out_path = out.join(RESULTS);
    let existing = parse_records(&read_text(&out_path)?);
    if let Some(damaged) = existing.damaged.into_iter().next() {
        return Err(ResultsError::Damaged { path: out_path, damaged });
    }
    remove_stale_in_sweep(out, &existing.records);
    let inputs = distinct_inputs(out, dirs);
    let _locks = inputs.iter().map(|d| DirLock::acquire(d, "grainsort merge")).collect::<Result<Vec<_>, _>>()?;
    let mut report = MergeReport::default();
    let mut sets = vec![existing.records];
    for d in &inputs {
        let path = d.join(RESULTS);
        let parsed = parse_records(&read_text(&path)?);
        report.dropped.extend(parsed.damaged.into_iter().chain(parsed.cut).map(|damaged| (path.clone(), damaged)));
        sets.push(parsed.records);
    }
    let before: HashSet<String> = sets[0].iter().map(|r| r.key.clone()).collect();
    let prints: Vec<(String, u64)> = sets[1..].iter().flatten().map(|r| (r.key.clone(), fingerprint(r))).collect();
    let joined = join(sets);
    report.count_kept(&prints, &joined);
    // The existing records keep their folders; the others get theirs, renamed on a clash.
    let mut names: HashMap<String, String> =
        joined.iter().filter(|(set, _)| *set == 0).map(|(_, r)| (run_dir_name(r), r.key.clone())).collect();
    let mut records = Vec::with_capacity(joined.len());
    for (set, mut r) in joined {
        if set > 0 {
            if before.contains(&r.key) {
                report.replaced += 1;
            } else {
                report.new += 1;
            }
            take_files(out, inputs[set - 1], &mut r, &mut names)?;
        }
        records.push(r);
    }
    rewrite(out, &records)?;
    Ok(report)
}

/// Each of `dirs` once, leaving out `out`, which is no input of itself.
fn distinct_inputs<'a>(out: &Path, dirs: &'a [PathBuf]) -> Vec<&'a PathBuf> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let mut inputs: Vec<&PathBuf> = Vec::new();
    for d in dirs {
        if !same(d, out) && !inputs.iter().any(|i| same(i, d)) {
            inputs.push(d);
        }
    }
    inputs
}

impl MergeReport {
    /// Counts the scenes of `joined` and sorts the input records, keyed fingerprints in
    /// `prints`, into copies of the one kept for their scene and older ones.
    fn count_kept(&mut self, prints: &[(String, u64)], joined: &[(usize, Record)]) {
        // The input records that are the one kept for their scene, the kept one itself not counted.
        let kept: HashMap<&str, u64> = joined.iter().map(|(_, r)| (r.key.as_str(), fingerprint(r))).collect();
        let copies = prints.iter().filter(|(key, f)| kept.get(key.as_str()) == Some(f)).count();
        let taken = joined.iter().filter(|(set, _)| *set > 0).count();
        self.identical = copies - taken;
        self.older = prints.len() - copies;
        self.scenes = joined.len();
    }
}

/// Copies the files of `record`, from the input `input`, into a folder of `out` named as in
/// the input unless `names` has that taken, and points the record there (or nowhere, when
/// the input has no folder for it).
fn take_files(
    out: &Path,
    input: &Path,
    record: &mut Record,
    names: &mut HashMap<String, String>,
) -> Result<(), ResultsError> {
    let from = run_dir(input, record);
    let name = unique_name(names, run_dir_name(record), &record.key);
    record.run_dir = Some(format!("runs/{name}"));
    if from.is_dir() {
        copy_run(&from, &run_dir(out, record))?;
    } else {
        record.run_dir = None;
    }
    Ok(())
}

/// A hash of a record without its folder: equal for copies of one result, wherever their files are.
fn fingerprint(record: &Record) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let bare = Record { run_dir: None, ..record.clone() };
    serde_json::to_string(&bare).unwrap_or_default().hash(&mut h);
    h.finish()
}

/// Copies the files of the folder `from` to the folder `to`, replacing it: into a temporary
/// folder beside `to`, which then takes its place ([`temporary::TempFolder::replace`]).
fn copy_run(from: &Path, to: &Path) -> io::Result<()> {
    let parent = to.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(parent).map_err(context(parent))?;
    let temp = temporary::folder(parent).map_err(context(parent))?;
    for entry in fs::read_dir(from).map_err(context(from))? {
        let entry = entry.map_err(context(from))?;
        if entry.file_type().map_err(context(&entry.path()))?.is_file() {
            fs::copy(entry.path(), temp.path().join(entry.file_name())).map_err(context(&entry.path()))?;
        }
    }
    temp.replace(to).map_err(context(to))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Sweep;

    /// Two records of small scenes.
    fn records() -> Vec<Record> {
        let sweep =
            Sweep::from_toml("[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\nslope_deg = [24.0, 26.0]").unwrap();
        (0..2)
            .map(|k| {
                let point = sweep.point(k).unwrap();
                Record::new(&point, &crate::Run::new(&point.scene).execute())
            })
            .collect()
    }

    /// `dir` opened, its committer ended: batches go only by [`Results::commit`].
    fn without_committer(dir: &Path) -> Results {
        let (mut results, _) = Results::open(dir, "test").unwrap();
        results.state().ending = true;
        results.shared.wake.notify_all();
        results.committer.take().unwrap().join().unwrap();
        results
    }

    /// A batch the file refuses is written whole, in order, with the next; none is cut or lost.
    #[test]
    fn a_batch_that_cannot_be_written_goes_with_the_next() {
        let [first, second] = <[Record; 2]>::try_from(records()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(RESULTS);
        let results = without_committer(dir.path());
        results.append(&first).unwrap();
        // A descriptor open for reading only, in place of the file's: its writes fail.
        let writable = std::mem::replace(&mut results.state().file, File::open(&path).unwrap());
        let e = results.commit().unwrap_err();
        assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
        assert_eq!(fs::read_to_string(&path).unwrap(), "");
        results.append(&second).unwrap();
        results.state().file = writable;
        results.commit().unwrap();
        let lines: Vec<String> = fs::read_to_string(&path).unwrap().lines().map(String::from).collect();
        let expected: Vec<String> = [&first, &second].iter().map(|r| serde_json::to_string(r).unwrap()).collect();
        assert_eq!(lines, expected);
    }

    /// While batches fail, the records held are bounded: past [`MAX_PENDING`] a record is
    /// refused, saying why.
    #[test]
    fn records_held_while_batches_fail_are_bounded() {
        let record = records().remove(0);
        let dir = tempfile::tempdir().unwrap();
        let results = without_committer(dir.path());
        results.state().pending = vec![b' '; MAX_PENDING];
        results.append(&record).unwrap();
        results.state().failing = Some("results.jsonl: No space left on device".into());
        let e = results.append(&record).unwrap_err();
        assert_eq!(
            e.to_string(),
            "results.jsonl: No space left on device; 64 MiB of records wait to be written, and no more are taken"
        );
        results.state().pending.clear();
    }
}
