//! Runs and their horizon: the warnings when an explicit `time.end` leaves sorting incomplete
//! or the interface under-resolved, and runs without `time.end`, which stop at the steady
//! state. With or without an end, the default output times span the evolution.

use grainsort::scene::ProfileOutput;
use grainsort::{simulate, CellSpacing, Model, Scene, StopReason, Warning};

/// The 15° example: τ_end = 6000 and 200 uniform cells leave sorting 57 % done and
/// the interface on 2 cells; each is warned of, and neither once they are fixed.
#[test]
fn incomplete_sorting_and_an_unresolved_interface_are_warned_of() {
    let mut s = Scene::default();
    s.physics.slope_deg = 15.0;
    s.time.end = Some(6000.0);
    s.output.profiles = ProfileOutput::None;
    let sol = simulate(&s).unwrap();
    let progress = sol.centroids.last().and_then(|c| c.progress).unwrap();
    assert!(progress < 0.99, "{progress}");
    assert!(sol.warnings.iter().any(|w| matches!(w, Warning::SortingIncomplete { progress: p, .. } if *p == progress)));
    assert!(sol.interface_cells < 8, "{}", sol.interface_cells);
    let unresolved = sol.warnings.iter().find(|w| matches!(w, Warning::UnresolvedInterface { .. })).unwrap();
    assert!(unresolved.to_string().contains("grid.spacing = \"clustered\""), "{unresolved}");

    s.grid.spacing = CellSpacing::Clustered;
    s.time.end = Some(1e7);
    let fixed = simulate(&s).unwrap();
    assert!(fixed.interface_cells >= 8 && fixed.steady_state_error < 1e-6);
    assert!(fixed.warnings.is_empty(), "{:?}", fixed.warnings);
    assert_spans_the_evolution(&fixed, "15°, end 1e7");
}

/// At least 20 outputs, a quarter of them before half the sorting.
fn assert_spans_the_evolution(sol: &grainsort::Solution, what: &str) {
    let times: Vec<f64> = sol.centroids.iter().map(|c| c.tau).collect();
    assert!(times.len() >= 20, "{what}: {} outputs", times.len());
    if let Some(t50) = sol.time_to_progress(0.5) {
        let early = times.iter().filter(|&&t| t > 0.0 && t < t50).count();
        assert!(4 * early >= times.len() - 1, "{what}: {early} of {} before t_0.5", times.len());
    }
}

/// The other example: with `end = 1e7`, outputs spaced from end·10⁻⁴ gave a 28° run
/// that stops at the steady state 2 profiles, and a 15° run none before τ = 10³; the default
/// spacing spans the evolution instead.
#[test]
fn a_distant_end_still_gets_outputs_across_the_evolution() {
    for slope in [15.0, 28.0] {
        let mut s = Scene::default();
        s.physics.slope_deg = slope;
        s.time.end = Some(1e7);
        s.time.stop_at_steady = Some(1e-4);
        let sol = simulate(&s).unwrap();
        assert!(matches!(sol.stop, StopReason::SteadyState { .. }), "{slope}°: {:?}", sol.stop);
        assert_spans_the_evolution(&sol, &format!("{slope}°, end 1e7"));
        assert!(sol.x.nrows() >= 20 && sol.tau.iter().filter(|&&t| t > 0.0 && t < 1e3).count() >= 10);
    }
}

/// Without `time.end` a run ends at the default steady stop, whatever the slope, dry and wet;
/// its outputs cover the evolution, with at least a quarter of them before half the sorting.
#[test]
fn a_run_without_an_end_stops_at_the_steady_state() {
    for model in [Model::Dry, Model::Wet] {
        for slope in [10.0, 15.0, 20.0, 25.0, 30.0, 40.0] {
            let mut s = Scene::default();
            s.physics.model = model;
            s.physics.slope_deg = slope;
            s.grid.spacing = CellSpacing::Clustered;
            s.output.profiles = ProfileOutput::None;
            let sol = simulate(&s).unwrap_or_else(|e| panic!("{model:?} {slope}°: {e}"));
            let tol = s.resolved().time.stop_at_steady.unwrap();
            assert_eq!(sol.stop, StopReason::SteadyState { tolerance: tol }, "{model:?} {slope}°");
            assert!(sol.steady_state_error <= tol * (1.0 + 1e-6), "{model:?} {slope}°");
            assert_spans_the_evolution(&sol, &format!("{model:?} {slope}°"));
            println!(
                "{model:?} {slope}°: steady at τ = {:.3e} (T = {:.3e}), {} outputs, t_0.5 = {:?}, tol {tol:.1e}",
                sol.tau_end,
                s.evolution_time(),
                sol.centroids.len(),
                sol.time_to_progress(0.5)
            );
        }
    }
}
