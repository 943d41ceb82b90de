//! The files of `grainsort fit`: the data files it reads (CSV whose header says what they
//! hold), and `fit.json`, `fitted.toml` and `fit.svg` it writes.

#[cfg(feature = "plots")]
use super::plot::{fit_figure, ErrorAxis, FitPanel, FitSeries};
use super::{write_json, Contents, OutDir};
#[cfg(feature = "plots")]
use crate::fit::Noise;
use crate::fit::{CentroidPoint, DataSet, FitResult, Measurements, ProfilePoint, TimeUnit, MAX_DATA_ROWS};
use crate::model::Evolution;
use crate::scene::Scene;
use serde_json::{json, Map, Value};
use std::io;
use std::path::{Path, PathBuf};

/// The columns of a concentration profile file; the last two are optional.
const PROFILE_COLUMNS: [&str; 5] = ["tau", "z", "c_a", "c_b", "sigma"];
/// The columns of a centroid history file; the last is optional.
const CENTROID_COLUMNS: [&str; 4] = ["tau", "z_a", "z_b", "sigma"];

/// What the header of a data file says it holds.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Profiles,
    Centroids,
}

/// A data file's error: one line naming the file, the line and, where there is one, the column.
fn bad(path: &Path, line: u64, column: Option<&str>, message: impl std::fmt::Display) -> io::Error {
    let column = column.map_or(String::new(), |c| format!(", column `{c}`"));
    io::Error::new(io::ErrorKind::InvalidData, format!("{}, line {line}{column}: {message}", path.display()))
}

/// The kind of data a header announces, and the position of each of its columns.
fn kind_of(path: &Path, header: &csv::StringRecord) -> io::Result<(Kind, Vec<Option<usize>>)> {
    let names: Vec<&str> = header.iter().collect();
    if let Some(name) = names.iter().find(|&&n| !PROFILE_COLUMNS.contains(&n) && !CENTROID_COLUMNS.contains(&n)) {
        let message = format!(
            "unknown column: a data file has the columns {} or {} (the last optional; `t` in seconds \
             for `tau` when the scene gives [grains])",
            "tau,z,c_a[,c_b][,sigma]", "tau,z_a,z_b[,sigma]"
        );
        return Err(bad(path, 1, Some(name), message));
    }
    let at = |c: &str| names.iter().position(|&n| n == c);
    let (kind, columns): (Kind, &[&str]) = if at("z_a").is_some() || at("z_b").is_some() {
        (Kind::Centroids, &CENTROID_COLUMNS)
    } else {
        (Kind::Profiles, &PROFILE_COLUMNS)
    };
    // tau and the two measured columns are required in either kind.
    if let Some(missing) = columns[..3].iter().find(|c| at(c).is_none()) {
        let what = if kind == Kind::Profiles { "tau,z,c_a[,c_b][,sigma]" } else { "tau,z_a,z_b[,sigma]" };
        return Err(bad(path, 1, Some(missing), format!("missing from the header: expected {what}")));
    }
    if let Some(k) = names.iter().enumerate().find_map(|(k, n)| names[..k].contains(n).then_some(k)) {
        return Err(bad(path, 1, Some(names[k]), "given twice"));
    }
    Ok((kind, columns.iter().map(|c| at(c)).collect()))
}

/// Reads a data file and checks it against `scene` (finite values, times within its horizon,
/// heights within its domain; [`DataSet::check`]). Errors are one line naming the file, the
/// line and the column.
pub fn read_data(path: &Path, scene: &Scene) -> io::Result<DataSet> {
    if path.is_dir() {
        return Err(cannot(path, &"it is a directory, not a data file", io::ErrorKind::InvalidInput));
    }
    let file = std::fs::File::open(path).map_err(|e| cannot(path, &e, e.kind()))?;
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(file);
    let header = reader.headers().map_err(|e| csv_error(path, e))?;
    let (header, time_unit, time_column) = seconds_as_tau(path, header, scene)?;
    let (kind, columns) = kind_of(path, &header)?;
    let (lines, values) = read_rows(path, &mut reader, kind, &columns, time_column)?;
    if values.is_empty() {
        return Err(bad(path, 2, None, "no data rows"));
    }
    // Times stay in the file's unit: a fit converts them with each run's own parameters.
    let v = |r: &[Option<f64>], k: usize| r[k].unwrap_or(f64::NAN);
    let measurements = match kind {
        Kind::Profiles => Measurements::Profiles(
            values
                .iter()
                .map(|r| ProfilePoint { time: v(r, 0), z: v(r, 1), c_a: v(r, 2), c_b: r[3], sigma: r[4] })
                .collect(),
        ),
        Kind::Centroids => Measurements::Centroids(
            values.iter().map(|r| CentroidPoint { time: v(r, 0), z_a: v(r, 1), z_b: v(r, 2), sigma: r[3] }).collect(),
        ),
    };
    let data = DataSet { name: path.display().to_string(), time_unit, measurements };
    data.check(scene).map_err(|e| bad(path, lines.get(e.row).copied().unwrap_or(2), Some(e.column), &e.message))?;
    Ok(data)
}

/// A data file that cannot be read at all.
fn cannot(path: &Path, e: &dyn std::fmt::Display, kind: io::ErrorKind) -> io::Error {
    io::Error::new(kind, format!("cannot read {}: {e}", path.display()))
}

/// The error of the CSV reader, at its line of the file.
fn csv_error(path: &Path, e: csv::Error) -> io::Error {
    let line = e.position().map_or(1, |p| p.line());
    let what = match e.kind() {
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("{len} fields where the header has {expected_len}")
        }
        // The file, not a line of it, could not be read.
        csv::ErrorKind::Io(e) => return cannot(path, e, e.kind()),
        _ => e.to_string(),
    };
    bad(path, line, None, what)
}

/// The values of a data row, by column: `None` where empty.
type Row = Vec<Option<f64>>;

/// The data rows of a file of `kind`, each with its line: the value of each of its columns,
/// at `columns` in the record, parsed; the required ones present. `time_column` is the name
/// of the file's time column, for the messages.
fn read_rows(
    path: &Path,
    reader: &mut csv::Reader<std::fs::File>,
    kind: Kind,
    columns: &[Option<usize>],
    time_column: &'static str,
) -> io::Result<(Vec<u64>, Vec<Row>)> {
    let column = |name: &'static str| if name == "tau" { time_column } else { name };
    let names: &[&'static str] = if kind == Kind::Profiles { &PROFILE_COLUMNS } else { &CENTROID_COLUMNS };
    let (mut lines, mut values) = (Vec::new(), Vec::new());
    for record in reader.records() {
        let record = record.map_err(|e| csv_error(path, e))?;
        let line = record.position().map_or(0, |p| p.line());
        if values.len() == MAX_DATA_ROWS {
            return Err(bad(path, line, None, format!("more than {MAX_DATA_ROWS} data rows, the most a fit holds")));
        }
        let row = columns
            .iter()
            .zip(names)
            .map(|(&at, &name)| {
                let Some(at) = at else { return Ok(None) };
                let text = record.get(at).unwrap_or("");
                if text.is_empty() {
                    return Ok(None);
                }
                text.parse::<f64>()
                    .map(Some)
                    .map_err(|_| bad(path, line, Some(column(name)), format!("`{text}` is not a number")))
            })
            .collect::<io::Result<Row>>()?;
        // A required value that is empty is named here; an optional one by the check.
        if let Some(k) = (0..3).find(|&k| row[k].is_none()) {
            return Err(bad(path, line, Some(column(names[k])), "empty"));
        }
        lines.push(line);
        values.push(row);
    }
    Ok((lines, values))
}

/// The header with its column of the evolution variable renamed `tau`, the unit of its values
/// and the column's name in the file. In time: `tau`, or `t` in seconds; downstream (docs/model.md
/// §11): `distance` (x'), or `x_m` (also `distance_m`, as run files name it) in metres. The
/// physical unit needs the scene's `[grains]`.
fn seconds_as_tau(
    path: &Path,
    header: &csv::StringRecord,
    scene: &Scene,
) -> io::Result<(csv::StringRecord, TimeUnit, &'static str)> {
    let evolution = scene.physics.evolution;
    let (plain, si, other): (&'static str, &[&'static str], &str) = match evolution {
        Evolution::Time => ("tau", &["t"], "distance"),
        Evolution::Downstream => ("distance", &["x_m", "distance_m"], "tau"),
    };
    let found = |n: &str| header.iter().any(|h| h == n);
    if found(other) {
        let message = match evolution {
            Evolution::Time => {
                "a column `distance` is a downstream scene's: give `tau` (or `t` in seconds), or the \
                                scene evolution = \"downstream\""
            }
            Evolution::Downstream => {
                "a downstream scene's data give the distance x' as `distance` (or `x_m` in \
                                      metres), not `tau`"
            }
        };
        return Err(bad(path, 1, Some(other), message));
    }
    let Some(&si) = si.iter().find(|&&n| found(n)) else {
        let renamed = header.iter().map(|n| if n == plain { "tau" } else { n }).collect();
        return Ok((renamed, TimeUnit::Tau, plain));
    };
    if found(plain) {
        return Err(bad(path, 1, Some(si), format!("give `{plain}` or `{si}`, not both")));
    }
    if scene.physics.grains.is_none() {
        let message = match evolution {
            Evolution::Time => {
                "times in seconds need the scene's [grains], whose time scale √(r_AB/g) converts \
                                them to τ: give [grains] or the dimensionless time `tau`"
            }
            Evolution::Downstream => {
                "distances in metres need the scene's [grains], whose r_AB converts them to \
                                      x' = x/r_AB: give [grains] or the dimensionless `distance`"
            }
        };
        return Err(bad(path, 1, Some(si), message));
    }
    let renamed = header.iter().map(|n| if n == si { "tau" } else { n }).collect();
    Ok((renamed, TimeUnit::Seconds, si))
}

/// The scene as TOML text, in the layout scene files have.
fn scene_toml(scene: &Scene) -> io::Result<String> {
    toml::to_string(scene).map_err(|e| io::Error::other(format!("cannot write the scene as TOML: {e}")))
}

/// Writes `fit.json`, `fitted.toml` and, with plots, `fit.svg`; returns their paths. Each file
/// is whole or absent.
pub fn write_fit(dir: &Path, result: &FitResult, data: &[DataSet]) -> io::Result<Vec<PathBuf>> {
    let mut out = OutDir::new(dir, Contents::Single)?;
    let record = fit_record(result);
    out.write("fit.json", |w| write_json(w, &record));
    let toml = scene_toml(&result.scene);
    out.write("fitted.toml", |w| w.write_all(toml?.as_bytes()));
    #[cfg(feature = "plots")]
    {
        let svg = figure(result, data);
        out.write("fit.svg", |w| w.write_all(svg?.as_bytes()));
    }
    #[cfg(not(feature = "plots"))]
    let _ = data;
    out.finish()
}

/// What `fit.json` holds: per free parameter its estimate, standard error, 95 % interval
/// (null ends where it is unbounded: JSON has no infinities), start, bound, identifiability and
/// visibility, then the correlation matrix (null in the rows and columns of a parameter that
/// is not identifiable), the residuals' figures, the status, warnings and the fitted scene.
pub fn fit_record(result: &FitResult) -> Value {
    let finite = |v: f64| v.is_finite().then_some(v);
    let params: Map<String, Value> = result
        .params
        .iter()
        .map(|e| {
            let value = json!({
                "estimate": e.estimate,
                "std_error": e.std_error,
                "ci95": e.ci95.map(finite),
                "start": e.start,
                "on_bound": e.on_bound,
                "identifiable": e.identifiable,
                "visibility": finite(e.visibility),
            });
            (e.param.key().to_string(), value)
        })
        .collect();
    json!({
        "params": params,
        "correlation": result.correlation,
        "residual_rms": result.residual_rms,
        "chi2_reduced": result.chi2_reduced,
        "status": result.status,
        "converged": result.converged(),
        "iterations": result.iterations,
        "evaluations": result.evaluations,
        "data_points": result.data_points,
        "noise": result.noise,
        "warnings": result.warnings.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "scene": result.scene,
    })
}

/// `fit.svg`: a panel per data set, each datum with its ±σ bar (the estimated σ where the data
/// set gave none) against the fitted model.
#[cfg(feature = "plots")]
fn figure(result: &FitResult, data: &[DataSet]) -> io::Result<String> {
    let panels: Vec<FitPanel> = data.iter().zip(&result.noise).map(|(d, noise)| panel(result, d, noise)).collect();
    let estimates: Vec<String> = result
        .params
        .iter()
        .map(|e| match e.std_error {
            Some(s) => format!("{} = {:.4} ± {:.2e}", e.param, e.estimate, s),
            None => format!("{} = {:.4} (not identifiable)", e.param, e.estimate),
        })
        .collect();
    let scene = format!("{}; χ²_red = {:.3}, bars ±σ", estimates.join(", "), result.chi2_reduced);
    fit_figure("Data against the fitted model", &scene, &panels)
}

/// The panel of the data set `d`, whose `noise` bars the points without `sigma`.
#[cfg(feature = "plots")]
fn panel(result: &FitResult, d: &DataSet, noise: &Noise) -> FitPanel {
    let sigma = |given: Option<f64>| given.or(noise.sigma).unwrap_or(0.0);
    let name = Path::new(&d.name).file_name().map_or(d.name.clone(), |n| n.to_string_lossy().into_owned());
    let grains = result.scene.physics.grains.is_some();
    match &d.measurements {
        Measurements::Profiles(points) => FitPanel {
            title: format!("{name}: profiles"),
            x_desc: "volume concentration c_A, c_B".into(),
            y_desc: if grains { "height y above the bed, m" } else { "height z = y/h" }.into(),
            errors: ErrorAxis::X,
            series: profile_series(result, d, points, &sigma),
        },
        Measurements::Centroids(points) => FitPanel {
            title: format!("{name}: centroids"),
            x_desc: if grains { "time t, s" } else { "dimensionless time τ" }.into(),
            y_desc: "centroid height z_A, z_B".into(),
            errors: ErrorAxis::Y,
            series: centroid_series(result, d, points, &sigma),
        },
    }
}

/// The time scale in seconds and the depth in metres that the figure's axes are drawn in:
/// with [grains], seconds and metres (docs/model.md §10), as the run's own plots; 1 without.
#[cfg(feature = "plots")]
fn scales(result: &FitResult) -> (f64, f64) {
    result.scene.physics.grains.map_or((1.0, 1.0), |g| (g.time_scale(), g.depth))
}

/// The data's τ at the estimates, as the model was run at them.
#[cfg(feature = "plots")]
fn tau_of(result: &FitResult, d: &DataSet, time: f64) -> f64 {
    d.time_unit.tau(time, &result.scene.physics)
}

/// The profile data `points` of `d` by time, c_A and c_B, each against the model's profile at
/// that time; `sigma` gives a point's bar.
#[cfg(feature = "plots")]
fn profile_series(
    result: &FitResult,
    d: &DataSet,
    points: &[ProfilePoint],
    sigma: &dyn Fn(Option<f64>) -> f64,
) -> Vec<FitSeries> {
    let model = &result.model;
    let (seconds, metres) = scales(result);
    let when = |tau: f64| match result.scene.physics.grains {
        Some(_) => format!("t = {} s", super::plot::number(tau * seconds)),
        None => format!("τ = {tau}"),
    };
    let mut times: Vec<f64> = points.iter().map(|p| tau_of(result, d, p.time)).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let mut series = Vec::new();
    for (k, &tau) in times.iter().enumerate() {
        let at: Vec<&ProfilePoint> = points.iter().filter(|p| tau_of(result, d, p.time) == tau).collect();
        let curve = |c: &ndarray::Array2<f64>| -> Vec<(f64, f64)> {
            model
                .tau
                .iter()
                .position(|&t| t == tau)
                .map_or(Vec::new(), |r| c.row(r).iter().zip(&model.z).map(|(&c, &z)| (c, z * metres)).collect())
        };
        series.push(FitSeries {
            label: format!("c_A, {}", when(tau)),
            colour: k,
            style: 0,
            points: at.iter().map(|p| (p.c_a, p.z * metres)).collect(),
            errors: at.iter().map(|p| sigma(p.sigma)).collect(),
            curve: curve(&model.c_a),
        });
        if at.iter().any(|p| p.c_b.is_some()) {
            let with_b: Vec<&&ProfilePoint> = at.iter().filter(|p| p.c_b.is_some()).collect();
            series.push(FitSeries {
                label: format!("c_B, {}", when(tau)),
                colour: k,
                style: 1,
                points: with_b.iter().map(|p| (p.c_b.unwrap_or(f64::NAN), p.z * metres)).collect(),
                errors: with_b.iter().map(|p| sigma(p.sigma)).collect(),
                curve: curve(&model.c_b),
            });
        }
    }
    series
}

/// The centroid data `points` of `d`, z_A and z_B, against the model's centroid histories;
/// `sigma` gives a point's bar.
#[cfg(feature = "plots")]
fn centroid_series(
    result: &FitResult,
    d: &DataSet,
    points: &[CentroidPoint],
    sigma: &dyn Fn(Option<f64>) -> f64,
) -> Vec<FitSeries> {
    let model = &result.model;
    let (seconds, _) = scales(result);
    let curve = |f: fn(&crate::CentroidRow) -> f64| model.centroids.iter().map(|c| (c.tau * seconds, f(c))).collect();
    vec![
        FitSeries {
            label: "z_A".into(),
            colour: 0,
            style: 0,
            points: points.iter().map(|p| (tau_of(result, d, p.time) * seconds, p.z_a)).collect(),
            errors: points.iter().map(|p| sigma(p.sigma)).collect(),
            curve: curve(|c| c.z_a),
        },
        FitSeries {
            label: "z_B".into(),
            colour: 2,
            style: 1,
            points: points.iter().map(|p| (tau_of(result, d, p.time) * seconds, p.z_b)).collect(),
            errors: points.iter().map(|p| sigma(p.sigma)).collect(),
            curve: curve(|c| c.z_b),
        },
    ]
}
