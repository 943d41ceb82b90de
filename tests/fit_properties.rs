//! Property tests of the fit (issue 22): random free sets, random synthetic data with noise
//! over many decades of σ, given or estimated, in τ or in seconds, and parameters the data
//! cannot see. No panic; every result finite or explicitly not identifiable; no "converged"
//! for a parameter the data cannot see; and, over seeded noise, 95 % intervals that hold the
//! truth in 95 % of the cases.

mod common;

use grainsort::fit::{
    fit, fittable, CentroidPoint, DataSet, FitError, FitOptions, FitProblem, FitStatus, Measurements, ProfilePoint,
    TimeUnit,
};
use grainsort::model::Model;
use grainsort::{simulate, Error, Parameter, Scene};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::cell::RefCell;
use std::time::Instant;

/// What the data measure.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Profiles,
    Centroids,
    Both,
    /// Centroids of the dry model at τ = 0 alone: the uniform start, z_A = z_B = ½ whatever the
    /// parameters. No parameter is identifiable.
    InitialCentroids,
}

/// One random fit.
#[derive(Debug, Clone)]
struct Case {
    truth: Scene,
    kind: Kind,
    /// Distinct output times, as fractions of the horizon.
    times: Vec<f64>,
    free: Vec<Parameter>,
    /// The start of each free parameter, as a factor of its true value.
    start: Vec<f64>,
    sigma: f64,
    sigma_given: bool,
    seconds: bool,
    seed: u64,
}

fn case() -> impl Strategy<Value = Case> {
    (
        (any::<bool>(), 20.0..32.0f64, 1.05..1.4f64, 0.6..1.6f64, 6.0..14.0f64, any::<bool>(), 10usize..24),
        (
            prop_oneof![Just(Kind::Profiles), Just(Kind::Centroids), Just(Kind::Both), Just(Kind::InitialCentroids)],
            proptest::collection::vec(0.05..1.0f64, 2..6),
            proptest::sample::subsequence(fittable().collect::<Vec<_>>(), 1..=3),
            proptest::collection::vec(0.8..1.25f64, 3),
        ),
        (-15.0..-0.5f64, any::<bool>(), any::<bool>(), any::<u64>(), any::<bool>()),
    )
        .prop_map(
            |(
                (wet, slope, size, alpha, depth, grains, cells),
                (kind, times, free, start),
                (log_sigma, sigma_given, seconds, seed, blind_c_m),
            )| {
                let mut truth = Scene::default();
                let p = &mut truth.physics;
                p.model = if wet { Model::Wet } else { Model::Dry };
                (p.slope_deg, p.size_ratio, p.alpha, p.depth_ratio) = (slope, size, alpha, depth);
                if grains {
                    p.grains = Some(common::check_grains());
                }
                truth.grid.cells = cells;
                truth.solver.rtol = 1e-8;
                truth.solver.atol = 1e-11;
                let kind = if wet && kind == Kind::InitialCentroids { Kind::Centroids } else { kind };
                // The free parameters this scene allows: the ratios or the grains' fields.
                let mut free: Vec<Parameter> = free
                    .into_iter()
                    .map(|p| match (p.of_grains(), grains) {
                        (true, false) => Parameter::Alpha,
                        (false, true)
                            if [Parameter::SizeRatio, Parameter::MassRatio, Parameter::DepthRatio].contains(&p) =>
                        {
                            Parameter::DiameterA
                        }
                        _ => p,
                    })
                    .collect();
                // c_M does not move the dry model's centroids: a parameter the data cannot see.
                if blind_c_m && !wet && kind == Kind::Centroids {
                    free.push(Parameter::MaxConcentration);
                }
                free.sort();
                free.dedup();
                let mut times = times;
                times.sort_by(f64::total_cmp);
                times.dedup();
                Case {
                    truth,
                    kind,
                    times,
                    start: start.into_iter().cycle().take(free.len()).collect(),
                    free,
                    sigma: 10f64.powf(log_sigma),
                    sigma_given,
                    seconds: seconds && grains,
                    seed,
                }
            },
        )
}

impl Case {
    /// Parameters the data cannot see whatever the noise.
    fn blind(&self, p: Parameter) -> bool {
        self.kind == Kind::InitialCentroids
            || (p == Parameter::MaxConcentration
                && self.truth.physics.model == Model::Dry
                && self.kind == Kind::Centroids)
    }

    /// The truth's horizon: two sorting times, at most the steady state's.
    fn horizon(&self) -> f64 {
        2.0 * self.truth.evolution_time()
    }
}

/// Synthetic data of `truth` at `times` (τ), Gaussian noise σ from `seed`.
fn synthetic(truth: &Scene, kind: Kind, times: &[f64], sigma: f64, sigma_given: bool, seed: u64) -> Vec<DataSet> {
    let mut s = truth.clone();
    s.time.end = times.last().copied();
    s.time.outputs = Some(times.to_vec());
    s.time.output_count = None;
    let sol = simulate(&s).expect("the truth runs");
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut noisy = |v: f64| v + noise.sample(&mut rng);
    let row = |tau: f64| sol.tau.iter().position(|&t| t == tau).expect("an output at each time");
    let given = sigma_given.then_some(sigma);
    let mut sets = Vec::new();
    if matches!(kind, Kind::Profiles | Kind::Both) {
        let mut points = Vec::new();
        for &tau in times {
            let k = row(tau);
            for i in (0..sol.z.len()).step_by(3) {
                points.push(ProfilePoint {
                    time: tau,
                    z: sol.z[i],
                    c_a: noisy(sol.c_a[[k, i]]),
                    c_b: Some(noisy(sol.c_b[[k, i]])),
                    sigma: given,
                });
            }
        }
        sets.push(DataSet {
            name: "profiles".into(),
            time_unit: TimeUnit::Tau,
            measurements: Measurements::Profiles(points),
        });
    }
    if matches!(kind, Kind::Centroids | Kind::Both | Kind::InitialCentroids) {
        let at: Vec<f64> = if kind == Kind::InitialCentroids { vec![0.0; 6] } else { times.to_vec() };
        let points = at
            .iter()
            .map(|&tau| {
                let c = sol.centroids[row(tau)];
                CentroidPoint { time: tau, z_a: noisy(c.z_a), z_b: noisy(c.z_b), sigma: given }
            })
            .collect();
        sets.push(DataSet {
            name: "centroids".into(),
            time_unit: TimeUnit::Tau,
            measurements: Measurements::Centroids(points),
        });
    }
    sets
}

/// The data sets with their times in seconds, t = τ·√(r_AB/g) of the truth.
fn in_seconds(sets: &mut [DataSet], truth: &Scene) {
    let scale = truth.physics.grains.expect("grains").time_scale();
    for set in sets {
        set.time_unit = TimeUnit::Seconds;
        match &mut set.measurements {
            Measurements::Profiles(p) => p.iter_mut().for_each(|p| p.time *= scale),
            Measurements::Centroids(p) => p.iter_mut().for_each(|p| p.time *= scale),
        }
    }
}

/// The problem of a case: its data, and the truth with the free parameters at their starts
/// and no horizon in τ (where data in seconds end in τ depends on the diameters).
fn problem(case: &Case) -> FitProblem {
    let horizon = case.horizon();
    let times: Vec<f64> = case.times.iter().map(|f| f * horizon).collect();
    let mut data = synthetic(&case.truth, case.kind, &times, case.sigma, case.sigma_given, case.seed);
    if case.seconds {
        in_seconds(&mut data, &case.truth);
    }
    let mut scene = case.truth.clone();
    scene.time.end = None;
    for (p, f) in case.free.iter().zip(&case.start) {
        let v = p.value(&scene.physics) * f;
        // A start inside the valid range: c_M and e near their upper ends.
        let v = match *p {
            Parameter::MaxConcentration => v.clamp(0.5, 0.74),
            Parameter::Restitution => v.min(0.95),
            Parameter::MeanX => 0.05 * (f - 1.0),
            _ => v,
        };
        p.set(&mut scene.physics, v);
    }
    FitProblem { scene, data, free: case.free.clone() }
}

#[derive(Default, Debug)]
struct Tally {
    converged: usize,
    not_identifiable: usize,
    not_converged: usize,
    refused: usize,
    failed: usize,
    blind_cases: usize,
}

/// Random fits end in a result whose every figure is finite or explicitly not identifiable,
/// never "converged" with a parameter the data cannot see; or in a refusal of the data (a
/// noisy centroid outside the domain, fewer values than free parameters) or a typed failure of
/// the model at the start.
#[test]
fn random_fits_end_cleanly_and_never_converge_on_what_the_data_cannot_see() {
    let started = Instant::now();
    let tally = RefCell::new(Tally::default());
    common::runner(CASES, 20261222)
        .run(&case(), |case| {
            let check = |ok: bool, what: String| if ok { Ok(()) } else { Err(TestCaseError::fail(what)) };
            let problem = problem(&case);
            let r = match fit(&problem, &FitOptions::default(), None) {
                Ok(r) => r,
                Err(FitError::Data(e)) => {
                    check(e.message.contains("outside the domain"), format!("{e}"))?;
                    tally.borrow_mut().refused += 1;
                    return Ok(());
                }
                Err(FitError::Free(e)) if e.contains("need more than") => {
                    tally.borrow_mut().refused += 1;
                    return Ok(());
                }
                Err(FitError::Run(Error::Solver { .. })) => {
                    tally.borrow_mut().failed += 1;
                    return Ok(());
                }
                Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
            };
            let mut t = tally.borrow_mut();
            match r.status {
                FitStatus::Converged => t.converged += 1,
                FitStatus::NotIdentifiable => t.not_identifiable += 1,
                FitStatus::NotConverged => t.not_converged += 1,
            }
            check(r.chi2_reduced.is_finite() && r.residual_rms.is_finite(), format!("χ² {}", r.chi2_reduced))?;
            let blind = case.free.iter().any(|&p| case.blind(p));
            t.blind_cases += blind as usize;
            check(!(blind && r.converged()), format!("converged on a blind parameter: {:?}", r.params))?;
            check(r.converged() == (r.status == FitStatus::Converged), "converged() and status".into())?;
            for (j, e) in r.params.iter().enumerate() {
                let [lo, hi] = e.ci95;
                if e.identifiable {
                    let se = e.std_error.unwrap_or(f64::NAN);
                    check(se.is_finite() && se > 0.0 && lo.is_finite() && hi.is_finite(), format!("{e:?}"))?;
                    check(e.visibility >= 1.0 && !case.blind(e.param), format!("identifiable: {e:?}"))?;
                } else {
                    check(e.estimate == e.start && e.std_error.is_none(), format!("{e:?}"))?;
                    check(lo == f64::NEG_INFINITY && hi == f64::INFINITY, format!("{e:?}"))?;
                    check(r.status != FitStatus::Converged, format!("converged with {e:?}"))?;
                }
                for (k, c) in r.correlation[j].iter().enumerate() {
                    let both = e.identifiable && r.params[k].identifiable;
                    check(
                        c.is_some() == both && c.is_none_or(|c| c.abs() <= 1.0 + 1e-9),
                        format!("{:?}", r.correlation),
                    )?;
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    let t = tally.into_inner();
    eprintln!("{CASES} random fits in {:.1} s: {t:?}", started.elapsed().as_secs_f64());
    // Most cases fit something; the blind ones were drawn.
    assert!(t.converged + t.not_identifiable >= CASES as usize / 2, "{t:?}");
    assert!(t.blind_cases >= 10 && t.not_identifiable >= t.blind_cases, "{t:?}");
}

/// Cases of [`random_fits_end_cleanly_and_never_converge_on_what_the_data_cannot_see`].
const CASES: u32 = 300;

/// Over seeded noise, the 95 % intervals of four kinds of fit hold the truth in 95 % of the
/// cases: the count of intervals excluding it may exceed 5 % only by chance (its one-sided
/// 99.9 % bound, 5 % plus 3.1 binomial standard deviations).
#[test]
fn ninety_five_percent_intervals_hold_the_truth_in_ninety_five_percent_of_noisy_cases() {
    let started = Instant::now();
    let mut dry = Scene::default();
    dry.grid.cells = 20;
    dry.solver.rtol = 1e-9;
    dry.solver.atol = 1e-12;
    let mut wet = dry.clone();
    wet.physics.model = Model::Wet;
    wet.physics.slope_deg = 22.0;
    let mut grains = dry.clone();
    grains.physics.grains = Some(common::check_grains());
    let configs = [
        (
            "dry, profiles and centroids, α and h/r_AB",
            dry.clone(),
            Kind::Both,
            vec![Parameter::Alpha, Parameter::DepthRatio],
            false,
        ),
        (
            "dry, profiles, e and r_A/r_B",
            dry,
            Kind::Profiles,
            vec![Parameter::Restitution, Parameter::SizeRatio],
            false,
        ),
        (
            "wet, profiles and centroids, slope and h/r_AB",
            wet,
            Kind::Both,
            vec![Parameter::SlopeDeg, Parameter::DepthRatio],
            false,
        ),
        ("grains, seconds, d_A and α", grains, Kind::Both, vec![Parameter::DiameterA, Parameter::Alpha], true),
    ];
    // FIT_SEEDS=250 measures the coverage on 2000 intervals instead of 480.
    let seeds: u64 = std::env::var("FIT_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    let (mut intervals, mut excluded) = (0usize, 0usize);
    for (name, truth, kind, free, seconds) in configs {
        let mut missed = 0;
        for seed in 0..seeds {
            let case = Case {
                truth: truth.clone(),
                kind,
                // Early times, while the profiles still move: the time scale is seen.
                times: vec![0.01, 0.03, 0.1, 0.3],
                start: vec![1.1, 0.9],
                free: free.clone(),
                sigma: 0.003,
                sigma_given: true,
                seconds,
                seed: 1000 + seed,
            };
            let r = fit(&problem(&case), &FitOptions::default(), None).unwrap();
            assert!(r.converged(), "{name}, seed {seed}: {:?}", r.warnings);
            for e in &r.params {
                let truth = e.param.value(&case.truth.physics);
                intervals += 1;
                let [lo, hi] = e.ci95;
                if !(lo..=hi).contains(&truth) {
                    missed += 1;
                }
            }
        }
        eprintln!("{name}: {missed} of {} intervals exclude the truth", 2 * seeds);
        excluded += missed;
    }
    let n = intervals as f64;
    let bound = 0.05 * n + 3.1 * (0.05 * 0.95 * n).sqrt();
    eprintln!(
        "{excluded} of {intervals} 95 % intervals exclude the truth ({:.1} %; bound {bound:.0}), in {:.1} s",
        100.0 * excluded as f64 / n,
        started.elapsed().as_secs_f64()
    );
    assert!((excluded as f64) <= bound, "{excluded} of {intervals} intervals exclude the truth");
}
