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
mod run;
mod sensitivity;
mod signals;
mod slurm;
mod stress;
mod sweep;

use clap::{Args, CommandFactory, Parser, Subcommand};
use grainsort::model::Evolution;
use grainsort::output::{plot_dir, prepare, write_steady, Contents};
use grainsort::scene::Scope;
use grainsort::text::{number, sig};
use grainsort::{steady_state, Scene, Warning};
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
    /// Also estimate the error of the results (spatial and temporal parts) by reruns on coarser
    /// grids and at looser tolerances; written to summary.json's `error_estimate`.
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
pub type Done = Result<(), Exit>;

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
pub fn prepare_out(dir: &Path, contents: Contents) -> Done {
    prepare(dir, contents).map_err(|e| Exit::BadInput(format!("cannot use --out: {e}")))
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    signals::install();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e),
    };
    let outcome = match &cli.command {
        Command::Run(a) => run::run(a, cli.quiet),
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
        (Ok(()), None) if signals::interrupted() => {
            Err(Exit::Failed("interrupted: what was computed up to it was written".into()))
        }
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
        // clap repeats the argument it refuses, which may be of any length.
        grainsort::text::echo(first.strip_prefix("error: ").unwrap_or(&first))
    };
    let subcommand = std::env::args().skip(1).find(|a| Cli::command().find_subcommand(a).is_some());
    let command = subcommand.map_or("grainsort".to_string(), |s| format!("grainsort {s}"));
    print::error(&format!("{message} (see `{command} --help`)"));
    ExitCode::from(2)
}

fn steady(args: &SceneArgs) -> Done {
    let scene = load_with(args, &[], Scope::Steady)?;
    prepare_out(&args.out, Contents::Single)?;
    let s = steady_state(&scene).map_err(|e| Exit::BadInput(e.to_string()))?;
    let written = write_steady(&args.out, &s);
    let [zb, zt] = s.scene.domain();
    let what = match s.scene.physics.evolution {
        Evolution::Time => "steady state",
        Evolution::Downstream => "far field (C from ∫ w u₀' X dz)",
    };
    say!(
        "closed-form {what} X∞ = ½ tanh(C + (K/2) ln(1 − z)), K = {}, C = {}",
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

fn plot(args: &PlotArgs) -> Done {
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
fn report_written(result: io::Result<Vec<PathBuf>>) -> Done {
    let paths = result.map_err(|e| Exit::Failed(e.to_string()))?;
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    say!("wrote {}", names.join(", "));
    Ok(())
}

/// The warnings, with the command that acts on them where there is one.
pub fn print_warnings(warnings: &[Warning]) {
    for w in warnings {
        match w {
            Warning::OnlyFinalProfile => say!("warning: {w} (`grainsort steady`)"),
            _ => say!("warning: {w}"),
        }
    }
}
