//! What the benches share to drive the programs outside grainsort: the C program
//! benches/c/fitted_flux.c, the diffsol peer (benches/peers/diffsol/) and the SciPy peer
//! (benches/peers/), which all read one input file and print one result format.
// Each bench uses part of this.
#![allow(dead_code)]

use grainsort::discretise::FiniteVolume;
use grainsort::solver::System;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Writes the input file of the outside programs: `n rtol atol tstop nout`, then 2A and
/// A tanh(Δ) per interior face, the cell weights W (of the conserved sum Σ W X), X(0) and the
/// output times.
pub fn write_discretisation(op: &FiniteVolume, rtol: f64, atol: f64, tstop: f64, outputs: &[f64], path: &Path) {
    let (face_a, face_t) = op.face_coefficients();
    let mut text = format!("{} {rtol:e} {atol:e} {tstop:e} {}\n", op.len(), outputs.len());
    for list in [face_a, face_t, op.weights(), &op.initial_state(), outputs] {
        for v in list {
            // `{:e}` prints the shortest form that reads back to the same double.
            write!(text, "{v:e} ").unwrap();
        }
        text.push('\n');
    }
    std::fs::write(path, text).expect("writable target/");
}

/// One call of an outside program: `steps seconds extra…` on its first line (the C program's
/// extras are right-hand-side evaluations, Jacobians, LU set-ups and CPU seconds; the diffsol
/// peer's its solve time and CPU seconds), X(tstop) on the second, then `t X(t)` per output time.
#[derive(Debug, Clone)]
pub struct ProgramRun {
    /// Integration steps.
    pub steps: u64,
    /// The fastest of the program's repeats, in seconds.
    pub seconds: f64,
    /// The program's further figures.
    pub extra: Vec<f64>,
    /// X(tstop).
    pub state: Vec<f64>,
    /// The output times reached, with X at each.
    pub outputs: Vec<(f64, Vec<f64>)>,
}

impl ProgramRun {
    /// The CPU seconds of the fastest repeat, the last of the extras.
    pub fn cpu_seconds(&self) -> f64 {
        self.extra.last().copied().unwrap_or(f64::NAN)
    }
}

/// Runs `binary` on `data` with `repeats` runs in one process; None (with the reason on
/// stderr) if it cannot run or fails.
pub fn run_program(binary: &Path, data: &Path, repeats: usize) -> Option<ProgramRun> {
    run_program_within(Command::new(binary).arg(data).arg(repeats.to_string()), None)
}

/// [`run_program`] for a prepared command, killed after `timeout` seconds if given.
pub fn run_program_within(command: &mut Command, timeout: Option<f64>) -> Option<ProgramRun> {
    let text = output_within(command, timeout)?;
    let numbers = |line: &str| line.split_whitespace().map(|v| v.parse().ok()).collect::<Option<Vec<f64>>>();
    let mut lines = text.lines();
    let mut head = lines.next()?.split_whitespace();
    let steps = head.next()?.parse().ok()?;
    let seconds = head.next()?.parse().ok()?;
    let extra = head.map(|v| v.parse().ok()).collect::<Option<_>>()?;
    let state = numbers(lines.next()?)?;
    let outputs =
        lines.map(|l| numbers(l).and_then(|v| Some((*v.first()?, v[1..].to_vec())))).collect::<Option<_>>()?;
    Some(ProgramRun { steps, seconds, extra, state, outputs })
}

/// The standard output of `command`, or None (with the reason on stderr) if it fails or runs
/// past `timeout` seconds, when it is killed.
pub fn output_within(command: &mut Command, timeout: Option<f64>) -> Option<String> {
    use std::io::Read as _;
    let mut child = command.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().ok()?;
    // Read the pipes while waiting: a full pipe would stall the child.
    let mut stdout = child.stdout.take()?;
    let mut stderr = child.stderr.take()?;
    let out = std::thread::spawn(move || {
        let mut text = String::new();
        stdout.read_to_string(&mut text).map(|_| text)
    });
    let err = std::thread::spawn(move || {
        let mut text = String::new();
        stderr.read_to_string(&mut text).map(|_| text)
    });
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().ok()? {
            break Some(status);
        }
        if timeout.is_some_and(|t| start.elapsed().as_secs_f64() > t) {
            child.kill().ok()?;
            child.wait().ok()?;
            break None;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let (out, err) = (out.join().ok()?.ok()?, err.join().ok()?.unwrap_or_default());
    match status {
        Some(s) if s.success() => Some(out),
        Some(_) => {
            eprintln!("{:?}: {err}", command.get_program());
            None
        }
        None => {
            eprintln!("{:?}: killed after {:.0} s", command.get_program(), timeout.unwrap_or(0.0));
            None
        }
    }
}

/// The diffsol peer's binary, built on first use with the cargo running this bench; None
/// (with the reason on stderr) if it does not build.
pub fn diffsol_peer() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let target = root.join("target/peers-diffsol");
    let binary = target.join("release/grainsort-diffsol-peer");
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--release", "--quiet", "--manifest-path"])
        .arg(root.join("benches/peers/diffsol/Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .status();
    match status {
        Ok(s) if s.success() && binary.exists() => Some(binary),
        _ => {
            eprintln!("diffsol peer did not build (benches/peers/diffsol/): its columns are left out");
            None
        }
    }
}

/// The C program compiled (afresh, it takes a moment) into target/c/: against Debian's library,
/// or with `release` against the Release build of benches/c/build-sundials.sh. None if that
/// build is missing or `cc` fails.
pub fn c_program(release: bool) -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let prefix = root.join("target/sundials-release");
    if release && !prefix.join("lib/libsundials_cvode.so").exists() {
        return None;
    }
    let binary = root.join(format!("target/c/fitted_flux-{}", if release { "release" } else { "debian" }));
    std::fs::create_dir_all(root.join("target/c")).ok()?;
    let mut cc = Command::new("cc");
    cc.arg("-O2").arg("-o").arg(&binary).arg(root.join("benches/c/fitted_flux.c"));
    if release {
        cc.arg(format!("-I{}", prefix.join("include").display()))
            .arg(format!("-L{}", prefix.join("lib").display()))
            .arg(format!("-Wl,-rpath,{}", prefix.join("lib").display()));
    }
    cc.args(["-lsundials_cvode", "-lm"]);
    if cc.status().is_ok_and(|s| s.success()) {
        Some(binary)
    } else {
        eprintln!("the C program benches/c/fitted_flux.c did not build");
        None
    }
}

/// max |a − b| over two states; NaN if their lengths differ.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() {
        return f64::NAN;
    }
    a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

/// CPU seconds (user + system) of this process, and of its waited-for children, from
/// /proc/self/stat (Linux; zeros elsewhere): the load of other processes on the machine moves
/// these far less than wall times.
pub fn cpu_seconds() -> (f64, f64) {
    let tick: f64 = Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse().ok())
        .unwrap_or(100.0);
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // The fields after the command name, which is in parentheses.
    let fields: Vec<f64> = stat
        .rsplit_once(')')
        .map_or(vec![], |(_, rest)| rest.split_whitespace().map(|f| f.parse().unwrap_or(0.0)).collect());
    let at = |i: usize| fields.get(i).copied().unwrap_or(0.0) / tick;
    // utime, stime, cutime, cstime are fields 14–17 of the line, 12–15 after the name.
    (at(11) + at(12), at(13) + at(14))
}
