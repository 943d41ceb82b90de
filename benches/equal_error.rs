//! Equal-error benchmark (issue 16): `cargo bench --bench equal_error`.
//!
//! Work (wall and CPU time) against error for grainsort's `bdf-band` with both norms and its
//! peers on the same fitted-flux discretisation, all fed one input file per scene
//! (benches/common/mod.rs): the C program benches/c/fitted_flux.c on the -O2 CVODE of
//! benches/c/build-sundials.sh (Debian's when that is not built), diffsol's BDF
//! (benches/peers/diffsol/), and SciPy's LSODA and BDF and scikit-sundae's CVODE band
//! (benches/peers/scipy_peer.py). The error of a run is the largest |z_A − z_A,ref| over 40
//! log-spaced output times (the trajectory error) and max_i |X_i − X_ref,i| at the end (the
//! final-state error); the reference is `bdf-band` with the max norm at rtol 1e-13, atol 1e-15.
//! Each solver is run at rtol = 1e-1, 3e-2, 1e-2, … (atol = 1e-3·rtol) until its trajectory error is
//! below 1e-12 or a run takes longer than the budget; the work at fixed errors is interpolated
//! on each solver's log–log curve (its Pareto front). Writes equal-error.md (below the findings
//! written by hand at its top), .csv and .svg into docs/benchmarks/. Then the step-count study:
//! the C program with one of CVODE's settings changed at a time, on the scenes up to N = 1000.
//!
//! Environment: `EE_QUICK=1` for a smoke run of a few minutes (grids a quarter the size,
//! every other tolerance, written to target/ee-quick/); `EE_ONLY_GRAINSORT=1` for grainsort's
//! series and the C program alone (into docs/benchmarks/equal-error-grainsort/); `EE_BUDGET` seconds per run
//! (default 20, quick 3).

mod common;

use common::{c_program, diffsol_peer, output_within, run_program_within, write_discretisation, ProgramRun};
use cpu_time::ProcessTime;
use grainsort::discretise::FiniteVolume;
use grainsort::model::{centroids, Model};
use grainsort::solver::{integrate, integrator, Norm, Observer, Options, Problem};
use grainsort::Scene;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The line of equal-error.md after which the bench writes; the findings above it are kept.
const MARKER: &str = "<!-- Everything below is written by `cargo bench --bench equal_error`. -->";

/// Output times per run.
const OUTPUTS: usize = 40;
/// Runs are made tighter until their trajectory error is below this.
const FLOOR: f64 = 1e-12;
/// The errors at which the work is compared, and the range of the first target.
const ERRORS: [f64; 8] = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11];
const TARGET_RANGE: (f64, f64) = (1e-10, 1e-5);

struct Case {
    model: Model,
    slope: f64,
    cells: usize,
    tend: f64,
}

impl Case {
    fn label(&self) -> String {
        let model = if self.model == Model::Dry { "dry" } else { "wet" };
        format!("{model} {}°, N = {}, to τ = {:e}", self.slope, self.cells, self.tend)
    }
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Solver {
    /// `bdf-band` with this norm and, if given, `solver.jacobian_steps`.
    Grainsort(Norm, Option<u64>),
    /// The C program; `true` on the -O2 build.
    C(bool),
    Diffsol,
    Python(&'static str),
    /// The C program with one of [`VARIANTS`]' changes to CVODE's settings, for the step-count study.
    Study(usize),
}

/// The step-count study's baseline: CVODE's own defaults, where grainsort's differ
/// (`solver.jacobian_steps`).
const BASELINE: &[(&str, f64)] = &[("FF_JACFREQ", 51.0)];

/// The step-count study's variants of the C program: a label and its environment
/// (benches/c/fitted_flux.c) over [`BASELINE`], `FF_MAXSTEP` as a fraction of τ_end. The first
/// is the baseline.
const VARIANTS: [(&str, &[(&str, f64)]); 11] = [
    ("CVODE's defaults (rms norm, a Jacobian kept up to 51 steps)", &[]),
    ("max norm", &[("FF_MAXNORM", 1.0)]),
    ("max order 4", &[("FF_MAXORD", 4.0)]),
    ("max order 3", &[("FF_MAXORD", 3.0)]),
    ("max step τ_end/100", &[("FF_MAXSTEP", 0.01)]),
    ("nonlinear convergence coefficient 0.01", &[("FF_NLSCOEF", 0.01)]),
    ("nonlinear convergence coefficient 0.3", &[("FF_NLSCOEF", 0.3)]),
    ("linear setup every 5 steps", &[("FF_LSETUP", 5.0)]),
    ("linear setup every 50 steps", &[("FF_LSETUP", 50.0)]),
    ("new Jacobian at every setup", &[("FF_JACFREQ", 1.0)]),
    ("max step growth 3 (eta_max)", &[("FF_ETAMAX", 3.0)]),
];

impl Solver {
    fn name(self) -> String {
        match self {
            Solver::Grainsort(norm, None) => format!("bdf-band ({})", norm.name()),
            Solver::Grainsort(norm, Some(k)) => format!("bdf-band ({}, a Jacobian kept up to {k} steps)", norm.name()),
            Solver::C(true) => "C on -O2 CVODE".into(),
            Solver::C(false) => "C on Debian's CVODE".into(),
            Solver::Diffsol => "diffsol BDF (solve)".into(),
            Solver::Python("CVODE-band") => "scikit-sundae CVODE band".into(),
            Solver::Python(m) => format!("SciPy {m}"),
            Solver::Study(i) => format!("C, {}", VARIANTS[i].0),
        }
    }
}

/// One run of one solver at one tolerance.
struct Run {
    case: usize,
    solver: Solver,
    rtol: f64,
    /// Why there is no result, if there is none.
    failure: Option<String>,
    steps: Option<u64>,
    rhs_evals: Option<u64>,
    /// The fastest of the repeats; diffsol's solve alone (its whole run in `whole`).
    wall: f64,
    cpu: f64,
    whole: Option<f64>,
    trajectory_error: f64,
    final_error: f64,
}

/// What a solver returns: steps, rhs evaluations, wall, CPU, whole-run wall, and X at each output.
struct Outcome {
    steps: Option<u64>,
    rhs_evals: Option<u64>,
    wall: f64,
    cpu: f64,
    whole: Option<f64>,
    outputs: Vec<(f64, Vec<f64>)>,
}

/// Keeps the state at every output time.
#[derive(Default)]
struct Keep(Vec<(f64, Vec<f64>)>);

impl Observer for Keep {
    fn output(&mut self, t: f64, y: &[f64]) {
        self.0.push((t, y.to_vec()));
    }
}

/// grainsort's `bdf-band` on the operator, as the C program runs it: the same outputs, no events.
fn grainsort(op: &FiniteVolume, options: &Options, outputs: &[f64]) -> Result<Outcome, String> {
    let mut best: Option<Outcome> = None;
    for _ in 0..3 {
        let (start, cpu) = (Instant::now(), ProcessTime::now());
        let mut keep = Keep::default();
        let mut integ = integrator(Problem::new(op).with_projection(op), &(), options).map_err(|e| e.to_string())?;
        integrate(integ.as_mut(), outputs.iter().copied(), &[], &[], &mut keep).map_err(|e| e.to_string())?;
        let (wall, cpu) = (start.elapsed().as_secs_f64(), cpu.elapsed().as_secs_f64());
        let stats = integ.stats();
        if best.as_ref().is_none_or(|b| wall < b.wall) {
            let (steps, rhs_evals) = (Some(stats.steps), Some(stats.rhs_evals));
            best = Some(Outcome { steps, rhs_evals, wall, cpu, whole: None, outputs: keep.0 });
        }
        // Repeat only short runs: the machine is shared, and the counters do not change.
        if wall > 0.3 {
            break;
        }
    }
    best.ok_or_else(|| "no run".into())
}

fn program(run: ProgramRun, solve_only: bool) -> Outcome {
    let rhs_evals = (!solve_only).then(|| run.extra.first().map(|&v| v as u64)).flatten();
    let (wall, whole) = if solve_only { (run.extra[0], Some(run.seconds)) } else { (run.seconds, None) };
    Outcome { steps: Some(run.steps), rhs_evals, wall, cpu: run.cpu_seconds(), whole, outputs: run.outputs }
}

/// The Python peers' runs of `method` on `data`, the fastest of `repeats`.
fn python(data: &Path, method: &str, repeats: usize, timeout: f64) -> Result<Outcome, String> {
    let mut command = Command::new("benches/peers/run.sh");
    command.arg(data).args(std::iter::repeat_n(method, repeats));
    let text = output_within(&mut command, Some(timeout)).ok_or("did not finish")?;
    let mut best: Option<Outcome> = None;
    for v in text.lines().filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok()) {
        if v["success"].as_bool() != Some(true) {
            return Err("the solver reported a failure".into());
        }
        let parse = || -> Option<Outcome> {
            let t = v["t"].as_array()?.iter().map(|e| e.as_f64()).collect::<Option<Vec<f64>>>()?;
            let xs = v["xs"]
                .as_array()?
                .iter()
                .map(|x| x.as_array()?.iter().map(|e| e.as_f64()).collect::<Option<Vec<f64>>>());
            let outputs = t.into_iter().zip(xs).map(|(t, x)| Some((t, x?))).collect::<Option<Vec<_>>>()?;
            let (wall, cpu) = (v["wall_seconds"].as_f64()?, v["cpu_seconds"].as_f64()?);
            Some(Outcome { steps: None, rhs_evals: v["nfev"].as_u64(), wall, cpu, whole: None, outputs })
        };
        let o = parse().ok_or("unreadable output")?;
        if best.as_ref().is_none_or(|b| o.wall < b.wall) {
            best = Some(o);
        }
    }
    best.ok_or_else(|| format!("{method} did not run"))
}

/// The scene's operator and what z_A needs: centres, widths, c(z) and the size ratio.
struct Setup {
    op: FiniteVolume,
    z: Vec<f64>,
    widths: Vec<f64>,
    conc: Vec<f64>,
    size_ratio: f64,
}

impl Setup {
    fn new(case: &Case) -> Setup {
        let mut scene = Scene::default();
        (scene.physics.model, scene.physics.slope_deg) = (case.model, case.slope);
        scene.grid.cells = case.cells;
        let scene = scene.resolved();
        let physics = scene.physics;
        let co = physics.coefficients();
        let op = FiniteVolume::new(&physics, &co, scene.grid().expect("a valid grid"));
        let (z, widths) = (op.grid().centres().to_vec(), op.grid().widths().to_vec());
        let conc = z.iter().map(|&z| physics.concentration(co.c, z)).collect();
        Setup { op, z, widths, conc, size_ratio: physics.size_ratio }
    }

    fn z_a(&self, x: &[f64]) -> f64 {
        centroids(x, &self.z, &self.widths, &self.conc, self.size_ratio).z_a
    }

    /// Trajectory and final-state errors against the reference; NaN where the outputs differ.
    fn errors(&self, outputs: &[(f64, Vec<f64>)], reference: &[(f64, Vec<f64>)]) -> (f64, f64) {
        if outputs.len() != reference.len()
            || outputs.iter().zip(reference).any(|(a, b)| (a.0 - b.0).abs() > 1e-9 * b.0 || a.1.len() != b.1.len())
        {
            return (f64::NAN, f64::NAN);
        }
        let trajectory =
            outputs.iter().zip(reference).map(|(a, b)| (self.z_a(&a.1) - self.z_a(&b.1)).abs()).fold(0.0, f64::max);
        let last = |o: &[(f64, Vec<f64>)]| o.last().map(|l| l.1.clone()).unwrap_or_default();
        (trajectory, common::max_diff(&last(outputs), &last(reference)))
    }
}

fn main() {
    let quick = std::env::var_os("EE_QUICK").is_some();
    let only_grainsort = std::env::var_os("EE_ONLY_GRAINSORT").is_some();
    let budget: f64 =
        std::env::var("EE_BUDGET").ok().and_then(|v| v.parse().ok()).unwrap_or(if quick { 3.0 } else { 20.0 });
    let out: PathBuf = match (quick, only_grainsort) {
        (true, _) => "target/ee-quick".into(),
        (false, true) => "docs/benchmarks/equal-error-grainsort".into(),
        (false, false) => "docs/benchmarks".into(),
    };
    std::fs::create_dir_all(&out).expect("output directory");
    let load_before = load_average();
    let started = Instant::now();
    let scale = if quick { 4 } else { 1 };
    let cases: Vec<Case> = [
        (Model::Dry, 25.0, 200, 3000.0),
        (Model::Dry, 15.0, 1000, 2e4),
        (Model::Dry, 20.0, 20_000, 5000.0),
        (Model::Wet, 15.0, 1000, 1e4),
    ]
    .into_iter()
    .map(|(model, slope, cells, tend)| Case { model, slope, cells: cells / scale, tend })
    .collect();
    // Half decades, 1e-1, 3e-2, 1e-2, … 1e-12: across a whole decade a curve that bends is read
    // far off by the interpolation between its two runs (grainsort's error falls 500-fold
    // from rtol 1e-3 to 1e-4 on the wet scene), and the loosest runs bound what a peer costs.
    let half_decade = |k: usize| format!("{}e-{}", if k.is_multiple_of(2) { 1 } else { 3 }, k.div_ceil(2));
    let rtols: Vec<f64> =
        (2..=24).step_by(if quick { 4 } else { 1 }).map(|k| half_decade(k).parse().expect("a number")).collect();

    let release = c_program(true);
    let c = release.clone().map(|p| (p, true)).or_else(|| c_program(false).map(|p| (p, false)));
    let diffsol = diffsol_peer();
    let versions = output_within(Command::new("benches/peers/run.sh").arg("--check"), None)
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .unwrap_or_default();
    let version = |name: &str| versions[name].as_str().map(str::to_string);
    let mut solvers = vec![
        Solver::Grainsort(Norm::Rms, None),
        Solver::Grainsort(Norm::Max, None),
        Solver::Grainsort(Norm::Rms, Some(51)),
    ];
    solvers.extend(c.as_ref().map(|c| Solver::C(c.1)));
    if !only_grainsort {
        solvers.extend(diffsol.as_ref().map(|_| Solver::Diffsol));
        if version("scipy").is_some() {
            solvers.extend([Solver::Python("LSODA"), Solver::Python("BDF")]);
        }
        if version("sksundae").is_some() {
            solvers.push(Solver::Python("CVODE-band"));
        }
    }

    let mut runs: Vec<Run> = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    for (ci, case) in cases.iter().enumerate() {
        let setup = Setup::new(case);
        let outputs: Vec<f64> = (0..OUTPUTS)
            .map(|k| case.tend * 10f64.powf(-3.0 * (OUTPUTS - 1 - k) as f64 / (OUTPUTS - 1) as f64))
            .collect();
        let reference_at = |rtol: f64| {
            let options = Options { rtol, atol: rtol * 1e-2, norm: Norm::Max, ..Options::default() };
            grainsort(&setup.op, &options, &outputs).expect("the reference run")
        };
        let reference = reference_at(1e-13);
        let check = reference_at(1e-12);
        let (ref_trajectory, ref_final) = setup.errors(&check.outputs, &reference.outputs);
        notes.push(format!(
            "{}: reference {} steps, {:.2} s; the rtol 1e-12 run differs from it by {ref_trajectory:.1e} in z_A \
             and {ref_final:.1e} in X",
            case.label(),
            reference.steps.unwrap_or(0),
            reference.wall,
        ));
        eprintln!("{}", notes.last().expect("just pushed"));
        // The study on the scenes up to N = 1000.
        let study =
            (0..VARIANTS.len()).map(Solver::Study).filter(|_| c.is_some() && case.cells <= 1000 && !only_grainsort);
        for solver in solvers.iter().copied().chain(study) {
            // The study compares settings at whole decades.
            let decade = |rtol: f64| rtol.log10().fract().abs() < 1e-9;
            for &rtol in rtols.iter().filter(|&&r| !matches!(solver, Solver::Study(_)) || decade(r)) {
                let atol = 1e-3 * rtol;
                let data = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                    .join(format!("target/c/ee-{ci}-{}.txt", if quick { "quick" } else { "full" }));
                write_discretisation(&setup.op, rtol, atol, case.tend, &outputs, &data);
                let timeout = 4.0 * budget + 60.0;
                let repeats = if case.cells > 2000 { 1 } else { 3 };
                let result = match solver {
                    Solver::Grainsort(norm, jacobian_steps) => {
                        let options = Options { rtol, atol, norm, jacobian_steps, ..Options::default() };
                        grainsort(&setup.op, &options, &outputs)
                    }
                    Solver::C(_) | Solver::Study(_) => {
                        let exe = &c.as_ref().expect("a C program").0;
                        let mut command = Command::new(exe);
                        command.arg(&data).arg(repeats.to_string());
                        if let Solver::Study(i) = solver {
                            for &(name, value) in BASELINE.iter().chain(VARIANTS[i].1) {
                                let value = if name == "FF_MAXSTEP" { value * case.tend } else { value };
                                command.env(name, format!("{value:e}"));
                            }
                        }
                        run_program_within(&mut command, Some(timeout))
                            .map(|r| program(r, false))
                            .ok_or("failed".into())
                    }
                    Solver::Diffsol => {
                        let mut command = Command::new(diffsol.as_ref().expect("the diffsol peer"));
                        command.arg(&data).arg(repeats.to_string());
                        run_program_within(&mut command, Some(timeout)).map(|r| program(r, true)).ok_or("failed".into())
                    }
                    Solver::Python(method) => python(&data, method, repeats, timeout),
                };
                let run = match result {
                    Ok(o) => {
                        let (trajectory_error, final_error) = setup.errors(&o.outputs, &reference.outputs);
                        Run {
                            case: ci,
                            solver,
                            rtol,
                            failure: None,
                            steps: o.steps,
                            rhs_evals: o.rhs_evals,
                            wall: o.wall,
                            cpu: o.cpu,
                            whole: o.whole,
                            trajectory_error,
                            final_error,
                        }
                    }
                    Err(e) => Run {
                        case: ci,
                        solver,
                        rtol,
                        failure: Some(e),
                        steps: None,
                        rhs_evals: None,
                        wall: f64::NAN,
                        cpu: f64::NAN,
                        whole: None,
                        trajectory_error: f64::NAN,
                        final_error: f64::NAN,
                    },
                };
                eprintln!(
                    "{} | {} | rtol {rtol:e}: {:.4} s (cpu {:.4}), errors {:.2e} / {:.2e}{}",
                    case.label(),
                    solver.name(),
                    run.wall,
                    run.cpu,
                    run.trajectory_error,
                    run.final_error,
                    run.failure.as_deref().map_or(String::new(), |f| format!(" ({f})"))
                );
                // diffsol's O(N²) build is left out here as in its work.
                let stop = run.trajectory_error < FLOOR
                    || run.wall > budget
                    || run.failure.as_deref() == Some("did not finish");
                runs.push(run);
                if stop {
                    break;
                }
            }
        }
    }
    let load_after = load_average();
    let minutes = started.elapsed().as_secs_f64() / 60.0;
    write_csv(&out.join("equal-error.csv"), &cases, &runs);
    plot(&out.join("equal-error.svg"), &cases, &solvers, &runs).expect("SVG written");
    let info = RunInfo {
        notes,
        budget,
        load: (load_before, load_after, minutes),
        versions: (version("scipy"), version("sksundae")),
        quick,
    };
    let md = markdown(&cases, &solvers, &runs, &info);
    // The hand-written findings above the marker stay; the rest is rewritten.
    let path = out.join("equal-error.md");
    let kept = std::fs::read_to_string(&path)
        .ok()
        .and_then(|old| old.find(MARKER).map(|i| old[..i + MARKER.len()].to_string()))
        .unwrap_or_else(|| format!("# Equal-error benchmark\n\n{MARKER}"));
    std::fs::write(&path, format!("{kept}\n\n{md}")).expect("markdown written");
    eprintln!("wrote {}/equal-error.{{md,csv,svg}}", out.display());
}

/// The 1-minute load average, from /proc.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default().split_whitespace().next().unwrap_or("?").to_string()
}

fn write_csv(path: &Path, cases: &[Case], runs: &[Run]) {
    let mut text = String::from(
        "scene,solver,rtol,atol,failure,steps,rhs_evals,wall_seconds,cpu_seconds,whole_run_seconds,trajectory_error,final_error\n",
    );
    let opt = |v: Option<u64>| v.map_or(String::new(), |v| v.to_string());
    for r in runs {
        writeln!(
            text,
            "\"{}\",{},{:e},{:e},{},{},{},{:e},{:e},{},{:e},{:e}",
            cases[r.case].label(),
            r.solver.name(),
            r.rtol,
            1e-3 * r.rtol,
            r.failure.as_deref().unwrap_or(""),
            opt(r.steps),
            opt(r.rhs_evals),
            r.wall,
            r.cpu,
            r.whole.map_or(String::new(), |w| format!("{w:e}")),
            r.trajectory_error,
            r.final_error
        )
        .expect("a String");
    }
    std::fs::write(path, text).expect("CSV written");
}

/// The work a solver needs for error `target`, from its runs' (error, work) points.
#[derive(Clone, Copy, Debug)]
enum Work {
    /// Interpolated on the log–log Pareto front.
    At(f64),
    /// Its loosest run was already more accurate: at most this.
    AtMost(f64),
    /// No run was this accurate.
    Unreached,
}

impl Work {
    fn value(self) -> Option<f64> {
        match self {
            Work::At(v) | Work::AtMost(v) => Some(v),
            Work::Unreached => None,
        }
    }
}

fn work_at(points: &[(f64, f64)], target: f64) -> Work {
    let mut sorted: Vec<(f64, f64)> =
        points.iter().copied().filter(|p| p.0.is_finite() && p.0 > 0.0 && p.1.is_finite()).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The front: each point cheaper than every more accurate one.
    let mut front: Vec<(f64, f64)> = Vec::new();
    for p in sorted {
        if front.last().is_none_or(|q| p.1 < q.1) {
            front.push(p);
        }
    }
    let Some(first) = front.first() else { return Work::Unreached };
    if target < first.0 {
        return Work::Unreached;
    }
    for w in front.windows(2) {
        let (a, b) = (w[0], w[1]);
        if a.0 <= target && target <= b.0 {
            let s = (target.ln() - a.0.ln()) / (b.0.ln() - a.0.ln());
            return Work::At((a.1.ln() + s * (b.1.ln() - a.1.ln())).exp());
        }
    }
    let last = front.last().expect("not empty");
    if target == last.0 {
        Work::At(last.1)
    } else {
        Work::AtMost(last.1)
    }
}

fn points(runs: &[Run], case: usize, solver: Solver, final_state: bool, cpu: bool) -> Vec<(f64, f64)> {
    runs.iter()
        .filter(|r| r.case == case && r.solver == solver && r.failure.is_none())
        .map(|r| (if final_state { r.final_error } else { r.trajectory_error }, if cpu { r.cpu } else { r.wall }))
        .collect()
}

fn fmt_work(w: Work) -> String {
    let s = |v: f64| if v < 1.0 { format!("{:.2} ms", v * 1e3) } else { format!("{v:.2} s") };
    match w {
        Work::At(v) => s(v),
        Work::AtMost(v) => format!("≤ {}", s(v)),
        Work::Unreached => "–".into(),
    }
}

/// `peer / grainsort`, with `≤`/`≥` where one side is a bound.
fn fmt_ratio(peer: Work, ours: Work) -> String {
    match (peer, ours) {
        (Work::At(p), Work::At(o)) => format!("{:.2}×", p / o),
        (Work::AtMost(p), Work::At(o) | Work::AtMost(o)) => format!("≤ {:.2}×", p / o),
        (Work::At(p), Work::AtMost(o)) => format!("≥ {:.2}×", p / o),
        _ => "–".into(),
    }
}

/// What the report says about the run besides its runs.
struct RunInfo {
    notes: Vec<String>,
    budget: f64,
    /// Load average at the start and the end, and the minutes the run took.
    load: (String, String, f64),
    /// SciPy's and scikit-sundae's versions, when installed.
    versions: (Option<String>, Option<String>),
    quick: bool,
}

fn markdown(cases: &[Case], solvers: &[Solver], runs: &[Run], info: &RunInfo) -> String {
    let RunInfo { notes, budget, load: (load_before, load_after, minutes), versions: (scipy, sundae), quick } = info;
    let mut md = String::new();
    let command = if *quick { "EE_QUICK=1 cargo bench --bench equal_error" } else { "cargo bench --bench equal_error" };
    writeln!(md, "## Measurements (generated)\n").unwrap();
    writeln!(
        md,
        "`{command}`, one run of {minutes:.0} minutes on the shared 2-core machine (load average {load_before} at the \
         start, {load_after} at the end: other jobs were running). grainsort {}, SUNDIALS 6.4.1. Every solver \
         integrates the same fitted-flux finite volumes (one input file per scene, benches/common/mod.rs) from X(0) \
         to τ_end with {OUTPUTS} outputs log-spaced over the last three decades of τ, at rtol = 1e-1, 3e-2, 1e-2, \
         3e-3, … (half decades; the setting study at whole decades) and atol = 1e-3·rtol, made tighter until its trajectory error is below {FLOOR:e} or a run takes longer than \
         {budget} s.\n",
        env!("CARGO_PKG_VERSION")
    )
    .unwrap();
    writeln!(
        md,
        "- **Errors.** Trajectory error: the largest |z_A − z_A,ref| over the outputs. Final-state error: \
         max_i |X_i − X_ref,i| at τ_end. The reference is `bdf-band` with the max norm at rtol 1e-13, atol 1e-15.\n\
         - **Work.** Wall time of the integration (the best of three in one process for N ≤ 1000; one run at \
         N = 20 000), and beside it the CPU time of that run. Python start-up and the building of inputs are \
         left out. For diffsol the work is its solve alone, without the O(N²) detection of the Jacobian's \
         pattern in its problem build (the CSV's `whole_run_seconds` has the whole run).\n\
         - **Solvers.** `bdf-band (rms)` is grainsort's default; `bdf-band (max)` is `solver.norm = \"max\"`. \
         Both are run as the C program runs CVODE: the same outputs, no event functions. `C on -O2 CVODE` is \
         benches/c/fitted_flux.c on the Release build of Debian's SUNDIALS source (benches/c/build-sundials.sh) \
         with SUNDIALS' own vector and band LU and grainsort's analytic Jacobian and projection. diffsol 0.19's \
         BDF gets the right-hand side and J·v (benches/peers/diffsol/). SciPy {}: `solve_ivp(method=\"LSODA\", \
         lband=1, uband=1)` and `solve_ivp(method=\"BDF\", jac_sparsity=tridiagonal)`, with a NumPy right-hand \
         side and finite-difference Jacobians. {}\n\
         - **Ratios** are taken at fixed errors, each solver's work interpolated linearly in log–log between \
         the two runs on its Pareto front (runs cheaper than every more accurate one) that bracket the error: \
         not at fixed tolerances. `≤` marks a solver whose loosest run was already more accurate (its work \
         there bounds it); `–` an error it did not reach.\n",
        scipy.as_deref().unwrap_or("(not installed: its columns are left out)"),
        match sundae {
            Some(v) => format!(
                "scikit-sundae {v} installs with pip here: its CVODE (BDF) with `linsolver=\"band\", lband=1, \
                 uband=1` and SUNDIALS' difference-quotient band Jacobian, the right-hand side the same NumPy code."
            ),
            None => "scikit-sundae did not install with pip here: its column is left out.".into(),
        }
    )
    .unwrap();
    writeln!(md, "Reference runs:\n").unwrap();
    for n in notes {
        writeln!(md, "- {n}.").unwrap();
    }
    let ours = |case: usize, cpu: bool, e: f64| {
        [Norm::Rms, Norm::Max].map(|norm| work_at(&points(runs, case, Solver::Grainsort(norm, None), false, cpu), e))
    };
    let best = |w: [Work; 2]| match (w[0].value(), w[1].value()) {
        (Some(a), Some(b)) if b < a => w[1],
        (Some(_), _) => w[0],
        _ => w[1],
    };

    writeln!(md, "\n### Targets\n").unwrap();
    let (lo, hi) = TARGET_RANGE;
    let in_range: Vec<f64> = ERRORS.iter().copied().filter(|&e| e >= lo && e <= hi).collect();
    let mut lsoda_min: Vec<String> = Vec::new();
    let mut diffsol_min: Vec<String> = Vec::new();
    for (ci, case) in cases.iter().enumerate() {
        // grainsort's faster norm at each error, or the default (rms) alone.
        let ratios = |peer: Solver, cpu: bool, rms_only: bool| -> Vec<(f64, Option<f64>)> {
            in_range
                .iter()
                .map(|&e| {
                    let both = ours(ci, cpu, e);
                    let o = if rms_only { both[0] } else { best(both) };
                    let p = work_at(&points(runs, ci, peer, false, cpu), e);
                    (e, p.value().zip(o.value()).map(|(p, o)| p / o))
                })
                .collect()
        };
        let summary = |peer: Solver| -> String {
            let lowest = |cpu: bool, rms_only: bool| {
                let r = ratios(peer, cpu, rms_only);
                let known: Vec<(f64, f64)> = r.iter().filter_map(|(e, v)| v.map(|v| (*e, v))).collect();
                match known.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
                    Some((e, v)) => {
                        format!("lowest {v:.2}× (at {e:.0e}; {} of {} errors reached)", known.len(), r.len())
                    }
                    None => "not measured".into(),
                }
            };
            format!(
                "wall time {}, CPU time {}; the default norm (rms) alone: wall time {}",
                lowest(false, false),
                lowest(true, false),
                lowest(false, true)
            )
        };
        if solvers.contains(&Solver::Python("LSODA")) {
            lsoda_min.push(format!("   - {}: {}", case.label(), summary(Solver::Python("LSODA"))));
        }
        if solvers.contains(&Solver::Diffsol) {
            diffsol_min.push(format!("   - {}: {}", case.label(), summary(Solver::Diffsol)));
        }
    }
    writeln!(
        md,
        "1. ≥ 5× faster than SciPy's LSODA at every error from 1e-5 to 1e-10 on every scene (wall time, \
         grainsort's faster norm at each error; the ratio is LSODA's time over grainsort's):"
    )
    .unwrap();
    lsoda_min.iter().for_each(|l| writeln!(md, "{l}").unwrap());
    writeln!(md, "2. Ahead of diffsol's BDF (its solve alone) at equal error at every N (ratio > 1 is ahead):")
        .unwrap();
    diffsol_min.iter().for_each(|l| writeln!(md, "{l}").unwrap());
    writeln!(md, "3. At or below the C program on the -O2 CVODE at equal settings (bdf-band (rms) / C, same rtol):")
        .unwrap();
    for (ci, case) in cases.iter().enumerate() {
        // rtol, wall-time ratio, CPU-per-step ratio, and both step counts.
        type Pair = (f64, f64, f64, Option<(u64, u64)>);
        let pairs: Vec<Pair> = runs
            .iter()
            .filter(|r| r.case == ci && r.solver == Solver::Grainsort(Norm::Rms, None) && r.failure.is_none())
            .filter_map(|r| {
                let c = runs.iter().find(|c| {
                    c.case == ci && matches!(c.solver, Solver::C(_)) && c.rtol == r.rtol && c.failure.is_none()
                })?;
                let per_step = |r: &Run| r.cpu / r.steps.unwrap_or(1) as f64;
                Some((r.rtol, r.wall / c.wall, per_step(r) / per_step(c), r.steps.zip(c.steps)))
            })
            .collect();
        let worst = pairs.iter().max_by(|a, b| a.1.total_cmp(&b.1));
        let worst_step = pairs.iter().map(|p| p.2).fold(0.0, f64::max);
        let differ: Vec<String> = pairs
            .iter()
            .filter_map(|p| p.3.filter(|(a, b)| a != b).map(|(a, b)| format!("{a} vs {b} at {:.0e}", p.0)))
            .collect();
        match worst {
            Some(&(rtol, ratio, _, _)) => writeln!(
                md,
                "   - {}: wall time highest {ratio:.2} (at rtol {rtol:.0e}) over {} tolerances, CPU time per step \
                 highest {worst_step:.2}; {}",
                case.label(),
                pairs.len(),
                if differ.is_empty() {
                    "the same step counts at every one".to_string()
                } else {
                    format!("step counts differ ({}), rounding in the other band LU", differ.join(", "))
                }
            )
            .unwrap(),
            None => writeln!(md, "   - {}: not measured", case.label()).unwrap(),
        }
    }

    for (ci, case) in cases.iter().enumerate() {
        writeln!(md, "\n### {}\n", case.label()).unwrap();
        writeln!(md, "Wall time at fixed trajectory error (CPU time in brackets) and peer / grainsort ratios (grainsort's faster norm):\n").unwrap();
        let mut head = String::from("| error |");
        let mut rule = String::from("|---|");
        for s in solvers {
            write!(head, " {} |", s.name()).unwrap();
            rule += "---|";
        }
        for s in solvers.iter().filter(|s| !matches!(s, Solver::Grainsort(..))) {
            write!(head, " {} / bdf-band |", s.name()).unwrap();
            rule += "---|";
        }
        writeln!(md, "{head}\n{rule}").unwrap();
        for &e in &ERRORS {
            let mut line = format!("| {e:.0e} |");
            let o = best(ours(ci, false, e));
            for &s in solvers {
                let (w, c) =
                    (work_at(&points(runs, ci, s, false, false), e), work_at(&points(runs, ci, s, false, true), e));
                let cpu = c.value().map_or(String::new(), |_| format!(" ({})", fmt_work(c)));
                write!(line, " {}{cpu} |", fmt_work(w)).unwrap();
            }
            for &s in solvers.iter().filter(|s| !matches!(s, Solver::Grainsort(..))) {
                write!(line, " {} |", fmt_ratio(work_at(&points(runs, ci, s, false, false), e), o)).unwrap();
            }
            writeln!(md, "{line}").unwrap();
        }
        writeln!(md, "\nAt fixed final-state error (wall time):\n").unwrap();
        let mut head = String::from("| error |");
        let mut rule = String::from("|---|");
        for s in solvers {
            write!(head, " {} |", s.name()).unwrap();
            rule += "---|";
        }
        writeln!(md, "{head}\n{rule}").unwrap();
        for &e in &ERRORS {
            let mut line = format!("| {e:.0e} |");
            for &s in solvers {
                write!(line, " {} |", fmt_work(work_at(&points(runs, ci, s, true, false), e))).unwrap();
            }
            writeln!(md, "{line}").unwrap();
        }
    }

    md += &study_markdown(cases, runs);

    writeln!(md, "\n### All runs\n").unwrap();
    writeln!(md, "| scene | solver | rtol | steps | rhs evals | wall s | cpu s | trajectory error | final error |")
        .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|").unwrap();
    for r in runs {
        let opt = |v: Option<u64>| v.map_or("–".into(), |v| v.to_string());
        match &r.failure {
            Some(f) => writeln!(
                md,
                "| {} | {} | {:.0e} | – | – | – | – | {f} | |",
                cases[r.case].label(),
                r.solver.name(),
                r.rtol
            )
            .unwrap(),
            None => writeln!(
                md,
                "| {} | {} | {:.0e} | {} | {} | {:.4} | {:.4} | {:.2e} | {:.2e} |",
                cases[r.case].label(),
                r.solver.name(),
                r.rtol,
                opt(r.steps),
                opt(r.rhs_evals),
                r.wall,
                r.cpu,
                r.trajectory_error,
                r.final_error
            )
            .unwrap(),
        }
    }
    md
}

/// The step-count study: steps and wall time of each variant at fixed trajectory errors.
fn study_markdown(cases: &[Case], runs: &[Run]) -> String {
    let mut md = String::new();
    let errors = [1e-6, 1e-8, 1e-10];
    writeln!(
        md,
        "\n### Step-count study\n\nThe C program on the -O2 CVODE (the same steps as `bdf-band`) with one of CVODE's \
         settings changed at a time, swept over the same tolerances; steps and CPU time (steadier than wall time \
         on the loaded machine) at fixed trajectory error, interpolated as above, and the CPU time against the \
         baseline's.\n"
    )
    .unwrap();
    for (ci, case) in cases.iter().enumerate() {
        if !runs.iter().any(|r| r.case == ci && matches!(r.solver, Solver::Study(_))) {
            continue;
        }
        writeln!(md, "\n#### {}\n", case.label()).unwrap();
        let mut head = String::from("| variant |");
        for e in errors {
            write!(head, " steps at {e:.0e} |").unwrap();
        }
        for e in errors {
            write!(head, " CPU at {e:.0e} (vs baseline) |").unwrap();
        }
        writeln!(md, "{head}\n|---|{}", "---|".repeat(2 * errors.len())).unwrap();
        let steps = |i: usize| -> Vec<(f64, f64)> {
            runs.iter()
                .filter(|r| r.case == ci && r.solver == Solver::Study(i) && r.failure.is_none())
                .filter_map(|r| Some((r.trajectory_error, r.steps? as f64)))
                .collect()
        };
        for (i, (label, _)) in VARIANTS.iter().enumerate() {
            let mut line = format!("| {label} |");
            for e in errors {
                let w = work_at(&steps(i), e);
                write!(
                    line,
                    " {} |",
                    w.value().map_or("–".into(), |v| format!(
                        "{}{v:.0}",
                        if matches!(w, Work::AtMost(_)) { "≤ " } else { "" }
                    ))
                )
                .unwrap();
            }
            for e in errors {
                let w = work_at(&points(runs, ci, Solver::Study(i), false, true), e);
                let base = work_at(&points(runs, ci, Solver::Study(0), false, true), e);
                write!(line, " {} ({}) |", fmt_work(w), fmt_ratio(w, base)).unwrap();
            }
            writeln!(md, "{line}").unwrap();
        }
    }
    md
}

/// Wall time against trajectory error (top row) and final-state error (bottom row), one column per scene.
fn plot(path: &Path, cases: &[Case], solvers: &[Solver], runs: &[Run]) -> Result<(), Box<dyn std::error::Error>> {
    let width = 500 * cases.len() as u32;
    let root = SVGBackend::new(path, (width, 960)).into_drawing_area();
    root.fill(&WHITE)?;
    // The legend in a strip of its own above the panels, four entries to a row, where it
    // covers no data.
    let (legend, body) = root.split_vertically(60);
    let column = width as i32 / 4;
    for (i, solver) in solvers.iter().enumerate() {
        let (x, y) = (20 + column * (i as i32 % 4), 15 + 25 * (i as i32 / 4));
        let color = Palette99::pick(i).mix(1.0);
        legend.draw(&PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2)))?;
        legend.draw(&Circle::new((x + 12, y), 3, color.filled()))?;
        legend.draw(&Text::new(solver.name(), (x + 32, y - 7), ("sans-serif", 15)))?;
    }
    let panels = body.split_evenly((2, cases.len()));
    for (k, panel) in panels.iter().enumerate() {
        let (final_state, ci) = (k >= cases.len(), k % cases.len());
        let series: Vec<(usize, Vec<(f64, f64)>)> = solvers
            .iter()
            .enumerate()
            .map(|(i, &s)| {
                let mut p: Vec<(f64, f64)> = points(runs, ci, s, final_state, false)
                    .into_iter()
                    .filter(|p| p.0 > 0.0 && p.0.is_finite() && p.1 > 0.0)
                    .collect();
                p.sort_by(|a, b| a.0.total_cmp(&b.0));
                (i, p)
            })
            .collect();
        let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.1.iter().copied()).collect();
        if all.is_empty() {
            continue;
        }
        let (x0, x1) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (y0, y1) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let mut chart = ChartBuilder::on(panel)
            .caption(cases[ci].label(), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d((x0 / 3.0..x1 * 3.0).log_scale(), (y0 / 2.0..y1 * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc(if final_state {
                "final-state error, max |X − X_ref|"
            } else {
                "trajectory error, max |z_A − z_A,ref|"
            })
            .y_desc("wall time (s)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (i, pts) in series {
            if pts.is_empty() {
                continue;
            }
            let color = Palette99::pick(i).mix(1.0);
            chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
    }
    root.present()?;
    Ok(())
}
