//! An error bar on every answer: the discretisation error of a run's progress times, final
//! centroids and final profile, split into its spatial and temporal parts, estimated by
//! Richardson extrapolation from reruns of the same scene; and the refinement of [`crate::Run::accuracy`], which refines a
//! scene until that estimate meets a requested accuracy.
//!
//! # Method
//! A run at N cells and tolerances (rtol, atol) is the *base*. Its error in a quantity Q is
//! the sum of a spatial part (the semi-discrete solution on N cells against the exact one)
//! and a temporal part (the integrator's error at those tolerances against the exact
//! semi-discrete solution). The comparison runs are chosen to cost little beside the base:
//!
//! - **Temporal**: one run on N cells at the tolerances × [`TEMPORAL_TOLERANCE_RATIO`] (rtol and
//!   atol alike; ÷ it where that would pass [`LOOSEST_COMPARISON_RTOL`]) gives the signed error
//!   of the base by tolerance proportionality, (Q_r − Q)/(r − 1) for the ratio r: adaptive BDF's
//!   global error is near proportional to the tolerance (the order measured from three
//!   tolerances was 0.9–1.2 at rtol 1e-6).
//! - **Spatial**: runs on N/2 and, when N/2 resolves the interface, N/4 cells at the base's
//!   tolerances. Where N/4, N/2 and N
//!   show the scheme's formal order (measured within [`FORMAL_ORDER_WINDOW`] in every quantity
//!   whose differences stand above three times its temporal error), the error of Q_N is
//!   (Q_N/2 − Q_N)/(2² − 1). Where they do not (an interface N/2 does not resolve, a wall
//!   singularity at steep slopes, a centroid whose error cancels at N), a run on 2N cells gives
//!   the measured order p = log₂(|Q_{N/2} − Q_N| / |Q_N − Q_{2N}|) and the error
//!   (Q_N − Q_{2N}) · 2ᵖ/(2ᵖ − 1); p outside [`SPATIAL_ORDER_RANGE`] is clamped into it, and the
//!   formal order is used where the differences are at rounding or at the temporal noise.
//! - Same-tolerance runs on different grids need not have alike temporal errors: where the
//!   base's temporal error is above a tenth of a spatial difference (but below a third, where
//!   the temporal part dominates the total anyway), the spatial runs are made again at the
//!   tolerances ÷ [`SPATIAL_TOLERANCE_FACTOR`] and the base's own temporal error is taken out of
//!   their differences.
//!
//! The parts are signed (Q − Q_exact) and the total is their sum, |total| the error bar: at
//! loose tolerances the two parts often have opposite signs, and a sum of magnitudes was then
//! up to 3.2 times the true error (docs/stability.md). For the final profile the sum is taken
//! cell by cell (at the centres of the coarser grid of the spatial pair) and the parts and total
//! are max-norms.
//!
//! Every comparison run ends at the base's τ_end, with the base's output times and no stop
//! event (the base may stop at the steady state or at a progress level), so that final
//! profiles and centroids compare like with like. The temporal run and the N/2, N/4 pair do not
//! wait for the base to end: they start beside it, on two more threads, and trail it, each
//! taking its next output time once the base has passed it (src/run/pace.rs), so that
//! they are the runs that would be made after it, step for step, at little more than the base's
//! wall time on two cores. In a refinement, a round on at most [`FINE_BESIDE_REACH`] times the
//! cells of a round that needed 2N runs its own 2N beside it too. The progress times come from the levels
//! every run watches ([`crate::PROGRESS_LEVELS`]); a level a comparison run does not reach by
//! τ_end (the level the base stopped at, say) is extrapolated from that run's progress at τ_end
//! and its rate of progress there. Profiles on different grids are compared at the coarser
//! grid's cell centres, by cubic interpolation in z and in u = −ln(1 − z), the smaller
//! difference of the two kept: the cell values are point values at the centres, and
//! interpolating them linearly in z would add an error larger than the scheme's.
//!
//! docs/stability.md ("Error estimates") checks these estimates against converged runs.

use crate::run::pace::{Pace, Pacer};
use crate::run::{integrate, integrate_through, Context, Outcome, Prepared};
use crate::scene::{ProfileOutput, Scene, SceneError, MAX_CELLS};
use crate::solver::Failure;
use crate::solver::Observer;
use crate::warning::MIN_INTERFACE_CELLS;
use crate::{Solution, StopReason};
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The temporal comparison run is at the base's tolerances × this (rtol and atol alike), or ÷
/// this where that would pass [`LOOSEST_COMPARISON_RTOL`].
pub const TEMPORAL_TOLERANCE_RATIO: f64 = 10.0;

/// Where the base's temporal error would pollute the spatial differences, the spatial runs are
/// at the base's tolerances ÷ this, and the base's own temporal error is taken out of them.
pub const SPATIAL_TOLERANCE_FACTOR: f64 = 100.0;

/// The loosest rtol of a temporal comparison run: looser, the integrator's error is no longer
/// near proportional to the tolerance.
pub const LOOSEST_COMPARISON_RTOL: f64 = 1e-3;

/// The measured orders of N/4, N/2 and N within which the formal order is taken to hold, so
/// that the spatial part needs no run on 2N.
pub const FORMAL_ORDER_WINDOW: [f64; 2] = [1.5, 2.5];

/// The scheme's formal order in space (docs/model.md).
pub const FORMAL_SPATIAL_ORDER: f64 = 2.0;

/// Measured spatial orders are clamped into this range: outside it the runs are not in the
/// asymptotic range, and an order near 0 would make the extrapolation factor 2ᵖ/(2ᵖ − 1) blow up.
pub const SPATIAL_ORDER_RANGE: [f64; 2] = [1.0, 4.0];

/// Differences below this many ulps of the quantity are rounding, not discretisation error.
const ROUNDING_ULPS: f64 = 64.0;

/// The estimated error of one quantity, split into its parts, with the orders used.
///
/// For a number (t_p, a centroid) the parts are signed, the estimated Q − Q_exact, and |total|
/// is the error bar: the parts' signs differ from scene to scene, and where they differ the
/// errors cancel in the run too. For the profile they are max-norms over the cells:
/// `spatial` = max |s_i|, `temporal` = max |t_i| and `total` = max |s_i + t_i| ≤ spatial + temporal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorParts {
    /// The error from the grid, in the quantity's units.
    pub spatial: f64,
    /// The error from the time integration.
    pub temporal: f64,
    /// spatial + temporal (for the profile, the largest sum over the cells).
    pub total: f64,
    /// The order in h used for the spatial part.
    pub spatial_order: f64,
    /// How the spatial order was found.
    pub spatial_order_kind: OrderKind,
    /// The order in the tolerance used for the temporal part.
    pub temporal_order: f64,
    /// How the temporal order was found.
    pub temporal_order_kind: OrderKind,
}

/// How the order of a Richardson extrapolation was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OrderKind {
    /// Measured from three runs, within the allowed range.
    Measured,
    /// Measured, outside the allowed range, and clamped into it.
    Clamped,
    /// Not measurable (differences at rounding or noise level, or too few cells): the formal order.
    Formal,
}

/// One comparison run of an estimate: its grid, tolerances and cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunCost {
    /// Cells.
    pub cells: usize,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Integrator steps.
    pub steps: u64,
    /// Wall time of the integration, seconds (of a run beside the base, without the time it
    /// waited for the base).
    pub wall_seconds: f64,
}

/// `summary.json`'s `error_estimate`: the estimated error of the base run's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorEstimate {
    /// Absolute error of each progress time t_p, in τ, by level (in the files keyed as the
    /// levels of `t_progress`, "0.5", …; downstream, of each sorting length, `l_progress`).
    #[serde(with = "crate::run::by_level", alias = "l_progress")]
    pub t_progress: Vec<(f64, ErrorParts)>,
    /// Error of the final centroid of A.
    pub z_a: ErrorParts,
    /// Error of the final centroid of B.
    pub z_b: ErrorParts,
    /// max_i |ΔX_i| of the final profile.
    pub profile: ErrorParts,
    /// The comparison runs made.
    pub runs: Vec<RunCost>,
}

impl ErrorEstimate {
    /// The estimated error of t_p at `level`, if the base reached it (levels matched as in
    /// [`Solution::time_to_progress`]).
    pub fn time_to_progress(&self, level: f64) -> Option<&ErrorParts> {
        self.t_progress.iter().find(|(l, _)| crate::run::same_level(*l, level)).map(|(_, e)| e)
    }

    /// The largest relative error of the progress times and the final centroids, with
    /// its spatial and temporal parts: what [`crate::Run::accuracy`] drives below its target.
    pub fn worst_relative(&self, solution: &Solution) -> Relative {
        let mut worst = Relative { total: 0.0, spatial: 0.0, temporal: 0.0 };
        for (scale, e) in self.scaled(solution) {
            worst.spatial = worst.spatial.max(e.spatial.abs() / scale);
            worst.temporal = worst.temporal.max(e.temporal.abs() / scale);
            worst.total = worst.total.max(e.total.abs() / scale);
        }
        worst
    }

    /// Each progress time `solution` reached and each final centroid, as |value| (at least the
    /// smallest positive double), with its estimate.
    fn scaled<'a>(&'a self, solution: &'a Solution) -> impl Iterator<Item = (f64, &'a ErrorParts)> + 'a {
        let finals = solution.final_centroids();
        let levels = self.t_progress.iter().filter_map(|(level, e)| solution.time_to_progress(*level).map(|t| (t, e)));
        let values = levels.chain([(finals.z_a, &self.z_a), (finals.z_b, &self.z_b)]);
        values.map(|(value, e)| (value.abs().max(f64::MIN_POSITIVE), e))
    }
}

/// Relative errors: the largest over the quantities, of the total and of each part.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Relative {
    /// Largest relative total error.
    pub total: f64,
    /// Largest relative spatial error.
    pub spatial: f64,
    /// Largest relative temporal error.
    pub temporal: f64,
}

/// Why an error estimate could not be made: a comparison run was refused or failed.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum EstimateFailure {
    /// The comparison run's scene was refused (2N cells past a limit, say).
    #[error("the comparison run on {cells} cells at rtol {} is refused: {error}", crate::text::number(*rtol))]
    Refused {
        /// Its cells.
        cells: usize,
        /// Its relative tolerance.
        rtol: f64,
        /// Why.
        error: SceneError,
    },
    /// The comparison run failed.
    #[error("the comparison run on {cells} cells at rtol {} failed: {failure}", crate::text::number(*rtol))]
    Failed {
        /// Its cells.
        cells: usize,
        /// Its relative tolerance.
        rtol: f64,
        /// Its failure.
        failure: Failure,
        /// Its solution up to the failure.
        partial: Box<Solution>,
    },
}

/// The run `base` makes of `scene` (on this thread, reporting to `context`'s observer), with the
/// estimated error of its results when it completes. The comparison runs that need nothing of
/// the base but where it ends start beside it on two threads, the temporal run on one and N/2
/// then N/4 on the other ([`pace`](crate::run::pace)), and 2N on a third when `fine_beside`
/// (an earlier round of a refinement needed it); the others of the module's documentation
/// follow it. Each is stopped by `context`'s interrupt; only those after the base report to its
/// observer.
pub(crate) fn verified(
    scene: &Scene,
    context: Context,
    fine_beside: bool,
    base: impl FnOnce(Context) -> Outcome,
) -> Outcome {
    let (pace, interrupt, cells) = (Pace::new(), context.interrupt, scene.grid.cells);
    let ratio = temporal_ratio(scene.solver.rtol);
    let (mut outcome, beside) = std::thread::scope(|threads| {
        let temporal = threads.spawn(|| comparison(scene, &pace, cells, ratio, interrupt, &mut ()));
        let coarser = threads.spawn(|| coarser_runs(scene, &pace, 1.0, interrupt, &mut ()));
        let fine = fine_beside.then(|| threads.spawn(|| comparison(scene, &pace, 2 * cells, 1.0, interrupt, &mut ())));
        let mut pacer = Pacer { pace: &pace, inner: &mut *context.observer };
        let outcome = base(Context { observer: &mut pacer, interrupt });
        pace.end(outcome.failure.is_none().then_some(outcome.solution.tau_end));
        drop(pacer);
        let beside = Beside { temporal: joined(temporal), coarser: joined(coarser), fine: fine.map(joined) };
        (outcome, beside)
    });
    if outcome.failure.is_none() {
        outcome.estimate = Some(estimate(&outcome.solution, beside, context));
    }
    outcome
}

/// A thread's result; its panic goes on up as it would have there.
fn joined<T>(thread: std::thread::ScopedJoinHandle<T>) -> T {
    thread.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}

/// A comparison run and what it cost, or why it could not be made.
type Compared = Result<(Solution, RunCost), EstimateFailure>;

/// The comparison runs made beside the base.
struct Beside {
    /// N cells at the looser tolerances.
    temporal: Compared,
    /// N/2 and N/4.
    coarser: Result<Coarser, EstimateFailure>,
    /// 2N at the base's tolerances, when asked for.
    fine: Option<Compared>,
}

/// The estimated error of the completed run `base` from the comparison runs made `beside` it
/// and those that follow it.
fn estimate(base: &Solution, beside: Beside, context: Context) -> Result<ErrorEstimate, EstimateFailure> {
    let comparisons = Comparisons::new(base, beside, context)?;
    let (t_progress, z_a, z_b) = comparisons.scalar_errors(base);
    let profile = comparisons.profile_error(base);
    Ok(ErrorEstimate { t_progress, z_a, z_b, profile, runs: comparisons.runs })
}

/// The comparison runs of [`estimate`] for a run on N cells.
struct Comparisons {
    /// N cells at the tolerances × `ratio`.
    temporal: Solution,
    /// The tolerance ratio of `temporal` to the base, [`TEMPORAL_TOLERANCE_RATIO`] or its inverse.
    ratio: f64,
    /// The tolerance ratio of the spatial runs to the base: 1, or 1/[`SPATIAL_TOLERANCE_FACTOR`]
    /// where the base's temporal error would pollute their differences.
    spatial_ratio: f64,
    /// N/2 cells, when that is at least 2.
    coarse: Option<Solution>,
    /// N/4 cells, when that is at least 2 and N/2 resolves the interface.
    coarsest: Option<Solution>,
    /// 2N cells, when N/4, N/2 and N do not show the formal order: it is then measured.
    fine: Option<Solution>,
    /// What each cost, in the order run.
    runs: Vec<RunCost>,
}

/// A run's N/2 and N/4 comparison runs, each with its cost.
type Coarser = (Option<(Solution, RunCost)>, Option<(Solution, RunCost)>);

impl Comparisons {
    /// Takes the runs made `beside` the base (the temporal one, N/2 and N/4), makes those two
    /// again at tight tolerances where the temporal error pollutes them, then 2N if they do not
    /// show the formal order.
    fn new(base: &Solution, beside: Beside, context: Context) -> Result<Self, EstimateFailure> {
        let (scene, pace, interrupt) = (&base.scene, Pace::ended(base.tau_end), context.interrupt);
        let Beside { temporal, coarser, fine } = beside;
        let (temporal, cost) = temporal?;
        let mut c = Comparisons {
            temporal,
            ratio: temporal_ratio(scene.solver.rtol),
            spatial_ratio: 1.0,
            coarse: None,
            coarsest: None,
            fine: None,
            runs: vec![cost],
        };
        c.set_coarser(coarser?);
        if c.temporal_pollutes(base) {
            c.spatial_ratio = 1.0 / SPATIAL_TOLERANCE_FACTOR;
            c.set_coarser(coarser_runs(scene, &pace, c.spatial_ratio, interrupt, context.observer)?);
        }
        // 2N made beside the base serves where it is needed and the spatial runs are at the
        // base's tolerances; made and not used, it is listed all the same.
        let needs_fine = !c.formal_order_holds(base);
        let (used, unused) = match fine {
            Some(fine) if needs_fine && c.spatial_ratio == 1.0 => (Some(fine), None),
            unused => (None, unused),
        };
        if let Some(Ok((_, cost))) = unused {
            c.runs.push(cost);
        }
        if needs_fine {
            let cells = 2 * scene.grid.cells;
            let (fine, cost) = match used {
                Some(fine) => fine?,
                None => comparison(scene, &pace, cells, c.spatial_ratio, interrupt, context.observer)?,
            };
            c.fine = Some(fine);
            c.runs.push(cost);
        }
        Ok(c)
    }

    fn set_coarser(&mut self, (coarse, coarsest): Coarser) {
        self.runs.extend([&coarse, &coarsest].into_iter().flatten().map(|r| r.1));
        (self.coarse, self.coarsest) = (coarse.map(|c| c.0), coarsest.map(|c| c.0));
    }

    /// Each quantity of `base` (the progress times, the final centroids) as (its value, its
    /// signed temporal error, its value without the temporal error the spatial runs lack).
    fn base_values(&self, base: &Solution) -> Vec<Option<(f64, f64, f64)>> {
        let (q, q_temporal) = (Scalars::of(base, base).values(), Scalars::of(&self.temporal, base).values());
        q.iter()
            .zip(&q_temporal)
            .map(|(&q, &t)| {
                let temporal = temporal_part(q?, t?, self.ratio).0;
                Some((q?, temporal, q? - (1.0 - self.spatial_ratio) * temporal))
            })
            .collect()
    }

    /// The final profile of `base`, its temporal error cell by cell, and the profile without
    /// the temporal error the spatial runs lack.
    fn base_profile<'a>(&self, base: &'a Solution) -> (Profile<'a>, Vec<f64>, Vec<f64>) {
        let temporal: Vec<f64> =
            diff(Profile::of(&self.temporal), Profile::of(base)).iter().map(|d| d / (self.ratio - 1.0)).collect();
        let x = base.final_state.iter().zip(&temporal).map(|(x, t)| x - (1.0 - self.spatial_ratio) * t).collect();
        (Profile::of(base), temporal, x)
    }

    /// Whether the base's temporal error pollutes the difference of the same-tolerance N/2 run
    /// from it in some quantity ([`pollutes`]).
    fn temporal_pollutes(&self, base: &Solution) -> bool {
        let Some(coarse) = &self.coarse else { return false };
        let q_coarse = Scalars::of(coarse, base).values();
        let scalars = self.base_values(base).into_iter().zip(q_coarse).any(|(v, c)| match (v, c) {
            (Some((q, t, _)), Some(c)) => pollutes(c - q, t, rounding(q)),
            _ => false,
        });
        let (profile, temporal, _) = self.base_profile(base);
        let d = max_abs(&diff(Profile::of(coarse), profile));
        scalars || pollutes(d, max_abs(&temporal), rounding(0.5))
    }

    /// Whether the runs on N/4, N/2 and N show the formal order, within
    /// [`FORMAL_ORDER_WINDOW`], in every quantity whose differences stand above three times its
    /// temporal error and rounding: then the spatial part is taken from N/2 and N alone.
    fn formal_order_holds(&self, base: &Solution) -> bool {
        let (Some(coarse), Some(coarsest)) = (&self.coarse, &self.coarsest) else { return false };
        let within = |d: [f64; 2], noise: f64, value: f64| {
            let floor = rounding(value).max(3.0 * noise);
            let (p, kind) = order(d, 2.0, [f64::MIN, f64::MAX], FORMAL_SPATIAL_ORDER, floor);
            kind == OrderKind::Formal || (FORMAL_ORDER_WINDOW[0]..=FORMAL_ORDER_WINDOW[1]).contains(&p)
        };
        let (q_coarse, q_coarsest) = (Scalars::of(coarse, base).values(), Scalars::of(coarsest, base).values());
        let values = self.base_values(base);
        let scalars = values.iter().zip(q_coarse.iter().zip(&q_coarsest)).all(|(v, (c, cc))| match (v, c, cc) {
            (Some((_, t, q)), Some(c), Some(cc)) => within([cc - c, c - q], t.abs(), *q),
            _ => true,
        });
        let (profile, temporal, x) = self.base_profile(base);
        let d1 = max_abs(&diff(Profile::of(coarsest), Profile::of(coarse)));
        let d2 = max_abs(&diff(Profile::of(coarse), Profile { x: &x, ..profile }));
        scalars && within([d1, d2], max_abs(&temporal), 0.5)
    }

    /// The errors of each progress time of `base` (those that can be estimated) and of its
    /// final centroids.
    fn scalar_errors(&self, base: &Solution) -> (Vec<(f64, ErrorParts)>, ErrorParts, ErrorParts) {
        let q_coarse = self.coarse.as_ref().map(|c| Scalars::of(c, base).values());
        let q_fine = self.fine.as_ref().map(|f| Scalars::of(f, base).values());
        let mut errors = self.base_values(base).into_iter().enumerate().map(|(i, v)| {
            let (_, t, q_spatial) = v?;
            let temporal = (t, 1.0, OrderKind::Formal);
            let coarse = q_coarse.as_ref().and_then(|c| c[i]);
            let spatial = match &q_fine {
                Some(f) => spatial_part(coarse, q_spatial, Some(f[i]?), t.abs()),
                None => spatial_part(Some(coarse?), q_spatial, None, 0.0),
            };
            Some(ErrorParts::new(spatial, temporal))
        });
        let mut t_progress = Vec::new();
        for p in &base.progress {
            if let Some(e) = errors.next().flatten() {
                t_progress.push((p.level, e));
            }
        }
        let nan = ErrorParts::unavailable();
        let z_a = errors.next().flatten().unwrap_or(nan);
        let z_b = errors.next().flatten().unwrap_or(nan);
        (t_progress, z_a, z_b)
    }

    /// The error of `base`'s final profile, cell by cell at the centres of the coarser grid of
    /// the spatial pair (N/2 and N, or N and 2N), where the total takes the sum of each cell's
    /// signed parts; the measured order, where there is one, from max-norm differences.
    fn profile_error(&self, base: &Solution) -> ErrorParts {
        let (profile, temporal_n, x) = self.base_profile(base);
        let spatial_base = Profile { x: &x, ..profile };
        let (spatial, temporal, p, p_kind) = match (&self.coarse, &self.fine) {
            (Some(coarse), None) => {
                // At N/2's centres: the temporal error restricted there.
                let coarse = Profile::of(coarse);
                let d = diff(coarse, spatial_base);
                let in_n = Profile { x: &temporal_n, ..profile };
                let temporal = restrict(in_n, coarse, |z| z);
                let spatial = d.iter().map(|&d| coarsened(d, FORMAL_SPATIAL_ORDER)).collect();
                (spatial, temporal, FORMAL_SPATIAL_ORDER, OrderKind::Formal)
            }
            (coarse, Some(fine)) => {
                let d = diff(spatial_base, Profile::of(fine));
                let noise = max_abs(&temporal_n);
                let (p, kind) = match coarse.as_ref().map(|c| max_abs(&diff(Profile::of(c), spatial_base))) {
                    Some(d1) => order(
                        [d1, max_abs(&d)],
                        2.0,
                        SPATIAL_ORDER_RANGE,
                        FORMAL_SPATIAL_ORDER,
                        rounding(0.5).max(3.0 * noise),
                    ),
                    None => (FORMAL_SPATIAL_ORDER, OrderKind::Formal),
                };
                let spatial: Vec<f64> = d.iter().map(|&d| extrapolated(d, 2.0, p, kind).0).collect();
                (spatial, temporal_n, p, kind)
            }
            (None, None) => return ErrorParts::unavailable(),
        };
        let total = spatial.iter().zip(&temporal).fold(0.0f64, |m, (s, t)| m.max((s + t).abs()));
        ErrorParts {
            spatial: max_abs(&spatial),
            temporal: max_abs(&temporal),
            total,
            spatial_order: p,
            spatial_order_kind: p_kind,
            temporal_order: 1.0,
            temporal_order_kind: OrderKind::Formal,
        }
    }
}

/// Whether a temporal error `t` pollutes the spatial difference `d` (Q_N/2 − Q_N) of two runs
/// at the same tolerances: when it is above a tenth of it, since the two runs' temporal errors
/// need not be alike (at rtol 1e-3 they differed by several times t), but not where it is above a
/// third of it, since the spatial part d/3 is then below t and the total is the temporal part's.
fn pollutes(d: f64, t: f64, floor: f64) -> bool {
    let (d, t) = (d.abs(), t.abs());
    d > floor && 10.0 * t > d && d > 3.0 * t
}

/// The N/2 run for a base of `scene` at its tolerances × `ratio` and, when N/2 resolves the
/// interface, the N/4 run (each where it has at least 2 cells), ending where `pace` says.
fn coarser_runs(
    scene: &Scene,
    pace: &Pace,
    ratio: f64,
    interrupt: Option<&AtomicBool>,
    observer: &mut dyn Observer,
) -> Result<Coarser, EstimateFailure> {
    let n = scene.grid.cells;
    let run = |cells, observer: &mut dyn Observer| comparison(scene, pace, cells, ratio, interrupt, observer);
    let coarse = (n / 2 >= 2).then(|| run(n / 2, &mut *observer)).transpose()?;
    let resolved = coarse.as_ref().is_some_and(|c| resolves_interface(&c.0));
    let coarsest = (resolved && n / 4 >= 2).then(|| run(n / 4, observer)).transpose()?;
    Ok((coarse, coarsest))
}

/// One comparison run for a base of `scene` ([`comparison_scene`]) and what it cost, ending where
/// the base ends: it trails the base, by `pace`, while that still runs.
fn comparison(
    scene: &Scene,
    pace: &Pace,
    cells: usize,
    ratio: f64,
    interrupt: Option<&AtomicBool>,
    observer: &mut dyn Observer,
) -> Result<(Solution, RunCost), EstimateFailure> {
    let divisor = 1.0 / ratio;
    let run = comparison_scene(scene, scene.horizon(), cells, divisor);
    let rtol = run.solver.rtol;
    let mut prepared = Prepared::new(&run).map_err(|error| EstimateFailure::Refused { cells, rtol, error })?;
    // Ticks, which return from the integrator between outputs, move where root finding brackets
    // the progress levels (by rounding); a run beside the base cannot place them as one made
    // after it would, so that no comparison run has them.
    prepared.ticks.clear();
    let waited = Cell::new(Duration::ZERO);
    let context = Context { observer, interrupt };
    let (mut s, failure) = integrate_through(&prepared, None, context, pace.trail(&prepared.outputs, &waited));
    // It ends where the base ended, and its scene says so, as the scene of a run made after it.
    s.scene = comparison_scene(&s.scene, s.tau_end, cells, 1.0);
    s.wall_seconds -= waited.get().as_secs_f64();
    if let Some(failure) = failure {
        return Err(EstimateFailure::Failed { cells, rtol, failure, partial: Box::new(s) });
    }
    let (solver, steps, wall_seconds) = (&s.scene.solver, s.stats.steps, s.wall_seconds);
    let cost = RunCost { cells, rtol: solver.rtol, atol: solver.atol, steps, wall_seconds };
    Ok((s, cost))
}

/// The tolerance ratio of the temporal comparison run for a base at `rtol`: looser by
/// [`TEMPORAL_TOLERANCE_RATIO`], unless that would pass [`LOOSEST_COMPARISON_RTOL`].
fn temporal_ratio(rtol: f64) -> f64 {
    if rtol * TEMPORAL_TOLERANCE_RATIO <= LOOSEST_COMPARISON_RTOL {
        TEMPORAL_TOLERANCE_RATIO
    } else {
        1.0 / TEMPORAL_TOLERANCE_RATIO
    }
}

/// Whether a run's final profile resolves its interface: at least [`MIN_INTERFACE_CELLS`]
/// across it (a profile still mixed has a wide interface and passes).
fn resolves_interface(s: &Solution) -> bool {
    crate::run::across_interface(s.final_state.as_slice().unwrap_or(&[])) >= MIN_INTERFACE_CELLS
}

/// The scene of a comparison run for a base of `scene`: `cells` cells, the tolerances divided
/// by `divisor`, ending at `end` (the base's τ_end) with the base's output times and no stop
/// event, keeping only the final profile and the centroids.
fn comparison_scene(scene: &Scene, end: f64, cells: usize, divisor: f64) -> Scene {
    let mut s = scene.clone();
    s.grid.cells = cells;
    s.solver.rtol /= divisor;
    s.solver.atol /= divisor;
    s.run_until(end, scene.output_times().into_iter().filter(|&t| t > 0.0 && t < end).collect());
    s.output.profiles = ProfileOutput::Final;
    s.output.transport = false;
    s.output.plots = false;
    s.accuracy = None;
    s
}

/// The scalar quantities of one run, as the base reports them.
struct Scalars {
    /// t_p of each of the base's progress levels, in its order; `None` when not found.
    t_progress: Vec<Option<f64>>,
    z_a: f64,
    z_b: f64,
}

impl Scalars {
    /// The progress times in order, then z_A and z_B.
    fn values(&self) -> Vec<Option<f64>> {
        self.t_progress.iter().copied().chain([Some(self.z_a), Some(self.z_b)]).collect()
    }

    fn of(s: &Solution, base: &Solution) -> Scalars {
        let stopped_at = match base.stop {
            StopReason::Progress { level } => Some(level),
            _ => None,
        };
        let t_progress = base
            .progress
            .iter()
            .map(|p| match (std::ptr::eq(s, base), stopped_at == Some(p.level)) {
                (true, _) => Some(p.tau),
                // The base ended exactly at this level; a rerun is compared where it is at τ_end.
                (false, true) => extrapolated_time(s, p.level),
                (false, false) => s.time_to_progress(p.level).or_else(|| extrapolated_time(s, p.level)),
            })
            .collect();
        let c = s.final_centroids();
        Scalars { t_progress, z_a: c.z_a, z_b: c.z_b }
    }
}

/// t_p of a run that has not reached `level` by its end (or passed it there), from its
/// progress at τ_end and its rate there: 1 − p decays exponentially late in the sorting, so
/// the rate is taken from the last two outputs as d ln(1 − p)/dτ.
fn extrapolated_time(s: &Solution, level: f64) -> Option<f64> {
    let n = s.centroids.len();
    let (a, b) = (s.centroids.get(n.checked_sub(2)?)?, s.centroids.get(n - 1)?);
    let (pa, pb) = (a.progress?, b.progress?);
    let rate = ((1.0 - pa) / (1.0 - pb)).ln() / (b.tau - a.tau) * (1.0 - pb);
    let t = b.tau + (level - pb) / rate;
    (t.is_finite() && rate > 0.0).then_some(t)
}

/// The differences of the final profiles of two runs, first − second, at the cell centres of
/// the one with fewer cells. The finer profile is interpolated there twice, by cubics in z and
/// in u = −ln(1 − z), and each cell takes the smaller of the two differences: an interpolation
/// error only adds to the difference of the runs (it is unrelated to the scheme's error), and
/// which variable interpolates better depends on the profile (see [`restrict`]).
fn diff(a: Profile, b: Profile) -> Vec<f64> {
    let (coarse, fine, sign) = if a.z.len() <= b.z.len() { (a, b, 1.0) } else { (b, a, -1.0) };
    let in_z = restrict(fine, coarse, |z| z);
    let in_u = restrict(fine, coarse, wall_coordinate);
    let x = coarse.x.iter();
    x.zip(in_z.iter().zip(&in_u))
        .map(|(x, (y, w))| sign * if (x - y).abs() <= (x - w).abs() { x - y } else { x - w })
        .collect()
}

/// A final profile: cell centres and values.
#[derive(Clone, Copy)]
struct Profile<'a> {
    z: &'a [f64],
    x: &'a [f64],
}

impl<'a> Profile<'a> {
    fn of(s: &'a Solution) -> Profile<'a> {
        Profile { z: s.z.as_slice().unwrap_or(&[]), x: s.final_state.as_slice().unwrap_or(&[]) }
    }
}

/// max |v_i|.
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The final profile of `fine` at `coarse`'s cell centres, by cubic interpolation through the
/// four nearest centres of `fine` in the variable `var(z)`. The cell values of the
/// well-balanced scheme are point values at the centres (its discrete steady state is X∞
/// sampled there), so the mean of two child cells, or a line between centres, adds an
/// interpolation error of order h²X'' — measured, 35–90 times the scheme's own error at a sharp
/// interface. X∞ = ½ tanh(C − (K/2) u) is smooth in u where in z it has the logarithmic
/// singularity of the top wall, which matters for small |K| (a cubic in z was 25 times off at
/// 30°, dry, 100 cells); for large |K| X∞ is flat in z near the wall and a cubic in u, whose
/// spacing grows there, does worse (66 times off at 25°, dry, clustered).
fn restrict(fine: Profile, coarse: Profile, var: fn(f64) -> f64) -> Vec<f64> {
    let u: Vec<f64> = fine.z.iter().map(|&z| var(z)).collect();
    let x = fine.x;
    let n = u.len();
    coarse
        .z
        .iter()
        .map(|&z| {
            let z = var(z);
            if n < 4 {
                let (lo, hi, w) = crate::fit::bracket(&u, z);
                return (1.0 - w) * x[lo] + w * x[hi];
            }
            // The stencil k−2 … k+1 around the bracketing pair (k−1, k), shifted inside the grid.
            let k = u.partition_point(|&c| c <= z).clamp(2, n - 2);
            let stencil = k - 2..k + 2;
            stencil
                .clone()
                .map(|i| {
                    let li: f64 = stencil.clone().filter(|&j| j != i).map(|j| (z - u[j]) / (u[i] - u[j])).product();
                    li * x[i]
                })
                .sum()
        })
        .collect()
}

/// u = −ln(1 − z), in which the steady profile is a tanh: increasing in z, finite at every
/// cell centre (centres lie below the top of the domain, z_t ≤ 1).
fn wall_coordinate(z: f64) -> f64 {
    -(-z).ln_1p()
}

/// The rounding floor of differences of a quantity of this size.
fn rounding(value: f64) -> f64 {
    ROUNDING_ULPS * f64::EPSILON * value.abs()
}

/// The signed temporal error of the base's value `q` from the run at the tolerances × `ratio`,
/// `q_ratio`, by tolerance proportionality (order 1): (q_ratio − q)/(ratio − 1).
fn temporal_part(q: f64, q_ratio: f64, ratio: f64) -> (f64, f64, OrderKind) {
    ((q_ratio - q) / (ratio - 1.0), 1.0, OrderKind::Formal)
}

/// The signed spatial error of the base's value `q` on N cells from its values on N/2 and 2N
/// cells, where run. With 2N, from Q_N − Q_2N and the order measured with N/2 where the
/// differences stand above `noise` (the temporal error in them) and rounding, else the formal
/// order; without 2N, from Q_N/2 − Q_N at the formal order.
fn spatial_part(coarse: Option<f64>, q: f64, fine: Option<f64>, noise: f64) -> (f64, f64, OrderKind) {
    match (coarse, fine) {
        (Some(c), Some(f)) => spatial_error([c - q, q - f], rounding(q).max(3.0 * noise)),
        (None, Some(f)) => extrapolated(q - f, 2.0, FORMAL_SPATIAL_ORDER, OrderKind::Formal),
        (Some(c), None) => (coarsened(c - q, FORMAL_SPATIAL_ORDER), FORMAL_SPATIAL_ORDER, OrderKind::Formal),
        (None, None) => (f64::NAN, FORMAL_SPATIAL_ORDER, OrderKind::Formal),
    }
}

/// The error of the finer run of a pair refined by 2 at order `p`, from their difference
/// d = Q_2h − Q_h: Q_h − Q_exact = d/(2ᵖ − 1).
fn coarsened(d: f64, p: f64) -> f64 {
    d / (2f64.powf(p) - 1.0)
}

/// The order of a Richardson extrapolation from the successive differences `d` of runs refined
/// by `ratio` each: the measured order clamped into `range`, or `formal` when either difference
/// is at or below `floor`.
fn order(d: [f64; 2], ratio: f64, range: [f64; 2], formal: f64, floor: f64) -> (f64, OrderKind) {
    let (d1, d2) = (d[0].abs(), d[1].abs());
    if !(d1 > floor && d2 > floor) {
        return (formal, OrderKind::Formal);
    }
    let measured = (d1 / d2).ln() / ratio.ln();
    let clamped = measured.clamp(range[0], range[1]);
    (clamped, if clamped == measured { OrderKind::Measured } else { OrderKind::Clamped })
}

/// The spatial error of the middle run of three (N/2, N, 2N): from its difference to the
/// finer one, `d[1]`.
fn spatial_error(d: [f64; 2], floor: f64) -> (f64, f64, OrderKind) {
    let (p, kind) = order(d, 2.0, SPATIAL_ORDER_RANGE, FORMAL_SPATIAL_ORDER, floor);
    extrapolated(d[1], 2.0, p, kind)
}

/// (Q_h − Q_{h/ratio}) · ratioᵖ/(ratioᵖ − 1): the signed error Q_h − Q_exact for order p.
fn extrapolated(d: f64, ratio: f64, p: f64, kind: OrderKind) -> (f64, f64, OrderKind) {
    let r = ratio.powf(p);
    (d * r / (r - 1.0), p, kind)
}

impl ErrorParts {
    fn new(spatial: (f64, f64, OrderKind), temporal: (f64, f64, OrderKind)) -> ErrorParts {
        ErrorParts {
            spatial: spatial.0,
            temporal: temporal.0,
            total: spatial.0 + temporal.0,
            spatial_order: spatial.1,
            spatial_order_kind: spatial.2,
            temporal_order: temporal.1,
            temporal_order_kind: temporal.2,
        }
    }

    /// A quantity that a run did not give (no final centroids): NaN, never below a target.
    fn unavailable() -> ErrorParts {
        let nan = (f64::NAN, f64::NAN, OrderKind::Formal);
        ErrorParts::new(nan, nan)
    }
}

/// Most refinements [`Mode::Accuracy`](crate::Mode::Accuracy) makes before it gives up.
pub const MAX_REFINEMENTS: usize = 8;

/// The tightest base rtol the refinement goes to: its estimate may run at ÷ 100 of it, near what
/// doubles can integrate.
pub const MIN_REFINED_RTOL: f64 = 1e-10;

/// What the refinement to an accuracy used, for the console and `summary.json`'s `accuracy`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccuracyReport {
    /// The target: every t_p and final centroid within this relative error.
    pub target: f64,
    /// Whether the last run's estimate meets it.
    pub reached: bool,
    /// Why the refinement stopped short of it: the limit reached, or a run or an estimate
    /// that failed (the outcome is then the last run whose estimate completed, if any).
    pub limit: Option<String>,
    /// The cells of the run returned.
    pub cells: usize,
    /// Its relative tolerance.
    pub rtol: f64,
    /// Its absolute tolerance.
    pub atol: f64,
    /// Its estimated largest relative error (NaN when it has none).
    pub achieved: Relative,
    /// Each run tried, in order, and what was refined after it.
    pub steps: Vec<RefinementStep>,
}

/// One run of the refinement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefinementStep {
    /// Cells.
    pub cells: usize,
    /// Relative tolerance.
    pub rtol: f64,
    /// Its estimated largest relative error.
    pub relative: Relative,
    /// "grid" or "tolerance": which part dominated and was refined next; `None` for the last.
    pub refined: Option<Refined>,
}

/// What one refinement made finer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Refined {
    /// Twice the cells.
    Grid,
    /// A tenth of the tolerances.
    Tolerance,
}

impl Refined {
    /// "grid" or "tolerance".
    pub fn name(self) -> &'static str {
        match self {
            Refined::Grid => "grid",
            Refined::Tolerance => "tolerance",
        }
    }
}

/// Refines `prepared` — the cells when the spatial part of the estimate dominates, the
/// tolerances when the temporal part does, each as far as the estimate predicts (see
/// `refined`) — until the estimated relative error of every progress time and of the final
/// centroids is at most `target`. At most [`MAX_REFINEMENTS`] refinements, within
/// [`MAX_CELLS`]/2 cells (the estimate may run 2N) and rtol ≥ [`MIN_REFINED_RTOL`], and within
/// what scene validation allows. The outcome is the
/// last run's, with its estimate and the report; a run or an estimate that fails ends the
/// refinement there.
pub(crate) fn refine(prepared: Prepared, target: f64, mut context: Context) -> Result<Outcome, SceneError> {
    if !(target > 0.0 && target < 1.0) {
        let value = format!("{target:?}");
        return Err(SceneError::Range { field: "accuracy", value, allowed: "(0, 1)".into() });
    }
    let mut prepared = prepared;
    prepared.scene.accuracy = None;
    let mut steps: Vec<RefinementStep> = Vec::new();
    // The last run whose estimate completed, which a failure later in the refinement returns.
    let mut last_verified: Option<(Outcome, Relative)> = None;
    let mut fine_beside = false;
    loop {
        let outcome = verified(&prepared.scene, context.reborrow(), fine_beside, |context| {
            let (solution, failure) = integrate(&prepared, None, context);
            Outcome::new(solution, failure)
        });
        let relative = match &outcome.estimate {
            Some(Ok(e)) => e.worst_relative(&outcome.solution),
            _ => Relative { total: f64::NAN, spatial: f64::NAN, temporal: f64::NAN },
        };
        let n = outcome.solution.scene.grid.cells;
        let needed_fine = matches!(&outcome.estimate, Some(Ok(e)) if e.runs.iter().any(|r| r.cells > n));
        let s = &outcome.solution.scene;
        steps.push(RefinementStep { cells: s.grid.cells, rtol: s.solver.rtol, relative, refined: None });
        let stop = match (&outcome.failure, &outcome.estimate) {
            (Some(f), _) => Some(format!("the run on N = {} failed: {f}", s.grid.cells)),
            (_, Some(Err(e))) => Some(format!("the estimate failed: {e}")),
            _ if relative.total <= target => Some(String::new()),
            _ => None,
        };
        let limit = match stop {
            Some(limit) => limit,
            None => match refined(
                &outcome.solution.scene,
                relative,
                cells_factor(&outcome, REFINEMENT_MARGIN * target),
                target,
                steps.len() - 1,
            ) {
                Ok((scene, grid)) => {
                    if let Some(step) = steps.last_mut() {
                        step.refined = Some(if grid { Refined::Grid } else { Refined::Tolerance });
                    }
                    fine_beside = needed_fine && scene.grid.cells <= FINE_BESIDE_REACH * n;
                    prepared = Prepared::new(&scene)?;
                    last_verified = Some((outcome, relative));
                    continue;
                }
                Err(limit) => limit,
            },
        };
        let failed = outcome.failure.is_some() || matches!(outcome.estimate, Some(Err(_)));
        let (mut outcome, relative) = match last_verified {
            Some((mut last, relative)) if failed => {
                last.failed_round = Some(Box::new(outcome));
                (last, relative)
            }
            _ => (outcome, relative),
        };
        outcome.accuracy = Some(AccuracyReport::new(target, limit, &outcome.solution.scene, relative, steps));
        return Ok(outcome);
    }
}

impl AccuracyReport {
    /// The report of a refinement that ended on `scene` with `relative`: reached when `limit` is
    /// empty, else stopped by it.
    fn new(target: f64, limit: String, scene: &Scene, relative: Relative, steps: Vec<RefinementStep>) -> Self {
        AccuracyReport {
            target,
            reached: limit.is_empty(),
            limit: Some(limit).filter(|l| !l.is_empty()),
            cells: scene.grid.cells,
            rtol: scene.solver.rtol,
            atol: scene.solver.atol,
            achieved: relative,
            steps,
        }
    }
}

/// The factor by which the cells of `outcome`'s run must grow for the spatial error of every
/// progress time and final centroid to fall to `aim` (relative), each by the order its estimate
/// used: max over them of (spatial/aim)^(1/p); 1 without an estimate.
fn cells_factor(outcome: &Outcome, aim: f64) -> f64 {
    let Some(Ok(e)) = &outcome.estimate else { return 1.0 };
    e.scaled(&outcome.solution)
        .map(|(scale, e)| (e.spatial.abs() / scale / aim).powf(1.0 / e.spatial_order))
        .filter(|f| f.is_finite())
        .fold(1.0, f64::max)
}

/// A refinement multiplies the cells by at most this in a round: an estimate far from its target
/// (1e-12 asked of an error of 1e-4) would otherwise jump to millions of cells in one run, hours
/// long, before a second estimate could correct the prediction.
pub const MAX_GRID_FACTOR: f64 = 16.0;

/// A round of the refinement on at most this many times the cells of one that needed 2N makes
/// its own 2N beside its run rather than after it: such a grid, like the one before, is likely
/// short of the formal order (at 15°, N = 400 needed 2N and so did 1219; 4945 did not).
pub const FINE_BESIDE_REACH: usize = 4;

/// A refinement aims at this fraction of the target, so that an error that shrinks a little
/// less than predicted does not cost another round.
pub const REFINEMENT_MARGIN: f64 = 0.5;

/// The next scene of the refinement after `scene`, whose estimate is `relative`, and whether it
/// refines the grid (else the tolerances); or the limit that stops it after `refinements`. The
/// part that dominates is refined as far as its order predicts it must be to reach
/// [`REFINEMENT_MARGIN`] × `target`: the cells by `cells_factor` ([`cells_factor`]), at least
/// doubled and at most × [`MAX_GRID_FACTOR`], the tolerances by temporal/aim (tolerance
/// proportionality) rounded up to a power of ten, at least ÷ 10; within [`MAX_CELLS`]/2 cells
/// and rtol ≥ [`MIN_REFINED_RTOL`].
fn refined(
    scene: &Scene,
    relative: Relative,
    cells_factor: f64,
    target: f64,
    refinements: usize,
) -> Result<(Scene, bool), String> {
    let grid = relative.spatial >= relative.temporal || relative.temporal.is_nan();
    let aim = REFINEMENT_MARGIN * target;
    let mut next = scene.clone();
    let limit = if grid {
        let (n, most) = (scene.grid.cells as f64, (MAX_CELLS / 2) as f64);
        let cells = (n * cells_factor.clamp(2.0, MAX_GRID_FACTOR)).ceil().min(most) as usize;
        next.grid.cells = cells;
        // Said now rather than after hours of runs towards it.
        let needed = n * cells_factor;
        if needed > most {
            Some(format!("it needs about {needed:.1e} cells by the estimate's orders, past {}", MAX_CELLS / 2))
        } else {
            (cells <= scene.grid.cells).then(|| format!("N would pass {} cells", MAX_CELLS / 2))
        }
    } else {
        // A power of ten, so that the tolerances stay the round numbers users give.
        let factor = 10f64.powf((relative.temporal / aim).log10().ceil().max(1.0));
        let factor = factor.min(scene.solver.rtol / MIN_REFINED_RTOL);
        next.solver.rtol /= factor;
        next.solver.atol /= factor;
        (factor <= 1.0).then(|| format!("rtol would pass {MIN_REFINED_RTOL:e}"))
    };
    let limit = limit
        .or_else(|| (refinements >= MAX_REFINEMENTS).then(|| format!("at most {MAX_REFINEMENTS} refinements")))
        .or_else(|| next.validate().err().map(|e| format!("the refined scene is refused: {e}")));
    match limit {
        None => Ok((next, grid)),
        Some(why) => Err(why),
    }
}

impl AccuracyReport {
    /// The one-line account of a target not reached: the estimate, the last run and the limit.
    pub fn shortfall(&self) -> Option<String> {
        let why = self.limit.as_deref().filter(|_| !self.reached)?;
        let refinements = self.steps.len().saturating_sub(1);
        Some(format!(
            "accuracy {:e} not reached: estimated relative error {:.3e} at N = {}, rtol = {:e} after {refinements} \
             refinement{}; {why}",
            self.target,
            self.achieved.total,
            self.cells,
            self.rtol,
            if refinements == 1 { "" } else { "s" }
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate;

    #[test]
    fn richardson_recovers_a_known_order() {
        // Q_h = 1 + h²: differences 3/16 and 3/64 for h = 1/2, 1/4, 1/8; error of Q_{1/4} = 1/16.
        let q = |h: f64| 1.0 + h * h;
        let (e, p, kind) = spatial_part(Some(q(0.5)), q(0.25), Some(q(0.125)), 0.0);
        assert!((p - 2.0).abs() < 1e-9 && kind == OrderKind::Measured);
        assert!((e - 0.0625).abs() < 1e-12);
        // Without 2N, the formal order from N/2 alone: exact for a second-order error.
        let (e, p, kind) = spatial_part(Some(q(0.5)), q(0.25), None, 0.0);
        assert!((e - 0.0625).abs() < 1e-12 && (p, kind) == (FORMAL_SPATIAL_ORDER, OrderKind::Formal));
        // Differences at rounding level fall back to the formal order.
        let (_, p, kind) = spatial_part(Some(1.0), 1.0, Some(1.0), 0.0);
        assert_eq!((p, kind), (FORMAL_SPATIAL_ORDER, OrderKind::Formal));
        // An order of 8 is clamped to 4.
        let (_, p, kind) = spatial_part(Some(1.0 + 256.0e-6), 1.0 + 1e-6, Some(1.0), 0.0);
        assert_eq!((p, kind), (4.0, OrderKind::Clamped));
        // Differences below the temporal noise do not measure an order.
        let (_, _, kind) = spatial_part(Some(q(0.5)), q(0.25), Some(q(0.125)), 1.0);
        assert_eq!(kind, OrderKind::Formal);
    }

    #[test]
    fn a_refinement_goes_as_far_as_predicted_within_its_bounds() {
        let scene = Scene::default();
        let n = scene.grid.cells;
        let relative = |spatial: f64, temporal: f64| Relative { total: spatial + temporal, spatial, temporal };
        let cells = |factor: f64| refined(&scene, relative(1e-3, 0.0), factor, 1e-4, 0).unwrap().0.grid.cells;
        assert_eq!((cells(1.1), cells(5.0), cells(1e3)), (2 * n, 5 * n, 16 * n));
        // The temporal part: the tolerances by a power of ten, at least 10.
        let (next, grid) = refined(&scene, relative(0.0, 3e-3), 1.0, 1e-4, 0).unwrap();
        assert!(
            !grid && next.solver.rtol == scene.solver.rtol / 100.0 && next.solver.atol == scene.solver.atol / 100.0
        );
        let (next, _) = refined(&scene, relative(0.0, 2e-5), 1.0, 1e-4, 0).unwrap();
        assert_eq!(next.solver.rtol, scene.solver.rtol / 10.0);
        assert!(refined(&scene, relative(1.0, 0.0), 2.0, 1e-4, MAX_REFINEMENTS).is_err());
        // A target the cells could not reach is said at once.
        let limit = refined(&scene, relative(1e-3, 0.0), 1e9, 1e-300, 0).unwrap_err();
        assert!(limit.starts_with("it needs about 2.0e11 cells by the estimate's orders, past 5000000"), "{limit}");
    }

    /// An estimate without its runs' wall times, which differ from run to run.
    fn without_times(mut e: ErrorEstimate) -> ErrorEstimate {
        e.runs.iter_mut().for_each(|r| r.wall_seconds = 0.0);
        e
    }

    #[test]
    fn comparison_runs_beside_the_base_are_those_made_after_it() {
        // Stopped at an event between output times (a progress level, the steady state) and at
        // the end; at the steady state of a steep slope, N/2 resolves and N/4 is run too.
        let mut scenes = Vec::new();
        for (slope, stop_at_progress, stop_at_steady) in [(25.0, Some(0.95), None), (35.0, None, Some(1e-4))] {
            let mut s = Scene::default();
            (s.physics.slope_deg, s.grid.cells) = (slope, 120);
            (s.time.stop_at_progress, s.time.stop_at_steady) = (stop_at_progress, stop_at_steady);
            scenes.push(s);
        }
        let mut at_end = scenes[0].clone();
        (at_end.time.end, at_end.time.stop_at_progress) = (Some(2.0 * simulate(&at_end).unwrap().tau_end), None);
        scenes.push(at_end);
        for scene in &scenes {
            let verified = crate::Run::new(scene).verify().execute().unwrap();
            let base = &verified.solution;
            let beside = without_times(verified.estimate.clone().unwrap().unwrap());
            // Each run made after the base, on a scene that ends where the base did.
            let after = |cells: usize, ratio: f64| {
                let run = comparison_scene(&base.scene, base.tau_end, cells, 1.0 / ratio);
                let context = Context { observer: &mut (), interrupt: None };
                let prepared = Prepared { ticks: Vec::new(), ..Prepared::new(&run).unwrap() };
                let (s, failure) = integrate(&prepared, None, context);
                assert!(failure.is_none(), "{failure:?}");
                assert_eq!((s.tau_end, &s.scene), (base.tau_end, &run));
                let cost = RunCost {
                    cells,
                    rtol: run.solver.rtol,
                    atol: run.solver.atol,
                    steps: s.stats.steps,
                    wall_seconds: 0.0,
                };
                (s, cost)
            };
            let n = scene.grid.cells;
            let coarse = after(n / 2, 1.0);
            let coarsest = resolves_interface(&coarse.0).then(|| after(n / 4, 1.0));
            let temporal = Ok(after(n, temporal_ratio(scene.solver.rtol)));
            let after = Beside { temporal, coarser: Ok((Some(coarse), coarsest)), fine: None };
            let context = Context { observer: &mut (), interrupt: None };
            let after = without_times(estimate(base, after, context).unwrap());
            assert_eq!(beside, after, "{:?}", base.stop);
            assert!(after.runs.len() >= 3, "{:?}", after.runs);
        }
    }

    #[test]
    fn a_fine_run_beside_the_base_changes_no_estimate() {
        // Dry 15°, N = 100 needs 2N (docs/stability.md); 25°, N = 120 to p = 0.95 does not.
        let mut needs = Scene::default();
        (needs.physics.slope_deg, needs.grid.cells) = (15.0, 100);
        let mut not = Scene::default();
        (not.physics.slope_deg, not.grid.cells, not.time.stop_at_progress) = (25.0, 120, Some(0.95));
        for (scene, needed) in [(needs, true), (not, false)] {
            let run = |fine_beside| {
                let prepared = Prepared::new(&scene).unwrap();
                let context = Context { observer: &mut (), interrupt: None };
                let outcome = verified(&prepared.scene, context, fine_beside, |context| {
                    let (solution, failure) = integrate(&prepared, None, context);
                    Outcome::new(solution, failure)
                });
                without_times(outcome.estimate.unwrap().unwrap())
            };
            let (after, beside) = (run(false), run(true));
            let fine = beside.runs.last().copied().unwrap();
            assert_eq!(fine.cells, 2 * scene.grid.cells);
            // Needed, it is the 2N run that would follow the base; not needed, it is listed only.
            let mut listed = after.clone();
            if !needed {
                listed.runs.push(fine);
            }
            assert_eq!(beside, listed, "needed: {needed}");
            assert_eq!(after.runs.iter().any(|r| r.cells == fine.cells), needed);
        }
    }

    #[test]
    fn the_temporal_part_is_tolerance_proportionality_either_way() {
        // Errors 1e-6 at the base's tolerances: 1e-5 at × 10, 1e-7 at ÷ 10.
        let (e, p, _) = temporal_part(1.0 + 1e-6, 1.0 + 1e-5, 10.0);
        assert!((e - 1e-6).abs() < 1e-15 && p == 1.0, "{e}");
        let (e, _, _) = temporal_part(1.0 + 1e-6, 1.0 + 1e-7, 0.1);
        assert!((e - 1e-6).abs() < 1e-15, "{e}");
        assert_eq!((temporal_ratio(1e-6), temporal_ratio(1e-4), temporal_ratio(1e-3)), (10.0, 10.0, 0.1));
    }
}
