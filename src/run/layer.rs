//! The sorting layer on its grid at run time: the finite-volume operator with what the
//! observables need, computed once when a scene is prepared.

use crate::discretise::{FiniteVolume, Grid};
use crate::model::{centroids, discrete_constant, steady_profile, transport, velocity, Centroids, Coefficients};
use crate::model::{Physics, Transport};
use crate::scene::SceneError;
use crate::solver::{self, Quadrature, RhsError, System as _};

/// u' = u₀' + V [1 − (1 − z)^(3/2)] (1 − X δr) on a grid: u₀' and, per cell, V [1 − (1 − z)^(3/2)].
pub(crate) struct Velocity {
    slip: f64,
    delta_r: f64,
    /// V [1 − (1 − z)^(3/2)] at each cell centre.
    pub shear: Vec<f64>,
}

impl Velocity {
    pub fn new(p: &Physics, coefficients: &Coefficients, z: &[f64]) -> Velocity {
        let v = p.velocity_factor(coefficients);
        Velocity {
            slip: p.slip_velocity,
            delta_r: p.delta_r(),
            shear: z.iter().map(|&z| velocity(0.0, v, 0.0, z, 0.0)).collect(),
        }
    }

    /// u' in a cell of shear part `shear` where X is `x`.
    pub fn of(&self, x: f64, shear: f64) -> f64 {
        self.slip + shear * (1.0 - x * self.delta_r)
    }

    pub fn at(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.shear).map(|(&x, &s)| self.of(x, s)).collect()
    }
}

/// The sorting layer on its grid: the operator, and what the observables, progress and the
/// steady state need there, computed once.
pub(crate) struct Layer {
    pub op: FiniteVolume,
    pub velocity: Velocity,
    /// Per cell, w c V [1 − (1 − z)^(3/2)] / Σ w c: ū(X) is a dot product with these (see
    /// [`Layer::mean_velocity`]).
    mean_velocity_weights: Vec<f64>,
    pub concentration: Vec<f64>,
    size_ratio: f64,
    /// Per cell, W c and W c z with W the width: what [`Layer::z_a`] sums.
    z_a_weights: Vec<[f64; 2]>,
    /// The discrete steady state X∞ at the centres (docs/model.md §5, C from the discrete sum).
    pub steady: Vec<f64>,
    /// Its constant C.
    pub steady_constant: f64,
    z_a0: f64,
    z_a_inf: f64,
}

impl Layer {
    /// The operator of `physics` (resolved: with the ratios of its grains) on `grid`, and its
    /// discrete steady state.
    pub fn new(physics: &Physics, coefficients: &Coefficients, grid: Grid) -> Result<Layer, SceneError> {
        let op = FiniteVolume::new(physics, coefficients, grid);
        let z = op.grid().centres();
        let concentration: Vec<f64> = z.iter().map(|&z| physics.concentration(coefficients.c, z)).collect();
        let c_inf = steady_constant(&op, coefficients.k, physics.mean_x)?;
        let steady = steady_profile(c_inf, coefficients.k, z);
        let velocity = Velocity::new(physics, coefficients, z);
        let mass: f64 = op.grid().widths().iter().zip(&concentration).map(|(w, c)| w * c).sum();
        let mean_velocity_weights =
            op.grid().widths().iter().zip(&concentration).zip(&velocity.shear).map(|((w, c), s)| w * c * s / mass);
        let z_a_weights = op.grid().widths().iter().zip(&concentration).zip(z).map(|((w, c), z)| [w * c, w * c * z]);
        let mut layer = Layer {
            z_a_weights: z_a_weights.collect(),
            mean_velocity_weights: mean_velocity_weights.collect(),
            velocity,
            concentration,
            size_ratio: physics.size_ratio,
            z_a0: 0.0,
            z_a_inf: 0.0,
            steady,
            steady_constant: c_inf,
            op,
        };
        layer.z_a0 = layer.centroids(&layer.op.initial_state()).z_a;
        layer.z_a_inf = layer.centroids(&layer.steady).z_a;
        Ok(layer)
    }

    /// Whether the steady state moves z_A, so that progress is defined (K ≠ 0).
    pub fn sorts(&self) -> bool {
        self.progress(self.z_a0).is_some()
    }

    /// The cells where 0.05 < X∞ + ½ < 0.95: the resolution of the sorted interface.
    pub fn interface_cells(&self) -> usize {
        super::prepared::across_interface(&self.steady)
    }

    /// Whether the steady state has an interface between two sorted parts to resolve.
    pub fn saturated(&self) -> bool {
        let x = super::prepared::INTERFACE_X;
        self.steady.iter().any(|&v| v < -x) && self.steady.iter().any(|&v| v > x)
    }

    pub fn centroids(&self, x: &[f64]) -> Centroids {
        let g = self.op.grid();
        centroids(x, g.centres(), g.widths(), &self.concentration, self.size_ratio)
    }

    /// z_A of [`Layer::centroids`] (to rounding) in a pass that vectorises, as the progress
    /// events need it at every root check: with a = 1 + 2X and b = (1 − 2X)(r_B/r_A)³,
    /// c_A = c a/(a + b), so z_A = Σ W c z a/(a + b) / Σ W c a/(a + b), in [`LANES`] running
    /// sums. No form without a division per cell is exact unless r_A = r_B.
    pub fn z_a(&self, x: &[f64]) -> f64 {
        let s = self.size_ratio.powi(-3);
        let lanes = solver::lane_fold(x, &self.z_a_weights, [0.0; 2], |[mass, moment], x, [wc, wcz]| {
            let a = x * 2.0 + 1.0;
            let share = a / (a + (1.0 - x * 2.0) * s);
            [mass + wc * share, moment + wcz * share]
        });
        let (mass, moment) = lanes.iter().fold((0.0, 0.0), |(m, z), [a, b]| (m + a, z + b));
        if mass > 0.0 {
            moment / mass
        } else {
            f64::NAN
        }
    }

    pub fn transport(&self, x: &[f64]) -> Transport {
        transport(x, &self.velocity.at(x), self.op.grid().widths(), &self.concentration, self.size_ratio)
    }

    /// ū = Σ w u (c_A + c_B) / Σ w c of [`Layer::transport`] in one pass and without the
    /// split into fractions, since c_A + c_B = c: u₀' + Σ m (1 − X δr) with m the
    /// `mean_velocity_weights`. It is the distance quadrature's integrand, at every step.
    pub fn mean_velocity(&self, x: &[f64]) -> f64 {
        let v = &self.velocity;
        v.slip + x.iter().zip(&self.mean_velocity_weights).map(|(&x, &m)| m * (1.0 - x * v.delta_r)).sum::<f64>()
    }

    /// p(τ), or `None` when the steady state does not move z_A (K = 0).
    pub fn progress(&self, z_a: f64) -> Option<f64> {
        let span = self.z_a_inf - self.z_a0;
        (span.abs() > 1e-12).then(|| (z_a - self.z_a0) / span)
    }

    /// max |X − X∞|, a NaN entry skipped as `f64::max` skips it, in lanes that vectorise.
    pub fn distance_to_steady(&self, x: &[f64]) -> f64 {
        let lanes = solver::lane_fold(x, &self.steady, 0.0f64, |m, a, b| {
            let d = (a - b).abs();
            if d > m {
                d
            } else {
                m
            }
        });
        lanes.iter().fold(0.0, |m, &d| m.max(d))
    }
}

/// The distance travelled, x' = ∫ ū dτ (docs/model.md §9), as the solver's one quadrature:
/// to the solver's accuracy, where a sum over outputs would be only as good as their spacing.
impl Quadrature for Layer {
    fn count(&self) -> usize {
        1
    }
    fn integrand(&self, _t: f64, y: &[f64], q: &mut [f64]) -> Result<(), RhsError> {
        q[0] = self.mean_velocity(y);
        // An iterate far outside [−½, ½] can make ū non-finite: a smaller step is tried.
        if q[0].is_finite() {
            Ok(())
        } else {
            Err(RhsError::NonFinite)
        }
    }
}

/// C of the discrete steady state on `op`'s grid (docs/model.md §5, from the discrete sum).
pub(crate) fn steady_constant(op: &FiniteVolume, k: f64, mean_x: f64) -> Result<f64, SceneError> {
    discrete_constant(k, mean_x, op.grid().centres(), op.weights())
        .map_err(|e| SceneError::not_computable(e.to_string(), "the grid and the fields of K"))
}
