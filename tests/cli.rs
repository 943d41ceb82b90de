//! The `grainsort` command end to end.

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_grainsort");

fn grainsort(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("grainsort runs")
}

/// grainsort with a stdout whose reader is gone before it starts, as in `grainsort run | true`.
fn with_closed_stdout(args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    Command::new(BIN).args(args).stdout(writer).output().expect("grainsort runs")
}

/// grainsort unable to write files larger than `kib` KiB, as on a disk that fills up: writes
/// past the limit fail with EFBIG (the signal that would otherwise end the process is ignored).
fn with_file_limit(kib: u32, args: &[&str]) -> Output {
    Command::new("bash")
        .arg("-c")
        .arg(format!("ulimit -f {kib} && trap '' XFSZ && exec \"$0\" \"$@\""))
        .arg(BIN)
        .args(args)
        .output()
        .expect("bash runs")
}

/// The one line a failure prints on stderr, checked for its exit code.
fn error_line(out: &Output, code: i32) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{err}");
    assert!(err.starts_with("error: ") && err.lines().count() == 1, "not one error line: {err:?}");
    err
}

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    n.sort();
    n
}

const SMALL_SWEEP: &str = "[base]\nsize_ratio = 1.1\n[base.grid]\ncells = 20\n[base.time]\nend = 400.0\n\
                           output_count = 4\n[axes]\nslope_deg = [24.0, 26.0]\n";

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn run_writes_profiles_centroids_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = grainsort(&["run", "--quiet", "--out", dir.path().to_str().unwrap(), "--set", "time.output_count=10"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("reached the steady state") && stdout.contains("t_0.99"), "{stdout}");
    // Without time.end: 10 times from 10⁻³ T to T = 1/(P|K|) = 7178 (docs/model.md §8), of
    // which 8 come before the steady stop at τ ≈ 2700, and the stop itself.

    let profiles = std::fs::read_to_string(dir.path().join("profiles.csv")).unwrap();
    let mut lines = profiles.lines();
    assert_eq!(lines.next(), Some("tau,z,x,c_a,c_b,u"));
    assert_eq!(lines.count(), 10 * 200, "200 cells at τ = 0, 8 output times and the stop");
    let centroids = std::fs::read_to_string(dir.path().join("centroids.csv")).unwrap();
    assert!(centroids.starts_with("tau,z_a,z_b,progress\n"));
    assert_eq!(centroids.lines().count(), 11);
    let transport = std::fs::read_to_string(dir.path().join("transport.csv")).unwrap();
    assert!(transport.starts_with("tau,q_a,q_b,mean_velocity,distance\n"));
    assert_eq!(transport.lines().count(), 11);

    let s = summary(dir.path());
    assert_eq!(s["stop_reason"], "steady-state");
    let end = s["tau_end"].as_f64().unwrap();
    assert!((2000.0..3500.0).contains(&end), "τ_end = {end}: the steady stop, between T/4 and T/2");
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
    let tolerance = s["scene"]["time"]["stop_at_steady"].as_f64().unwrap();
    assert!((tolerance - 7.085e-5).abs() < 1e-8, "the default tied to the tolerances: {tolerance}");
    assert!(s["steady_state_error"].as_f64().unwrap() <= tolerance);
    assert!(s["warnings"].as_array().unwrap().is_empty());
    // Sorted at the stop (docs/model.md §9: ū = 6.59978 in the continuous steady state), and
    // ū changes little while it sorts.
    let u = s["transport"]["mean_velocity"].as_f64().unwrap();
    assert!((u / 6.59978 - 1.0).abs() < 1e-3, "ū = {u}");
    let distance = s["transport"]["distance"].as_f64().unwrap();
    assert!((distance / (end * u) - 1.0).abs() < 0.02, "x' = {distance} after τ = {end}");
    assert!(s["time_scale_seconds"].is_null() && s["t_progress_seconds"].is_null());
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
/// Regenerate with `UPDATE_SNAPSHOTS=1 cargo test --test cli` after an intended change; the
/// assertions before the snapshot do not come from it and hold whatever it says.
#[test]
fn default_scene_counters_match_the_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let out = grainsort(&["run", "-q", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success());
    let s = summary(dir.path());
    // The same scene on an independent BDF with a banded Jacobian (docs/model.md §8): 260
    // steps to 99 % progress at τ = 1477. This run goes on to the steady state (τ ≈ 2700),
    // where BDF's steps grow geometrically: a few dozen more.
    let t99 = s["t_progress"]["0.99"].as_f64().unwrap();
    assert!((t99 / 1477.0 - 1.0).abs() < 0.01, "t_0.99 = {t99} (docs/model.md §8: 1477)");
    let steps = s["stats"]["steps"].as_u64().unwrap();
    assert!((130..=520).contains(&steps), "{steps} steps: not within a factor 2 of the independent 260");
    // A modified Newton method reuses its iteration matrix over several steps; by default
    // (solver.jacobian_steps) each new matrix starts from a fresh Jacobian.
    let jacobians = s["stats"]["jacobian_evals"].as_u64().unwrap();
    let setups = s["stats"]["linear_setups"].as_u64().unwrap();
    assert!(jacobians >= 1 && 3 * setups <= steps, "{setups} setups for {steps} steps");
    assert!(jacobians <= setups && 10 * jacobians >= 9 * setups, "{jacobians} Jacobians for {setups} setups");
    let mut stats = s["stats"].clone();
    stats.as_object_mut().unwrap().remove("last_step"); // a float; the counters say enough
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/default_scene_stats.json");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&stats).unwrap() + "\n").unwrap();
    }
    let expected: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(stats, expected, "solver counters changed; see {}", path.display());
}

#[test]
fn a_closed_stdout_ends_quietly_and_loses_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let quiet = |out: &Output, code: i32| {
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{err}");
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{err}");
    };
    let run = with_closed_stdout(&["run", "-q", "--out", &dir("run"), "--set", "output.plots=true"]);
    quiet(&run, 0);
    assert!(run.stderr.is_empty());
    let files = ["centroids.csv", "centroids.svg", "profiles.csv", "profiles.svg", "summary.json", "transport.csv"];
    assert_eq!(names(&tmp.path().join("run")), files);
    assert_eq!(summary(&tmp.path().join("run"))["stop_reason"], "steady-state");

    quiet(&with_closed_stdout(&["steady", "--out", &dir("steady")]), 0);
    assert_eq!(names(&tmp.path().join("steady")), ["steady.csv", "summary.json"]);

    let compare = ["compare", "-q", "--out", &dir("compare"), "--methods", "bdf-band,adams"];
    quiet(&with_closed_stdout(&[&compare[..], &["--set", "grid.cells=40", "--set", "time.end=500"]].concat()), 0);
    assert_eq!(names(&tmp.path().join("compare")), ["compare.csv", "compare.json"]);

    // Four cells are too few for some scenes of the grid: exit 1 then, as the table says.
    let stress = with_closed_stdout(&["stress", "-q", "--cells", "4", "--jobs", "2", "--out", &dir("stress")]);
    let table = std::fs::read_to_string(tmp.path().join("stress/stress.csv")).unwrap();
    let failed = table.lines().skip(1).filter(|l| !l.contains(",ok,")).count();
    quiet(&stress, if failed > 0 { 1 } else { 0 });
    assert_eq!(table.lines().count(), 1 + 864);
    assert!(tmp.path().join("stress/stress.svg").is_file());

    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SMALL_SWEEP).unwrap();
    quiet(&with_closed_stdout(&["sweep", file.to_str().unwrap(), "-q", "--out", &dir("sweep")]), 0);
    assert_eq!(std::fs::read_to_string(tmp.path().join("sweep/results.jsonl")).unwrap().lines().count(), 2);
    quiet(&with_closed_stdout(&["merge", &dir("sweep"), "--out", &dir("merged")]), 0);
    assert_eq!(std::fs::read_to_string(tmp.path().join("merged/results.jsonl")).unwrap().lines().count(), 2);
    quiet(&with_closed_stdout(&["plot", &dir("merged")]), 0);
    assert!(tmp.path().join("merged/sweep.svg").is_file());
    quiet(&with_closed_stdout(&["--help"]), 0);
}

#[test]
fn a_truncated_csv_is_one_error_line_naming_the_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().to_str().unwrap();
    assert!(grainsort(&["run", "-q", "--out", d, "--set", "time.output_count=10"]).status.success());
    for name in ["profiles.csv", "centroids.csv"] {
        let path = tmp.path().join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        // Cut as a full disk cuts: in the middle of the last line, here before its last field.
        std::fs::write(&path, &text[..text.rfind(',').unwrap()]).unwrap();
        let lines = text.lines().count();
        let err = error_line(&grainsort(&["plot", d]), 1);
        assert!(err.contains(&format!("{name}, line {lines}: ")), "{err}");
        std::fs::write(&path, text).unwrap();
    }
    assert!(grainsort(&["plot", d]).status.success(), "whole files plot again");
}

#[test]
fn a_run_leaves_no_files_of_the_run_before() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, d) = (tmp.path(), tmp.path().to_str().unwrap());
    assert!(grainsort(&["run", "-q", "--out", d, "--set", "output.plots=true"]).status.success());
    std::fs::write(path.join("notes.txt"), "mine").unwrap();
    let out = grainsort(&["run", "-q", "--out", d, "--set", "output.profiles=\"none\"", "--set", "slope_deg=24"]);
    assert!(out.status.success());
    assert_eq!(names(path), ["centroids.csv", "notes.txt", "summary.json", "transport.csv"]);
    assert_eq!(summary(path)["scene"]["slope_deg"], 24.0);
    // `plot` draws what is there and nothing from before.
    assert!(grainsort(&["plot", d]).status.success());
    assert_eq!(names(path), ["centroids.csv", "centroids.svg", "notes.txt", "summary.json", "transport.csv"]);
    assert!(
        std::fs::read_to_string(path.join("centroids.svg")).unwrap().contains("φ = 24°"),
        "the scene is in the title"
    );

    assert!(grainsort(&["steady", "--out", d]).status.success());
    assert_eq!(names(path), ["notes.txt", "steady.csv", "summary.json"]);

    // A sweep's directory is not mixed with a single run, nor a run's with a sweep.
    let file = path.join("s.toml");
    std::fs::write(&file, SMALL_SWEEP).unwrap();
    let sweep = path.join("sweep");
    assert!(grainsort(&["run", "-q", "--out", sweep.to_str().unwrap()]).status.success());
    assert!(grainsort(&["sweep", file.to_str().unwrap(), "-q", "--out", sweep.to_str().unwrap()]).status.success());
    assert_eq!(names(&sweep), ["grainsort.lock", "results.jsonl", "runs"]);
    // Plots of a sweep stay while they show all its records, and go when new ones come.
    assert!(grainsort(&["plot", sweep.to_str().unwrap()]).status.success());
    let plotted = ["centroids.svg", "grainsort.lock", "profiles.svg", "results.jsonl", "runs", "sweep.svg"];
    assert!(grainsort(&["sweep", file.to_str().unwrap(), "-q", "--out", sweep.to_str().unwrap()]).status.success());
    assert_eq!(names(&sweep), plotted);
    std::fs::write(&file, SMALL_SWEEP.replace("[24.0, 26.0]", "[24.0, 25.0, 26.0]")).unwrap();
    assert!(grainsort(&["sweep", file.to_str().unwrap(), "-q", "--out", sweep.to_str().unwrap()]).status.success());
    assert_eq!(names(&sweep), ["grainsort.lock", "results.jsonl", "runs"]);
    let err = error_line(&grainsort(&["run", "-q", "--out", sweep.to_str().unwrap()]), 2);
    assert!(err.contains("results.jsonl"), "{err}");
}

#[test]
fn an_unusable_out_is_found_before_anything_is_computed() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("file");
    std::fs::write(&file, "").unwrap();
    let sweep = tmp.path().join("s.toml");
    std::fs::write(&sweep, SMALL_SWEEP).unwrap();
    let bad = file.join("x");
    let bad = bad.to_str().unwrap();
    for args in [
        vec!["run", "-q", "--set", "grid.cells=100000", "--set", "time.end=1e7"],
        vec!["steady"],
        vec!["compare", "-q"],
        vec!["stress", "-q"],
        vec!["sweep", sweep.to_str().unwrap(), "-q"],
    ] {
        let out = grainsort(&[&args[..], &["--out", bad]].concat());
        let err = error_line(&out, 2);
        assert!(err.contains("--out") && err.contains(bad), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} computed before finding --out unusable");
    }
}

#[test]
fn a_full_disk_keeps_every_file_whole_or_absent() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, d) = (tmp.path(), tmp.path().to_str().unwrap());
    assert!(grainsort(&["run", "-q", "--out", d]).status.success());
    assert!(std::fs::metadata(path.join("profiles.csv")).unwrap().len() > 512 * 1024);

    // Room for the centroids and the summary, not for the profiles: those of the run before
    // are removed (they would not belong to the new summary), and the error names them.
    let out = with_file_limit(64, &["run", "-q", "--out", d, "--set", "slope_deg=24"]);
    let err = error_line(&out, 1);
    assert!(err.contains("profiles.csv") && err.contains("File too large"), "{err}");
    assert_eq!(names(path), ["centroids.csv", "summary.json", "transport.csv"], "no partial file, no temporary file");
    assert_eq!(summary(path)["scene"]["slope_deg"], 24.0);
    let centroids = std::fs::read_to_string(path.join("centroids.csv")).unwrap();
    let whole = tmp.path().join("whole");
    assert!(grainsort(&["run", "-q", "--out", whole.to_str().unwrap(), "--set", "slope_deg=24"]).status.success());
    assert_eq!(centroids, std::fs::read_to_string(whole.join("centroids.csv")).unwrap(), "whole");
    std::fs::remove_dir_all(whole).unwrap();

    // Room for nothing: the run before is left whole.
    let before = std::fs::read(path.join("summary.json")).unwrap();
    let err = error_line(&with_file_limit(1, &["run", "-q", "--out", d, "--set", "slope_deg=23"]), 1);
    assert!(err.contains("File too large"), "{err}");
    assert_eq!(names(path), ["centroids.csv", "summary.json", "transport.csv"]);
    assert_eq!(std::fs::read(path.join("summary.json")).unwrap(), before);
    assert_eq!(std::fs::read_to_string(path.join("centroids.csv")).unwrap(), centroids);
}

#[test]
fn exit_codes_mean_the_same_in_every_subcommand() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let sweep = tmp.path().join("s.toml");
    std::fs::write(&sweep, SMALL_SWEEP).unwrap();
    let sweep = sweep.to_str().unwrap();
    std::fs::create_dir(tmp.path().join("empty")).unwrap();

    // Bad input or usage: 2, one line, and clap's usage errors point to the help.
    for (args, says) in [
        (vec!["run", "--foo"], "unexpected argument '--foo' found (see `grainsort run --help`)"),
        (vec!["steady", "--set", "slope_deg=95"], "slope_deg"),
        (vec!["compare", "--max-seconds=0"], "--max-seconds"),
        (vec!["compare", "--methods", "nope"], "unknown method `nope`"),
        (vec!["stress", "--cells", "1"], "--cells"),
        (vec!["stress", "--jobs", "many"], "(see `grainsort stress --help`)"),
        (vec!["sweep", "/no/such/sweep.toml"], "/no/such/sweep.toml"),
        (vec!["sweep"], "<SWEEP> (see `grainsort sweep --help`)"),
        (vec!["merge", &dir("empty"), "--out", &dir("m")], "not a sweep output directory"),
        (vec!["plot", &dir("empty")], "to plot"),
        (vec!["plot", "/no/such/dir"], "not a directory"),
        (vec![], "a subcommand is required (see `grainsort --help`)"),
    ] {
        let err = error_line(&grainsort(&args), 2);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    for args in [vec!["--help"], vec!["run", "--help"], vec!["--version"], vec!["help", "sweep"]] {
        let out = grainsort(&args);
        assert_eq!(out.status.code(), Some(0), "{args:?}");
        assert!(!out.stdout.is_empty() && out.stderr.is_empty(), "{args:?}");
    }

    // A computation or a file failed: 1, one line, the results kept.
    let steps = ["--set", "solver.max_steps=5", "--set", "grid.cells=20", "--set", "time.end=100"];
    let run = grainsort(&[&["run", "-q", "--out", &dir("run")][..], &steps].concat());
    assert!(error_line(&run, 1).contains("CV_TOO_MUCH_WORK"));
    let compare = grainsort(&[&["compare", "-q", "--out", &dir("compare"), "--methods", "erk"][..], &steps].concat());
    assert!(error_line(&compare, 1).contains("1 of 1 methods failed: erk"));
    assert!(tmp.path().join("compare/compare.csv").is_file());
    let failing = tmp.path().join("failing.toml");
    std::fs::write(&failing, format!("{SMALL_SWEEP}[base.solver]\nmax_steps = 5\n")).unwrap();
    let out = grainsort(&["sweep", failing.to_str().unwrap(), "-q", "--out", &dir("failing")]);
    assert!(error_line(&out, 1).contains("2 of 2 scenes failed (status and failure in"));
    assert_eq!(std::fs::read_to_string(tmp.path().join("failing/results.jsonl")).unwrap().lines().count(), 2);
    for args in [vec!["steady", "--out", &dir("steady")], vec!["sweep", sweep, "-q", "--out", &dir("sweep")]] {
        let err = error_line(&with_file_limit(0, &args), 1);
        assert!(err.contains("File too large"), "{args:?}: {err}");
    }
    assert!(grainsort(&["sweep", sweep, "-q", "--out", &dir("shard")]).status.success());
    let err = error_line(&with_file_limit(0, &["merge", &dir("shard"), "--out", &dir("merged")]), 1);
    assert!(err.contains("File too large"), "{err}");
    let err = error_line(&with_file_limit(0, &["stress", "-q", "--cells", "4", "--out", &dir("stress")]), 1);
    assert!(err.contains("stress.csv") && err.contains("File too large"), "{err}");
}

#[test]
fn sensitivity_writes_its_files_and_refuses_unknown_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let set = ["--set", "grid.cells=50", "--set", "time.end=6000"];
    let ran = grainsort(&[&["sensitivity", "-q", "--params", "slope_deg,mean_x", "--out", out][..], &set].concat());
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

#[test]
fn fit_recovers_a_run_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let small = ["--set", "grid.cells=30", "--set", "time.end=2000", "--set", "time.output_count=8"];
    let (truth, data) = (d("truth"), d("centroids.csv"));
    let mut args = vec!["run", "-q", "--out", &truth];
    args.extend(small);
    assert!(grainsort(&args).status.success());
    // The run's centroids without their progress column are a centroid history.
    let run = std::fs::read_to_string(dir.path().join("truth/centroids.csv")).unwrap();
    let history: Vec<String> = run.lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect();
    std::fs::write(&data, history.join("\n") + "\n").unwrap();
    let fitted = d("fit");
    let mut args = vec!["fit", "--data", &data, "--free", "alpha", "--set", "alpha=1.3", "--out", &fitted];
    args.extend(small);
    let out = grainsort(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(names(dir.path().join("fit").as_path()), ["fit.json", "fit.svg", "fitted.toml"]);
    let json: Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("fit/fit.json")).unwrap()).unwrap();
    let alpha = &json["params"]["alpha"];
    assert!((alpha["estimate"].as_f64().unwrap() - 1.0).abs() < 1e-4, "{json}");
    assert_eq!(alpha["start"].as_f64(), Some(1.3));
    assert!(alpha["ci95"].as_array().unwrap().len() == 2 && alpha["std_error"].is_f64());
    assert_eq!(json["data_points"].as_u64(), Some(2 * 9));
    assert_eq!(json["converged"], Value::Bool(true));
    assert!(json["warnings"][0].as_str().unwrap().contains("no sigma"), "{json}");
    assert_eq!(json["correlation"], serde_json::json!([[1.0]]));
    // fitted.toml is a scene: the run's, with the estimate.
    let scene = grainsort::Scene::from_toml(&std::fs::read_to_string(dir.path().join("fit/fitted.toml")).unwrap(), &[])
        .unwrap();
    assert_eq!(scene.physics.alpha, alpha["estimate"].as_f64().unwrap());
    assert_eq!(scene.grid.cells, 30);
    // A run in the same directory removes the fit's files.
    let mut args = vec!["run", "-q", "--out", &fitted];
    args.extend(small);
    assert!(grainsort(&args).status.success());
    assert!(!dir.path().join("fit/fit.json").exists() && !dir.path().join("fit/fitted.toml").exists());
}

/// With [grains] a data file may give times in seconds: the run's own `t` column, fitted, gives
/// back the run's α, as its `tau` column does.
#[test]
fn fit_reads_times_in_seconds_with_grains() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let file = d("grains.toml");
    let grains =
        "[grains]\ndiameter_a = 0.004\ndiameter_b = 0.0036\ndensity_a = 2650\ndensity_b = 2650\ndepth = 0.04\n";
    std::fs::write(&file, grains).unwrap();
    let scene = [&file, "--set", "grid.cells=30", "--set", "time.end=2000", "--set", "time.output_count=8"];
    let truth = d("truth");
    let mut args = vec!["run", "-q", "--out", &truth];
    args.extend(&scene);
    assert!(grainsort(&args).status.success());
    let text = std::fs::read_to_string(dir.path().join("truth/centroids.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap();
    let (t, z_a, z_b) = (col("t"), col("z_a"), col("z_b"));
    let rows: Vec<String> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{},{}", f[t], f[z_a], f[z_b])
        })
        .collect();
    let data = d("seconds.csv");
    std::fs::write(&data, format!("t,z_a,z_b\n{}\n", rows.join("\n"))).unwrap();
    let fitted = d("fit");
    let mut args = vec!["fit", "--data", &data, "--free", "alpha", "--set", "alpha=1.3", "--out", &fitted];
    args.extend(&scene);
    let out = grainsort(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("fit/fit.json")).unwrap()).unwrap();
    assert!((json["params"]["alpha"]["estimate"].as_f64().unwrap() - 1.0).abs() < 1e-4, "{json}");
    // A ratio that [grains] fixes cannot be fitted: refused, naming it.
    let mut args = vec!["fit", "--data", &data, "--free", "size_ratio", "--out", &fitted];
    args.extend(&scene);
    assert!(error_line(&grainsort(&args), 2).contains("size_ratio follows from the scene's [grains]"));
    // Both time columns at once is refused, naming `t`.
    std::fs::write(&data, "tau,t,z_a,z_b\n100,2,0.6,0.4\n").unwrap();
    let mut args = vec!["fit", "--data", &data, "--free", "alpha", "--out", &fitted];
    args.extend(&scene);
    assert!(error_line(&grainsort(&args), 2).contains("line 1, column `t`"));
}

#[test]
fn bad_data_files_are_one_line_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("missing.csv", "tau,z\n100,0.5\n", "line 1, column `c_a`"),
        ("nan.csv", "tau,z,c_a\n100,0.5,0.2\n200,0.5,NaN\n", "line 3, column `c_a`"),
        ("outside.csv", "tau,z,c_a,c_b\n100,0.5,0.2,0.3\n100,1.5,0.2,0.3\n", "line 3, column `z`"),
        ("late.csv", "tau,z_a,z_b\n100,0.6,0.4\n1e15,0.6,0.4\n", "line 3, column `tau`"),
        ("text.csv", "tau,z_a,z_b,sigma\n100,0.6,high,0.01\n", "line 2, column `z_b`"),
        ("seconds.csv", "t,z_a,z_b\n100,0.6,0.4\n", "line 1, column `t`"),
        ("ragged.csv", "tau,z_a,z_b\n100,0.6\n", "line 2"),
    ];
    for (name, text, place) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let out = grainsort(&[
            "fit",
            "--data",
            path.to_str().unwrap(),
            "--free",
            "alpha",
            "--out",
            dir.path().to_str().unwrap(),
        ]);
        let err = error_line(&out, 2);
        assert!(err.contains(&format!("{}, {place}", path.display())), "{name}: {err}");
    }
    let out = grainsort(&["fit", "--data", "nowhere.csv", "--free", "alpha"]);
    assert!(error_line(&out, 2).contains("nowhere.csv"));
    let path = dir.path().join("late.csv");
    let out = grainsort(&["fit", "--data", path.to_str().unwrap(), "--free", "alpha,slope"]);
    assert!(error_line(&out, 2).contains("--free: unknown parameter `slope`"));
    // Nothing was computed, nothing written.
    assert!(!dir.path().join("fit.json").exists());
}

/// With [grains], data in seconds, fitted, and fit.svg in seconds and metres.
#[test]
fn a_fit_with_grains_reads_seconds_and_plots_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let grains = [
        ("diameter_a", "0.006"),
        ("diameter_b", "0.005"),
        ("density_a", "2650"),
        ("density_b", "2500"),
        ("depth", "0.055"),
    ]
    .map(|(k, v)| format!("grains.{k}={v}"));
    let mut set: Vec<&str> = vec!["--set", "grid.cells=30", "--set", "time.end=2000"];
    grains.iter().for_each(|g| set.extend(["--set", g]));
    let truth = d("truth");
    assert!(grainsort(&[&["run", "-q", "--out", &truth][..], &set].concat()).status.success());
    // tau,z_a,z_b,progress,t → t,z_a,z_b
    let run = std::fs::read_to_string(dir.path().join("truth/centroids.csv")).unwrap();
    let history: Vec<String> = run
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{},{}", f[4], f[1], f[2])
        })
        .collect();
    assert_eq!(history[0], "t,z_a,z_b");
    let data = d("centroids.csv");
    std::fs::write(&data, history.join("\n") + "\n").unwrap();
    let fitted = d("fit");
    let args =
        [&["fit", "--data", &data, "--free", "grains.depth", "--set", "grains.depth=0.05", "--out", &fitted][..], &set];
    let out = grainsort(&args.concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("fit/fit.json")).unwrap()).unwrap();
    let depth = json["params"]["grains.depth"]["estimate"].as_f64().unwrap();
    assert!((depth / 0.055 - 1.0).abs() < 1e-4, "{json}");
    let svg = std::fs::read_to_string(dir.path().join("fit/fit.svg")).unwrap();
    assert!(svg.contains("time t, s") && !svg.contains("dimensionless time"), "the centroid panel in seconds");
}

/// The entries of `dir` whose names are grainsort's temporary ones.
fn temporaries(dir: &Path) -> Vec<String> {
    names(dir).into_iter().filter(|n| n.starts_with(".grainsort-")).collect()
}

/// A pid that no process has: that of a child that has been reaped.
fn ended_pid() -> u32 {
    let mut child = Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

/// This host's name as temporary names carry it.
fn host() -> String {
    let out = Command::new("hostname").output().unwrap();
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

/// Issue 22, item 9: SIGINT or SIGTERM while a 125 MB profiles.csv is being written leaves no
/// temporary file (the process dies of the signal); after SIGKILL the temporary, named after
/// its writer, is removed by the next command in that directory, which leaves those of live
/// writers and of other hosts alone.
#[test]
fn a_signal_while_writing_leaves_no_temporary_file() {
    use std::os::unix::process::ExitStatusExt;
    let tmp = tempfile::tempdir().unwrap();
    for (signal, number) in [("INT", 2), ("TERM", 15), ("KILL", 9)] {
        let out = tmp.path().join(signal);
        let mut child = Command::new(BIN)
            .args(["run", "-q", "--out", out.to_str().unwrap(), "--set", "grid.cells=4000"])
            .args(["--set", "time.output_count=300", "--set", "time.end=1000", "--set", "time.spacing=\"linear\""])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Until the profiles are half-way into their temporary file.
        let temp = loop {
            let present = if out.is_dir() { temporaries(&out) } else { Vec::new() };
            let filling = present.into_iter().find(|t| std::fs::metadata(out.join(t)).is_ok_and(|m| m.len() > 1 << 20));
            if let Some(t) = filling {
                break t;
            }
            assert!(child.try_wait().unwrap().is_none(), "{signal}: the run ended before its write was caught");
        };
        assert!(temp.starts_with(&format!(".grainsort-{}-{}-", child.id(), host())), "{temp}");
        assert!(Command::new("kill").args(["-s", signal, &child.id().to_string()]).status().unwrap().success());
        let done = child.wait_with_output().unwrap();
        assert_eq!(done.status.signal(), Some(number), "{signal}: dies of it");
        if signal == "KILL" {
            assert_eq!(temporaries(&out), std::slice::from_ref(&temp), "nothing could remove it");
        } else {
            let err = String::from_utf8_lossy(&done.stderr);
            assert_eq!(err, format!("error: interrupted by SIG{signal}; no partial file is left\n"));
            assert!(temporaries(&out).is_empty(), "{signal}: {:?}", names(&out));
            assert!(!out.join("profiles.csv").exists(), "{signal}: nothing half-written took its name");
        }
    }
    // The next command in the directory removes the killed writer's, and no other.
    let out = tmp.path().join("KILL");
    let keep = [
        format!(".grainsort-{}-{}-abc123", std::process::id(), host()),
        format!(".grainsort-{}-elsewhere-abc123", ended_pid()),
    ];
    for k in &keep {
        std::fs::write(out.join(k), "").unwrap();
    }
    assert!(grainsort(&["steady", "--out", out.to_str().unwrap()]).status.success());
    let mut keep = keep.to_vec();
    keep.sort();
    assert_eq!(temporaries(&out), keep);
}

/// Issue 22, item 9: the temporaries a killed sweep or merge leaves (a rewrite of
/// `results.jsonl`, the files of a scene not done in `runs/NAME/`, a merge's folder in `runs/`)
/// are removed by the next sweep or merge there.
#[test]
fn a_sweep_or_merge_removes_what_killed_writers_left() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SMALL_SWEEP).unwrap();
    let (file, host, ended) = (file.to_str().unwrap(), host(), ended_pid());
    for command in ["sweep", "merge"] {
        let out = tmp.path().join(command);
        let o = out.to_str().unwrap();
        assert!(grainsort(&["sweep", file, "-q", "--out", o]).status.success());
        // The folder of a scene killed while its files were written, which has no record.
        let run = out.join("runs").join("0002-slope_deg=25.0");
        std::fs::create_dir(&run).unwrap();
        let stale = format!(".grainsort-{ended}-{host}-Xy12Z9");
        let live = format!(".grainsort-{}-{host}-Xy12Z9", std::process::id());
        for dir in [&out, &out.join("runs"), &run] {
            std::fs::write(dir.join(&stale), "part of a file").unwrap();
            std::fs::write(dir.join(&live), "").unwrap();
        }
        std::fs::create_dir(out.join("runs").join(format!(".grainsort-{ended}-{host}-folder"))).unwrap();
        let args = match command {
            "sweep" => vec!["sweep", file, "-q", "--out", o],
            _ => vec!["merge", o, "--out", o],
        };
        let done = grainsort(&args);
        assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
        for dir in [&out, &out.join("runs"), &run] {
            assert_eq!(temporaries(dir), std::slice::from_ref(&live), "{command}: {}", dir.display());
        }
    }
}

/// Issue 22, item 11: `steady` checks what a steady state computes, not what a run would.
#[test]
fn steady_is_not_refused_for_what_only_a_run_holds() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().to_str().unwrap();
    let out = grainsort(&["steady", "--set", "grid.cells=200000", "--set", "time.end=-1", "--out", d]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(tmp.path().join("steady.csv")).unwrap().lines().count(), 200_001);
    let err = error_line(&grainsort(&["run", "--set", "grid.cells=200000", "--out", d]), 2);
    assert!(err.contains("`grid.cells`") && err.contains("output times"), "{err}");
}

/// Issue 22, items 10 and 16: every number on the console has a bounded width, and tolerances
/// divided by 10 and 100 are shown as they read (atol 1e-11, not 1.0000000000000001e-11).
#[test]
fn numbers_on_the_console_have_bounded_width() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().to_str().unwrap();
    for args in [
        vec!["run", "--set", "depth_ratio=1e40", "--set", "time.end=1e3"],
        vec!["run", "--set", "slip_velocity=-1e6", "--set", "time.end=10", "--set", "mass_ratio=1e-30"],
        vec!["run", "--accuracy", "1e-3", "--set", "grid.cells=400", "--set", "solver.rtol=1e-2"],
        vec!["steady", "--set", "alpha=1e20"],
    ] {
        let out = grainsort(&[&args[..], &["--out", d]].concat());
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}: {stdout}{}", String::from_utf8_lossy(&out.stderr));
        for line in stdout.lines().filter(|l| !l.starts_with("wrote ") && !l.starts_with("warning: ")) {
            // No run of digits longer than a double's, in any notation.
            let longest = line.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0);
            assert!(longest <= 17 && !line.contains("00000000"), "{args:?}: {line}");
        }
    }
    let stdout = String::from_utf8_lossy(
        &grainsort(&["run", "--accuracy", "1e-3", "--set", "grid.cells=400", "--set", "solver.rtol=1e-2", "--out", d])
            .stdout,
    )
    .into_owned();
    assert!(stdout.contains("atol 1e-11;"), "{stdout}");
}

/// The number after `key` in `text`.
fn number_after(text: &str, key: &str) -> usize {
    let rest = text.split(key).nth(1).unwrap_or_else(|| panic!("no {key:?} in {text}"));
    rest.chars().take_while(char::is_ascii_digit).collect::<String>().parse().unwrap()
}

/// Issue 22, item 15: the warning for an unresolved interface advises, from its width, grids
/// that resolve it: a clustered one, and a uniform one unless that is beyond what the scene
/// allows, each checked here by the interface_cells of a run on it.
#[test]
fn the_unresolved_interface_warning_advises_grids_that_resolve_it() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().to_str().unwrap();
    let short = ["--set", "time.end=1e-3", "--set", "time.output_count=1", "--set", "output.profiles=\"final\""];
    let run = |slope: &str, more: &[&str]| {
        let out =
            grainsort(&[&["run", "-q", "--out", d, "--set", &format!("slope_deg={slope}")][..], &short, more].concat());
        assert!(out.status.success(), "{slope}° {more:?}: {}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        let warning = stdout.lines().find(|l| l.contains("the sorted interface spans")).map(str::to_string);
        (summary(tmp.path())["interface_cells"].as_u64().unwrap(), warning)
    };
    let mut advised = Vec::new();
    for slope in ["15", "10", "8", "5"] {
        let (cells, warning) = run(slope, &[]);
        let warning = warning.unwrap_or_else(|| panic!("{slope}°: {cells} cells and no warning"));
        let clustered = number_after(&warning, "\"clustered\" with grid.cells = ");
        let n = format!("grid.cells={clustered}");
        let (across, again) = run(slope, &["--set", "grid.spacing=\"clustered\"", "--set", &n]);
        assert!(across >= 8 && again.is_none(), "{slope}°: {clustered} clustered cells give {across}: {warning}");
        let uniform = if warning.contains("or uniform grid.cells = ") {
            number_after(&warning, "or uniform grid.cells = ")
        } else {
            let uniform = number_after(&warning, "would take grid.cells = ");
            assert!(
                uniform > 10_000_000 && warning.contains("more than the 10000000 a grid may have"),
                "{slope}°: {warning}"
            );
            continue;
        };
        advised.push(uniform);
        let (across, again) = run(slope, &["--set", &format!("grid.cells={uniform}")]);
        assert!(across >= 8 && again.is_none(), "{slope}°: {uniform} uniform cells give {across}: {warning}");
        // Not far more than needed: a tenth fewer cells leave fewer than 8 across it.
        let (across, _) = run(slope, &["--set", &format!("grid.cells={}", uniform * 8 / 10)]);
        assert!(across < 9, "{slope}°: {uniform} is more than it takes");
    }
    assert!(advised.len() == 3 && advised.windows(2).all(|w| w[1] > 5 * w[0]), "thinner interfaces: {advised:?}");
}

/// Issue 22, item 14: `plot` on a sweep whose results.jsonl was cut in the middle of a record
/// plots the whole records and names the cut line; with no whole record it refuses, naming it.
#[test]
fn plot_names_a_cut_record_and_plots_the_whole_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SMALL_SWEEP).unwrap();
    let out = tmp.path().join("sweep");
    let o = out.to_str().unwrap();
    assert!(grainsort(&["sweep", file.to_str().unwrap(), "-q", "--out", o]).status.success());
    let results = out.join("results.jsonl");
    let text = std::fs::read_to_string(&results).unwrap();
    let first = text.lines().next().unwrap();
    std::fs::write(&results, format!("{first}\n{}", &first[..first.len() / 2])).unwrap();
    let done = grainsort(&["plot", o]);
    let stdout = String::from_utf8_lossy(&done.stdout);
    assert!(done.status.success(), "{stdout}{}", String::from_utf8_lossy(&done.stderr));
    assert!(stdout.contains("results.jsonl line 2 is cut short") && stdout.contains("profiles.svg"), "{stdout}");
    std::fs::write(&results, &first[..first.len() / 2]).unwrap();
    let err = error_line(&grainsort(&["plot", o]), 1);
    assert!(err.contains("results.jsonl line 1: cut short"), "{err}");
    // A damaged line is named, and what it repeats of the line is short.
    let mut record: Value = serde_json::from_str(first).unwrap();
    record["run_dir"] = Value::String("x".repeat(100_000));
    std::fs::write(&results, format!("{record}\n")).unwrap();
    let err = error_line(&grainsort(&["plot", o]), 1);
    assert!(err.contains("line 1: not a record (run_dir \"xxx") && err.len() < 400, "{} characters", err.len());
}

/// The class of issue 22, item 1: a scene or sweep file is not read into memory whatever its
/// size (100 MB of one line is refused before it is read, naming the limit).
#[test]
fn an_oversized_scene_or_sweep_file_is_refused_before_it_is_read() {
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.toml");
    std::fs::File::create(&big).unwrap().set_len(300 << 20).unwrap();
    let (b, out) = (big.to_str().unwrap(), tmp.path().join("out"));
    for args in [vec!["run", b], vec!["steady", b], vec!["sweep", b], vec!["slurm", b, "--shards", "2"]] {
        let err = error_line(&grainsort(&[&args[..], &["--out", out.to_str().unwrap()]].concat()), 2);
        assert!(err.contains("314572800 bytes, more than the 268435456"), "{args:?}: {err}");
    }
}
