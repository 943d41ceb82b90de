//! The velocity across the layer and the transport of each fraction (docs/model.md §9).

use super::{concentrations, Coefficients, Inputs, Physics, Scalar};
use serde::{Deserialize, Serialize};

impl Physics {
    /// V of docs/model.md §9: u' = u₀' + V [1 − (1 − z)^(3/2)] (1 − X δr), in units of √(g r_AB).
    pub fn velocity_factor(&self, co: &Coefficients) -> f64 {
        velocity_factor_of(&self.inputs(), co)
    }
}

/// V of [`Physics::velocity_factor`] in any [`Scalar`], from the inputs and the coefficients
/// they give (with dual numbers, V and its derivative along the seeded input).
pub fn velocity_factor_of<D: Scalar>(inputs: &Inputs<D>, co: &Coefficients<D>) -> D {
    let e = inputs.restitution;
    // f64::to_radians, spelled out for any scalar.
    let phi = inputs.slope_deg * (std::f64::consts::PI / 180.0);
    D::from(5.0 * std::f64::consts::PI.sqrt()) / (co.j * 6.0)
        * ((e + 1.0) * phi.cos() / (co.g * 2.0)).sqrt()
        * inputs.depth_ratio.powf(1.5)
        * phi.tan()
}

impl Physics {}

impl Physics {
    /// The largest |u'| anywhere in the layer, whatever its composition: |u₀'| + V (1 + |δr|/2)
    /// (X in [−½, ½], and 1 − (1 − z)^(3/2) in [0, 1]).
    pub fn fastest_velocity(&self, co: &Coefficients) -> f64 {
        self.slip_velocity.abs() + self.velocity_factor(co).abs() * (1.0 + 0.5 * self.delta_r().abs())
    }
}

/// The grain velocity u' at height z with composition x (docs/model.md §9): `u0` is u₀', `v`
/// is V of [`Physics::velocity_factor`] and `delta_r` is δr.
pub fn velocity(u0: f64, v: f64, delta_r: f64, z: f64, x: f64) -> f64 {
    u0 + v * (1.0 - (1.0 - z).powf(1.5)) * (1.0 - x * delta_r)
}

/// Transport per unit width of each fraction and the mean grain velocity of one profile, in
/// units of h √(g r_AB) and √(g r_AB) (docs/model.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transport {
    /// q_A = ∫ u' c_A dz.
    pub q_a: f64,
    /// q_B = ∫ u' c_B dz.
    pub q_b: f64,
    /// ū = ∫ u' c dz / ∫ c dz.
    pub mean_velocity: f64,
}

/// The transport of a cell-averaged profile `x` with velocities `u` at the centres, cell
/// `widths`, mixture concentration `conc` at the centres and r_A/r_B, by the midpoint rule
/// of the finite volumes.
pub fn transport(x: &[f64], u: &[f64], widths: &[f64], conc: &[f64], size_ratio: f64) -> Transport {
    let (mut q_a, mut q_b, mut mass) = (0.0, 0.0, 0.0);
    for (((&x, &u), &w), &c) in x.iter().zip(u).zip(widths).zip(conc) {
        let (ca, cb) = concentrations(x, c, size_ratio);
        q_a += w * u * ca;
        q_b += w * u * cb;
        mass += w * c;
    }
    Transport { q_a, q_b, mean_velocity: (q_a + q_b) / mass }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::tests::assert_sig;
    use crate::model::{continuous_constant, steady_profile, Model};

    /// V at the four slopes of docs/model.md §9.
    #[test]
    fn velocity_scale_check_values() {
        for (phi, v) in [(15.0, 0.546136), (20.0, 2.90332), (25.0, 11.1398), (30.0, 35.2551)] {
            let p = Physics { slope_deg: phi, ..Physics::default() };
            assert_sig(p.velocity_factor(&p.coefficients()), v, 6);
        }
    }

    /// q_A, q_B and ū at 25°, mixed and in the steady state of docs/model.md §9, on a fine
    /// uniform grid (the midpoint rule's error is far below the digits checked).
    #[test]
    fn transport_check_values() {
        let p = Physics::default();
        let co = p.coefficients();
        let v = p.velocity_factor(&co);
        let n = 20_000;
        let z: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
        let widths = vec![1.0 / n as f64; n];
        let conc = vec![co.c; n];
        let of = |x: &[f64]| {
            let u: Vec<f64> = z.iter().zip(x).map(|(&z, &x)| velocity(0.0, v, p.delta_r(), z, x)).collect();
            transport(x, &u, &widths, &conc, p.size_ratio)
        };
        let mixed = of(&vec![0.0; n]);
        assert_sig(mixed.q_a, 1.92234, 6);
        assert_sig(mixed.q_b, 1.44429, 6);
        assert_sig(mixed.mean_velocity, 6.68388, 6);
        let c = continuous_constant(|z| Model::Dry.weight(z), co.k, 0.0, [0.0, 1.0]).unwrap();
        assert_sig(c, -0.793346, 6);
        let sorted = of(&steady_profile(c, co.k, &z));
        assert_sig(sorted.q_a, 2.21933, 6);
        assert_sig(sorted.q_b, 1.10494, 6);
        assert_sig(sorted.mean_velocity, 6.59978, 6);
    }

    /// A slip velocity adds itself to every grain: ū grows by u₀', each q by u₀' ∫ c_i dz.
    #[test]
    fn slip_velocity_shifts_everything() {
        let (x, widths, conc) = ([0.1, -0.2, 0.3], [0.2, 0.5, 0.3], [0.5, 0.4, 0.3]);
        let z = [0.1, 0.45, 0.85];
        let at = |u0| {
            let u: Vec<f64> = z.iter().zip(&x).map(|(&z, &x)| velocity(u0, 3.0, 0.1, z, x)).collect();
            transport(&x, &u, &widths, &conc, 1.1)
        };
        let (a, b) = (at(0.0), at(2.0));
        assert!((b.mean_velocity - a.mean_velocity - 2.0).abs() < 1e-14);
        let mass_a: f64 = x.iter().zip(&widths).zip(&conc).map(|((&x, &w), &c)| w * concentrations(x, c, 1.1).0).sum();
        assert!((b.q_a - a.q_a - 2.0 * mass_a).abs() < 1e-14);
    }
}
