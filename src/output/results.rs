//! A sweep's `results.jsonl`: one JSON record per finished scene, and each scene's files in
//! `runs/`.

use super::context;
use crate::sweep::{parse_records, Record};
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A sweep's `results.jsonl`, opened for appending one line per finished scene.
#[derive(Debug)]
pub struct Results {
    file: std::sync::Mutex<File>,
}

/// The name of a sweep's results file.
pub const RESULTS: &str = "results.jsonl";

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
