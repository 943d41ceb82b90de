//! The reductions: dot products, norms and minima. The sums keep [`LANES`] running sums
//! instead of one: they vectorise, and round differently from the C code's index-order sum,
//! by a few units in the last place. Maxima and minima are taken in index order, as in C.

use super::content::length;
use super::raw::{raw, Raw};
use crate::solver::LANES;
use sundials_sys::N_Vector;

/// Adds term(i) for i in `start..start + len` to `acc`, element i to lane (i − start) mod
/// [`LANES`]; with `start` a multiple of `LANES` that is lane i mod `LANES`.
#[inline(always)]
fn accumulate(acc: &mut [f64; LANES], start: usize, len: usize, term: impl Fn(usize) -> f64) {
    let full = len / LANES;
    for c in 0..full {
        let i = start + c * LANES;
        for (k, a) in acc.iter_mut().enumerate() {
            *a += term(i + k);
        }
    }
    for (a, i) in acc.iter_mut().zip(start + full * LANES..start + len) {
        *a += term(i);
    }
}

/// The lanes added pairwise.
#[inline(always)]
pub(super) fn total(acc: [f64; LANES]) -> f64 {
    let [a, b, c, d, e, f, g, h] = acc;
    ((a + b) + (c + d)) + ((e + f) + (g + h))
}

/// Σ_{i<n} term(i), in [`LANES`].
#[inline(always)]
fn lane_sum(n: usize, term: impl Fn(usize) -> f64) -> f64 {
    let mut acc = [0.0; LANES];
    accumulate(&mut acc, 0, n, term);
    total(acc)
}

/// SUNDIALS' `SUNRsqrt`: 0 for non-positive arguments.
#[inline(always)]
fn rsqrt(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else {
        x.sqrt()
    }
}

/// Σ x_i y_i over elements `start .. start + len`, added to `acc`.
///
/// # Safety
/// Live buffers of at least `start + len` elements.
#[inline(always)]
pub(super) unsafe fn dot_into(acc: &mut [f64; LANES], x: Raw, y: Raw, start: usize, len: usize) {
    // SAFETY: every i passed to the term is below start + len.
    accumulate(acc, start, len, |i| unsafe { x.get(i) * y.get(i) });
}

pub(super) unsafe extern "C" fn dot_prod(x: N_Vector, y: N_Vector) -> f64 {
    // SAFETY: ours.
    let (x, y) = unsafe { (raw(x), raw(y)) };
    let mut acc = [0.0; LANES];
    // SAFETY: within both lengths.
    unsafe { dot_into(&mut acc, x, y, 0, x.len.min(y.len)) };
    total(acc)
}

pub(super) unsafe extern "C" fn max_norm(x: N_Vector) -> f64 {
    // SAFETY: ours; `>` as in C, so a NaN entry is skipped the same way.
    unsafe { fold(x, 0.0, |max, x| if x.abs() > max { x.abs() } else { max }) }
}

/// Folds over one vector in index order.
///
/// # Safety
/// As [`raw`].
#[inline(always)]
unsafe fn fold(x: N_Vector, init: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
    // SAFETY: `x` is one of ours, per the contract.
    let x = unsafe { raw(x) };
    let mut acc = init;
    for i in 0..x.len {
        // SAFETY: i is below the length.
        acc = f(acc, unsafe { x.get(i) });
    }
    acc
}

/// Σ (x_i w_i)², over the elements of x and w.
///
/// # Safety
/// As [`raw`].
#[inline(always)]
unsafe fn weighted_squares(x: N_Vector, w: N_Vector) -> f64 {
    // SAFETY: both are ours, per the contract.
    let (x, w) = unsafe { (raw(x), raw(w)) };
    // SAFETY: i is below both lengths.
    lane_sum(x.len.min(w.len), |i| unsafe { (x.get(i) * w.get(i)) * (x.get(i) * w.get(i)) })
}

pub(super) unsafe extern "C" fn wrms_norm(x: N_Vector, w: N_Vector) -> f64 {
    // SAFETY: ours.
    unsafe { rsqrt(weighted_squares(x, w) / length(x) as f64) }
}

pub(super) unsafe extern "C" fn wrms_norm_mask(x: N_Vector, w: N_Vector, id: N_Vector) -> f64 {
    // SAFETY: ours.
    let (xr, w, id) = unsafe { (raw(x), raw(w), raw(id)) };
    let sum = lane_sum(xr.len.min(w.len).min(id.len), |i| {
        // SAFETY: i is below all three lengths.
        let (p, keep) = unsafe { (xr.get(i) * w.get(i), id.get(i) > 0.0) };
        if keep {
            p * p
        } else {
            0.0
        }
    });
    // SAFETY: ours.
    rsqrt(sum / unsafe { length(x) } as f64)
}

pub(super) unsafe extern "C" fn min(x: N_Vector) -> f64 {
    // SAFETY: ours. The C code starts from x_0; an empty vector gives SUNDIALS' BIG_REAL.
    let first = unsafe { raw(x) };
    if first.len == 0 {
        return f64::MAX;
    }
    // SAFETY: the length is at least 1.
    unsafe { fold(x, first.get(0), |m, x| if x < m { x } else { m }) }
}

pub(super) unsafe extern "C" fn wl2_norm(x: N_Vector, w: N_Vector) -> f64 {
    // SAFETY: ours.
    rsqrt(unsafe { weighted_squares(x, w) })
}

pub(super) unsafe extern "C" fn l1_norm(x: N_Vector) -> f64 {
    // SAFETY: ours.
    let x = unsafe { raw(x) };
    // SAFETY: i is below the length.
    lane_sum(x.len, |i| unsafe { x.get(i) }.abs())
}

pub(super) unsafe extern "C" fn min_quotient(num: N_Vector, denom: N_Vector) -> f64 {
    // SAFETY: ours.
    let (n, d) = unsafe { (raw(num), raw(denom)) };
    let mut min: Option<f64> = None;
    for i in 0..n.len.min(d.len) {
        // SAFETY: i is below both lengths.
        let (ni, di) = unsafe { (n.get(i), d.get(i)) };
        if di != 0.0 {
            let q = ni / di;
            // SUNMIN(min, q) as the C code has it, NaNs and signed zeros alike.
            min = Some(match min {
                Some(m) if m < q => m,
                _ => q,
            });
        }
    }
    min.unwrap_or(f64::MAX)
}
