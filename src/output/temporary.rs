//! Temporary files and folders: what a file or a run's folder is written as before it takes its
//! name, and how they are cleaned up when their writer is killed.
//!
//! Each is named `.grainsort-PID-HOST-XXXXXX` beside what it becomes: the process id and host
//! of its writer, and six random characters. While a process runs, every temporary it has
//! made and not yet renamed or removed is listed here, so that a handler of SIGINT or SIGTERM
//! (the command line's) removes them all with [`remove_temporaries`] before the process dies.
//! A process killed outright (SIGKILL, a power cut) leaves its temporaries; the next command
//! that writes in that directory removes them ([`remove_stale`]) once it can tell that their
//! writer has ended: same host, and no process with that id. A temporary of another host
//! (a shared file system: NFS, Lustre) or of a live process is never touched, nor a name of
//! any other form.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, OnceLock};

/// Every temporary name starts so.
pub(crate) const PREFIX: &str = ".grainsort-";

/// The temporaries of this process, and whether [`remove_temporaries`] has run.
struct Live {
    paths: Vec<PathBuf>,
    closed: bool,
}

static LIVE: Mutex<Live> = Mutex::new(Live { paths: Vec::new(), closed: false });

/// The list, held while a temporary is made, renamed or removed, so that [`remove_temporaries`]
/// never runs half-way through one of these.
fn live() -> MutexGuard<'static, Live> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// This host's name as temporary names carry it: letters, digits, `.`, `-` and `_`, at most
/// 64 characters.
fn host() -> &'static str {
    static HOST: OnceLock<String> = OnceLock::new();
    HOST.get_or_init(|| {
        let name = gethostname::gethostname().to_string_lossy().into_owned();
        let clean: String = name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || ".-_".contains(c) { c } else { '_' })
            .take(64)
            .collect();
        if clean.is_empty() {
            "localhost".into()
        } else {
            clean
        }
    })
}

/// `.grainsort-PID-HOST-`, the start of this process's temporary names.
fn own_prefix() -> String {
    format!("{PREFIX}{}-{}-", std::process::id(), host())
}

/// Makes a temporary with `make`, which is given the prefix of its name, and lists it, all
/// under the lock: a signal handler finds every temporary that exists. Refused once
/// [`remove_temporaries`] has run (the process is about to die).
fn make<T: AsRef<Path>>(make: impl FnOnce(&str) -> io::Result<T>) -> io::Result<Listed<T>> {
    let mut live = live();
    if live.closed {
        return Err(io::Error::other("interrupted by a signal"));
    }
    let made = make(&own_prefix())?;
    let path = made.as_ref().to_path_buf();
    live.paths.push(path.clone());
    Ok(Listed { path, item: Some(made) })
}

fn unlist(live: &mut Live, path: &Path) {
    if let Some(i) = live.paths.iter().position(|p| p == path) {
        live.paths.swap_remove(i);
    }
}

/// A listed temporary: removed (by `T`'s own drop), and then taken off the list, when dropped
/// unless it took its place.
pub(crate) struct Listed<T> {
    path: PathBuf,
    /// Taken when it takes its place.
    item: Option<T>,
}

impl<T> Listed<T> {
    /// Where it is.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// `place` puts it in its place (`Ok`) or fails, in which case it is removed; either way it
    /// is then off the list. Under the lock, so that a signal handler runs before or after.
    fn place<R>(mut self, place: impl FnOnce(T, &Path) -> io::Result<R>) -> io::Result<R> {
        let mut live = live();
        let item = self.item.take().ok_or_else(|| io::Error::other("a temporary used twice"))?;
        let placed = place(item, &self.path);
        unlist(&mut live, &self.path);
        placed
    }
}

impl<T> Drop for Listed<T> {
    fn drop(&mut self) {
        let mut live = live();
        drop(self.item.take());
        unlist(&mut live, &self.path);
    }
}

/// A temporary file, to become a file.
pub(crate) type TempFile = Listed<tempfile::NamedTempFile>;

/// A temporary file in `dir`, to become a file of the umask's mode (executable for `script`).
pub(crate) fn file(dir: &Path, script: bool) -> io::Result<TempFile> {
    make(|prefix| {
        let mut builder = tempfile::Builder::new();
        builder.prefix(prefix);
        // The default 0600 of a temporary file would stay with the file it becomes.
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(if script { 0o777 } else { 0o666 }));
        #[cfg(not(unix))]
        let _ = script;
        builder.tempfile_in(dir)
    })
}

impl TempFile {
    /// The open file.
    pub(crate) fn as_file_mut(&mut self) -> io::Result<&mut fs::File> {
        self.item.as_mut().map(|f| f.as_file_mut()).ok_or_else(|| io::Error::other("a temporary file renamed"))
    }

    /// Renames the file to `path`, replacing what is there.
    pub(crate) fn persist(self, path: &Path) -> io::Result<()> {
        // On failure the file comes back in the error and is removed with it.
        self.place(|file, _| file.persist(path).map(drop).map_err(|e| e.error))
    }
}

/// A temporary folder, to become a folder.
pub(crate) type TempFolder = Listed<tempfile::TempDir>;

/// A temporary folder in `dir`.
pub(crate) fn folder(dir: &Path) -> io::Result<TempFolder> {
    make(|prefix| tempfile::Builder::new().prefix(prefix).tempdir_in(dir))
}

impl TempFolder {
    /// Puts the folder in place of `to`, which may exist: the old folder is first renamed
    /// aside (to a temporary name, removed after), so that `to` is missing only between two
    /// renames, and never while [`remove_temporaries`] runs.
    pub(crate) fn replace(self, to: &Path) -> io::Result<()> {
        // Nothing in the way (a scene's first folder): one rename.
        if fs::symlink_metadata(to).is_err_and(|e| e.kind() == io::ErrorKind::NotFound) {
            return self.place(|dir, path| fs::rename(path, to).map(|()| drop(dir.keep())));
        }
        let parent = to.parent().unwrap_or(Path::new("."));
        let aside = folder(parent)?;
        let aside_path = aside.path().to_path_buf();
        let placed = self.place(|dir, path| {
            // A directory renames over an empty one.
            let moved = match fs::rename(to, &aside_path) {
                Ok(()) => true,
                Err(e) if e.kind() == io::ErrorKind::NotFound => false,
                Err(e) => return Err(e),
            };
            let placed = fs::rename(path, to);
            match &placed {
                // It is `to` now: nothing to remove.
                Ok(()) => drop(dir.keep()),
                // The old folder goes back, and the new one is removed with `dir`.
                Err(_) if moved => drop(fs::rename(&aside_path, to)),
                Err(_) => {}
            }
            placed
        });
        // `aside`, the old folder when it was not put back, is removed by its drop.
        drop(aside);
        placed
    }
}

/// Removes every temporary file and folder of this process, and refuses to make more: for a
/// handler of SIGINT or SIGTERM (which runs it on a thread of its own, not in the signal
/// handler), just before the process ends. Files already renamed into place are whole; a
/// writer still writing into a removed file writes into nothing, and its rename fails.
pub fn remove_temporaries() {
    let mut live = live();
    live.closed = true;
    remove_listed(live.paths.drain(..));
}

fn remove_listed(paths: impl Iterator<Item = PathBuf>) {
    for path in paths {
        // A folder's files are removed with it; whatever no longer exists needs nothing.
        let _ = fs::remove_file(&path).or_else(|_| fs::remove_dir_all(&path));
    }
}

/// Whether a temporary named `name` belongs to a process of this host that has ended.
fn is_stale(name: &str) -> bool {
    let Some((pid, rest)) = name.strip_prefix(PREFIX).and_then(|r| r.split_once('-')) else { return false };
    let Ok(pid) = pid.parse::<u32>() else { return false };
    let Some((writer_host, _random)) = rest.rsplit_once('-') else { return false };
    writer_host == host() && pid != std::process::id() && !alive(pid)
}

/// Whether a process `pid` may be running on this host: where `/proc` cannot tell, it may.
/// A pid taken again by another process counts as alive, which only delays the clean-up.
fn alive(pid: u32) -> bool {
    !Path::new("/proc/self").exists() || Path::new("/proc").join(pid.to_string()).exists()
}

/// Removes the temporaries in `dir` of grainsort processes of this host that have ended (see
/// the module's documentation); a directory that does not exist has none. What cannot be
/// removed is logged and left: it is in nobody's way.
pub fn remove_stale(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        if !name.to_str().is_some_and(is_stale) {
            continue;
        }
        let path = entry.path();
        let removed = match entry.file_type() {
            Ok(t) if t.is_dir() => fs::remove_dir_all(&path),
            _ => fs::remove_file(&path),
        };
        // Another process may be removing it too.
        if let Err(e) = removed.or_else(|e| if e.kind() == io::ErrorKind::NotFound { Ok(()) } else { Err(e) }) {
            log::warn!("cannot remove the temporary {} of an ended process: {e}", path.display());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::tests::names;
    use std::io::Write;

    /// A pid that no process has: that of a child that has been reaped.
    fn ended_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[test]
    fn temporary_names_carry_their_writer() {
        let dir = tempfile::tempdir().unwrap();
        let file = file(dir.path(), false).unwrap();
        let name = names(dir.path()).remove(0);
        assert!(name.starts_with(&format!(".grainsort-{}-{}-", std::process::id(), host())), "{name}");
        assert!(!is_stale(&name), "this process's own");
        drop(file);
        assert!(names(dir.path()).is_empty());
    }

    /// Only the temporaries of ended processes of this host go; a live writer's, another
    /// host's, older names without a writer and other files stay.
    #[test]
    fn only_the_temporaries_of_ended_writers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let ended = ended_pid();
        let parent = std::os::unix::process::parent_id();
        let stale_file = format!(".grainsort-{ended}-{}-aB3dE9", host());
        let stale_dir = format!(".grainsort-{ended}-{}-Zz9yY8", host());
        let keep = [
            format!(".grainsort-{parent}-{}-qwerty", host()),
            format!(".grainsort-{ended}-another-host-qwerty"),
            ".grainsort-Ab12Cd".to_string(),
            ".grainsort-x-y".to_string(),
            "profiles.csv".to_string(),
        ];
        fs::write(d.join(&stale_file), "part of a file").unwrap();
        fs::create_dir(d.join(&stale_dir)).unwrap();
        fs::write(d.join(&stale_dir).join("summary.json"), "{").unwrap();
        for k in &keep {
            fs::write(d.join(k), "").unwrap();
        }
        remove_stale(d);
        let mut expected = keep.to_vec();
        expected.sort();
        assert_eq!(names(d), expected);
        remove_stale(&d.join("missing"));
    }

    /// What a signal handler does in the middle of a write: every temporary of the process is
    /// listed and goes, the write's rename then fails, and nothing is left. (The list is the
    /// process's: other tests' temporaries are left to them.)
    #[test]
    fn the_listed_temporaries_are_all_there_are() {
        let dir = tempfile::tempdir().unwrap();
        let mut temp = file(dir.path(), false).unwrap();
        temp.as_file_mut().unwrap().write_all(b"half of a file").unwrap();
        let folder = folder(dir.path()).unwrap();
        fs::write(folder.path().join("profiles.csv"), "x").unwrap();
        assert_eq!(names(dir.path()).len(), 2);
        {
            let mut live = live();
            let ours: Vec<PathBuf> = live.paths.iter().filter(|p| p.starts_with(dir.path())).cloned().collect();
            assert_eq!(ours.len(), 2, "{ours:?}");
            live.paths.retain(|p| !p.starts_with(dir.path()));
            remove_listed(ours.into_iter());
        }
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
        assert!(temp.persist(&dir.path().join("profiles.csv")).is_err());
        drop(folder);
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn a_folder_takes_the_place_of_another() {
        let dir = tempfile::tempdir().unwrap();
        let to = dir.path().join("run");
        for content in ["old", "new"] {
            let temp = folder(dir.path()).unwrap();
            fs::write(temp.path().join("summary.json"), content).unwrap();
            temp.replace(&to).unwrap();
            assert_eq!(fs::read_to_string(to.join("summary.json")).unwrap(), content);
            assert_eq!(names(dir.path()), ["run"]);
        }
    }
}
