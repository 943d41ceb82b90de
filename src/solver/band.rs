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
//! W leaves the pivots unchanged, and so does any symmetric reordering P A Pᵀ, which is an
//! M-matrix of the same kind. The factors stay inside the band.
//!
//! The general band case rounds as SUNDIALS' band LU does when it swaps no rows. The
//! tridiagonal case, the fitted flux's, is a twisted factorisation instead: elimination runs
//! down from the first row and up from the last at once (the reordering above) and meets in
//! the middle row. Its substitutions are chains of dependent operations, so two independent
//! chains take about half the time of one; the back substitution multiplies by reciprocal
//! pivots, keeping divisions (4 times the latency of a product) out of the chains.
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

    /// J, zeroed, to be filled by [`super::System::jacobian`].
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
        match (self.ml, self.width) {
            (1, 3) => self.factor_tridiagonal(),
            (ml, w) => self.factor_banded(ml, w - 1 - ml),
        }
    }

    /// The twisted factorisation of a tridiagonal matrix, rows [a, d, c] for the columns
    /// i − 1, i, i + 1, meeting in row m = n/2. With r the reciprocal pivot, it leaves
    /// [a·r_{i−1}, r, c·r] above m (the multiplier for eliminating a, then the pivot and the
    /// back-substitution coefficient), [a·r, r, c·r_{i+1}] below m, and
    /// [a·r_{m−1}, r, c·r_{m+1}] in row m.
    fn factor_tridiagonal(&mut self) -> bool {
        let (rows, _) = self.lu.as_chunks_mut::<3>();
        let n = rows.len();
        if n == 0 {
            return true;
        }
        let m = n / 2;
        let mut good = true;
        let mut pivot = |p: f64| {
            good &= p > 0.0 && p.is_finite();
            1.0 / p
        };
        // The first and last rows have nothing to eliminate.
        if m > 0 {
            let [_, d, c] = rows[0];
            let r = pivot(d);
            rows[0] = [0.0, r, c * r];
        }
        if n - 1 > m {
            let [a, d, _] = rows[n - 1];
            let r = pivot(d);
            rows[n - 1] = [a * r, r, 0.0];
        }
        for k in 1..m {
            let [_, r_above, u_above] = rows[k - 1];
            let [a, d, c] = rows[k];
            let r = pivot(d - a * u_above);
            rows[k] = [a * r_above, r, c * r];
            let j = n - 1 - k;
            if j > m {
                let [l_below, r_below, _] = rows[j + 1];
                let [a, d, c] = rows[j];
                let r = pivot(d - c * l_below);
                rows[j] = [a * r, r, c * r_below];
            }
        }
        let [a, d, c] = rows[m];
        let (mut p, mut row) = (d, [0.0; 3]);
        if m > 0 {
            let [_, r_above, u_above] = rows[m - 1];
            p -= a * u_above;
            row[0] = a * r_above;
        }
        if m + 1 < n {
            let [l_below, r_below, _] = rows[m + 1];
            p -= c * l_below;
            row[2] = c * r_below;
        }
        row[1] = pivot(p);
        rows[m] = row;
        good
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

    /// Solves with the factors of [`BandLu::factor_tridiagonal`]: eliminations down to row
    /// m and up to it, then the substitutions out from it, each pair of rows one step of two
    /// independent chains.
    fn solve_tridiagonal(&self, x: &mut [f64]) -> bool {
        let (rows, _) = self.lu.as_chunks::<3>();
        let n = rows.len();
        if x.len() != n || self.lu.len() != 3 * n {
            return false;
        }
        if n == 0 {
            return true;
        }
        let m = n / 2;
        // The chains' last values are carried in registers: read back from x, each step
        // would wait for its store to forward.
        let (mut up, mut down) = (x[0], x[n - 1]);
        for k in 1..m {
            up = minus_product(x[k], rows[k][0], up);
            x[k] = up;
            let j = n - 1 - k;
            if j > m {
                down = minus_product(x[j], rows[j][2], down);
                x[j] = down;
            }
        }
        let mut t = x[m];
        if m > 0 {
            t -= rows[m][0] * up;
        }
        if m + 1 < n {
            t -= rows[m][2] * down;
        }
        x[m] = t * rows[m][1];
        (up, down) = (x[m], x[m]);
        for k in 1..=m {
            let i = m - k;
            up = minus_product(x[i] * rows[i][1], rows[i][2], up);
            x[i] = up;
            let j = m + k;
            if j < n {
                down = minus_product(x[j] * rows[j][1], rows[j][0], down);
                x[j] = down;
            }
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

/// c − a·b, the step of the substitutions' chains: one fused multiply-add where the build
/// targets a processor with it (x86-64-v3, `.cargo/config.toml`), which halves the latency of
/// each link of the chain and rounds once instead of twice; else a product and a difference.
#[inline(always)]
fn minus_product(c: f64, a: f64, b: f64) -> f64 {
    if cfg!(target_feature = "fma") {
        (-a).mul_add(b, c)
    } else {
        c - a * b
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
