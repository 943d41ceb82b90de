//! `grainsort compare`: one scene, several methods, a table and compare.csv/compare.json.

use super::{load, report_written, SceneArgs, BAD_INPUT};
use clap::Args;
use grainsort::compare::compare;
use grainsort::output::write_compare;
use grainsort::solver::Method;
use std::process::ExitCode;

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
        format!("unknown method `{name}`; the methods are {}", names.join(", "))
    })
}

pub fn run(args: &CompareArgs, quiet: bool) -> ExitCode {
    if !(args.max_seconds > 0.0 && args.max_seconds.is_finite()) {
        eprintln!("error: --max-seconds = {} is out of range: allowed a finite number > 0", args.max_seconds);
        return ExitCode::from(BAD_INPUT);
    }
    let scene = match load(&args.scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    let methods = if args.methods.is_empty() { Method::ALL.to_vec() } else { args.methods.clone() };
    let mut done = |r: &grainsort::compare::MethodRun| {
        if !quiet {
            eprintln!("{}: {} steps, {:.3} s, {}", r.method, r.stats.steps, r.wall_seconds, r.outcome);
        }
    };
    match compare(&scene, &methods, Some(args.max_seconds), &mut done) {
        Ok(comparison) => {
            print!("{comparison}");
            report_written(write_compare(&args.scene.out, &comparison), &args.scene.out)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(BAD_INPUT)
        }
    }
}
