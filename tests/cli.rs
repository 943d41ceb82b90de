//! The `grainsort` command end to end.

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn grainsort(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grainsort")).args(args).output().expect("grainsort runs")
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn run_writes_profiles_centroids_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = grainsort(&["run", "--quiet", "--out", dir.path().to_str().unwrap(), "--set", "time.output_count=10"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("reached the end time") && stdout.contains("t_0.99"), "{stdout}");

    let profiles = std::fs::read_to_string(dir.path().join("profiles.csv")).unwrap();
    let mut lines = profiles.lines();
    assert_eq!(lines.next(), Some("tau,z,x,c_a,c_b"));
    assert_eq!(lines.count(), 11 * 200, "200 cells at τ = 0 and 10 output times");
    let centroids = std::fs::read_to_string(dir.path().join("centroids.csv")).unwrap();
    assert!(centroids.starts_with("tau,z_a,z_b,progress\n"));
    assert_eq!(centroids.lines().count(), 12);

    let s = summary(dir.path());
    assert_eq!(s["stop_reason"], "end-time");
    assert_eq!(s["tau_end"], 6000.0);
    assert_eq!(s["scene"]["grid"]["cells"], 200);
    assert_eq!(s["scene"]["domain"], serde_json::json!([0.0, 1.0]));
    let k = s["coefficients"]["K"].as_f64().unwrap();
    assert!((k - -1.85530).abs() < 1e-5, "K = {k}");
    let t99 = s["t_progress"]["0.99"].as_f64().unwrap();
    assert!((t99 / 1477.0 - 1.0).abs() < 0.01, "t_0.99 = {t99} (docs/model.md §8: 1477)");
    assert!(s["conservation_error"].as_f64().unwrap() <= 1e-12);
    // Raw output states, before the bound projection: within √N·(rtol·½ + atol) of ±½
    // (`Options::local_error_bound`).
    let tol = 200f64.sqrt() * (1e-6 * 0.5 + 1e-9);
    assert!(s["x_min"].as_f64().unwrap() >= -0.5 - tol && s["x_max"].as_f64().unwrap() <= 0.5 + tol);
    assert!(s["projection_correction"].as_f64().unwrap() <= tol);
    for key in [
        "steps",
        "rhs_evals",
        "rhs_evals_jacobian",
        "jacobian_evals",
        "linear_setups",
        "nonlinear_iters",
        "nonlinear_conv_fails",
        "error_test_fails",
        "last_step",
        "last_order",
    ] {
        assert!(s["stats"][key].is_number(), "stats.{key} missing");
    }
    assert!(s["wall_seconds"].as_f64().unwrap() > 0.0);
    assert!(s["steady_state_error"].as_f64().unwrap() < 1e-6);
    assert!(s["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn bad_input_is_one_line_naming_the_field() {
    for (set, field) in [("grid.cells=1", "grid.cells"), ("slope_deg=95", "slope_deg"), ("colour=red", "colour")] {
        let out = grainsort(&["run", "--quiet", "--out", "/nonexistent/never", "--set", set]);
        assert_eq!(out.status.code(), Some(2), "{set}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("error: ") && err.contains(field), "{err}");
    }
    let out = grainsort(&["run", "/no/such/scene.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such/scene.toml"));
}

#[test]
fn solver_failure_writes_partial_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = grainsort(&[
        "run",
        "-q",
        "--out",
        dir.path().to_str().unwrap(),
        "--set",
        "solver.max_steps=5",
        "--set",
        "time.outputs=[1e-5, 1e-4, 1.0]",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("CV_TOO_MUCH_WORK") && err.contains("step size"), "{err}");
    let s = summary(dir.path());
    assert_eq!(s["stop_reason"], "solver-failure");
    assert_eq!(s["failure"]["flag"], "CV_TOO_MUCH_WORK");
    assert_eq!((&s["failure"]["kind"], &s["failure"]["code"]), (&"step-budget".into(), &(-1).into()));
    assert_eq!(s["failure"]["tau"], s["tau_end"]);
    assert!(s["failure"]["step"].as_f64().unwrap() > 0.0);
    assert_eq!(s["stats"]["steps"], 5);
    assert!(dir.path().join("profiles.csv").exists() && dir.path().join("centroids.csv").exists());
}

#[test]
fn steady_needs_no_integration_and_matches_model_check_values() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, "size_ratio = 1.3\n[grid]\ncells = 100\n").unwrap();
    let out = grainsort(&["steady", scene.to_str().unwrap(), "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("steady.csv")).unwrap();
    assert!(csv.starts_with("z,x,c_a,c_b\n"));
    assert_eq!(csv.lines().count(), 101);
    let s = summary(dir.path());
    assert!(s.get("stats").is_none(), "no integration took place");
    let (k, c) = (s["coefficients"]["K"].as_f64().unwrap(), s["constant"].as_f64().unwrap());
    // The interface is where X∞ = 0: C + (K/2) ln(1 − z*) = 0.
    let z_star = s["interface"].as_f64().unwrap();
    assert!((c + 0.5 * k * (1.0 - z_star).ln()).abs() < 1e-12);
    // Conservation of the closed form, from the written profile (midpoint rule, X̄ = 0).
    let mean: f64 =
        csv.lines().skip(1).map(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap()).sum::<f64>() / 100.0;
    assert!(mean.abs() < 1e-3, "mean X∞ = {mean}");
}

#[test]
fn only_what_the_scene_asks_for_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = grainsort(&[
        "run",
        "-q",
        "--out",
        dir.path().to_str().unwrap(),
        "--set",
        "output.profiles=\"final\"",
        "--set",
        "output.centroids=false",
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("grainsort steady"), "points the user to `steady`");
    let names: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(names.contains(&"profiles.csv".to_string()) && !names.contains(&"centroids.csv".to_string()), "{names:?}");
    let profiles = std::fs::read_to_string(dir.path().join("profiles.csv")).unwrap();
    assert_eq!(profiles.lines().count(), 201, "only the final profile");
}

/// Solver counters of the default scene, snapshotted so that any change in behaviour shows.
/// Regenerate with `UPDATE_SNAPSHOTS=1 cargo test --test cli` after an intended change.
#[test]
fn default_scene_counters_match_the_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let out = grainsort(&["run", "-q", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success());
    let mut stats = summary(dir.path())["stats"].clone();
    stats.as_object_mut().unwrap().remove("last_step"); // a float; the counters say enough
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/default_scene_stats.json");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&stats).unwrap() + "\n").unwrap();
    }
    let expected: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(stats, expected, "solver counters changed; see {}", path.display());
}

#[test]
fn sensitivity_writes_its_files_and_refuses_unknown_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let ran = grainsort(&["sensitivity", "-q", "--params", "slope_deg,mean_x", "--out", out, "--set", "grid.cells=50"]);
    assert!(ran.status.success(), "{}", String::from_utf8_lossy(&ran.stderr));
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sensitivity.json")).unwrap()).unwrap();
    assert_eq!(json["params"], serde_json::json!(["slope_deg", "mean_x"]));
    let t95 = &json["t_progress"]["0.95"];
    assert!(t95["slope_deg"]["derivative"].as_f64().unwrap() < 0.0, "steeper sorts faster: {t95}");
    assert!(t95["mean_x"]["elasticity"].is_null(), "X̄ = 0 has no elasticity: {t95}");
    assert!(json["final_separation"]["slope_deg"]["elasticity"].is_f64());
    assert!(json["final_centroids"]["z_a"]["mean_x"]["derivative"].is_f64());
    let csv = std::fs::read_to_string(dir.path().join("sensitivity.csv")).unwrap();
    assert_eq!(csv.lines().next(), Some("tau,z,param,dx"));
    assert_eq!(csv.lines().count(), 1 + 2 * 61 * 50, "two parameters, 61 outputs, 50 cells");
    assert!(dir.path().join("tornado.svg").exists() && dir.path().join("summary.json").exists());

    let bad = grainsort(&["sensitivity", "--params", "slope_deg,slope", "--out", out]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("`slope`") && err.contains("restitution, alpha") && err.lines().count() == 1, "{err}");
}
