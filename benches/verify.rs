//! The cost of an error bar: `grainsort::verify` (the run and its four comparison runs) and
//! `grainsort::refine` to a relative accuracy against a plain `simulate` of the same scene, side
//! by side in one run. Runs alternate between the runners, so machine load affects all alike;
//! the wall figure is the fastest whole call over the rounds, and the process's CPU time (user +
//! system, from /proc/self/stat in Linux's 100 Hz ticks) per call is given too, over at least a
//! second of CPU per runner, as benches/sensitivity.rs does.
//!
//! `cargo bench --bench verify`; figures are recorded in docs/benchmarks/verify.md.

mod common;

use grainsort::{simulate, Run, Scene};
use std::time::Instant;

/// φ, N, the accuracy target, rounds.
const CASES: [(f64, usize, f64, usize); 2] = [(25.0, 200, 1e-5, 10), (15.0, 400, 1e-4, 3)];

/// The default scene (to the steady state) at `slope_deg` on `cells` cells.
fn scene(slope_deg: f64, cells: usize) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = slope_deg;
    s.grid.cells = cells;
    s
}

/// One call of runner `k`: its steps over all its runs, and the cells and rtol it ended with.
fn call(k: usize, s: &Scene, eps: f64) -> (u64, usize, f64) {
    match k {
        0 => {
            let r = simulate(s).expect("the scene runs");
            (r.stats.steps, r.scene.grid.cells, r.scene.solver.rtol)
        }
        1 => {
            let v = Run::new(s).verify().execute().expect("the scene is valid");
            let estimate = v.estimate.expect("verified").expect("the scene runs");
            let steps = v.solution.stats.steps + estimate.runs.iter().map(|r| r.steps).sum::<u64>();
            (steps, v.solution.scene.grid.cells, v.solution.scene.solver.rtol)
        }
        _ => {
            let r = Run::new(s).accuracy(eps).execute().expect("the scene is valid");
            let report = r.accuracy.expect("an accuracy run");
            assert!(report.reached, "the target is reached");
            (0, report.cells, report.rtol)
        }
    }
}

fn main() {
    let names = ["plain run", "--verify", "--accuracy"];
    println!(
        "| scene | runner | fastest wall time | wall ratio | CPU time per call | CPU ratio | steps | N, rtol used |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (slope, cells, eps, rounds) in CASES {
        let s = scene(slope, cells);
        let mut best = [f64::INFINITY; 3];
        let mut last = [(0u64, 0usize, 0.0f64); 3];
        for _ in 0..rounds {
            for k in 0..3 {
                let start = Instant::now();
                last[k] = call(k, &s, eps);
                best[k] = best[k].min(start.elapsed().as_secs_f64());
            }
        }
        let mut cpu = [0.0; 3];
        for (k, c) in cpu.iter_mut().enumerate() {
            let (start, mut calls) = (common::cpu_seconds().0, 0);
            while calls == 0 || common::cpu_seconds().0 - start < 1.0 {
                call(k, &s, eps);
                calls += 1;
            }
            *c = (common::cpu_seconds().0 - start) / calls as f64;
        }
        for k in 0..3 {
            let name = if k == 2 { format!("--accuracy {eps:e}") } else { names[k].to_string() };
            let steps = if k == 2 { "–".to_string() } else { last[k].0.to_string() };
            println!(
                "| {slope}°, N = {cells} | {name} | {:.2} ms | {:.2} | {:.2} ms | {:.2} | {steps} | {}, {:e} |",
                best[k] * 1e3,
                best[k] / best[0],
                cpu[k] * 1e3,
                cpu[k] / cpu[0],
                last[k].1,
                last[k].2
            );
        }
    }
}
