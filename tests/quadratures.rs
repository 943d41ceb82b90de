//! CVODES' quadratures behind `Problem::with_quadrature` and `Integrator::quadratures`: the
//! integrals of a linear ODE's components against their closed forms at outputs and at an
//! event, for every method that has them; `None` for those that do not; and on the default
//! scene, a velocity-like integrand against the trapezoid rule over dense outputs.

use grainsort::discretise::FiniteVolume;
use grainsort::solver::{
    integrate, integrator, BandSink, Configuration, Events, Integrator, Observer, Options, Problem, Quadrature,
    RhsError, System,
};
use grainsort::Scene;

/// y₀' = −y₀ + y₁, y₁' = −2y₁ from (1, 1): y₁ = e^(−2t), y₀ = 2e^(−t) − e^(−2t). Quadratures
/// q = (y₀, y₁²), one linear and one not; one event at y₁ = 0.1.
struct Linear;

impl Linear {
    /// ∫₀ᵗ y₀ and ∫₀ᵗ y₁².
    fn exact(t: f64) -> [f64; 2] {
        [2.0 * (1.0 - (-t).exp()) - 0.5 * (1.0 - (-2.0 * t).exp()), 0.25 * (1.0 - (-4.0 * t).exp())]
    }
}

impl System for Linear {
    fn len(&self) -> usize {
        2
    }
    fn initial_state(&self) -> Vec<f64> {
        vec![1.0, 1.0]
    }
    fn bandwidths(&self) -> (usize, usize) {
        (1, 1)
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy[0] = -y[0] + y[1];
        dy[1] = -2.0 * y[1];
        Ok(())
    }
    fn jacobian<S: BandSink>(&self, _t: f64, _y: &[f64], jac: &mut S) {
        jac.set(0, 0, -1.0);
        jac.set(0, 1, 1.0);
        jac.set(1, 1, -2.0);
    }
}

impl Quadrature for Linear {
    fn count(&self) -> usize {
        2
    }
    fn integrand(&self, _t: f64, y: &[f64], q: &mut [f64]) -> Result<(), RhsError> {
        q[0] = y[0];
        q[1] = y[1] * y[1];
        Ok(())
    }
}

impl Events for Linear {
    fn count(&self) -> usize {
        1
    }
    fn directions(&self) -> Vec<i32> {
        vec![-1]
    }
    fn eval(&self, _t: f64, y: &[f64], out: &mut [f64]) {
        out[0] = y[1] - 0.1;
    }
}

/// (t, Q) at every output and event, as an observer sees them.
#[derive(Default)]
struct Seen(Vec<(f64, Option<Vec<f64>>)>);

impl Observer for Seen {
    fn reached(&mut self, integ: &dyn Integrator) {
        self.0.push((integ.time(), integ.quadratures().map(<[f64]>::to_vec)));
    }
}

#[test]
fn quadratures_match_the_closed_form_at_outputs_and_events() {
    let outputs = [0.0, 0.5, 1.0, 2.0, 5.0];
    for method in Configuration::ALL {
        let options = Options { rtol: 1e-9, atol: 1e-12, ..Options::default() }.with_configuration(method);
        let mut integ = integrator(Problem::new(&Linear).with_quadrature(&Linear), &Linear, &options).unwrap();
        let mut seen = Seen::default();
        integrate(integ.as_mut(), outputs.iter().copied(), &[], &[], &mut seen).unwrap();
        // The event at y₁ = 0.1, t = ln(10)/2, is reported between the outputs 1 and 2.
        let times: Vec<f64> = seen.0.iter().map(|(t, _)| *t).collect();
        assert_eq!(times.len(), 6, "{method}: {times:?}");
        // explicit-fixed's steps are set by its stability limit, not the tolerances.
        let located = if method == Configuration::EXPLICIT_FIXED { 0.1 } else { 1e-7 };
        assert!((times[3] - 10f64.ln() / 2.0).abs() < located, "{method}: event at {}", times[3]);
        match method {
            // ERKStep has no quadratures, nor has the fixed-step RK4.
            Configuration::ERK | Configuration::EXPLICIT_FIXED => {
                assert!(seen.0.iter().all(|(_, q)| q.is_none()), "{method}")
            }
            _ => {
                for (t, q) in &seen.0 {
                    let q = q.as_ref().unwrap_or_else(|| panic!("{method}: no quadratures at {t}"));
                    for (k, (got, exact)) in q.iter().zip(Linear::exact(*t)).enumerate() {
                        assert!((got - exact).abs() < 1e-7, "{method}: Q{k}({t}) = {got}, exact {exact}");
                    }
                }
                assert_eq!(integ.quadratures().map(<[f64]>::len), Some(2));
            }
        }
    }
}

/// A stopping event is the run's last output, seen once.
#[test]
fn a_stopping_event_is_reached_once() {
    let options = Options { rtol: 1e-9, atol: 1e-12, ..Options::default() };
    let mut integ = integrator(Problem::new(&Linear).with_quadrature(&Linear), &Linear, &options).unwrap();
    let mut seen = Seen::default();
    integrate(integ.as_mut(), [0.0, 0.5, 1.0, 2.0, 5.0], &[], &[0], &mut seen).unwrap();
    let times: Vec<f64> = seen.0.iter().map(|(t, _)| *t).collect();
    assert_eq!(times.len(), 4, "{times:?}");
    assert!((times[3] - 10f64.ln() / 2.0).abs() < 1e-7, "{times:?}");
}

/// The default scene with q = ū(X) = mean over cells of [1 − (1 − z)^(3/2)] (1 − X δr), the
/// shape of the mean grain velocity of docs/model.md §9 (V = 1): the transport's travel
/// distance is its integral.
struct Travelled {
    op: FiniteVolume,
    profile: Vec<f64>,
    delta_r: f64,
}

impl Travelled {
    fn velocity(&self, x: &[f64]) -> f64 {
        x.iter().zip(&self.profile).map(|(x, u)| u * (1.0 - x * self.delta_r)).sum::<f64>() / x.len() as f64
    }
}

impl Quadrature for Travelled {
    fn count(&self) -> usize {
        1
    }
    fn integrand(&self, _t: f64, y: &[f64], q: &mut [f64]) -> Result<(), RhsError> {
        q[0] = self.velocity(y);
        Ok(())
    }
}

/// (τ, ū at the state, Q) at every output.
struct Recorder<'a>(&'a Travelled, Vec<(f64, f64, f64)>);

impl Observer for Recorder<'_> {
    fn reached(&mut self, integ: &dyn Integrator) {
        let q = integ.quadratures().map_or(f64::NAN, |q| q[0]);
        self.1.push((integ.time(), self.0.velocity(integ.state()), q));
    }
}

#[test]
fn a_velocity_quadrature_on_the_default_scene_matches_the_trapezoid_rule() {
    let scene = Scene::default().resolved();
    let physics = &scene.physics;
    let grid = scene.grid().expect("the default scene has a grid");
    let profile = grid.centres().iter().map(|z| 1.0 - (1.0 - z).powf(1.5)).collect();
    let op = FiniteVolume::new(physics, &physics.coefficients(), grid);
    let travelled = Travelled { op, profile, delta_r: physics.delta_r() };
    let end = 6000.0; // the source's "final" time, well into the steady state at 25°
    let outputs: Vec<f64> = (0..=20_000).map(|k| end * k as f64 / 20_000.0).collect();

    let op = &travelled.op;
    let projected = Problem::new(op).with_projection(op);
    let mut with = integrator(projected.with_quadrature(&travelled), &(), &scene.solver).unwrap();
    let mut rec = Recorder(&travelled, Vec::new());
    integrate(with.as_mut(), outputs.iter().copied(), &[], &[], &mut rec).unwrap();
    let rows = rec.1;
    let trapezoid: f64 = rows.windows(2).map(|w| 0.5 * (w[1].0 - w[0].0) * (w[0].1 + w[1].1)).sum();
    let quadrature = rows.last().unwrap().2;
    let rel = (quadrature / trapezoid - 1.0).abs();
    // The trapezoid rule's own error at this spacing is below 1e-8 of the total.
    assert!(rel < 1e-6, "∫ ū dτ: quadrature {quadrature}, trapezoid {trapezoid} (rel {rel:e})");

    // The quadrature's error control costs at most a few steps (docs/stability.md, "Quadratures").
    let mut plain = integrator(projected, &(), &scene.solver).unwrap();
    integrate(plain.as_mut(), outputs.iter().copied(), &[], &[], &mut ()).unwrap();
    let (a, b) = (with.stats().steps, plain.stats().steps);
    println!("steps with the quadrature {a}, without {b}");
    assert!(a as f64 <= 1.05 * b as f64, "steps with the quadrature {a}, without {b}");
}
