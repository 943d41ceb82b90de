//! CVODE's banded difference-quotient Jacobian, in Rust, for `bdf-band-dq` on grainsort's
//! vector and band LU.
//!
//! The algorithm and its arithmetic are those of `cvLsBandDQJac` in CVODES 6.4.1
//! (`cvodes_ls.c`), which `bdf-band-dq` ran before on Debian's band matrix. The columns are
//! perturbed in min(ml + mu + 1, N) groups of structurally independent columns, j, j + w,
//! j + 2w, … with w = ml + mu + 1, one right-hand side per group, and column j of J is
//! (f(y + δ_j e_j) − f(y))/δ_j within the band, with
//!
//! δ_j = max(√u·|y_j|, δ_min/w_j),  δ_min = 1000·|h|·u·N·‖f(y)‖  (1 if ‖f(y)‖ = 0),
//!
//! u the unit roundoff, w the error weights, h the step being attempted and ‖·‖ the weighted
//! RMS norm with w. grainsort sets no inequality constraints, so the sign of δ_j is never
//! flipped (CVODE's `cv_constraintsSet` branch).

use super::{BandSink, Problem, RhsError, System};

/// SUNDIALS' unit roundoff (`UNIT_ROUNDOFF`, `DBL_EPSILON` for double precision).
const UROUND: f64 = f64::EPSILON;

/// `MIN_INC_MULT` of `cvodes_ls.c`.
const MIN_INC_MULT: f64 = 1000.0;

/// Where the quotients are taken, and what sets their increments.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Point<'a> {
    /// The time (CVODE's `tn`).
    pub t: f64,
    /// The state (the Newton iteration's predicted one).
    pub y: &'a [f64],
    /// f(t, y).
    pub fy: &'a [f64],
    /// The error weights of the current step (`CVodeGetErrWeights`).
    pub ewt: &'a [f64],
    /// The step size being attempted (CVODE's `cv_h`).
    pub h: f64,
    /// ‖f(t, y)‖ in the weighted RMS norm with `ewt`, as the vector's `N_VWrmsNorm` gives it.
    pub fnorm: f64,
}

impl Point<'_> {
    /// δ_min of the module notes.
    fn min_increment(&self) -> f64 {
        // The C expression's order of operations, left to right.
        if self.fnorm != 0.0 {
            MIN_INC_MULT * self.h.abs() * UROUND * self.y.len() as f64 * self.fnorm
        } else {
            1.0
        }
    }

    /// δ_j, as `SUNMAX(srur*SUNRabs(y_data[j]), minInc/ewt_data[j])`.
    fn increment(&self, j: usize, srur: f64, min_inc: f64) -> f64 {
        let (a, b) = (srur * self.y[j].abs(), min_inc / self.ewt[j]);
        if a > b {
            a
        } else {
            b
        }
    }
}

/// Writes the band of the difference-quotient Jacobian of `problem` at `at` into `jac`;
/// `ytemp` and `ftemp` are scratch of the state's length. Each evaluation of the right-hand
/// side adds one to `evals`, a failing one included (as CVODE counts them). A failure
/// returns at once, with the columns of the earlier groups written and the others not; a
/// scratch of the wrong length is [`RhsError::NonFinite`], which no valid call makes.
pub(crate) fn band_jacobian<Sys: System, S: BandSink>(
    problem: &Problem<'_, Sys>,
    at: &Point<'_>,
    ytemp: &mut [f64],
    ftemp: &mut [f64],
    jac: &mut S,
    evals: &mut u64,
) -> Result<(), RhsError> {
    let n = at.y.len();
    if [at.fy.len(), at.ewt.len(), ytemp.len(), ftemp.len()].iter().any(|&len| len != n) {
        return Err(RhsError::NonFinite);
    }
    let (ml, mu) = problem.system().bandwidths();
    ytemp.copy_from_slice(at.y);
    let srur = UROUND.sqrt();
    let min_inc = at.min_increment();
    let width = ml + mu + 1;
    for group in 0..width.min(n) {
        for j in (group..n).step_by(width) {
            ytemp[j] += at.increment(j, srur, min_inc);
        }
        *evals += 1;
        problem.rhs(at.t, ytemp, ftemp)?;
        for j in (group..n).step_by(width) {
            ytemp[j] = at.y[j];
            let inc_inv = 1.0 / at.increment(j, srur, min_inc);
            let rows = j.saturating_sub(mu)..=(j + ml).min(n - 1);
            for (i, (f, fy)) in ftemp[rows.clone()].iter().zip(&at.fy[rows.clone()]).enumerate() {
                jac.set(*rows.start() + i, j, inc_inv * (f - fy));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretise::{FiniteVolume, Grid};
    use crate::model::{Model, Physics};
    use std::cell::RefCell;

    struct Dense(Vec<Vec<f64>>);
    impl BandSink for Dense {
        fn set(&mut self, i: usize, j: usize, v: f64) {
            self.0[i][j] = v;
        }
    }

    /// SUNDIALS' weighted RMS norm, summed in index order.
    fn wrms(x: &[f64], w: &[f64]) -> f64 {
        (x.iter().zip(w).map(|(x, w)| (x * w) * (x * w)).sum::<f64>() / x.len() as f64).sqrt()
    }

    /// The weights of the default tolerances, 1/(rtol·|y| + atol).
    fn weights(y: &[f64]) -> Vec<f64> {
        y.iter().map(|y| 1.0 / (1e-6 * y.abs() + 1e-9)).collect()
    }

    /// The DQ and the analytic Jacobian of `problem` at `y`, and the evaluations taken.
    fn both<P: System>(problem: &P, y: &[f64], h: f64) -> (Dense, Dense, u64) {
        let n = y.len();
        let mut fy = vec![0.0; n];
        problem.rhs(0.0, y, &mut fy).unwrap();
        let ewt = weights(y);
        let at = Point { t: 0.0, y, fy: &fy, ewt: &ewt, h, fnorm: wrms(&fy, &ewt) };
        let (mut dq, mut exact) = (Dense(vec![vec![0.0; n]; n]), Dense(vec![vec![0.0; n]; n]));
        let (mut ytemp, mut ftemp, mut evals) = (vec![0.0; n], vec![0.0; n], 0);
        band_jacobian(&Problem::new(problem), &at, &mut ytemp, &mut ftemp, &mut dq, &mut evals).unwrap();
        assert_eq!(ytemp, y, "the scratch state ends restored");
        problem.jacobian(0.0, y, &mut exact);
        (dq, exact, evals)
    }

    /// Against the analytic Jacobian of the fitted flux, dry and wet, on uniform and clustered
    /// grids. The flux is bilinear in its two neighbours, so each f_i is affine in each y_j
    /// alone, and the columns of one group touch disjoint rows: the quotients have no
    /// truncation error, only the rounding of f(y + δ e_j) − f(y), a few u·|F| over δ_j =
    /// √u·|y_j|, where the face fluxes F are about |J|·W_i, i.e. a relative error of a few
    /// √u/|y_j| ≈ 10⁻⁸/|y_j|. The states keep |y_j| ≥ 0.05: within 10⁻⁶ of each column's
    /// largest entry.
    #[test]
    fn matches_the_analytic_jacobian_of_the_fitted_flux() {
        let wet = Physics { model: Model::Wet, slope_deg: 18.0, ..Physics::default() };
        let steep = Physics { slope_deg: 30.0, mass_ratio: 5.0, size_ratio: 1.0, ..Physics::default() };
        let n = 60;
        let cases = [
            ("dry, uniform", Physics::default(), Grid::uniform(Physics::default().domain(), n)),
            ("wet, uniform", wet, Grid::uniform(wet.domain(), n)),
            ("dry, clustered", Physics::default(), Grid::clustered([0.0, 1.0], n, 0.6, 1e-3, 0.5)),
            ("wet, clustered", wet, Grid::clustered(wet.domain(), n, 0.85, 0.02, 0.7)),
            ("steep, clustered", steep, Grid::clustered([0.0, 1.0], n, 0.5, 1e-4, 0.5)),
        ];
        for (what, physics, grid) in cases {
            let op = FiniteVolume::new(&physics, &physics.coefficients(), grid);
            for sign in [1.0, -1.0] {
                let y: Vec<f64> = (0..n).map(|i| sign * (0.25 + 0.2 * (i as f64 * 1.7).sin())).collect();
                let (dq, exact, evals) = both(&op, &y, 3.0);
                assert_eq!(evals, 3, "{what}: three groups for the tridiagonal flux");
                let mut worst = 0.0f64;
                for j in 0..n {
                    let column = (0..n).fold(0.0f64, |m, i| m.max(exact.0[i][j].abs()));
                    for i in 0..n {
                        if i.abs_diff(j) > 1 {
                            assert_eq!(dq.0[i][j], 0.0, "{what}: ({i}, {j}) outside the band");
                            continue;
                        }
                        let err = (dq.0[i][j] - exact.0[i][j]).abs() / column;
                        worst = worst.max(err);
                        assert!(err <= 1e-6, "{what}: J[{i}][{j}] = {} vs {}: {err:.1e}", dq.0[i][j], exact.0[i][j]);
                    }
                }
                println!("{what}, sign {sign}: largest error {worst:.1e} of a column's largest entry");
            }
        }
    }

    /// A linear f = M y that records the states it is evaluated at.
    struct Linear {
        m: Vec<Vec<f64>>,
        bands: (usize, usize),
        seen: RefCell<Vec<Vec<f64>>>,
        fail_at: Option<usize>,
    }

    impl System for Linear {
        fn len(&self) -> usize {
            self.m.len()
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![0.0; self.m.len()]
        }
        fn bandwidths(&self) -> (usize, usize) {
            self.bands
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            self.seen.borrow_mut().push(y.to_vec());
            if self.fail_at == Some(self.seen.borrow().len()) {
                return Err(RhsError::NonFinite);
            }
            for (d, row) in dy.iter_mut().zip(&self.m) {
                *d = row.iter().zip(y).map(|(m, y)| m * y).sum();
            }
            Ok(())
        }
        fn jacobian<S: BandSink>(&self, _t: f64, _y: &[f64], jac: &mut S) {
            let (ml, mu) = self.bands;
            for (i, row) in self.m.iter().enumerate() {
                for (j, &v) in row.iter().enumerate() {
                    if i <= j + ml && j <= i + mu {
                        jac.set(i, j, v);
                    }
                }
            }
        }
    }

    fn linear(n: usize, bands: (usize, usize), fail_at: Option<usize>) -> Linear {
        let (ml, mu) = bands;
        let m = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i <= j + ml && j <= i + mu { 1.0 + ((3 * i + 5 * j) % 7) as f64 } else { 0.0 })
                    .collect()
            })
            .collect();
        Linear { m, bands, seen: RefCell::new(Vec::new()), fail_at }
    }

    /// The groups and increments are CVODE's: group g perturbs columns g, g + w, …, each by
    /// max(√u·|y_j|, δ_min/w_j), δ_min = 1000·|h|·u·N·‖f‖, which is what sets the increment of
    /// a zero component; and 1 when f is zero.
    #[test]
    fn perturbs_cvodes_groups_by_cvodes_increments() {
        let (n, bands) = (11, (2, 1));
        let p = linear(n, bands, None);
        let y: Vec<f64> = (0..n).map(|i| if i % 4 == 0 { 0.0 } else { 0.1 * i as f64 - 0.5 }).collect();
        let h = 0.25;
        let (dq, exact, evals) = both(&p, &y, h);
        assert_eq!(evals, 4);
        let mut fy = vec![0.0; n];
        linear(n, bands, None).rhs(0.0, &y, &mut fy).unwrap();
        let seen = p.seen.borrow();
        assert_eq!(seen.len(), 1 + 4, "f(y), then one evaluation per group");
        let ewt = weights(&y);
        let min_inc = 1000.0 * h * f64::EPSILON * n as f64 * wrms(&fy, &ewt);
        for (g, state) in seen[1..].iter().enumerate() {
            for j in 0..n {
                let delta = state[j] - y[j];
                if j % 4 == g {
                    let inc = (f64::EPSILON.sqrt() * y[j].abs()).max(min_inc / ewt[j]);
                    assert_eq!(state[j], y[j] + inc, "group {g}, column {j}");
                    assert!(delta > 0.0);
                } else {
                    assert_eq!(delta, 0.0, "group {g}, column {j}");
                }
            }
        }
        // f is linear: the quotients are M's band to rounding over δ (small for the zero
        // components, whose δ is δ_min·atol-sized).
        for i in 0..n {
            for j in 0..n {
                assert!((dq.0[i][j] - exact.0[i][j]).abs() <= 1e-3 * exact.0[i][j].abs(), "({i}, {j})");
            }
        }
        // ‖f‖ = 0: δ_min = 1, so every increment is at least 1/w_j.
        let zero = Linear { m: vec![vec![0.0; 3]; 3], ..linear(3, (1, 1), None) };
        let y = [0.5, 0.0, -0.5];
        let (ewt, fy) = (weights(&y), [0.0; 3]);
        let at = Point { t: 0.0, y: &y, fy: &fy, ewt: &ewt, h, fnorm: 0.0 };
        let (mut sink, mut evals) = (Dense(vec![vec![1.0; 3]; 3]), 0);
        band_jacobian(&Problem::new(&zero), &at, &mut [0.0; 3], &mut [0.0; 3], &mut sink, &mut evals).unwrap();
        let first = &zero.seen.borrow()[0];
        assert_eq!(first[0], 0.5 + 1.0 / ewt[0]);
        // The band is written (f = 0), what lies outside it is not.
        assert_eq!(sink.0, [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    }

    /// A failing right-hand side stops the Jacobian at its group, counted, with its error.
    #[test]
    fn a_failing_evaluation_is_counted_and_returned() {
        let p = linear(6, (1, 1), Some(2));
        let y = [0.1; 6];
        let (fy, ewt) = ([0.6; 6], weights(&y));
        let at = Point { t: 0.0, y: &y, fy: &fy, ewt: &ewt, h: 1.0, fnorm: wrms(&fy, &ewt) };
        let (mut sink, mut evals) = (Dense(vec![vec![0.0; 6]; 6]), 0);
        let (mut ytemp, mut ftemp) = ([0.0; 6], [0.0; 6]);
        let result = band_jacobian(&Problem::new(&p), &at, &mut ytemp, &mut ftemp, &mut sink, &mut evals);
        assert_eq!((result, evals), (Err(RhsError::NonFinite), 2));
        // Scratch of the wrong length is refused before any evaluation.
        let result = band_jacobian(&Problem::new(&p), &at, &mut [0.0; 5], &mut ftemp, &mut sink, &mut evals);
        assert_eq!((result, evals), (Err(RhsError::NonFinite), 2));
    }
}
