//! Sweep throughput and the per-scene cost of the sweep directory, side by side in one run:
//! the 10 000 scenes of `benches/sweep/sweep.toml` on a pool of `--jobs` threads (2 by
//! default, or `SWEEP_BENCH_JOBS`),
//!
//! - `library`: `sweep::run` and `Record::new` only, no file (what a Python binding does);
//! - `+ records`: each record also appended to a locked `results.jsonl` (`output::Results`);
//! - `+ run folders`: each scene's `centroids.csv` and `summary.json` written too, as
//!   `grainsort sweep` does;
//! - `grainsort sweep`: the command itself, as a child process,
//!
//! and `library` again at the end, to see how much the machine's load moved meanwhile; then the
//! time to the first scene of a 10⁵-scene sweep (1000 slopes × 100 α, the library's plan and
//! the command's first record, with its peak RSS by then), against the binary
//! `SWEEP_BENCH_BEFORE` names (an older build), interleaved, when it is set.
//! `cargo bench --bench sweep`; figures in docs/benchmarks/sweep.md. `SWEEP_BENCH_SCENES=N`
//! runs the first N scenes only.

mod common;

use grainsort::output::{write_run, Results};
use grainsort::sweep::{self, Point, Record, Sweep};
use grainsort::{Outcome, SceneError};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").map_or("?".into(), |t| t.split(' ').take(3).collect::<Vec<_>>().join(" "))
}

/// Runs the scenes `todo` of `sweep` on `jobs` threads with `each`, and returns the wall and CPU times.
fn timed(
    sweep: &Sweep,
    todo: &[usize],
    jobs: usize,
    each: impl Fn(&Point, Result<Outcome, SceneError>) -> Record + Sync,
) -> (f64, f64) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().expect("a thread pool");
    let (cpu, start) = (common::cpu_seconds().0, Instant::now());
    let records = pool.install(|| sweep::run(sweep, todo, &each)).expect("every scene is made").results;
    let wall = start.elapsed().as_secs_f64();
    assert!(records.iter().all(Record::is_ok), "every scene of the benchmark runs to its end");
    (wall, common::cpu_seconds().0 - cpu)
}

/// The peak resident set of process `pid` so far (VmHWM), in MB.
fn peak_mb(pid: u32) -> Option<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? / 1024.0)
}

/// Seconds from the start of `binary sweep file` to its first record, and its peak RSS then (MB).
fn first_record(binary: &Path, file: &Path, dir: &Path, jobs: usize) -> (f64, f64) {
    let out = dir.join("first");
    let _ = std::fs::remove_dir_all(&out);
    let start = Instant::now();
    let mut child = Command::new(binary)
        .args(["-q", "sweep"])
        .arg(file)
        .args(["--jobs", &jobs.to_string(), "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("grainsort");
    let results = out.join("results.jsonl");
    let mut peak = 0.0f64;
    while !results.metadata().is_ok_and(|m| m.len() > 0) {
        assert!(child.try_wait().expect("a child").is_none(), "{} ended before its first record", binary.display());
        peak = peak.max(peak_mb(child.id()).unwrap_or(0.0));
        std::thread::sleep(Duration::from_millis(2));
    }
    let seconds = start.elapsed().as_secs_f64();
    peak = peak.max(peak_mb(child.id()).unwrap_or(0.0));
    child.kill().expect("kill");
    child.wait().expect("wait");
    (seconds, peak)
}

/// The time to the first scene of a 10⁵-scene sweep: the library's plan and first scene, and
/// `grainsort sweep`'s first record and peak RSS, three times, interleaved with `before`'s.
fn first_scene(dir: &Path, jobs: usize) {
    let text =
        "[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\nslope_deg = { from = 20.0, to = 30.0, count = 1000 }\n\
                alpha = { from = 0.5, to = 2.0, count = 100 }\n";
    let file = dir.join("first.toml");
    std::fs::write(&file, text).expect("sweep file");
    let sweep = Sweep::from_toml(text).expect("a valid sweep");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().expect("a thread pool");
    let (cpu, start) = (common::cpu_seconds().0, Instant::now());
    let plan = pool.install(|| sweep.plan(None, &[], false, None)).expect("a plan");
    let (plan_wall, plan_cpu) = (start.elapsed().as_secs_f64(), common::cpu_seconds().0 - cpu);
    let ran = sweep::run(&sweep, &plan.todo[..1], |p, r| Record::new(p, &r)).expect("the first scene");
    let first = start.elapsed().as_secs_f64();
    assert!(ran.results[0].is_ok() && plan.todo.len() == 100_000);
    println!(
        "10^5 scenes, library: plan {plan_wall:.3} s wall, {plan_cpu:.3} s CPU ({:.1} µs a scene); first scene done at {first:.3} s",
        1e6 * plan_cpu / 1e5
    );
    let now = Path::new(env!("CARGO_BIN_EXE_grainsort"));
    let before = std::env::var_os("SWEEP_BENCH_BEFORE").map(std::path::PathBuf::from);
    for round in 1..=3 {
        for (name, binary) in [("this build", Some(now)), ("SWEEP_BENCH_BEFORE", before.as_deref())] {
            if let Some(binary) = binary {
                let (seconds, peak) = first_record(binary, &file, dir, jobs);
                println!("10^5 scenes, grainsort sweep ({name}), round {round}: first record at {seconds:.2} s, peak RSS {peak:.0} MB");
            }
        }
    }
}

fn files(dir: &Path, results: &Results, point: &Point, result: Result<Outcome, SceneError>, total: usize) -> Record {
    let mut record = Record::new(point, &result);
    let place = results.place(point, total);
    write_run(&dir.join(&place), result.as_ref().expect("no refusals")).expect("run folder");
    record.run_dir = Some(place);
    results.append(&record).expect("record");
    record
}

fn main() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/sweep/sweep.toml");
    let text = std::fs::read_to_string(&file).expect("benches/sweep/sweep.toml");
    let sweep = Sweep::from_toml(&text).expect("a valid sweep");
    let mut todo = sweep.plan(None, &[], false, None).expect("a valid sweep").todo;
    let total = todo.len();
    if let Some(n) = std::env::var("SWEEP_BENCH_SCENES").ok().and_then(|n| n.parse().ok()) {
        todo.truncate(n);
    }
    let jobs: usize = std::env::var("SWEEP_BENCH_JOBS").ok().and_then(|n| n.parse().ok()).unwrap_or(2);
    let n = todo.len();
    println!("{n} scenes on {jobs} threads; load average {}", load_average());
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let mut rows = Vec::new();

    rows.push(("library", timed(&sweep, &todo, jobs, |p, r| Record::new(p, &r))));
    let dir = tmp.path().join("records");
    let (results, _) = Results::open(&dir, "bench").expect("results");
    rows.push((
        "+ records",
        timed(&sweep, &todo, jobs, |p, r| {
            let record = Record::new(p, &r);
            results.append(&record).expect("record");
            record
        }),
    ));
    drop(results);
    let dir = tmp.path().join("files");
    let (results, _) = Results::open(&dir, "bench").expect("results");
    rows.push(("+ run folders", timed(&sweep, &todo, jobs, |p, r| files(&dir, &results, p, r, total))));
    drop(results);

    // The command on the same scenes: a sweep file of the first n, if fewer.
    let cli_file = if n < total {
        let f = tmp.path().join("sweep.toml");
        let values = |axis: usize, count: usize| -> Vec<String> {
            (0..count).filter_map(|k| sweep.axes[axis].values.get(k)).map(|v| v.to_string()).collect()
        };
        let per = sweep.axes[1].values.len();
        assert_eq!(n % per, 0, "SWEEP_BENCH_SCENES must be a multiple of {per}");
        let (slopes, sizes) = (values(0, n / per), values(1, per));
        std::fs::write(
            &f,
            format!(
                "[base.time]\nend = 500.0\noutput_count = 5\n[base.output]\nprofiles = \"none\"\n[axes]\nslope_deg = [{}]\nsize_ratio = [{}]\n",
                slopes.join(", "),
                sizes.join(", ")
            ),
        )
        .expect("sweep file");
        f
    } else {
        file.clone()
    };
    let out = tmp.path().join("cli");
    let (children, start) = (common::cpu_seconds().1, Instant::now());
    let status = Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(["-q", "sweep"])
        .arg(&cli_file)
        .args(["--jobs", &jobs.to_string(), "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()
        .expect("grainsort");
    assert!(status.success());
    let cli = start.elapsed().as_secs_f64();
    assert_eq!(grainsort::output::read_records(&out).expect("records").records.len(), n);
    rows.push(("grainsort sweep", (cli, common::cpu_seconds().1 - children)));
    rows.push(("library, again", timed(&sweep, &todo, jobs, |p, r| Record::new(p, &r))));

    // Against the mean of the two library runs.
    let wall0 = (rows[0].1 .0 + rows[4].1 .0) / 2.0;
    let cpu0 = (rows[0].1 .1 + rows[4].1 .1) / 2.0;
    println!(
        "{:<18} {:>8} {:>10} {:>8} {:>13} {:>14} {:>13}",
        "", "wall s", "scenes/s", "CPU s", "CPU ms/scene", "wall overhead", "CPU overhead"
    );
    for (name, (wall, cpu)) in &rows {
        println!(
            "{name:<18} {wall:>8.2} {:>10.0} {cpu:>8.2} {:>13.3} {:>13.1}% {:>12.1}%",
            n as f64 / wall,
            1e3 * cpu / n as f64,
            100.0 * (wall / wall0 - 1.0),
            100.0 * (cpu / cpu0 - 1.0)
        );
    }
    println!("load average {}", load_average());
    first_scene(tmp.path(), jobs);
    println!("load average at the end {}", load_average());
}
