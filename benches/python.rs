//! The Python package measured side by side in one run, into docs/benchmarks/python.md:
//!
//! 1. Call overhead: `grainsort.simulate` from Python against `grainsort::simulate` from Rust
//!    and against the command line (`grainsort run`) on the same scenes (the default scene,
//!    N = 200, and 15°, N = 1000), the fastest calls of interleaved rounds (each round: Rust
//!    calls, then a Python process's calls after one warm-up call, then command-line runs),
//!    and, where valgrind is installed, the instructions per call, which the load of a shared
//!    machine does not change (callgrind: the count of 1 + k calls less that of one call,
//!    over k).
//! 2. Work against error: grainsort from Python and the peers a Python user would otherwise
//!    pick (SciPy's `solve_ivp` BDF with `jac_sparsity`, LSODA with `lband = uband = 1`,
//!    scikit-sundae's CVODE band), all on the fitted-flux discretisation written here by
//!    `benches/common` and read by `benches/peers/scipy_peer.py`, at several tolerances. The
//!    error is max over outputs of |z_A − z_A,ref| against grainsort at rtol 1e-12; each peer's
//!    time is compared with grainsort's at the same error, interpolated on log–log axes.
//!
//! `cargo bench --bench python` first builds the package into target/python-bench-venv with the
//! peers (`python/benches/run.sh install`; `PYTHON_BENCH_NO_INSTALL=1` skips that).

mod common;

use grainsort::discretise::FiniteVolume;
use grainsort::scene::{apply_overrides, parse_table, DEFAULT_SCENE};
use grainsort::{simulate, Scene};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Interleaved rounds of the overhead measurement; each side's calls in a round take about
/// `ROUND_SECONDS`, and at least `MIN_CALLS`.
const ROUNDS: usize = 8;
const ROUND_SECONDS: f64 = 0.4;
const MIN_CALLS: usize = 3;
/// Command-line runs per round, each a process that writes its files.
const CLI_CALLS: usize = 3;
/// The environment that makes this binary run a scene `k` times and exit, for callgrind.
const CALLS_ENV: &str = "PYTHON_BENCH_CALLS";
const SCENE_ENV: &str = "PYTHON_BENCH_SCENE";
/// The interpreter of python/benches/run.sh's environment.
const VENV_PYTHON: &str = "target/python-bench-venv/bin/python";
/// The heading of the page's last section, written by hand from scripts/wheel-check.sh --bench.
const WHEEL: &str = "The wheel";
/// Relative tolerances of the work–error curves (atol = 1e-3 rtol).
const RTOLS: [f64; 5] = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// python/benches/run.sh with `args`: its stdout, one JSON value a line.
fn python(args: &[&str]) -> Vec<Value> {
    let out = Command::new(root().join("python/benches/run.sh")).args(args).output().expect("run.sh runs");
    if !out.status.success() {
        panic!("run.sh {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    String::from_utf8_lossy(&out.stdout).lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}

/// The scene the Python side gets with `overrides`: the embedded default with them applied.
fn scene(overrides: &Value) -> Scene {
    let mut table = parse_table(DEFAULT_SCENE).expect("the default scene parses");
    let typed: Vec<(&str, toml::Value)> = overrides
        .as_object()
        .expect("an object")
        .iter()
        .map(|(k, v)| (k.as_str(), toml::Value::try_from(v).expect("a TOML value")))
        .collect();
    apply_overrides(&mut table, typed).expect("overrides apply");
    Scene::from_table(table).expect("a valid scene")
}

/// The fastest of `calls` Rust calls, seconds, and the steps of the run.
fn rust_round(scene: &Scene, calls: usize) -> (f64, u64) {
    let mut best = f64::INFINITY;
    let mut steps = 0;
    for _ in 0..calls {
        let start = Instant::now();
        let run = simulate(scene).expect("the run succeeds");
        best = best.min(start.elapsed().as_secs_f64());
        steps = run.stats.steps;
    }
    (best, steps)
}

/// The fastest of `calls` runs of the command line, `grainsort run -q` with `overrides` as
/// `--set`, seconds: the process's start, the run, its files (profiles, centroids, summary)
/// and the lines it prints.
fn cli_round(overrides: &Value, calls: usize, out: &std::path::Path) -> f64 {
    let mut command = Command::new(env!("CARGO_BIN_EXE_grainsort"));
    command.args(["run", "-q", "--out"]).arg(out).stdout(std::process::Stdio::null());
    for (k, v) in overrides.as_object().expect("an object") {
        command.arg("--set").arg(format!("{k}={v}"));
    }
    let mut best = f64::INFINITY;
    for _ in 0..calls {
        let start = Instant::now();
        let status = command.status().expect("grainsort runs");
        best = best.min(start.elapsed().as_secs_f64());
        assert!(status.success(), "grainsort run failed: {command:?}");
    }
    best
}

/// A peer's or grainsort's point of the work–error curve.
#[derive(Debug, Clone)]
struct Point {
    rtol: f64,
    seconds: f64,
    error: f64,
}

/// log seconds of `curve` at `error`, linear in log error between its points sorted by error;
/// None outside its range.
fn seconds_at(curve: &[Point], error: f64) -> Option<f64> {
    let mut c: Vec<&Point> = curve.iter().collect();
    c.sort_by(|a, b| a.error.total_cmp(&b.error));
    let (lo, hi) = (c.first()?, c.last()?);
    if error < lo.error || error > hi.error {
        return None;
    }
    let w = c.windows(2).find(|w| w[0].error <= error && error <= w[1].error)?;
    let (e0, e1) = (w[0].error.ln(), w[1].error.ln());
    let s = if e1 > e0 { (error.ln() - e0) / (e1 - e0) } else { 0.0 };
    Some((w[0].seconds.ln() + s * (w[1].seconds.ln() - w[0].seconds.ln())).exp())
}

/// Instructions (callgrind's Ir) of `command`, all threads; None without valgrind.
fn instructions(command: &mut Command) -> Option<u64> {
    let file = std::env::temp_dir().join(format!("grainsort-callgrind-{}", std::process::id()));
    let program = command.get_program().to_owned();
    let args: Vec<_> = command.get_args().map(|a| a.to_owned()).collect();
    let envs: Vec<_> = command.get_envs().map(|(k, v)| (k.to_owned(), v.map(|v| v.to_owned()))).collect();
    let mut valgrind = Command::new("valgrind");
    valgrind.args(["--tool=callgrind", "--quiet"]).arg(format!("--callgrind-out-file={}", file.display()));
    valgrind.arg(program).args(args).current_dir(root());
    for (k, v) in envs {
        match v {
            Some(v) => valgrind.env(k, v),
            None => valgrind.env_remove(k),
        };
    }
    let ok = valgrind.output().ok()?.status.success();
    let text = std::fs::read_to_string(&file).ok()?;
    std::fs::remove_file(&file).ok();
    let total = text.lines().find_map(|l| l.strip_prefix("summary: ").or(l.strip_prefix("totals: ")))?;
    ok.then(|| total.trim().parse().ok()).flatten()
}

/// Instructions per call of each side: (Rust, Python), from 1 and 1 + k calls.
fn instructions_per_call(overrides: &str, k: u64) -> Option<(f64, f64)> {
    let per_call = |make: &dyn Fn(u64) -> Command| {
        let (one, more) = (instructions(&mut make(1))?, instructions(&mut make(1 + k))?);
        Some(more.saturating_sub(one) as f64 / k as f64)
    };
    let exe = std::env::current_exe().ok()?;
    let rust = per_call(&|calls| {
        let mut c = Command::new(&exe);
        c.env(CALLS_ENV, calls.to_string()).env(SCENE_ENV, overrides);
        c
    })?;
    let python = per_call(&|calls| {
        let mut c = Command::new(root().join(VENV_PYTHON));
        // No OpenBLAS threads, whose spinning would add instructions at random; grainsort uses no BLAS.
        c.arg("python/benches/bench.py").arg("calls").arg(overrides).arg(calls.to_string());
        c.env("OPENBLAS_NUM_THREADS", "1");
        c
    })?;
    Some((rust, python))
}

fn main() {
    // Under callgrind: run the scene k times and nothing else.
    if let (Some(calls), Some(overrides)) = (std::env::var_os(CALLS_ENV), std::env::var_os(SCENE_ENV)) {
        let overrides: Value = serde_json::from_str(&overrides.to_string_lossy()).expect("a JSON scene");
        let scene = scene(&overrides);
        for _ in 0..calls.to_string_lossy().parse().expect("a count") {
            simulate(&scene).expect("the run succeeds");
        }
        return;
    }
    if std::env::var_os("PYTHON_BENCH_NO_INSTALL").is_none() {
        eprintln!("building the package into target/python-bench-venv …");
        python(&["install"]);
    }
    let scenes = [
        ("default scene (dry 25°, N = 200, τ ≤ 6000)", json!({"time.end": 6000.0})),
        ("dry 15°, N = 1000, τ ≤ 1.5e4", json!({"slope_deg": 15.0, "grid.cells": 1000, "time.end": 1.5e4})),
    ];
    let dir = root().join("target/python-bench");
    std::fs::create_dir_all(&dir).expect("target/ writable");
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut md = String::new();
    writeln!(md, "# Python package (generated by `cargo bench --bench python`, but for \"{WHEEL}\" at the end)\n")
        .unwrap();
    writeln!(
        md,
        "Measured in one run on this 2-core machine, shared with other jobs (load average at the start: {}).\n",
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    )
    .unwrap();
    let mut overhead_md = format!(
        "## Call overhead\n\n`grainsort.simulate(overrides=…)` from Python against `grainsort::simulate(&scene)` from \
         Rust and against the command line (`grainsort run -q --set …`) on the same scene, rtol 1e-6: the fastest \
         call of each over {ROUNDS} interleaved rounds (each round: Rust calls, then a Python process's calls after \
         a warm-up call, about {ROUND_SECONDS} s of each, then {CLI_CALLS} command-line runs). The Python time \
         includes converting the scene, handing it to the solver thread, the NumPy arrays and the summary dict; \
         the command line's its start, the files it writes (profiles.csv, centroids.csv, \
         summary.json) and the summary it prints. Instructions per \
         call (valgrind's callgrind, every thread, the count of 1 + k calls less that of one, over k) do not \
         depend on the machine's load.\n\n\
         | scene | steps | Rust | Python | Python / Rust | CLI | CLI / Rust | instructions, Rust | instructions, \
         Python | Python / Rust |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut peers_md = String::from("## Against the Python peers, at equal error\n\n");
    writeln!(
        peers_md,
        "All tools solve the same fitted-flux discretisation (the input file of benches/common, read by \
         benches/peers/scipy_peer.py) with rtol in {{{}}} and atol = 1e-3 rtol, to the scene's 61 output times. \
         Error: max over the outputs of |z_A − z_A,ref|, the reference grainsort at rtol 1e-12. Times are \
         the fastest of three calls (one call when it takes over a second). \"grainsort at that error\" \
         interpolates grainsort's own curve on log–log axes at the peer's error; the ratio is the peer's \
         time over it (> 1: grainsort is faster). scikit-sundae's CVODE uses its band linear solver with \
         SUNDIALS' difference-quotient band Jacobian, as its documentation suggests for a banded problem.\n",
        RTOLS.iter().map(|r| format!("{r:e}")).collect::<Vec<_>>().join(", ")
    )
    .unwrap();
    for (name, overrides) in &scenes {
        let scene = scene(overrides);
        let arg = overrides.to_string();
        // 1. Overhead.
        let (single, _) = rust_round(&scene, 1);
        let calls = ((ROUND_SECONDS / single) as usize).max(MIN_CALLS);
        let (mut rust, mut py, mut cli, mut steps) = (f64::INFINITY, f64::INFINITY, f64::INFINITY, 0);
        let cli_out = dir.join("cli");
        for round in 0..ROUNDS {
            let (r, s) = rust_round(&scene, calls);
            let p = python(&["overhead", &arg, &calls.to_string()]);
            let p = &p[0];
            assert_eq!(p["steps"].as_u64(), Some(s), "Python and Rust take the same steps");
            let c = cli_round(overrides, CLI_CALLS, &cli_out);
            eprintln!("{name}, round {round}: Rust {r:.5} s, Python {:.5} s, CLI {c:.5} s", p["seconds"]);
            cli = cli.min(c);
            rust = rust.min(r);
            py = py.min(p["seconds"].as_f64().expect("seconds"));
            steps = s;
        }
        let counted = instructions_per_call(&arg, if single < 0.02 { 10 } else { 2 });
        let counts = counted.map_or("| — | — | — |".to_string(), |(r, p)| {
            format!("| {:.1} M | {:.1} M | {:.3} |", r / 1e6, p / 1e6, p / r)
        });
        writeln!(
            overhead_md,
            "| {name} | {steps} | {:.3} ms | {:.3} ms | {:.3} | {:.3} ms | {:.2} {counts}",
            rust * 1e3,
            py * 1e3,
            py / rust,
            cli * 1e3,
            cli / rust,
        )
        .unwrap();
        // 2. Work against error.
        let resolved = scene.resolved();
        let physics = resolved.physics;
        let op = FiniteVolume::new(&physics, &physics.coefficients(), resolved.grid().expect("a valid grid"));
        let data = dir.join(format!("{}-{}.txt", physics.slope_deg, resolved.grid.cells));
        common::write_discretisation(&op, 1e-6, 1e-9, resolved.horizon(), &resolved.output_times(), &data);
        let mut args = vec!["peers".to_string(), data.display().to_string(), arg.clone()];
        args.extend(RTOLS.iter().map(|r| r.to_string()));
        let lines = python(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let mut curves: Vec<(String, Vec<Point>)> = Vec::new();
        let mut notes = Vec::new();
        for l in &lines {
            let tool = l["tool"].as_str().unwrap_or("?").to_string();
            if let Some(why) = l["failed"].as_str().or(l["missing"].as_str()) {
                notes.push(format!("{tool} at rtol {}: {why}", l["rtol"]));
                continue;
            }
            let point = Point {
                rtol: l["rtol"].as_f64().expect("rtol"),
                seconds: l["seconds"].as_f64().expect("seconds"),
                error: l["error"].as_f64().expect("error"),
            };
            eprintln!("{name}: {tool} {point:?}");
            match curves.iter_mut().find(|(t, _)| *t == tool) {
                Some((_, c)) => c.push(point),
                None => curves.push((tool, vec![point])),
            }
        }
        write_peers(&mut peers_md, name, &curves, &notes);
    }
    md.push_str(&overhead_md);
    md.push('\n');
    md.push_str(&peers_md);
    // The wheel's section is scripts/wheel-check.sh --bench's, kept as it stands.
    let page = root().join("docs/benchmarks/python.md");
    let before = std::fs::read_to_string(&page).unwrap_or_default();
    if let Some(at) = before.find(&format!("## {WHEEL}\n")) {
        writeln!(md, "{}", before[at..].trim_end()).unwrap();
    }
    std::fs::write(page, md).expect("docs/benchmarks/ writable");
    eprintln!("wrote docs/benchmarks/python.md");
}

/// The work–error table of one scene.
fn write_peers(md: &mut String, name: &str, curves: &[(String, Vec<Point>)], notes: &[String]) {
    let Some((_, ours)) = curves.iter().find(|(t, _)| t == "grainsort") else {
        writeln!(md, "### {name}\n\ngrainsort did not run.\n").unwrap();
        return;
    };
    writeln!(md, "### {name}\n").unwrap();
    writeln!(
        md,
        "| tool | rtol | error | seconds | grainsort, same rtol | grainsort at that error | ratio at equal error |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|").unwrap();
    for (tool, curve) in curves {
        for p in curve {
            let same_tol = ours.iter().find(|q| q.rtol == p.rtol).map(|q| q.seconds);
            let at_error = seconds_at(ours, p.error);
            let cell = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("—".to_string(), f);
            writeln!(
                md,
                "| {tool} | {:e} | {:.2e} | {:.4} | {} | {} | {} |",
                p.rtol,
                p.error,
                p.seconds,
                cell(same_tol, &|s| format!("{s:.4}")),
                cell(at_error, &|s| format!("{s:.4}")),
                cell(at_error, &|s| format!("{:.1}×", p.seconds / s)),
            )
            .unwrap();
        }
    }
    // The range of the equal-error ratios of each peer.
    writeln!(md).unwrap();
    for (tool, curve) in curves.iter().filter(|(t, _)| t != "grainsort") {
        let ratios: Vec<f64> = curve.iter().filter_map(|p| seconds_at(ours, p.error).map(|s| p.seconds / s)).collect();
        if ratios.is_empty() {
            writeln!(md, "- {tool}: no error within grainsort's range.").unwrap();
            continue;
        }
        let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &r| (lo.min(r), hi.max(r)));
        writeln!(md, "- {tool}: {lo:.1}–{hi:.1}× grainsort's time at equal error ({} points).", ratios.len()).unwrap();
    }
    for n in notes {
        writeln!(md, "- {n}").unwrap();
    }
    writeln!(md).unwrap();
}
