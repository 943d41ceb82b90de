//! Concentrations, centroids and sorting progress (docs/model.md §4).

use super::Scalar;
use serde::{Deserialize, Serialize};

/// c_A and c_B at one point, from X, the local concentration c(z) and r_A/r_B
/// (docs/model.md §4, with the sign of the source's Eq. 14a corrected); in any [`Scalar`]. c_B = c − c_A
/// is computed as c (1 − 2X)(r_B/r_A)³ / [(1 + 2X) + (1 − 2X)(r_B/r_A)³], the same number without the
/// cancellation that leaves nothing of it once r_A/r_B ≳ 10⁵.
pub fn concentrations<D: Scalar>(x: D, c: D, size_ratio: D) -> (D, D) {
    let a = x * 2.0 + 1.0;
    let b = (D::from(1.0) - x * 2.0) * size_ratio.powi(-3);
    (c * a / (a + b), c * b / (a + b))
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
/// carry derivatives through X, c and the size ratio. A fraction with no mass (possible only
/// past the bounds of X, or with slices of unequal lengths) has no centroid: NaN.
pub fn centroids<D: Scalar>(x: &[D], z: &[f64], widths: &[f64], conc: &[D], size_ratio: D) -> Centroids<D> {
    let zero = D::from(0.0);
    let (mut ma, mut mb, mut za, mut zb) = (zero, zero, zero, zero);
    for (((&x, &z), &w), &c) in x.iter().zip(z).zip(widths).zip(conc) {
        let (ca, cb) = concentrations(x, c, size_ratio);
        ma += ca * w;
        mb += cb * w;
        za += ca * w * z;
        zb += cb * w * z;
    }
    let centroid = |moment: D, mass: D| if mass.re() > 0.0 { moment / mass } else { D::from(f64::NAN) };
    Centroids { z_a: centroid(za, ma), z_b: centroid(zb, mb) }
}

/// Interface width: the height over which a profile X(z) at increasing points `z` goes from
/// X = −0.4 to X = 0.4 (or back), 10 % and 90 % of the way between the saturation values ±½,
/// by linear interpolation. For the saturated steady state of docs/model.md §5 it is
/// 2 atanh(0.8)·2(1 − z*)/|K| ≈ 4.4(1 − z*)/|K|. `None` when the profile does not reach both
/// levels: weak sorting has no interface to measure, and the 10–90 % of its own range would
/// span most of the layer and fall again as sorting weakens further.
pub fn interface_width(x: &[f64], z: &[f64]) -> Option<f64> {
    let (first, last) = (*x.first()?, *x.last()?);
    let sign = if last >= first { 1.0 } else { -1.0 };
    let crossing = |level: f64| {
        let i = x.iter().position(|&v| sign * v >= level)?;
        let (&zi, &xi) = (z.get(i)?, x.get(i)?);
        // The profile starts past the level: no crossing to place.
        let before = i.checked_sub(1)?;
        let (a, b, z0) = (sign * x.get(before)?, sign * xi, *z.get(before)?);
        Some(z0 + (zi - z0) * (level - a) / (b - a))
    };
    Some(crossing(0.4)? - crossing(-0.4)?)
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

    /// The smaller fraction keeps its volume (r_B/r_A)³ of the larger's at any size ratio: as
    /// c − c_A it rounded to nothing from r_A/r_B ≈ 10⁵, and its centroid was NaN.
    #[test]
    fn a_tiny_fraction_keeps_its_concentration_and_centroid() {
        for r in [1e3, 1e6, 1e15, 1e-6] {
            let (ca, cb): (f64, f64) = concentrations(0.1, 0.5, r);
            let expected = (1.0 - 0.2) / (1.0 + 0.2) / (r * r * r);
            assert!((cb / ca / expected - 1.0).abs() < 1e-14, "r = {r}: c_B/c_A = {}", cb / ca);
            assert!(((ca + cb) / 0.5 - 1.0).abs() < 1e-15);
        }
        let z = [0.25, 0.75];
        let cen = centroids(&[-0.2f64, 0.2], &z, &[0.5, 0.5], &[0.5, 0.5], 1e6);
        // A fills nearly all the volume, so c_B ∝ c (1 − 2X)/(1 + 2X) (r_B/r_A)³ to 10⁻¹⁸.
        let (lower, upper) = (1.4 / 0.6, 0.6 / 1.4);
        assert!((cen.z_b - (0.25 * lower + 0.75 * upper) / (lower + upper)).abs() < 1e-14, "{cen:?}");
        // With no A grains anywhere, A has no centroid.
        assert!(centroids(&[-0.5f64, -0.5], &z, &[0.5, 0.5], &[0.5, 0.5], 1.1).z_a.is_nan());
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
        let z: Vec<f64> = (0..20001).map(|i| i as f64 / 20000.0 * 0.99).collect();
        let steady =
            |k: f64, c: f64| z.iter().map(|&z| 0.5 * (c + 0.5 * k * (1.0 - z).ln()).tanh()).collect::<Vec<_>>();
        for (k, c) in [(-17.0, -5.0), (5.0, 2.0), (-30.0, -10.0)] {
            let at = |v: f64| 1.0 - (2.0 * ((2.0 * v).atanh() - c) / k).exp();
            let expected = (at(0.4) - at(-0.4)).abs();
            let w = interface_width(&steady(k, c), &z).unwrap();
            assert!((w - expected).abs() < 1e-5, "K = {k}: {w} vs {expected}");
            // The closed form of the docs, 2 atanh(0.8)·2(1 − z*)/|K| with z* = 1 − exp(−2C/K), to first order.
            let z_star = 1.0 - (-2.0 * c / k).exp();
            let approx = 4.0 * 0.8f64.atanh() * (1.0 - z_star) / k.abs();
            assert!((w / approx - 1.0).abs() < 0.25, "K = {k}: {w} vs ≈ {approx}");
        }
        // Weak sorting (K = −0.27 at 30°) never reaches ±0.4: no interface, whatever its range.
        assert_eq!(interface_width(&steady(-0.27, 0.4), &z), None);
        assert_eq!(interface_width(&[0.1; 5], &[0.0, 0.1, 0.2, 0.3, 0.4]), None);
        // A falling profile has the same width as its mirror image.
        let x = steady(-17.0, -5.0);
        let mirrored: Vec<f64> = x.iter().map(|v| -v).collect();
        assert_eq!(interface_width(&mirrored, &z), interface_width(&x, &z));
    }
}
