//! `grainsort fit`: the values of free physical parameters that fit measured profiles or
//! centroid histories.

use super::{load, prepare_out, report_written, Exit, Outcome, SceneArgs};
use clap::Args;
use grainsort::fit::{fit, FitError, FitOptions, FitProblem};
use grainsort::output::{read_data, write_fit, Contents};
use grainsort::{Error, Parameter};
use std::path::PathBuf;

#[derive(Args)]
pub struct FitArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// A data file (CSV): `tau,z,c_a[,c_b][,sigma]` for concentration profiles or
    /// `tau,z_a,z_b[,sigma]` for centroid histories. Repeat for several.
    #[arg(long, required = true, value_name = "FILE")]
    data: Vec<PathBuf>,
    /// Free parameters, comma-separated, started from the scene's values: slope_deg,
    /// restitution, alpha, size_ratio, mass_ratio, depth_ratio, max_concentration, mean_x.
    #[arg(long, value_delimiter = ',', required = true)]
    free: Vec<String>,
    /// Most Levenberg–Marquardt iterations (each one run with sensitivities).
    #[arg(long, default_value_t = FitOptions::default().max_iterations)]
    max_iterations: usize,
}

pub fn run(args: &FitArgs) -> Outcome {
    let free = args
        .free
        .iter()
        .map(|p| p.trim().parse::<Parameter>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Exit::BadInput(format!("--free: {e}")))?;
    let scene = load(&args.scene)?;
    let data = args
        .data
        .iter()
        .map(|path| read_data(path, &scene))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Exit::BadInput(e.to_string()))?;
    let out = &args.scene.out;
    prepare_out(out, Contents::Single)?;
    let options = FitOptions { max_iterations: args.max_iterations, ..FitOptions::default() };
    let problem = FitProblem { scene, data, free };
    let result = match fit(&problem, &options) {
        Ok(r) => r,
        Err(FitError::Run(Error::Solver { failure, .. })) => {
            return Err(Exit::Failed(format!("the model failed at the starting values: {failure}")))
        }
        Err(e) => return Err(Exit::BadInput(e.to_string())),
    };
    let written = write_fit(out, &result, &problem.data);
    let width = result.params.iter().map(|e| e.param.key().len()).max().unwrap_or(0).max(5);
    say!("{:width$}  {:>12}  {:>11}  {:>27}  {:>12}", "param", "estimate", "std error", "95 % interval", "start");
    let or_dash = |v: Option<String>| v.unwrap_or_else(|| "—".into());
    for e in &result.params {
        say!(
            "{:width$}  {:>12.6}  {:>11}  {:>27}  {:>12}",
            e.param.key(),
            e.estimate,
            or_dash(e.std_error.map(|s| format!("{s:.3e}"))),
            or_dash(e.ci95.map(|[lo, hi]| format!("[{lo:.6}, {hi:.6}]"))),
            e.start
        );
    }
    say!(
        "{} data values, residual rms {:.4e}, χ²_reduced {:.4}, {} after {} iterations ({} runs)",
        result.data_points,
        result.residual_rms,
        result.chi2_reduced,
        if result.converged { "converged" } else { "not converged" },
        result.iterations,
        result.evaluations
    );
    for w in &result.warnings {
        say!("warning: {w}");
    }
    report_written(written)
}
