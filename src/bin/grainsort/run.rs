//! `grainsort run`: one run of a scene — as given, with `--verify`'s error estimate, or refined
//! to `--accuracy` (the scene's own key) — its files, and its account on the console.

use super::{load_with, prepare_out, print_warnings, progress, report_written, signals, Done, Exit, RunArgs};
use grainsort::output::{plot_dir, write_run, Contents};
use grainsort::run::TransportSummary;
use grainsort::scene::Scope;
use grainsort::text::{number, sig};
use grainsort::verify::{AccuracyReport, ErrorParts};
use grainsort::{ErrorEstimate, Failure, Outcome, Run, Solution};
use std::io;
use std::path::{Path, PathBuf};

pub fn run(args: &RunArgs, quiet: bool) -> Done {
    // `--accuracy` is the scene key, validated with the scene (as a TOML float: NaN is `nan`).
    let toml_float = |eps: f64| if eps.is_nan() { "nan".to_string() } else { format!("{eps:?}") };
    let extra: Vec<String> = args.accuracy.map(|eps| format!("accuracy={}", toml_float(eps))).into_iter().collect();
    let scene = load_with(&args.scene, &extra, Scope::Run)?;
    let out = &args.scene.out;
    prepare_out(out, Contents::Single)?;
    let mut bar = progress::Bar::new(&scene, quiet);
    let mut run = Run::new(&scene).observer(&mut bar).interrupt(signals::interrupt());
    match scene.accuracy {
        Some(eps) => say!("refining until every t_p and final centroid is within a relative {}", number(eps)),
        None if args.verify => {
            run = run.verify();
            say!(
                "estimating the error: reruns on N cells at tolerances × 10 and on N/2 and N/4 cells (2N where needed)"
            );
        }
        None => {}
    }
    let outcome = run.execute().map_err(|e| Exit::BadInput(e.to_string()))?;
    bar.finish();
    let written = with_plots(write_run(out, &outcome), &outcome.solution, out);
    print_outcome(&outcome);
    ending(&outcome, report_written(written))
}

/// The command's end: a failure of the run, of its estimate or of its accuracy is the command's
/// (exit 1), after what it computed was written; so is a file that could not be written.
pub fn ending(outcome: &Outcome, written: Done) -> Done {
    let (why, kept) = if let Some(f) = &outcome.failure {
        (format!("solver failed: {f}"), format!("outputs up to τ = {:.6e} were written", f.tau))
    } else if let Some(shortfall) = outcome.accuracy.as_ref().and_then(AccuracyReport::shortfall) {
        (shortfall, "the run it ended on was written".into())
    } else if let Some(Err(e)) = &outcome.estimate {
        (format!("error estimate failed: {e}"), "the run itself was written".into())
    } else {
        return written;
    };
    match written {
        Ok(()) => Err(Exit::Failed(format!("{why}; {kept}"))),
        Err(Exit::Failed(e) | Exit::BadInput(e)) => Err(Exit::Failed(format!("{why}; {e}"))),
    }
}

/// The plots of a run's files, when its scene asks for them.
pub fn with_plots(written: io::Result<Vec<PathBuf>>, solution: &Solution, out: &Path) -> io::Result<Vec<PathBuf>> {
    written.and_then(|mut w| {
        if solution.scene.output.plots {
            w.extend(plot_dir(out, None, solution.scene.time.spacing.is_geometric())?.written);
        }
        Ok(w)
    })
}

/// The run, its estimate and what the refinement tried, on the console.
pub fn print_outcome(outcome: &Outcome) {
    print_summary(&outcome.solution, outcome.failure.as_ref());
    if let Some(Ok(estimate)) = &outcome.estimate {
        print_estimate(&outcome.solution, estimate);
    }
    if let Some(report) = &outcome.accuracy {
        print_accuracy(report);
    }
}

/// The estimate on the console: each result ± its estimated error, with the signed spatial and
/// temporal parts (Q − Q_exact) whose sum it is.
fn print_estimate(s: &Solution, e: &ErrorEstimate) {
    let part = |e: &ErrorParts| format!("{:.2e} ({:+.1e} {:+.1e})", e.total.abs(), e.spatial, e.temporal);
    let (_, letter, _) = s.scene.physics.evolution.symbols();
    let t: Vec<String> = s
        .progress
        .iter()
        .filter_map(|p| e.time_to_progress(p.level).map(|est| format!("{letter}_{} ± {}", p.level, part(est))))
        .collect();
    say!("estimated error (spatial, temporal): {}", t.join(", "));
    say!("  z_A ± {}, z_B ± {}, final max |ΔX| ≈ {}", part(&e.z_a), part(&e.z_b), part(&e.profile));
}

/// Each run the refinement tried, and what it used.
fn print_accuracy(report: &AccuracyReport) {
    for step in &report.steps {
        let next = step.refined.map_or(String::new(), |r| format!(", refined the {}", r.name()));
        say!(
            "  N = {}, rtol {}: estimated relative error {:.2e}{next}",
            step.cells,
            number(step.rtol),
            step.relative.total
        );
    }
    say!(
        "accuracy {}: used N = {}, rtol {}, atol {}; estimated relative error {:.2e} (spatial {:.2e}, temporal {:.2e})",
        number(report.target),
        report.cells,
        number(report.rtol),
        number(report.atol),
        report.achieved.total,
        report.achieved.spatial,
        report.achieved.temporal
    );
}

/// The solution of a run on the console: scene, stop, progress, transport, cost and warnings.
pub fn print_summary(s: &Solution, failure: Option<&Failure>) {
    print_scene(s);
    let (symbol, _, _) = s.scene.physics.evolution.symbols();
    match failure {
        None => say!("{} at {symbol} = {:.6e}", s.stop, s.tau_end),
        Some(f) => say!("{}: {f}", s.stop),
    }
    print_progress_times(s);
    if let Some(c) = s.centroids.last() {
        say!("centroids z_A = {:.5}, z_B = {:.5}", c.z_a, c.z_b);
    }
    print_transport(s);
    let st = &s.stats;
    say!(
        "{} steps, {} rhs evaluations, {} Jacobians, {} LU factorisations, {:.3} s",
        st.steps,
        st.rhs_evals,
        st.jacobian_evals,
        st.linear_setups,
        s.wall_seconds
    );
    say!(
        "conservation error {:.1e}, X in [{}, {}], max |X − X∞| = {:.2e}",
        s.conservation_error,
        sig(s.x_min, 6),
        sig(s.x_max, 6),
        s.steady_state_error
    );
    print_warnings(&s.warnings);
}

/// The scene's physics and solver, and its coefficients.
fn print_scene(s: &Solution) {
    let sc = &s.scene.physics;
    let co = &s.coefficients;
    say!(
        "{} model, φ = {}°, r_A/r_B = {}, m_A/m_B = {}, e = {}, N = {}, {} (rtol {})",
        sc.model.name(),
        number(sc.slope_deg),
        number(sc.size_ratio),
        number(sc.mass_ratio),
        number(sc.restitution),
        s.scene.grid.cells,
        s.scene.solver.configuration(),
        number(s.scene.solver.rtol)
    );
    say!("K = {}, P = {:.6e}, c = {:.4}", sig(co.k, 7), co.p, co.c);
}

/// The progress times reached, also in seconds or metres when the grains are given.
fn print_progress_times(s: &Solution) {
    if s.progress.is_empty() {
        return;
    }
    let evolution = s.scene.physics.evolution;
    let (_, letter, unit) = evolution.symbols();
    let scale = s.scene.physics.grains.map(|g| evolution.scale(&g));
    let t: Vec<String> = s
        .progress
        .iter()
        .map(|p| match scale {
            Some(si) => format!("{letter}_{} = {:.4e} ({} {unit})", p.level, p.tau, sig(p.tau * si, 5)),
            None => format!("{letter}_{} = {:.4e}", p.level, p.tau),
        })
        .collect();
    say!("{}", t.join(", "));
}

/// The transport rates and distance at the end, also in SI units when the grains are given.
fn print_transport(s: &Solution) {
    let t = TransportSummary::new(s);
    let distance = match (t.distance, s.scene.physics.distance_integrated()) {
        (Some(d), _) => format!(", distance x' = {d:.5e}"),
        (None, true) => ", distance x' = not integrated".into(),
        (None, false) => String::new(),
    };
    say!("transport q_A = {}, q_B = {}, ū = {}{distance}", sig(t.q_a, 6), sig(t.q_b, 6), sig(t.mean_velocity, 6));
    if let (Some(qa), Some(qb), Some(u)) = (t.q_a_m2_per_s, t.q_b_m2_per_s, t.mean_velocity_m_per_s) {
        let metres = t.distance_m.map_or(String::new(), |d| format!(", distance {} m", sig(d, 5)));
        say!("  in SI: q_A = {qa:.4e} m²/s, q_B = {qb:.4e} m²/s, ū = {} m/s{metres}", sig(u, 5));
    }
}
