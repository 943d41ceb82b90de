//! The Newton matrix I − γJ of a banded Jacobian, factored without pivoting.
//!
//! Why no pivoting: the fitted-flux Jacobian has non-negative off-diagonals (the flux is
//! monotone) and zero weighted column sums, Σ_i w_i J_ij = 0 (it is conservative; both are
//! checked by `jacobian_is_an_m_matrix_with_zero_weighted_column_sums`). For
//! γ > 0, A = I − γJ therefore has a positive diagonal, non-positive off-diagonals and
//! weighted column sums Σ_i w_i A_ij = w_j > 0: W A W⁻¹ is strictly column diagonally
//! dominant and A is a non-singular M-matrix. Gaussian elimination keeps column diagonal
//! dominance in every Schur complement, so the pivots stay positive, element growth is at
//! most 2 (Wilkinson), and partial pivoting would pick the diagonal anyway. The similarity
//! W leaves the pivots unchanged. The factors stay inside the band, so the tridiagonal
//! case is the Thomas algorithm.
//!
//! The rounding is that of SUNDIALS' band LU when it swaps no rows, as here: multipliers
//! are formed with 1/pivot, back-substitution divides by the pivot. `bdf-band` then takes
//! the very steps `bdf-band-sundials` takes.
//!
//! Newton iterates slightly outside [−½, ½] can flip the sign of an off-diagonal. A pivot
//! that is not positive and finite is then reported, and CVODE retries with a smaller
//! step, whose smaller γ brings A closer to I.

use super::BandSink;

/// A band Jacobian J and the LU factors of I − γJ, both stored by rows: row i holds
/// columns i − ml … i + mu at offsets 0 … ml + mu.
#[derive(Debug, Clone)]
pub struct BandLu {
    n: usize,
    ml: usize,
    width: usize,
    jac: Vec<f64>,
    lu: Vec<f64>,
}

impl BandLu {
    /// An n × n system with lower and upper bandwidths `ml` and `mu`.
    pub fn new(n: usize, ml: usize, mu: usize) -> Self {
        let width = ml + mu + 1;
        BandLu { n, ml, width, jac: vec![0.0; n * width], lu: vec![0.0; n * width] }
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the system has no unknowns.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// J, zeroed, to be filled by [`super::Problem::jacobian`].
    pub fn jacobian(&mut self) -> impl BandSink + '_ {
        self.jac.fill(0.0);
        Rows { data: &mut self.jac, width: self.width, ml: self.ml }
    }

    /// Sets the matrix to I − γJ, rounding as SUNDIALS' `SUNMatScaleAddI` does.
    pub fn form(&mut self, gamma: f64) {
        for (a, j) in self.lu.iter_mut().zip(&self.jac) {
            *a = -gamma * j;
        }
        for row in self.lu.chunks_exact_mut(self.width) {
            row[self.ml] += 1.0;
        }
    }

    /// Factors the matrix set by [`BandLu::form`] in place, returning whether every pivot
    /// was positive and finite (see the module notes).
    pub fn factor(&mut self) -> bool {
        // With the bandwidths known at compile time the loops below unroll completely.
        match (self.ml, self.width) {
            (1, 3) => self.factor_banded(1, 1),
            (ml, w) => self.factor_banded(ml, w - 1 - ml),
        }
    }

    #[inline(always)]
    fn factor_banded(&mut self, ml: usize, mu: usize) -> bool {
        let (n, w) = (self.n, ml + mu + 1);
        if self.lu.len() != n * w {
            return false;
        }
        // Entry (i, j) is at i·w + ml + j − i; every index below stays in the band, so
        // within the length checked above.
        for k in 0..n {
            let pivot = self.lu[k * w + ml];
            if !(pivot > 0.0 && pivot.is_finite()) {
                return false;
            }
            let inverse = 1.0 / pivot;
            let cols = (k + mu).min(n - 1) - k; // entries right of the pivot in row k
            for i in k + 1..=(k + ml).min(n - 1) {
                let at = i * w + ml + k - i;
                let l = self.lu[at] * inverse;
                self.lu[at] = l;
                for c in 1..=cols {
                    self.lu[at + c] -= l * self.lu[k * w + ml + c];
                }
            }
        }
        true
    }

    /// Solves (I − γJ) x = b in place with the factors; false if `x` has the wrong length.
    pub fn solve(&self, x: &mut [f64]) -> bool {
        match (self.ml, self.width) {
            (1, 3) => self.solve_tridiagonal(x),
            (ml, w) => self.solve_banded(ml, w - 1 - ml, x),
        }
    }

    /// [`BandLu::solve_banded`] for bandwidths (1, 1), the fitted flux's, as two tight loops
    /// with the same operations in the same order: the substitutions are chains of dependent
    /// operations, so loop overhead would show.
    fn solve_tridiagonal(&self, x: &mut [f64]) -> bool {
        if x.len() != self.n || self.lu.len() != 3 * self.n {
            return false;
        }
        let rows = self.lu.chunks_exact(3);
        let Some(&first) = x.first() else { return true };
        let mut prev = first;
        for (xi, row) in x.iter_mut().zip(rows.clone()).skip(1) {
            *xi -= row[0] * prev;
            prev = *xi;
        }
        // Indexed, not a reversed zip: that one's `next_back` did not inline into this chain.
        let mut next = 0.0;
        for (k, row) in rows.rev().enumerate() {
            let i = self.n - 1 - k;
            x[i] = if k == 0 { x[i] / row[1] } else { (x[i] - row[2] * next) / row[1] };
            next = x[i];
        }
        true
    }

    #[inline(always)]
    fn solve_banded(&self, ml: usize, mu: usize, x: &mut [f64]) -> bool {
        let (n, w) = (self.n, ml + mu + 1);
        if x.len() != n || self.lu.len() != n * w {
            return false;
        }
        // L y = b (unit diagonal): row i's multipliers for columns i − ml … i − 1.
        for (i, row) in self.lu.chunks_exact(w).enumerate() {
            let first = i.saturating_sub(ml);
            let (done, rest) = x.split_at_mut(i);
            let l = &row[ml - (i - first)..ml];
            rest[0] = l.iter().zip(&done[first..]).fold(rest[0], |s, (l, x)| s - l * x);
        }
        // U x = y: row i's pivot, then columns i + 1 … i + mu.
        for (i, row) in self.lu.chunks_exact(w).enumerate().rev() {
            let (head, done) = x.split_at_mut(i + 1);
            let u = &row[ml + 1..ml + 1 + mu];
            let s = u.iter().zip(done.iter()).fold(head[i], |s, (u, x)| s - u * x);
            head[i] = s / row[ml];
        }
        true
    }
}

/// Row-wise band storage seen through [`BandSink`].
struct Rows<'m> {
    data: &'m mut [f64],
    width: usize,
    ml: usize,
}

impl BandSink for Rows<'_> {
    #[inline]
    fn set(&mut self, i: usize, j: usize, value: f64) {
        let offset = (j + self.ml).checked_sub(i).filter(|&k| k < self.width);
        let offset = offset.expect("Jacobian entry outside the declared bandwidths");
        self.data[i * self.width + offset] = value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A dense matrix with J's sign pattern: non-negative off-diagonals in the band and
    /// zero weighted column sums, like the fitted flux's.
    #[allow(clippy::needless_range_loop)]
    fn conservative(n: usize, ml: usize, mu: usize, seed: &[f64], w: &[f64]) -> Vec<Vec<f64>> {
        let mut j = vec![vec![0.0; n]; n];
        let mut s = seed.iter().cycle();
        for col in 0..n {
            for row in col.saturating_sub(mu)..=(col + ml).min(n - 1) {
                if row != col {
                    j[row][col] = *s.next().unwrap();
                }
            }
            let out: f64 = (0..n).filter(|&r| r != col).map(|r| w[r] * j[r][col]).sum();
            j[col][col] = -out / w[col];
        }
        j
    }

    proptest! {
        #[test]
        fn solves_the_newton_system(
            n in 1usize..40,
            ml in 0usize..3,
            mu in 0usize..3,
            gamma in 1e-3f64..1e6,
            seed in prop::collection::vec(0.0f64..10.0, 7),
            weights in prop::collection::vec(0.1f64..10.0, 40),
            b in prop::collection::vec(-1.0f64..1.0, 40),
        ) {
            let j = conservative(n, ml, mu, &seed, &weights);
            let mut lu = BandLu::new(n, ml, mu);
            {
                let mut sink = lu.jacobian();
                for (r, row) in j.iter().enumerate() {
                    for (c, &v) in row.iter().enumerate() {
                        if r <= c + ml && c <= r + mu {
                            sink.set(r, c, v);
                        }
                    }
                }
            }
            lu.form(gamma);
            prop_assert!(lu.factor());
            let mut x = b[..n].to_vec();
            prop_assert!(lu.solve(&mut x));
            // The tridiagonal fast path rounds exactly as the general one.
            let mut general = b[..n].to_vec();
            prop_assert!(lu.solve_banded(ml, mu, &mut general));
            prop_assert_eq!(&x, &general);
            // The residual of (I − γJ) x = b, relative to the size of the terms.
            for r in 0..n {
                let ax: f64 = x[r] - gamma * (0..n).map(|c| j[r][c] * x[c]).sum::<f64>();
                let scale: f64 = x[r].abs() + gamma * (0..n).map(|c| (j[r][c] * x[c]).abs()).sum::<f64>();
                prop_assert!((ax - b[r]).abs() <= 1e-12 * (scale + 1.0), "row {r}: {ax} vs {}", b[r]);
            }
        }
    }

    #[test]
    fn reports_a_non_positive_pivot_and_a_wrong_length() {
        let mut lu = BandLu::new(2, 1, 1);
        {
            let mut sink = lu.jacobian();
            sink.set(0, 0, 1.0);
            sink.set(1, 1, -1.0);
        }
        lu.form(1.0); // diagonal 1 − 1 = 0
        assert!(!lu.factor());
        lu.form(0.5);
        assert!(lu.factor());
        assert!(!lu.solve(&mut [1.0]));
        let mut x = [1.0, 3.0];
        assert!(lu.solve(&mut x));
        assert_eq!(x, [2.0, 2.0]);
    }
}
