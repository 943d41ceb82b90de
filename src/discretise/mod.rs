//! Conservative finite volumes with the exponentially fitted flux of docs/model.md §8.
//!
//! The state is X at the cell centres. With ζ = 2X, Φ(z) = −(K/2) ln(1 − z) and
//! Δ = Φ_{i+1} − Φ_i, the upward flux through the face between cells i and i+1 is
//!
//! F = −A [(ζ_{i+1} − ζ_i) + tanh Δ (1 − ζ_i ζ_{i+1})],  A = (2 w D / (z_{i+1} − z_i))_face · Δ / tanh Δ,
//!
//! and W_i dX_i/dτ = F_{i−½} − F_{i+½} with W_i = ∫_cell w dz. A and tanh Δ depend only on
//! the grid, so they are computed once. The flux vanishes on ½ tanh(C − Φ_i) exactly
//! (well-balanced), is monotone (so [−½, ½] is invariant) and bilinear in its two
//! neighbours (so the tridiagonal Jacobian is exact).

mod grid;

pub use grid::{Grid, MIN_CELL_WIDTH};

use crate::model::{Coefficients, Physics, Scalar};
use crate::solver::{lane_fold, BandSink, Projection, RhsError, System};
use num_dual::Dual64;

/// Largest drift of the weighted mean of X from X̄ that the projection leaves alone: 10³ times
/// what rounding gives (~10⁻¹⁶), and 10³ times below the 10⁻¹⁰ a run is held to.
pub const MEAN_SLACK: f64 = 1e-13;

/// How many cells on either side of an overshoot [`FiniteVolume::project_bounds`] looks for
/// room in before it shares the rest over the layer: a sorting front, where overshoots
/// occur, is a few cells thick, and the limit keeps a projection of a layer nearly full of
/// one grain, overshooting everywhere, to O(`LOCAL_REACH` · N).
pub const LOCAL_REACH: usize = 32;

/// The semi-discrete sorting equation on a grid.
#[derive(Debug, Clone)]
pub struct FiniteVolume {
    grid: Grid,
    /// W_i = ∫_cell w dz.
    weights: Vec<f64>,
    /// 1/W_i.
    inv_weights: Vec<f64>,
    /// Per interior face: 2A (`face_2a`) and A·tanh Δ (`face_a_tanh`), so that
    /// F = −2A(X_R − X_L) − A tanh Δ (1 − 4 X_L X_R).
    face_2a: Vec<f64>,
    face_a_tanh: Vec<f64>,
    mean_x: f64,
    /// Σ W_i.
    weight_sum: f64,
}

impl FiniteVolume {
    /// Builds the operator for the given physics on a grid.
    pub fn new(physics: &Physics, coefficients: &Coefficients, grid: Grid) -> Self {
        // The rate of each cell's X is divided by the carrier at its centre: 1 in time, u₀'(z)
        // downstream (docs/model.md §11).
        let weight = physics.conserved_weight(coefficients);
        let weights: Vec<f64> = grid.widths().iter().zip(grid.centres()).map(|(w, &z)| w * weight(z)).collect();
        let (face_2a, face_a_tanh) =
            face_coefficients(physics, &grid, coefficients.k, coefficients.p).into_iter().unzip();
        FiniteVolume {
            inv_weights: weights.iter().map(|w| w.recip()).collect(),
            weight_sum: weights.iter().sum(),
            weights,
            grid,
            face_2a,
            face_a_tanh,
            mean_x: physics.mean_x,
        }
    }

    /// The operator on the same grid whose face coefficients are the derivatives of this one's
    /// along a change of K and P: `k` and `p` are dual numbers carrying (K, dK) and (P, dP).
    /// The flux is linear in its face coefficients, so this operator's right-hand side is
    /// ∂f/∂K·dK + ∂f/∂P·dP, the inhomogeneous term of the forward sensitivity equations.
    pub fn derivative(&self, physics: &Physics, k: Dual64, p: Dual64) -> FiniteVolume {
        let (face_2a, face_a_tanh) =
            face_coefficients(physics, &self.grid, k, p).into_iter().map(|(a, t)| (a.eps, t.eps)).unzip();
        FiniteVolume { face_2a, face_a_tanh, ..self.clone() }
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Per interior face, 2A and A·tanh Δ of F = −2A(X_R − X_L) − A tanh Δ (1 − 4 X_L X_R):
    /// what a reimplementation of the right-hand side needs, such as the C programs of benches/c/.
    pub fn face_coefficients(&self) -> (&[f64], &[f64]) {
        (&self.face_2a, &self.face_a_tanh)
    }

    /// Cell weights W_i = ∫_cell w dz of the conserved sum Σ W_i X_i.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Mean of X weighted by w: Σ W_i X_i / Σ W_i, the quantity conservation keeps fixed.
    pub fn weighted_mean(&self, x: &[f64]) -> f64 {
        self.mass_and_bounds(x).0 / self.weight_sum
    }

    /// Σ W_i X_i, and whether every |X_i| ≤ ½ (false for a NaN), in one pass: the sum in
    /// lanes ([`lane_fold`]), so that the loop vectorises instead of waiting on one chain
    /// of dependent additions (it runs after every step).
    fn mass_and_bounds(&self, x: &[f64]) -> (f64, bool) {
        let lanes =
            lane_fold(x, &self.weights, (0.0, true), |(sum, inside), x, w| (sum + x * w, inside & (x.abs() <= 0.5)));
        lanes.iter().fold((0.0, true), |(sum, inside), &(s, i)| (sum + s, inside & i))
    }

    /// Whether [`FiniteVolume::project_bounds`] and [`FiniteVolume::restore_mean`] would both
    /// leave `x` as it is, in one pass over it that writes nothing: the test the integrator
    /// makes after every step.
    pub fn is_admissible(&self, x: &[f64]) -> bool {
        let (mass, inside) = self.mass_and_bounds(x);
        inside && !self.drifted(mass)
    }

    /// Whether Σ W_i X_i = `mass` has drifted from X̄ Σ W_i by more than [`MEAN_SLACK`] in the mean.
    fn drifted(&self, mass: f64) -> bool {
        (mass / self.weight_sum - self.mean_x).abs() > MEAN_SLACK
    }

    /// Returns X to [−½, ½] without changing Σ W_i X_i: a value past a bound is set to it, and
    /// the mass so removed or added goes to the nearest cells with room before that bound
    /// (nearest first, the cell below before the one above at equal distance), each filled at
    /// most to the bound. Overshoots come from the integrator's local error at a sorting
    /// front, and the room is beside them, in the front, so the correction stays there and is
    /// of the size of that error. Sharing it over the whole layer instead (in proportion to
    /// each cell's room, as [`FiniteVolume::restore_mean`] does) moved mass from the front to
    /// the far pure region at every projected step: at rtol 1e-2 on the wet 15° scene with
    /// 1000 cells the trajectory error of z_A was 1.7e-3, against 3.7e-6 with this
    /// (docs/benchmarks/equal-error.md). What is not placed within [`LOCAL_REACH`] cells on
    /// either side, as in a layer nearly full of one grain, is shared over the layer as
    /// before, which bounds the work by O(`LOCAL_REACH` · N).
    pub fn project_bounds(&self, x: &mut [f64]) -> bool {
        if self.mass_and_bounds(x).1 {
            return false;
        }
        let mut unplaced = 0.0;
        for i in 0..x.len() {
            let c = x[i].clamp(-0.5, 0.5);
            if c != x[i] {
                let excess = self.weights[i] * (x[i] - c);
                x[i] = c;
                // A NaN or an infinity is shared as before, and the right-hand side rejects it.
                unplaced += if excess.is_finite() { self.place_near(x, i, excess) } else { excess };
            }
        }
        if unplaced != 0.0 {
            self.share(x, unplaced);
        }
        true
    }

    /// Adds `mass` (removes it, if negative) to the cells nearest cell `i` that have room before
    /// the bound it moves them towards, within [`LOCAL_REACH`] cells; returns what is left.
    fn place_near(&self, x: &mut [f64], i: usize, mut mass: f64) -> f64 {
        let bound = 0.5f64.copysign(mass);
        for d in 1..=LOCAL_REACH {
            for j in [i.checked_sub(d), i.checked_add(d).filter(|&j| j < x.len())].into_iter().flatten() {
                // Room is W (bound − X), of the sign of `mass` for a cell inside the bounds;
                // a cell past the bound in the other direction, not yet projected, has more.
                let room = self.weights[j] * (bound - x[j]);
                if room * mass.signum() <= 0.0 {
                    continue;
                }
                if mass.abs() <= room.abs() {
                    x[j] += mass * self.inv_weights[j];
                    return 0.0;
                }
                x[j] = bound;
                mass -= room;
            }
            if d >= i && i + d + 1 >= x.len() {
                break;
            }
        }
        mass
    }

    /// Returns Σ W_i X_i to its initial value X̄ Σ W_i when it has drifted by more than
    /// [`MEAN_SLACK`], shared as in [`FiniteVolume::project_bounds`]. The scheme conserves to
    /// rounding, but a Newton solve does only while ε·γ‖J‖ ≪ 1: on horizons many diffusion
    /// times long, BDF's steps make γ‖J‖ reach 10¹⁶ and the LU loses the conserved mode
    /// (measured without this: a drift of 1.4e-5 on the default scene with h/r_AB = 10⁻¹⁰, and
    /// of 0.5 at τ = 1.9·10³⁰).
    pub fn restore_mean(&self, x: &mut [f64]) -> bool {
        let mass = self.mass_and_bounds(x).0;
        if !self.drifted(mass) {
            return false;
        }
        self.share(x, self.mean_x * self.weight_sum - mass);
        true
    }

    /// Adds `mass` to Σ W_i X_i (removes it, if negative), from each cell in proportion to its
    /// room before the bound it moves towards, so that none passes it.
    fn share(&self, x: &mut [f64], mass: f64) {
        let room = |v: f64| if mass > 0.0 { 0.5 - v } else { v + 0.5 };
        let capacity: f64 = x.iter().zip(&self.weights).map(|(&v, w)| w * room(v)).sum();
        if capacity > 0.0 {
            let scale = mass / capacity;
            for v in x.iter_mut() {
                *v += scale * room(*v);
            }
        }
    }
}

/// Upward flux F = −2A(X_R − X_L) − A tanh Δ (1 − 4 X_L X_R) through a face with 2A = `a`
/// and A tanh Δ = `t`, between cells with X_L below and X_R above.
#[inline(always)]
fn flux(a: f64, t: f64, xl: f64, xr: f64) -> f64 {
    -a * (xr - xl) - t * (1.0 - 4.0 * xl * xr)
}

impl System for FiniteVolume {
    fn len(&self) -> usize {
        self.grid.len()
    }

    fn initial_state(&self) -> Vec<f64> {
        vec![self.mean_x; self.grid.len()]
    }

    fn bandwidths(&self) -> (usize, usize) {
        (1, 1)
    }

    fn rhs(&self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
        let n = x.len();
        if n < 2 {
            dx.fill(0.0);
            return Ok(());
        }
        // Every interior cell computes the fluxes through both its faces, so each flux is
        // computed twice, but no value is carried from one cell to the next and the loop
        // vectorises. The bed and surface faces carry no flux.
        let (a, t, w) = (&self.face_2a, &self.face_a_tanh, &self.inv_weights);
        dx[0] = (0.0 - flux(a[0], t[0], x[0], x[1])) * w[0];
        dx[n - 1] = flux(a[n - 2], t[n - 2], x[n - 2], x[n - 1]) * w[n - 1];
        let faces = a.windows(2).zip(t.windows(2));
        let cells = dx[1..n - 1].iter_mut().zip(x.windows(3)).zip(&w[1..n - 1]).zip(faces);
        for (((d, x), w), (a, t)) in cells {
            *d = (flux(a[0], t[0], x[0], x[1]) - flux(a[1], t[1], x[1], x[2])) * w;
        }
        // One NaN or infinity anywhere makes CVODE retry a smaller step.
        if dx.iter().fold(true, |ok, d| ok & d.is_finite()) {
            Ok(())
        } else {
            Err(RhsError::NonFinite)
        }
    }

    fn jacobian<S: BandSink>(&self, _t: f64, x: &[f64], jac: &mut S) {
        let n = x.len();
        for i in 0..n {
            let mut diag = 0.0;
            if i > 0 {
                // Face below, f = i−1: ∂F/∂X_R = −2A + 4A tanh Δ X_L.
                let f = i - 1;
                let d_right = -self.face_2a[f] + 4.0 * self.face_a_tanh[f] * x[i - 1];
                let d_left = self.face_2a[f] + 4.0 * self.face_a_tanh[f] * x[i];
                diag += d_right;
                jac.set(i, i - 1, d_left * self.inv_weights[i]);
            }
            if i + 1 < n {
                let f = i;
                let d_left = self.face_2a[f] + 4.0 * self.face_a_tanh[f] * x[i + 1];
                let d_right = -self.face_2a[f] + 4.0 * self.face_a_tanh[f] * x[i];
                diag -= d_left;
                jac.set(i, i + 1, -d_right * self.inv_weights[i]);
            }
            jac.set(i, i, diag * self.inv_weights[i]);
        }
    }
}

/// [−½, ½] and the conserved weighted mean X̄.
impl Projection for FiniteVolume {
    fn is_admissible(&self, x: &[f64]) -> bool {
        FiniteVolume::is_admissible(self, x)
    }

    fn project(&self, x: &mut [f64]) -> bool {
        let bounds = self.project_bounds(x);
        self.restore_mean(x) || bounds
    }
}

/// Per interior face, 2A and A·tanh Δ for drift strength `k` and rate `p`, in any [`Scalar`].
fn face_coefficients<D: Scalar>(physics: &Physics, grid: &Grid, k: D, p: D) -> Vec<(D, D)> {
    let phi = |z: f64| k * -0.5 * (1.0 - z).ln();
    // Interior faces: those between two centres.
    let interior = grid.faces().get(1..).unwrap_or_default();
    grid.centres()
        .windows(2)
        .zip(interior)
        .map(|(centres, &zf)| {
            let (zl, zr) = (centres[0], centres[1]);
            let wd = p * physics.model.weight(zf) * (1.0 - zf).sqrt();
            let delta = phi(zr) - phi(zl);
            let t = tanh(delta);
            // Δ/tanh Δ → 1 + Δ²/3 as Δ → 0, where the quotient loses its digits.
            let fit = if delta.re().abs() < 1e-5 { delta * delta / 3.0 + 1.0 } else { delta / t };
            let a = wd * 2.0 / (zr - zl) * fit;
            (a * 2.0, t * a)
        })
        .collect()
}

/// tanh in any [`Scalar`]. num-dual's is sinh/cosh, whose dual parts are ∞/∞ beyond |Δ| ≈ 710
/// (faces near the top at slow slopes); past |Δ| = 20, where tanh is ±1 in doubles, the form in
/// e^(−2|Δ|) gives the same value and a derivative that underflows to 0 instead.
fn tanh<D: Scalar>(x: D) -> D {
    if x.re().abs() <= 20.0 {
        x.tanh()
    } else {
        let e = (x * -2.0 * x.re().signum()).exp();
        (-e + 1.0) / (e + 1.0) * x.re().signum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{discrete_constant, steady_profile, Model};

    fn operator(physics: Physics, n: usize) -> FiniteVolume {
        let grid = Grid::uniform(physics.domain(), n);
        FiniteVolume::new(&physics, &physics.coefficients(), grid)
    }

    struct Dense(Vec<Vec<f64>>);
    impl BandSink for Dense {
        fn set(&mut self, i: usize, j: usize, v: f64) {
            self.0[i][j] = v;
        }
    }

    fn pseudo_random_state(n: usize) -> Vec<f64> {
        (0..n).map(|i| 0.49 * ((i as f64 * 1.7).sin() * (i as f64 * 0.31).cos())).collect()
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for physics in [
            Physics::default(),
            Physics { model: Model::Wet, slope_deg: 18.0, ..Physics::default() },
            Physics { mass_ratio: 5.0, size_ratio: 1.0, slope_deg: 30.0, ..Physics::default() },
        ] {
            let n = 40;
            let op = operator(physics, n);
            let x = pseudo_random_state(n);
            let mut jac = Dense(vec![vec![0.0; n]; n]);
            op.jacobian(0.0, &x, &mut jac);
            let mut f0 = vec![0.0; n];
            op.rhs(0.0, &x, &mut f0).unwrap();
            let scale = jac.0.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for j in 0..n {
                let h = 1e-7;
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += h;
                xm[j] -= h;
                let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
                op.rhs(0.0, &xp, &mut fp).unwrap();
                op.rhs(0.0, &xm, &mut fm).unwrap();
                for i in 0..n {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    let err = (fd - jac.0[i][j]).abs() / (jac.0[i][j].abs() + 1e-3 * scale);
                    assert!(err < 1e-6, "J[{i}][{j}] = {} vs {fd}: rel err {err}", jac.0[i][j]);
                }
            }
        }
    }

    #[test]
    fn rhs_conserves_and_vanishes_on_the_discrete_steady_state() {
        let wet = Physics { model: Model::Wet, domain: Some([0.1, 0.9]), mean_x: 0.1, ..Physics::default() };
        let steep = Physics { slope_deg: 12.0, ..Physics::default() };
        for (physics, grid) in [
            (Physics::default(), Grid::uniform([0.0, 1.0], 100)),
            (wet, Grid::uniform(wet.domain(), 100)),
            // Clustered grids: cells from ~1e-5 to ~2e-2 wide.
            (Physics::default(), Grid::clustered([0.0, 1.0], 100, 0.6, 1e-3, 0.5)),
            (wet, Grid::clustered(wet.domain(), 100, 0.85, 0.02, 0.7)),
            (steep, Grid::clustered([0.0, 1.0], 100, 0.5, 1e-4, 0.5)),
        ] {
            let op = FiniteVolume::new(&physics, &physics.coefficients(), grid);
            let x = pseudo_random_state(100);
            let mut dx = vec![0.0; 100];
            op.rhs(0.0, &x, &mut dx).unwrap();
            let typical = dx.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            let drift: f64 = dx.iter().zip(op.weights()).map(|(d, w)| d * w).sum();
            let scale: f64 = dx.iter().zip(op.weights()).map(|(d, w)| (d * w).abs()).sum();
            assert!(drift.abs() <= 1e-14 * scale, "Σ W f = {drift} of {scale}");

            let k = physics.coefficients().k;
            let c = discrete_constant(k, physics.mean_x, op.grid().centres(), op.weights()).unwrap();
            let xs = steady_profile(c, k, op.grid().centres());
            op.rhs(0.0, &xs, &mut dx).unwrap();
            let rate = dx.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            assert!(rate < 1e-13 * typical, "max |f(X∞)| = {rate} against {typical}");
        }
    }

    #[test]
    fn jacobian_is_an_m_matrix_with_zero_weighted_column_sums() {
        let n = 30;
        let op = operator(Physics { slope_deg: 15.0, ..Physics::default() }, n);
        let x = pseudo_random_state(n);
        let mut jac = Dense(vec![vec![0.0; n]; n]);
        op.jacobian(0.0, &x, &mut jac);
        for j in 0..n {
            let col: f64 = (0..n).map(|i| op.weights()[i] * jac.0[i][j]).sum();
            let size: f64 = (0..n).map(|i| (op.weights()[i] * jac.0[i][j]).abs()).sum();
            assert!(col.abs() <= 1e-13 * size, "column {j}: {col}");
            for i in 0..n {
                if i != j {
                    assert!(jac.0[i][j] >= 0.0, "J[{i}][{j}] = {}", jac.0[i][j]);
                }
            }
        }
    }

    #[test]
    fn projection_restores_bounds_and_conserves() {
        let physics = Physics { model: Model::Wet, domain: Some([0.1, 0.9]), ..Physics::default() };
        let op = operator(physics, 50);
        let mut x = pseudo_random_state(50);
        x[0] = -0.5 - 3e-9;
        x[49] = 0.5 + 1e-9;
        x[20] = 0.5 + 4e-9;
        let before = op.weighted_mean(&x);
        assert!(op.project_bounds(&mut x));
        assert!(x.iter().all(|v| v.abs() <= 0.5));
        assert!((op.weighted_mean(&x) - before).abs() < 1e-17);
        assert!(!op.project_bounds(&mut x), "an admissible state is left alone");
    }

    #[test]
    fn projection_keeps_the_correction_at_the_front() {
        // A sorting front between cells 29 and 30 (B below, A above, one mixed cell each
        // side) that the integrator overshot on both sides; on the wet model's weights.
        let physics = Physics { model: Model::Wet, ..Physics::default() };
        let op = operator(physics, 60);
        let w = op.weights();
        let mut x: Vec<f64> = (0..60).map(|i| if i < 30 { -0.5 } else { 0.5 }).collect();
        (x[29], x[30]) = (-0.3, 0.2);
        (x[27], x[33]) = (-0.5 - 1e-3, 0.5 + 2e-3);
        let before = op.weighted_mean(&x);
        let raw = x.clone();
        assert!(op.project_bounds(&mut x));
        assert!((op.weighted_mean(&x) - before).abs() < 1e-17);
        assert!(x.iter().all(|v| v.abs() <= 0.5));
        // The overshoot at 33 goes down through the full cells 32 and 31 into the nearest one
        // with room, 30; the undershoot at 27 takes mass from 29, past the empty 28 (and 26).
        let changed: Vec<usize> = (0..60).filter(|&i| x[i] != raw[i]).collect();
        assert_eq!(changed, [27, 29, 30, 33]);
        assert!((w[30] * (x[30] - raw[30]) - w[33] * 2e-3).abs() < 1e-18);
        assert!((w[29] * (raw[29] - x[29]) - w[27] * 1e-3).abs() < 1e-18);
    }

    #[test]
    fn projection_places_at_the_nearest_room_and_shares_what_is_out_of_reach() {
        let op = operator(Physics::default(), 100);
        let w = op.weights().to_vec();
        // Room at equal distance on both sides: the cell below is filled first.
        let mut x = vec![0.5; 100];
        (x[40], x[50], x[60]) = (0.4, 0.5 + 1e-3, 0.4);
        assert!(op.project_bounds(&mut x));
        assert!((w[40] * (x[40] - 0.4) - w[50] * 1e-3).abs() < 1e-18 && x[60] == 0.4);
        // More than the cell below has room for: it is filled to the bound, the rest goes above.
        let mut x = vec![0.5; 100];
        (x[40], x[50], x[60]) = (0.5 - 1e-4, 0.5 + 1e-3, 0.4);
        let before = op.weighted_mean(&x);
        assert!(op.project_bounds(&mut x));
        assert_eq!(x[40], 0.5);
        assert!((w[60] * (x[60] - 0.4) - (w[50] * 1e-3 - w[40] * 1e-4)).abs() < 1e-17);
        assert!((op.weighted_mean(&x) - before).abs() < 2e-16, "{}", op.weighted_mean(&x) - before);
        // No room within LOCAL_REACH cells: shared over the layer, in proportion to the room,
        // so the far cell 99 takes it all and stays inside.
        let mut x = vec![0.5; 100];
        x[0] = 0.5 + 1e-3;
        x[99] = 0.0;
        let before = op.weighted_mean(&x);
        assert!(op.project_bounds(&mut x));
        assert!(x[..99].iter().all(|&v| v == 0.5) && x[99] > 0.0 && x[99] < 0.5);
        assert!((op.weighted_mean(&x) - before).abs() < 1e-17);
    }

    #[test]
    fn projection_restores_a_drifted_mean_within_the_bounds() {
        let physics = Physics { model: Model::Wet, mean_x: 0.1, ..Physics::default() };
        let op = operator(physics, 50);
        let mut x: Vec<f64> = pseudo_random_state(50).iter().map(|v| 0.5 * v).collect();
        // Shift the state to the mean X̄ = 0.1 exactly, then let it drift by 1e-9.
        let shift = 0.1 - op.weighted_mean(&x);
        x.iter_mut().for_each(|v| *v += shift);
        assert!(!op.restore_mean(&mut x), "a drift of rounding is left alone");
        x[7] += 1e-9 * op.weights().iter().sum::<f64>() / op.weights()[7];
        x[3] = 0.5;
        assert!(op.restore_mean(&mut x));
        assert!((op.weighted_mean(&x) - 0.1).abs() < 1e-16, "{}", op.weighted_mean(&x));
        assert!(x.iter().all(|v| v.abs() <= 0.5));
        // Through `project`, as the integrators call it, both at once.
        x[9] = 0.5 + 1e-7;
        assert!(op.project(&mut x));
        assert!((op.weighted_mean(&x) - 0.1).abs() < 1e-16 && x.iter().all(|v| v.abs() <= 0.5));
    }

    #[test]
    fn admissible_exactly_when_projection_changes_nothing() {
        let physics = Physics { model: Model::Wet, mean_x: 0.1, ..Physics::default() };
        // 53 cells: six blocks of eight lanes and a tail, so each position is tried.
        let op = operator(physics, 53);
        let shifted = |x: &mut Vec<f64>| {
            let shift = 0.1 - op.weighted_mean(x);
            x.iter_mut().for_each(|v| *v += shift);
        };
        let mut base: Vec<f64> = pseudo_random_state(53).iter().map(|v| 0.5 * v).collect();
        shifted(&mut base);
        let cases = (0..53).flat_map(|i| {
            [0.5 + 1e-12, -0.5 - 1e-12, 0.5, f64::NAN].map(|v| (i, v, 0.0)).into_iter().chain([(i, 0.0, 1e-9)])
        });
        for (i, value, drift) in cases {
            let mut x = base.clone();
            if drift == 0.0 {
                x[i] = value;
            } else {
                x[i] += drift * op.weights().iter().sum::<f64>() / op.weights()[i];
            }
            let admissible = op.is_admissible(&x);
            let mut y = x.clone();
            let changed = op.project(&mut y);
            assert_eq!(
                admissible,
                !changed && y.iter().zip(&x).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{i} {value} {drift}"
            );
        }
        assert!(op.is_admissible(&base));
    }

    #[test]
    fn non_finite_state_is_recoverable() {
        let op = operator(Physics::default(), 10);
        let mut x = vec![0.0; 10];
        x[3] = f64::NAN;
        let mut dx = vec![0.0; 10];
        assert_eq!(op.rhs(0.0, &x, &mut dx), Err(RhsError::NonFinite));
    }
}
