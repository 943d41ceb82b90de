//! Calibration end to end: synthetic data made by the library at known parameters, with
//! seeded Gaussian noise, fitted back.

mod common;

use grainsort::fit::{fit, CentroidPoint, DataSet, FitOptions, FitProblem, Measurements, ProfilePoint, TimeUnit};
use grainsort::{simulate, Parameter, Scene};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// A small, quick scene: 40 cells at 25°, the docs/model.md defaults otherwise.
fn truth() -> Scene {
    let mut s = Scene::default();
    s.grid.cells = 40;
    s.time.end = Some(3000.0);
    s.solver.rtol = 1e-8;
    s.solver.atol = 1e-11;
    s
}

const SIGMA_C: f64 = 0.005;
const SIGMA_Z: f64 = 0.002;

/// Profiles of c_A and c_B at every fourth cell centre at four times, and centroids at ten,
/// from the truth with noise of the given seed.
fn data(seed: u64) -> Vec<DataSet> {
    data_of(&truth(), seed)
}

fn data_of(truth: &Scene, seed: u64) -> Vec<DataSet> {
    let mut s = truth.clone();
    let profile_times = [300.0, 600.0, 1500.0, 3000.0];
    let centroid_times: Vec<f64> = (1..=10).map(|k| 300.0 * k as f64).collect();
    s.time.outputs = Some(centroid_times.clone());
    s.time.output_count = None;
    let sol = simulate(&s).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let (nc, nz) = (Normal::new(0.0, SIGMA_C).unwrap(), Normal::new(0.0, SIGMA_Z).unwrap());
    let row = |tau: f64| sol.tau.iter().position(|&t| t == tau).unwrap();
    let mut profiles = Vec::new();
    for &tau in &profile_times {
        let k = row(tau);
        for i in (1..sol.z.len()).step_by(4) {
            profiles.push(ProfilePoint {
                time: tau,
                z: sol.z[i],
                c_a: sol.c_a[[k, i]] + nc.sample(&mut rng),
                c_b: Some(sol.c_b[[k, i]] + nc.sample(&mut rng)),
                sigma: Some(SIGMA_C),
            });
        }
    }
    let centroids = centroid_times
        .iter()
        .map(|&tau| {
            let c = sol.centroids[row(tau)];
            CentroidPoint {
                time: tau,
                z_a: c.z_a + nz.sample(&mut rng),
                z_b: c.z_b + nz.sample(&mut rng),
                sigma: Some(SIGMA_Z),
            }
        })
        .collect();
    vec![
        DataSet { name: "profiles".into(), time_unit: TimeUnit::Tau, measurements: Measurements::Profiles(profiles) },
        DataSet {
            name: "centroids".into(),
            time_unit: TimeUnit::Tau,
            measurements: Measurements::Centroids(centroids),
        },
    ]
}

/// The fit starts away from the truth: α = 1.4 and h/r_AB = 7 against 1 and 10.
fn problem(data: Vec<DataSet>) -> FitProblem {
    let mut scene = truth();
    scene.physics.alpha = 1.4;
    scene.physics.depth_ratio = 7.0;
    FitProblem { scene, data, free: vec![Parameter::Alpha, Parameter::DepthRatio] }
}

#[test]
fn the_fit_recovers_the_truth_within_three_standard_errors() {
    let r = fit(&problem(data(1)), &FitOptions::default()).unwrap();
    assert!(r.converged(), "{:?}", r.warnings);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.data_points, 4 * 10 * 2 + 10 * 2);
    for (e, truth) in r.params.iter().zip([1.0, 10.0]) {
        let se = e.std_error.unwrap();
        assert!((e.estimate - truth).abs() < 3.0 * se, "{e:?}");
        assert!(se < 0.02 * truth, "the data pin it down: {e:?}");
        let [lo, hi] = e.ci95;
        assert!((hi - lo - 2.0 * 1.96 * se).abs() < 1e-12 * hi.abs());
    }
    // With the noise given, χ² per degree of freedom is about 1 (its spread is √(2/98) ≈ 0.14).
    assert!((r.chi2_reduced - 1.0).abs() < 0.45, "{}", r.chi2_reduced);
    // The model at the data is the run of the fitted scene, evaluated independently.
    let mut s = r.scene.clone();
    s.time.outputs = Some(vec![300.0, 600.0, 1500.0]);
    s.time.output_count = None;
    let sol = simulate(&s).unwrap();
    let Measurements::Profiles(points) = &data(1)[0].measurements else { unreachable!() };
    let k = sol.tau.iter().position(|&t| t == points[0].time).unwrap();
    let i = sol.z.iter().position(|&z| z == points[0].z).unwrap();
    assert!((r.fitted[0][0] - sol.c_a[[k, i]]).abs() < 1e-6, "{} against {}", r.fitted[0][0], sol.c_a[[k, i]]);
}

/// Over 20 noise seeds, the standard errors the fit reports are the spread of its estimates.
#[test]
fn standard_errors_match_the_spread_of_the_estimates_over_noise_seeds() {
    let seeds = 20;
    let results: Vec<_> =
        (0..seeds).map(|seed| fit(&problem(data(100 + seed)), &FitOptions::default()).unwrap()).collect();
    for j in 0..2 {
        let estimates: Vec<f64> = results.iter().map(|r| r.params[j].estimate).collect();
        let mean = estimates.iter().sum::<f64>() / seeds as f64;
        let spread = (estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (seeds - 1) as f64).sqrt();
        let se = results.iter().map(|r| r.params[j].std_error.unwrap()).sum::<f64>() / seeds as f64;
        let ratio = se / spread;
        eprintln!(
            "{:?}: mean {mean}, spread {spread:.4e}, mean std error {se:.4e}, ratio {ratio:.3}",
            results[0].params[j].param
        );
        assert!(
            (0.7..=1.3).contains(&ratio),
            "{:?}: std error {se:.3e} against spread {spread:.3e}",
            results[0].params[j].param
        );
    }
}

/// Data without sigma: the noise is estimated from the residuals, close to the true σ, and said so.
#[test]
fn without_sigma_the_noise_is_estimated_from_the_residuals() {
    let mut sets = data(7);
    for set in &mut sets {
        match &mut set.measurements {
            Measurements::Profiles(p) => p.iter_mut().for_each(|p| p.sigma = None),
            Measurements::Centroids(p) => p.iter_mut().for_each(|p| p.sigma = None),
        }
    }
    let r = fit(&problem(sets), &FitOptions::default()).unwrap();
    assert!(r.converged());
    let (c, z) = (r.noise[0].sigma.unwrap(), r.noise[1].sigma.unwrap());
    assert!(r.noise.iter().all(|n| n.estimated));
    // 80 and 20 values: σ estimates within about 3/√(2n) of the truth.
    assert!((c / SIGMA_C - 1.0).abs() < 0.25 && (z / SIGMA_Z - 1.0).abs() < 0.5, "{c} {z}");
    assert_eq!(r.warnings.iter().filter(|w| matches!(w, grainsort::fit::FitWarning::NoiseEstimated { .. })).count(), 2);
    for (e, truth) in r.params.iter().zip([1.0, 10.0]) {
        assert!((e.estimate - truth).abs() < 3.0 * e.std_error.unwrap(), "{e:?}");
    }
}

/// Data made on the upper bound of c_M: the unconstrained optimum lies past it for this seed,
/// and the fit stops on the bound and says so.
#[test]
fn an_optimum_past_a_bound_is_reported_on_the_bound() {
    let at_bound = |seed| {
        let mut s = truth();
        s.physics.max_concentration = 0.7405;
        let mut sets = data_of(&s, seed);
        sets.truncate(1);
        let mut scene = truth();
        scene.physics.max_concentration = 0.7;
        let problem = FitProblem { scene, data: sets, free: vec![Parameter::MaxConcentration, Parameter::DepthRatio] };
        fit(&problem, &FitOptions::default()).unwrap()
    };
    let r =
        (1..10).map(at_bound).find(|r| r.params[0].on_bound.is_some()).expect("a seed with its optimum past the bound");
    assert_eq!(r.params[0].estimate, 0.7405);
    assert_eq!(r.params[0].on_bound, Some(grainsort::fit::Side::Upper));
    assert!(r.warnings.iter().any(|w| matches!(w, grainsort::fit::FitWarning::OnBound { .. })), "{:?}", r.warnings);
    assert!(r.params[1].on_bound.is_none());
}

/// α and e enter G together: profiles alone do not tell them apart, and the fit says so.
#[test]
fn parameters_the_data_cannot_separate_are_warned_about() {
    let mut sets = data(1);
    sets.truncate(1);
    let mut scene = truth();
    scene.physics.alpha = 1.2;
    let problem = FitProblem { scene, data: sets, free: vec![Parameter::Alpha, Parameter::Restitution] };
    let r = fit(&problem, &FitOptions::default()).unwrap();
    let c = r.correlation[0][1].unwrap();
    assert!(c < -0.99, "{c}");
    assert!(
        r.warnings
            .iter()
            .any(|w| matches!(w, grainsort::fit::FitWarning::Correlated { correlation, .. } if *correlation == c)),
        "{:?}",
        r.warnings
    );
    for (e, truth) in r.params.iter().zip([1.0, 0.65]) {
        assert!((e.estimate - truth).abs() < 3.0 * e.std_error.unwrap(), "{e:?}");
    }
}

/// With [grains], the layer depth h is fitted through h/r_AB: data made at h = 0.055 m
/// (h/r_AB = 10, docs/model.md §10) fitted from 0.04 m. u₀' cannot be free.
#[test]
fn a_field_of_the_grains_is_fitted_through_its_ratios() {
    let mut truth = truth();
    truth.physics.grains = Some(common::check_grains());
    let mut scene = truth.clone();
    Parameter::Depth.set(&mut scene.physics, 0.04);
    let problem = FitProblem { scene, data: data_of(&truth, 3), free: vec![Parameter::Depth, Parameter::Alpha] };
    let r = fit(&problem, &FitOptions::default()).unwrap();
    assert!(r.converged(), "{:?}", r.warnings);
    for (e, truth) in r.params.iter().zip([0.055, 1.0]) {
        let se = e.std_error.unwrap();
        assert!((e.estimate - truth).abs() < 3.0 * se && se < 0.02 * truth, "{e:?}");
    }
    assert_eq!(Parameter::Depth.value(&r.scene.physics), r.params[0].estimate);
    let slip = FitProblem { free: vec![Parameter::SlipVelocity], ..problem };
    assert!(fit(&slip, &FitOptions::default()).unwrap_err().to_string().contains("slip_velocity"));
    let plain = FitProblem { scene: self::truth(), data: data(3), free: vec![Parameter::DiameterA] };
    assert!(fit(&plain, &FitOptions::default()).unwrap_err().to_string().contains("grains.diameter_a"));
}
