//! Right-hand side and Jacobian per cell, the banded against the dense solve of I − γJ, the
//! default scene to 99 % progress, and the whole integration's cost per cell and step.
//!
//! `cargo bench --bench kernels`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput};
use grainsort::discretise::FiniteVolume;
use grainsort::solver::band::BandLu;
use grainsort::solver::Configuration;
use grainsort::solver::{BandSink, System};
use grainsort::{simulate, Scene};
use std::hint::black_box;
use std::time::{Duration, Instant};

struct Tridiagonal(Vec<f64>);

impl BandSink for Tridiagonal {
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.0[3 * i + 1 + j - i] = v;
    }
}

fn operator(cells: usize) -> (FiniteVolume, Vec<f64>) {
    let mut scene = Scene::default();
    scene.grid.cells = cells;
    let physics = scene.physics;
    let op = FiniteVolume::new(&physics, &physics.coefficients(), scene.grid().unwrap());
    let x = (0..cells).map(|i| 0.45 * (i as f64 * 0.37).sin()).collect();
    (op, x)
}

fn kernels(c: &mut Criterion) {
    let mut group = c.benchmark_group("per_cell");
    for cells in [200, 20_000] {
        let (op, x) = operator(cells);
        group.throughput(Throughput::Elements(cells as u64));
        let mut dx = vec![0.0; cells];
        group.bench_with_input(BenchmarkId::new("rhs", cells), &cells, |b, _| {
            b.iter(|| op.rhs(0.0, black_box(&x), &mut dx).unwrap())
        });
        let mut jac = Tridiagonal(vec![0.0; 3 * cells + 2]);
        group.bench_with_input(BenchmarkId::new("jacobian", cells), &cells, |b, _| {
            b.iter(|| op.jacobian(0.0, black_box(&x), &mut jac))
        });
    }
    group.finish();
}

struct Dense<'m>(&'m mut nalgebra::DMatrix<f64>);

impl BandSink for Dense<'_> {
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.0[(i, j)] = v;
    }
}

/// Factor and solve I − γJ at N = 2000: grainsort's band LU against nalgebra's dense LU.
fn linear_solve(c: &mut Criterion) {
    let cells = 2000;
    let (op, x) = operator(cells);
    let gamma = 1e3;
    let rhs: Vec<f64> = (0..cells).map(|i| (i as f64 * 0.1).cos()).collect();
    let mut group = c.benchmark_group("linear_solve_2000");
    group.sample_size(10);
    let mut band = BandLu::new(cells, 1, 1);
    op.jacobian(0.0, &x, &mut band.jacobian());
    group.bench_function("band", |b| {
        b.iter(|| {
            band.form(gamma);
            assert!(band.factor());
            let mut y = rhs.clone();
            assert!(band.solve(&mut y));
            y
        })
    });
    let mut jac = nalgebra::DMatrix::<f64>::zeros(cells, cells);
    op.jacobian(0.0, &x, &mut Dense(&mut jac));
    let system = nalgebra::DMatrix::<f64>::identity(cells, cells) - jac * gamma;
    let b_vec = nalgebra::DVector::from_vec(rhs.clone());
    // Both solve the same system.
    let mut y = rhs.clone();
    band.form(gamma);
    assert!(band.factor() && band.solve(&mut y));
    let dense = system.clone().lu().solve(&b_vec).expect("non-singular");
    let diff = y.iter().zip(dense.iter()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(diff < 1e-9, "band and dense solutions differ by {diff:e}");
    group.bench_function("dense", |b| b.iter(|| system.clone().lu().solve(&b_vec).expect("non-singular")));
    group.finish();
    // The solve alone, which Newton's method repeats on each factorisation.
    let mut group = c.benchmark_group("per_cell");
    group.throughput(Throughput::Elements(cells as u64));
    let mut y = rhs.clone();
    group.bench_function(BenchmarkId::new("band_solve", cells), |b| {
        b.iter(|| {
            y.copy_from_slice(&rhs);
            band.solve(black_box(&mut y))
        })
    });
    group.finish();
}

fn default_scene(c: &mut Criterion) {
    let mut scene = Scene::embedded_default();
    scene.time.end = Some(1e5);
    scene.time.stop_at_progress = Some(0.99);
    scene.output.profiles = grainsort::scene::ProfileOutput::None;
    c.bench_function("default_scene_to_99_percent", |b| b.iter(|| simulate(black_box(&scene)).unwrap()));
}

/// The dry 15° scene on N cells to 99 % progress, with `method`.
fn dry_scene(cells: usize, method: Configuration) -> Scene {
    let mut scene = Scene::default();
    scene.physics.slope_deg = 15.0;
    scene.grid.cells = cells;
    scene.solver = scene.solver.with_configuration(method);
    scene.time.end = Some(1e9);
    scene.time.stop_at_progress = Some(0.99);
    scene.output.profiles = grainsort::scene::ProfileOutput::None;
    scene
}

/// A whole run's time divided by steps × cells, so the reported "time" is the cost of one
/// cell for one step, set-up and events included. `bdf-band-sundials` (Debian's -O0 modules
/// under the same CVODE) is measured beside `bdf-band` as a yardstick that does not change
/// with grainsort's kernels.
fn per_cell_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("ns_per_cell_step_15deg");
    // One run per sample: the longest take seconds.
    group.sample_size(10).sampling_mode(SamplingMode::Flat).measurement_time(Duration::from_secs(20));
    for cells in [1000, 10_000] {
        for method in [Configuration::BDF_BAND, Configuration::BDF_BAND_SUNDIALS] {
            let scene = dry_scene(cells, method);
            let steps = simulate(&scene).unwrap().stats.steps;
            let cell_steps = (steps * cells as u64) as f64;
            println!("15°, N = {cells}, {method}: {steps} steps");
            group.bench_function(BenchmarkId::new(method.name(), cells), |b| {
                b.iter_custom(|iters| {
                    let start = Instant::now();
                    for _ in 0..iters {
                        black_box(simulate(black_box(&scene)).unwrap());
                    }
                    start.elapsed().div_f64(cell_steps)
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, kernels, linear_solve, default_scene, per_cell_step);
criterion_main!(benches);
