//! Grains in physical units (docs/model.md §10): diameters, densities, the layer depth and
//! gravity, from which the dimensionless ratios of §1 follow, and the scales back to metres
//! and seconds.

use serde::{Deserialize, Serialize};

/// The `[grains]` table of a scene: the two kinds of grain and the layer in SI units. Every
/// field but `gravity` is required when the table is given. It replaces the scene keys
/// `size_ratio`, `mass_ratio` and `depth_ratio` (docs/model.md §10). Each field lies in
/// [10⁻⁵⁰, 10⁵⁰] in its unit (`scene::GRAIN_RANGE`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grains {
    /// Diameter d_A of the A grains, m.
    pub diameter_a: f64,
    /// Diameter d_B of the B grains, m.
    pub diameter_b: f64,
    /// Solid density ρ_A of the A grains, kg/m³ (not reduced by buoyancy, in the wet model too).
    pub density_a: f64,
    /// Solid density ρ_B of the B grains, kg/m³.
    pub density_b: f64,
    /// Thickness h of the collisional layer, m.
    pub depth: f64,
    /// Acceleration of gravity g, m/s². Default 9.81.
    #[serde(default = "standard_gravity")]
    pub gravity: f64,
}

/// The dimensionless ratios that `[grains]` gives ([`Grains::ratios`]), under their scene keys:
/// a run's summary reports them beside its scene, which leaves them out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ratios {
    /// r_A/r_B = d_A/d_B.
    pub size_ratio: f64,
    /// m_A/m_B = ρ_A d_A³/(ρ_B d_B³).
    pub mass_ratio: f64,
    /// h/r_AB = 2h/(d_A + d_B).
    pub depth_ratio: f64,
}

fn standard_gravity() -> f64 {
    9.81
}

impl Grains {
    /// r_AB = r_A + r_B = (d_A + d_B)/2, m.
    pub fn r_ab(&self) -> f64 {
        0.5 * (self.diameter_a + self.diameter_b)
    }

    /// r_A/r_B = d_A/d_B.
    pub fn size_ratio(&self) -> f64 {
        self.diameter_a / self.diameter_b
    }

    /// m_A/m_B = ρ_A d_A³/(ρ_B d_B³).
    pub fn mass_ratio(&self) -> f64 {
        self.density_a / self.density_b * self.size_ratio().powi(3)
    }

    /// h/r_AB = 2h/(d_A + d_B).
    pub fn depth_ratio(&self) -> f64 {
        self.depth / self.r_ab()
    }

    /// The time unit √(r_AB/g), s: t = τ·this.
    pub fn time_scale(&self) -> f64 {
        (self.r_ab() / self.gravity).sqrt()
    }

    /// The velocity unit √(g r_AB), m/s: u = u'·this.
    pub fn velocity_scale(&self) -> f64 {
        (self.gravity * self.r_ab()).sqrt()
    }

    /// The unit of transport per unit width, h √(g r_AB), m²/s: q = q'·this.
    pub fn transport_scale(&self) -> f64 {
        self.depth * self.velocity_scale()
    }

    /// The three ratios of docs/model.md §1 that the grains give.
    pub fn ratios(&self) -> Ratios {
        Ratios { size_ratio: self.size_ratio(), mass_ratio: self.mass_ratio(), depth_ratio: self.depth_ratio() }
    }

    /// The grains with `diameter_a` set so that d_A/d_B is `size_ratio`, d_B kept.
    pub fn with_size_ratio(self, size_ratio: f64) -> Grains {
        Grains { diameter_a: size_ratio * self.diameter_b, ..self }
    }

    /// The grains with `density_a` set so that m_A/m_B is `mass_ratio`, the diameters kept.
    pub fn with_mass_ratio(self, mass_ratio: f64) -> Grains {
        Grains { density_a: mass_ratio * self.density_b / self.size_ratio().powi(3), ..self }
    }

    /// The grains with `depth` set so that h/r_AB is `depth_ratio`, the diameters kept.
    pub fn with_depth_ratio(self, depth_ratio: f64) -> Grains {
        Grains { depth: depth_ratio * self.r_ab(), ..self }
    }
}

#[cfg(test)]
mod tests {
    use crate::model::tests::assert_sig;

    /// The check of docs/model.md §10.
    #[test]
    fn check_values() {
        let g = crate::model::tests::check_grains();
        assert_sig(g.size_ratio(), 1.2, 12);
        assert_sig(g.mass_ratio(), 1.83168, 6);
        assert_sig(g.depth_ratio(), 10.0, 12);
        assert_sig(g.time_scale(), 0.0236781, 6);
        assert_sig(g.velocity_scale(), 0.232282, 6);
        // The inverse setters give back the ratio asked for.
        assert_sig(g.with_size_ratio(1.1).size_ratio(), 1.1, 14);
        assert_sig(g.with_mass_ratio(2.5).mass_ratio(), 2.5, 14);
        assert_sig(g.with_depth_ratio(7.0).depth_ratio(), 7.0, 14);
    }
}
