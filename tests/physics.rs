//! End-to-end library runs checked against the closed form, conservation and docs/model.md §7.

mod common;

use common::scene;
use grainsort::model::{continuous_constant, steady_profile};
use grainsort::solver::Configuration;
use grainsort::{simulate, Physics, Scene, StopReason};

/// The same scene in the wet model on its default domain.
fn wet(mut s: Scene) -> Scene {
    s.physics.model = grainsort::model::Model::Wet;
    s
}

fn max_diff<'a>(a: impl IntoIterator<Item = &'a f64>, b: impl IntoIterator<Item = &'a f64>) -> f64 {
    a.into_iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// Issue #2, test 1: the well-balanced scheme reaches the discrete steady state to rounding.
#[test]
fn steady_state_at_25_degrees_matches_the_closed_form() {
    let mut s = scene(25.0, 200, 2e5);
    s.solver.rtol = 1e-10;
    s.solver.atol = 1e-12;
    let sol = simulate(&s).unwrap();
    assert_eq!(sol.stop, StopReason::EndTime);
    let err = max_diff(&sol.final_state, &sol.steady_state);
    assert!(err <= 1e-8, "max |X − X∞| = {err:e}");
    assert_eq!(err, sol.steady_state_error);
}

/// Issue #2, test 2: second-order convergence to the continuous closed form.
#[test]
fn converges_to_the_continuous_steady_state_at_second_order() {
    let cells = [50, 100, 200, 400];
    let errors: Vec<f64> = cells
        .iter()
        .map(|&n| {
            let mut s = scene(25.0, n, 2e5);
            s.solver.rtol = 1e-10;
            s.solver.atol = 1e-12;
            let sol = simulate(&s).unwrap();
            let co = sol.coefficients;
            let c = continuous_constant(s.physics.conserved_weight(&co), co.k, s.physics.mean_x, s.domain()).unwrap();
            max_diff(&sol.final_state, &steady_profile(c, co.k, sol.z.as_slice().unwrap()))
        })
        .collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(order >= 1.8, "errors {errors:?}: measured order {order:.3}");
    }
}

/// Issue #2, test 3: conservation and bounds at every output with the default method.
#[test]
fn conservation_and_bounds_hold_across_slopes_ratios_and_models() {
    for slope in [15.0, 20.0, 25.0, 30.0] {
        for size_ratio in [1.1, 1.4] {
            for mass_ratio in [1.0, 5.0] {
                for wet_model in [false, true] {
                    let mut s = scene(slope, 200, 1e9);
                    s.physics.size_ratio = size_ratio;
                    s.physics.mass_ratio = mass_ratio;
                    s.time.stop_at_steady = Some(1e-8);
                    let s = if wet_model { wet(s) } else { s };
                    let sol = simulate(&s).unwrap_or_else(|e| panic!("{slope}° {size_ratio} {mass_ratio}: {e}"));
                    let stop = sol.stop;
                    let what = format!("{slope}°, r {size_ratio}, m {mass_ratio}, wet {wet_model}");
                    assert!(matches!(stop, StopReason::SteadyState { .. }), "{what}: {stop:?}");
                    assert!(sol.conservation_error <= 1e-12, "{what}: {:e}", sol.conservation_error);
                    let tol = common::bound_tolerance(&s);
                    assert!(sol.overshoot() <= tol, "{what}: X in [{}, {}]", sol.x_min, sol.x_max);
                }
            }
        }
    }
}

/// Issue #2, test 4: kinetically identical grains never sort.
#[test]
fn identical_grains_keep_their_mean() {
    for model_wet in [false, true] {
        let mut s = scene(20.0, 100, 1e6);
        s.physics.size_ratio = 1.0;
        s.physics.mass_ratio = 1.0;
        s.physics.mean_x = 0.2;
        s.output.profiles = grainsort::scene::ProfileOutput::All;
        let s = if model_wet { wet(s) } else { s };
        let sol = simulate(&s).unwrap();
        let dev = sol.x.iter().fold(0.0f64, |m, x| m.max((x - 0.2).abs()));
        assert!(dev <= 1e-12, "max |X − X̄| = {dev:e}");
        assert!(sol.progress.is_empty());
        assert!(sol.centroids.iter().all(|c| c.progress.is_none()));
    }
}

fn final_z_a(s: &Scene) -> (f64, f64) {
    let sol = simulate(s).unwrap();
    (sol.centroids[0].z_a, sol.centroids.last().unwrap().z_a)
}

/// Issue #2, test 5: larger grains rise; heavier grains sink at e = 0.65 and rise at e = 0.5.
#[test]
fn larger_grains_rise_and_heavier_grains_sink_above_the_critical_restitution() {
    let base = scene(25.0, 100, 3e4);
    let (z0, z1) = final_z_a(&Scene { physics: Physics { size_ratio: 1.2, ..base.physics }, ..base.clone() });
    assert!(z1 > z0 + 0.05, "larger A: z_A {z0} → {z1}");
    let heavy = |e| Scene {
        physics: Physics { size_ratio: 1.0, mass_ratio: 2.0, restitution: e, ..base.physics },
        ..base.clone()
    };
    let (z0, z1) = final_z_a(&heavy(0.65));
    assert!(z1 < z0 - 0.01, "heavier A at e = 0.65: z_A {z0} → {z1}");
    let (z0, z1) = final_z_a(&heavy(0.5));
    assert!(z1 > z0 + 0.01, "heavier A at e = 0.5: z_A {z0} → {z1}");
}

/// Issue #2, test 7: the four CVODE methods agree at tight tolerance.
#[test]
fn methods_agree_at_tight_tolerance() {
    let run = |method| {
        let mut s = scene(25.0, 50, 1000.0);
        s.solver = s.solver.with_configuration(method);
        s.solver.rtol = 1e-8;
        s.solver.atol = 1e-10;
        simulate(&s).unwrap()
    };
    let reference = run(Configuration::BDF_BAND);
    for method in Configuration::ALL {
        let other = run(method);
        let d = max_diff(&reference.final_state, &other.final_state);
        assert!(d <= 1e-5, "{method} differs from bdf-band by {d:e}");
        let c = (reference.centroids.last().unwrap().z_a - other.centroids.last().unwrap().z_a).abs();
        assert!(c <= 1e-6, "{method}: centroid differs by {c:e}");
    }
    // The difference-quotient Jacobian costs right-hand sides the analytic one does not:
    // CVODE's band DQ Jacobian (computed in Rust by the linear-system hook, which counts its
    // evaluations) perturbs the columns in min(ml + mu + 1, N) groups of structurally
    // independent columns, one evaluation each, so 3 per Jacobian for the tridiagonal fitted
    // flux (ml = mu = 1).
    let dq = run(Configuration::BDF_BAND_DQ);
    assert_eq!(reference.stats.rhs_evals_jacobian, 0);
    assert!(dq.stats.jacobian_evals > 0);
    assert_eq!(dq.stats.rhs_evals_jacobian, 3 * dq.stats.jacobian_evals, "{:?}", dq.stats);
    // The rest are the integrator's own: at least one per Newton iteration, plus the first.
    for s in [&dq.stats, &reference.stats] {
        assert!(s.rhs_evals - s.rhs_evals_jacobian > s.nonlinear_iters, "{s:?}");
    }
}

/// Progress times: the stop at t_p lands on the progress level, and the levels come in order.
#[test]
fn stop_at_progress_lands_on_the_level() {
    let mut s = scene(20.0, 200, 1e6);
    s.time.stop_at_progress = Some(0.97);
    let sol = simulate(&s).unwrap();
    assert_eq!(sol.stop, StopReason::Progress { level: 0.97 });
    let p = sol.centroids.last().unwrap().progress.unwrap();
    assert!((p - 0.97).abs() < 1e-6, "progress at the stop {p}");
    assert_eq!(sol.tau_end, sol.time_to_progress(0.97).unwrap());
    let t: Vec<f64> = [0.5, 0.9, 0.95, 0.97].iter().map(|&p| sol.time_to_progress(p).unwrap()).collect();
    assert!(t.windows(2).all(|w| w[0] < w[1]), "{t:?}");
    assert_eq!(sol.time_to_progress(0.99), None);
    // docs/model.md §1: 99 % progress at τ ≈ 4.9·10³ at 20°.
    s.time.stop_at_progress = Some(0.99);
    let sol = simulate(&s).unwrap();
    assert!(
        (sol.time_to_progress(0.99).unwrap() / 4.9e3 - 1.0).abs() < 0.02,
        "t_0.99 = {}",
        sol.time_to_progress(0.99).unwrap()
    );
}
