//! The cost of an error bar: `--verify` (the run and its comparison runs) against a plain run
//! of the same scene, and `--accuracy EPS` against a plain run at the cells and tolerances the
//! refinement ends on, side by side in one run. Runs alternate between the runners, so machine
//! load affects all alike; the wall figure is the fastest whole call over the rounds, and the
//! process's CPU time (user + system, from /proc/self/stat in Linux's 100 Hz ticks) per call is
//! given too, over at least a second of CPU per runner, as benches/sensitivity.rs does.
//!
//! `cargo bench --bench verify`; figures are recorded in docs/benchmarks/verify.md.

mod common;

use grainsort::scene::CellSpacing;
use grainsort::{simulate, Run, Scene};
use std::time::Instant;

/// φ, N, spacing, rounds of `--verify`.
const VERIFY: [(f64, usize, CellSpacing, usize); 3] = [
    (25.0, 200, CellSpacing::Uniform, 60),
    (20.0, 1000, CellSpacing::Uniform, 12),
    (15.0, 400, CellSpacing::Clustered, 12),
];

/// φ, the starting N, the accuracy targets, rounds.
const ACCURACY: [(f64, usize, [f64; 3], usize); 2] =
    [(25.0, 200, [1e-3, 1e-4, 1e-5], 3), (15.0, 400, [1e-3, 1e-4, 1e-5], 1)];

/// The default scene (to the steady state) at `slope_deg` on `cells` cells.
fn scene(slope_deg: f64, cells: usize, spacing: CellSpacing) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = slope_deg;
    s.grid.cells = cells;
    s.grid.spacing = spacing;
    s
}

/// The fastest wall time of each runner over `rounds`, the runners alternating, and the CPU
/// time per call of each over at least a second.
fn measure(runners: &mut [&mut dyn FnMut()], rounds: usize) -> Vec<(f64, f64)> {
    let mut best = vec![f64::INFINITY; runners.len()];
    for _ in 0..rounds {
        for (k, run) in runners.iter_mut().enumerate() {
            let start = Instant::now();
            run();
            best[k] = best[k].min(start.elapsed().as_secs_f64());
        }
    }
    runners
        .iter_mut()
        .zip(best)
        .map(|(run, wall)| {
            let (start, mut calls) = (common::cpu_seconds().0, 0);
            while calls == 0 || common::cpu_seconds().0 - start < 1.0 {
                run();
                calls += 1;
            }
            (wall, (common::cpu_seconds().0 - start) / calls as f64)
        })
        .collect()
}

fn row(scene: &str, runner: &str, figures: (f64, f64), base: (f64, f64), steps: String, used: String) {
    println!(
        "| {scene} | {runner} | {:.2} ms | {:.2} | {:.2} ms | {:.2} | {steps} | {used} |",
        figures.0 * 1e3,
        figures.0 / base.0,
        figures.1 * 1e3,
        figures.1 / base.1
    );
}

fn main() {
    println!(
        "| scene | runner | fastest wall time | wall ratio | CPU time per call | CPU ratio | steps | runs: N, rtol |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (slope, cells, spacing, rounds) in VERIFY {
        let s = scene(slope, cells, spacing);
        let name = format!(
            "{slope}°, N = {cells} {}",
            if spacing == CellSpacing::Clustered { "clustered" } else { "uniform" }
        );
        let plain = simulate(&s).expect("the scene runs");
        let verified = Run::new(&s).verify().execute().expect("the scene is valid");
        let estimate = verified.estimate.clone().expect("verified").expect("the scene runs");
        let figures = measure(
            &mut [&mut || drop(simulate(&s).expect("the scene runs")), &mut || {
                drop(Run::new(&s).verify().execute().expect("the scene is valid"))
            }],
            rounds,
        );
        row(
            &name,
            "plain run",
            figures[0],
            figures[0],
            plain.stats.steps.to_string(),
            format!("{cells}, {:e}", s.solver.rtol),
        );
        let steps = verified.solution.stats.steps + estimate.runs.iter().map(|r| r.steps).sum::<u64>();
        let runs: Vec<String> = estimate.runs.iter().map(|r| format!("{}, {:e}", r.cells, r.rtol)).collect();
        row(&name, "--verify", figures[1], figures[0], steps.to_string(), runs.join("; "));
    }
    for (slope, cells, targets, rounds) in ACCURACY {
        for eps in targets {
            let s = scene(slope, cells, CellSpacing::Uniform);
            let refined = Run::new(&s).accuracy(eps).execute().expect("the scene is valid");
            let report = refined.accuracy.clone().expect("an accuracy run");
            assert!(report.reached, "{eps:e} is reached at {slope}°: {report:?}");
            // The plain run that gives the answer at the accuracy, had its resolution been known.
            let end = refined.solution.scene.clone();
            let figures = measure(
                &mut [&mut || drop(simulate(&end).expect("the scene runs")), &mut || {
                    drop(Run::new(&s).accuracy(eps).execute().expect("the scene is valid"))
                }],
                rounds,
            );
            let name = format!("{slope}°, from N = {cells}");
            let used = format!("{}, {:e}", end.grid.cells, end.solver.rtol);
            row(&name, "plain run at the end's N, rtol", figures[0], figures[0], "–".into(), used.clone());
            let tried: Vec<String> = report.steps.iter().map(|r| format!("{}, {:e}", r.cells, r.rtol)).collect();
            row(&name, &format!("--accuracy {eps:e}"), figures[1], figures[0], "–".into(), tried.join("; "));
        }
    }
}
