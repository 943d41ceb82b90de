//! The Newton matrix I − γJ stored densely and factored by nalgebra's LU with partial
//! pivoting, for `bdf-dense`.
//!
//! The Jacobian arrives through [`BandSink`] like the band one, so only its band is ever
//! non-zero; the factorisation does not know that and costs O(N³), which is what the method
//! is for: the yardstick of a solver that ignores the band. (SUNDIALS' own dense LU, which
//! `bdf-dense` used before, skips the updates of a column whose pivot-row entry is zero, so
//! on a banded matrix that swaps no rows it costs O(N²); see docs/benchmarks/rust-modules.md.)

use super::BandSink;
use nalgebra::{DMatrix, DVectorViewMut, Dyn, LU};

/// A Jacobian J and the LU factors of I − γJ, both N × N and column-major.
#[derive(Debug, Clone)]
pub struct DenseLu {
    jac: DMatrix<f64>,
    /// The matrix set by [`DenseLu::form`], until [`DenseLu::factor`] takes it.
    formed: Option<DMatrix<f64>>,
    lu: Option<LU<f64, Dyn, Dyn>>,
}

impl DenseLu {
    /// An n × n system.
    pub fn new(n: usize) -> Self {
        DenseLu { jac: DMatrix::zeros(n, n), formed: None, lu: None }
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.jac.nrows()
    }

    /// Whether the system has no unknowns.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// J, zeroed, to be filled by [`super::System::jacobian`].
    pub fn jacobian(&mut self) -> impl BandSink + '_ {
        self.jac.fill(0.0);
        Columns(&mut self.jac)
    }

    /// Sets the matrix to I − γJ, rounding as SUNDIALS' `SUNMatScaleAddI` does.
    pub fn form(&mut self, gamma: f64) {
        // The old factors go first, so that two N × N matrices are held at most.
        self.lu = None;
        let mut a = self.jac.map(|j| -gamma * j);
        for i in 0..self.len() {
            a[(i, i)] += 1.0;
        }
        self.formed = Some(a);
    }

    /// Factors the matrix set by [`DenseLu::form`], returning whether it was finite and every
    /// pivot non-zero (false also when nothing was formed). A zero pivot is SUNDIALS'
    /// `SUNLS_LUFACT_FAIL`, after which CVODE retries with a smaller step.
    pub fn factor(&mut self) -> bool {
        let Some(a) = self.formed.take() else { return false };
        // A NaN or infinity in J (a state outside the model's range) would only reach CVODE as
        // a solution that does not converge.
        let finite = a.iter().all(|v| v.is_finite());
        let lu = LU::new(a);
        let good = finite && lu.is_invertible();
        self.lu = Some(lu);
        good
    }

    /// Solves (I − γJ) x = b in place with the factors; false if `x` has the wrong length or
    /// nothing was factored.
    pub fn solve(&self, x: &mut [f64]) -> bool {
        let Some(lu) = &self.lu else { return false };
        if x.len() != self.len() {
            return false;
        }
        let n = x.len();
        lu.solve_mut(&mut DVectorViewMut::from_slice(x, n))
    }
}

/// Column-major dense storage seen through [`BandSink`].
struct Columns<'m>(&'m mut DMatrix<f64>);

impl BandSink for Columns<'_> {
    #[inline]
    fn set(&mut self, i: usize, j: usize, value: f64) {
        self.0[(i, j)] = value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::band::BandLu;

    /// A band of J's sign pattern (non-negative off-diagonals, zero column sums) into any sink.
    #[allow(clippy::needless_range_loop)]
    fn fill(n: usize, ml: usize, mu: usize, sink: &mut impl BandSink) -> Vec<Vec<f64>> {
        let mut j = vec![vec![0.0; n]; n];
        for col in 0..n {
            let mut out = 0.0;
            for row in col.saturating_sub(mu)..=(col + ml).min(n - 1) {
                if row != col {
                    j[row][col] = 1.0 + ((row * 7 + col * 3) % 5) as f64;
                    out += j[row][col];
                }
            }
            j[col][col] = -out;
        }
        for (r, row) in j.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                if r <= c + ml && c <= r + mu {
                    sink.set(r, c, v);
                }
            }
        }
        j
    }

    #[test]
    fn solves_as_the_band_lu_does() {
        for (n, ml, mu) in [(1, 0, 0), (7, 1, 1), (30, 2, 1), (25, 0, 3)] {
            let (mut dense, mut band) = (DenseLu::new(n), BandLu::new(n, ml, mu));
            let j = fill(n, ml, mu, &mut dense.jacobian());
            fill(n, ml, mu, &mut band.jacobian());
            for gamma in [1e-3, 0.7, 1e4] {
                dense.form(gamma);
                band.form(gamma);
                assert!(dense.factor() && band.factor());
                let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
                let (mut x, mut y) = (b.clone(), b.clone());
                assert!(dense.solve(&mut x) && band.solve(&mut y));
                for r in 0..n {
                    let ax: f64 = x[r] - gamma * (0..n).map(|c| j[r][c] * x[c]).sum::<f64>();
                    let scale: f64 = x[r].abs() + gamma * (0..n).map(|c| (j[r][c] * x[c]).abs()).sum::<f64>();
                    assert!((ax - b[r]).abs() <= 1e-12 * (scale + 1.0), "n = {n}, row {r}: {ax} vs {}", b[r]);
                    assert!((x[r] - y[r]).abs() <= 1e-10 * (x[r].abs() + 1.0), "{} vs {}", x[r], y[r]);
                }
            }
        }
    }

    #[test]
    fn pivots_where_the_diagonal_is_zero_and_reports_a_singular_matrix() {
        // I − γJ = [[0, 1], [1, 0]] for J = [[1, −1], [−1, 1]] at γ = 1: LU needs a row swap.
        let mut lu = DenseLu::new(2);
        {
            let mut j = lu.jacobian();
            j.set(0, 0, 1.0);
            j.set(0, 1, -1.0);
            j.set(1, 0, -1.0);
            j.set(1, 1, 1.0);
        }
        lu.form(1.0);
        assert!(lu.factor());
        let mut x = [2.0, 3.0];
        assert!(lu.solve(&mut x));
        assert_eq!(x, [3.0, 2.0]);
        assert!(!lu.solve(&mut [1.0]), "a wrong length");
        // J = I at γ = 1: I − γJ = 0.
        {
            let mut j = lu.jacobian();
            j.set(0, 0, 1.0);
            j.set(1, 1, 1.0);
        }
        lu.form(1.0);
        assert!(!lu.factor());
        assert!(!lu.factor(), "nothing formed");
    }
}
