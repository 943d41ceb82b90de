//! `solver.norm = "max"` (docs/stability.md, "Error norm"): on a 10° uniform grid of 1000
//! cells, while the one-cell interface forms, SUNDIALS' RMS error test lets the error in that
//! cell grow past the tolerance, while the max norm keeps every cell within it. Errors are
//! taken against the same scene at rtol = 1e-12.

use grainsort::solver::Norm;
use grainsort::{scene, simulate, ProfileOutput, Scene, Solution};

fn run(norm: Norm, rtol: f64, atol: f64) -> Solution {
    let mut s = Scene::default();
    s.physics.slope_deg = 10.0;
    s.grid.cells = 1000;
    s.time.end = Some(1e5); // 97 % sorted: the interface has just formed
    s.time.spacing = scene::Spacing::Log;
    s.time.output_count = Some(40);
    s.output.profiles = ProfileOutput::Final;
    (s.solver.norm, s.solver.rtol, s.solver.atol) = (norm, rtol, atol);
    // The Jacobian kept for up to 51 steps, CVODE's default and grainsort's when
    // docs/stability.md measured this scene: with a fresh one at every setup (the default since)
    // the RMS run's interface cell strays less, 3.2× the tolerance instead of 6.6×.
    s.solver.jacobian_steps = Some(51);
    simulate(&s).unwrap()
}

#[test]
fn the_max_norm_keeps_every_cell_within_the_tolerance_where_rms_does_not() {
    let reference = run(Norm::Rms, 1e-12, 1e-14);
    let error =
        |s: &Solution| s.final_state.iter().zip(&reference.final_state).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let (rms, max) = (run(Norm::Rms, 1e-6, 1e-9), run(Norm::Max, 1e-6, 1e-9));
    // What the test bounds for one cell near |X| = ½: rtol·½ + atol.
    let options = &max.scene.solver;
    let tolerance = options.rtol * 0.5 + options.atol;
    assert_eq!(options.local_error_bound(1000, 0.5), tolerance);
    println!(
        "max |X − X_ref| at τ = 1e5: rms {:e} ({} steps), max {:e} ({} steps); tolerance {tolerance:e}",
        error(&rms),
        rms.stats.steps,
        error(&max),
        max.stats.steps
    );
    // Measured 6.6× (3.3e-6); 300× before the bound projection kept its correction at the front.
    assert!(error(&rms) > 3.0 * tolerance, "rms: {:e}", error(&rms));
    assert!(error(&max) <= tolerance, "max: {:e}", error(&max));
    assert!(max.stats.steps > rms.stats.steps, "the max norm is the stricter test");
}
