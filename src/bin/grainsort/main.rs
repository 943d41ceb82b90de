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
use grainsort::scene::Scope;
use grainsort::text::{number, sig};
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
    load_with(args, &[], Scope::Run)
}

/// The scene with `extra` overrides after the `--set` ones, validated for `scope`.
fn load_with(args: &SceneArgs, extra: &[String], scope: Scope) -> Result<Scene, Exit> {
    let text = match &args.scene {
        Some(path) => {
            grainsort::output::read_input(path).map_err(|e| Exit::BadInput(format!("cannot read scene {e}")))?
        }
        None => grainsort::scene::DEFAULT_SCENE.to_string(),
    };
    let overrides: Vec<String> = args.set.iter().chain(extra).cloned().collect();
    Scene::from_toml_for(&text, &overrides, scope).map_err(|e| Exit::BadInput(e.to_string()))
}

/// Checks `--out` before anything is computed.
pub fn prepare_out(dir: &Path, contents: Contents) -> Outcome {
    prepare(dir, contents).map_err(|e| Exit::BadInput(format!("cannot use --out: {e}")))
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    remove_temporaries_on_signals();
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

/// On SIGINT, SIGTERM or SIGHUP, from a thread of its own: removes the temporary files and
/// folders being written (`output::remove_temporaries`; the files already in place are whole),
/// says so, and dies of the signal as it would have without this.
fn remove_temporaries_on_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(s) => s,
        // Without it a signal still ends the process; the next command removes what it left.
        Err(e) => return log::warn!("cannot handle signals: {e}"),
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            grainsort::output::remove_temporaries();
            let name = signal_hook::low_level::signal_name(signal).unwrap_or("a signal");
            // Over a progress bar, on its line.
            if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
                let _ = std::io::Write::write_all(&mut std::io::stderr(), b"\r\x1b[2K");
            }
            print::error(&format!("interrupted by {name}; no partial file is left"));
            let _ = signal_hook::low_level::emulate_default_handler(signal);
            std::process::exit(128 + signal);
        }
    });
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
        // clap repeats the argument it refuses, which may be of any length.
        grainsort::text::echo(first.strip_prefix("error: ").unwrap_or(&first))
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
    let scene = load_with(args, &extra, Scope::Run)?;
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
    let written = with_plots(write_run(&args.out, solution, failure), solution, &args.out);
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
    say!("refining until every t_p and final centroid is within a relative {}", number(eps));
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
        say!(
            "  N = {}, rtol {}: estimated relative error {:.2e}{next}",
            step.cells,
            number(step.rtol),
            step.relative.total
        );
    }
    say!(
        "accuracy {}: used N = {}, rtol {}, atol {}; estimated relative error {:.2e} (spatial {:.2e}, temporal {:.2e})",
        number(eps),
        report.cells,
        number(report.rtol),
        number(report.atol),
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
            w.extend(plot_dir(out, None, solution.scene.time.spacing.is_geometric())?.written);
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
    let scene = load_with(args, &[], Scope::Steady)?;
    prepare_out(&args.out, Contents::Single)?;
    let s = steady_state(&scene).map_err(|e| Exit::BadInput(e.to_string()))?;
    let written = write_steady(&args.out, &s);
    let [zb, zt] = s.scene.domain();
    say!(
        "closed-form steady state X∞ = ½ tanh(C + (K/2) ln(1 − z)), K = {}, C = {}",
        sig(s.coefficients.k, 7),
        sig(s.constant, 8)
    );
    let (zb, zt) = (number(zb), number(zt));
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
        Err(e) => Err(Exit::Failed(e.to_string())),
        Ok(plotted) => {
            if let Some(cut) = &plotted.cut {
                say!(
                    "note: {} line {} is cut short (an interrupted write, or a sweep still writing it): its scene \
                     is not plotted",
                    args.dir.join(grainsort::output::RESULTS).display(),
                    cut.line
                );
            }
            report_written(Ok(plotted.written))
        }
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
        "{} model, φ = {}°, r_A/r_B = {}, m_A/m_B = {}, e = {}, N = {}, {} (rtol {})",
        sc.model.name(),
        number(sc.slope_deg),
        number(sc.size_ratio),
        number(sc.mass_ratio),
        number(sc.restitution),
        s.scene.grid.cells,
        s.scene.solver.method,
        number(s.scene.solver.rtol)
    );
    say!("K = {}, P = {:.6e}, c = {:.4}", sig(co.k, 7), co.p, co.c);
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
                Some(unit) => format!("t_{} = {:.4e} ({} s)", p.level, p.tau, sig(p.tau * unit, 5)),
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
    say!(
        "transport q_A = {}, q_B = {}, ū = {}, distance x' = {distance}",
        sig(t.q_a, 6),
        sig(t.q_b, 6),
        sig(t.mean_velocity, 6)
    );
    if let (Some(qa), Some(qb), Some(u)) = (t.q_a_m2_per_s, t.q_b_m2_per_s, t.mean_velocity_m_per_s) {
        let metres = t.distance_m.map_or(String::new(), |d| format!(", distance {} m", sig(d, 5)));
        say!("  in SI: q_A = {qa:.4e} m²/s, q_B = {qb:.4e} m²/s, ū = {} m/s{metres}", sig(u, 5));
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
        "conservation error {:.1e}, X in [{}, {}], max |X − X∞| = {:.2e}",
        s.conservation_error,
        sig(s.x_min, 6),
        sig(s.x_max, 6),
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
