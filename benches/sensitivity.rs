//! The cost of forward sensitivities: `grainsort::sensitivity` with two parameters (and, for
//! scale, one and all eight, and two held to the tolerances by `solver.sensitivity_error_control`)
//! against a plain `simulate` of the same scene, side by side in one run. Runs alternate between the runners, so machine load affects all alike; the wall figure is
//! the fastest whole call over the rounds. On a loaded machine a longer call is preempted more
//! often, which biases wall ratios upwards, so the process's CPU time (user + system, from
//! /proc/self/stat in Linux's 100 Hz ticks) per call is given too, over at least a second of
//! CPU per runner.
//!
//! `cargo bench --bench sensitivity`; figures are recorded in docs/benchmarks/sensitivity.md.

mod common;

use grainsort::{scene, simulate, Mode, Parameter, Run, Scene};
use std::time::Instant;

/// φ, N, rounds.
const CASES: [(f64, usize, usize); 2] = [(25.0, 200, 40), (15.0, 1000, 8)];

/// To 99 % progress, 100 log-spaced outputs, as the other benchmarks run their scenes.
fn scene(slope_deg: f64, cells: usize) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = slope_deg;
    s.grid.cells = cells;
    s.time.end = Some(1e9);
    s.time.stop_at_progress = Some(0.99);
    s.time.output_count = Some(100);
    s.time.spacing = scene::Spacing::Log;
    s
}

/// A run of `s` with the sensitivities of `params`.
fn with_sensitivities(s: &Scene, params: &[Parameter]) -> grainsort::Outcome {
    let outcome = Run::new(s).mode(Mode::Plain).sensitivities(params).execute().expect("the scene is valid");
    assert!(outcome.sensitivities.is_some(), "the scene runs");
    outcome
}

fn main() {
    let two = [Parameter::SlopeDeg, Parameter::Restitution];
    // Name, parameters, and whether the sensitivities are in the error test.
    let runners: [(&str, &[Parameter], bool); 5] = [
        ("plain run", &[], false),
        ("1 parameter", &two[..1], false),
        ("2 parameters", &two, false),
        ("8 parameters", &Parameter::DIMENSIONLESS[..8], false),
        ("2 parameters, `sensitivity_error_control`", &two, true),
    ];
    println!("| scene | runner | fastest wall time | wall ratio | CPU time per call | CPU ratio | steps |");
    println!("|---|---|---|---|---|---|---|");
    for (slope, cells, rounds) in CASES {
        let base = scene(slope, cells);
        let scenes = runners.map(|(_, _, held)| {
            let mut s = base.clone();
            s.solver.sensitivity_error_control = held;
            s
        });
        let mut best = [f64::INFINITY; 5];
        let mut steps = [0u64; 5];
        for _ in 0..rounds {
            for (k, ((_, params, _), s)) in runners.iter().zip(&scenes).enumerate() {
                let start = Instant::now();
                let stats = if params.is_empty() {
                    simulate(s).expect("the scene runs").stats
                } else {
                    with_sensitivities(s, params).solution.stats
                };
                best[k] = best[k].min(start.elapsed().as_secs_f64());
                steps[k] = stats.steps;
            }
        }
        let mut cpu = [0.0; 5];
        for (k, ((_, params, _), s)) in runners.iter().zip(&scenes).enumerate() {
            let (start, mut calls) = (common::cpu_seconds().0, 0);
            while calls == 0 || common::cpu_seconds().0 - start < 1.0 {
                if params.is_empty() {
                    simulate(s).expect("the scene runs");
                } else {
                    with_sensitivities(s, params);
                }
                calls += 1;
            }
            cpu[k] = (common::cpu_seconds().0 - start) / calls as f64;
        }
        for (k, (name, _, _)) in runners.iter().enumerate() {
            println!(
                "| {slope}°, N = {cells} | {name} | {:.2} ms | {:.2} | {:.2} ms | {:.2} | {} |",
                best[k] * 1e3,
                best[k] / best[0],
                cpu[k] * 1e3,
                cpu[k] / cpu[0],
                steps[k]
            );
        }
    }
}
