//! The quick subset of the stability grid (issue 4) meets every requirement.

use grainsort::scene::CellSpacing;
use grainsort::stress::{self, Verdict, MAX_CONSERVATION_ERROR, MAX_STEADY_STATE_ERROR};

#[test]
fn quick_stress_grid_has_no_failures() {
    let cases = stress::quick_grid(CellSpacing::Uniform);
    let reports = stress::run(&cases, |_| {});
    assert_eq!(reports.len(), cases.len());
    let failed: Vec<String> = reports
        .iter()
        .filter(|r| r.outcome != Verdict::Ok)
        .map(|r| format!("{:?}: {} {}", r.case, r.outcome.kind(), r.message))
        .collect();
    assert!(failed.is_empty(), "{} of {} scenes failed:\n{}", failed.len(), reports.len(), failed.join("\n"));
    for r in &reports {
        // The outcome is derived from these; check the numbers themselves as well.
        assert!(r.conservation_error <= MAX_CONSERVATION_ERROR, "{:?}: {}", r.case, r.conservation_error);
        let bound = r.case.scene().solver.local_error_bound(r.case.cells, 0.5);
        assert!(r.overshoot <= bound, "{:?}: {} > {bound}", r.case, r.overshoot);
        assert!(r.steady_state_error <= MAX_STEADY_STATE_ERROR, "{:?}: {}", r.case, r.steady_state_error);
        assert!(r.horizon >= 100.0 * r.t_steady && r.steps > 0, "{:?} did not run its long horizon", r.case);
    }
    // The clustered scenes resolve interfaces that uniform grids of the same size miss.
    let clustered = reports.iter().filter(|r| r.case.spacing == CellSpacing::Clustered && r.case.size_ratio == 1.1);
    for r in clustered {
        assert!(r.interface_cells >= 50, "{:?}: {} cells across the interface", r.case, r.interface_cells);
    }
}
