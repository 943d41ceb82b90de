//! `bdf-band` (grainsort's vector and band LU under Debian's CVODE) against
//! `bdf-band-sundials` (Debian's modules): the same answer, in nearly the same steps. And
//! `bdf-band-dq` and `bdf-dense`, on grainsort's modules too: `bdf-band`'s answer, in about
//! the steps they took on Debian's.
//!
//! Not the very same steps: grainsort's sums (dot products, norms) keep several running
//! sums and its tridiagonal LU is a twisted factorisation with reciprocal pivots, so the
//! two round differently; the trajectories part at rounding level and CVODE's step choices
//! drift. Measured: 270 and 270 steps at 25°, N = 200; 1741 and 1781 (2.2 %) at 15°, N = 400
//! (0.8 % before the bound projection kept its correction at the front, which leaves more cells
//! exactly at a bound, where the two roundings part sooner; docs/benchmarks/rust-modules.md,
//! "Per-step cost").

use grainsort::solver::Configuration;
use grainsort::{scene, simulate, Scene, Solution};

fn run(slope_deg: f64, cells: usize, method: Configuration) -> Solution {
    run_with(slope_deg, cells, method, None)
}

fn run_with(slope_deg: f64, cells: usize, method: Configuration, jacobian_steps: Option<u64>) -> Solution {
    let mut s = Scene::default();
    s.solver.jacobian_steps = jacobian_steps;
    s.physics.slope_deg = slope_deg;
    s.grid.cells = cells;
    s.solver = s.solver.with_configuration(method);
    s.time.end = Some(1e9);
    s.time.stop_at_progress = Some(0.99);
    s.time.output_count = Some(100);
    s.time.spacing = scene::Spacing::Log;
    simulate(&s).expect("the scene runs")
}

#[test]
fn same_steps_and_answer_as_debians_modules() {
    for (slope, cells) in [(25.0, 200), (15.0, 400)] {
        let ours = run(slope, cells, Configuration::BDF_BAND);
        let debian = run(slope, cells, Configuration::BDF_BAND_SUNDIALS);
        let (a, b) = (&ours.stats, &debian.stats);
        println!("{slope}°, N = {cells}: {a:?}\n{b:?}");
        let rel = |x: u64, y: u64| (x as f64 - y as f64).abs() / y as f64;
        assert!(rel(a.steps, b.steps) <= 0.03, "steps {} vs {}", a.steps, b.steps);
        assert!(rel(a.nonlinear_iters, b.nonlinear_iters) <= 0.03);
        // CVODE's Jacobian decisions are honoured: J is evaluated about as often, and by
        // default at (nearly) every linear-solver setup, where CVODE's 51 would reuse it.
        assert!(rel(a.jacobian_evals, b.jacobian_evals) <= 0.1, "J evals {} vs {}", a.jacobian_evals, b.jacobian_evals);
        assert!(a.jacobian_evals <= a.linear_setups && 10 * a.jacobian_evals >= 9 * a.linear_setups, "{a:?}");
        for p in &ours.progress {
            let (t, u) = (p.tau, debian.time_to_progress(p.level).unwrap());
            assert!((t - u).abs() <= 1e-4 * u, "{}: τ = {t} vs {u}", p.level);
        }
        let diff = ours.final_state.iter().zip(&debian.final_state).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        println!("max |ΔX| at 99 % = {diff:.2e}");
        assert!(diff <= 20.0 * ours.scene.solver.rtol, "final states differ by {diff}");
    }
}

#[test]
fn jacobian_steps_lets_the_linear_system_reuse_its_jacobian() {
    // `solver.jacobian_steps` reaches CVODE: with 51, CVODE's own default, the Jacobian saved
    // by our linear-system function serves several setups, on every BDF method alike.
    for method in [
        Configuration::BDF_BAND,
        Configuration::BDF_BAND_SUNDIALS,
        Configuration::BDF_BAND_DQ,
        Configuration::BDF_DENSE,
    ] {
        let kept = run_with(25.0, 200, method, Some(51)).stats;
        let fresh = run_with(25.0, 200, method, None).stats;
        println!("{method}: kept {kept:?}\nfresh {fresh:?}");
        assert!(kept.jacobian_evals * 3 < kept.linear_setups, "J reused across setups: {kept:?}");
        assert!(fresh.jacobian_evals * 10 >= fresh.linear_setups * 9, "a fresh J at every setup: {fresh:?}");
    }
}

/// `bdf-band-dq` (CVODE's band difference quotients, computed in Rust) and `bdf-dense`
/// (nalgebra's LU) through `bdf-band`'s linear-system hook on grainsort's vector.
#[test]
fn difference_quotients_and_the_dense_lu_agree_with_bdf_band() {
    // Steps measured on the release binary (`grainsort run` on these scenes). On Debian's
    // modules, the commit before the move (2026-12-15): bdf-band-dq and bdf-dense took 270 and
    // 270 at 25°, N = 200, and 1757 and 1742 at 15°, N = 400; on grainsort's 270 and 270, 1758
    // and 1726. Since the bound projection keeps its correction at the front (2026-12-19): 270
    // and 270, 1810 and 1730, where bdf-band takes 1741. The trajectories part at rounding
    // level (grainsort's sums and LUs round differently), and CVODE's step choices drift by a
    // few per cent, as bdf-band's from bdf-band-sundials' do (above): 3 % allows for that
    // without letting a changed algorithm through (a stale or wrong Jacobian costs far more
    // steps).
    let before = [(25.0, 200, [270, 270]), (15.0, 400, [1810, 1730])];
    let rel = |x: u64, y: u64| (x as f64 - y as f64).abs() / y as f64;
    for (slope, cells, steps) in before {
        let reference = run(slope, cells, Configuration::BDF_BAND);
        for (method, before) in [Configuration::BDF_BAND_DQ, Configuration::BDF_DENSE].into_iter().zip(steps) {
            let sol = run(slope, cells, method);
            let s = &sol.stats;
            println!("{slope}°, N = {cells}, {method}: {s:?}");
            assert!(rel(s.steps, before) <= 0.03, "{method}: {} steps, {before} on Debian's modules", s.steps);
            let per_jacobian = if method == Configuration::BDF_BAND_DQ { 3 } else { 0 };
            assert_eq!(s.rhs_evals_jacobian, per_jacobian * s.jacobian_evals, "{method}: {s:?}");
            // Both are BDF on the same error test: the tolerance, not the Jacobian, sets the
            // error, so the answers agree as bdf-band's and bdf-band-sundials' do (above).
            for p in &reference.progress {
                let (t, u) = (p.tau, sol.time_to_progress(p.level).unwrap());
                assert!((t - u).abs() <= 1e-4 * t, "{method}, {}: τ = {u} vs {t}", p.level);
            }
            let diff =
                sol.final_state.iter().zip(&reference.final_state).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            println!("max |ΔX| against bdf-band at 99 % = {diff:.2e}");
            assert!(diff <= 20.0 * sol.scene.solver.rtol, "{method}: final states differ by {diff}");
        }
    }
}

#[test]
fn adams_on_grainsorts_vector_agrees_with_bdf_band() {
    // Adams' fixed-point iteration is all vector operations, so it runs on grainsort's vector
    // alone; its answer must match bdf-band's to the tolerance.
    let adams = run(25.0, 50, Configuration::ADAMS);
    let bdf = run(25.0, 50, Configuration::BDF_BAND);
    println!("adams {:?}\nbdf-band {:?}", adams.stats, bdf.stats);
    assert!(adams.stats.steps > bdf.stats.steps, "adams is the non-stiff method: {:?}", adams.stats);
    assert_eq!(adams.stats.jacobian_evals, 0);
    for p in &bdf.progress {
        let (t, u) = (p.tau, adams.time_to_progress(p.level).unwrap());
        assert!((t - u).abs() <= 1e-3 * t, "{}: τ = {u} (adams) vs {t}", p.level);
    }
    assert!(adams.conservation_error <= 1e-12, "conservation {}", adams.conservation_error);
}
