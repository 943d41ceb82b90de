//! The `grainsort` command line.

mod compare;
mod progress;
mod sensitivity;
mod stress;
mod sweep;

use clap::{Args, Parser, Subcommand};
use grainsort::output::{plot_dir, write_run, write_steady};
use grainsort::scene::Spacing;
use grainsort::{simulate_with, steady_state, Error, Failure, Scene, Solution, Warning};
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
    Run(SceneArgs),
    /// Write the closed-form steady state only, with no time integration.
    Steady(SceneArgs),
    /// Run a scene with the sensitivities of its results to physical parameters; write the
    /// run, sensitivity.json, sensitivity.csv and the tornado chart tornado.svg.
    Sensitivity(sensitivity::SensitivityArgs),
    /// Run a scene with several methods; compare steps, work, wall time and error.
    Compare(compare::CompareArgs),
    /// Run the stability grid (slopes 10°–40°, extreme ratios, long horizons) in parallel; write stress.csv and stress.svg.
    Stress(stress::StressArgs),
    /// Run a sweep file's scenes in parallel, appending each to DIR/results.jsonl; a rerun
    /// skips the scenes already there.
    Sweep(sweep::SweepArgs),
    /// Join the results of sweep shards into one directory.
    Merge(sweep::MergeArgs),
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
    /// Figure title; the directory name when absent.
    #[arg(long)]
    title: Option<String>,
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

/// Exit code for bad input; 1 is a solver failure.
const BAD_INPUT: u8 = 2;

fn load(args: &SceneArgs) -> Result<Scene, String> {
    let text = match &args.scene {
        Some(path) => {
            std::fs::read_to_string(path).map_err(|e| format!("cannot read scene {}: {e}", path.display()))?
        }
        None => grainsort::scene::DEFAULT_SCENE.to_string(),
    };
    let scene = Scene::from_toml(&text, &args.set).map_err(|e| e.to_string())?;
    Ok(scene)
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let (args, steady) = match &cli.command {
        Command::Run(a) => (a, false),
        Command::Steady(a) => (a, true),
        Command::Compare(a) => return compare::run(a, cli.quiet),
        Command::Sensitivity(a) => return sensitivity::run(a),
        Command::Stress(a) => return stress::main(a, cli.quiet),
        Command::Sweep(a) => return sweep::sweep(a, cli.quiet),
        Command::Merge(a) => return sweep::merge(a),
        Command::Plot(a) => {
            let title = a.title.clone().unwrap_or_else(|| dir_title(&a.dir));
            return report_written(plot_dir(&a.dir, &title, a.log_tau), &a.dir);
        }
    };
    let scene = match load(args) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    if steady {
        return match steady_state(&scene) {
            Ok(s) => {
                let [zb, zt] = s.scene.domain();
                println!(
                    "closed-form steady state X∞ = ½ tanh(C + (K/2) ln(1 − z)), K = {:.6}, C = {:.7}",
                    s.coefficients.k, s.constant
                );
                match s.interface {
                    Some(z) => println!("interface z* = {z:.6} in [{zb}, {zt}]"),
                    None => println!("no interface inside [{zb}, {zt}]"),
                }
                println!("centroids z_A = {:.6}, z_B = {:.6}", s.centroids.z_a, s.centroids.z_b);
                print_warnings(&s.warnings);
                report_written(write_steady(&args.out, &s), &args.out)
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(BAD_INPUT)
            }
        };
    }
    let mut bar = progress::Bar::new(&scene, cli.quiet);
    let result = simulate_with(&scene, &mut bar);
    bar.finish();
    match result {
        Ok(solution) => {
            print_summary(&solution, None);
            let written = write_run(&args.out, &solution, None).and_then(|mut w| {
                if solution.scene.output.plots {
                    let log_tau = solution.scene.time.spacing == Spacing::Log;
                    w.extend(plot_dir(&args.out, &dir_title(&args.out), log_tau)?);
                }
                Ok(w)
            });
            report_written(written, &args.out)
        }
        Err(Error::Solver { failure, partial }) => {
            print_summary(&partial, Some(&failure));
            let code = report_written(write_run(&args.out, &partial, Some(&failure)), &args.out);
            eprintln!("error: solver failed: {failure}; outputs up to τ = {:.6e} were written", failure.tau);
            if code == ExitCode::SUCCESS {
                ExitCode::FAILURE
            } else {
                code
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(BAD_INPUT)
        }
    }
}

/// The last component of a directory, as a plot title.
fn dir_title(dir: &Path) -> String {
    dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned())
}

fn report_written(result: std::io::Result<Vec<PathBuf>>, dir: &Path) -> ExitCode {
    match result {
        Ok(paths) => {
            let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
            println!("wrote {}", names.join(", "));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: cannot write to {}: {e}", dir.display());
            ExitCode::FAILURE
        }
    }
}

fn print_summary(s: &Solution, failure: Option<&Failure>) {
    let sc = &s.scene.physics;
    let co = &s.coefficients;
    println!(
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
    println!("K = {:.6}, P = {:.6e}, c = {:.4}", co.k, co.p, co.c);
    match failure {
        None => println!("{} at τ = {:.6e}", s.stop, s.tau_end),
        Some(f) => println!("{}: {f}", s.stop),
    }
    if !s.progress.is_empty() {
        let t: Vec<String> = s.progress.iter().map(|p| format!("t_{} = {:.4e}", p.level, p.tau)).collect();
        println!("{}", t.join(", "));
    }
    if let Some(c) = s.centroids.last() {
        println!("centroids z_A = {:.5}, z_B = {:.5}", c.z_a, c.z_b);
    }
    let st = &s.stats;
    println!(
        "{} steps, {} rhs evaluations, {} Jacobians, {} LU factorisations, {:.3} s",
        st.steps, st.rhs_evals, st.jacobian_evals, st.linear_setups, s.wall_seconds
    );
    println!(
        "conservation error {:.1e}, X in [{:.6}, {:.6}], max |X − X∞| = {:.2e}",
        s.conservation_error, s.x_min, s.x_max, s.steady_state_error
    );
    print_warnings(&s.warnings);
}

/// The warnings, with the command that acts on them where there is one.
fn print_warnings(warnings: &[Warning]) {
    for w in warnings {
        match w {
            Warning::OnlyFinalProfile => println!("warning: {w} (`grainsort steady`)"),
            _ => println!("warning: {w}"),
        }
    }
}
