//! `grainsort fit` and `grainsort sensitivity` as a user meets them: their help, their
//! refusals, and the scenes they write read back by the next command (issue 22).

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_grainsort");

fn grainsort(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("grainsort runs")
}

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The one line a refusal prints on stderr, with exit code 2.
fn refusal(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.starts_with("error: ") && err.lines().count() == 1, "not one error line: {err:?}");
    err
}

/// `grainsort fit --data DATA --free FREE --out OUT` with `extra` arguments.
fn fit(data: &Path, free: &str, out: &Path, extra: &[&str]) -> Output {
    let (data, out) = (data.to_str().unwrap(), out.to_str().unwrap());
    grainsort(&[&["fit", "--data", data, "--free", free, "--out", out][..], extra].concat())
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

const GRAINS: &str = "[grid]\ncells = 30\n[time]\nend = 2000.0\noutput_count = 8\n[grains]\ndiameter_a = 0.006\n\
                      diameter_b = 0.005\ndensity_a = 2650.0\ndensity_b = 2500.0\ndepth = 0.055\n";

/// Item 16: the help of `--free` and `--params` lists every parameter of the one table,
/// the grains' fields and slip_velocity included (it listed 8).
#[test]
fn the_help_lists_every_parameter() {
    let help = |command: &str| ok(&grainsort(&[command, "--help"]));
    let (fit, sensitivity) = (help("fit"), help("sensitivity"));
    for p in grainsort::Parameter::ALL {
        assert!(sensitivity.contains(p.key()), "sensitivity --help lacks {p}: {sensitivity}");
        let fittable = grainsort::fit::fittable().any(|q| q == p);
        assert_eq!(fit.contains(p.key()), fittable, "fit --help and {p}: {fit}");
    }
}

/// Item 16: a data path that is a directory is named as one, not as "line 1" of a file.
#[test]
fn a_directory_given_as_data_is_named_as_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d");
    std::fs::create_dir(&data).unwrap();
    let err = refusal(&fit(&data, "alpha", &dir.path().join("out"), &[]));
    assert!(err.contains("cannot read") && err.contains("is a directory") && !err.contains("line 1"), "{err}");
}

/// Item 13: `--params alpha,alpha` wrote every row twice; it is refused, as `fit` refuses it.
#[test]
fn a_repeated_parameter_is_refused_by_sensitivity_and_fit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let set = ["--set", "grid.cells=20", "--set", "time.end=500", "--out", out.to_str().unwrap()];
    let err = refusal(&grainsort(&[&["sensitivity", "--params", "alpha,restitution,alpha"][..], &set].concat()));
    assert!(err.contains("alpha twice"), "{err}");
    assert!(!out.join("sensitivity.csv").exists());
    let data = dir.path().join("c.csv");
    std::fs::write(&data, "tau,z_a,z_b\n100,0.6,0.4\n200,0.62,0.38\n").unwrap();
    let err =
        refusal(&grainsort(&[&["fit", "--data", data.to_str().unwrap(), "--free", "alpha,alpha"][..], &set].concat()));
    assert!(err.contains("alpha is given twice"), "{err}");
}

/// Items 5 and 12: values no noise or model can give, and times the integrators cannot step
/// to, are one line naming the file, the line and the column.
#[test]
fn impossible_data_values_are_one_line_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("sigma.csv", "tau,z_a,z_b,sigma\n300,0.6,0.35,0.002\n600,0.6,0.35,1e-160\n", "line 3, column `sigma`"),
        ("negative.csv", "tau,z,c_a\n300,0.5,0.2\n600,0.5,-5\n", "line 3, column `c_a`"),
        ("percent.csv", "tau,z,c_a,c_b\n300,0.5,20,30\n", "line 2, column `c_a`"),
        ("tiny.csv", "tau,z_a,z_b\n1e-200,0.6,0.4\n600,0.6,0.4\n", "line 2, column `tau`"),
    ];
    for (name, text, place) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let err = refusal(&fit(&path, "alpha", &dir.path().join("out"), &["--set", "grid.cells=20"]));
        assert!(err.contains(&format!("{}, {place}", path.display())), "{name}: {err}");
        assert!(!err.contains("time.outputs"), "{name}: {err}");
    }
}

/// Item 4: a parameter the data cannot see is said to be so on the console and in fit.json,
/// and the fit is not "converged".
#[test]
fn a_parameter_the_data_cannot_see_is_reported_as_not_identifiable() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let small = ["--set", "grid.cells=30", "--set", "time.end=2000", "--set", "time.output_count=8"];
    let truth = d("truth");
    ok(&grainsort(&[&["run", "-q", "--out", &truth][..], &small].concat()));
    let run = std::fs::read_to_string(dir.path().join("truth/centroids.csv")).unwrap();
    let history: Vec<String> = run.lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect();
    let data = d("centroids.csv");
    std::fs::write(&data, history.join("\n") + "\n").unwrap();
    let fitted = d("fit");
    let stdout = ok(&grainsort(
        &[
            &["fit", "--data", &data, "--free", "max_concentration,alpha", "--set", "alpha=1.2", "--out", &fitted][..],
            &small,
        ]
        .concat(),
    ));
    assert!(stdout.contains("not identifiable after") && !stdout.contains("converged after"), "{stdout}");
    assert!(stdout.contains("warning: max_concentration is not identifiable"), "{stdout}");
    let record = json(&dir.path().join("fit/fit.json"));
    let c_m = &record["params"]["max_concentration"];
    assert_eq!((c_m["estimate"].as_f64(), c_m["identifiable"].as_bool()), (Some(0.586), Some(false)), "{record}");
    assert_eq!(c_m["ci95"], serde_json::json!([null, null]));
    assert_eq!((record["status"].as_str(), record["converged"].as_bool()), (Some("not-identifiable"), Some(false)));
    assert!((record["params"]["alpha"]["estimate"].as_f64().unwrap() - 1.0).abs() < 1e-4, "{record}");
}

/// Item 6: the scenes a command writes are read by the next as they are: fitted.toml of a
/// fit on a [grains] scene runs (it carried the default ratios beside [grains]), and the scene
/// of its summary.json and fit.json, as TOML, too; summary.json gives the ratios beside it.
#[test]
fn every_scene_written_reads_back_as_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let scene = d("grains.toml");
    std::fs::write(&scene, GRAINS).unwrap();
    let truth = d("truth");
    ok(&grainsort(&["run", "-q", &scene, "--out", &truth]));
    let summary = json(&dir.path().join("truth/summary.json"));
    let ratios = &summary["ratios"];
    assert_eq!(ratios["size_ratio"].as_f64(), Some(1.2), "{summary}");
    assert!(
        (ratios["mass_ratio"].as_f64().unwrap() - 1.83168).abs() < 1e-5 && ratios["depth_ratio"].as_f64() == Some(10.0)
    );
    let text = std::fs::read_to_string(dir.path().join("truth/centroids.csv")).unwrap();
    let history: Vec<String> = text.lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect();
    let data = d("centroids.csv");
    let history: Vec<String> = history.iter().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect();
    std::fs::write(&data, history.join("\n") + "\n").unwrap();
    let fitted = d("fit");
    ok(&grainsort(&["fit", "-q", &scene, "--data", &data, "--free", "alpha", "--set", "alpha=1.2", "--out", &fitted]));
    ok(&grainsort(&["run", "-q", &d("fit/fitted.toml"), "--out", &d("again")]));
    // The JSON scenes, as TOML files.
    let record = json(&dir.path().join("fit/fit.json"));
    for (name, scene) in [("summary", &summary["scene"]), ("fit", &record["scene"])] {
        let path = d(&format!("{name}.toml"));
        std::fs::write(&path, toml::to_string(scene).unwrap()).unwrap();
        ok(&grainsort(&["run", "-q", &path, "--out", &d(&format!("from-{name}"))]));
    }
    // The summary's own scene runs to the same results.
    let again = json(&dir.path().join("from-summary/summary.json"));
    assert_eq!(again["t_progress"], summary["t_progress"]);
    assert_eq!(again["scene"], summary["scene"]);
}
