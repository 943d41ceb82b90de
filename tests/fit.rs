//! Calibration end to end: synthetic data made by the library at known parameters, with
//! seeded Gaussian noise, fitted back.

use grainsort::fit::{fit, CentroidPoint, DataSet, FitOptions, FitProblem, Measurements, ProfilePoint};
use grainsort::{simulate, Parameter, Scene};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// A small, quick scene: 40 cells at 25°, the docs/model.md defaults otherwise.
fn truth() -> Scene {
    let mut s = Scene::default();
    s.grid.cells = 40;
    s.time.end = 3000.0;
    s.solver.rtol = 1e-8;
    s.solver.atol = 1e-11;
    s
}

const SIGMA_C: f64 = 0.005;
const SIGMA_Z: f64 = 0.002;

/// Profiles of c_A and c_B at every fourth cell centre at four times, and centroids at ten,
/// from the truth with noise of the given seed.
fn data(seed: u64) -> Vec<DataSet> {
    let mut s = truth();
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
                tau,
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
                tau,
                z_a: c.z_a + nz.sample(&mut rng),
                z_b: c.z_b + nz.sample(&mut rng),
                sigma: Some(SIGMA_Z),
            }
        })
        .collect();
    vec![
        DataSet { name: "profiles".into(), measurements: Measurements::Profiles(profiles) },
        DataSet { name: "centroids".into(), measurements: Measurements::Centroids(centroids) },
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
    let start = std::time::Instant::now();
    let r = fit(&problem(data(1)), &FitOptions::default()).unwrap();
    eprintln!(
        "{:?} {} it {} ev {:?} {:?} {:.3}s",
        r.params,
        r.iterations,
        r.evaluations,
        r.correlation,
        r.warnings,
        start.elapsed().as_secs_f64()
    );
    assert!(r.converged);
    for (e, truth) in r.params.iter().zip([1.0, 10.0]) {
        let se = e.std_error.unwrap();
        assert!((e.estimate - truth).abs() < 3.0 * se, "{e:?}");
    }
    assert!((r.chi2_reduced - 1.0).abs() < 0.5, "{}", r.chi2_reduced);
}
