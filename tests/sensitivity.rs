//! Forward sensitivities (`grainsort::sensitivity`) against central finite differences of whole
//! runs, for every parameter, on a dry and a wet scene: the progress times t_0.5 and t_0.95, the
//! final centroids and separation, and a profile entry ∂X/∂θ.

mod common;

use grainsort::scene::SceneError;
use grainsort::{simulate, CoefficientSet, Mode, Model, Parameter, Run, Scene, Sensitivities, Solution, StopReason};

/// A completed run with its sensitivities.
#[derive(Debug)]
struct WithRun {
    solution: Solution,
    sens: Sensitivities,
}

impl std::ops::Deref for WithRun {
    type Target = Sensitivities;
    fn deref(&self) -> &Sensitivities {
        &self.sens
    }
}

/// `scene` run as given with the sensitivities of `params`.
fn sensitivity(scene: &Scene, params: &[Parameter]) -> Result<WithRun, SceneError> {
    let outcome = Run::new(scene).mode(Mode::Plain).sensitivities(params).execute()?;
    assert!(outcome.failure.is_none(), "{:?}", outcome.failure);
    let sens = outcome.sensitivities.expect("a completed run has its sensitivities");
    Ok(WithRun { solution: outcome.solution, sens })
}

/// N = 60, τ to 3000 (past 99 % at 25°), tight tolerances so that the differences resolve.
fn scene(model: Model, slope: f64, mean_x: f64) -> Scene {
    let mut s = Scene::default();
    s.physics.model = model;
    s.physics.slope_deg = slope;
    s.physics.mean_x = mean_x;
    s.grid.cells = 60;
    s.time.end = Some(3000.0);
    s.time.output_count = Some(30);
    s.solver.rtol = 1e-10;
    s.solver.atol = 1e-13;
    s
}

/// The quantities compared, from a plain run.
fn quantities(sol: &Solution, entry: (usize, usize)) -> Vec<(&'static str, f64)> {
    let last = sol.centroids.last().unwrap();
    vec![
        ("t_0.5", sol.time_to_progress(0.5).unwrap()),
        ("t_0.95", sol.time_to_progress(0.95).unwrap()),
        ("final z_a", last.z_a),
        ("final z_b", last.z_b),
        ("final separation", last.z_a - last.z_b),
        ("X entry", sol.x[entry]),
    ]
}

/// The same quantities' derivatives along parameter j.
fn derivatives(sens: &Sensitivities, j: usize, entry: (usize, usize)) -> Vec<f64> {
    vec![
        sens.time_to_progress(0.5).unwrap().derivative[j],
        sens.time_to_progress(0.95).unwrap().derivative[j],
        sens.final_z_a.derivative[j],
        sens.final_z_b.derivative[j],
        sens.final_separation.derivative[j],
        sens.dx[j][entry],
    ]
}

fn set(scene: &Scene, p: Parameter, v: f64) -> Scene {
    let mut s = scene.clone();
    p.set(&mut s.physics, v);
    assert_eq!(p.value(&s.physics), v, "{p} was set");
    s
}

fn check(scene: &Scene, params: &[Parameter], entry: (usize, usize)) {
    let sens = sensitivity(scene, params).unwrap();
    assert_eq!(sens.tau.len(), sens.solution.centroids.len());
    let base = quantities(&sens.solution, entry);
    let mut worst = 0.0f64;
    for (j, &p) in params.iter().enumerate() {
        let v = p.value(&scene.physics);
        let h = if v == 0.0 { 1e-5 } else { 1e-5 * v.abs() };
        let plus = quantities(&simulate(&set(scene, p, v + h)).unwrap(), entry);
        let minus = quantities(&simulate(&set(scene, p, v - h)).unwrap(), entry);
        for (k, d) in derivatives(&sens, j, entry).into_iter().enumerate() {
            let fd = (plus[k].1 - minus[k].1) / (2.0 * h);
            // Relative to the larger of the two, with a floor for quantities that barely move: an
            // elasticity of 1e-5. Below it the difference quotient is the solver's round-off (about
            // 1e-11 of Q) over the step h = 1e-5 θ, not a derivative.
            let floor = 1e-5 * base[k].1.abs() / if v == 0.0 { 1.0 } else { v.abs() };
            let err = (d - fd).abs() / (fd.abs().max(d.abs()) + floor);
            worst = worst.max(err);
            println!("{p:>18} {:>16}: sensitivity {d:+.6e}, finite difference {fd:+.6e}, rel {err:.1e}", base[k].0);
            assert!(err < 1e-3, "{p}, {}: sensitivity {d:e} vs finite difference {fd:e}", base[k].0);
        }
    }
    println!("worst relative difference {worst:.2e}");
}

#[test]
fn dry_sensitivities_match_finite_differences() {
    check(&scene(Model::Dry, 25.0, 0.0), Parameter::DIMENSIONLESS, (10, 45));
}

/// The downstream version (docs/model.md §11), dry and wet, with slip: every parameter of V and
/// u_s' itself move the carrier u₀'(z), and the far field's constant with it.
#[test]
fn downstream_sensitivities_match_finite_differences() {
    for model in [Model::Dry, Model::Wet] {
        let mut s = scene(model, 25.0, 0.0);
        s.physics.evolution = grainsort::model::Evolution::Downstream;
        s.physics.slip_velocity = 2.0;
        s.time.end = Some(60_000.0);
        check(&s, Parameter::DIMENSIONLESS, (10, 45));
    }
}

/// The grains of docs/model.md §10's check (r_A/r_B = 1.2, h/r_AB = 10): each of their fields
/// acts through the three ratios it sets.
#[test]
fn grain_sensitivities_match_finite_differences() {
    let mut s = scene(Model::Dry, 25.0, 0.0);
    s.physics.grains = Some(common::check_grains());
    let grains: Vec<Parameter> = Parameter::ALL.into_iter().filter(|p| p.of_grains()).collect();
    assert_eq!(grains.len(), 5);
    check(&s, &grains, (10, 45));
}

/// u₀' moves the grains, not their sorting; a field of [grains] needs a scene that gives them.
#[test]
fn slip_velocity_has_no_effect_on_sorting_and_grain_fields_need_grains() {
    let s = scene(Model::Dry, 25.0, 0.0);
    let sens = sensitivity(&s, &[Parameter::SlipVelocity]).unwrap();
    assert!(sens.dx[0].iter().all(|&d| d == 0.0));
    assert_eq!(sens.time_to_progress(0.5).unwrap().derivative[0], 0.0);
    let e = sensitivity(&s, &[Parameter::DiameterA]).unwrap_err().to_string();
    assert!(e.contains("`grains.diameter_a`") && e.contains("[grains]") && !e.contains('\n'), "{e}");
}

/// The full closure, where c_M enters K (with the simplified one it only sets c, which
/// cancels from the centroids: every derivative along it is zero).
#[test]
fn wet_sensitivities_with_the_full_closure_match_finite_differences() {
    let mut s = scene(Model::Wet, 22.0, 0.1);
    s.physics.coefficients = CoefficientSet::Full;
    check(&s, Parameter::DIMENSIONLESS, (10, 40));
}

/// Stopped at 90 % progress, the final centroids are taken at t_0.9, which moves with θ.
#[test]
fn final_centroids_at_a_progress_stop_include_the_moving_stop() {
    let mut s = scene(Model::Dry, 25.0, 0.0);
    s.time.stop_at_progress = Some(0.9);
    let sens = sensitivity(&s, &[Parameter::SlopeDeg, Parameter::SizeRatio]).unwrap();
    assert_eq!(sens.solution.stop, StopReason::Progress { level: 0.9 });
    for (j, p) in sens.params.iter().enumerate() {
        let v = p.value(&s.physics);
        let h = 1e-5 * v;
        let run = |v| {
            let mut t = s.clone();
            match p {
                Parameter::SlopeDeg => t.physics.slope_deg = v,
                _ => t.physics.size_ratio = v,
            }
            let last = *simulate(&t).unwrap().centroids.last().unwrap();
            (last.z_a, last.z_a - last.z_b)
        };
        let (plus, minus) = (run(v + h), run(v - h));
        for (name, d, fd) in [
            ("z_a", sens.final_z_a.derivative[j], (plus.0 - minus.0) / (2.0 * h)),
            ("separation", sens.final_separation.derivative[j], (plus.1 - minus.1) / (2.0 * h)),
        ] {
            println!("{p} {name}: sensitivity {d:+.6e}, finite difference {fd:+.6e}");
            assert!((d - fd).abs() < 1e-3 * fd.abs(), "{p}, final {name}: {d:e} vs {fd:e}");
        }
    }
}

#[test]
fn elasticities_are_undefined_at_zero() {
    let sens = sensitivity(&scene(Model::Dry, 25.0, 0.0), &[Parameter::SlopeDeg, Parameter::MeanX]).unwrap();
    let t95 = sens.time_to_progress(0.95).unwrap();
    let e = t95.elasticity[0].unwrap();
    assert!((e - 25.0 * t95.derivative[0] / t95.value).abs() < 1e-12 * e.abs());
    assert_eq!(t95.elasticity[1], None, "X̄ = 0");
    assert!(t95.derivative[1].is_finite());
}

#[test]
fn methods_without_sensitivities_are_refused() {
    let mut s = scene(Model::Dry, 25.0, 0.0);
    s.solver.method = grainsort::solver::Method::Erk;
    let e = sensitivity(&s, &[Parameter::SlopeDeg]).unwrap_err().to_string();
    assert!(e.contains("solver.method") && e.contains("erk"), "{e}");
    assert_eq!(
        "slope".parse::<Parameter>().unwrap_err().to_string(),
        format!("unknown parameter `slope`: allowed {}", Parameter::allowed())
    );
}

/// Every CVODE method integrates the sensitivities, on grainsort's vector and on Debian's (steps
/// within 2 %), Adams with its fixed-point iteration, to the same answer.
#[test]
fn every_cvode_method_gives_the_same_sensitivities() {
    let mut s = scene(Model::Dry, 25.0, 0.0);
    s.grid.cells = 40;
    s.solver.rtol = 1e-8;
    s.solver.atol = 1e-11;
    let run = |method| {
        let mut t = s.clone();
        t.solver = t.solver.with_configuration(method);
        sensitivity(&t, &[Parameter::SlopeDeg, Parameter::MeanX]).unwrap()
    };
    use grainsort::solver::Configuration;
    let reference = run(Configuration::BDF_BAND);
    for method in
        [Configuration::BDF_BAND_SUNDIALS, Configuration::BDF_BAND_DQ, Configuration::BDF_DENSE, Configuration::ADAMS]
    {
        let other = run(method);
        if method == Configuration::BDF_BAND_SUNDIALS {
            // Debian's band LU pivots differently from ours: the same steps to round-off.
            let (a, b) = (other.solution.stats.steps as f64, reference.solution.stats.steps as f64);
            assert!((a / b - 1.0).abs() < 0.02, "{a} vs {b} steps");
        }
        for j in 0..2 {
            let (a, b) = (reference.time_to_progress(0.95).unwrap(), other.time_to_progress(0.95).unwrap());
            let rel = (a.derivative[j] / b.derivative[j] - 1.0).abs();
            assert!(rel < 1e-4, "{method}: dt_0.95/dθ_{j} = {} vs {}", b.derivative[j], a.derivative[j]);
            let rel = (reference.final_separation.derivative[j] / other.final_separation.derivative[j] - 1.0).abs();
            assert!(rel < 1e-4, "{method}: final separation, parameter {j}");
        }
    }
}

/// At slow slopes the drift across a face near the top reaches thousands (Δ ≈ 5000 at 12°,
/// N = 200), where tanh's dual part as sinh/cosh is ∞/∞: the derivatives must stay finite
/// and agree with finite differences there too.
#[test]
fn slow_slope_sensitivities_match_finite_differences() {
    let mut s = scene(Model::Dry, 12.0, 0.0);
    s.grid.cells = 200;
    s.time.end = Some(2e5);
    let sens = sensitivity(&s, &[Parameter::SlopeDeg, Parameter::SizeRatio]).unwrap();
    for (j, p) in [Parameter::SlopeDeg, Parameter::SizeRatio].into_iter().enumerate() {
        let v = p.value(&s.physics);
        let h = 1e-5 * v;
        let t95 = |v| simulate(&set(&s, p, v)).unwrap().time_to_progress(0.95).unwrap();
        let fd = (t95(v + h) - t95(v - h)) / (2.0 * h);
        let d = sens.time_to_progress(0.95).unwrap().derivative[j];
        assert!((d / fd - 1.0).abs() < 1e-3, "{p}: dt_0.95/dθ = {d:e}, finite difference {fd:e}");
    }
}

/// Without `solver.sensitivity_error_control` the sensitivities take about the state's steps, and
/// are accurate still (15°, N = 400, rtol 1e-6, against a run at rtol 1e-10): the derivatives of
/// the times to progress to rtol (measured 5e-8–1.3e-7, 6e-9–5e-8 with the error test), the
/// profiles' to 1e-3 of their largest value (measured 1.4e-4, 2e-5 with it).
#[test]
fn sensitivities_take_the_states_steps_unless_held_to_the_tolerances() {
    let mut s = scene(Model::Dry, 15.0, 0.0);
    s.grid.cells = 400;
    s.time.end = Some(1e5);
    s.solver.rtol = 1e-6;
    s.solver.atol = 1e-9;
    let params = [Parameter::SlopeDeg, Parameter::Restitution];
    let plain = simulate(&s).unwrap();
    let free = sensitivity(&s, &params).unwrap();
    s.solver.sensitivity_error_control = true;
    let held = sensitivity(&s, &params).unwrap();
    (s.solver.rtol, s.solver.atol) = (1e-10, 1e-13);
    let reference = sensitivity(&s, &params).unwrap();
    let steps = [plain.stats.steps, free.solution.stats.steps, held.solution.stats.steps];
    // A sensitivity's corrector may fail to converge, and its step be retried: a few more.
    assert!(steps[1].abs_diff(steps[0]) * 50 <= steps[0], "the state's steps: {steps:?}");
    assert!(steps[2] > steps[1] + steps[0] / 50, "the error test of the sensitivities adds steps: {steps:?}");
    let within = |what: &str, free: f64, held: f64, bound: f64| {
        println!("{what}: relative error {free:.2e} without the sensitivities' error test, {held:.2e} with it");
        assert!(free < bound && held < bound, "{what}: {free:e} and {held:e}, above {bound:e}");
    };
    for level in [0.5, 0.95] {
        let t = |w: &WithRun| w.time_to_progress(level).unwrap().derivative.clone();
        let (a, b, r) = (t(&free), t(&held), t(&reference));
        for j in 0..2 {
            let rel = |x: f64| (x / r[j] - 1.0).abs();
            within(&format!("dt_{level}/dθ_{j}"), rel(a[j]), rel(b[j]), 1e-6);
        }
    }
    for j in 0..2 {
        let worst =
            |w: &WithRun| w.dx[j].iter().zip(reference.dx[j].iter()).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        let largest = reference.dx[j].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        within(&format!("∂X/∂θ_{j}"), worst(&free) / largest, worst(&held) / largest, 1e-3);
    }
}
