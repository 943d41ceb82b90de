//! Progress events once reached stay quiet (regression: CV_ILL_INPUT "Root found at and
//! very near t" right after the 99 % event, 25°, N = 2000, 100 log-spaced outputs to 10⁶).

use grainsort::scene::Spacing;
use grainsort::{simulate, Scene, StopReason};

#[test]
fn a_run_goes_on_past_its_progress_events() {
    let mut scene = Scene::default();
    scene.grid.cells = 2000;
    scene.time.end = Some(1e6);
    scene.time.spacing = Spacing::Log;
    scene.time.output_count = Some(100);
    let solution = simulate(&scene).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(solution.stop, StopReason::EndTime);
    let t: Vec<f64> = grainsort::PROGRESS_LEVELS.iter().map(|&p| solution.time_to_progress(p).unwrap()).collect();
    assert!(t.windows(2).all(|w| w[0] < w[1]), "{t:?}");
    // Still the time of docs/model.md §1 (99 % at τ ≈ 1.5·10³ at 25°).
    assert!((t[3] / 1477.0 - 1.0).abs() < 0.01, "{t:?}");
    assert!(solution.steady_state_error < 1e-6);
}
