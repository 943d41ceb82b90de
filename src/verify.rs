//! An error bar on every answer: the discretisation error of a run's progress times, final
//! centroids and final profile, split into its spatial and temporal parts, estimated by
//! Richardson extrapolation from reruns of the same scene; and the refinement of [`crate::Run::accuracy`], which refines a
//! scene until that estimate meets a requested accuracy.
//!
//! # Method
//! A run at N cells and tolerances (rtol, atol) is the *base*. Its error in a quantity Q is
//! the sum of a spatial part (the semi-discrete solution on N cells against the exact one)
//! and a temporal part (the integrator's error at those tolerances against the exact
//! semi-discrete solution):
//!
//! - **Spatial**: runs on N/2, N and 2N cells (same `grid.spacing`), all at the tolerances
//!   ÷ [`SPATIAL_TOLERANCE_FACTOR`] so that their temporal errors do not pollute the
//!   differences, give the measured order p = log₂(|Q_{N/2} − Q_N| / |Q_N − Q_{2N}|) and the
//!   error of Q_N ≈ (Q_N − Q_{2N}) · 2ᵖ/(2ᵖ − 1). The scheme is second order; a measured order
//!   outside [`SPATIAL_ORDER_RANGE`] is clamped into it, and the formal order 2 is used when the
//!   differences are at the level of rounding or of the temporal noise left in the tight runs
//!   (then the order could not be measured), or when N/2 would have fewer than 2 cells.
//! - **Temporal**: runs on N cells at the tolerances × 1, ÷ 10 and ÷ 100 (rtol and atol
//!   alike) give the order q in the tolerance, q = log₁₀(|Q₁ − Q₁₀| / |Q₁₀ − Q₁₀₀|), and the
//!   error of Q₁ ≈ (Q₁ − Q₁₀) · 10^q/(10^q − 1). Adaptive BDF's global error is only roughly
//!   proportional to a power of the tolerance, so q is clamped into [`TEMPORAL_ORDER_RANGE`] and
//!   tolerance proportionality (q = 1) is assumed when the differences are at rounding level.
//!
//! The parts are signed (Q − Q_exact) and the total is their sum, |total| the error bar: at
//! loose tolerances the two parts often have opposite signs, and a sum of magnitudes was then
//! up to 3.2 times the true error (docs/stability.md). For the final profile the sum is taken
//! cell by cell and the parts and total are max-norms.
//!
//! Every comparison run ends at the base's τ_end, with the base's output times and no stop
//! event (the base may stop at the steady state or at a progress level), so that final
//! profiles and centroids compare like with like. The progress times come from the levels
//! every run watches ([`crate::PROGRESS_LEVELS`]); a level a comparison run does not reach by
//! τ_end (the level the base stopped at, say) is extrapolated from that run's progress at τ_end
//! and its rate of progress there. Profiles on different grids are compared at the coarser
//! grid's cell centres, by cubic interpolation in z and in u = −ln(1 − z), the smaller
//! difference of the two kept: the cell values are point values at the centres, and
//! interpolating them linearly in z would add an error larger than the scheme's.
//!
//! docs/stability.md ("Error estimates") checks these estimates against converged runs.

use crate::run::{integrate, Context, Outcome, Prepared};
use crate::scene::{ProfileOutput, Scene, SceneError, MAX_CELLS};
use crate::solver::Failure;
use crate::{Solution, StopReason};
use serde::{Deserialize, Serialize};

/// The spatial and temporal differences are taken between runs at the base's tolerances
/// divided by this, so that what is left of their temporal error (about 1/100 of the base's
/// with tolerance proportionality) is small next to the spatial differences.
pub const SPATIAL_TOLERANCE_FACTOR: f64 = 100.0;

/// The scheme's formal order in space (docs/model.md).
pub const FORMAL_SPATIAL_ORDER: f64 = 2.0;

/// Measured spatial orders are clamped into this range: outside it the runs are not in the
/// asymptotic range, and an order near 0 would make the extrapolation factor 2ᵖ/(2ᵖ − 1) blow up.
pub const SPATIAL_ORDER_RANGE: [f64; 2] = [1.0, 4.0];

/// Measured orders in the tolerance are clamped into this range; outside it the error does not
/// follow a power of the tolerance. The assumed order is 1 (tolerance proportionality).
pub const TEMPORAL_ORDER_RANGE: [f64; 2] = [0.5, 2.0];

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
    /// Wall time of the integration, seconds.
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
        let finals = solution.final_centroids();
        let values = self
            .t_progress
            .iter()
            .filter_map(|(level, e)| solution.time_to_progress(*level).map(|t| (t, e)))
            .chain([(finals.z_a, &self.z_a), (finals.z_b, &self.z_b)]);
        for (value, e) in values {
            let scale = value.abs().max(f64::MIN_POSITIVE);
            worst.spatial = worst.spatial.max(e.spatial.abs() / scale);
            worst.temporal = worst.temporal.max(e.temporal.abs() / scale);
            worst.total = worst.total.max(e.total.abs() / scale);
        }
        worst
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

/// The estimated error of a completed run, from the comparison runs of the module's
/// documentation (four of them: N/2, N and 2N cells at tight tolerances, N cells at the
/// tolerances ÷ 10), each reported to `context`'s observer and stopped by its interrupt.
pub(crate) fn estimate(base: &Solution, context: Context) -> Result<ErrorEstimate, EstimateFailure> {
    let comparisons = Comparisons::run(base, context)?;
    let (t_progress, z_a, z_b) = comparisons.scalar_errors(base);
    let profile = comparisons.profile_error(base);
    Ok(ErrorEstimate { t_progress, z_a, z_b, profile, runs: comparisons.runs })
}

/// The comparison runs of [`estimate`] for a run on N cells.
struct Comparisons {
    /// N cells at the tolerances ÷ 10.
    tol10: Solution,
    /// N cells at the tight tolerances.
    tight: Solution,
    /// 2N cells at the tight tolerances.
    fine: Solution,
    /// N/2 cells at the tight tolerances, when that is at least 2.
    coarse: Option<Solution>,
    /// What each cost, in the order run.
    runs: Vec<RunCost>,
}

impl Comparisons {
    /// Makes the runs, each reported to `context`'s observer and stopped by its interrupt.
    fn run(base: &Solution, mut context: Context) -> Result<Self, EstimateFailure> {
        let n = base.scene.grid.cells;
        let mut runs = Vec::new();
        let mut run = |cells: usize, divisor: f64| -> Result<Solution, EstimateFailure> {
            let scene = comparison_scene(base, cells, divisor);
            let rtol = scene.solver.rtol;
            let prepared = Prepared::new(&scene).map_err(|error| EstimateFailure::Refused { cells, rtol, error })?;
            let (s, failure) = integrate(&prepared, None, context.reborrow());
            if let Some(failure) = failure {
                return Err(EstimateFailure::Failed { cells, rtol, failure, partial: Box::new(s) });
            }
            runs.push(RunCost {
                cells,
                rtol: s.scene.solver.rtol,
                atol: s.scene.solver.atol,
                steps: s.stats.steps,
                wall_seconds: s.wall_seconds,
            });
            Ok(s)
        };
        let tol10 = run(n, 10.0)?;
        let tight = run(n, SPATIAL_TOLERANCE_FACTOR)?;
        let fine = run(2 * n, SPATIAL_TOLERANCE_FACTOR)?;
        let coarse = if n / 2 >= 2 { Some(run(n / 2, SPATIAL_TOLERANCE_FACTOR)?) } else { None };
        Ok(Comparisons { tol10, tight, fine, coarse, runs })
    }

    /// The errors of each progress time of `base` (those that can be estimated) and of its
    /// final centroids.
    fn scalar_errors(&self, base: &Solution) -> (Vec<(f64, ErrorParts)>, ErrorParts, ErrorParts) {
        let scalars = |s: &Solution| Scalars::of(s, base);
        let (q_base, q10, q_tight, q_fine) =
            (scalars(base), scalars(&self.tol10), scalars(&self.tight), scalars(&self.fine));
        let q_coarse = self.coarse.as_ref().map(scalars);

        let one = |get: &dyn Fn(&Scalars) -> Option<f64>| -> Option<ErrorParts> {
            let time = [get(&q_base)?, get(&q10)?, get(&q_tight)?];
            let temporal = temporal_part(time);
            // The noise left in the tight runs: the temporal error at tolerances ÷ 100.
            let noise = temporal.0.abs() * SPATIAL_TOLERANCE_FACTOR.powf(-temporal.1);
            let spatial = spatial_part(q_coarse.as_ref().and_then(get), [get(&q_tight)?, get(&q_fine)?], noise);
            Some(ErrorParts::new(spatial, temporal))
        };
        let nan = ErrorParts::unavailable();
        let mut t_progress = Vec::new();
        for (i, p) in base.progress.iter().enumerate() {
            if let Some(e) = one(&|s: &Scalars| s.t_progress.get(i).copied().flatten()) {
                t_progress.push((p.level, e));
            }
        }
        let z_a = one(&|s: &Scalars| Some(s.z_a)).unwrap_or(nan);
        let z_b = one(&|s: &Scalars| Some(s.z_b)).unwrap_or(nan);
        (t_progress, z_a, z_b)
    }

    /// The error of `base`'s final profile: the orders from max-norm differences on the
    /// coarser grid of each pair, then each cell's signed errors, whose sum the total takes
    /// cell by cell.
    fn profile_error(&self, base: &Solution) -> ErrorParts {
        let (dt1, dt2) = (diff(base, &self.tol10), diff(&self.tol10, &self.tight));
        let (q, q_kind) = order([max_abs(&dt1), max_abs(&dt2)], 10.0, TEMPORAL_ORDER_RANGE, 1.0, rounding(0.5));
        let temporal: Vec<f64> = dt1.iter().map(|&d| extrapolated(d, 10.0, q, q_kind).0).collect();
        let noise = max_abs(&temporal) * SPATIAL_TOLERANCE_FACTOR.powf(-q);
        let ds2 = diff(&self.tight, &self.fine);
        let (p, p_kind) = match self.coarse.as_ref().map(|c| max_abs(&diff(c, &self.tight))) {
            Some(d1) => order(
                [d1, max_abs(&ds2)],
                2.0,
                SPATIAL_ORDER_RANGE,
                FORMAL_SPATIAL_ORDER,
                rounding(0.5).max(3.0 * noise),
            ),
            None => (FORMAL_SPATIAL_ORDER, OrderKind::Formal),
        };
        let spatial: Vec<f64> = ds2.iter().map(|&d| extrapolated(d, 2.0, p, p_kind).0).collect();
        let total = spatial.iter().zip(&temporal).fold(0.0f64, |m, (s, t)| m.max((s + t).abs()));
        ErrorParts {
            spatial: max_abs(&spatial),
            temporal: max_abs(&temporal),
            total,
            spatial_order: p,
            spatial_order_kind: p_kind,
            temporal_order: q,
            temporal_order_kind: q_kind,
        }
    }
}

/// The scene of a comparison run for `base`: `cells` cells, the tolerances divided by
/// `divisor`, ending at the base's τ_end with its output times and no stop event, keeping
/// only the final profile and the centroids.
pub fn comparison_scene(base: &Solution, cells: usize, divisor: f64) -> Scene {
    let mut s = base.scene.clone();
    s.grid.cells = cells;
    s.solver.rtol /= divisor;
    s.solver.atol /= divisor;
    let end = base.tau_end;
    s.run_until(end, base.scene.output_times().into_iter().filter(|&t| t > 0.0 && t < end).collect());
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
fn diff(a: &Solution, b: &Solution) -> Vec<f64> {
    let (coarse, fine, sign) = if a.z.len() <= b.z.len() { (a, b, 1.0) } else { (b, a, -1.0) };
    let in_z = restrict(fine, coarse, |z| z);
    let in_u = restrict(fine, coarse, wall_coordinate);
    let x = coarse.final_state.iter();
    x.zip(in_z.iter().zip(&in_u))
        .map(|(x, (y, w))| sign * if (x - y).abs() <= (x - w).abs() { x - y } else { x - w })
        .collect()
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
fn restrict(fine: &Solution, coarse: &Solution, var: fn(f64) -> f64) -> Vec<f64> {
    let u: Vec<f64> = fine.z.iter().map(|&z| var(z)).collect();
    let x = &fine.final_state;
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

/// The temporal part of a quantity from its values at the tolerances × 1, ÷ 10, ÷ 100:
/// (|error| at × 1, the order used, how it was found).
fn temporal_part(q: [f64; 3]) -> (f64, f64, OrderKind) {
    temporal_error([q[0] - q[1], q[1] - q[2]], rounding(q[0]))
}

/// The spatial part of a quantity from its values on N/2 (if any), N and 2N cells; `noise` is
/// the temporal error left in them.
fn spatial_part(coarse: Option<f64>, q: [f64; 2], noise: f64) -> (f64, f64, OrderKind) {
    let d2 = q[0] - q[1];
    match coarse {
        Some(c) => spatial_error([c - q[0], d2], rounding(q[0]).max(3.0 * noise)),
        None => extrapolated(d2, 2.0, FORMAL_SPATIAL_ORDER, OrderKind::Formal),
    }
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

/// The temporal error of the first run of three (the tolerances × 1, ÷ 10, ÷ 100): the base
/// itself, from its difference to the next, `d[0]`.
fn temporal_error(d: [f64; 2], floor: f64) -> (f64, f64, OrderKind) {
    let (q, kind) = order(d, 10.0, TEMPORAL_ORDER_RANGE, 1.0, floor);
    extrapolated(d[0], 10.0, q, kind)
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

/// The tightest base rtol the refinement goes to: its estimate runs at ÷ 100 of it, near what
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

/// Refines `prepared` — doubling `grid.cells` when the spatial part of the estimate dominates,
/// dividing the tolerances by 10 when the temporal part does — until the estimated relative
/// error of every progress time and of the final centroids is at most `target`. At most
/// [`MAX_REFINEMENTS`] refinements, within [`MAX_CELLS`]/2 cells (the estimate runs 2N) and
/// rtol ≥ [`MIN_REFINED_RTOL`], and within what scene validation allows. The outcome is the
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
    let mut verified: Option<(Outcome, Relative)> = None;
    loop {
        let (solution, failure) = integrate(&prepared, None, context.reborrow());
        let estimate = failure.is_none().then(|| estimate(&solution, context.reborrow()));
        let relative = match &estimate {
            Some(Ok(e)) => e.worst_relative(&solution),
            _ => Relative { total: f64::NAN, spatial: f64::NAN, temporal: f64::NAN },
        };
        let s = &solution.scene;
        steps.push(RefinementStep { cells: s.grid.cells, rtol: s.solver.rtol, relative, refined: None });
        let stop = match (&failure, &estimate) {
            (Some(f), _) => Some(format!("the run on N = {} failed: {f}", s.grid.cells)),
            (_, Some(Err(e))) => Some(format!("the estimate failed: {e}")),
            _ if relative.total <= target => Some(String::new()),
            _ => None,
        };
        let outcome = Outcome { estimate, ..Outcome::new(solution, failure) };
        let limit = match stop {
            Some(limit) => limit,
            None => match refined(&outcome.solution.scene, relative, steps.len() - 1) {
                Ok((scene, grid)) => {
                    if let Some(step) = steps.last_mut() {
                        step.refined = Some(if grid { Refined::Grid } else { Refined::Tolerance });
                    }
                    prepared = Prepared::new(&scene)?;
                    verified = Some((outcome, relative));
                    continue;
                }
                Err(limit) => limit,
            },
        };
        let failed = outcome.failure.is_some() || matches!(outcome.estimate, Some(Err(_)));
        let (mut outcome, relative) = match verified {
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

/// The next scene of the refinement after `scene`, whose estimate is `relative`, and whether it
/// refines the grid (else the tolerances); or the limit that stops it after `refinements`.
fn refined(scene: &Scene, relative: Relative, refinements: usize) -> Result<(Scene, bool), String> {
    let grid = relative.spatial >= relative.temporal || relative.temporal.is_nan();
    let mut next = scene.clone();
    let limit = if grid {
        next.grid.cells *= 2;
        (next.grid.cells > MAX_CELLS / 2).then(|| format!("N would pass {} cells", MAX_CELLS / 2))
    } else {
        next.solver.rtol /= 10.0;
        next.solver.atol /= 10.0;
        (next.solver.rtol < MIN_REFINED_RTOL).then(|| format!("rtol would pass {MIN_REFINED_RTOL:e}"))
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

    #[test]
    fn richardson_recovers_a_known_order() {
        // Q_h = 1 + h²: differences 3/16 and 3/64 for h = 1/2, 1/4, 1/8; error of Q_{1/4} = 1/16.
        let q = |h: f64| 1.0 + h * h;
        let (e, p, kind) = spatial_part(Some(q(0.5)), [q(0.25), q(0.125)], 0.0);
        assert!((p - 2.0).abs() < 1e-9 && kind == OrderKind::Measured);
        assert!((e - 0.0625).abs() < 1e-12);
        // Differences at rounding level fall back to the formal order.
        let (_, p, kind) = spatial_part(Some(1.0), [1.0, 1.0], 0.0);
        assert_eq!((p, kind), (FORMAL_SPATIAL_ORDER, OrderKind::Formal));
        // An order of 8 is clamped to 4.
        let (_, p, kind) = spatial_part(Some(1.0 + 256.0e-6), [1.0 + 1e-6, 1.0], 0.0);
        assert_eq!((p, kind), (4.0, OrderKind::Clamped));
    }

    #[test]
    fn temporal_order_one_is_tolerance_proportionality() {
        let (e, p, kind) = temporal_part([1.0 + 1e-6, 1.0 + 1e-7, 1.0 + 1e-8]);
        assert!((p - 1.0).abs() < 1e-6 && kind == OrderKind::Measured, "{p} {kind:?}");
        assert!((e - 1e-6).abs() < 1e-12, "{e}");
    }
}
