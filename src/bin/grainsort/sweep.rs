//! `grainsort sweep` and `grainsort merge`: the sweep directory, the progress bar, and what
//! they print. The parallel loop is the library's (`grainsort::sweep::run`).

use super::{prepare_out, Exit, Outcome};
use clap::Args;
use grainsort::output::{
    plot_dir, remove_replaced, write_merged, write_run, Contents, Results, ResultsError, PLOTS, RESULTS,
};
use grainsort::sweep::{self, remaining, Point, Record, Shard, Sweep};
use grainsort::Error;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::HashSet;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Args)]
pub struct SweepArgs {
    /// Sweep file (TOML) with [base] and [axes].
    sweep: PathBuf,
    /// Run only every N-th scene, starting with the K-th (1 ≤ K ≤ N); `auto` takes K and N
    /// from the SLURM array task (SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_MIN–MAX).
    #[arg(long, value_name = "K/N|auto")]
    shard: Option<ShardArg>,
    /// Parallel jobs; all cores when absent.
    #[arg(long, short)]
    jobs: Option<usize>,
    /// Output directory. One sweep or merge at a time: another one there is refused.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Run again the scenes whose record is a solver failure, and replace their records.
    #[arg(long)]
    retry_failed: bool,
}

#[derive(Args)]
pub struct MergeArgs {
    /// Sweep output directories (shards).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Directory for the joined results; results already there are joined too.
    #[arg(long)]
    out: PathBuf,
}

/// `--shard`: K/N, or the SLURM array task's.
#[derive(Clone, Copy)]
pub enum ShardArg {
    Fixed(Shard),
    Auto,
}

impl std::str::FromStr for ShardArg {
    type Err = grainsort::sweep::SweepError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "auto" {
            Ok(ShardArg::Auto)
        } else {
            s.parse().map(ShardArg::Fixed)
        }
    }
}

fn bad(e: impl std::fmt::Display) -> Exit {
    Exit::BadInput(e.to_string())
}

/// A directory in use, or with a damaged record, is bad input; anything else a failure.
fn results_error(e: ResultsError) -> Exit {
    match e {
        ResultsError::Busy { .. } | ResultsError::Damaged { .. } => Exit::BadInput(e.to_string()),
        ResultsError::Io(e) => Exit::Failed(e.to_string()),
    }
}

/// The scenes of a sweep file.
pub fn load(path: &Path) -> Result<Vec<Point>, Exit> {
    let text = grainsort::output::read_input(path).map_err(|e| bad(format!("cannot read sweep {e}")))?;
    Sweep::from_toml(&text).and_then(|s| s.expand()).map_err(bad)
}

/// How one scene of this run ended.
enum Done {
    Ok,
    Failed,
    /// Its files or its record could not be written: why.
    Unwritten(String),
}

/// Exits 1 when a scene of the shard ended with a solver failure (in this run or an earlier
/// one) or could not be written, after every other scene was run and written.
pub fn sweep(args: &SweepArgs, quiet: bool) -> Outcome {
    let points = load(&args.sweep)?;
    let shard = match args.shard {
        None => None,
        Some(ShardArg::Fixed(s)) => Some(s),
        Some(ShardArg::Auto) => Some(Shard::from_slurm(|v| std::env::var(v).ok()).map_err(bad)?),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()
        .map_err(|e| bad(format!("cannot start {} jobs: {e}", args.jobs.unwrap_or(0))))?;
    prepare_out(&args.out, Contents::Sweep)?;
    let (results, opened) = Results::open(&args.out, "grainsort sweep").map_err(results_error)?;
    let results_path = args.out.join(RESULTS);
    if let Some(cut) = &opened.cut {
        say!(
            "note: removed line {} of {}, cut short by an interrupted write; its scene runs again",
            cut.line,
            results_path.display()
        );
    }
    let done = opened.records;
    let mine: Vec<Point> = points.iter().filter(|p| shard.is_none_or(|s| s.contains(p))).cloned().collect();
    let todo = remaining(&mine, &done, args.retry_failed);
    let all: HashSet<&str> = points.iter().map(|p| p.key.as_str()).collect();
    let strangers = done.iter().filter(|r| !all.contains(r.key.as_str())).count();
    if strangers > 0 {
        say!("warning: {strangers} records in {} belong to no scene of this sweep", results_path.display());
    }
    let already = mine.len() - todo.len();
    // Failed scenes of the shard left as they are.
    let ours: HashSet<&str> = mine.iter().map(|p| p.key.as_str()).collect();
    let failed_before =
        if args.retry_failed { 0 } else { done.iter().filter(|r| !r.is_ok() && ours.contains(r.key.as_str())).count() };
    say!(
        "{} scenes in the sweep, {} in this shard, {already} already done, {} to run",
        points.len(),
        mine.len(),
        todo.len()
    );

    let target = if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(todo.len() as u64), target);
    // A constant template: the fallback is never needed, and no panic is possible.
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes, {msg} [{elapsed} < {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("0 failed");
    let failed = AtomicUsize::new(0);
    let total = points.len();
    let outcomes: Vec<Done> = pool.install(|| {
        sweep::run(&todo, |point, result| {
            let place = results.place(point, total);
            let dir = args.out.join(&place);
            let done = match &result {
                Err(Error::Scene(e)) => Done::Unwritten(e.to_string()),
                Ok(_) | Err(Error::Solver { .. }) => {
                    let mut record = Record::new(point, &result);
                    record.run_dir = Some(place);
                    let written = match &result {
                        Err(Error::Solver { failure, partial }) => write_run(&dir, partial, Some(failure)),
                        Ok(s) => write_run(&dir, s, None),
                        Err(Error::Scene(_)) => Ok(Vec::new()),
                    };
                    match written.and_then(|_| results.append(&record)) {
                        Err(e) => Done::Unwritten(format!("scene {}: {e}", point.index)),
                        Ok(()) if record.is_ok() => Done::Ok,
                        Ok(()) => {
                            let n = failed.fetch_add(1, Ordering::Relaxed) + 1;
                            bar.set_message(format!("{n} failed"));
                            // On a terminal only: a failing command prints one line.
                            bar.println(format!(
                                "scene {} ({}): {}",
                                point.index,
                                dir.display(),
                                record.failure.as_deref().unwrap_or("failed")
                            ));
                            Done::Failed
                        }
                    }
                }
            };
            bar.inc(1);
            done
        })
    });
    bar.finish_and_clear();
    let mut failures = Vec::new();
    // A scene run again has two records now: one is left, before the plots read them.
    if let Err(e) = results.compact() {
        failures.push(e.to_string());
    }
    let ok = outcomes.iter().filter(|o| matches!(o, Done::Ok)).count();
    let failed = outcomes.iter().filter(|o| matches!(o, Done::Failed)).count();
    let unwritten: Vec<&String> =
        outcomes.iter().filter_map(|o| if let Done::Unwritten(e) = o { Some(e) } else { None }).collect();
    if let Some(first) = unwritten.first() {
        failures.push(format!("{} of {} scenes not written ({first})", unwritten.len(), outcomes.len()));
    }
    if failed + failed_before > 0 {
        failures.push(format!(
            "{} of {} scenes ended with a solver failure (status and failure in {})",
            failed + failed_before,
            mine.len(),
            results_path.display()
        ));
    }
    // Plots drawn from the records already there still show them all; new records make them stale.
    let keep: Vec<PathBuf> =
        if todo.is_empty() { PLOTS.iter().map(|p| args.out.join(p)).collect() } else { Vec::new() };
    if let Err(e) = remove_replaced(&args.out, Contents::Sweep, &keep) {
        failures.push(e.to_string());
    }
    if points.first().is_some_and(|p| p.scene.output.plots) {
        let log_tau = points[0].scene.time.spacing.is_geometric();
        // Under the lock, after `compact`: no line is cut.
        let plotted = plot_dir(&args.out, None, log_tau).map(|p| p.written);
        if let Err(Exit::Failed(e) | Exit::BadInput(e)) = super::report_written(plotted) {
            failures.push(e);
        }
    }
    // The directory stays locked until its plots are drawn.
    drop(results);
    let retry = if failed_before > 0 {
        format!(" ({failed_before} of them failed: --retry-failed runs them again)")
    } else {
        String::new()
    };
    say!("{ok} ok, {failed} failed, {already} already done{retry}; results in {}", results_path.display());
    if failures.is_empty() {
        Ok(())
    } else {
        Err(Exit::Failed(failures.join("; ")))
    }
}

fn plural(n: usize, word: &str) -> String {
    format!("{n} {word}{}", if n == 1 { "" } else { "s" })
}

/// Exits 1 when a line of an input was dropped (damaged, or cut short by an interrupted
/// write), after writing everything else.
pub fn merge(args: &MergeArgs) -> Outcome {
    if let Some(d) = args.dirs.iter().find(|d| !d.join(RESULTS).is_file()) {
        return Err(bad(format!("{} has no {RESULTS}: not a sweep output directory", d.display())));
    }
    prepare_out(&args.out, Contents::Sweep)?;
    let report = write_merged(&args.out, &args.dirs).map_err(results_error)?;
    let mut failures = Vec::new();
    if let Err(e) = remove_replaced(&args.out, Contents::Sweep, &[]) {
        failures.push(e.to_string());
    }
    for (path, d) in &report.dropped {
        crate::print::warning(&format!("warning: {} line {}: record dropped, {}", path.display(), d.line, d.why));
    }
    let identical = match report.identical {
        0 => String::new(),
        n => format!(", {} skipped", plural(n, "identical record")),
    };
    let older = match report.older {
        0 => String::new(),
        n => format!(", {} left out", plural(n, "older record")),
    };
    let dropped = match report.dropped.len() {
        0 => String::new(),
        n => format!("; dropped {}", plural(n, "damaged record")),
    };
    say!(
        "merged {} into {} ({} new, {} replaced{identical}{older}){dropped}",
        plural(report.scenes, "scene"),
        args.out.join(RESULTS).display(),
        report.new,
        report.replaced
    );
    if let Some((path, d)) = report.dropped.first() {
        failures.push(format!(
            "{} dropped, the first {} line {} ({}): run its sweep again to redo the scene",
            plural(report.dropped.len(), "damaged record"),
            path.display(),
            d.line,
            d.why
        ));
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(Exit::Failed(failures.join("; ")))
    }
}
