//! The minimiser: projected Levenberg–Marquardt within the free parameters' valid ranges
//! ([`mod@crate::fit`], "Method").

use super::result::Side;
use super::FitOptions;
use crate::sensitivity::Parameter;
use nalgebra::{DMatrix, DVector};
use std::ops::Bound;

/// The effective bounds of a parameter's range: an excluded end is kept 1e-6 of its scale away.
pub(super) fn bounds(param: Parameter) -> (f64, f64) {
    let inside = |b: f64| 1e-6 * b.abs().max(1.0);
    let (lo, hi) = param.range();
    let lo = match lo {
        Bound::Included(b) => b,
        Bound::Excluded(b) => b + inside(b),
        Bound::Unbounded => f64::NEG_INFINITY,
    };
    let hi = match hi {
        Bound::Included(b) => b,
        Bound::Excluded(b) => b - inside(b),
        Bound::Unbounded => f64::INFINITY,
    };
    (lo, hi)
}

/// What [`minimise`] ends with.
pub(super) struct Minimum {
    pub(super) theta: Vec<f64>,
    pub(super) converged: bool,
    pub(super) iterations: usize,
    /// Each parameter's bound, where it is held there.
    pub(super) active: Vec<Option<Side>>,
}

/// The parameters held on a bound: at it, with the gradient g = Jᵀr (the descent direction
/// of ½‖r‖²'s decrease) pointing out of the range.
fn held(theta: &[f64], g: &DVector<f64>, lo: &[f64], hi: &[f64]) -> Vec<Option<Side>> {
    (0..theta.len())
        .map(|j| {
            if theta[j] <= lo[j] && g[j] < 0.0 {
                Some(Side::Lower)
            } else if theta[j] >= hi[j] && g[j] > 0.0 {
                Some(Side::Upper)
            } else {
                None
            }
        })
        .collect()
}

/// Nielsen's damping λ of the Levenberg–Marquardt steps, with its growth factor ν.
struct Damping {
    lambda: f64,
    nu: f64,
}

impl Damping {
    /// A step that did not lower the cost: damp harder, ever faster.
    fn reject(&mut self) {
        (self.lambda, self.nu) = (self.lambda * self.nu, self.nu * 2.0);
    }

    /// A step that lowered the cost by `rho` times the decrease predicted.
    fn accept(&mut self, rho: f64) {
        self.lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
        self.nu = 2.0;
    }
}

/// The damped step from `theta` in the parameters `free` (the others held), for the normal
/// matrix `a` = JᵀJ and gradient `g` = Jᵀr, clipped into [lo, hi]; `None` where the damped
/// system is not positive definite.
fn trial_point(
    theta: &[f64],
    (a, g): (&DMatrix<f64>, &DVector<f64>),
    free: &[usize],
    lambda: f64,
    (lo, hi): (&[f64], &[f64]),
) -> Option<Vec<f64>> {
    // Marquardt's scaling; a column that does not move the model gets a unit scale.
    let top = a.diagonal().max().max(f64::MIN_POSITIVE);
    let mut system = DMatrix::from_fn(free.len(), free.len(), |p, q| a[(free[p], free[q])]);
    for (p, &j) in free.iter().enumerate() {
        system[(p, p)] += lambda * a[(j, j)].max(1e-12 * top);
    }
    let rhs = DVector::from_fn(free.len(), |p, _| g[free[p]]);
    let step = system.cholesky().map(|c| c.solve(&rhs))?;
    let mut trial = theta.to_vec();
    for (p, &j) in free.iter().enumerate() {
        trial[j] = (theta[j] + step[p]).clamp(lo[j], hi[j]);
    }
    Some(trial)
}

/// Projected Levenberg–Marquardt on ½‖r(θ)‖² within [lo, hi]. `eval` gives the weighted
/// residuals y − m and Jacobian ∂m/∂θ at θ, or `None` where the model cannot be run (the
/// step there is rejected); `first` is its value at `theta`.
pub(super) fn minimise(
    mut theta: Vec<f64>,
    first: (DVector<f64>, DMatrix<f64>),
    lo: &[f64],
    hi: &[f64],
    options: &FitOptions,
    mut eval: impl FnMut(&[f64]) -> Option<(DVector<f64>, DMatrix<f64>)>,
) -> Minimum {
    let m = theta.len();
    let (mut r, mut jac) = first;
    let mut cost = 0.5 * r.norm_squared();
    let mut damping = Damping { lambda: 1e-3, nu: 2.0 };
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations && !converged {
        iterations += 1;
        let a = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let active = held(&theta, &g, lo, hi);
        let free: Vec<usize> = (0..m).filter(|&j| active[j].is_none()).collect();
        if free.is_empty() {
            converged = true;
            break;
        }
        let Some(trial) = trial_point(&theta, (&a, &g), &free, damping.lambda, (lo, hi)) else {
            damping.reject();
            continue;
        };
        let delta = DVector::from_fn(m, |j, _| trial[j] - theta[j]);
        let small = (0..m).all(|j| delta[j].abs() <= options.tolerance * theta[j].abs().max(1.0));
        if small {
            converged = true;
            break;
        }
        // The decrease the linearised model predicts for the clipped step.
        let predicted = g.dot(&delta) - 0.5 * delta.dot(&(&a * &delta));
        let accepted = eval(&trial).and_then(|(r2, j2)| {
            let cost2 = 0.5 * r2.norm_squared();
            (cost2.is_finite() && cost2 < cost).then_some((r2, j2, cost2))
        });
        match accepted {
            Some((r2, j2, cost2)) => {
                let rho = (cost - cost2) / predicted.max(f64::MIN_POSITIVE);
                converged = cost - cost2 <= options.tolerance * options.tolerance * cost;
                (theta, r, jac, cost) = (trial, r2, j2, cost2);
                damping.accept(rho);
            }
            None => damping.reject(),
        }
        if damping.lambda > 1e20 {
            // No step, however short, lowers the cost: a minimum at the model's accuracy.
            converged = true;
        }
    }
    let g = jac.transpose() * &r;
    let active = held(&theta, &g, lo, hi);
    Minimum { theta, converged, iterations, active }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The minimiser on y = a·exp(b·t), against the solution of the same problem found by a
    /// dense scan, and with b's range cut below the optimum, where it must stop on the bound.
    #[test]
    fn minimise_finds_the_least_squares_optimum_and_stops_on_a_bound() {
        let t: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
        // Data with a deterministic wobble, so the optimum is not the generating point.
        let y: Vec<f64> =
            t.iter().enumerate().map(|(k, &t)| 2.0 * (-1.3 * t).exp() + 0.01 * (k as f64).sin()).collect();
        let eval = |th: &[f64]| {
            let r = DVector::from_iterator(t.len(), t.iter().zip(&y).map(|(&t, &y)| y - th[0] * (th[1] * t).exp()));
            let j = DMatrix::from_fn(t.len(), 2, |i, k| {
                let e = (th[1] * t[i]).exp();
                if k == 0 {
                    e
                } else {
                    th[0] * t[i] * e
                }
            });
            Some((r, j))
        };
        let cost = |th: &[f64]| eval(th).map(|(r, _)| r.norm_squared()).unwrap_or(f64::INFINITY);
        let options = FitOptions { max_iterations: 100, tolerance: 1e-10 };
        let start = vec![1.0, -0.5];
        let inf = f64::INFINITY;
        let min = minimise(start.clone(), eval(&start).unwrap(), &[-inf, -inf], &[inf, inf], &options, eval);
        assert!(min.converged);
        assert_eq!(min.active, [None, None]);
        // The gradient vanishes: no small move lowers the cost.
        for (da, db) in [(1e-5, 0.0), (-1e-5, 0.0), (0.0, 1e-5), (0.0, -1e-5)] {
            assert!(cost(&[min.theta[0] + da, min.theta[1] + db]) > cost(&min.theta));
        }
        assert!((min.theta[0] - 2.0).abs() < 0.02 && (min.theta[1] + 1.3).abs() < 0.02, "{:?}", min.theta);

        // b ≥ −1: the optimum lies on the bound, and a is the best a there.
        let bounded = minimise(start.clone(), eval(&start).unwrap(), &[-inf, -1.0], &[inf, inf], &options, eval);
        assert_eq!(bounded.theta[1], -1.0);
        assert_eq!(bounded.active, [None, Some(Side::Lower)]);
        // With b fixed, a is linear: a = Σ y e / Σ e².
        let e: Vec<f64> = t.iter().map(|&t| (-t).exp()).collect();
        let a = y.iter().zip(&e).map(|(y, e)| y * e).sum::<f64>() / e.iter().map(|e| e * e).sum::<f64>();
        assert!((bounded.theta[0] - a).abs() < 1e-8, "{} against {a}", bounded.theta[0]);
    }

    #[test]
    fn bounds_keep_excluded_ends_out() {
        let (lo, hi) = bounds(Parameter::Restitution);
        assert!(lo > 0.0 && hi < 1.0 && hi > 0.999);
        let (lo, hi) = bounds(Parameter::Alpha);
        assert!(lo > 0.0 && hi == f64::INFINITY);
        assert_eq!(bounds(Parameter::MaxConcentration).1, 0.7405);
    }

    /// A fit keeps every parameter in the range scene validation allows, the grains' and the
    /// slip velocity's too.
    #[test]
    fn bounds_are_the_ranges_validation_allows() {
        for p in [Parameter::DiameterA, Parameter::DensityB, Parameter::Depth] {
            assert_eq!(bounds(p), (1e-50, 1e50), "{p}");
        }
        assert_eq!(bounds(Parameter::SlipVelocity), (-1e6, 1e6));
        assert_eq!(bounds(Parameter::MeanX), (1e-6 - 0.5, 0.5 - 1e-6));
    }
}
