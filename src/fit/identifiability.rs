//! How far the data see each free parameter: its visibility, the smallest of three ratios
//! over a plausible change of it ([`mod@crate::fit`], "Identifiability").

use super::minimise::bounds;
use super::residuals::Evaluation;
use super::result::Blind;
use crate::sensitivity::Parameter;
use nalgebra::DMatrix;

/// The model's numerical accuracy at a datum, as a multiple of its error test's tolerance
/// rtol·|m| + atol ([`mod@crate::fit`], "Identifiability"): a run's global error is some times
/// the local error it controls.
pub const ACCURACY_FACTOR: f64 = 10.0;

/// The plausible change δ of a parameter at `value`, over which its visibility is measured:
/// |value| (a change by a factor of two either way), or the width of the parameter's valid
/// range if that is narrower (c_M, say), or that width at 0 (X̄ = 0), or 1 where both are
/// unusable.
pub fn plausible_change(param: Parameter, value: f64) -> f64 {
    let (lo, hi) = bounds(param);
    let width = hi - lo;
    let delta = match (value != 0.0, width.is_finite()) {
        (true, true) => value.abs().min(width),
        (true, false) => value.abs(),
        (false, true) => width,
        (false, false) => 1.0,
    };
    if delta.is_finite() && delta > 0.0 {
        delta
    } else {
        1.0
    }
}

/// The three ratios of a parameter's visibility ([`mod@crate::fit`], "Identifiability").
#[derive(Debug, Clone, Copy)]
pub(super) struct Sight {
    noise: f64,
    pub(super) solver: f64,
    combination: f64,
}

impl Sight {
    /// The smallest ratio (a ratio that is not a number, 0/0, sees nothing), and why it is
    /// under 1, the deepest reason first: below the model's accuracy, the effect is rounding
    /// whatever the noise.
    pub(super) fn limit(&self) -> (f64, Blind) {
        let ratios = [(self.solver, Blind::Solver), (self.combination, Blind::Combination), (self.noise, Blind::Noise)]
            .map(|(v, blind)| (if v.is_nan() { 0.0 } else { v }, blind));
        let visibility = ratios.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
        let why = ratios.iter().find(|r| r.0 < 1.0).map_or(Blind::Noise, |r| r.1);
        (visibility, why)
    }

    pub(super) fn visibility(&self) -> f64 {
        self.limit().0
    }
}

/// The visibility of each parameter of `columns` of the evaluation when they are fitted
/// together, with the noise `sigma` of each datum, the plausible changes `delta` and the
/// scene's tolerances (rtol, atol).
pub(super) fn sights(
    e: &Evaluation,
    sigma: &[f64],
    delta: &[f64],
    tolerances: (f64, f64),
    columns: &[usize],
) -> Vec<Sight> {
    let (rtol, atol) = tolerances;
    let (n, k) = (sigma.len(), columns.len());
    // The weighted columns scaled by their δ, B = QR: distances between B's columns are those
    // between R's, so each parameter's part that the others do not reproduce is the last
    // diagonal entry of the QR of R with its column last (k × k, k ≤ 14).
    let b = DMatrix::from_fn(n, k, |i, c| e.jacobian[(i, columns[c])] * delta[columns[c]] / sigma[i]);
    let r = if n >= k { Some(b.clone().qr().r()) } else { None };
    (0..k)
        .map(|c| {
            let j = columns[c];
            let solver = (0..n)
                .map(|i| e.jacobian[(i, j)].abs() * delta[j] / (ACCURACY_FACTOR * (rtol * e.values[i].abs() + atol)))
                .fold(0.0, f64::max);
            let noise = r.as_ref().map_or(0.0, |r| {
                let order: Vec<usize> = (0..k).filter(|&o| o != c).chain([c]).collect();
                DMatrix::from_fn(k, k, |p, q| r[(p, order[q])]).qr().r()[(k - 1, k - 1)].abs()
            });
            Sight { noise, solver, combination: noise / b.column(c).norm() / (ACCURACY_FACTOR * rtol) }
        })
        .collect()
}

/// The visibility of the parameter in column `j` when fitted with the columns `others`.
pub(super) fn sight(
    e: &Evaluation,
    sigma: &[f64],
    delta: &[f64],
    tolerances: (f64, f64),
    j: usize,
    others: &[usize],
) -> Sight {
    let columns: Vec<usize> = others.iter().copied().filter(|&c| c != j).chain([j]).collect();
    sights(e, sigma, delta, tolerances, &columns)[columns.len() - 1]
}
