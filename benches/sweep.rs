//! Sweep throughput and the per-scene cost of the sweep directory, side by side in one run: the
//! first `SWEEP_BENCH_SCENES` (default all 10 000) scenes of `benches/sweep/sweep.toml` on a pool of
//! `SWEEP_BENCH_JOBS` threads (default 2), in `SWEEP_BENCH_ROUNDS` (default 2) interleaved rounds of
//!
//! - `library`: `sweep::run` and `Record::new` only, no file (the scenes run in one loop);
//! - `sweep directory`: `output::SweepDir` (what `grainsort sweep` and Python's `sweep(out=…)` do:
//!   each scene's folder, its record in a batch);
//! - `grainsort sweep`: the command itself, as a child process;
//! - `library, no tables` and `sweep directory, no tables`: the same scenes asking for no tables
//!   (`output.centroids = false`, `output.transport = false`), so that a record is all a scene writes;
//!
//! plots off (`grainsort plot` of the records timed apart), the fastest round of each kept; then the
//! time to the first scene of a 10⁵-scene sweep (1000 slopes × 100 α, the library's plan and the
//! command's first scene folder, with its peak RSS by then), against the binary `SWEEP_BENCH_BEFORE`
//! names (an older build), interleaved, when it is set. `cargo bench --bench sweep`; figures in
//! docs/benchmarks/sweep.md.

mod common;

use grainsort::output::SweepDir;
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

/// Seconds from the start of `binary sweep file` to its first scene's folder, and its peak RSS then (MB).
fn first_folder(binary: &Path, file: &Path, dir: &Path, jobs: usize) -> (f64, f64) {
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
    // A scene's folder takes its name when its files are whole; its record follows with its batch.
    let runs = out.join("runs");
    let placed = || {
        std::fs::read_dir(&runs)
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| !e.file_name().to_string_lossy().starts_with('.'))
    };
    let mut peak = 0.0f64;
    while !placed() {
        assert!(child.try_wait().expect("a child").is_none(), "{} ended before its first scene", binary.display());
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
/// `grainsort sweep`'s first scene folder and peak RSS, three times, interleaved with `before`'s.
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
                let (seconds, peak) = first_folder(binary, &file, dir, jobs);
                println!("10^5 scenes, grainsort sweep ({name}), round {round}: first scene's folder at {seconds:.2} s, peak RSS {peak:.0} MB");
            }
        }
    }
}

/// `SweepDir::run` and `finish` of `sweep` (no plots) into `dir` on `jobs` threads: what
/// `grainsort sweep` and Python's `sweep(out=…)` do; the wall and CPU times.
fn sweep_dir(sweep: &Sweep, dir: &Path, n: usize, jobs: usize) -> (f64, f64) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().expect("a thread pool");
    let (cpu, start) = (common::cpu_seconds().0, Instant::now());
    let opened = SweepDir::open(dir, sweep, None, false, None, "bench").expect("a sweep directory");
    let ran = pool.install(|| opened.run(None, |_| (), |_, _, _| ())).expect("every scene is made");
    let finished = opened.finish(&ran.results);
    drop(opened);
    let wall = start.elapsed().as_secs_f64();
    assert!(finished.problems.is_empty() && finished.failed == 0 && finished.unwritten.is_empty());
    assert_eq!(finished.ok, n);
    (wall, common::cpu_seconds().0 - cpu)
}

/// The text of a sweep of the first `n` scenes of `sweep` (the benchmark's two axes), without plots,
/// asking for the tables or for none.
fn first_scenes(sweep: &Sweep, n: usize, tables: bool) -> String {
    let values = |axis: usize, count: usize| -> Vec<String> {
        (0..count).filter_map(|k| sweep.axes[axis].values.get(k)).map(|v| v.to_string()).collect()
    };
    let per = sweep.axes[1].values.len();
    assert_eq!(n % per, 0, "SWEEP_BENCH_SCENES must be a multiple of {per}");
    let (slopes, sizes) = (values(0, n / per), values(1, per));
    let no_tables = if tables { "" } else { "centroids = false\ntransport = false\n" };
    format!(
        "[base.time]\nend = 500.0\noutput_count = 5\n[base.output]\nprofiles = \"none\"\nplots = false\n{no_tables}\
         [axes]\nslope_deg = [{}]\nsize_ratio = [{}]\n",
        slopes.join(", "),
        sizes.join(", ")
    )
}

/// `grainsort sweep file` into `out` on `jobs` threads: its wall time and its CPU time.
fn command(file: &Path, out: &Path, jobs: usize) -> (f64, f64) {
    let (children, start) = (common::cpu_seconds().1, Instant::now());
    let status = Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(["-q", "sweep"])
        .arg(file)
        .args(["--jobs", &jobs.to_string(), "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .status()
        .expect("grainsort");
    assert!(status.success());
    (start.elapsed().as_secs_f64(), common::cpu_seconds().1 - children)
}

fn main() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/sweep/sweep.toml");
    let sweep =
        Sweep::from_toml(&std::fs::read_to_string(&file).expect("benches/sweep/sweep.toml")).expect("a valid sweep");
    let env = |name: &str, default: usize| std::env::var(name).ok().and_then(|n| n.parse().ok()).unwrap_or(default);
    let n = env("SWEEP_BENCH_SCENES", sweep.axes.iter().map(|a| a.values.len()).product());
    let jobs = env("SWEEP_BENCH_JOBS", 2);
    let rounds = env("SWEEP_BENCH_ROUNDS", 2);
    println!("{n} scenes on {jobs} threads, {rounds} rounds; load average {}", load_average());
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let text = first_scenes(&sweep, n, true);
    let tables = Sweep::from_toml(&text).expect("a valid sweep");
    let bare = Sweep::from_toml(&first_scenes(&sweep, n, false)).expect("a valid sweep");
    let cli_file = tmp.path().join("sweep.toml");
    std::fs::write(&cli_file, &text).expect("sweep file");
    let todo: Vec<usize> = (0..n).collect();
    let names = ["library", "sweep directory", "grainsort sweep", "library, no tables", "sweep directory, no tables"];
    let mut best = [(f64::INFINITY, f64::INFINITY); 5];
    for round in 0..rounds {
        let dir = |name: &str| tmp.path().join(format!("{name}-{round}"));
        let times = [
            timed(&tables, &todo, jobs, |p, r| Record::new(p, &r)),
            sweep_dir(&tables, &dir("dir"), n, jobs),
            command(&cli_file, &dir("cli"), jobs),
            timed(&bare, &todo, jobs, |p, r| Record::new(p, &r)),
            sweep_dir(&bare, &dir("bare"), n, jobs),
        ];
        for (k, (wall, cpu)) in times.into_iter().enumerate() {
            println!("round {}: {:<28} {wall:>8.2} s wall {cpu:>8.2} s CPU", round + 1, names[k]);
            best[k] = (best[k].0.min(wall), best[k].1.min(cpu));
        }
    }
    let out = tmp.path().join("cli-0");
    assert_eq!(grainsort::output::read_records(&out).expect("records").records.len(), n);
    let start = Instant::now();
    let plotted =
        Command::new(env!("CARGO_BIN_EXE_grainsort")).args(["-q", "plot"]).arg(&out).status().expect("grainsort");
    assert!(plotted.success());
    println!(
        "grainsort plot of the {n} records (once, at the end of a sweep that draws them): {:.2} s",
        start.elapsed().as_secs_f64()
    );

    println!("fastest of the rounds; overheads against the library row of the same scenes");
    println!(
        "{:<28} {:>8} {:>10} {:>8} {:>13} {:>14} {:>13} {:>16}",
        "", "wall s", "scenes/s", "CPU s", "CPU ms/scene", "wall overhead", "CPU overhead", "CPU µs/scene more"
    );
    for (k, (wall, cpu)) in best.iter().enumerate() {
        let (wall0, cpu0) = best[if k < 3 { 0 } else { 3 }];
        println!(
            "{:<28} {wall:>8.2} {:>10.0} {cpu:>8.2} {:>13.3} {:>13.1}% {:>12.1}% {:>16.0}",
            names[k],
            n as f64 / wall,
            1e3 * cpu / n as f64,
            100.0 * (wall / wall0 - 1.0),
            100.0 * (cpu / cpu0 - 1.0),
            1e6 * (cpu - cpu0) / n as f64
        );
    }
    println!("load average {}", load_average());
    first_scene(tmp.path(), jobs);
    println!("load average at the end {}", load_average());
}
