//! `grainsort::verify`: its error estimates bracket the true errors, measured against
//! converged runs (16N cells, rtol 1e-11) that share no code with it, and `run --verify` /
//! `--accuracy` end to end. The full table of docs/stability.md ("Error estimates") is
//! `cargo run --release --example verify_bracket`; this runs three of its scenes: one per model,
//! one clustered, one at a loose tolerance.

#[path = "common/bracket.rs"]
mod bracket;
use grainsort::scene::CellSpacing;
use grainsort::Model;
use serde_json::Value;
use std::process::{Command, Output};

/// The factor within which an estimate must bracket the true error.
const BRACKET: f64 = 3.0;

#[test]
fn estimates_bracket_the_true_error_within_a_factor_of_three() {
    let scenes = [
        bracket::scene(Model::Wet, 20.0, 100, CellSpacing::Uniform),
        bracket::scene(Model::Dry, 25.0, 150, CellSpacing::Clustered),
        // rtol 1e-3, where the temporal part is as large as the spatial one.
        bracket::loose(bracket::scene(Model::Dry, 25.0, 200, CellSpacing::Uniform)),
    ];
    for scene in &scenes {
        let rows = bracket::check(scene);
        // Every progress level, both centroids and the profile.
        assert_eq!(rows.len(), 4 + 3, "{}", bracket::name(scene));
        for r in rows {
            let ratio = r.ratio();
            assert!(
                (1.0 / BRACKET..=BRACKET).contains(&ratio),
                "{} {}: estimated {:e} ({:e} + {:e}), true {:e}",
                r.scene,
                r.quantity,
                r.estimated,
                r.spatial,
                r.temporal,
                r.true_error
            );
        }
    }
}

const BIN: &str = env!("CARGO_BIN_EXE_grainsort");

fn grainsort(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("grainsort runs")
}

fn summary(dir: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn run_verify_writes_the_estimate_of_every_result_by_part() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let args = ["-q", "run", "--verify", "--out", out, "--set", "slope_deg=30", "--set", "grid.cells=60"];
    let o = grainsort(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(dir.path());
    let e = &s["error_estimate"];
    let keys: Vec<&String> = s["t_progress"].as_object().unwrap().keys().collect();
    assert_eq!(e["t_progress"].as_object().unwrap().keys().collect::<Vec<_>>(), keys);
    let number = |part: &Value| ["spatial", "temporal", "total"].map(|k| part[k].as_f64().unwrap());
    for part in ["z_a", "z_b"].iter().map(|k| &e[k]).chain(e["t_progress"].as_object().unwrap().values()) {
        // Signed parts, summed.
        let [sp, t, total] = number(part);
        assert!(sp != 0.0 && t != 0.0 && (total - (sp + t)).abs() <= 1e-15 * total.abs(), "{part}");
    }
    // The profile's are max-norms, the total taken cell by cell.
    let [sp, t, total] = number(&e["profile"]);
    assert!(sp > 0.0 && t > 0.0 && total <= sp + t && total >= (sp - t).abs(), "{}", e["profile"]);
    // N at rtol × 10 beside N/2 and N/4 at rtol; at 30° these show an order near 1.2 (the top
    // wall's singularity), not the formal 2, so 2N is run and the order measured.
    let runs = e["runs"].as_array().unwrap();
    let cells: Vec<u64> = runs.iter().map(|r| r["cells"].as_u64().unwrap()).collect();
    let rtol: Vec<f64> = runs.iter().map(|r| r["rtol"].as_f64().unwrap() / 1e-6).collect();
    assert_eq!(cells, [60, 30, 15, 120]);
    assert!((rtol[0] - 10.0).abs() < 1e-12 && rtol[1..].iter().all(|&r| (r - 1.0).abs() < 1e-12), "{rtol:?}");
    assert_eq!(e["z_a"]["spatial_order_kind"], "measured");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("estimated error (spatial, temporal): t_0.5 ±"), "{stdout}");
}

#[test]
fn accuracy_refines_until_the_estimate_meets_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let eps = 1e-4;
    let o = grainsort(&[
        "-q",
        "run",
        "--accuracy",
        "1e-4",
        "--out",
        out,
        "--set",
        "slope_deg=30",
        "--set",
        "grid.cells=20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(dir.path());
    let a = &s["accuracy"];
    assert_eq!(a["target"].as_f64(), Some(eps));
    let cells = a["cells"].as_u64().unwrap();
    assert!(cells > 20, "20 cells do not give 1e-4 at 30°: {a}");
    assert_eq!(s["scene"]["grid"]["cells"].as_u64(), Some(cells));
    assert!(a["achieved"]["total"].as_f64().unwrap() <= eps);
    // Every t_p and both centroids meet the target by the estimate written.
    let e = &s["error_estimate"];
    for (k, t) in s["t_progress"].as_object().unwrap() {
        assert!(e["t_progress"][k]["total"].as_f64().unwrap().abs() <= eps * t.as_f64().unwrap(), "t_{k}");
    }
    for (k, z) in [("z_a", "z_a"), ("z_b", "z_b")] {
        assert!(e[k]["total"].as_f64().unwrap().abs() <= eps * s["final_centroids"][z].as_f64().unwrap(), "{k}");
    }
    // And the run used meets it against a converged run too (within the estimate's factor).
    let mut scene = bracket::scene(Model::Dry, 30.0, cells as usize, CellSpacing::Uniform);
    scene.solver.rtol = a["rtol"].as_f64().unwrap();
    scene.solver.atol = a["atol"].as_f64().unwrap();
    for r in bracket::check(&scene) {
        assert!(r.ratio() <= BRACKET && r.ratio() >= 1.0 / BRACKET, "{} {}", r.quantity, r.ratio());
    }
}

#[test]
fn accuracy_out_of_range_is_bad_input_naming_the_key() {
    for eps in ["0", "1", "-0.1", "nan"] {
        let o = grainsort(&["-q", "run", &format!("--accuracy={eps}"), "--out", "/nonexistent/never"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("`accuracy`") && err.contains("(0, 1)") && err.lines().count() == 1, "{err}");
    }
    let e = grainsort::Scene::from_toml("accuracy = 1.5", &[]).unwrap_err().to_string();
    assert!(e.contains("`accuracy` = 1.5") && e.contains("(0, 1)"), "{e}");
    let e = grainsort::Scene::from_toml("accuracy = \"tight\"", &[]).unwrap_err().to_string();
    assert!(e.contains("`accuracy`"), "{e}");
}

#[test]
fn an_accuracy_beyond_reach_is_a_one_line_failure_with_the_last_run_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    // Four cells refined at most MAX_REFINEMENTS times cannot give 1e-12.
    let o = grainsort(&[
        "-q",
        "run",
        "--accuracy",
        "1e-12",
        "--out",
        out,
        "--set",
        "slope_deg=30",
        "--set",
        "grid.cells=4",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: accuracy 1e-12 not reached") && err.lines().count() == 1, "{err}");
    let a = &summary(dir.path())["accuracy"];
    assert!(a["achieved"]["total"].as_f64().unwrap() > 1e-12, "{a}");
}

/// A run stopped at a progress level: the reruns end at the base's τ_end, before or after their
/// own t_p, which each extrapolates from its progress and rate there; the estimate of that t_p
/// still brackets the true error, against a converged run stopped at the same level.
#[test]
fn a_run_stopped_at_a_progress_level_is_estimated_too() {
    for spacing in [CellSpacing::Uniform, CellSpacing::Clustered] {
        let mut s = bracket::scene(Model::Dry, 25.0, 150, spacing);
        s.time.stop_at_progress = Some(0.95);
        let v = grainsort::Run::new(&s).verify().execute().unwrap();
        assert_eq!(v.solution.stop, grainsort::StopReason::Progress { level: 0.95 });
        let t = v.solution.time_to_progress(0.95).unwrap();
        let estimate = v.estimate.unwrap().unwrap();
        let e = estimate.time_to_progress(0.95).unwrap();
        let mut r = s.clone();
        r.grid.cells *= bracket::REFERENCE_REFINEMENT;
        r.solver.atol *= bracket::REFERENCE_RTOL / r.solver.rtol;
        r.solver.rtol = bracket::REFERENCE_RTOL;
        let t_ref = grainsort::simulate(&r).unwrap().time_to_progress(0.95).unwrap();
        let ratio = e.total.abs() / (t - t_ref).abs();
        println!("{spacing:?}: t_0.95 = {t}, estimated error {:e}, true {:e}, ratio {ratio:.3}", e.total, t - t_ref);
        assert!((1.0 / BRACKET..=BRACKET).contains(&ratio), "{spacing:?}: ratio {ratio}");
    }
}

/// A plain run does not refine itself to a scene's accuracy, and says so; refine does.
#[test]
fn a_plain_run_says_it_did_not_apply_the_accuracy() {
    let mut s = bracket::scene(Model::Dry, 25.0, 20, CellSpacing::Uniform);
    s.accuracy = Some(1e-2);
    let plain = grainsort::simulate(&s).unwrap();
    assert!(plain.warnings.contains(&grainsort::Warning::AccuracyNotApplied), "{:?}", plain.warnings);
    let refined = grainsort::Run::new(&s).execute().unwrap();
    assert!(refined.accuracy.is_some_and(|a| a.reached), "the scene's accuracy is the run's mode");
    assert!(!refined.solution.warnings.contains(&grainsort::Warning::AccuracyNotApplied));
}

/// The scene of the failed-comparison tests: dry 30°, N = 20 to τ = 200, whose estimates run
/// 2N (the orders at 30° are not the formal one), with a step budget of the most steps its own
/// run and (with `estimated`) each comparison run of its estimate and the run of the
/// refinement's next round take; and the cells of that round.
fn budgeted(estimated: bool) -> (grainsort::Scene, usize) {
    let mut s = bracket::scene(Model::Dry, 30.0, 20, CellSpacing::Uniform);
    s.time.end = Some(200.0);
    s.time.output_count = Some(10);
    let v = grainsort::Run::new(&s).verify().execute().unwrap();
    let estimate = v.estimate.unwrap().unwrap();
    let refined = grainsort::Run::new(&s).accuracy(1e-4).execute().unwrap();
    let next = refined.accuracy.unwrap().steps[1].cells;
    let mut r = s.clone();
    r.grid.cells = next;
    let next_run = grainsort::simulate(&r).unwrap().stats.steps;
    let runs = estimate.runs.iter().map(|r| r.steps).chain([next_run]).filter(|_| estimated);
    s.solver.max_steps = runs.chain([v.solution.stats.steps]).max().unwrap();
    (s, next)
}

/// A comparison run that fails keeps what was computed: `verify` the completed run, `refine`
/// its last verified run (and the refined run whose estimate failed).
#[test]
fn a_failed_comparison_run_keeps_the_completed_runs() {
    use grainsort::{EstimateFailure, Run};
    // The run fits its budget; its comparison on 2N cells takes more steps.
    let (s, _) = budgeted(false);
    let plain = grainsort::simulate(&s).unwrap();
    let verified = Run::new(&s).verify().execute().unwrap();
    assert!(verified.failure.is_none());
    assert_eq!(verified.solution.x, plain.x);
    match verified.estimate {
        Some(Err(EstimateFailure::Failed { failure, cells, rtol, .. })) => {
            assert_eq!(failure.flag_name(), "CV_TOO_MUCH_WORK");
            assert!(failure.tau < 200.0 && cells == 2 * s.grid.cells && rtol == s.solver.rtol);
        }
        other => panic!("{other:?}"),
    }
    // Enough for N = 20, its estimate and the next round's run, not for all of that run's
    // comparison runs.
    let (s, next) = budgeted(true);
    let refined = Run::new(&s).accuracy(1e-4).execute().unwrap();
    let report = refined.accuracy.as_ref().unwrap();
    let limit = report.limit.as_deref().unwrap_or_default();
    assert!(!report.reached && limit.contains("estimate failed: the comparison run on"), "{report:?}");
    assert_eq!((refined.solution.scene.grid.cells, report.steps.len()), (20, 2));
    assert_eq!(report.steps[1].cells, next);
    assert!(refined.estimate.as_ref().unwrap().as_ref().unwrap().z_a.total != 0.0);
}

/// `run --accuracy` writes what was computed when a comparison run fails: the last verified
/// run with its estimate, or before any, the run itself; and fails with one line.
#[test]
fn an_accuracy_whose_comparison_fails_writes_what_was_computed() {
    for (estimated, cells, estimate) in [(true, 20, true), (false, 20, false)] {
        let (s, _) = budgeted(estimated);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        let budget = format!("solver.max_steps={}", s.solver.max_steps);
        let sets = ["slope_deg=30", "grid.cells=20", "time.end=200", "time.output_count=10", &budget];
        let args: Vec<&str> = ["-q", "run", "--accuracy", "1e-4", "--out", out]
            .into_iter()
            .chain(sets.into_iter().flat_map(|s| ["--set", s]))
            .collect();
        let o = grainsort(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.starts_with("error: accuracy 1e-4 not reached: estimated relative error")
                && err.contains("failed: CV_TOO_MUCH_WORK")
                && err.lines().count() == 1,
            "{err}"
        );
        let s = summary(dir.path());
        assert_eq!(s["scene"]["grid"]["cells"].as_u64(), Some(cells));
        assert_eq!(s.get("error_estimate").is_some(), estimate, "{s}");
        assert_eq!(s["stop_reason"], "end-time");
    }
}
