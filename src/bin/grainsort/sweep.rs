//! `grainsort sweep` and `grainsort merge`: the sweep directory, the progress bar, and what
//! they print. The plan, the parallel loop and the directory's records are the library's
//! (`grainsort::output::SweepDir`), which Python's `sweep(…, out=DIR)` runs too.

use super::{prepare_out, Done, Exit};
use clap::Args;
use grainsort::output::{
    remove_replaced, write_merged, Contents, Finished, ResultsError, Stored, SweepDir, SweepDirError, RESULTS,
};
use grainsort::sweep::{Shard, Sweep, MAX_JOBS};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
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
    /// Parallel jobs, 1 to 4096; one per core when absent.
    #[arg(long, short, value_parser = jobs_arg, allow_hyphen_values = true)]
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

/// `--jobs`: the rule Python's `jobs` follows too, 1 to [`MAX_JOBS`] threads.
pub fn jobs_arg(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=MAX_JOBS).contains(&n) => Ok(n),
        _ => Err(format!("{text} is not a number of threads in [1, {MAX_JOBS}]: leave it out for one per core")),
    }
}

/// A pool of `jobs` threads, one per core without.
pub fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool, Exit> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(|e| Exit::Failed(format!("cannot start {} threads: {e}", jobs.unwrap_or(0))))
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

/// A sweep file, parsed: its scenes are made when they run.
pub fn load(path: &Path) -> Result<Sweep, Exit> {
    let text = grainsort::output::read_input(path).map_err(|e| bad(format!("cannot read sweep {e}")))?;
    Sweep::from_toml(&text).map_err(bad)
}

/// A directory in use or damaged, or a sweep refused, is bad input; anything else a failure.
fn dir_error(e: SweepDirError) -> Exit {
    match e {
        SweepDirError::Sweep(e) => bad(e),
        SweepDirError::Unusable { source, .. } => bad(format!("cannot use --out: {source}")),
        SweepDirError::Results(e) => results_error(e),
    }
}

/// The progress bar of a sweep's scenes, drawn only on a terminal.
fn progress_bar(len: usize, quiet: bool) -> ProgressBar {
    let target = if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(len as u64), target);
    // A constant template: the fallback is never needed, and no panic is possible.
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes, {msg} [{elapsed} < {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("0 failed");
    bar
}

/// Exits 1 when a scene of the shard failed (in this run or an earlier one: a solver failure,
/// not computable, or refused when it was validated) or could not be written, after every other
/// scene was run and written.
pub fn sweep(args: &SweepArgs, quiet: bool) -> Done {
    let sweep = load(&args.sweep)?;
    let shard = match args.shard {
        None => None,
        Some(ShardArg::Fixed(s)) => Some(s),
        Some(ShardArg::Auto) => Some(Shard::from_slurm(|v| std::env::var(v).ok()).map_err(bad)?),
    };
    let pool = pool(args.jobs)?;
    let dir = pool
        .install(|| SweepDir::open(&args.out, &sweep, shard, args.retry_failed, None, "grainsort sweep"))
        .map_err(dir_error)?;
    let results_path = args.out.join(RESULTS);
    if let Some(cut) = dir.cut() {
        say!(
            "note: removed line {} of {}, cut short by an interrupted write; its scene runs again",
            cut.line,
            results_path.display()
        );
    }
    let plan = dir.plan();
    if plan.strangers > 0 {
        say!("warning: {} records in {} belong to no scene of this sweep", plan.strangers, results_path.display());
    }
    // Failed scenes of the shard left as they are.
    let (already, failed_before, shard_scenes) = (plan.done, plan.failed, plan.shard_scenes);
    say!(
        "{} scenes in the sweep, {} in this shard, {already} already done, {} to run",
        plan.total,
        plan.shard_scenes,
        plan.todo.len()
    );
    let bar = progress_bar(plan.todo.len(), quiet);
    let failed = AtomicUsize::new(0);
    let ran = pool.install(|| {
        dir.run(
            None,
            |_| (),
            |point, record, stored| {
                if *stored == Stored::Failed {
                    let n = failed.fetch_add(1, Ordering::Relaxed) + 1;
                    bar.set_message(format!("{n} failed"));
                    // On a terminal only: a failing command prints one line.
                    let failure = record.summary.failure.as_ref().map_or("failed".to_string(), |f| f.to_string());
                    let run =
                        record.run_dir.as_ref().map_or(String::new(), |d| format!(" ({})", args.out.join(d).display()));
                    bar.println(format!("scene {}{run}: {failure}", point.index));
                }
                bar.inc(1);
            },
        )
    });
    bar.finish_and_clear();
    let stored = ran.map_err(bad)?.results;
    let finished = dir.finish(&stored);
    // The directory stays locked until its plots are drawn.
    drop(dir);
    report(finished, stored.len(), (already, failed_before, shard_scenes), &results_path)
}

/// Prints what a sweep did and ends it: exit 1 for any scene failed or not written, or any
/// other problem. `before` is the plan's scenes done and failed before, and the shard's scenes.
fn report(finished: Finished, ran: usize, before: (usize, usize, usize), results_path: &Path) -> Done {
    let (already, failed_before, shard_scenes) = before;
    if !finished.plots.is_empty() {
        let names: Vec<String> = finished.plots.iter().map(|p| p.display().to_string()).collect();
        say!("wrote {}", names.join(", "));
    }
    let mut failures = finished.problems;
    if let Some(first) = finished.unwritten.first() {
        failures.push(format!("{} of {} scenes not written ({first})", finished.unwritten.len(), ran));
    }
    if finished.failed + failed_before > 0 {
        failures.push(format!(
            "{} of {} scenes failed (status and failure in {})",
            finished.failed + failed_before,
            shard_scenes,
            results_path.display()
        ));
    }
    let retry = if failed_before > 0 {
        format!(" ({failed_before} of them failed: --retry-failed runs them again)")
    } else {
        String::new()
    };
    say!(
        "{} ok, {} failed, {already} already done{retry}; results in {}",
        finished.ok,
        finished.failed,
        results_path.display()
    );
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
pub fn merge(args: &MergeArgs) -> Done {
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
