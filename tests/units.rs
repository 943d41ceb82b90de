//! Physical units (`[grains]`, docs/model.md §10) and the transport of each fraction (§9),
//! end to end: against the model description's check values, against independent runs in
//! ratios, against the trapezoid rule over dense outputs, and against the shift a slip
//! velocity must give.

use grainsort::run::{Summary, TransportSummary};
use grainsort::scene::ProfileOutput;
use grainsort::{simulate, Scene, SceneError};

/// The check of docs/model.md §10: d_A = 6 mm, d_B = 5 mm, ρ_A = 2650, ρ_B = 2500 kg/m³,
/// h = 55 mm.
const GRAINS: &str = "
slope_deg = 25.0
[grains]
diameter_a = 0.006
diameter_b = 0.005
density_a = 2650.0
density_b = 2500.0
depth = 0.055
[grid]
cells = 100
[time]
end = 3000.0
output_count = 30
";

fn assert_rel(actual: f64, expected: f64, rel: f64, what: &str) {
    assert!((actual - expected).abs() <= rel * expected.abs(), "{what}: {actual}, expected {expected} (rel {rel:e})");
}

#[test]
fn grains_give_the_ratios_and_the_scales_of_the_check() {
    let scene = Scene::from_toml(GRAINS, &[]).unwrap().resolved();
    let p = &scene.physics;
    assert_rel(p.size_ratio, 1.2, 1e-14, "size_ratio");
    assert_rel(p.mass_ratio, 1.83168, 5e-6, "mass_ratio");
    assert_rel(p.depth_ratio, 10.0, 1e-14, "depth_ratio");
    let g = p.grains.unwrap();
    assert_rel(g.time_scale(), 0.0236781, 5e-6, "√(r_AB/g)");
    assert_rel(g.velocity_scale(), 0.232282, 5e-6, "√(g r_AB)");
    // --set reaches the table like any key, and its ratios follow.
    let set = Scene::from_toml(GRAINS, &["grains.diameter_a=0.004".into()]).unwrap().resolved();
    assert_rel(set.physics.size_ratio, 0.8, 1e-14, "size_ratio after --set");
}

#[test]
fn grains_and_ratios_exclude_each_other_and_ranges_are_in_si_units() {
    for ratio in ["size_ratio", "mass_ratio", "depth_ratio"] {
        let text = format!("{ratio} = 1.5\n{GRAINS}");
        let e = Scene::from_toml(&text, &[]).unwrap_err();
        assert!(matches!(e, SceneError::Conflict { .. }), "{e}");
        let e = e.to_string();
        assert!(e.contains(&format!("`{ratio}`")) && e.contains("`grains`"), "{e}");
    }
    let e = Scene::from_toml(GRAINS, &["grains.depth=-0.01".into()]).unwrap_err().to_string();
    assert!(e.contains("`grains.depth`") && e.contains("[1e-50, 1e50] m"), "{e}");
    let e = Scene::from_toml(GRAINS, &["grains.density_b=0".into()]).unwrap_err().to_string();
    assert!(e.contains("`grains.density_b`") && e.contains("kg/m³"), "{e}");
    let e = Scene::from_toml(GRAINS, &["grains.diameter_a=1e49".into()]).unwrap_err().to_string();
    assert!(e.contains("`grains.diameter_a`") && e.contains(" m with grains.diameter_b"), "{e}");
    // Every field but gravity is required.
    let e = Scene::from_toml(&GRAINS.replace("depth = 0.055\n", ""), &[]).unwrap_err().to_string();
    assert!(e.contains("depth"), "{e}");
}

/// A run in grains is the run in the ratios they give, with times and heights scaled.
#[test]
fn a_run_in_grains_is_the_run_in_ratios_rescaled() {
    let grains = Scene::from_toml(GRAINS, &[]).unwrap();
    let g = grains.resolved().physics.grains.unwrap();
    let mut ratios = grains.clone();
    ratios.physics.grains = None;
    ratios.physics.size_ratio = g.size_ratio();
    ratios.physics.mass_ratio = g.mass_ratio();
    ratios.physics.depth_ratio = g.depth_ratio();
    let (a, b) = (simulate(&grains).unwrap(), simulate(&ratios).unwrap());
    assert_eq!(a.progress_times(), b.progress_times());
    assert_eq!(a.final_state, b.final_state);
    let summary = Summary::of(&a, None);
    assert_eq!(summary.time_scale_seconds, Some(g.time_scale()));
    let seconds = summary.t_progress_seconds.unwrap();
    for ((level, tau), (_, s)) in b.progress_times().into_iter().zip(seconds) {
        assert_rel(s, tau * 0.0236781, 5e-6, &format!("t_{level} in s"));
    }
    assert_eq!(Summary::of(&b, None).time_scale_seconds, None);
    let (ta, tb) = (TransportSummary::new(&a), TransportSummary::new(&b));
    assert_eq!((ta.q_a, ta.q_b, ta.mean_velocity, ta.distance), (tb.q_a, tb.q_b, tb.mean_velocity, tb.distance));
    assert_rel(ta.q_a_m2_per_s.unwrap(), ta.q_a * 0.055 * 0.232282, 5e-6, "q_A in m²/s");
    assert_rel(ta.mean_velocity_m_per_s.unwrap(), ta.mean_velocity * 0.232282, 5e-6, "ū in m/s");
    assert_rel(ta.distance_m.unwrap(), ta.distance.unwrap() * 0.0055, 1e-12, "distance in m");
    assert!(tb.q_a_m2_per_s.is_none() && tb.distance_m.is_none());
}

/// The default scene at 25° on a fine grid: ū, q_A and q_B of docs/model.md §9, mixed at
/// τ = 0 and in the steady state at the end.
#[test]
fn transport_matches_the_check_values_mixed_and_sorted() {
    let mut s = Scene::default();
    s.grid.cells = 2000;
    s.time.end = Some(3e4);
    s.time.output_count = Some(10);
    s.output.profiles = ProfileOutput::None;
    let sol = simulate(&s).unwrap();
    let first = sol.transport[0];
    assert_eq!((first.tau, first.distance), (0.0, Some(0.0)));
    assert_rel(first.q_a, 1.92234, 2e-5, "q_A mixed");
    assert_rel(first.q_b, 1.44429, 2e-5, "q_B mixed");
    assert_rel(first.mean_velocity, 6.68388, 2e-5, "ū mixed");
    // Steady to 1e-6, on 2000 cells: the midpoint rule and the discrete C are within 1e-4 of the
    // continuous figures.
    assert!(sol.steady_state_error < 1e-5, "{}", sol.steady_state_error);
    let last = *sol.transport.last().unwrap();
    assert_rel(last.q_a, 2.21933, 1e-4, "q_A sorted");
    assert_rel(last.q_b, 1.10494, 1e-4, "q_B sorted");
    assert_rel(last.mean_velocity, 6.59978, 1e-4, "ū sorted");
    // What is transported is the mixture: q_A + q_B = ū ∫ c dz at every output.
    let mass: f64 = sol.widths.iter().zip(&sol.concentration).map(|(w, c)| w * c).sum();
    for r in &sol.transport {
        assert_rel(r.q_a + r.q_b, r.mean_velocity * mass, 1e-13, "q_A + q_B");
    }
}

/// The distance is the solver's quadrature of ū: the trapezoid rule over 20 000 outputs
/// agrees to its own error; a slip velocity u₀' adds u₀' to ū and u₀' τ to the distance; and
/// without `output.transport` nothing is integrated.
#[test]
fn distance_is_integrated_to_the_solver_accuracy() {
    let mut s = Scene::default();
    s.time.end = Some(3000.0);
    s.time.output_count = Some(20_000);
    s.output.profiles = ProfileOutput::None;
    let dense = simulate(&s).unwrap();
    let trapezoid: f64 = dense
        .transport
        .windows(2)
        .map(|w| 0.5 * (w[1].tau - w[0].tau) * (w[0].mean_velocity + w[1].mean_velocity))
        .sum();
    let quadrature = dense.distance().unwrap();
    assert_rel(quadrature, trapezoid, 1e-6, "x'(τ_end)");
    // Every output's distance is the running integral: increasing, as ū > 0.
    assert!(dense.transport.windows(2).all(|w| w[1].distance > w[0].distance));

    s.time.output_count = Some(5);
    let plain = simulate(&s).unwrap();
    assert_rel(plain.distance().unwrap(), quadrature, 1e-6, "x' with 5 outputs");
    s.physics.slip_velocity = 0.75;
    let slipping = simulate(&s).unwrap();
    for (a, b) in plain.transport.iter().zip(&slipping.transport) {
        // The quadrature's error test sees the larger ū, so the steps differ a little, and the
        // two states agree to the tolerances: ū, an average over the cells, to a tenth of rtol.
        assert_rel(b.mean_velocity, a.mean_velocity + 0.75, 0.1 * s.solver.rtol, "ū with slip");
        let shift = b.distance.unwrap() - a.distance.unwrap();
        assert!((shift - 0.75 * a.tau).abs() <= 1e-6 * b.distance.unwrap(), "distance shift {shift} at τ = {}", a.tau);
    }
    s.output.transport = false;
    let off = simulate(&s).unwrap();
    assert!(off.transport.is_empty() && off.distance().is_none());
    assert_eq!(TransportSummary::new(&off).distance, None);
}
