//! A run directory's files read back into the curves of its figures: the last profile of
//! `profiles.csv`, `centroids.csv` and the scene of `summary.json`. Columns are read by
//! header name; a downstream run's `distance` and `distance_m` stand for `tau` and `t`.

use super::curves::{CentroidCurve, ProfileCurve, Runs};
use super::labels::{common, scene_parts};
use crate::model::Evolution;
use crate::output::context;
use serde::de::DeserializeOwned;
use serde::Deserialize;
use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

/// The curves of the runs in `runs` (each a legend label and a run directory), and the
/// parts of the scene all of them share.
pub(super) fn read_runs(runs: &[(String, PathBuf)]) -> io::Result<Runs> {
    let (mut profiles, mut centroids, mut parts) = (Vec::new(), Vec::new(), Vec::new());
    for (label, run) in runs {
        profiles.extend(final_profile(run, label.clone())?);
        centroids.extend(centroid_curve(run, label.clone())?);
        parts.push(summary_scene(run)?);
    }
    Ok(Runs { profiles, centroids, scene: common(&parts) })
}

/// The scene of a run directory as its title shows it, from `summary.json`: model, slope,
/// size and mass ratio. Empty when there is no `summary.json`.
fn summary_scene(dir: &Path) -> io::Result<Vec<String>> {
    let path = dir.join("summary.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(context(&path)(e)),
    };
    #[derive(Deserialize)]
    struct Summary {
        scene: serde_json::Map<String, serde_json::Value>,
    }
    let summary: Summary = serde_json::from_str(&text)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {e}", path.display())))?;
    Ok(scene_parts(&summary.scene))
}

/// A CSV error as one line naming the file and the line.
fn csv_error(path: &Path, e: &csv::Error) -> io::Error {
    let what = match e.kind() {
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("{len} fields where the header has {expected_len} (a truncated file?)")
        }
        csv::ErrorKind::Deserialize { err, .. } => err.to_string(),
        csv::ErrorKind::Io(err) => err.to_string(),
        _ => e.to_string(),
    };
    let at = e.position().map_or(String::new(), |p| format!(", line {}", p.line()));
    io::Error::new(io::ErrorKind::InvalidData, format!("{}{at}: {what}", path.display()))
}

/// The rows of a CSV file that `keep` keeps, columns by header name; `None` when there is no
/// such file. `keep` adds each row to those kept, read one at a time, so that what is held is
/// what is kept, however long the file.
fn read_csv<T: DeserializeOwned>(path: &Path, mut keep: impl FnMut(&mut Vec<T>, T)) -> io::Result<Option<Vec<T>>> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(context(path)(e)),
    };
    let mut rows = Vec::new();
    for row in csv::Reader::from_reader(file).deserialize() {
        keep(&mut rows, row.map_err(|e| csv_error(path, &e))?);
    }
    if rows.is_empty() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: no rows (an empty or truncated file?)", path.display()),
        ));
    }
    Ok(Some(rows))
}

/// Whether the CSV file at `path` is a downstream run's: its first column is `distance`.
fn downstream(path: &Path) -> io::Result<bool> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| csv_error(path, &e))?;
    let headers = reader.headers().map_err(|e| csv_error(path, &e))?;
    Ok(headers.get(0) == Some(Evolution::Downstream.variable()))
}

/// The last profile of a run directory's `profiles.csv`.
fn final_profile(dir: &Path, label: String) -> io::Result<Option<ProfileCurve>> {
    #[derive(Deserialize)]
    struct Row {
        #[serde(alias = "distance")]
        tau: f64,
        z: f64,
        c_a: f64,
        c_b: f64,
        #[serde(alias = "distance_m")]
        t: Option<f64>,
        y: Option<f64>,
    }
    // The rows of the latest time only.
    let last = |rows: &mut Vec<Row>, row: Row| {
        if rows.last().is_some_and(|r| r.tau != row.tau) {
            rows.clear();
        }
        rows.push(row);
    };
    let path = dir.join("profiles.csv");
    let Some(rows) = read_csv(&path, last)? else { return Ok(None) };
    let tau = rows[0].tau;
    Ok(Some(ProfileCurve {
        label,
        tau,
        downstream: downstream(&path)?,
        z: rows.iter().map(|r| r.z).collect(),
        c_a: rows.iter().map(|r| r.c_a).collect(),
        c_b: rows.iter().map(|r| r.c_b).collect(),
        si: rows[0].t.zip(rows.iter().map(|r| r.y).collect()),
    }))
}

fn centroid_curve(dir: &Path, label: String) -> io::Result<Option<CentroidCurve>> {
    #[derive(Deserialize)]
    struct Row {
        #[serde(alias = "distance")]
        tau: f64,
        z_a: f64,
        z_b: f64,
        #[serde(alias = "distance_m")]
        t: Option<f64>,
    }
    let path = dir.join("centroids.csv");
    let Some(rows) = read_csv(&path, |rows: &mut Vec<Row>, row| rows.push(row))? else {
        return Ok(None);
    };
    Ok(Some(CentroidCurve {
        label,
        tau: rows.iter().map(|r| r.tau).collect(),
        z_a: rows.iter().map(|r| r.z_a).collect(),
        z_b: rows.iter().map(|r| r.z_b).collect(),
        t: rows.iter().map(|r| r.t).collect(),
        downstream: downstream(&path)?,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::plot_dir;

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(name), text).unwrap();
    }

    #[test]
    fn a_truncated_csv_is_an_error_naming_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "profiles.csv", "tau,z,x,c_a,c_b\n0,0.25,0,0.1,0.1\n0,0.75,0,0.1,0.1\n6000,0.25,0.1,0.");
        let e = plot_dir(dir.path(), None, false).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("profiles.csv, line 4: 4 fields where the header has 5"), "{text}");
        assert!(!dir.path().join("profiles.svg").exists());

        // A header cut short, an empty file, a value that is not a number.
        for (csv, expected) in [
            ("tau,z,x\n0,0.5,0\n", "line 2: missing field `c_a`"),
            ("", "no rows"),
            ("tau,z,x,c_a,c_b\n0,0.5,0,0.1,abc\n", "line 2: field 4: invalid float literal"),
        ] {
            write(dir.path(), "profiles.csv", csv);
            let text = plot_dir(dir.path(), None, false).unwrap_err().to_string();
            assert!(text.contains("profiles.csv") && text.contains(expected), "{csv:?}: {text}");
        }
    }

    #[test]
    fn columns_are_read_by_name() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "centroids.csv", "progress,z_b,tau,z_a\n,0.5,0,0.5\n0.5,0.4,10,0.6\n");
        let c = centroid_curve(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!((c.tau, c.z_a, c.z_b), (vec![0.0, 10.0], vec![0.5, 0.6], vec![0.5, 0.4]));
        // Only the last profile of several.
        write(
            dir.path(),
            "profiles.csv",
            "tau,z,x,c_a,c_b\n0,0.5,0,0.2,0.2\n0,1,0,0.2,0.2\n5,0.5,0,0.3,0.1\n5,1,0,0.1,0.3\n",
        );
        let p = final_profile(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!((p.tau, p.z, p.c_a), (5.0, vec![0.5, 1.0], vec![0.3, 0.1]));
    }

    /// With `[grains]` the files carry t (s) and y (m), and the plots use them.
    #[test]
    fn runs_in_physical_units_are_plotted_in_seconds_and_metres() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "centroids.csv", "tau,z_a,z_b,progress,t\n0,0.5,0.5,0,0\n10,0.6,0.4,0.5,0.25\n");
        write(
            dir.path(),
            "profiles.csv",
            "tau,z,x,c_a,c_b,u,t,y\n10,0.25,0,0.2,0.2,1,0.25,0.01\n10,0.75,0,0.3,0.1,2,0.25,0.03\n",
        );
        let c = centroid_curve(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!(c.t, Some(vec![0.0, 0.25]));
        let p = final_profile(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!(p.heights(true), [0.01, 0.03]);
        plot_dir(dir.path(), None, false).unwrap();
        let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(read("centroids.svg").contains("time t, s"));
        let profiles = read("profiles.svg");
        assert!(profiles.contains("height y above the bed, m") && profiles.contains("t = 0.25 s"));
    }
}
