//! The fused operations (several terms or several vectors in one call) and the vector-array
//! ones. Those that write vectors do the C code's arithmetic element by element, so they agree
//! with Debian's to the bit; the dot products and norms are summed as the single ones
//! ([`reductions`](super::reductions)) sum them. The fused ones pass over memory once, a
//! [`BLOCK`] at a time. A count below 1 gives −1, as in C, and so does a null array.

use super::elementwise::{constant, linear_sum, scale};
use super::raw::{map1, map2, raw, Raw};
use super::reductions::{dot_into, total, wrms_norm, wrms_norm_mask};
use crate::solver::LANES;
use std::ffi::c_int;
use sundials_sys::N_Vector;

/// Elements per block in the fused operations, which apply all their terms to one block
/// before the next: the block of the vector they share stays in L1 cache (4 KiB), so each
/// vector passes through memory once rather than once per term. A multiple of [`LANES`].
const BLOCK: usize = 512;

/// Calls `body(start, len)` for consecutive blocks that cover `0..n`.
#[inline(always)]
fn blocks(n: usize, mut body: impl FnMut(usize, usize)) {
    let mut start = 0;
    while start < n {
        let len = BLOCK.min(n - start);
        body(start, len);
        start += len;
    }
}

/// A C array of `n` vectors, or None when `n` < 1 or the array is null (the C kernels' −1).
///
/// # Safety
/// A non-null `p` points at `n` vectors.
unsafe fn array<'a>(n: c_int, p: *mut N_Vector) -> Option<&'a [N_Vector]> {
    if n < 1 || p.is_null() {
        return None;
    }
    // SAFETY: per the contract.
    Some(unsafe { std::slice::from_raw_parts(p, n as usize) })
}

/// As [`array()`], for `n` scalars.
///
/// # Safety
/// A non-null `p` points at `n` doubles.
unsafe fn scalars<'a>(n: c_int, p: *mut f64) -> Option<&'a mut [f64]> {
    if n < 1 || p.is_null() {
        return None;
    }
    // SAFETY: per the contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n as usize) })
}

/// The fused operations' return code: 0, or −1 when an argument is missing.
fn status(body: impl FnOnce() -> Option<()>) -> c_int {
    if body().is_some() {
        0
    } else {
        -1
    }
}

/// The buffers of a C array of vectors.
///
/// # Safety
/// Our vectors.
unsafe fn raws(v: &[N_Vector]) -> Vec<Raw> {
    // SAFETY: per the contract.
    v.iter().map(|&v| unsafe { raw(v) }).collect()
}

/// The shortest length among `v`, or 0.
fn shortest(v: &[Raw]) -> usize {
    v.iter().map(|r| r.len).min().unwrap_or(0)
}

/// z = Σ c_j x_j in one pass over memory, with the C code's cases: one term is a scale,
/// two a linear sum; for more, z = c_0 x_0 (skipped when z is x_0 and c_0 = 1), then
/// z += c_j x_j for each j in turn, element by element as in C, a block at a time.
///
/// # Safety
/// Our vectors; z may alias x_0 only, as in C.
unsafe fn combine(c: &[f64], x: &[N_Vector], z: N_Vector) {
    // SAFETY: our vectors; every block is within the shortest vector.
    unsafe {
        match (c, x) {
            ([c0], [x0]) => scale(*c0, *x0, z),
            ([c0, c1], [x0, x1]) => linear_sum(*c0, *x0, *c1, *x1, z),
            _ => {
                let (xs, z) = (raws(x), raw(z));
                let n = shortest(&xs).min(z.len);
                blocks(n, |start, len| {
                    let zb = z.block(start, len);
                    for (j, (&cj, xj)) in c.iter().zip(&xs).enumerate() {
                        let xb = xj.block(start, len);
                        if j == 0 {
                            if !(xj.ptr == z.ptr && cj == 1.0) {
                                map1(xb, zb, |x| cj * x);
                            }
                        } else {
                            map2(xb, zb, zb, |x, z| z + cj * x);
                        }
                    }
                });
            }
        }
    }
}

pub(super) unsafe extern "C" fn linear_combination(nvec: c_int, c: *mut f64, x: *mut N_Vector, z: N_Vector) -> c_int {
    // SAFETY: nvec scalars and vectors, ours.
    status(|| unsafe {
        combine(scalars(nvec, c)?, array(nvec, x)?, z);
        Some(())
    })
}

/// z_j = a_j x + y_j for every j, in one pass over memory: all j for one block of x, then
/// the next block. Each element is computed as in C, so the result is the C code's, whether
/// or not z_j is y_j.
///
/// CVODE adds its projection's correction to the history array after every projected step.
/// When the projection changed nothing, x is zero; when it clipped a few cells, x is zero but
/// beside them (`FiniteVolume::project_bounds` keeps the correction there). With z_j = y_j a
/// zero of x changes no value (a zero's sign aside), so only the span of x's nonzero elements
/// is visited, none if there is none: at N = 20 000 that is a few dozen elements instead of
/// q + 1 passes over the whole history.
///
/// # Safety
/// Our vectors; a, y and z of one length.
unsafe fn scale_add(a: &[f64], x: N_Vector, y: &[N_Vector], z: &[N_Vector]) {
    // SAFETY: ours; every block is within the shortest vector.
    unsafe {
        let (x, ys, zs) = (raw(x), raws(y), raws(z));
        let n = shortest(&ys).min(shortest(&zs)).min(x.len);
        let in_place = ys.iter().zip(&zs).all(|(y, z)| y.ptr == z.ptr);
        let span = if in_place && a.iter().all(|a| a.is_finite()) {
            match support(x, n) {
                Some(span) => span,
                None => return,
            }
        } else {
            0..n
        };
        blocks(span.len(), |offset, len| {
            let start = span.start + offset;
            let xb = x.block(start, len);
            for ((&aj, yj), zj) in a.iter().zip(&ys).zip(&zs) {
                map2(xb, yj.block(start, len), zj.block(start, len), |x, y| aj * x + y);
            }
        });
    }
}

/// The smallest range of `x[..n]`, in whole chunks of [`LANES`] elements, outside which every
/// element is zero; `None` if all are. A dense x costs a chunk from each end.
///
/// # Safety
/// `x` holds at least `n` elements.
unsafe fn support(x: Raw, n: usize) -> Option<std::ops::Range<usize>> {
    // Each chunk without an early exit, so that its comparisons vectorise.
    // SAFETY: every index is below n.
    let nonzero = |c: usize| (c * LANES..n.min((c + 1) * LANES)).fold(false, |nz, i| nz | (unsafe { x.get(i) } != 0.0));
    let chunks = n.div_ceil(LANES);
    let first = (0..chunks).find(|&c| nonzero(c))?;
    let last = (first..chunks).rev().find(|&c| nonzero(c)).unwrap_or(first);
    Some(first * LANES..n.min((last + 1) * LANES))
}

pub(super) unsafe extern "C" fn scale_add_multi(
    nvec: c_int,
    a: *mut f64,
    x: N_Vector,
    y: *mut N_Vector,
    z: *mut N_Vector,
) -> c_int {
    // SAFETY: nvec scalars and two arrays of nvec vectors, ours.
    status(|| unsafe {
        scale_add(scalars(nvec, a)?, x, array(nvec, y)?, array(nvec, z)?);
        Some(())
    })
}

pub(super) unsafe extern "C" fn dot_prod_multi(nvec: c_int, x: N_Vector, y: *mut N_Vector, dots: *mut f64) -> c_int {
    // SAFETY: nvec vectors, ours, and nvec output scalars. One pass over x: every product
    // for a block, then the next block; with blocks a multiple of LANES long, each dot
    // product is summed exactly as `dot_prod` sums it.
    status(|| unsafe {
        let (x, ys, dots) = (raw(x), raws(array(nvec, y)?), scalars(nvec, dots)?);
        let mut acc = vec![[0.0; LANES]; ys.len()];
        blocks(shortest(&ys).min(x.len), |start, len| {
            for (a, &y) in acc.iter_mut().zip(&ys) {
                dot_into(a, x, y, start, len);
            }
        });
        for (d, a) in dots.iter_mut().zip(acc) {
            *d = total(a);
        }
        Some(())
    })
}

pub(super) unsafe extern "C" fn linear_sum_vector_array(
    nvec: c_int,
    a: f64,
    x: *mut N_Vector,
    b: f64,
    y: *mut N_Vector,
    z: *mut N_Vector,
) -> c_int {
    // SAFETY: three arrays of nvec vectors, ours.
    status(|| unsafe {
        for ((&x, &y), &z) in array(nvec, x)?.iter().zip(array(nvec, y)?).zip(array(nvec, z)?) {
            linear_sum(a, x, b, y, z);
        }
        Some(())
    })
}

pub(super) unsafe extern "C" fn scale_vector_array(
    nvec: c_int,
    c: *mut f64,
    x: *mut N_Vector,
    z: *mut N_Vector,
) -> c_int {
    // SAFETY: nvec scalars and two arrays of nvec vectors, ours.
    status(|| unsafe {
        for ((&c, &x), &z) in scalars(nvec, c)?.iter().zip(array(nvec, x)?).zip(array(nvec, z)?) {
            scale(c, x, z);
        }
        Some(())
    })
}

pub(super) unsafe extern "C" fn const_vector_array(nvec: c_int, c: f64, z: *mut N_Vector) -> c_int {
    // SAFETY: nvec vectors, ours.
    status(|| unsafe {
        array(nvec, z)?.iter().for_each(|&z| constant(c, z));
        Some(())
    })
}

pub(super) unsafe extern "C" fn wrms_norm_vector_array(
    nvec: c_int,
    x: *mut N_Vector,
    w: *mut N_Vector,
    nrm: *mut f64,
) -> c_int {
    // SAFETY: two arrays of nvec vectors, ours, and nvec output scalars.
    status(|| unsafe {
        for ((&x, &w), n) in array(nvec, x)?.iter().zip(array(nvec, w)?).zip(scalars(nvec, nrm)?) {
            *n = wrms_norm(x, w);
        }
        Some(())
    })
}

pub(super) unsafe extern "C" fn wrms_norm_mask_vector_array(
    nvec: c_int,
    x: *mut N_Vector,
    w: *mut N_Vector,
    id: N_Vector,
    nrm: *mut f64,
) -> c_int {
    // SAFETY: two arrays of nvec vectors, ours, and nvec output scalars.
    status(|| unsafe {
        for ((&x, &w), n) in array(nvec, x)?.iter().zip(array(nvec, w)?).zip(scalars(nvec, nrm)?) {
            *n = wrms_norm_mask(x, w, id);
        }
        Some(())
    })
}

/// Entry `j` of a C array of `n` arrays of vectors, each of length `len`.
///
/// # Safety
/// A non-null `p` points at `n` arrays of `len` vectors each.
unsafe fn nested<'a>(n: c_int, p: *mut *mut N_Vector, j: usize, len: c_int) -> Option<&'a [N_Vector]> {
    if p.is_null() || j >= n.max(0) as usize {
        return None;
    }
    // SAFETY: j < n, per the contract.
    unsafe { array(len, *p.add(j)) }
}

pub(super) unsafe extern "C" fn scale_add_multi_vector_array(
    nvec: c_int,
    nsum: c_int,
    a: *mut f64,
    x: *mut N_Vector,
    y: *mut *mut N_Vector,
    z: *mut *mut N_Vector,
) -> c_int {
    // SAFETY: nsum scalars, nvec vectors x, and nsum arrays Y[j], Z[j] of nvec vectors
    // each, all ours: Z[j][i] = a_j·X[i] + Y[j][i], for each i one fused pass over X[i].
    status(|| unsafe {
        let a = scalars(nsum, a)?;
        let (mut ys, mut zs) = (Vec::with_capacity(a.len()), Vec::with_capacity(a.len()));
        for (i, &xi) in array(nvec, x)?.iter().enumerate() {
            ys.clear();
            zs.clear();
            for j in 0..a.len() {
                ys.push(*nested(nsum, y, j, nvec)?.get(i)?);
                zs.push(*nested(nsum, z, j, nvec)?.get(i)?);
            }
            scale_add(a, xi, &ys, &zs);
        }
        Some(())
    })
}

pub(super) unsafe extern "C" fn linear_combination_vector_array(
    nvec: c_int,
    nsum: c_int,
    c: *mut f64,
    x: *mut *mut N_Vector,
    z: *mut N_Vector,
) -> c_int {
    // SAFETY: nsum scalars, nsum arrays X[j] of nvec vectors, and nvec vectors z, all
    // ours: Z[i] = Σ_j c_j X[j][i], where Z[i] may alias X[0][i] only, as in C.
    status(|| unsafe {
        let c = scalars(nsum, c)?;
        let mut column = Vec::with_capacity(c.len());
        for (i, &zi) in array(nvec, z)?.iter().enumerate() {
            column.clear();
            for j in 0..c.len() {
                column.push(*nested(nsum, x, j, nvec)?.get(i)?);
            }
            combine(c, &column, zi);
        }
        Some(())
    })
}
