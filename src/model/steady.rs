//! The closed-form steady state X∞(z) = ½ tanh(C + (K/2) ln(1 − z)) (docs/model.md §5).

use super::{Model, Scalar};

/// X∞ at height z for a given constant C and drift strength K, in any [`Scalar`].
pub fn steady_x<D: Scalar>(c: D, k: D, z: f64) -> D {
    (c + k * 0.5 * (1.0 - z).ln()).tanh() * 0.5
}

/// Finds the C at which `mass(C) = 0`, for `mass` increasing in C with a sign change.
fn solve_constant(mass: impl Fn(f64) -> f64) -> f64 {
    // Expand a bracket until it holds the root: mass tends to ±½ Σ w as C → ±∞.
    let (mut lo, mut hi) = (-1.0, 1.0);
    while mass(lo) > 0.0 && lo > -1e6 {
        lo *= 2.0;
    }
    while mass(hi) < 0.0 && hi < 1e6 {
        hi *= 2.0;
    }
    let scale = mass(hi) - mass(lo);
    roots::find_root_brent(lo, hi, &mass, &mut Relative { scale }).expect(
        "the conserved mass is monotone in C, the bracket spans its root, and bisection converges in ~100 steps",
    )
}

/// Convergence to rounding, relative to C: with |K| up to ~10⁵, |C| reaches ~10⁴, where
/// an absolute tolerance of 1e-15 is below the spacing of doubles and is never met.
struct Relative {
    /// Range of the mass over the bracket.
    scale: f64,
}

impl roots::Convergency<f64> for Relative {
    fn is_root_found(&mut self, y: f64) -> bool {
        y.abs() <= 1e-16 * self.scale
    }
    fn is_converged(&mut self, x1: f64, x2: f64) -> bool {
        (x1 - x2).abs() <= 4.0 * f64::EPSILON * x1.abs().max(x2.abs()).max(1.0)
    }
    fn is_iteration_limit_reached(&mut self, iter: usize) -> bool {
        iter >= 1000
    }
}

/// C from the discrete conservation sum Σ W_i X∞(z_i) = X̄ Σ W_i, with cell weights W_i.
pub fn discrete_constant(k: f64, mean_x: f64, z: &[f64], weights: &[f64]) -> f64 {
    let total: f64 = weights.iter().sum();
    solve_constant(|c| z.iter().zip(weights).map(|(&z, &w)| w * steady_x(c, k, z)).sum::<f64>() - mean_x * total)
}

/// C from the continuous conservation integral over [z_b, z_t] with the model's weight.
pub fn continuous_constant(model: Model, k: f64, mean_x: f64, domain: [f64; 2]) -> f64 {
    let [zb, zt] = domain;
    let total = integrate(|z| model.weight(z), zb, zt, None);
    solve_constant(|c| {
        // Split at the interface, where X∞ changes sign, so each part is smooth and
        // double-exponential quadrature clusters its points at the sharp end.
        let z_star = if k != 0.0 { 1.0 - (-2.0 * c / k).exp() } else { f64::NAN };
        let f = |z: f64| model.weight(z) * steady_x(c, k, z);
        integrate(f, zb, zt, Some(z_star).filter(|s| *s > zb && *s < zt)) - mean_x * total
    })
}

fn integrate(f: impl Fn(f64) -> f64, a: f64, b: f64, split: Option<f64>) -> f64 {
    let part = |a, b| quadrature::double_exponential::integrate(&f, a, b, 1e-14).integral;
    match split {
        Some(s) => part(a, s) + part(s, b),
        None => part(a, b),
    }
}

/// The interface height z*, where X∞ changes sign, if it lies inside `domain`.
pub fn interface_height(c: f64, k: f64, domain: [f64; 2]) -> Option<f64> {
    Some(1.0 - (-2.0 * c / k).exp()).filter(|s| k != 0.0 && *s > domain[0] && *s < domain[1])
}

/// The steady profile at the points `z` for constant C.
pub fn steady_profile(c: f64, k: f64, z: &[f64]) -> Vec<f64> {
    z.iter().map(|&z| steady_x(c, k, z)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The check values of docs/model.md §5.
    #[test]
    fn check_values() {
        let c = continuous_constant(Model::Dry, -2.0, 0.0, [0.0, 1.0]);
        assert!((c - -0.8463499).abs() < 5e-8, "C = {c}");
        for (z, x) in [(0.005, -0.3432584), (0.495, -0.0808603), (0.895, 0.4434752)] {
            assert!((steady_x(c, -2.0, z) - x).abs() < 5e-8, "X∞({z}) = {}", steady_x(c, -2.0, z));
        }
    }

    #[test]
    fn discrete_constant_conserves_the_sum() {
        for (model, k, mean) in [(Model::Dry, -17.25, 0.0), (Model::Wet, 1.3, 0.2), (Model::Dry, -271.6, -0.1)] {
            let n = 400;
            let [zb, zt] = model.default_domain();
            let h = (zt - zb) / n as f64;
            let z: Vec<f64> = (0..n).map(|i| zb + (i as f64 + 0.5) * h).collect();
            let w: Vec<f64> = z.iter().map(|&z| h * model.weight(z)).collect();
            let c = discrete_constant(k, mean, &z, &w);
            let x = steady_profile(c, k, &z);
            let mass: f64 = x.iter().zip(&w).map(|(x, w)| x * w).sum::<f64>() / w.iter().sum::<f64>();
            assert!((mass - mean).abs() < 1e-14, "{model:?} K={k}: mean {mass}");
            // The discrete constant approaches the continuous one as the grid is refined.
            let cc = continuous_constant(model, k, mean, [zb, zt]);
            assert!((c - cc).abs() < 0.05 * (1.0 + cc.abs()), "{c} vs {cc}");
        }
    }

    /// Drift strengths of the stress grid's corners (10°, r_A/r_B = 2, m_A/m_B = 10) put the
    /// interface at |C| ~ 10⁴, where the root must still be found.
    #[test]
    fn extreme_drift_still_gives_a_conserving_constant() {
        for k in [-1.5e5, -3e4, 2e4] {
            let n = 5000;
            let z: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
            let w = vec![1.0 / n as f64; n];
            let c = discrete_constant(k, 0.0, &z, &w);
            let mass: f64 = steady_profile(c, k, &z).iter().zip(&w).map(|(x, w)| x * w).sum();
            assert!(mass.abs() <= 1e-14, "K = {k}: mean {mass}");
            let cc = continuous_constant(Model::Dry, k, 0.0, [0.0, 1.0]);
            assert!((c - cc).abs() < 1e-3 * cc.abs(), "K = {k}: {c} vs {cc}");
        }
    }

    #[test]
    fn no_drift_means_uniform() {
        let c = continuous_constant(Model::Wet, 0.0, 0.3, [0.1, 0.9]);
        assert!((steady_x(c, 0.0, 0.7) - 0.3).abs() < 1e-14);
    }
}
