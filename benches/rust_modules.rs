//! `bdf-band` (grainsort's N_Vector and band LU under Debian's CVODE) against
//! `bdf-band-sundials` (Debian's -O0 modules), side by side in one run.
//!
//! `cargo bench --bench rust_modules`; figures are recorded in docs/benchmarks/rust-modules.md.
//! Runs alternate between the methods, so machine load affects both alike; each figure is
//! the median wall time of whole `simulate` calls.

use grainsort::solver::Method;
use grainsort::{scene, simulate, Scene};
use std::time::Instant;

struct Case {
    name: &'static str,
    slope_deg: f64,
    cells: usize,
    /// Stop at 99 % progress, or else at the steady state (max |X − X∞| ≤ 1e−9).
    to_progress: bool,
    repeats: usize,
}

fn scene(case: &Case, method: Method) -> Scene {
    let mut s = Scene { slope_deg: case.slope_deg, ..Scene::default() };
    s.grid.cells = case.cells;
    s.solver.method = method;
    s.time.end = 1e9;
    if case.to_progress {
        s.time.stop_at_progress = Some(0.99);
    } else {
        s.time.stop_at_steady = Some(1e-9);
    }
    s.time.output_count = Some(100);
    s.time.spacing = scene::Spacing::Log;
    s
}

/// Median wall time (s) and steps of `repeats` runs of each method, alternating.
fn measure(case: &Case, methods: [Method; 2]) -> [(f64, u64); 2] {
    let scenes = methods.map(|m| scene(case, m));
    let mut times = [Vec::new(), Vec::new()];
    let mut steps = [0; 2];
    for _ in 0..case.repeats {
        for (k, s) in scenes.iter().enumerate() {
            let start = Instant::now();
            let (sol, _) = simulate(s).expect("benchmark scene runs");
            times[k].push(start.elapsed().as_secs_f64());
            steps[k] = sol.stats.steps;
        }
    }
    [0, 1].map(|k| {
        times[k].sort_by(f64::total_cmp);
        (times[k][times[k].len() / 2], steps[k])
    })
}

fn main() {
    let cases = [
        Case { name: "25°, N = 200, to 99 %", slope_deg: 25.0, cells: 200, to_progress: true, repeats: 21 },
        Case { name: "15°, N = 1000, to 99 %", slope_deg: 15.0, cells: 1000, to_progress: true, repeats: 7 },
        Case { name: "15°, N = 1000, to steady state", slope_deg: 15.0, cells: 1000, to_progress: false, repeats: 7 },
        Case { name: "20°, N = 20 000, to 99 %", slope_deg: 20.0, cells: 20_000, to_progress: true, repeats: 3 },
    ];
    println!("| scene | bdf-band | steps | bdf-band-sundials | steps | speed-up |");
    println!("|---|---|---|---|---|---|");
    for case in &cases {
        let [(ours, ours_steps), (debian, debian_steps)] = measure(case, [Method::BdfBand, Method::BdfBandSundials]);
        println!(
            "| {} | {} | {ours_steps} | {} | {debian_steps} | {:.2}× |",
            case.name,
            pretty(ours),
            pretty(debian),
            debian / ours
        );
    }
}

fn pretty(seconds: f64) -> String {
    if seconds < 1.0 {
        format!("{:.2} ms", seconds * 1e3)
    } else {
        format!("{seconds:.3} s")
    }
}
