//! The statistics of a fit at its estimate ([`mod@crate::fit`], "Uncertainty"): the linearised
//! standard errors and correlations, the 95 % intervals, χ²_reduced, and the warnings about
//! them, gathered with the fitted model into the [`FitResult`].

use super::identifiability::{sights, Sight};
use super::iterate::{Setup, State};
use super::residuals::fitted_model;
use super::result::{Blind, Estimate, FitResult, FitStatus, FitWarning, Noise, Side};
use super::FitError;
use crate::sensitivity::Parameter;
use crate::CellSpacing;
use nalgebra::DMatrix;

/// The result of the fit of `setup` that ended at `state`.
pub(super) fn result(setup: &Setup, state: State) -> Result<FitResult, FitError> {
    let problem = setup.problem;
    let (n, m) = (setup.obs.len(), problem.free.len());
    let sigma = setup.sigmas(&state.set_sigma);
    let active = state.active();
    let (r, jw) = state.current.weighted(&sigma, &active);
    let (std_errors, correlation) = covariance(&jw, &active, m);
    let mut warnings = correlated(&correlation, &problem.free);
    let params = estimates(setup, &state, &sigma, &std_errors, &mut warnings);
    let noise = noise(setup, &state, &mut warnings);
    let status = status(&state, &params, &mut warnings);
    if problem.scene.grid.spacing == CellSpacing::Clustered {
        warnings.push(FitWarning::ClusteredGrid);
    }
    let (scene, model) = fitted_model(problem, &setup.obs, &state.theta)?;
    let mut fitted = vec![Vec::new(); problem.data.len()];
    for (i, o) in setup.obs.iter().enumerate() {
        fitted[o.set].push(state.current.values[i]);
    }
    Ok(FitResult {
        params,
        correlation,
        residual_rms: (state.current.residuals.norm_squared() / n as f64).sqrt(),
        chi2_reduced: r.norm_squared() / (n - active.len()) as f64,
        status,
        iterations: state.iterations,
        evaluations: state.evaluations,
        data_points: n,
        noise,
        warnings,
        scene,
        model,
        fitted,
    })
}

/// The standard errors and correlations of the `m` parameters from the linearised covariance
/// (JᵀWJ)⁻¹ of the `active` ones, whose weighted Jacobian is `jw`: `None` for a parameter
/// outside it, and for all where JᵀWJ is singular.
fn covariance(jw: &DMatrix<f64>, active: &[usize], m: usize) -> (Vec<Option<f64>>, Vec<Vec<Option<f64>>>) {
    let covariance = (jw.transpose() * jw).cholesky().map(|c| c.inverse());
    // The column of each parameter in the covariance, if it has one.
    let slot = |j: usize| active.iter().position(|&a| a == j).filter(|_| covariance.is_some());
    let std_errors: Vec<Option<f64>> = (0..m)
        .map(|j| slot(j).and_then(|a| covariance.as_ref().map(|c| c[(a, a)].sqrt())).filter(|s| s.is_finite()))
        .collect();
    let correlation: Vec<Vec<Option<f64>>> = (0..m)
        .map(|a| {
            (0..m)
                .map(|b| {
                    let (c, sa, sb) = (covariance.as_ref()?, slot(a)?, slot(b)?);
                    Some(c[(sa, sb)] / (c[(sa, sa)] * c[(sb, sb)]).sqrt()).filter(|v| v.is_finite())
                })
                .collect()
        })
        .collect();
    (std_errors, correlation)
}

/// A warning for each pair of the `free` parameters that correlate beyond ±0.99.
fn correlated(correlation: &[Vec<Option<f64>>], free: &[Parameter]) -> Vec<FitWarning> {
    let mut warnings = Vec::new();
    for a in 0..free.len() {
        for b in a + 1..free.len() {
            if let Some(r) = correlation[a][b].filter(|r| r.abs() > 0.99) {
                warnings.push(FitWarning::Correlated { a: free[a], b: free[b], correlation: r });
            }
        }
    }
    warnings
}

/// Each parameter's estimate at `state`, with the noise `sigma` of each datum and the
/// `std_errors`; the warnings of each (on a bound, not identifiable) in its order.
fn estimates(
    setup: &Setup,
    state: &State,
    sigma: &[f64],
    std_errors: &[Option<f64>],
    warnings: &mut Vec<FitWarning>,
) -> Vec<Estimate> {
    let active = state.active();
    let delta = setup.deltas(&state.theta);
    let seen = sights(&state.current, sigma, &delta, setup.tolerances, &active);
    (0..setup.problem.free.len())
        .map(|j| {
            let sight = match (state.blind[j], active.iter().position(|&a| a == j)) {
                (Some(s), _) => s,
                (None, Some(a)) => seen[a],
                (None, None) => unreachable!("a parameter is active or blind"),
            };
            estimate(setup, state, j, (std_errors[j], sight, delta[j]), warnings)
        })
        .collect()
}

/// The estimate of parameter `j` with its standard error, visibility and plausible change.
fn estimate(
    setup: &Setup,
    state: &State,
    j: usize,
    (std_error, sight, change): (Option<f64>, Sight, f64),
    warnings: &mut Vec<FitWarning>,
) -> Estimate {
    let (param, start, theta) = (setup.problem.free[j], setup.start[j], state.theta[j]);
    if let Some(side) = state.on_bound[j] {
        let bound = if side == Side::Lower { setup.lo[j] } else { setup.hi[j] };
        warnings.push(FitWarning::OnBound { param, bound, side });
    }
    let identifiable = state.blind[j].is_none() && std_error.is_some();
    let (visibility, why) = sight.limit();
    if !identifiable {
        let blind = if state.blind[j].is_some() { why } else { Blind::Combination };
        warnings.push(FitWarning::NotIdentifiable { param, start, visibility, change, blind });
    }
    let ci95 = match std_error {
        Some(s) if identifiable => [theta - 1.96 * s, theta + 1.96 * s],
        _ => [f64::NEG_INFINITY, f64::INFINITY],
    };
    Estimate {
        param,
        start,
        estimate: theta,
        std_error: std_error.filter(|_| identifiable),
        ci95,
        on_bound: state.on_bound[j],
        identifiable,
        visibility,
    }
}

/// Each data set's noise, with a warning for each estimated one.
fn noise(setup: &Setup, state: &State, warnings: &mut Vec<FitWarning>) -> Vec<Noise> {
    let estimated = &setup.estimated;
    setup
        .problem
        .data
        .iter()
        .enumerate()
        .map(|(s, d)| {
            let sigma = state.set_sigma[s];
            if estimated[s] {
                warnings.push(FitWarning::NoiseEstimated { data: d.name.clone(), sigma });
            }
            Noise { data: d.name.clone(), estimated: estimated[s], sigma: estimated[s].then_some(sigma) }
        })
        .collect()
}

/// How the fit ended, with a warning where the iterations ran out.
fn status(state: &State, params: &[Estimate], warnings: &mut Vec<FitWarning>) -> FitStatus {
    if !state.converged {
        warnings.push(FitWarning::NotConverged { iterations: state.iterations });
        FitStatus::NotConverged
    } else if params.iter().any(|e| !e.identifiable) {
        FitStatus::NotIdentifiable
    } else {
        FitStatus::Converged
    }
}
