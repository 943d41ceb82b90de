//! Calibration: the values of chosen physical parameters that fit measured concentration
//! profiles or centroid histories, with their standard errors and correlations.
//!
//! # Method
//! Weighted least squares: the estimate θ̂ minimises Σ_i ((y_i − m_i(θ))/σ_i)² over the data
//! values y_i, where m_i is the model at the datum's time and height. The model is run with the
//! data's times as its output times (stops at a progress level or the steady state removed,
//! the horizon cut to the last datum), so nothing is interpolated in time. In height, a
//! profile value is interpolated piecewise-linearly between the two cell centres around the
//! datum's height, and held at the outermost cell's value between that centre and the
//! domain's edge: the cells hold averages, which a line between centres represents to the
//! scheme's second order. The Jacobian ∂m_i/∂θ_j comes from the forward sensitivities
//! ([`mod@crate::sensitivity`]) of the same run, so every model evaluation gives residuals and
//! Jacobian together.
//!
//! Times are τ, or seconds (`t`) with the scene's `[grains]`: τ = t/√(r_AB/g), and r_AB moves
//! with a free grain diameter. So every evaluation converts the data's times with its own
//! parameters ([`TimeUnit::tau`]), and the Jacobian adds the datum's moving time,
//! ∂m_i/∂θ_j += ṁ_i·∂τ_i/∂θ_j with ṁ_i the model's rate at the datum (from f(X) for a
//! profile value, the centroids' rates for a centroid). Heights are z = y/h in every data
//! file, which no parameter converts.
//!
//! The minimiser is a projected Levenberg–Marquardt (Marquardt's diagonal scaling, Nielsen's
//! damping update): a trial step is clipped into the free parameters' valid ranges (the
//! ranges scene validation allows, [`Parameter::range`]); a parameter on a bound with the
//! gradient pointing out is held there while the others move, and the estimate is reported
//! as on that bound. It is written here rather than taken from the `levenberg-marquardt`
//! crate because that crate (a MINPACK port) has no bounds, evaluates residuals and Jacobian
//! through separate calls where one run gives both, and is built on another nalgebra than ours.
//! A trial point that cannot be run (a derived quantity past its limit, a solver failure) is
//! rejected as a step that does not decrease the cost.
//!
//! # Identifiability
//! A free parameter the data cannot see is not fitted: it stays at its start, its interval is
//! unbounded, and the fit's status is [`FitStatus::NotIdentifiable`]. Its *visibility* is
//! measured over a plausible change δ_j of it ([`plausible_change`]: its value, or the width of
//! its valid range if narrower), as the smallest of three ratios, each of which must be at
//! least 1:
//! - **noise**: the change of the weighted model (y − m)/σ over δ_j that no combination of the
//!   other fitted parameters reproduces, ‖(I − P)·J_w,j‖·δ_j with P the projection onto the
//!   others' weighted columns: 1 is the noise of the data (it is δ_j/σ_j, the plausible change
//!   in units of the parameter's standard error);
//! - **solver**: the largest change of the model at a datum over δ_j, max_i |J_ij|·δ_j, against
//!   the model's numerical accuracy there, [`ACCURACY_FACTOR`]·(rtol·|m_i| + atol) with the
//!   scene's tolerances: a sensitivity below it is rounding and truncation error;
//! - **combination**: the share of the weighted column that the others do not reproduce,
//!   ‖(I − P)·J_w,j‖/‖J_w,j‖, against [`ACCURACY_FACTOR`]·rtol: a parameter whose effect the
//!   others match to the model's accuracy cannot be told from them.
//!
//! Parameters below the solver's accuracy at the start are held there from the first
//! iteration (their steps would be steered by noise); at the estimate the least visible
//! parameter under 1 is reset to its start and the others refitted, until every fitted one
//! is visible. A parameter so reset that the data see again at the others' new estimates
//! (the iterations had wandered onto a plateau where it did nothing, say) is fitted again
//! from there, once.
//!
//! # Uncertainty
//! Standard errors are the linearised ones, the square roots of the diagonal of
//! (JᵀWJ)⁻¹ over the identifiable parameters at the estimate, and the 95 % intervals are
//! estimate ± 1.96 standard errors (normal theory). Without a `sigma` column, a data set's
//! noise is estimated from its residuals as √(SS/(n − p·n/N)) (its share of the degrees of
//! freedom, p the parameters fitted), at least [`SIGMA_RANGE`]'s lower end, and the fit is
//! repeated with these weights until they settle; the result says so ([`Noise::estimated`]),
//! and χ²_reduced is then 1 by construction.

mod data;
mod identifiability;
mod iterate;
mod minimise;
mod residuals;
mod result;
mod statistics;

pub use data::{
    check_data, CentroidPoint, DataError, DataSet, Measurements, ProfilePoint, TimeUnit, CONCENTRATION_MARGIN,
    MAX_DATA_ROWS, MAX_MEASURED_CONCENTRATION, SIGMA_RANGE,
};
pub use identifiability::{plausible_change, ACCURACY_FACTOR};
pub(crate) use residuals::bracket;
pub use result::{Blind, Estimate, FitResult, FitStatus, FitWarning, Noise, Side};

use crate::scene::Scene;
use crate::sensitivity::{repeated, Parameter};
use crate::Error;
use std::sync::atomic::AtomicBool;

/// The parameters a fit can free: every [`Parameter`] but `slip_velocity`, which moves the
/// grains and not their sorting, so that no profile or centroid depends on it.
pub fn fittable() -> impl Iterator<Item = Parameter> {
    Parameter::ALL.into_iter().filter(|&p| p != Parameter::SlipVelocity)
}

/// What is fitted: a scene (the starting values of the free parameters, and everything
/// held fixed), the data and the free parameters.
#[derive(Debug, Clone)]
pub struct FitProblem {
    /// The scene; its values of the free parameters are the start.
    pub scene: Scene,
    /// The data sets.
    pub data: Vec<DataSet>,
    /// The parameters estimated, each once.
    pub free: Vec<Parameter>,
}

/// How the fit iterates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Most Levenberg–Marquardt iterations (each one model run with sensitivities). Default 50.
    pub max_iterations: usize,
    /// Converged when no parameter moves by more than this relative to its value (relative
    /// to 1 for values below 1) in a step, or the cost falls by less than this squared,
    /// relatively, in an accepted step. Default 1e-6; a model run's own tolerances
    /// (`solver.rtol`) should be well below it.
    pub tolerance: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { max_iterations: 50, tolerance: 1e-6 }
    }
}

/// Why a fit could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A data set has a value that cannot be fitted.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The free parameters are not a usable list.
    #[error("free parameters: {0}")]
    Free(String),
    /// The scene, or the model run at the start, failed.
    #[error(transparent)]
    Run(#[from] Error),
    /// The fit was interrupted from outside.
    #[error("the fit was interrupted")]
    Interrupted,
}

/// Fits the free parameters of `problem` to its data; see the [module](self) for the method.
/// Once `interrupt` is set (from any thread, e.g. on Ctrl-C) the model run under way stops
/// within one right-hand side, and the fit with [`FitError::Interrupted`].
pub fn fit(problem: &FitProblem, options: &FitOptions, interrupt: Option<&AtomicBool>) -> Result<FitResult, FitError> {
    check_free(problem)?;
    problem.scene.validate().map_err(Error::Scene)?;
    check_data(&problem.data, &problem.scene)?;
    let setup = iterate::Setup::new(problem, options, interrupt)?;
    let state = iterate::search(&setup)?;
    statistics::result(&setup, state)
}

/// Refuses free parameters that are not a usable list: none, one twice, or one that no
/// model run of the scene would see move.
fn check_free(problem: &FitProblem) -> Result<(), FitError> {
    let free = &problem.free;
    if free.is_empty() {
        return Err(FitError::Free("none given".into()));
    }
    if let Some(p) = repeated(free) {
        return Err(FitError::Free(format!("{p} is given twice")));
    }
    // With [grains] the three ratios are derived from the grains on every run, so a fitted
    // ratio would never reach the model.
    if let Some(p) = free.iter().find(|p| problem.scene.physics.grains.is_some() && p.field().from_grains.is_some()) {
        return Err(FitError::Free(format!(
            "{p} follows from the scene's [grains]: fit it in a scene that gives the ratios instead"
        )));
    }
    if let Some(p) = free.iter().find(|&&p| !fittable().any(|q| q == p)) {
        return Err(FitError::Free(format!(
            "{p} moves the grains, not their sorting: no profile or centroid depends on it"
        )));
    }
    if let Some(p) = free.iter().find(|p| p.of_grains() && problem.scene.physics.grains.is_none()) {
        return Err(FitError::Free(format!("{p} is a field of [grains], which the scene does not give")));
    }
    Ok(())
}
