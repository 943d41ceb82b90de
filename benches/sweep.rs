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
//! and `library` again at the end, to see how much the machine's load moved meanwhile.
//! `cargo bench --bench sweep`; figures in docs/benchmarks/sweep.md. `SWEEP_BENCH_SCENES=N`
//! runs the first N scenes only.

mod common;

use grainsort::output::{write_run, Results};
use grainsort::sweep::{self, Point, Record, Sweep};
use grainsort::Error;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").map_or("?".into(), |t| t.split(' ').take(3).collect::<Vec<_>>().join(" "))
}

/// Runs `points` on `jobs` threads with `each`, and returns the wall and CPU times.
fn timed(
    points: &[Point],
    jobs: usize,
    each: impl Fn(&Point, Result<grainsort::Solution, Error>) -> Record + Sync,
) -> (f64, f64) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().expect("a thread pool");
    let (cpu, start) = (common::cpu_seconds().0, Instant::now());
    let records = pool.install(|| sweep::run(points, &each));
    let wall = start.elapsed().as_secs_f64();
    assert!(records.iter().all(Record::is_ok), "every scene of the benchmark runs to its end");
    (wall, common::cpu_seconds().0 - cpu)
}

fn files(
    dir: &Path,
    results: &Results,
    point: &Point,
    result: Result<grainsort::Solution, Error>,
    total: usize,
) -> Record {
    let mut record = Record::new(point, &result);
    let place = results.place(point, total);
    write_run(&dir.join(&place), result.as_ref().expect("no failures"), None).expect("run folder");
    record.run_dir = Some(place);
    results.append(&record).expect("record");
    record
}

fn main() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/sweep/sweep.toml");
    let text = std::fs::read_to_string(&file).expect("benches/sweep/sweep.toml");
    let mut points = Sweep::from_toml(&text).and_then(|s| s.expand()).expect("a valid sweep");
    let total = points.len();
    if let Some(n) = std::env::var("SWEEP_BENCH_SCENES").ok().and_then(|n| n.parse().ok()) {
        points.truncate(n);
    }
    let jobs: usize = std::env::var("SWEEP_BENCH_JOBS").ok().and_then(|n| n.parse().ok()).unwrap_or(2);
    let n = points.len();
    println!("{n} scenes on {jobs} threads; load average {}", load_average());
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let mut rows = Vec::new();

    rows.push(("library", timed(&points, jobs, |p, r| Record::new(p, &r))));
    let dir = tmp.path().join("records");
    let (results, _) = Results::open(&dir, "bench").expect("results");
    rows.push((
        "+ records",
        timed(&points, jobs, |p, r| {
            let record = Record::new(p, &r);
            results.append(&record).expect("record");
            record
        }),
    ));
    drop(results);
    let dir = tmp.path().join("files");
    let (results, _) = Results::open(&dir, "bench").expect("results");
    rows.push(("+ run folders", timed(&points, jobs, |p, r| files(&dir, &results, p, r, total))));
    drop(results);

    // The command on the same scenes: a sweep file of the first n, if fewer.
    let cli_file = if n < total {
        let f = tmp.path().join("sweep.toml");
        let mut sweep = Sweep::from_toml(&text).expect("a valid sweep");
        let per = sweep.axes[1].values.len();
        assert_eq!(n % per, 0, "SWEEP_BENCH_SCENES must be a multiple of {per}");
        sweep.axes[0].values.truncate(n / per);
        let slopes: Vec<String> = sweep.axes[0].values.iter().map(|v| v.to_string()).collect();
        let sizes: Vec<String> = sweep.axes[1].values.iter().map(|v| v.to_string()).collect();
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
    rows.push(("library, again", timed(&points, jobs, |p, r| Record::new(p, &r))));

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
    println!("load average at the end {}", load_average());
}
