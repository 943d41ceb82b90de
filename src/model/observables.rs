//! Concentrations, centroids and sorting progress (docs/model.md §4).

use super::Scalar;
use serde::{Deserialize, Serialize};

/// c_A and c_B at one point, from X, the local concentration c(z) and r_A/r_B
/// (docs/model.md §4, with the sign of the source's Eq. 14a corrected); in any [`Scalar`].
pub fn concentrations<D: Scalar>(x: D, c: D, size_ratio: D) -> (D, D) {
    let a = x * 2.0 + 1.0;
    let b = (D::from(1.0) - x * 2.0) * size_ratio.powi(-3);
    let c_a = c * a / (a + b);
    (c_a, c - c_a)
}

/// Centroids z_A and z_B of the two fractions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Centroids<T = f64> {
    /// ∫ z c_A dz / ∫ c_A dz.
    pub z_a: T,
    /// ∫ z c_B dz / ∫ c_B dz.
    pub z_b: T,
}

/// Centroids of a cell-averaged profile: `z` are cell centres, `widths` cell widths and
/// `conc` the mixture concentration at the centres; in any [`Scalar`], so that dual numbers
/// carry derivatives through X, c and the size ratio.
pub fn centroids<D: Scalar>(x: &[D], z: &[f64], widths: &[f64], conc: &[D], size_ratio: D) -> Centroids<D> {
    let zero = D::from(0.0);
    let (mut ma, mut mb, mut za, mut zb) = (zero, zero, zero, zero);
    for i in 0..x.len() {
        let (ca, cb) = concentrations(x[i], conc[i], size_ratio);
        ma += ca * widths[i];
        mb += cb * widths[i];
        za += ca * widths[i] * z[i];
        zb += cb * widths[i] * z[i];
    }
    Centroids { z_a: za / ma, z_b: zb / mb }
}

/// Interface width: the height over which a profile X(z) at increasing points `z` rises
/// (or falls) from 10 % to 90 % of its range, by linear interpolation. For the saturated
/// steady state of docs/model.md §5 it is 2 atanh(0.8)·2(1 − z*)/|K| ≈ 4.4(1 − z*)/|K|; for weak
/// sorting it spans most of the layer. `None` for a flat profile.
pub fn interface_width(x: &[f64], z: &[f64]) -> Option<f64> {
    let (first, last) = (*x.first()?, *x.last()?);
    let sign = if last >= first { 1.0 } else { -1.0 };
    let (lo, hi) = x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(sign * v), b.max(sign * v)));
    if hi <= lo {
        return None;
    }
    let crossing = |level: f64| {
        let i = x.iter().position(|&v| sign * v >= level)?;
        if i == 0 {
            return Some(z[0]);
        }
        let (a, b) = (sign * x[i - 1], sign * x[i]);
        Some(z[i - 1] + (z[i] - z[i - 1]) * (level - a) / (b - a))
    };
    Some(crossing(lo + 0.9 * (hi - lo))? - crossing(lo + 0.1 * (hi - lo))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concentrations_split_the_mixture() {
        // Equal numbers of equal spheres share c equally; pure A or pure B take all of it.
        assert_eq!(concentrations(0.0, 0.5, 1.0), (0.25, 0.25));
        assert_eq!(concentrations(0.5, 0.5, 1.1), (0.5, 0.0));
        assert_eq!(concentrations(-0.5, 0.5, 1.1), (0.0, 0.5));
        // Larger A grains take more volume at equal numbers: ratio of volumes r³.
        let (ca, cb) = concentrations(0.0, 1.0, 1.1);
        assert!((ca / cb - 1.1f64.powi(3)).abs() < 1e-14);
    }

    #[test]
    fn uniform_mixture_has_centroids_at_the_middle() {
        let n = 10;
        let z: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
        let h = vec![0.1; n];
        let c = vec![0.5f64; n];
        let cen = centroids(&vec![0.0; n], &z, &h, &c, 1.3);
        assert!((cen.z_a - 0.5).abs() < 1e-14 && (cen.z_b - 0.5).abs() < 1e-14);
    }

    #[test]
    fn interface_width_of_the_steady_profile_is_its_closed_form() {
        // X∞ = ½ tanh(C + (K/2) ln(1 − z)) reaches X at z = 1 − exp(2(atanh(2X) − C)/K).
        for (k, c) in [(-17.0, -5.0), (1.5, 0.3), (-0.27, 0.4)] {
            let z: Vec<f64> = (0..20001).map(|i| i as f64 / 20000.0 * 0.99).collect();
            let x: Vec<f64> = z.iter().map(|&z| 0.5 * (c + 0.5 * k * (1.0 - z).ln()).tanh()).collect();
            let (lo, hi) =
                (x.iter().copied().fold(f64::INFINITY, f64::min), x.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            let at = |v: f64| 1.0 - (2.0 * ((2.0 * v).atanh() - c) / k).exp();
            let expected = (at(lo + 0.9 * (hi - lo)) - at(lo + 0.1 * (hi - lo))).abs();
            let w = interface_width(&x, &z).unwrap();
            assert!((w - expected).abs() < 1e-5, "K = {k}: {w} vs {expected}");
        }
        assert_eq!(interface_width(&[0.1; 5], &[0.0, 0.1, 0.2, 0.3, 0.4]), None);
    }
}
