//! What the benches share to drive the programs outside grainsort: the C program
//! benches/c/fitted_flux.c, the diffsol peer (benches/peers/diffsol/) and the SciPy peer
//! (benches/peers/), which all read one input file and print one result format.
// Each bench uses part of this.
#![allow(dead_code)]

use grainsort::discretise::FiniteVolume;
use grainsort::solver::Problem;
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
/// extras are right-hand-side evaluations, Jacobians and LU set-ups; the diffsol peer's is its
/// solve time), X(tstop) on the second.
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
}

/// Runs `binary` on `data` with `repeats` runs in one process; None (with the reason on
/// stderr) if it cannot run or fails.
pub fn run_program(binary: &Path, data: &Path, repeats: usize) -> Option<ProgramRun> {
    let out = Command::new(binary).arg(data).arg(repeats.to_string()).output().ok()?;
    if !out.status.success() {
        eprintln!("{}: {}", binary.display(), String::from_utf8_lossy(&out.stderr));
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let mut head = lines.next()?.split_whitespace();
    let steps = head.next()?.parse().ok()?;
    let seconds = head.next()?.parse().ok()?;
    let extra = head.map(|v| v.parse().ok()).collect::<Option<_>>()?;
    let state = lines.next()?.split_whitespace().map(|v| v.parse().ok()).collect::<Option<_>>()?;
    Some(ProgramRun { steps, seconds, extra, state })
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
