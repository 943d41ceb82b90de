//! `grainsort sensitivity`: a run with the forward sensitivities of its results with respect
//! to physical parameters.

use super::{load, print_summary, report_written, SceneArgs, BAD_INPUT};
use clap::Args;
use grainsort::output::{write_run, write_sensitivity};
use grainsort::{sensitivity, Error, Parameter};
use std::process::ExitCode;

#[derive(Args)]
pub struct SensitivityArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Parameters, comma-separated: slope_deg, restitution, alpha, size_ratio, mass_ratio,
    /// depth_ratio, max_concentration, mean_x.
    #[arg(long, value_delimiter = ',', required = true)]
    params: Vec<String>,
}

pub fn run(args: &SensitivityArgs) -> ExitCode {
    let params: Result<Vec<Parameter>, _> = args.params.iter().map(|p| p.trim().parse::<Parameter>()).collect();
    let (params, scene) = match (params, load(&args.scene)) {
        (Ok(p), Ok(s)) => (p, s),
        (Err(e), _) => {
            eprintln!("error: --params: {e}");
            return ExitCode::from(BAD_INPUT);
        }
        (_, Err(e)) => {
            eprintln!("error: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    let out = &args.scene.out;
    match sensitivity(&scene, &params) {
        Ok(sens) => {
            print_summary(&sens.solution, None);
            let width = params.iter().map(|p| p.key().len()).max().unwrap_or(0);
            println!("{:width$}  dt_0.95/dθ    elasticity  d(z_A − z_B)/dθ  elasticity", "θ");
            let t95 = sens.time_to_progress(0.95);
            // "—" where t_0.95 was not reached or an elasticity is undefined (θ = 0).
            let show = |e: Option<f64>| e.map_or("—".to_string(), |e| format!("{e:+.4}"));
            for (j, p) in params.iter().enumerate() {
                let d = t95.map_or("—".to_string(), |t| format!("{:+.4e}", t.derivative[j]));
                let e = t95.and_then(|t| t.elasticity[j]);
                let sep = &sens.final_separation;
                println!(
                    "{:width$}  {d:>10}  {:>10}  {:+.4e}      {:>10}",
                    p.key(),
                    show(e),
                    sep.derivative[j],
                    show(sep.elasticity[j])
                );
            }
            let written = write_run(out, &sens.solution, None).and_then(|mut w| {
                w.extend(write_sensitivity(out, &sens)?);
                Ok(w)
            });
            report_written(written, out)
        }
        Err(Error::Solver { failure, partial }) => {
            print_summary(&partial, Some(&failure));
            let code = report_written(write_run(out, &partial, Some(&failure)), out);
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
