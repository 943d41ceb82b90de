//! The explicit baselines (issue #3): `erk` and `explicit-fixed` solve the same
//! semi-discretisation as `bdf-band`, locate the same events, and `explicit-fixed` shows
//! the N² law of its stability limit. Also the wall-clock budget.

use grainsort::solver::{Configuration, FailureKind};
use grainsort::{simulate, Run, Scene, Solution};

/// φ = 25°, N cells, to τ = 1000 (past 90 % progress), 10 outputs linearly spaced.
fn scene(method: Configuration, cells: usize) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = 25.0;
    s.grid.cells = cells;
    s.time.end = Some(1000.0);
    s.time.output_count = Some(10);
    s.time.spacing = grainsort::scene::Spacing::Linear;
    s.solver = s.solver.with_configuration(method);
    s.solver.rtol = 1e-8;
    s.solver.atol = 1e-11;
    s
}

fn run(scene: &Scene) -> Solution {
    simulate(scene).unwrap_or_else(|e| panic!("{}: {e}", scene.solver.method))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

#[test]
fn explicit_methods_agree_with_bdf_band() {
    let bdf = run(&scene(Configuration::BDF_BAND, 50));
    for method in [Configuration::ERK, Configuration::EXPLICIT_FIXED] {
        let s = run(&scene(method, 50));
        assert_eq!(s.tau, bdf.tau);
        let d = max_diff(s.x.as_slice().unwrap(), bdf.x.as_slice().unwrap());
        assert!(d < 1e-5, "{method}: max |X − X_bdf| over all outputs = {d:e}");
        // The progress events located by each method agree.
        let levels = |s: &Solution| s.progress.iter().map(|p| p.level).collect::<Vec<_>>();
        assert_eq!(levels(&s), levels(&bdf));
        for (p, q) in s.progress.iter().zip(&bdf.progress) {
            let rel = (p.tau / q.tau - 1.0).abs();
            assert!(rel < 1e-5, "{method}: t_{} = {} vs {} (rel {rel:e})", p.level, p.tau, q.tau);
        }
        assert!(s.conservation_error < 1e-12, "{method}: conservation error {:e}", s.conservation_error);
        assert!(s.stats.steps > 0 && s.stats.rhs_evals >= s.stats.steps);
    }
}

#[test]
fn explicit_fixed_steps_follow_the_n_squared_law() {
    let steps = |n| run(&scene(Configuration::EXPLICIT_FIXED, n)).stats.steps as f64;
    let ratio = steps(100) / steps(50);
    assert!((3.6..4.4).contains(&ratio), "steps(N = 100)/steps(N = 50) = {ratio}, expected ≈ 4");
    let s = run(&scene(Configuration::EXPLICIT_FIXED, 50)).stats;
    // Four evaluations a step and one at the start; locating an event costs three per trial step.
    let extra = s.rhs_evals - (4 * s.steps + 1);
    assert!(extra.is_multiple_of(3) && extra < 3 * 100, "{} evaluations for {} steps", s.rhs_evals, s.steps);
    assert_eq!((s.linear_setups, s.last_order), (0, 4));
}

#[test]
fn budget_stops_a_run_with_its_counts_and_partial_results() {
    let mut s = scene(Configuration::EXPLICIT_FIXED, 800);
    s.time.end = Some(1e5);
    s.solver.max_seconds = Some(0.05);
    let outcome = Run::new(&s).execute().unwrap();
    match (outcome.failure, outcome.solution) {
        (Some(failure), partial) => {
            assert!(matches!(failure.kind, FailureKind::WallBudget { .. }), "{failure:?}");
            assert_eq!((failure.flag_name(), failure.code()), ("WALL_BUDGET_EXCEEDED", None));
            assert!(failure.tau > 0.0 && failure.tau < s.horizon(), "stopped at τ = {}", failure.tau);
            assert_eq!(partial.tau_end, failure.tau);
            assert!(partial.stats.steps > 0, "counts so far are kept");
        }
        (None, s) => panic!("expected a budget stop, got {:?}", s.stop),
    }
}

#[test]
fn budget_checks_do_not_change_adaptive_steps() {
    for method in [Configuration::BDF_BAND, Configuration::ERK] {
        let plain = run(&scene(method, 50));
        let mut s = scene(method, 50);
        // Far more than the run needs, but small enough that the intervals are split.
        s.solver.max_seconds = Some(2.0);
        let budgeted = run(&s);
        assert_eq!(budgeted.stats.steps, plain.stats.steps, "{method}");
        assert_eq!(budgeted.final_state, plain.final_state, "{method}");
    }
}

/// A budget beyond what a `Duration` holds (it panicked converting) is no limit at all.
#[test]
fn an_immense_budget_is_no_limit() {
    for method in [Configuration::BDF_BAND, Configuration::ERK, Configuration::EXPLICIT_FIXED] {
        let plain = run(&scene(method, 30));
        let mut s = scene(method, 30);
        s.solver.max_seconds = Some(1e20);
        let budgeted = run(&s);
        assert_eq!(budgeted.stats.steps, plain.stats.steps, "{method}");
        assert_eq!(budgeted.final_state, plain.final_state, "{method}");
    }
    // As `grainsort compare --max-seconds 1e20` runs each method.
    let r =
        grainsort::compare::run_method(&scene(Configuration::BDF_BAND, 30), Configuration::ERK, Some(1e20)).unwrap();
    assert_eq!(r.status, grainsort::compare::Status::Completed, "{}", r.outcome);
}

#[test]
fn compare_measures_each_method_against_the_tight_reference() {
    use grainsort::compare::{compare, Status};
    let mut s = scene(Configuration::BDF_BAND, 50);
    s.time.stop_at_progress = Some(0.9);
    s.solver.rtol = 1e-6;
    s.solver.atol = 1e-9;
    let methods = [Configuration::BDF_BAND, Configuration::ERK, Configuration::EXPLICIT_FIXED];
    let mut seen = Vec::new();
    let c = compare(&s, &methods, Some(60.0), &mut |r| seen.push(r.method)).unwrap();
    assert_eq!(seen, methods);
    assert_eq!(c.ratios(&c.runs[0]).unwrap().0, 1.0);
    for r in &c.runs {
        assert_eq!(r.status, Status::Completed, "{}: {}", r.method, r.outcome);
        let (e, ce) = (r.error.unwrap(), r.centroid_error.unwrap());
        // Each is measured at its own stop, against a reference far tighter than rtol.
        assert!(e > 0.0 && e < 1e-4 && ce < 1e-4, "{}: error {e:e}, centroid error {ce:e}", r.method);
    }
    // RK4 at its stability limit is far more accurate than the tolerance asks of the others.
    assert!(c.runs[2].error.unwrap() < c.runs[0].error.unwrap());
    let dir = tempfile::tempdir().unwrap();
    grainsort::output::write_compare(dir.path(), &c).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("compare.json")).unwrap()).unwrap();
    let list = json.as_array().unwrap();
    assert_eq!(list.len(), 3);
    for key in ["method", "status", "stats", "wall_seconds", "error"] {
        assert!(list.iter().all(|o| o.get(key).is_some()), "compare.json objects hold `{key}`");
    }
    assert_eq!(list[1]["stats"]["steps"], c.runs[1].stats.steps);
    let csv = std::fs::read_to_string(dir.path().join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4);
}

#[test]
fn step_budget_failures_are_typed_with_their_counts() {
    for (method, flag) in
        [(Configuration::ERK, "ARK_TOO_MUCH_WORK"), (Configuration::EXPLICIT_FIXED, "EXPLICIT_TOO_MUCH_WORK")]
    {
        let mut s = scene(method, 50);
        s.solver.max_steps = 50;
        let outcome = Run::new(&s).execute().unwrap();
        match (outcome.failure, outcome.solution) {
            (Some(failure), partial) => {
                assert_eq!(failure.kind, FailureKind::StepBudget { max_steps: 50, method: method.method }, "{method}");
                assert_eq!(failure.flag_name(), flag, "{method}");
                assert_eq!(partial.stats.steps, 50, "{method}");
                assert!(failure.tau > 0.0 && failure.tau == partial.tau_end, "{method}: τ = {}", failure.tau);
            }
            (None, s) => panic!("{method}: expected a step-budget failure, got {:?}", s.stop),
        }
    }
}
