//! The in-place sums that [`linear_sum`](super::elementwise::linear_sum) holds back, and
//! CVODE's predictor triangle among them done in one pass: see [`Deferred`].

use super::content::buffer;
use super::raw::{disjoint, map2, Raw};
use crate::solver::LANES;
use std::cell::Cell;
use sundials_sys::N_Vector;

/// The in-place sums x ← x + y that [`linear_sum`](super::elementwise::linear_sum) has
/// deferred, in order, until any other operation or access to a vector's data
/// ([`raw`](super::raw::raw), [`destroy`], [`set_array_pointer`]).
///
/// CVODE's predictor (`cvPredict`) applies the Pascal triangle to its history array
/// z_0 … z_q at every step, as q(q+1)/2 separate sums: for k = 1 … q, for j = q … k,
/// z_{j−1} ← z_{j−1} + z_j. Run one by one they pass over memory q(q+1)/2 times (a third
/// of all vector traffic at q = 5); [`flush`] recognises the triangle and does it in one
/// pass, each element's additions in the same order, so to the bit the same result.
/// Anything else deferred runs one sum at a time, as it would have.
///
/// Only owned buffers are deferred: nothing but [`destroy`] and [`set_array_pointer`] frees
/// them, and both flush first. The list is per thread: a vector's operations all run on the
/// thread of its integrator, which holds SUNDIALS pointers and so is not `Send`.
///
/// [`destroy`]: super::content::destroy
/// [`set_array_pointer`]: super::content::set_array_pointer
struct Deferred {
    sums: [Cell<(Raw, Raw)>; DEFERRED],
    len: Cell<usize>,
}

/// The longest triangle fused: q = 5, BDF's highest order (Adams' higher orders run
/// their sums one at a time).
const DEFERRED: usize = 15;

#[cfg(test)]
thread_local! {
    /// Triangles of order 2 or more fused on this thread, for the tests.
    pub(super) static FUSED: Cell<usize> = const { Cell::new(0) };
}

thread_local! {
    static PENDING: Deferred = const {
        Deferred { sums: [const { Cell::new((Raw::NONE, Raw::NONE)) }; DEFERRED], len: Cell::new(0) }
    };
}

/// Defers x ← x + y if x and y are distinct owned buffers of one length, first doing what
/// is deferred if the list is full; returns whether it did.
///
/// # Safety
/// Our vectors.
pub(super) unsafe fn defer(x: N_Vector, y: N_Vector) -> bool {
    // SAFETY: our vectors.
    let ((xr, x_owned), (yr, y_owned)) = unsafe { (buffer(x), buffer(y)) };
    if !(x_owned && y_owned && xr.len == yr.len && xr.len > 0 && disjoint(xr, yr)) {
        return false;
    }
    PENDING
        .try_with(|p| {
            if p.len.get() == DEFERRED {
                flush();
            }
            let len = p.len.get();
            p.sums[len].set((xr, yr));
            p.len.set(len + 1);
        })
        .is_ok()
}

/// Does the deferred sums.
pub(super) fn flush() {
    let _ = PENDING.try_with(|p| {
        let len = p.len.replace(0);
        if len == 0 {
            return;
        }
        let mut sums = [(Raw::NONE, Raw::NONE); DEFERRED];
        sums.iter_mut().zip(&p.sums).for_each(|(s, c)| *s = c.get());
        let mut rest = &sums[..len];
        while !rest.is_empty() {
            let done = match triangle(rest) {
                // SAFETY (below): `triangle` found distinct disjoint live buffers of one length.
                Some((q, v)) => {
                    #[cfg(test)]
                    if q > 1 {
                        FUSED.with(|f| f.set(f.get() + 1));
                    }
                    // SAFETY: as above.
                    unsafe { pascal(&v[..=q]) }
                }
                None => {
                    let (x, y) = rest[0];
                    // SAFETY: distinct disjoint live buffers of one length (`defer`).
                    unsafe { map2(x, y, x, |x, y| x + y) };
                    1
                }
            };
            rest = &rest[done..];
        }
    });
}

/// If `sums` starts with a whole predictor triangle of order q (see [`Deferred`]): q and
/// its vectors z_0 … z_q, all distinct.
fn triangle(sums: &[(Raw, Raw)]) -> Option<(usize, [Raw; 6])> {
    // The first q sums are z_{q−1} += z_q, z_{q−2} += z_{q−1}, …, z_0 += z_1.
    let mut q = 1;
    while q < sums.len() && q < 5 && sums[q].1.ptr == sums[q - 1].0.ptr {
        q += 1;
    }
    if sums.len() < q * (q + 1) / 2 {
        return None;
    }
    let mut z = [Raw::NONE; 6];
    z[q] = sums[0].1;
    for (i, s) in sums[..q].iter().enumerate() {
        z[q - 1 - i] = s.0;
    }
    let distinct = (0..=q).all(|i| (0..i).all(|j| z[i].ptr != z[j].ptr));
    let mut expected = (1..=q).flat_map(|k| (k..=q).rev().map(move |j| (j - 1, j)));
    let whole = sums.iter().zip(&mut expected).all(|(s, (a, b))| s.0.ptr == z[a].ptr && s.1.ptr == z[b].ptr);
    (distinct && whole && expected.next().is_none()).then_some((q, z))
}

/// The predictor triangle on z_0 … z_q in one pass; returns the number of sums it stands for.
///
/// # Safety
/// Distinct, pairwise disjoint live buffers of one length, 2 to 6 of them.
unsafe fn pascal(z: &[Raw]) -> usize {
    let q = z.len() - 1;
    // SAFETY: per the contract.
    unsafe {
        match z.len() {
            2 => pascal_n::<2>(z),
            3 => pascal_n::<3>(z),
            4 => pascal_n::<4>(z),
            5 => pascal_n::<5>(z),
            _ => pascal_n::<6>(z),
        }
    }
    q * (q + 1) / 2
}

/// [`pascal`] for M = q + 1 vectors, [`LANES`] elements at a time in registers.
///
/// # Safety
/// As [`pascal`], with `z.len()` = M.
#[inline(always)]
unsafe fn pascal_n<const M: usize>(z: &[Raw]) {
    let n = z[0].len;
    let mut v = [Raw::NONE; M];
    v.copy_from_slice(&z[..M]);
    // SAFETY: every index is below n, the buffers' common length.
    unsafe {
        let mut i = 0;
        while i + LANES <= n {
            pascal_block::<M, LANES>(&v, i);
            i += LANES;
        }
        while i < n {
            pascal_block::<M, 1>(&v, i);
            i += 1;
        }
    }
}

/// Elements i … i + W of the triangle: loaded once, added in the order of the C loops,
/// stored once (z_q is only read).
///
/// # Safety
/// As [`pascal_n`], with i + W at most the length.
#[inline(always)]
unsafe fn pascal_block<const M: usize, const W: usize>(v: &[Raw; M], i: usize) {
    let mut r = [[0.0; W]; M];
    // SAFETY: per the contract.
    unsafe {
        for (rj, vj) in r.iter_mut().zip(v) {
            for (l, x) in rj.iter_mut().enumerate() {
                *x = vj.get(i + l);
            }
        }
        for k in 1..M {
            for j in (k..M).rev() {
                let (low, high) = r.split_at_mut(j);
                low[j - 1].iter_mut().zip(&high[0]).for_each(|(a, b)| *a += b);
            }
        }
        for (rj, vj) in r.iter().zip(v).take(M - 1) {
            for (l, &x) in rj.iter().enumerate() {
                vj.set(i + l, x);
            }
        }
    }
}
