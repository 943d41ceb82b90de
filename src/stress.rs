//! The stress grid of `grainsort stress`: scenes over slope, size and mass ratios,
//! restitution, model and cell count, each run to its steady state and then on to 100× that
//! time, and checked against the requirements of docs/model.md §7 and §5.

use crate::model::Model;
use crate::scene::{CellSpacing, ProfileOutput, Scene};
use crate::solver::FailureKind;
use crate::{Mode, Outcome, Run, StopReason};
use rayon::prelude::*;
use serde::Serialize;

/// Slopes of the full grid, degrees.
pub const SLOPES: [f64; 9] = [10.0, 12.5, 15.0, 17.5, 20.0, 25.0, 30.0, 35.0, 40.0];
/// Size ratios r_A/r_B of the full grid.
pub const SIZE_RATIOS: [f64; 4] = [1.0, 1.1, 1.4, 2.0];
/// Mass ratios m_A/m_B of the full grid.
pub const MASS_RATIOS: [f64; 4] = [0.2, 1.0, 5.0, 10.0];
/// Restitutions of the full grid.
pub const RESTITUTIONS: [f64; 3] = [0.3, 0.65, 0.95];
/// Cell counts of the full grid.
pub const CELLS: [usize; 3] = [100, 1000, 5000];

/// What every scene must meet (issue 4): drift of the weighted mean of X,
/// overshoot of X past ±½ at any output (before the bound projection) within
/// [`crate::solver::Options::local_error_bound`], and max |X − X∞| at the end.
pub const MAX_CONSERVATION_ERROR: f64 = 1e-10;
/// See [`MAX_CONSERVATION_ERROR`]; also the tolerance at which the first run stops.
pub const MAX_STEADY_STATE_ERROR: f64 = 1e-6;
/// Solver tolerances of the grid. CVODE measures errors in a root-mean-square norm, which
/// lets an error confined to one cell (at a one-cell interface, say) be √N times the
/// tolerance: with the default rtol = 1e-6 the long runs end up to ~1e-5 away from X∞ at
/// N = 100. rtol = 1e-8 keeps √N·rtol·½ below [`MAX_STEADY_STATE_ERROR`] up to N = 5000.
pub const RTOL: f64 = 1e-8;
/// See [`RTOL`].
pub const ATOL: f64 = 1e-10;
/// The long run goes on to this multiple of the time the steady state was reached.
pub const HORIZON_FACTOR: f64 = 100.0;

/// One scene of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Case {
    /// Dry or wet.
    pub model: Model,
    /// Slope, degrees.
    pub slope_deg: f64,
    /// r_A/r_B.
    pub size_ratio: f64,
    /// m_A/m_B.
    pub mass_ratio: f64,
    /// e.
    pub restitution: f64,
    /// Number of cells.
    pub cells: usize,
    /// Cell spacing.
    pub spacing: CellSpacing,
}

impl Case {
    /// The scene, with docs/model.md defaults for everything the grid does not set.
    pub fn scene(&self) -> Scene {
        let mut s = Scene::default();
        s.physics.model = self.model;
        s.physics.slope_deg = self.slope_deg;
        s.physics.size_ratio = self.size_ratio;
        s.physics.mass_ratio = self.mass_ratio;
        s.physics.restitution = self.restitution;
        s.grid.cells = self.cells;
        s.solver.rtol = RTOL;
        s.solver.atol = ATOL;
        s.grid.spacing = self.spacing;
        s.output.profiles = ProfileOutput::None;
        s.output.centroids = false;
        s
    }
}

/// Every combination of the given axes, in the order slope, size, mass, e, model, cells.
pub fn cases(
    slopes: &[f64],
    size_ratios: &[f64],
    mass_ratios: &[f64],
    restitutions: &[f64],
    cells: &[usize],
    spacing: CellSpacing,
) -> Vec<Case> {
    let mut out = Vec::new();
    for &slope_deg in slopes {
        for &size_ratio in size_ratios {
            for &mass_ratio in mass_ratios {
                for &restitution in restitutions {
                    for model in [Model::Dry, Model::Wet] {
                        for &cells in cells {
                            out.push(Case { model, slope_deg, size_ratio, mass_ratio, restitution, cells, spacing });
                        }
                    }
                }
            }
        }
    }
    out
}

/// The full grid of issue 4 (2592 scenes).
pub fn full_grid(spacing: CellSpacing) -> Vec<Case> {
    cases(&SLOPES, &SIZE_RATIOS, &MASS_RATIOS, &RESTITUTIONS, &CELLS, spacing)
}

/// A representative subset (about 130 scenes, seconds on two cores): every slope at its
/// extreme size and mass ratios, both models, and the other axes at the extreme slopes.
pub fn quick_grid(spacing: CellSpacing) -> Vec<Case> {
    let mut out = cases(&SLOPES, &[1.1, 2.0], &[1.0, 10.0], &[0.65], &[100], spacing);
    // The other restitutions, the mass ratio below 1 and identical grains, at the extremes of slope.
    out.extend(cases(&[10.0, 40.0], &[1.0, 1.4], &[0.2, 5.0], &[0.3, 0.95], &[100], spacing));
    out.extend(cases(&[10.0, 20.0, 40.0], &[1.0], &[1.0], &[0.65], &[100], spacing));
    // Finer grids.
    out.extend(cases(&[10.0, 25.0, 40.0], &[2.0], &[10.0], &[0.95], &[1000], spacing));
    // Clustered grids where the interface is thinnest.
    out.extend(cases(&[10.0, 12.5, 15.0], &[1.1, 2.0], &[1.0], &[0.65], &[300], CellSpacing::Clustered));
    out
}

/// How a scene ended, ordered from best to worst.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// All requirements met.
    Ok,
    /// A typed solver failure, partial results kept; written as its flag.
    SolverFailure(#[serde(serialize_with = "flag_name")] FailureKind),
    /// The run finished but missed a requirement: which one.
    Violation(String),
}

impl Verdict {
    /// "ok", the failure flag, or the violated requirement.
    pub fn kind(&self) -> &str {
        match self {
            Verdict::Ok => "ok",
            Verdict::SolverFailure(kind) => kind.flag_name(),
            Verdict::Violation(what) => what,
        }
    }
}

/// A failure kind as its readable flag, as reports have always written it.
fn flag_name<S: serde::Serializer>(kind: &FailureKind, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(kind.flag_name())
}

/// The measurements of one scene.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The scene.
    pub case: Case,
    /// How it ended.
    pub outcome: Verdict,
    /// Details of a failure.
    pub message: String,
    /// τ at which max |X − X∞| first fell to [`MAX_STEADY_STATE_ERROR`] (0 if it started there).
    pub t_steady: f64,
    /// End of the long run.
    pub horizon: f64,
    /// Steps of both runs.
    pub steps: u64,
    /// Wall time of both runs, seconds.
    pub wall_seconds: f64,
    /// Largest conservation error (docs/model.md §7) at any output of either run.
    pub conservation_error: f64,
    /// Largest max(|X| − ½, 0) at any output.
    pub overshoot: f64,
    /// max |X − X∞| at the end of the long run.
    pub steady_state_error: f64,
    /// Cells across the interface (0.05 < X∞ + ½ < 0.95).
    pub interface_cells: usize,
}

/// Geometric output times from `first` to `end`, eight a decade, ending at `end` exactly.
fn output_times(first: f64, end: f64) -> Vec<f64> {
    let n = (8.0 * (end / first).log10()).ceil().max(1.0) as usize;
    (1..=n).map(|k| if k == n { end } else { first * (end / first).powf(k as f64 / n as f64) }).collect()
}

/// Runs a scene to its steady state, then again from τ = 0 to [`HORIZON_FACTOR`] × that time.
pub fn evaluate(case: &Case) -> Report {
    let mut report = Report::blank(*case);
    let mut scene = case.scene();
    // Times scale with 1/P (docs/model.md §7); sorting itself takes about 1/(P|K|).
    let co = scene.physics.coefficients();
    let unit = co.p.recip();
    let first = 1e-3 * unit / co.k.abs().max(1.0);
    scene.time.end = Some(1e6 * unit);
    scene.time.outputs = Some(output_times(first, 1e6 * unit));
    scene.time.stop_at_steady = Some(MAX_STEADY_STATE_ERROR);

    let Some((t_steady, reason)) = report.record(&scene) else { return report };
    if !matches!(reason, StopReason::SteadyState { .. }) {
        report.outcome = Verdict::Violation("no-steady-state".into());
        report.message = format!("max |X − X∞| = {:.2e} at τ_end = {t_steady:.3e}", report.steady_state_error);
        return report;
    }
    report.t_steady = t_steady;
    // A scene that starts steady (K = 0) is still integrated over a sorting time scale.
    report.horizon = HORIZON_FACTOR * if t_steady > 0.0 { t_steady } else { unit };
    scene.time.end = Some(report.horizon);
    scene.time.outputs = Some(output_times(first.min(0.01 * report.horizon), report.horizon));
    scene.time.stop_at_steady = None;
    if report.record(&scene).is_some() {
        report.check_requirements(&scene);
    }
    report
}

impl Report {
    /// A report of `case` with nothing measured yet.
    fn blank(case: Case) -> Report {
        Report {
            case,
            outcome: Verdict::Ok,
            message: String::new(),
            t_steady: f64::NAN,
            horizon: f64::NAN,
            steps: 0,
            wall_seconds: 0.0,
            conservation_error: 0.0,
            overshoot: 0.0,
            steady_state_error: f64::NAN,
            interface_cells: 0,
        }
    }

    /// Runs `scene` and adds its measurements; `None` (with the outcome set) if the scene
    /// was invalid or the solver failed, otherwise where and why the run stopped.
    fn record(&mut self, scene: &Scene) -> Option<(f64, StopReason)> {
        let Outcome { solution, failure, .. } = match Run::new(scene).mode(Mode::Plain).execute() {
            Ok(outcome) => outcome,
            Err(e) => {
                self.outcome = Verdict::Violation("invalid-scene".into());
                self.message = e.to_string();
                return None;
            }
        };
        self.steps += solution.stats.steps;
        self.wall_seconds += solution.wall_seconds;
        self.conservation_error = self.conservation_error.max(solution.conservation_error);
        self.overshoot = self.overshoot.max(solution.overshoot());
        self.steady_state_error = solution.steady_state_error;
        self.interface_cells = solution.interface_cells;
        match failure {
            None => Some((solution.tau_end, solution.stop)),
            Some(failure) => {
                self.outcome = Verdict::SolverFailure(failure.kind);
                self.message = failure.to_string();
                None
            }
        }
    }

    /// Marks the first requirement the measurements miss, if any, as the outcome.
    fn check_requirements(&mut self, scene: &Scene) {
        let violations = [
            (self.conservation_error > MAX_CONSERVATION_ERROR, "conservation"),
            (self.overshoot > scene.solver.local_error_bound(scene.grid.cells, 0.5), "bounds"),
            (
                self.steady_state_error.is_nan() || self.steady_state_error > MAX_STEADY_STATE_ERROR,
                "steady-state-error",
            ),
        ];
        if let Some((_, what)) = violations.iter().find(|(bad, _)| *bad) {
            self.outcome = Verdict::Violation(what.to_string());
            self.message = format!(
                "conservation {:.1e}, overshoot {:.1e}, max |X − X∞| {:.1e}",
                self.conservation_error, self.overshoot, self.steady_state_error
            );
        }
    }
}

/// Evaluates `cases` in parallel on rayon's current pool, calling `done` as each finishes.
/// The reports come back in the order of `cases`.
pub fn run(cases: &[Case], done: impl Fn(&Report) + Sync) -> Vec<Report> {
    cases
        .par_iter()
        .map(|c| {
            let r = evaluate(c);
            done(&r);
            r
        })
        .collect()
}
