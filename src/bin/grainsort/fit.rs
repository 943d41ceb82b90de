//! `grainsort fit`: the values of free physical parameters that fit measured profiles or
//! centroid histories.

use super::{load, prepare_out, report_written, signals, Done, Exit, SceneArgs};
use clap::Args;
use grainsort::fit::{fit, fittable, FitError, FitOptions, FitProblem};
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
    #[arg(long, value_delimiter = ',', required = true, help = free_help())]
    free: Vec<String>,
    /// Most Levenberg–Marquardt iterations (each one run with sensitivities).
    #[arg(long, default_value_t = FitOptions::default().max_iterations)]
    max_iterations: usize,
}

/// The help of `--free`, from the table of parameters.
fn free_help() -> String {
    let keys = |grains: bool| fittable().filter(|p| p.of_grains() == grains).map(Parameter::key).collect::<Vec<_>>();
    format!(
        "Free parameters, comma-separated, started from the scene's values: {}; with [grains], {} instead of the \
         ratios",
        keys(false).join(", "),
        keys(true).join(", ")
    )
}

pub fn run(args: &FitArgs) -> Done {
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
    let interrupt = signals::interrupt();
    let result = match fit(&problem, &options, Some(&interrupt)) {
        Ok(r) => r,
        Err(FitError::Run(Error::Solver(failure))) => {
            return Err(Exit::Failed(format!("the model failed at the starting values: {failure}")))
        }
        Err(FitError::Interrupted) => return Err(Exit::Failed("the fit was interrupted: nothing was written".into())),
        Err(e) => return Err(Exit::BadInput(e.to_string())),
    };
    let written = write_fit(out, &result, &problem.data);
    let width = result.params.iter().map(|e| e.param.key().len()).max().unwrap_or(0).max(5);
    say!("{:width$}  {:>12}  {:>11}  {:>27}  {:>12}", "param", "estimate", "std error", "95 % interval", "start");
    for e in &result.params {
        // A parameter the data cannot see has no standard error and an unbounded interval.
        let (se, ci) = match e.std_error {
            Some(s) if e.identifiable => (format!("{s:.3e}"), format!("[{}, {}]", shown(e.ci95[0]), shown(e.ci95[1]))),
            _ => ("—".into(), "(−∞, ∞) not identifiable".into()),
        };
        say!("{:width$}  {:>12}  {se:>11}  {ci:>27}  {:>12}", e.param.key(), shown(e.estimate), e.start);
    }
    say!(
        "{} data values, residual rms {:.4e}, χ²_reduced {:.4}, {} after {} iterations ({} runs)",
        result.data_points,
        result.residual_rms,
        result.chi2_reduced,
        result.status.name(),
        result.iterations,
        result.evaluations
    );
    for w in &result.warnings {
        say!("warning: {w}");
    }
    report_written(written)
}

/// An estimate with six decimals, or in six-digit scientific form where that would run long or
/// show no digit (the bounds of the `[grains]` fields reach 1e±50).
fn shown(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) {
        format!("{v:.6}")
    } else {
        format!("{v:.6e}")
    }
}

#[cfg(test)]
mod tests {
    use super::shown;

    #[test]
    fn estimates_are_shown_in_a_bounded_width() {
        assert_eq!(shown(0.006), "0.006000");
        assert_eq!(shown(-1.3), "-1.300000");
        assert_eq!(shown(0.0), "0.000000");
        assert_eq!(shown(1e50), "1.000000e50");
        assert_eq!(shown(3.2e-7), "3.200000e-7");
        assert!(shown(-f64::MAX).len() <= 16);
    }
}
