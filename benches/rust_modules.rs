//! `bdf-band` (grainsort's N_Vector and band LU under Debian's CVODE) against
//! `bdf-band-sundials` (Debian's -O0 modules), and against the C program of benches/c/ on
//! Debian's library and on a Release build of the same source, side by side in one run.
//!
//! `bash benches/c/build-sundials.sh` (once), then `cargo bench --bench rust_modules`;
//! figures are recorded in docs/benchmarks/rust-modules.md. Without the C programs their
//! columns are left out. Runs alternate between the four, so machine load affects all
//! alike; each figure is the fastest wall time of whole `simulate` calls (the C program times
//! its own whole runs, set-up included).

use grainsort::discretise::FiniteVolume;
use grainsort::solver::{Method, Problem};
use grainsort::{scene, simulate, Scene};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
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

/// One timed run: wall seconds and steps, or None if the runner is unavailable.
type Runner<'a> = Box<dyn Fn() -> Option<(f64, u64)> + 'a>;

/// A grainsort run of `s`, timed as a whole `simulate` call.
fn grainsort(s: &Scene) -> Option<(f64, u64)> {
    let start = Instant::now();
    let (sol, _) = simulate(s).expect("benchmark scene runs");
    Some((start.elapsed().as_secs_f64(), sol.stats.steps))
}

/// The fastest time and the steps of each runner over `repeats` rounds, the runners taking
/// turns within each round so that changes in machine load reach all of them alike. On a
/// loaded machine the fastest run is the one least disturbed.
fn measure(runners: &[Runner], repeats: usize) -> Vec<Option<(f64, u64)>> {
    let mut runs: Vec<Vec<(f64, u64)>> = vec![Vec::new(); runners.len()];
    for _ in 0..repeats {
        for (run, runner) in runs.iter_mut().zip(runners) {
            run.extend(runner());
        }
    }
    runs.into_iter().map(|r| r.into_iter().min_by(|a, b| a.0.total_cmp(&b.0))).collect()
}

/// Writes the scene's discretisation for benches/c/fitted_flux.c, to be integrated to `tstop`.
fn write_discretisation(s: &Scene, tstop: f64, path: &Path) {
    let s = s.resolved();
    let physics = s.physics();
    let op = FiniteVolume::new(&physics, &physics.coefficients(), s.grid());
    let (face_a, face_t) = op.face_coefficients();
    let outputs = s.output_times();
    let options = s.solver;
    let mut text = format!("{} {:e} {:e} {:e} {}\n", op.len(), options.rtol, options.atol, tstop, outputs.len());
    for list in [face_a, face_t, op.weights(), &op.initial_state(), &outputs] {
        for v in list {
            // `{:e}` prints the shortest form that reads back to the same double.
            write!(text, "{v:e} ").unwrap();
        }
        text.push('\n');
    }
    std::fs::write(path, text).expect("writable target/c/");
}

/// The fastest time and the steps of the C program `binary` over `repeats` runs in one process.
fn run_c(binary: &Path, data: &Path, repeats: usize) -> Option<(f64, u64)> {
    let out = Command::new(binary).arg(data).arg(repeats.to_string()).output().ok()?;
    if !out.status.success() {
        eprintln!("{}: {}", binary.display(), String::from_utf8_lossy(&out.stderr));
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut fields = text.split_whitespace();
    let steps = fields.next()?.parse().ok()?;
    Some((fields.next()?.parse().ok()?, steps))
}

fn main() {
    let cases = [
        Case { name: "25°, N = 200, to 99 %", slope_deg: 25.0, cells: 200, to_progress: true, repeats: 21 },
        Case { name: "15°, N = 1000, to 99 %", slope_deg: 15.0, cells: 1000, to_progress: true, repeats: 7 },
        Case { name: "15°, N = 1000, to steady state", slope_deg: 15.0, cells: 1000, to_progress: false, repeats: 7 },
        Case { name: "20°, N = 20 000, to 99 %", slope_deg: 20.0, cells: 20_000, to_progress: true, repeats: 3 },
    ];
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/c");
    let binaries = ["fitted_flux-debian", "fitted_flux-release"].map(|b| dir.join(b));
    let with_c = binaries.iter().all(|b| b.exists());
    if !with_c {
        eprintln!("C programs not built (bash benches/c/build-sundials.sh): their columns are left out");
    }
    print!("| scene | bdf-band (steps) | bdf-band-sundials (steps) | speed-up |");
    if with_c {
        print!(" C, Debian's library (steps) | C, Release build (steps) | bdf-band / C Release |");
    }
    println!("\n|---|---|---|---|{}", if with_c { "---|---|---|" } else { "" });
    for case in &cases {
        let scenes = [Method::BdfBand, Method::BdfBandSundials].map(|m| scene(case, m));
        // A first run warms up and tells where the C program must stop.
        let (first, _) = simulate(&scenes[0]).expect("benchmark scene runs");
        let data = dir.join(format!("{}-{}-{}.txt", case.slope_deg, case.cells, case.to_progress));
        let mut runners: Vec<Runner> = scenes.iter().map(|s| Box::new(move || grainsort(s)) as Runner).collect();
        if with_c {
            write_discretisation(&scenes[0], first.tau_end, &data);
            // Short runs go three to a process: the first in a fresh one pays for loading
            // the library.
            let per_process = if first.wall_seconds < 1.0 { 3 } else { 1 };
            for b in &binaries {
                let data = &data;
                runners.push(Box::new(move || run_c(b, data, per_process)));
            }
        }
        let r = measure(&runners, case.repeats);
        let cell = |r: Option<(f64, u64)>| r.map_or("failed".to_string(), |(t, steps)| format!("{} ({steps})", pretty(t)));
        let ratio = |a: Option<(f64, u64)>, b: Option<(f64, u64)>| {
            a.zip(b).map_or("–".to_string(), |(a, b)| format!("{:.2}", a.0 / b.0))
        };
        print!("| {} | {} | {} | {}× |", case.name, cell(r[0]), cell(r[1]), ratio(r[1], r[0]));
        if with_c {
            print!(" {} | {} | {} |", cell(r[2]), cell(r[3]), ratio(r[0], r[3]));
        }
        println!();
    }
}

fn pretty(seconds: f64) -> String {
    if seconds < 1.0 {
        format!("{:.2} ms", seconds * 1e3)
    } else {
        format!("{seconds:.3} s")
    }
}
