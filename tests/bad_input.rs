//! Issue 10's reproducers, end to end through the library: each either computes finite,
//! conserving figures or is refused with an error naming the field at fault; none panics.

use grainsort::scene::DEFAULT_SCENE;
use grainsort::{simulate, steady_state, Error, Scene};

fn scene(overrides: &[&str]) -> Result<Scene, grainsort::SceneError> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::from_toml(DEFAULT_SCENE, &overrides)
}

/// Slopes below 10° and extreme size ratios compute (their steady constant C outgrew the
/// bracket of ±10⁶ and panicked): the closed form is finite and puts A on top, and a run
/// conserves and stays within its bounds.
#[test]
fn slow_slopes_and_large_ratios_compute() {
    for overrides in [
        &["slope_deg=5"][..],
        &["slope_deg=3"],
        &["slope_deg=6", "size_ratio=1.4"],
        &["size_ratio=1e6"],
        &["slope_deg=3", "mean_x=0.123", "grid.spacing=\"clustered\""],
    ] {
        let s = scene(overrides).unwrap_or_else(|e| panic!("{overrides:?}: {e}"));
        let steady = steady_state(&s).unwrap();
        assert!(steady.constant.is_finite() && steady.x.iter().all(|x| x.abs() <= 0.5), "{overrides:?}");
        assert!(steady.centroids.z_a > steady.centroids.z_b, "{overrides:?}: {:?}", steady.centroids);
        let mut s = s;
        // A tenth of the sorting time 1/(P|K|), where the front is still moving.
        let co = s.physics.coefficients();
        s.time.end = Some(0.1 / (co.p * co.k.abs()));
        s.output.profiles = grainsort::ProfileOutput::Final;
        let sol = simulate(&s).unwrap_or_else(|e| panic!("{overrides:?}: {e}"));
        assert_eq!(sol.non_finite(), None, "{overrides:?}");
        assert!(sol.conservation_error <= 1e-12, "{overrides:?}: {:e}", sol.conservation_error);
        assert!(sol.overshoot() <= s.solver.local_error_bound(s.grid.cells, 0.5), "{overrides:?}");
        assert!(sol.centroids.last().unwrap().z_a > 0.5, "{overrides:?}: A rises");
    }
}

/// What cannot be computed is refused before anything runs, naming the field at fault.
#[test]
fn what_cannot_be_computed_is_refused_naming_its_field() {
    for (overrides, field) in [
        (&["slope_deg=1"][..], "slope_deg"),
        (&["domain=[0.9999999999999999, 1.0]"], "domain"),
        (&["size_ratio=1e-300"], "size_ratio"),
        (&["model=wet", "domain=[0.9999999999999999, 1.0]"], "domain"),
        (&["alpha=1e300"], "alpha"),
        (&["depth_ratio=1e300"], "depth_ratio"),
        (&["time.end=100", "time.outputs=[5e-324]"], "time.outputs"),
        (&["time.end=100", "time.outputs=[1e-300]"], "time.outputs"),
        (&["solver.initial_step=1e-300"], "solver.initial_step"),
        (&["domain=[0.5, 0.5000000000000001]"], "domain"),
        (&["grid.cells=1000000"], "grid.cells"),
        (&["slope_deg=15\ngrid.cells=3"], "slope_deg=15\\ngrid.cells=3"),
    ] {
        let e = scene(overrides).expect_err("refused").to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{overrides:?} gave {e}");
    }
    // A scene built in code is validated by simulate and steady_state alike.
    let mut s = Scene::default();
    s.physics.slope_deg = 1.0;
    assert!(matches!(simulate(&s), Err(Error::Scene(_))) && steady_state(&s).is_err());
}
