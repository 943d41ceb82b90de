//! Runs one scene with several methods and measures each against a tight reference:
//! the logic of `grainsort compare` and of the work-precision benchmark.
//!
//! The reference is `bdf-band` with rtol = atol = [`REFERENCE_TOLERANCE`] on the same grid,
//! run without stop events to the latest time any method reached, with outputs at every
//! time a method stopped, so that each error is taken at the method's own final time.

use crate::scene::ProfileOutput;
use crate::scene::SceneError;
use crate::solver::{Configuration, FailureKind, Stats};
use crate::{CentroidRow, Mode, Outcome, Run, Scene, Solution};
use serde::Serialize;
use std::collections::HashMap;
use std::fmt;

/// rtol = atol of the reference run.
pub const REFERENCE_TOLERANCE: f64 = 1e-12;

/// How a method's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// It reached the scene's stop.
    Completed,
    /// The wall-clock budget ran out first.
    BudgetExceeded,
    /// The integrator failed.
    Failed,
}

/// One method's run: one object of `compare.json`.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRun {
    /// The method with its linear solver.
    pub method: Configuration,
    /// How the run ended.
    pub status: Status,
    /// In words, e.g. "budget exceeded at τ = 1.2e3".
    pub outcome: String,
    /// τ at which the run ended.
    pub tau_end: f64,
    /// Counters, as in `summary.json` (so far, when the run did not complete).
    pub stats: Stats,
    /// Wall time of the integration, seconds.
    pub wall_seconds: f64,
    /// max_i |X_i − X_ref,i| at `tau_end`; `None` until measured, or without a reference.
    pub error: Option<f64>,
    /// max over output times of |z_A − z_A,ref| and |z_B − z_B,ref|.
    pub centroid_error: Option<f64>,
    #[serde(skip)]
    final_state: Vec<f64>,
    #[serde(skip)]
    centroids: Vec<CentroidRow>,
}

/// Runs `scene` with `method`, within `max_seconds` of wall time if given. Only a scene
/// error is an `Err`; a solver failure or a budget stop is a [`MethodRun`] with its counts.
pub fn run_method(scene: &Scene, method: Configuration, max_seconds: Option<f64>) -> Result<MethodRun, SceneError> {
    let mut s = scene.clone();
    s.solver = s.solver.with_configuration(method);
    let info = method.method.info();
    s.solver.max_order = s.solver.max_order.filter(|_| !info.fixed_order && scene.solver.method == method.method);
    s.solver.stability_limit_detection &= info.implicit;
    s.solver.jacobian_steps = s.solver.jacobian_steps.filter(|_| info.implicit);
    s.solver.max_seconds = max_seconds;
    s.output.profiles = ProfileOutput::None;
    s.output.centroids = true;
    let Outcome { solution, failure, .. } = Run::new(&s).mode(Mode::Plain).execute()?;
    let (status, outcome) = match failure {
        None => (Status::Completed, format!("{} at τ = {:.6e}", solution.stop, solution.tau_end)),
        Some(f) if matches!(f.kind, FailureKind::WallBudget { .. }) => {
            (Status::BudgetExceeded, format!("budget exceeded at τ = {:.6e}", f.tau))
        }
        Some(f) => (Status::Failed, f.to_string()),
    };
    let Solution { tau_end, stats, wall_seconds, final_state, centroids, .. } = solution;
    Ok(MethodRun {
        method,
        status,
        outcome,
        tau_end,
        stats,
        wall_seconds,
        error: None,
        centroid_error: None,
        final_state: final_state.to_vec(),
        centroids,
    })
}

/// The reference solution at every time the runs it was made for need.
pub struct Reference {
    solution: Solution,
    /// Row of `solution.x` for each output time (by its bits).
    rows: HashMap<u64, usize>,
}

impl Reference {
    /// Runs `bdf-band` at [`REFERENCE_TOLERANCE`] on `scene`'s grid to the latest
    /// `tau_end` of `runs`, with outputs at the scene's output times before it and at
    /// every `tau_end`.
    pub fn new(scene: &Scene, runs: &[MethodRun]) -> Result<Reference, crate::Error> {
        let end = runs.iter().map(|r| r.tau_end).fold(0.0, f64::max);
        let mut times: Vec<f64> = scene.output_times().into_iter().filter(|&t| t > 0.0 && t <= end).collect();
        times.extend(runs.iter().map(|r| r.tau_end).filter(|&t| t > 0.0));
        times.sort_by(f64::total_cmp);
        times.dedup();
        let mut s = scene.clone();
        s.solver = s.solver.with_configuration(Configuration::default());
        s.solver.rtol = REFERENCE_TOLERANCE;
        s.solver.atol = REFERENCE_TOLERANCE;
        s.solver.max_order = None;
        s.solver.max_seconds = None;
        s.run_until(end, times);
        s.output.profiles = ProfileOutput::All;
        let solution = crate::simulate(&s)?;
        let rows = solution.tau.iter().enumerate().map(|(i, t)| (t.to_bits(), i)).collect();
        Ok(Reference { solution, rows })
    }

    /// Sets `run.error` and `run.centroid_error`.
    pub fn measure(&self, run: &mut MethodRun) {
        let row = |t: f64| self.rows.get(&t.to_bits()).copied();
        run.error = row(run.tau_end).map(|i| {
            let x = self.solution.x.row(i);
            x.iter().zip(&run.final_state).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        });
        run.centroid_error = run.centroids.iter().try_fold(0.0f64, |m, c| {
            let r = &self.solution.centroids[row(c.tau)?];
            Some(m.max((c.z_a - r.z_a).abs()).max((c.z_b - r.z_b).abs()))
        });
    }

    /// Steps and wall time of the reference run.
    pub fn cost(&self) -> (u64, f64) {
        (self.solution.stats.steps, self.solution.wall_seconds)
    }
}

/// A scene run with several methods, measured against the reference.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Number of cells.
    pub cells: usize,
    /// The budget per method, seconds.
    pub max_seconds: Option<f64>,
    /// One run per method, in the order asked.
    pub runs: Vec<MethodRun>,
    /// Why there are no errors, if the reference failed.
    pub reference_failure: Option<String>,
    /// Steps and wall time of the reference run.
    pub reference_cost: Option<(u64, f64)>,
}

/// Runs `scene` with each of `methods`, calling `done` after each, then the reference.
pub fn compare(
    scene: &Scene,
    methods: &[Configuration],
    max_seconds: Option<f64>,
    done: &mut dyn FnMut(&MethodRun),
) -> Result<Comparison, SceneError> {
    scene.validate()?;
    let scene = scene.resolved();
    let mut runs = Vec::new();
    for &m in methods {
        let run = run_method(&scene, m, max_seconds)?;
        done(&run);
        runs.push(run);
    }
    let (reference_failure, reference_cost) = match Reference::new(&scene, &runs) {
        Ok(reference) => {
            runs.iter_mut().for_each(|r| reference.measure(r));
            (None, Some(reference.cost()))
        }
        Err(e) => (Some(e.to_string()), None),
    };
    Ok(Comparison { cells: scene.grid.cells, max_seconds, runs, reference_failure, reference_cost })
}

impl Comparison {
    /// The `bdf-band` run, the base of the ratios.
    pub fn base(&self) -> Option<&MethodRun> {
        self.runs.iter().find(|r| r.method == Configuration::default())
    }

    /// `run`'s steps and wall time as ratios to `bdf-band`'s.
    pub fn ratios(&self, run: &MethodRun) -> Option<(f64, f64)> {
        self.base().map(|b| (run.stats.steps as f64 / b.stats.steps as f64, run.wall_seconds / b.wall_seconds))
    }

    /// For a run stopped by the budget before the time `bdf-band` stopped at, its steps
    /// extrapolated linearly in τ to that time (explicit steps are stability-limited, so
    /// about constant once the front has passed).
    pub fn extrapolated_steps(&self, run: &MethodRun) -> Option<f64> {
        let base = self.base().filter(|b| b.status == Status::Completed)?;
        extrapolated_steps(run, base.tau_end)
    }
}

/// `run`'s steps extrapolated linearly in τ to `goal`, if the budget stopped it before.
pub fn extrapolated_steps(run: &MethodRun, goal: f64) -> Option<f64> {
    (run.status == Status::BudgetExceeded && run.tau_end > 0.0 && run.tau_end < goal)
        .then(|| run.stats.steps as f64 * goal / run.tau_end)
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or_else(|| "–".into(), f)
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "errors against bdf-band with rtol = atol = {REFERENCE_TOLERANCE:e} on the same grid (N = {}), \
             at each method's final τ; ratios are to bdf-band",
            self.cells
        )?;
        if let Some(why) = &self.reference_failure {
            writeln!(f, "no errors: the reference run failed: {why}")?;
        }
        writeln!(
            f,
            "{:<15} {:>9} {:>8} {:>10} {:>7} {:>8} {:>6} {:>9} {:>8} {:>9} {:>9}  outcome",
            "method", "steps", "×bdf", "rhs evals", "(DQ)", "Jac", "LU", "wall s", "×bdf", "error", "centroid"
        )?;
        for r in &self.runs {
            let ratios = self.ratios(r);
            let s = &r.stats;
            let mut outcome = r.outcome.clone();
            if let Some(x) = self.extrapolated_steps(r) {
                outcome += &format!(" (≈ {x:.3e} steps extrapolated to bdf-band's τ_end)");
            }
            writeln!(
                f,
                "{:<15} {:>9} {:>8} {:>10} {:>7} {:>8} {:>6} {:>9.4} {:>8} {:>9} {:>9}  {outcome}",
                r.method.name(),
                s.steps,
                opt(ratios.map(|r| r.0), |v| format!("{v:.3}")),
                s.rhs_evals,
                s.rhs_evals_jacobian,
                s.jacobian_evals,
                s.linear_setups,
                r.wall_seconds,
                opt(ratios.map(|r| r.1), |v| format!("{v:.3}")),
                opt(r.error, |v| format!("{v:.2e}")),
                opt(r.centroid_error, |v| format!("{v:.2e}")),
            )?;
        }
        Ok(())
    }
}
