//! The cost of forward sensitivities: `grainsort::sensitivity` with two parameters (and, for
//! scale, one and all eight) against a plain `simulate` of the same scene, side by side in one
//! run. Runs alternate between the runners, so machine load affects all alike; each figure is
//! the fastest wall time of whole calls over the rounds.
//!
//! `cargo bench --bench sensitivity`; figures are recorded in docs/benchmarks/sensitivity.md.

use grainsort::{scene, sensitivity, simulate, Parameter, Scene};
use std::time::Instant;

/// φ, N, rounds.
const CASES: [(f64, usize, usize); 2] = [(25.0, 200, 40), (15.0, 1000, 8)];

/// To 99 % progress, 100 log-spaced outputs, as the other benchmarks run their scenes.
fn scene(slope_deg: f64, cells: usize) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = slope_deg;
    s.grid.cells = cells;
    s.time.end = 1e9;
    s.time.stop_at_progress = Some(0.99);
    s.time.output_count = Some(100);
    s.time.spacing = scene::Spacing::Log;
    s
}

fn main() {
    let two = [Parameter::SlopeDeg, Parameter::Restitution];
    let runners: [(&str, &[Parameter]); 4] =
        [("plain run", &[]), ("1 parameter", &two[..1]), ("2 parameters", &two), ("8 parameters", &Parameter::ALL)];
    println!("| scene | runner | fastest wall time | steps | ratio to the plain run |");
    println!("|---|---|---|---|---|");
    for (slope, cells, rounds) in CASES {
        let s = scene(slope, cells);
        let mut best = [f64::INFINITY; 4];
        let mut steps = [0u64; 4];
        for _ in 0..rounds {
            for (k, (_, params)) in runners.iter().enumerate() {
                let start = Instant::now();
                let stats = if params.is_empty() {
                    simulate(&s).expect("the scene runs").stats
                } else {
                    sensitivity(&s, params).expect("the scene runs").solution.stats
                };
                best[k] = best[k].min(start.elapsed().as_secs_f64());
                steps[k] = stats.steps;
            }
        }
        for (k, (name, _)) in runners.iter().enumerate() {
            println!(
                "| {slope}°, N = {cells} | {name} | {:.2} ms | {} | {:.2} |",
                best[k] * 1e3,
                steps[k],
                best[k] / best[0]
            );
        }
    }
}
