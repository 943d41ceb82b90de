//! The closed-form steady state X∞(z) = ½ tanh(C + (K/2) ln(1 − z)) (docs/model.md §5).

use super::Scalar;

/// X∞ at height z for a given constant C and drift strength K, in any [`Scalar`].
pub fn steady_x<D: Scalar>(c: D, k: D, z: f64) -> D {
    let a = c + k * 0.5 * (1.0 - z).ln();
    // A dual number's tanh goes through cosh, which overflows past |a| ≈ 710 and leaves the
    // derivative NaN (strong sorting at slow slopes gets there). Beyond |a| = 20 the form
    // sign(a)(1 − e)/(1 + e) with e = exp(−2|a|) gives the same double, ±1, with a finite
    // derivative; nearer 0 it would lose digits to the cancellation in 1 − e.
    if a.re().abs() > 20.0 {
        let sign = a.re().signum();
        let e = (a * (-2.0 * sign)).exp();
        (-e + 1.0) / (e + 1.0) * (0.5 * sign)
    } else {
        a.tanh() * 0.5
    }
}

/// The steady constant C could not be found: the conserved sum did not change sign over
/// any bracket tried, or the root finder did not converge (non-finite K or X̄).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("no steady constant C conserves X̄ = {mean_x} with K = {k:e}: {reason}")]
pub struct NoConstant {
    /// The drift strength.
    pub k: f64,
    /// The mean the steady state must keep.
    pub mean_x: f64,
    /// What went wrong.
    pub reason: &'static str,
}

/// Largest number of times the bracket is doubled beyond its first guess: enough to go
/// from 1 to the largest doubles.
const MAX_DOUBLINGS: u32 = 1100;

/// Finds the C at which `mass(C) = 0`, for `mass` increasing in C with a sign change.
///
/// The root lies near −(K/2) ln(1 − z*) for an interface z* in the domain, so `scale` =
/// 1 + (|K|/2)·max |ln(1 − z)| over the domain is where the bracket starts; it is doubled
/// until it holds the root (mass tends to ±½ Σ w as C → ±∞).
fn solve_constant(mass: impl Fn(f64) -> f64, scale: f64, k: f64, mean_x: f64) -> Result<f64, NoConstant> {
    let fail = |reason| NoConstant { k, mean_x, reason };
    if !scale.is_finite() {
        return Err(fail("the bracket for C is not finite"));
    }
    let (mut lo, mut hi) = (-scale, scale);
    let mut doublings = 0;
    while mass(lo) > 0.0 || mass(hi) < 0.0 {
        doublings += 1;
        (lo, hi) = (2.0 * lo, 2.0 * hi);
        if doublings > MAX_DOUBLINGS || !lo.is_finite() || !hi.is_finite() {
            return Err(fail("the conserved sum does not change sign for any finite C"));
        }
    }
    let scale = mass(hi) - mass(lo);
    if !scale.is_finite() {
        return Err(fail("the conserved sum is not finite"));
    }
    roots::find_root_brent(lo, hi, &mass, &mut Relative { scale }).map_err(|_| fail("Brent's method did not converge"))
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
pub fn discrete_constant(k: f64, mean_x: f64, z: &[f64], weights: &[f64]) -> Result<f64, NoConstant> {
    let total: f64 = weights.iter().sum();
    let scale = bracket_scale(k, z.iter().copied());
    solve_constant(
        |c| z.iter().zip(weights).map(|(&z, &w)| w * steady_x(c, k, z)).sum::<f64>() - mean_x * total,
        scale,
        k,
        mean_x,
    )
}

/// C from the continuous conservation integral ∫ ω X∞ dz = X̄ ∫ ω dz over [z_b, z_t], with ω
/// the weight of the conserved quantity ([`super::Physics::conserved_weight`]).
pub fn continuous_constant(
    weight: impl Fn(f64) -> f64,
    k: f64,
    mean_x: f64,
    domain: [f64; 2],
) -> Result<f64, NoConstant> {
    let [zb, zt] = domain;
    let total = integrate(&weight, zb, zt, None);
    // ln(1 − z) is unbounded at z_t = 1; the doubling in `solve_constant` then reaches the root
    // from the bracket of z_b.
    let scale = bracket_scale(k, [zb].into_iter().chain(Some(zt).filter(|&z| z < 1.0)));
    solve_constant(
        |c| {
            // Split at the interface, where X∞ changes sign, so each part is smooth and
            // double-exponential quadrature clusters its points at the sharp end.
            let z_star = if k != 0.0 { 1.0 - (-2.0 * c / k).exp() } else { f64::NAN };
            let f = |z: f64| weight(z) * steady_x(c, k, z);
            integrate(f, zb, zt, Some(z_star).filter(|s| *s > zb && *s < zt)) - mean_x * total
        },
        scale,
        k,
        mean_x,
    )
}

/// 1 + (|K|/2)·max |ln(1 − z)| over the points `z`: the size of C that puts the interface at
/// any of them.
fn bracket_scale(k: f64, z: impl IntoIterator<Item = f64>) -> f64 {
    1.0 + 0.5 * k.abs() * z.into_iter().fold(0.0f64, |m, z| m.max((1.0 - z).ln().abs()))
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

/// Largest rounding error of X∞ that a scene may carry (see [`steady_rounding`]): the
/// default rtol. Measured on the dry default grains at X̄ = 0.123 with 200 cells run to
/// τ = 10³/P at rtol 1e-8: max |X − X∞| levels off at 1e-7 down to 3° (where this bound is
/// 9e-8), and at 2.3e-7, 5.3e-6, 6.6e-4 and 0.1 at 2°, 1.5°, 1° and 0.5° (bound 3.5e-6,
/// 5e-5, 2e-3 and 1), the rounding of X∞ itself. The limit falls near 2.3° for these grains.
pub const MAX_STEADY_ROUNDING: f64 = 1e-6;

/// A bound on the rounding error of X∞ = ½ tanh(C + (K/2) ln(1 − z)) wherever it is not
/// saturated (|argument| ≤ 20, so |(K/2) ln(1 − z)| ≤ |C| + 20): ε|C| from C and the sum,
/// 2ε|(K/2) ln(1 − z)| from the logarithm and the product, ε|K|/2 from rounding 1 − z below
/// z = ½; halved by X = ½ tanh. At the interface |C| = (|K|/2)|ln(1 − z*)|, so this grows like
/// |K|: the interface, 4(1 − z*)/|K| thin, is blurred by rounding once |K| nears 1/ε.
pub fn steady_rounding(c: f64, k: f64) -> f64 {
    0.5 * f64::EPSILON * (3.0 * c.abs() + 0.5 * k.abs() + 40.0)
}

/// The steady profile at the points `z` for constant C.
pub fn steady_profile(c: f64, k: f64, z: &[f64]) -> Vec<f64> {
    z.iter().map(|&z| steady_x(c, k, z)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    /// Far from the interface the derivative is ½ sech²(a)·∂a, finite however large |a| is, and the
    /// value the double tanh gives.
    #[test]
    fn steady_x_has_finite_derivatives_far_from_the_interface() {
        use num_dual::Dual64;
        for (c, k, z) in [(0.0, -271.6, 0.9975), (0.0, 271.6, 0.9975), (3.0, -10.0, 0.5), (-0.2, -1.0, 0.3)] {
            let a: f64 = c + k * 0.5 * (1.0f64 - z).ln();
            let x = steady_x(Dual64::new(c, 1.0), Dual64::from(k), z);
            assert!((x.re - 0.5 * a.tanh()).abs() <= 1e-16, "a = {a}");
            let exact = 0.5 / a.cosh().powi(2);
            assert!(
                x.eps.is_finite() && (x.eps - exact).abs() <= 1e-12 * exact.max(1e-300),
                "a = {a}: {} against {exact}",
                x.eps
            );
        }
    }

    /// The check values of docs/model.md §5.
    #[test]
    fn check_values() {
        let c = continuous_constant(|z| Model::Dry.weight(z), -2.0, 0.0, [0.0, 1.0]).unwrap();
        assert!((c - -0.8463499).abs() < 5e-8, "C = {c}");
        for (z, x) in [(0.005, -0.3432584), (0.495, -0.0808603), (0.895, 0.4434752)] {
            assert!((steady_x(c, -2.0, z) - x).abs() < 5e-8, "X∞({z}) = {}", steady_x(c, -2.0, z));
        }
    }

    /// The far fields of docs/model.md §11 (e = 0.65, c_M = 0.586, α = 1, h/r_AB = 10,
    /// r_A/r_B = 1.1, m_A/m_B = 1, X̄ = 0): C from the velocity-weighted integral, with V, for
    /// four scenes, and X∞ at three heights at dry 25° without slip; the time version's C
    /// beside them, which the fast upper layers' weight moves.
    #[test]
    fn downstream_far_field_check_values() {
        use crate::model::{Evolution, Physics};
        let downstream = |model, slope_deg, slip_in_v: f64, domain| {
            let mut p = Physics { model, slope_deg, domain, evolution: Evolution::Downstream, ..Physics::default() };
            let co = p.coefficients();
            p.slip_velocity = slip_in_v * p.velocity_factor(&co);
            let c = continuous_constant(p.conserved_weight(&co), co.k, 0.0, p.domain()).unwrap();
            let time = Physics { evolution: Evolution::Time, ..p };
            let c_time = continuous_constant(time.conserved_weight(&co), co.k, 0.0, p.domain()).unwrap();
            (p.velocity_factor(&co), c, c_time, co.k)
        };
        for (model, slope, slip, domain, v, c, c_time) in [
            (Model::Dry, 25.0, 0.0, None, 11.1398, -1.163309, Some(-0.793346)),
            (Model::Dry, 25.0, 1.0, None, 11.1398, -0.929548, Some(-0.793346)),
            (Model::Wet, 25.0, 0.0, Some([0.1, 0.9]), 11.1398, -0.686333, None),
            (Model::Dry, 20.0, 0.0, None, 2.90332, -9.756726, Some(-6.027269)),
        ] {
            let (got_v, got_c, got_c_time, _) = downstream(model, slope, slip, domain);
            assert!((got_v / v - 1.0).abs() < 5e-6, "{model:?} {slope}°: V = {got_v}");
            assert!((got_c - c).abs() < 5e-7, "{model:?} {slope}°, u_s' = {slip} V: C = {got_c}, expected {c}");
            if let Some(c_time) = c_time {
                assert!((got_c_time - c_time).abs() < 5e-7, "{model:?} {slope}°: time C = {got_c_time}");
            }
        }
        let (_, c, _, k) = downstream(Model::Dry, 25.0, 0.0, None);
        for (z, x) in [(0.005, -0.4103012), (0.495, -0.2425159), (0.895, 0.3646940)] {
            assert!((steady_x(c, k, z) - x).abs() < 5e-7, "X∞({z}) = {}", steady_x(c, k, z));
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
            let c = discrete_constant(k, mean, &z, &w).unwrap();
            let x = steady_profile(c, k, &z);
            let mass: f64 = x.iter().zip(&w).map(|(x, w)| x * w).sum::<f64>() / w.iter().sum::<f64>();
            assert!((mass - mean).abs() < 1e-14, "{model:?} K={k}: mean {mass}");
            // The discrete constant approaches the continuous one as the grid is refined.
            let cc = continuous_constant(|z| model.weight(z), k, mean, [zb, zt]).unwrap();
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
            let c = discrete_constant(k, 0.0, &z, &w).unwrap();
            let mass: f64 = steady_profile(c, k, &z).iter().zip(&w).map(|(x, w)| x * w).sum();
            assert!(mass.abs() <= 1e-14, "K = {k}: mean {mass}");
            let cc = continuous_constant(|z| Model::Dry.weight(z), k, 0.0, [0.0, 1.0]).unwrap();
            assert!((c - cc).abs() < 1e-3 * cc.abs(), "K = {k}: {c} vs {cc}");
        }
    }

    /// Below 10° |C| outgrows any fixed bracket (2·10⁶ at 5°, 2·10⁸ at 3° for the default
    /// grains): it is found, it conserves to the rounding of X∞ in the one cell that holds the
    /// interface, and it puts the interface where a saturated profile has it, z* = ½ ∓ X̄.
    #[test]
    fn slow_slope_drifts_give_their_constants() {
        let (n, mean) = (200, 0.123);
        let z: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
        let w = vec![1.0 / n as f64; n];
        // K at 5° and 3°, near the 2.3° limit of MAX_STEADY_ROUNDING, and a positive one.
        for k in [-6.678e6, -6.724e8, -4e9, 3e9] {
            let c = discrete_constant(k, mean, &z, &w).unwrap();
            let mass: f64 = steady_profile(c, k, &z).iter().zip(&w).map(|(x, w)| x * w).sum();
            let z_star = if k < 0.0 { 0.5 - mean } else { 0.5 + mean };
            let rounding = steady_rounding(c, k);
            assert!(
                (mass - mean).abs() <= 2.0 * rounding / n as f64 + 1e-15,
                "K = {k}: mean {mass}, rounding {rounding:e}"
            );
            let cc = continuous_constant(|z| Model::Dry.weight(z), k, mean, [0.0, 1.0]).unwrap();
            let interface = interface_height(cc, k, [0.0, 1.0]).unwrap();
            assert!((interface - z_star).abs() < 1e-6, "K = {k}: z* = {interface}");
        }
    }

    #[test]
    fn non_finite_drift_is_an_error_not_a_panic() {
        let z = [0.25, 0.75];
        assert!(discrete_constant(f64::NAN, 0.0, &z, &[0.5, 0.5]).is_err());
        assert!(continuous_constant(|z| Model::Dry.weight(z), f64::INFINITY, 0.0, [0.0, 1.0]).is_err());
        assert!(continuous_constant(|z| Model::Wet.weight(z), -1e300, 0.1, [0.1, 0.9]).is_ok_and(|c| c.is_finite()));
    }

    #[test]
    fn no_drift_means_uniform() {
        let c = continuous_constant(|z| Model::Wet.weight(z), 0.0, 0.3, [0.1, 0.9]).unwrap();
        assert!((steady_x(c, 0.0, 0.7) - 0.3).abs() < 1e-14);
    }
}
