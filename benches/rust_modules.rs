//! `bdf-band` (grainsort's N_Vector and band LU under Debian's CVODE) against
//! `bdf-band-sundials` (Debian's -O0 modules), against the C program of benches/c/ on
//! Debian's library and on a Release build of the same source, and against diffsol's BDF
//! (benches/peers/diffsol/) on the same discretisation and tolerances, side by side in one run.
//!
//! `bash benches/c/build-sundials.sh` (once), then `cargo bench --bench rust_modules`;
//! figures are recorded in docs/benchmarks/rust-modules.md. The bench builds the diffsol peer
//! itself on first use (a separate crate, so that grainsort's own build never compiles
//! diffsol). Without the C programs or the peer their columns are left out. Runs alternate
//! between the runners, so machine load affects all alike; each figure is the fastest wall
//! time of whole `simulate` calls (the C program and the peer time their own whole runs,
//! set-up included). Errors are max |X − X_ref| at the end against `bdf-band` at rtol 1e−10.

mod common;

use common::{max_diff, run_program, write_discretisation, ProgramRun};
use grainsort::discretise::FiniteVolume;
use grainsort::{scene, simulate, solver::Configuration, Scene};
use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

struct Case {
    name: &'static str,
    slope_deg: f64,
    cells: usize,
    /// Stop at 99 % progress, or else at the steady state (max |X − X∞| ≤ 1e−9).
    to_progress: bool,
    repeats: usize,
}

fn scene(case: &Case, method: Configuration) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = case.slope_deg;
    s.grid.cells = case.cells;
    s.solver = s.solver.with_configuration(method);
    s.time.end = Some(1e9);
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
    let sol = simulate(s).expect("benchmark scene runs");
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

/// An outside program's time and steps, for [`measure`]; the whole run kept in `keep`.
fn timed(run: Option<ProgramRun>, keep: Option<&RefCell<Vec<ProgramRun>>>) -> Option<(f64, u64)> {
    let run = run?;
    let figures = (run.seconds, run.steps);
    if let Some(keep) = keep {
        keep.borrow_mut().push(run);
    }
    Some(figures)
}

fn main() {
    let cases = [
        Case { name: "25°, N = 200, to 99 %", slope_deg: 25.0, cells: 200, to_progress: true, repeats: 21 },
        Case { name: "15°, N = 1000, to 99 %", slope_deg: 15.0, cells: 1000, to_progress: true, repeats: 7 },
        Case { name: "15°, N = 1000, to steady state", slope_deg: 15.0, cells: 1000, to_progress: false, repeats: 7 },
        Case { name: "20°, N = 20 000, to 99 %", slope_deg: 20.0, cells: 20_000, to_progress: true, repeats: 3 },
    ];
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/c");
    std::fs::create_dir_all(&dir).expect("writable target/c/");
    let binaries: Vec<PathBuf> = [false, true].into_iter().filter_map(common::c_program).collect();
    let with_c = binaries.len() == 2;
    if !with_c {
        eprintln!("no CVODE Release build (bash benches/c/build-sundials.sh): the C columns are left out");
    }
    let peer = common::diffsol_peer();
    let mut modules = String::from(
        "| scene | bdf-band (steps) | bdf-band-sundials (steps) | speed-up | bdf-band without events (steps) |",
    );
    let mut rule = "|---|---|---|---|---|".to_string();
    if with_c {
        modules += " C, Debian's library (steps) | C, Release build (steps) | bdf-band / C Release \
                    | bdf-band without events / C Release |";
        rule += "---|---|---|---|";
    }
    modules += &format!("\n{rule}\n");
    let mut diffsol = String::from(
        "| scene | bdf-band (steps), error | bdf-band at rtol/10 | bdf-band at rtol/100 | diffsol BDF (steps), error \
         | diffsol solve only | diffsol / bdf-band | diffsol solve only / bdf-band at no larger error |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for case in &cases {
        let scenes = [Configuration::BDF_BAND, Configuration::BDF_BAND_SUNDIALS].map(|m| scene(case, m));
        // A first run warms up and tells where the C program and the peer must stop.
        let first = simulate(&scenes[0]).expect("benchmark scene runs");
        let data = dir.join(format!("{}-{}-{}.txt", case.slope_deg, case.cells, case.to_progress));
        let s = scenes[0].resolved();
        let physics = s.physics;
        let op = FiniteVolume::new(&physics, &physics.coefficients(), s.grid().unwrap());
        write_discretisation(&op, s.solver.rtol, s.solver.atol, first.tau_end, &s.output_times(), &data);
        // bdf-band doing what the C program and the peer do, at rtol and, for the diffsol
        // table, at rtol/10 and rtol/100.
        let every_scale = SCALES.map(|scale| to_tau_end(&scenes[0], first.tau_end, scale));
        let plain = if peer.is_some() { &every_scale[..] } else { &every_scale[..1] };
        // Short runs go three to a process: the first in a fresh one pays for loading the
        // library.
        let per_process = if first.wall_seconds < 1.0 { 3 } else { 1 };
        let peer_runs = RefCell::new(Vec::new());
        // Runners: bdf-band, bdf-band-sundials, bdf-band without events at each scale, then the
        // C programs and the peer when present.
        let mut runners: Vec<Runner> =
            scenes.iter().chain(plain).map(|s| Box::new(move || grainsort(s)) as Runner).collect();
        if with_c {
            for b in &binaries {
                let data = &data;
                runners.push(Box::new(move || timed(run_program(b, data, per_process), None)));
            }
        }
        if let Some(peer) = &peer {
            let (data, peer_runs) = (&data, &peer_runs);
            runners.push(Box::new(move || timed(run_program(peer, data, per_process), Some(peer_runs))));
        }
        let r = measure(&runners, case.repeats);
        let (ours, sundials, plain_runs) = (r[0], r[1], &r[2..2 + plain.len()]);
        let c = &r[2 + plain.len()..];
        let cell =
            |r: Option<(f64, u64)>| r.map_or("failed".to_string(), |(t, steps)| format!("{} ({steps})", pretty(t)));
        let ratio = |a: Option<(f64, u64)>, b: Option<(f64, u64)>| {
            a.zip(b).map_or("–".to_string(), |(a, b)| format!("{:.2}", a.0 / b.0))
        };
        write!(
            modules,
            "| {} | {} | {} | {}× | {} |",
            case.name,
            cell(ours),
            cell(sundials),
            ratio(sundials, ours),
            cell(plain_runs[0])
        )
        .unwrap();
        if with_c {
            write!(
                modules,
                " {} | {} | {} | {} |",
                cell(c[0]),
                cell(c[1]),
                ratio(ours, c[1]),
                ratio(plain_runs[0], c[1])
            )
            .unwrap();
        }
        modules.push('\n');
        if peer.is_some() {
            let reference =
                simulate(&to_tau_end(&scenes[0], first.tau_end, 1e-4)).expect("reference run").final_state.to_vec();
            let diffsol_run = r[r.len() - 1];
            let peer_runs = peer_runs.borrow();
            let peer_error = peer_runs.first().map_or(f64::NAN, |p| max_diff(&p.state, &reference));
            // The peer's fastest solve, its problem build left out.
            let solve_seconds =
                peer_runs.iter().map(|p| p.extra.first().copied().unwrap_or(f64::NAN)).fold(f64::INFINITY, f64::min);
            // bdf-band without events at rtol, rtol/10 and rtol/100: (label, run, error).
            let runs: Vec<_> = plain
                .iter()
                .zip(plain_runs)
                .zip(["rtol", "rtol/10", "rtol/100"])
                .map(|((s, run), label)| {
                    let state = simulate(s).expect("benchmark scene runs").final_state.to_vec();
                    (label, *run, max_diff(&state, &reference))
                })
                .collect();
            let solve = diffsol_run.map(|(_, steps)| (solve_seconds, steps));
            // The fastest bdf-band run at least as accurate as diffsol's.
            let matched = runs
                .iter()
                .filter(|(_, run, error)| run.is_some() && *error <= peer_error)
                .min_by(|a, b| a.1.unwrap().0.total_cmp(&b.1.unwrap().0))
                .map_or("none as accurate".to_string(), |(label, run, _)| format!("{}× ({label})", ratio(solve, *run)));
            let with_error = |(_, run, error): &(&str, Option<(f64, u64)>, f64)| format!("{}, {error:.1e}", cell(*run));
            writeln!(
                diffsol,
                "| {} | {} | {} | {} | {}, {peer_error:.1e} | {} | {}× | {matched} |",
                case.name,
                with_error(&runs[0]),
                with_error(&runs[1]),
                with_error(&runs[2]),
                cell(diffsol_run),
                solve.map_or("–".to_string(), |(t, _)| pretty(t)),
                ratio(diffsol_run, runs[0].1),
            )
            .unwrap();
        }
    }
    println!("{modules}");
    if peer.is_some() {
        println!("{diffsol}");
    }
}

/// Tolerance scales of the `bdf-band` runs without events: the first is the C program's work;
/// the diffsol table has all three, which bracket diffsol's error so that the two can be
/// compared at equal accuracy.
const SCALES: [f64; 3] = [1.0, 0.1, 0.01];

/// `s` by `bdf-band` with its tolerances scaled by `scale`, run to `tau_end` through the same
/// output times but without events, as the C program and the diffsol peer run: the runs of
/// [`SCALES`] and the reference for errors (scale 1e−4).
fn to_tau_end(s: &Scene, tau_end: f64, scale: f64) -> Scene {
    let mut t = s.clone();
    t.time.outputs = Some(s.output_times().into_iter().filter(|&v| v > 0.0 && v < tau_end).collect());
    t.time.output_count = None;
    t.time.end = Some(tau_end);
    t.time.stop_at_progress = None;
    t.time.stop_at_steady = None;
    t.solver = t.solver.with_configuration(Configuration::BDF_BAND);
    t.solver.rtol *= scale;
    t.solver.atol *= scale;
    t
}

fn pretty(seconds: f64) -> String {
    if seconds < 1.0 {
        format!("{:.2} ms", seconds * 1e3)
    } else {
        format!("{seconds:.3} s")
    }
}
