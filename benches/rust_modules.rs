//! `bdf-band` (grainsort's N_Vector and band LU under Debian's CVODE) against
//! `bdf-band-sundials` (Debian's -O0 modules), and against the C program of benches/c/ on
//! Debian's library and on a Release build of the same source, side by side in one run.
//!
//! `bash benches/c/build-sundials.sh` (once), then `cargo bench --bench rust_modules`;
//! figures are recorded in docs/benchmarks/rust-modules.md. Without the C programs their
//! columns are left out. Runs alternate between the grainsort methods, so machine load
//! affects both alike; each figure is the median wall time of whole `simulate` calls (the C
//! program times its own whole runs).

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

/// Median wall time (s) and steps of `repeats` runs of each method, alternating, and the
/// time the first method stopped at.
fn measure(case: &Case, methods: [Method; 2]) -> ([(f64, u64); 2], f64) {
    let scenes = methods.map(|m| scene(case, m));
    let mut times = [Vec::new(), Vec::new()];
    let mut steps = [0; 2];
    let mut tau_end = 0.0;
    for _ in 0..case.repeats {
        for (k, s) in scenes.iter().enumerate() {
            let start = Instant::now();
            let (sol, _) = simulate(s).expect("benchmark scene runs");
            times[k].push(start.elapsed().as_secs_f64());
            steps[k] = sol.stats.steps;
            if k == 0 {
                tau_end = sol.tau_end;
            }
        }
    }
    let medians = [0, 1].map(|k| {
        times[k].sort_by(f64::total_cmp);
        (times[k][times[k].len() / 2], steps[k])
    });
    (medians, tau_end)
}

/// Writes the scene's discretisation for benches/c/fitted_flux.c, to be integrated to `tstop`.
fn write_discretisation(s: &Scene, tstop: f64, path: &Path) {
    let s = s.resolved();
    let physics = s.physics();
    let op = FiniteVolume::new(&physics, &physics.coefficients(), s.grid());
    let (face_a, face_t) = op.face_coefficients();
    let outputs = s.output_times();
    let options = s.options();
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

/// Steps and median seconds of the C program `binary` over `repeats` runs, if it is built.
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
        let ([ours, debian], tau_end) = measure(case, [Method::BdfBand, Method::BdfBandSundials]);
        let cell = |(t, steps): (f64, u64)| format!("{} ({steps})", pretty(t));
        print!("| {} | {} | {} | {:.2}× |", case.name, cell(ours), cell(debian), debian.0 / ours.0);
        if with_c {
            let data = dir.join(format!("{}-{}-{}.txt", case.slope_deg, case.cells, case.to_progress));
            write_discretisation(&scene(case, Method::BdfBand), tau_end, &data);
            let c = binaries.each_ref().map(|b| run_c(b, &data, case.repeats));
            let show = |r: Option<(f64, u64)>| r.map_or("failed".to_string(), cell);
            let ratio = c[1].map_or("–".to_string(), |r| format!("{:.2}", ours.0 / r.0));
            print!(" {} | {} | {ratio} |", show(c[0]), show(c[1]));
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
