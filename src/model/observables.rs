//! Concentrations, centroids and sorting progress (MODEL.md §4).

use serde::{Deserialize, Serialize};

/// c_A and c_B at one point, from X, the local concentration c(z) and r_A/r_B
/// (MODEL.md §4, with the sign of the source's Eq. 14a corrected).
pub fn concentrations(x: f64, c: f64, size_ratio: f64) -> (f64, f64) {
    let a = 1.0 + 2.0 * x;
    let b = (1.0 - 2.0 * x) * size_ratio.powi(-3);
    let c_a = c * a / (a + b);
    (c_a, c - c_a)
}

/// Centroids z_A and z_B of the two fractions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Centroids {
    /// ∫ z c_A dz / ∫ c_A dz.
    pub z_a: f64,
    /// ∫ z c_B dz / ∫ c_B dz.
    pub z_b: f64,
}

/// Centroids of a cell-averaged profile: `z` are cell centres, `widths` cell widths and
/// `conc` the mixture concentration at the centres.
pub fn centroids(x: &[f64], z: &[f64], widths: &[f64], conc: &[f64], size_ratio: f64) -> Centroids {
    let (mut ma, mut mb, mut za, mut zb) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..x.len() {
        let (ca, cb) = concentrations(x[i], conc[i], size_ratio);
        ma += widths[i] * ca;
        mb += widths[i] * cb;
        za += widths[i] * ca * z[i];
        zb += widths[i] * cb * z[i];
    }
    Centroids { z_a: za / ma, z_b: zb / mb }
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
        let c = vec![0.5; n];
        let cen = centroids(&vec![0.0; n], &z, &h, &c, 1.3);
        assert!((cen.z_a - 0.5).abs() < 1e-14 && (cen.z_b - 0.5).abs() < 1e-14);
    }
}
