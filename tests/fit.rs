//! Calibration end to end: synthetic data made by the library at known parameters, with
//! seeded Gaussian noise, fitted back.

mod common;

use grainsort::fit::{
    fit, CentroidPoint, DataSet, FitOptions, FitProblem, FitStatus, FitWarning, Measurements, ProfilePoint, TimeUnit,
};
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
    let r = fit(&problem(data(1)), &FitOptions::default(), None).unwrap();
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
        (0..seeds).map(|seed| fit(&problem(data(100 + seed)), &FitOptions::default(), None).unwrap()).collect();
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
    let r = fit(&problem(sets), &FitOptions::default(), None).unwrap();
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
        fit(&problem, &FitOptions::default(), None).unwrap()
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
    let r = fit(&problem, &FitOptions::default(), None).unwrap();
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
    let r = fit(&problem, &FitOptions::default(), None).unwrap();
    assert!(r.converged(), "{:?}", r.warnings);
    for (e, truth) in r.params.iter().zip([0.055, 1.0]) {
        let se = e.std_error.unwrap();
        assert!((e.estimate - truth).abs() < 3.0 * se && se < 0.02 * truth, "{e:?}");
    }
    assert_eq!(Parameter::Depth.value(&r.scene.physics), r.params[0].estimate);
    let slip = FitProblem { free: vec![Parameter::SlipVelocity], ..problem };
    assert!(fit(&slip, &FitOptions::default(), None).unwrap_err().to_string().contains("slip_velocity"));
    let plain = FitProblem { scene: self::truth(), data: data(3), free: vec![Parameter::DiameterA] };
    assert!(fit(&plain, &FitOptions::default(), None).unwrap_err().to_string().contains("grains.diameter_a"));
}

/// The data sets with their times in seconds, t = τ·√(r_AB/g) at `scale`.
fn in_seconds(sets: Vec<DataSet>, scale: f64) -> Vec<DataSet> {
    sets.into_iter()
        .map(|mut set| {
            set.time_unit = TimeUnit::Seconds;
            match &mut set.measurements {
                Measurements::Profiles(p) => p.iter_mut().for_each(|p| p.time *= scale),
                Measurements::Centroids(p) => p.iter_mut().for_each(|p| p.time *= scale),
            }
            set
        })
        .collect()
}

/// Issue 22, item 3: data in seconds from d_A = 6 mm, fitted with d_A free from 5.7 and
/// 6.5 mm, either side of the truth. τ = t/√(r_AB/g) moves with d_A; converted once at the
/// start, the estimate followed the start (0.005995 ± 7.0e-7 and 0.006006 ± 7.1e-7, both
/// intervals excluding 0.006). Converted at every evaluation, both starts find one optimum,
/// whose interval holds the truth.
#[test]
fn data_in_seconds_with_a_free_diameter_give_one_estimate_from_either_side() {
    let mut truth = truth();
    truth.physics.grains = Some(common::check_grains());
    let scale = common::check_grains().time_scale();
    let data = in_seconds(data_of(&truth, 5), scale);
    let from = |d_a: f64| {
        let mut scene = truth.clone();
        // No horizon in τ: where the data end in τ depends on d_A.
        scene.time.end = None;
        Parameter::DiameterA.set(&mut scene.physics, d_a);
        let problem = FitProblem { scene, data: data.clone(), free: vec![Parameter::DiameterA, Parameter::Alpha] };
        fit(&problem, &FitOptions::default(), None).unwrap()
    };
    let (low, high) = (from(0.0057), from(0.0065));
    for r in [&low, &high] {
        assert!(r.converged(), "{:?}", r.warnings);
        for (e, truth) in r.params.iter().zip([0.006, 1.0]) {
            let [lo, hi] = e.ci95;
            eprintln!("{} from {}: {} ± {:.2e}", e.param, e.start, e.estimate, e.std_error.unwrap());
            assert!(lo < truth && truth < hi, "{e:?}");
        }
    }
    for (a, b) in low.params.iter().zip(&high.params) {
        let se = a.std_error.unwrap();
        assert!((a.estimate - b.estimate).abs() < 0.01 * se, "{a:?} against {b:?}");
    }
}

/// Issue 22, item 4: c_M does not move the centroids of the dry model (uniform c cancels
/// from them; its sensitivity is −2e-12, rounding): it jumped to its bound 0.490001, std error
/// 6.75e12, "converged". Now it is left at its start, unbounded, and the fit says it is not
/// identifiable, while α, which the centroids do see, is fitted beside it.
#[test]
fn a_parameter_the_data_cannot_see_is_left_at_its_start_and_not_converged() {
    let mut sets = data(11);
    sets.remove(0);
    let problem = |free| FitProblem { scene: truth(), data: sets.clone(), free };
    let r = fit(&problem(vec![Parameter::MaxConcentration, Parameter::Alpha]), &FitOptions::default(), None).unwrap();
    let (c_m, alpha) = (&r.params[0], &r.params[1]);
    assert!(!c_m.identifiable && c_m.visibility < 1.0, "{c_m:?}");
    assert_eq!(c_m.estimate, c_m.start);
    assert_eq!((c_m.std_error, c_m.ci95), (None, [f64::NEG_INFINITY, f64::INFINITY]));
    assert_eq!(r.status, FitStatus::NotIdentifiable);
    assert!(!r.converged());
    assert!(
        r.warnings.iter().any(|w| matches!(w, FitWarning::NotIdentifiable { param: Parameter::MaxConcentration, .. })),
        "{:?}",
        r.warnings
    );
    assert!(alpha.identifiable && alpha.visibility > 10.0, "{alpha:?}");
    assert!((alpha.estimate - 1.0).abs() < 3.0 * alpha.std_error.unwrap(), "{alpha:?}");
    assert_eq!(r.correlation[0], [None, None]);
    assert_eq!(r.correlation[1], [None, Some(1.0)]);
    assert!(r.chi2_reduced.is_finite());
    // The record says so: null ends, null correlations, the status.
    let record = grainsort::output::fit_record(&r);
    assert_eq!(record["params"]["max_concentration"]["ci95"], serde_json::json!([null, null]));
    assert_eq!(record["params"]["max_concentration"]["identifiable"], false);
    assert_eq!(record["status"], "not-identifiable");
    assert_eq!(record["converged"], false);

    // Data only at τ = 0 see nothing of α: it moved from 1.3 to 0.869 on rounding, "converged".
    let at_zero = vec![DataSet {
        name: "initial".into(),
        time_unit: TimeUnit::Tau,
        measurements: Measurements::Centroids(
            (0..5)
                .map(|k| CentroidPoint { time: 0.0, z_a: 0.5 + 1e-3 * k as f64, z_b: 0.5, sigma: Some(0.002) })
                .collect(),
        ),
    }];
    let mut scene = truth();
    scene.physics.alpha = 1.3;
    let problem = FitProblem { scene, data: at_zero, free: vec![Parameter::Alpha] };
    let r = fit(&problem, &FitOptions::default(), None).unwrap();
    assert_eq!((r.params[0].estimate, r.params[0].identifiable, r.status), (1.3, false, FitStatus::NotIdentifiable));
    // Without sigma, the noise of data that fit nothing is their residuals' rms, with every
    // degree of freedom: z_A − ½ = 0, 1, …, 4 ‰ and z_B − ½ = 0 give √(3·10⁻⁶).
    let mut blind = problem.clone();
    let Measurements::Centroids(points) = &mut blind.data[0].measurements else { unreachable!() };
    points.iter_mut().for_each(|p| p.sigma = None);
    let r = fit(&blind, &FitOptions::default(), None).unwrap();
    let sigma = r.noise[0].sigma.unwrap();
    assert!((sigma / 3e-6f64.sqrt() - 1.0).abs() < 1e-9, "{sigma}");
    assert!((r.chi2_reduced - 1.0).abs() < 1e-9, "{}", r.chi2_reduced);
}

/// Issue 22, item 5: sigma = 1e-160 gave the start back with std error 0 and χ²_reduced null,
/// "converged"; c_A = −5 gave α = 332 ± 9.9e9. Values outside what a noise or a model can give
/// are refused by row and column, as is a time the integrators cannot step to (item 12: τ =
/// 1e-200 was refused as `time.outputs`, a value not in the file) and more distinct times than
/// the runs can hold.
#[test]
fn values_no_model_or_noise_can_give_are_refused_by_row_and_column() {
    let scene = truth();
    let point = ProfilePoint { time: 300.0, z: 0.5, c_a: 0.2, c_b: None, sigma: Some(0.01) };
    let check = |points: Vec<ProfilePoint>| {
        DataSet { name: "d.csv".into(), time_unit: TimeUnit::Tau, measurements: Measurements::Profiles(points) }
            .check(&scene)
    };
    let refused = |points: Vec<ProfilePoint>| check(points).unwrap_err();
    check(vec![point, ProfilePoint { c_a: -0.2, ..point }, ProfilePoint { c_a: 0.98, ..point }]).unwrap();
    let e = refused(vec![point, ProfilePoint { sigma: Some(1e-160), ..point }]);
    assert_eq!((e.row, e.column), (1, "sigma"), "{e}");
    assert!(e.message.contains("1e-15"), "{e}");
    assert_eq!(refused(vec![ProfilePoint { sigma: Some(2.0), ..point }]).column, "sigma");
    let e = refused(vec![point, ProfilePoint { c_a: -5.0, sigma: Some(0.01), ..point }]);
    assert_eq!((e.row, e.column), (1, "c_a"), "{e}");
    // The margin follows the noise: 6σ beyond [0, 0.7405].
    check(vec![ProfilePoint { c_a: -0.5, sigma: Some(0.1), ..point }]).unwrap();
    assert_eq!(refused(vec![ProfilePoint { c_b: Some(1.5), ..point }]).column, "c_b");
    let e = refused(vec![point, ProfilePoint { time: 1e-200, ..point }]);
    assert_eq!((e.row, e.column), (1, "tau"), "{e}");
    assert!(e.message.contains("1e-140"), "{e}");
    // 40 cells hold 250 000 output times (τ = 0 and the end besides).
    let many: Vec<ProfilePoint> = (1..=250_000).map(|k| ProfilePoint { time: k as f64 * 1e-3, ..point }).collect();
    let e = refused(many);
    assert_eq!((e.row, e.column), (249_998, "tau"), "{e}");
    // Rows are held with their Jacobian rows: at most 10⁶ over all the data.
    let row = CentroidPoint { time: 300.0, z_a: 0.6, z_b: 0.4, sigma: None };
    let rows = |n: usize, name: &str| DataSet {
        name: name.into(),
        time_unit: TimeUnit::Tau,
        measurements: Measurements::Centroids(vec![row; n]),
    };
    let e = grainsort::fit::check_data(&[rows(600_000, "a.csv"), rows(400_001, "b.csv")], &scene).unwrap_err();
    assert_eq!((e.name.as_str(), e.row), ("b.csv", 400_000), "{e}");
    grainsort::fit::check_data(&[rows(600_000, "a.csv"), rows(400_000, "b.csv")], &scene).unwrap();
    // The last time ends the runs: no earlier than the first step asked for.
    let mut stepped = truth();
    stepped.solver.initial_step = Some(500.0);
    let set =
        DataSet { name: "d.csv".into(), time_unit: TimeUnit::Tau, measurements: Measurements::Profiles(vec![point]) };
    let e = set.check(&stepped).unwrap_err();
    assert!(e.message.contains("solver.initial_step"), "{e}");
}

/// Issue 22, item 6: every scene the fit writes is one the next command reads as it is:
/// with [grains], not the default ratios beside it, and no nulls (Python's `None`).
#[test]
fn the_fitted_scene_of_a_grains_scene_reads_back_as_it_is() {
    let mut truth = truth();
    truth.physics.grains = Some(common::check_grains());
    let problem = FitProblem { scene: truth.clone(), data: data_of(&truth, 4), free: vec![Parameter::Alpha] };
    let r = fit(&problem, &FitOptions::default(), None).unwrap();
    let toml = toml::to_string(&r.scene).unwrap();
    assert!(!toml.contains("size_ratio") && toml.contains("[grains]"), "{toml}");
    let again = Scene::from_toml(&toml, &[]).unwrap();
    assert_eq!(again.physics.with_grains(), r.scene.physics.with_grains());
    let record = grainsort::output::fit_record(&r);
    let from_json: Scene = serde_json::from_value(record["scene"].clone()).unwrap();
    from_json.validate().unwrap();
    assert_eq!(from_json, again);
}
