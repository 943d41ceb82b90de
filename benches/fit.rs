//! The cost of a fit: two free parameters (α and h/r_AB) of a 300-cell scene fitted to 100
//! data values (c_A and c_B at 10 heights and 4 times, z_A and z_B at 10 times) made by the
//! library at α = 1, h/r_AB = 10 with seeded noise, from α = 1.4, h/r_AB = 7. Beside it, in the
//! same rounds, a plain run and a run with the two sensitivities of the model scene the fit
//! runs (the data's times as outputs), so the fit's cost reads in model runs. Wall figures are
//! the fastest of the rounds.
//!
//! `cargo bench --bench fit`; figures are recorded in docs/benchmarks/fit.md.

use grainsort::fit::{fit, CentroidPoint, DataSet, FitOptions, FitProblem, Measurements, ProfilePoint, TimeUnit};
use grainsort::{simulate, Mode, Parameter, Run, Scene};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::time::Instant;

const ROUNDS: usize = 10;

fn truth() -> Scene {
    let mut s = Scene::default();
    s.grid.cells = 300;
    s.time.end = Some(3000.0);
    s
}

fn data() -> Vec<DataSet> {
    let mut s = truth();
    let times: Vec<f64> = (1..=10).map(|k| 300.0 * k as f64).collect();
    s.time.outputs = Some(times.clone());
    s.time.output_count = None;
    let sol = simulate(&s).expect("the truth runs");
    let mut rng = StdRng::seed_from_u64(2026);
    let (nc, nz) = (Normal::new(0.0, 0.005).unwrap(), Normal::new(0.0, 0.002).unwrap());
    let row = |tau: f64| sol.tau.iter().position(|&t| t == tau).expect("an output at each datum");
    let mut profiles = Vec::new();
    for tau in [300.0, 600.0, 1500.0, 3000.0] {
        let k = row(tau);
        for i in (15..300).step_by(30) {
            // Heights between cell centres, so that the model is interpolated.
            let z = sol.z[i] + 0.3 * (sol.z[i + 1] - sol.z[i]);
            let at = |c: &grainsort::ndarray::Array2<f64>| 0.7 * c[[k, i]] + 0.3 * c[[k, i + 1]];
            profiles.push(ProfilePoint {
                time: tau,
                z,
                c_a: at(&sol.c_a) + nc.sample(&mut rng),
                c_b: Some(at(&sol.c_b) + nc.sample(&mut rng)),
                sigma: Some(0.005),
            });
        }
    }
    let centroids = times
        .iter()
        .map(|&tau| {
            let c = sol.centroids[row(tau)];
            CentroidPoint {
                time: tau,
                z_a: c.z_a + nz.sample(&mut rng),
                z_b: c.z_b + nz.sample(&mut rng),
                sigma: Some(0.002),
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

fn main() {
    let mut scene = truth();
    scene.physics.alpha = 1.4;
    scene.physics.depth_ratio = 7.0;
    let free = vec![Parameter::Alpha, Parameter::DepthRatio];
    let problem = FitProblem { scene: scene.clone(), data: data(), free: free.clone() };
    // The model scene of the fit at the truth: outputs at the data's times.
    let mut model = truth();
    model.time.outputs = Some((1..10).map(|k| 300.0 * k as f64).collect());
    model.time.output_count = None;
    let (mut best, mut plain, mut sens) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut last = None;
    for _ in 0..ROUNDS {
        let t = Instant::now();
        simulate(&model).expect("the model runs");
        plain = plain.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let outcome = Run::new(&model).mode(Mode::Plain).sensitivities(&free).execute().expect("a valid scene");
        assert!(outcome.sensitivities.is_some(), "the model runs");
        sens = sens.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let r = fit(&problem, &FitOptions::default(), None).expect("the fit runs");
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    let r = last.expect("at least one round");
    println!("| runner | fastest wall time | in plain runs |");
    println!("|---|---|---|");
    println!("| plain run of the model scene | {:.2} ms | 1.00 |", plain * 1e3);
    println!("| run with 2 sensitivities | {:.2} ms | {:.2} |", sens * 1e3, sens / plain);
    println!("| fit, {} data values | {:.1} ms | {:.1} |", r.data_points, best * 1e3, best / plain);
    println!();
    println!(
        "converged: {}, {} iterations, {} runs with sensitivities, χ²_reduced {:.3}",
        r.converged(),
        r.iterations,
        r.evaluations,
        r.chi2_reduced
    );
    for e in &r.params {
        println!(
            "{} = {:.5} ± {:.2e} (start {}), truth {}",
            e.param,
            e.estimate,
            e.std_error.unwrap_or(f64::NAN),
            e.start,
            if e.param == Parameter::Alpha { 1.0 } else { 10.0 }
        );
    }
}
