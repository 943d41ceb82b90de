//! The `grainsort` command line.
//!
//! Exit codes mean the same in every subcommand: 0 success, 1 a computation or a file failed
//! (what could be computed and written was kept), 2 bad input or usage, with nothing computed.
//! A failure prints one line on stderr.

#[macro_use]
mod print;
mod compare;
mod fit;
mod progress;
mod sensitivity;
mod slurm;
mod stress;
mod sweep;

use clap::{Args, CommandFactory, Parser, Subcommand};
use grainsort::output::{plot_dir, prepare, write_run, write_steady, write_verified_run, Contents};
use grainsort::verify::{AccuracyError, Estimate, VerifyError};
use grainsort::ErrorEstimate;
use grainsort::{simulate_with, steady_state, Error, Failure, Scene, Solution, Warning};
use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Vertical sorting of two-grain mixtures in steep collisional flows.
#[derive(Parser)]
#[command(version = concat!(env!("CARGO_PKG_VERSION"), " (SUNDIALS ", env!("GRAINSORT_SUNDIALS"), ")"), about)]
struct Cli {
    /// No progress indicator.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Integrate a scene in time and write profiles, centroids and a summary.
    Run(RunArgs),
    /// Write the closed-form steady state only, with no time integration.
    Steady(SceneArgs),
    /// Run a scene with the sensitivities of its results to physical parameters; write the
    /// run, sensitivity.json, sensitivity.csv and the tornado chart tornado.svg.
    Sensitivity(sensitivity::SensitivityArgs),
    /// Fit free physical parameters of a scene to measured profiles or centroid histories;
    /// write fit.json, fitted.toml (the scene with the estimates) and fit.svg.
    Fit(fit::FitArgs),
    /// Run a scene with several methods; compare steps, work, wall time and error.
    Compare(compare::CompareArgs),
    /// Run the stability grid (slopes 10°–40°, extreme ratios, long horizons) in parallel; write stress.csv and stress.svg.
    Stress(stress::StressArgs),
    /// Run a sweep file's scenes in parallel, appending each to DIR/results.jsonl; a rerun
    /// skips the scenes already there.
    Sweep(sweep::SweepArgs),
    /// Join the results of sweep shards into one directory, keeping the newest record of each scene.
    Merge(sweep::MergeArgs),
    /// Write SLURM job scripts that run a sweep as a job array and merge its shards.
    Slurm(slurm::SlurmArgs),
    /// Draw the SVG plots of a run or sweep directory from its CSV and JSONL files.
    Plot(PlotArgs),
}

#[derive(Args)]
struct PlotArgs {
    /// Directory written by `run` or `sweep`.
    dir: PathBuf,
    /// Plot the centroids against log τ.
    #[arg(long)]
    log_tau: bool,
    /// Title of the figures, before what they show and the scene.
    #[arg(long)]
    title: Option<String>,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Also estimate the error of the results (spatial and temporal parts) by reruns on 2N
    /// cells and at tighter tolerances; written to summary.json's `error_estimate`.
    #[arg(long)]
    verify: bool,
    /// Refine the grid and the tolerances until the estimated relative error of every t_p and
    /// final centroid is at most EPS, in (0, 1): the scene key `accuracy`.
    #[arg(long, value_name = "EPS")]
    accuracy: Option<f64>,
}

#[derive(Args)]
struct SceneArgs {
    /// Scene file (TOML); the embedded default scene when absent.
    scene: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Override a scene key, e.g. `--set slope_deg=15 --set grid.cells=800`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

/// How a command failed: the one line it prints on stderr, and so its exit code.
pub enum Exit {
    /// Bad input or usage (exit 2): nothing was computed.
    BadInput(String),
    /// A computation or a file failed (exit 1); what could be computed and written was kept.
    Failed(String),
}

/// What a subcommand ends with.
pub type Outcome = Result<(), Exit>;

fn load(args: &SceneArgs) -> Result<Scene, Exit> {
    load_with(args, &[])
}

/// The scene with `extra` overrides after the `--set` ones.
fn load_with(args: &SceneArgs, extra: &[String]) -> Result<Scene, Exit> {
    let text = match &args.scene {
        Some(path) => std::fs::read_to_string(path)
            .map_err(|e| Exit::BadInput(format!("cannot read scene {}: {e}", path.display())))?,
        None => grainsort::scene::DEFAULT_SCENE.to_string(),
    };
    let overrides: Vec<String> = args.set.iter().chain(extra).cloned().collect();
    Scene::from_toml(&text, &overrides).map_err(|e| Exit::BadInput(e.to_string()))
}

/// Checks `--out` before anything is computed.
pub fn prepare_out(dir: &Path, contents: Contents) -> Outcome {
    prepare(dir, contents).map_err(|e| Exit::BadInput(format!("cannot use --out: {e}")))
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e),
    };
    let outcome = match &cli.command {
        Command::Run(a) => run(a, cli.quiet),
        Command::Steady(a) => steady(a),
        Command::Compare(a) => compare::run(a, cli.quiet),
        Command::Sensitivity(a) => sensitivity::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Stress(a) => stress::main(a, cli.quiet),
        Command::Sweep(a) => sweep::sweep(a, cli.quiet),
        Command::Merge(a) => sweep::merge(a),
        Command::Slurm(a) => slurm::main(a),
        Command::Plot(a) => plot(a),
    };
    let outcome = match (outcome, print::stdout_error()) {
        (Ok(()), Some(e)) => Err(Exit::Failed(format!("cannot write to standard output: {e}"))),
        (outcome, _) => outcome,
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(Exit::BadInput(message)) => {
            print::error(&message);
            ExitCode::from(2)
        }
        Err(Exit::Failed(message)) => {
            print::error(&message);
            ExitCode::FAILURE
        }
    }
}

/// clap's usage errors in one line with a pointer to the help (exit 2); help and version
/// as clap prints them (exit 0).
fn usage_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        // A closed stdout is no error here either.
        let _ = e.print();
        return ExitCode::SUCCESS;
    }
    let message = if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        "a subcommand is required".to_string()
    } else {
        // The first paragraph is the error; the rest is usage and tips.
        let text = e.render().to_string();
        let first: Vec<&str> = text.lines().map(str::trim).take_while(|l| !l.is_empty()).collect();
        let first = first.join(" ");
        first.strip_prefix("error: ").unwrap_or(&first).to_string()
    };
    let subcommand = std::env::args().skip(1).find(|a| Cli::command().find_subcommand(a).is_some());
    let command = subcommand.map_or("grainsort".to_string(), |s| format!("grainsort {s}"));
    print::error(&format!("{message} (see `{command} --help`)"));
    ExitCode::from(2)
}

fn run(run_args: &RunArgs, quiet: bool) -> Outcome {
    // `--accuracy` is the scene key, validated with the scene (as a TOML float: NaN is `nan`).
    let toml_float = |eps: f64| if eps.is_nan() { "nan".to_string() } else { format!("{eps:?}") };
    let extra: Vec<String> = run_args.accuracy.map(|eps| format!("accuracy={}", toml_float(eps))).into_iter().collect();
    let args = &run_args.scene;
    let scene = load_with(args, &extra)?;
    prepare_out(&args.out, Contents::Single)?;
    if let Some(eps) = scene.accuracy {
        return accuracy(&scene, eps, &args.out);
    }
    let mut bar = progress::Bar::new(&scene, quiet);
    let result = simulate_with(&scene, &mut bar);
    bar.finish();
    let (solution, failure) = match &result {
        Ok(solution) => (solution, None),
        Err(Error::Solver { failure, partial }) => (&**partial, Some(failure)),
        Err(e) => return Err(Exit::BadInput(e.to_string())),
    };
    if let (true, None) = (run_args.verify, failure) {
        return verified(solution, &args.out);
    }
    let written = write_run(&args.out, solution, failure).and_then(|mut w| {
        if solution.scene.output.plots {
            w.extend(plot_dir(&args.out, None, solution.scene.time.spacing.is_geometric())?);
        }
        Ok(w)
    });
    print_summary(solution, failure);
    let written = report_written(written);
    match (failure, written) {
        (None, written) => written,
        (Some(f), Ok(())) => {
            Err(Exit::Failed(format!("solver failed: {f}; outputs up to τ = {:.6e} were written", f.tau)))
        }
        (Some(f), Err(Exit::Failed(e) | Exit::BadInput(e))) => Err(Exit::Failed(format!("solver failed: {f}; {e}"))),
    }
}

/// `--verify` after a completed run: the estimate, then the files with it. When a comparison
/// run fails the run's own files are written all the same, and the command fails.
fn verified(solution: &Solution, out: &Path) -> Outcome {
    say!("estimating the error: reruns on N/2, N and 2N cells and at tolerances ÷ 10 and ÷ 100");
    match grainsort::estimate(solution) {
        Ok(estimate) => {
            let written = write_verified_run(out, solution, &estimate, None);
            print_summary(solution, None);
            print_estimate(solution, &estimate);
            report_written(with_plots(written, solution, out))
        }
        Err(e) => {
            let written = write_run(out, solution, None);
            print_summary(solution, None);
            report_written(with_plots(written, solution, out))?;
            Err(Exit::Failed(format!("error estimate failed: {e}; the run itself was written")))
        }
    }
}

/// `--accuracy EPS` (or the scene's `accuracy`): refined runs until the estimate meets EPS.
fn accuracy(scene: &Scene, eps: f64, out: &Path) -> Outcome {
    say!("refining until every t_p and final centroid is within a relative {eps:e}");
    let (refined, error) = match grainsort::refine(scene, eps) {
        Ok(r) => (r, None),
        Err(e) => {
            let message = match &e {
                AccuracyError::Unreachable { .. } => e.to_string(),
                AccuracyError::Run { .. } => format!("accuracy {eps:e} not reached: {e}"),
            };
            match e {
                // The last verified run is written with what was tried, and the command fails.
                AccuracyError::Unreachable { last, .. } | AccuracyError::Run { last: Some(last), .. } => {
                    (*last, Some(message))
                }
                AccuracyError::Run { error: VerifyError::Run(Error::Scene(e)), last: None } => {
                    return Err(Exit::BadInput(e.to_string()))
                }
                // Before any estimate completed: what the first run computed is written.
                AccuracyError::Run { error, last: None } => {
                    let (solution, failure) = match &error {
                        VerifyError::Run(Error::Solver { failure, partial }) => (&**partial, Some(failure)),
                        VerifyError::Estimate { base, .. } => (&**base, None),
                        VerifyError::Run(Error::Scene(_)) => return Err(Exit::Failed(message)),
                    };
                    let written = write_run(out, solution, failure);
                    print_summary(solution, failure);
                    report_written(with_plots(written, solution, out))?;
                    return Err(Exit::Failed(format!("{message}; what it computed was written")));
                }
            }
        }
    };
    let (solution, report) = (&refined.verified.solution, &refined.report);
    let written = write_verified_run(out, solution, &refined.verified.estimate, Some(report));
    print_summary(solution, None);
    print_estimate(solution, &refined.verified.estimate);
    for step in &report.steps {
        let next = step.refined.map_or(String::new(), |r| format!(", refined the {r}"));
        say!("  N = {}, rtol {:e}: estimated relative error {:.2e}{next}", step.cells, step.rtol, step.relative.total);
    }
    say!(
        "accuracy {eps:e}: used N = {}, rtol {:e}, atol {:e}; estimated relative error {:.2e} (spatial {:.2e}, temporal {:.2e})",
        report.cells,
        report.rtol,
        report.atol,
        report.achieved.total,
        report.achieved.spatial,
        report.achieved.temporal
    );
    report_written(with_plots(written, solution, out))?;
    match error {
        None => Ok(()),
        Some(message) => Err(Exit::Failed(message)),
    }
}

/// The plots of a run's files, when its scene asks for them.
fn with_plots(written: io::Result<Vec<PathBuf>>, solution: &Solution, out: &Path) -> io::Result<Vec<PathBuf>> {
    written.and_then(|mut w| {
        if solution.scene.output.plots {
            w.extend(plot_dir(out, None, solution.scene.time.spacing.is_geometric())?);
        }
        Ok(w)
    })
}

/// The estimate on the console: each result ± its estimated error, with the signed spatial and
/// temporal parts (Q − Q_exact) whose sum it is.
fn print_estimate(s: &Solution, e: &ErrorEstimate) {
    let part = |e: &Estimate| format!("{:.2e} ({:+.1e} {:+.1e})", e.total.abs(), e.spatial, e.temporal);
    let t: Vec<String> = s
        .progress
        .iter()
        .filter_map(|p| e.t_progress.get(&p.level.to_string()).map(|est| format!("t_{} ± {}", p.level, part(est))))
        .collect();
    say!("estimated error (spatial, temporal): {}", t.join(", "));
    say!("  z_A ± {}, z_B ± {}, final max |ΔX| ≈ {}", part(&e.z_a), part(&e.z_b), part(&e.profile));
}

fn steady(args: &SceneArgs) -> Outcome {
    let scene = load(args)?;
    prepare_out(&args.out, Contents::Single)?;
    let s = steady_state(&scene).map_err(|e| Exit::BadInput(e.to_string()))?;
    let written = write_steady(&args.out, &s);
    let [zb, zt] = s.scene.domain();
    say!(
        "closed-form steady state X∞ = ½ tanh(C + (K/2) ln(1 − z)), K = {:.6}, C = {:.7}",
        s.coefficients.k,
        s.constant
    );
    match s.interface {
        Some(z) => say!("interface z* = {z:.6} in [{zb}, {zt}]"),
        None => say!("no interface inside [{zb}, {zt}]"),
    }
    say!("centroids z_A = {:.6}, z_B = {:.6}", s.centroids.z_a, s.centroids.z_b);
    print_warnings(&s.warnings);
    report_written(written)
}

fn plot(args: &PlotArgs) -> Outcome {
    match plot_dir(&args.dir, args.title.as_deref(), args.log_tau) {
        // Nothing to plot there: the directory is not one that `run` or `sweep` wrote.
        Err(e) if e.kind() == io::ErrorKind::NotFound => Err(Exit::BadInput(e.to_string())),
        written => report_written(written),
    }
}

/// Prints the paths written, or turns the error into the command's failure.
fn report_written(result: io::Result<Vec<PathBuf>>) -> Outcome {
    let paths = result.map_err(|e| Exit::Failed(e.to_string()))?;
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    say!("wrote {}", names.join(", "));
    Ok(())
}

fn print_summary(s: &Solution, failure: Option<&Failure>) {
    let sc = &s.scene.physics;
    let co = &s.coefficients;
    say!(
        "{} model, φ = {}°, r_A/r_B = {}, m_A/m_B = {}, e = {}, N = {}, {} (rtol {:e})",
        match sc.model {
            grainsort::model::Model::Dry => "dry",
            grainsort::model::Model::Wet => "wet",
        },
        sc.slope_deg,
        sc.size_ratio,
        sc.mass_ratio,
        sc.restitution,
        s.scene.grid.cells,
        s.scene.solver.method,
        s.scene.solver.rtol
    );
    say!("K = {:.6}, P = {:.6e}, c = {:.4}", co.k, co.p, co.c);
    match failure {
        None => say!("{} at τ = {:.6e}", s.stop, s.tau_end),
        Some(f) => say!("{}: {f}", s.stop),
    }
    let seconds = sc.grains.map(|g| g.time_scale());
    if !s.progress.is_empty() {
        let t: Vec<String> = s
            .progress
            .iter()
            .map(|p| match seconds {
                Some(unit) => format!("t_{} = {:.4e} ({:.4} s)", p.level, p.tau, p.tau * unit),
                None => format!("t_{} = {:.4e}", p.level, p.tau),
            })
            .collect();
        say!("{}", t.join(", "));
    }
    if let Some(c) = s.centroids.last() {
        say!("centroids z_A = {:.5}, z_B = {:.5}", c.z_a, c.z_b);
    }
    let t = grainsort::output::TransportSummary::new(s);
    let distance = t.distance.map_or("not integrated".into(), |d| format!("{d:.5e}"));
    say!("transport q_A = {:.5}, q_B = {:.5}, ū = {:.5}, distance x' = {distance}", t.q_a, t.q_b, t.mean_velocity);
    if let (Some(qa), Some(qb), Some(u)) = (t.q_a_m2_per_s, t.q_b_m2_per_s, t.mean_velocity_m_per_s) {
        let metres = t.distance_m.map_or(String::new(), |d| format!(", distance {d:.4} m"));
        say!("  in SI: q_A = {qa:.4e} m²/s, q_B = {qb:.4e} m²/s, ū = {u:.4} m/s{metres}");
    }
    let st = &s.stats;
    say!(
        "{} steps, {} rhs evaluations, {} Jacobians, {} LU factorisations, {:.3} s",
        st.steps,
        st.rhs_evals,
        st.jacobian_evals,
        st.linear_setups,
        s.wall_seconds
    );
    say!(
        "conservation error {:.1e}, X in [{:.6}, {:.6}], max |X − X∞| = {:.2e}",
        s.conservation_error,
        s.x_min,
        s.x_max,
        s.steady_state_error
    );
    print_warnings(&s.warnings);
}

/// The warnings, with the command that acts on them where there is one.
fn print_warnings(warnings: &[Warning]) {
    for w in warnings {
        match w {
            Warning::OnlyFinalProfile => say!("warning: {w} (`grainsort steady`)"),
            _ => say!("warning: {w}"),
        }
    }
}
