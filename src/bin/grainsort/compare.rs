//! `grainsort compare`: one scene, several methods, a table and compare.csv/compare.json.

use super::{load, prepare_out, report_written, Done, Exit, SceneArgs};
use clap::Args;
use grainsort::compare::{compare, Status};
use grainsort::output::{write_compare, Contents};
use grainsort::solver::Configuration;
use std::io::{IsTerminal, Write};

#[derive(Args)]
pub struct CompareArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Methods to run, comma-separated. Default: all.
    #[arg(long, value_delimiter = ',', value_parser = str::parse::<Configuration>)]
    methods: Vec<Configuration>,
    /// Wall-clock budget per method, seconds; a method that exceeds it is stopped.
    #[arg(long, default_value_t = 60.0)]
    max_seconds: f64,
}

/// Exits 1 when a method failed; a method stopped by its wall-clock budget did what was asked.
pub fn run(args: &CompareArgs, quiet: bool) -> Done {
    if !(args.max_seconds > 0.0 && args.max_seconds.is_finite()) {
        return Err(Exit::BadInput(format!(
            "--max-seconds = {} is out of range: allowed a finite number > 0",
            args.max_seconds
        )));
    }
    let scene = load(&args.scene)?;
    prepare_out(&args.scene.out, Contents::Single)?;
    let methods = if args.methods.is_empty() { Configuration::ALL.to_vec() } else { args.methods.clone() };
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
