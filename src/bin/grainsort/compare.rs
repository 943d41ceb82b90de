//! `grainsort compare`: one scene, several methods, a table and compare.csv/compare.json.

use super::{load, prepare_out, report_written, Exit, Outcome, SceneArgs};
use clap::Args;
use grainsort::compare::{compare, Status};
use grainsort::output::{write_compare, Contents};
use grainsort::solver::Method;
use std::io::{IsTerminal, Write};

#[derive(Args)]
pub struct CompareArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Methods to run, comma-separated. Default: all.
    #[arg(long, value_delimiter = ',', value_parser = parse_method)]
    methods: Vec<Method>,
    /// Wall-clock budget per method, seconds; a method that exceeds it is stopped.
    #[arg(long, default_value_t = 60.0)]
    max_seconds: f64,
}

fn parse_method(name: &str) -> Result<Method, String> {
    Method::ALL.into_iter().find(|m| m.name() == name).ok_or_else(|| {
        let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
        format!("unknown method `{}`; the methods are {}", grainsort::text::echo(name), names.join(", "))
    })
}

/// Exits 1 when a method failed; a method stopped by its wall-clock budget did what was asked.
pub fn run(args: &CompareArgs, quiet: bool) -> Outcome {
    if !(args.max_seconds > 0.0 && args.max_seconds.is_finite()) {
        return Err(Exit::BadInput(format!(
            "--max-seconds = {} is out of range: allowed a finite number > 0",
            args.max_seconds
        )));
    }
    let scene = load(&args.scene)?;
    prepare_out(&args.scene.out, Contents::Single)?;
    let methods = if args.methods.is_empty() { Method::ALL.to_vec() } else { args.methods.clone() };
    // Progress, like the bars: only for a person watching.
    let show = !quiet && std::io::stderr().is_terminal();
    let mut done = |r: &grainsort::compare::MethodRun| {
        if show {
            let line = format!("{}: {} steps, {:.3} s, {}", r.method, r.stats.steps, r.wall_seconds, r.outcome);
            let _ = writeln!(std::io::stderr(), "{line}");
        }
    };
    let comparison =
        compare(&scene, &methods, Some(args.max_seconds), &mut done).map_err(|e| Exit::BadInput(e.to_string()))?;
    let written = write_compare(&args.scene.out, &comparison);
    say!("{}", comparison.to_string().trim_end());
    report_written(written)?;
    let failed: Vec<&str> =
        comparison.runs.iter().filter(|r| r.status == Status::Failed).map(|r| r.method.name()).collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(Exit::Failed(format!(
            "{} of {} methods failed: {} (see compare.csv)",
            failed.len(),
            comparison.runs.len(),
            failed.join(", ")
        )))
    }
}
