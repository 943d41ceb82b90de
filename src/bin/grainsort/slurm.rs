//! `grainsort slurm`: job scripts that run a sweep as a SLURM job array, one shard per task
//! in its own directory, and then merge the shards.

use super::{Done, Exit};
use clap::Args;
use grainsort::output::write_script;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct SlurmArgs {
    /// Sweep file (TOML) with [base] and [axes].
    sweep: PathBuf,
    /// Array tasks, one shard of the sweep each.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    shards: u32,
    /// Directory of the sweep: shards in DIR/shards/K, the merged results in DIR, the
    /// scripts and logs in DIR/slurm.
    #[arg(long)]
    out: PathBuf,
    /// Wall-time limit of each task, [D-]HH:MM:SS.
    #[arg(long, default_value = "01:00:00")]
    time: String,
    /// Cores of each task, which runs that many scenes at once.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    cpus_per_task: u32,
    /// Partition to submit to; the cluster's default when absent.
    #[arg(long)]
    partition: Option<String>,
    /// Run again the scenes whose record is a solver failure (`sweep --retry-failed`).
    #[arg(long)]
    retry_failed: bool,
}

/// `[D-]HH:MM:SS`, as `--time` takes it.
fn valid_time(t: &str) -> bool {
    let (days, hms) = match t.split_once('-') {
        Some((d, rest)) => (Some(d), rest),
        None => (None, t),
    };
    let parts: Vec<&str> = hms.split(':').collect();
    let digits = |s: &str, max: u32| !s.is_empty() && s.len() <= 2 && s.parse::<u32>().is_ok_and(|v| v <= max);
    days.is_none_or(|d| !d.is_empty() && d.len() <= 3 && d.bytes().all(|b| b.is_ascii_digit()))
        && parts.len() == 3
        && !parts[0].is_empty()
        && parts[0].len() <= 3
        && parts[0].parse::<u32>().is_ok()
        && digits(parts[1], 59)
        && digits(parts[2], 59)
}

/// A path for a `#SBATCH` line, which has no quoting: plain characters only.
fn sbatch_path(path: &Path) -> Result<String, Exit> {
    let text = path.to_str().filter(|t| !t.chars().any(|c| c.is_whitespace() || c == '%' || c == '"' || c == '\''));
    text.map(str::to_string).ok_or_else(|| {
        Exit::BadInput(format!(
            "--out {}: a path with spaces, quotes or % cannot go into #SBATCH lines; choose another",
            path.display()
        ))
    })
}

fn quote(s: &str) -> Result<String, Exit> {
    shlex::try_quote(s)
        .map(|q| q.into_owned())
        .map_err(|_| Exit::BadInput(format!("{:?} cannot be quoted for a shell", grainsort::text::echo(s))))
}

fn absolute(path: &Path) -> Result<PathBuf, Exit> {
    std::path::absolute(path).map_err(|e| Exit::BadInput(format!("{}: {e}", path.display())))
}

pub fn main(args: &SlurmArgs) -> Done {
    check(args)?;
    let sweep = super::sweep::load(&args.sweep)?;
    // Every scene keyed here, once, before the tasks each key their own: a scene that repeats
    // one of another shard is refused only here.
    let scenes = sweep.keyed(None, None).map_err(|e| Exit::BadInput(e.to_string()))?.total();
    if args.shards as usize > scenes {
        return Err(Exit::BadInput(format!(
            "--shards {} is more than the {scenes} scenes of {}: some tasks would have nothing to do",
            args.shards,
            args.sweep.display()
        )));
    }
    let scripts = absolute(&args.out)?.join("slurm");
    std::fs::create_dir_all(scripts.join("logs"))
        .map_err(|e| Exit::BadInput(format!("cannot use --out: {}: {e}", scripts.display())))?;
    grainsort::output::remove_stale(&scripts);
    let job = Job::new(args)?;
    let mut written = Vec::new();
    for (file, text) in [("array.sh", job.array(args)), ("merge.sh", job.merge(args))] {
        let path = scripts.join(file);
        write_script(&path, &text).map_err(|e| Exit::Failed(e.to_string()))?;
        written.push(path);
    }
    let [array, merge] = [&written[0], &written[1]].map(|p| quote(&p.to_string_lossy()));
    let (array, merge) = (array?, merge?);
    say!(
        "wrote {}, {} ({} scenes in {} shards of {} scenes or fewer)",
        written[0].display(),
        written[1].display(),
        scenes,
        args.shards,
        scenes.div_ceil(args.shards as usize)
    );
    say!("submit with:");
    say!("jid=$(sbatch --parsable {array}) && sbatch --dependency=afterany:${{jid%%;*}} {merge}");
    Ok(())
}

/// Refuses a `--time` or `--partition` that SLURM would not take.
fn check(args: &SlurmArgs) -> Done {
    if !valid_time(&args.time) {
        let time = grainsort::text::echo(&args.time);
        return Err(Exit::BadInput(format!("--time {time:?}: expected [D-]HH:MM:SS, e.g. 02:30:00")));
    }
    if let Some(p) = args
        .partition
        .as_deref()
        .filter(|p| p.is_empty() || !p.chars().all(|c| c.is_ascii_alphanumeric() || "_-.,".contains(c)))
    {
        let p = grainsort::text::echo(p);
        return Err(Exit::BadInput(format!("--partition {p:?}: expected a partition name")));
    }
    Ok(())
}

/// What both job scripts share, quoted for the shell where a path goes.
struct Job {
    header: String,
    name: String,
    partition: String,
    grainsort: String,
    sweep: String,
    out: PathBuf,
    out_q: String,
    logs: String,
}

impl Job {
    fn new(args: &SlurmArgs) -> Result<Job, Exit> {
        let exe =
            std::env::current_exe().map_err(|e| Exit::Failed(format!("cannot find the grainsort binary: {e}")))?;
        let sweep = absolute(&args.sweep)?;
        let out = absolute(&args.out)?;
        let name = args.sweep.file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
        Ok(Job {
            header: format!(
                "#!/bin/bash\n# Written by `grainsort slurm` (grainsort {}) for {}.\n",
                env!("CARGO_PKG_VERSION"),
                sweep.display()
            ),
            name: name.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect(),
            partition: args.partition.as_ref().map(|p| format!("#SBATCH --partition={p}\n")).unwrap_or_default(),
            grainsort: quote(&exe.to_string_lossy())?,
            sweep: quote(&sweep.to_string_lossy())?,
            out_q: quote(&out.to_string_lossy())?,
            logs: sbatch_path(&out.join("slurm").join("logs"))?,
            out,
        })
    }

    /// `array.sh`: one shard per array task.
    fn array(&self, args: &SlurmArgs) -> String {
        let Job { header, name, partition, grainsort, sweep, out_q, logs, .. } = self;
        let retry = if args.retry_failed { " --retry-failed" } else { "" };
        format!(
            "{header}\
# One shard of the sweep per array task, each in its own directory: a task that is requeued,\n\
# preempted or submitted again resumes its shard, skipping the scenes already done there.\n\
#SBATCH --job-name=gs-{name}\n\
#SBATCH --array=1-{shards}\n\
#SBATCH --ntasks=1\n\
#SBATCH --cpus-per-task={cpus}\n\
#SBATCH --time={time}\n\
{partition}\
#SBATCH --requeue\n\
#SBATCH --open-mode=append\n\
#SBATCH --output={logs}/array-%A_%a.out\n\
exec {grainsort} --quiet sweep {sweep} --shard auto --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\"{retry} \\\n\
    --out {out_q}/shards/\"$SLURM_ARRAY_TASK_ID\"\n",
            shards = args.shards,
            cpus = args.cpus_per_task,
            time = args.time,
        )
    }

    /// `merge.sh`: the shards joined after the array.
    fn merge(&self, args: &SlurmArgs) -> String {
        let Job { header, name, partition, grainsort, out, out_q, logs, .. } = self;
        format!(
            "{header}\
# Joins the shards into the sweep directory, after the array (afterany: also when a task\n\
# failed or ran out of time, so that what was computed is joined; a second submission of\n\
# both scripts completes the rest, and the merge keeps the newest record of each scene).\n\
#SBATCH --job-name=gs-{name}-merge\n\
#SBATCH --ntasks=1\n\
#SBATCH --cpus-per-task=1\n\
#SBATCH --time={time}\n\
{partition}\
#SBATCH --open-mode=append\n\
#SBATCH --output={logs}/merge-%j.out\n\
shards=()\n\
for f in {out_q}/shards/*/results.jsonl; do\n    [ -e \"$f\" ] && shards+=(\"${{f%/results.jsonl}}\")\n\
done\n\
if [ ${{#shards[@]}} -eq 0 ]; then\n    echo \"error: no shard has results in {out}/shards\" >&2\n    exit 1\n\
fi\n\
exec {grainsort} --quiet merge \"${{shards[@]}}\" --out {out_q}\n",
            time = args.time,
            out = out.display(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::valid_time;

    #[test]
    fn times_are_slurm_times() {
        for t in ["01:00:00", "1:00:00", "100:00:00", "2-12:00:00"] {
            assert!(valid_time(t), "{t}");
        }
        for t in ["", "1:00", "60", "01:60:00", "01:00:61", "x-01:00:00", "-01:00:00", "01:00:00:00", "1 :00:00"] {
            assert!(!valid_time(t), "{t}");
        }
    }
}
