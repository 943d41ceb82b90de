//! diffsol's BDF on grainsort's finite-volume discretisation: the diffsol line of
//! benches/rust_modules.rs (issue 6, target 3).
//!
//! Usage: `grainsort-diffsol-peer FILE REPEATS`. FILE is the input of
//! benches/c/fitted_flux.c, written by the bench: `n rtol atol tstop nout`, then 2A and
//! A tanh(Δ) per interior face (n − 1 each), the cell widths W (n), X(0) (n) and the output
//! times (nout). Integrates to `tstop` with dense output at the output times before it, as
//! the C program does, and prints `steps fastest-seconds fastest-solve-seconds cpu-seconds`
//! (the CPU time of the fastest solve), X(tstop) on a second line and then one line per output
//! time, `t X(t)`. The solve time leaves out building the problem.
//!
//! The right-hand side and J(x)·v repeat the C program's arithmetic. diffsol builds the
//! Jacobian from J·v: it detects the tridiagonal pattern, colours the columns and factorises
//! with faer's sparse LU. (Its dense alternative, nalgebra's LU without colouring, took 19×
//! longer at N = 200 and 93 s at N = 1000.) The detection probes every column at
//! once, O(N²) in time and memory (9 GB at N = 20 000), which is why the build is timed apart.
//! diffsol has no projection onto the bounds and no event functions here.

use diffsol::{DenseMatrix, FaerSparseLU, FaerSparseMat, OdeBuilder, OdeSolverMethod};
use std::time::Instant;

struct Data {
    n: usize,
    rtol: f64,
    atol: f64,
    tstop: f64,
    fa: Vec<f64>,
    ft: Vec<f64>,
    inv_w: Vec<f64>,
    x0: Vec<f64>,
    tout: Vec<f64>,
}

fn read(path: &str) -> Result<Data, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut words = text.split_whitespace();
    let mut next = || -> Result<f64, String> {
        let w = words.next().ok_or("short input")?;
        w.parse().map_err(|e| format!("{w}: {e}"))
    };
    let (n, rtol, atol, tstop, nout) = (next()? as usize, next()?, next()?, next()?, next()? as usize);
    let mut array = |len: usize| (0..len).map(|_| next()).collect::<Result<Vec<_>, _>>();
    let (fa, ft, w, x0, tout) = (array(n - 1)?, array(n - 1)?, array(n)?, array(n)?, array(nout)?);
    let inv_w = w.iter().map(|w| 1.0 / w).collect();
    Ok(Data { n, rtol, atol, tstop, fa, ft, inv_w, x0, tout })
}

/// One whole run: steps, the wall and CPU seconds after the problem is built, and X at each of
/// `t_evals`.
fn run(d: &Data, t_evals: &[f64]) -> Result<(usize, f64, f64, Vec<Vec<f64>>), String> {
    let rhs = |x: &[f64], _p: &[f64], _t: f64, dx: &mut [f64]| {
        let mut below = 0.0;
        for i in 0..d.n - 1 {
            let above = -d.fa[i] * (x[i + 1] - x[i]) - d.ft[i] * (1.0 - 4.0 * x[i] * x[i + 1]);
            dx[i] = (below - above) * d.inv_w[i];
            below = above;
        }
        dx[d.n - 1] = below * d.inv_w[d.n - 1];
    };
    let jac_v = |x: &[f64], _p: &[f64], _t: f64, v: &[f64], dx: &mut [f64]| {
        let mut below = 0.0;
        for i in 0..d.n - 1 {
            let above = (d.fa[i] + 4.0 * d.ft[i] * x[i + 1]) * v[i] + (-d.fa[i] + 4.0 * d.ft[i] * x[i]) * v[i + 1];
            dx[i] = (below - above) * d.inv_w[i];
            below = above;
        }
        dx[d.n - 1] = below * d.inv_w[d.n - 1];
    };
    let mut problem = OdeBuilder::<FaerSparseMat<f64>>::new()
        .rtol(d.rtol)
        .atol([d.atol])
        .rhs_implicit(rhs, jac_v)
        .init(|_p, _t, x: &mut [f64]| x.copy_from_slice(&d.x0), d.n)
        .build()
        .map_err(|e| e.to_string())?;
    problem.ode_options.max_number_timesteps = 1_000_000;
    let (start, cpu) = (Instant::now(), cpu_time::ProcessTime::now());
    let mut solver = problem.bdf::<FaerSparseLU<f64>>().map_err(|e| e.to_string())?;
    let (ys, _) = solver.solve_dense(t_evals).map_err(|e| e.to_string())?;
    let xs = (0..t_evals.len()).map(|k| (0..d.n).map(|i| ys.get_index(i, k)).collect()).collect();
    let (wall, cpu) = (start.elapsed().as_secs_f64(), cpu.elapsed().as_secs_f64());
    Ok((solver.get_statistics().number_of_steps, wall, cpu, xs))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(repeats)) = (args.get(1), args.get(2).and_then(|r| r.parse::<usize>().ok())) else {
        eprintln!("usage: grainsort-diffsol-peer FILE REPEATS");
        std::process::exit(2);
    };
    let d = read(path).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let mut t_evals: Vec<f64> = d.tout.iter().copied().filter(|&t| t > 0.0 && t < d.tstop).collect();
    t_evals.push(d.tstop);
    let (mut best, mut best_solve) = ((f64::INFINITY, 0, Vec::new()), (f64::INFINITY, 0.0));
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let result = run(&d, &t_evals);
        let seconds = start.elapsed().as_secs_f64();
        match result {
            Ok((steps, solve, cpu, xs)) => {
                if solve < best_solve.0 {
                    best_solve = (solve, cpu);
                }
                if seconds < best.0 {
                    best = (seconds, steps, xs);
                }
            }
            Err(e) => {
                eprintln!("diffsol failed: {e}");
                std::process::exit(1);
            }
        }
    }
    let line = |x: &[f64]| x.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(" ");
    println!("{} {:e} {:e} {:e}", best.1, best.0, best_solve.0, best_solve.1);
    println!("{}", best.2.last().map_or(String::new(), |x| line(x)));
    for (t, x) in t_evals.iter().zip(&best.2) {
        println!("{t:e} {}", line(x));
    }
}
