//! The cost of a downstream run (docs/model.md §11) against the time run of the same scene,
//! side by side in one run: each case alternates the two, and the wall figure is the fastest
//! whole `simulate` over the rounds, with steps and right-hand sides beside it. Both run to
//! their own stop (the steady state, the far field) on the same grid and tolerances.
//!
//! `cargo bench --bench downstream`; figures are recorded in docs/benchmarks/downstream.md.

use grainsort::model::Evolution;
use grainsort::{simulate, CellSpacing, Scene, Solution};
use std::time::Instant;

/// φ, N, spacing, u_s'/V, rounds.
const CASES: [(f64, usize, CellSpacing, f64, usize); 5] = [
    (25.0, 200, CellSpacing::Uniform, 0.0, 200),
    (25.0, 1000, CellSpacing::Uniform, 0.0, 40),
    (25.0, 1000, CellSpacing::Uniform, 1.0, 40),
    (20.0, 1000, CellSpacing::Uniform, 0.0, 20),
    (15.0, 400, CellSpacing::Clustered, 0.0, 10),
];

fn scene(slope_deg: f64, cells: usize, spacing: CellSpacing, slip_in_v: f64, evolution: Evolution) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = slope_deg;
    s.physics.evolution = evolution;
    s.grid.cells = cells;
    s.grid.spacing = spacing;
    let co = s.physics.coefficients();
    s.physics.slip_velocity = slip_in_v * s.physics.velocity_factor(&co);
    s
}

fn main() {
    println!("| scene | evolution | wall (fastest) | steps | rhs | ratio to time |");
    println!("|---|---|---|---|---|---|");
    for (slope, cells, spacing, slip, rounds) in CASES {
        let scenes = [Evolution::Time, Evolution::Downstream].map(|e| scene(slope, cells, spacing, slip, e));
        let mut best = [f64::INFINITY; 2];
        let mut last: [Option<Solution>; 2] = [None, None];
        for _ in 0..rounds {
            for (k, s) in scenes.iter().enumerate() {
                let start = Instant::now();
                let run = simulate(s).expect("the scene runs");
                best[k] = best[k].min(start.elapsed().as_secs_f64());
                last[k] = Some(run);
            }
        }
        let spacing = if spacing == CellSpacing::Clustered { ", clustered" } else { "" };
        let name = format!("{slope}°, N = {cells}{spacing}, u_s' = {slip} V");
        for (k, evolution) in ["time", "downstream"].into_iter().enumerate() {
            let run = last[k].as_ref().expect("at least one round");
            println!(
                "| {name} | {evolution} | {:.4} s | {} | {} | {:.2} |",
                best[k],
                run.stats.steps,
                run.stats.rhs_evals,
                best[k] / best[0]
            );
        }
    }
}
