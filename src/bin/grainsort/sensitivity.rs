//! `grainsort sensitivity`: a run with the forward sensitivities of its results with respect
//! to physical parameters.

use super::run::{ending, print_summary};
use super::{load, prepare_out, report_written, signals, Done, Exit, SceneArgs};
use clap::Args;
use grainsort::output::{write_sensitivity, Contents};
use grainsort::text::sig;
use grainsort::{Mode, Parameter, Run};

#[derive(Args)]
pub struct SensitivityArgs {
    #[command(flatten)]
    scene: SceneArgs,
    #[arg(long, value_delimiter = ',', required = true, help = params_help())]
    params: Vec<String>,
}

/// The help of `--params`, from the table of parameters.
fn params_help() -> String {
    let keys = |grains: bool| Parameter::ALL.into_iter().filter(move |p| p.of_grains() == grains).map(Parameter::key);
    format!(
        "Parameters, comma-separated, each once: {}; with [grains], also {}",
        keys(false).collect::<Vec<_>>().join(", "),
        keys(true).collect::<Vec<_>>().join(", ")
    )
}

pub fn run(args: &SensitivityArgs) -> Done {
    let params = args
        .params
        .iter()
        .map(|p| p.trim().parse::<Parameter>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Exit::BadInput(format!("--params: {e}")))?;
    let scene = load(&args.scene)?;
    let out = &args.scene.out;
    prepare_out(out, Contents::Single)?;
    let run = Run::new(&scene).mode(Mode::Plain).sensitivities(&params).interrupt(signals::interrupt());
    let outcome = run.execute().map_err(|e| Exit::BadInput(e.to_string()))?;
    let written = write_sensitivity(out, &outcome);
    print_summary(&outcome.solution, outcome.failure.as_ref());
    let Some(sens) = &outcome.sensitivities else { return ending(&outcome, report_written(written)) };
    let width = params.iter().map(|p| p.key().len()).max().unwrap_or(0);
    say!("{:width$}  dt_0.95/dθ    elasticity  d(z_A − z_B)/dθ  elasticity", "θ");
    let t95 = sens.time_to_progress(0.95);
    // "—" where t_0.95 was not reached or an elasticity is undefined (θ = 0).
    let show =
        |e: Option<f64>| e.map_or("—".to_string(), |e| format!("{}{}", if e >= 0.0 { "+" } else { "" }, sig(e, 5)));
    for (j, p) in params.iter().enumerate() {
        let d = t95.map_or("—".to_string(), |t| format!("{:+.4e}", t.derivative[j]));
        let e = t95.and_then(|t| t.elasticity[j]);
        let sep = &sens.final_separation;
        say!(
            "{:width$}  {d:>10}  {:>10}  {:+.4e}      {:>10}",
            p.key(),
            show(e),
            sep.derivative[j],
            show(sep.elasticity[j])
        );
    }
    report_written(written)
}
