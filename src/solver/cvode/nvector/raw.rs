//! The views of a vector's buffer that every kernel works on, and the element-wise loops
//! over them.
//!
//! Vectors may alias (CVODE calls `N_VLinearSum(a, x, b, y, y)`), so the kernels never
//! make overlapping slices: one mutable slice of the output, shared slices of the inputs
//! that are disjoint from it, and raw pointers for any other overlap. Every loop runs to
//! the shortest length of the vectors involved, so no access is out of bounds even if
//! vectors of different lengths were mixed.

use super::content::buffer;
use super::deferred::flush;
use std::ptr::null_mut;
use sundials_sys::N_Vector;

/// A vector's buffer, or a block of one: `len` doubles from `ptr`; `len` is 0 when there
/// is no buffer.
#[derive(Clone, Copy)]
pub(super) struct Raw {
    pub(super) ptr: *mut f64,
    pub(super) len: usize,
}

impl Raw {
    pub(super) const NONE: Raw = Raw { ptr: null_mut(), len: 0 };

    /// # Safety
    /// `i` is below `len`.
    #[inline(always)]
    pub(super) unsafe fn get(self, i: usize) -> f64 {
        // SAFETY: `ptr` points to `len` elements and `i < len` by the contract.
        unsafe { *self.ptr.add(i) }
    }

    /// # Safety
    /// `i` is below `len`.
    #[inline(always)]
    pub(super) unsafe fn set(self, i: usize, value: f64) {
        // SAFETY: as in `get`; nothing else reads element `i` while it is written.
        unsafe { *self.ptr.add(i) = value }
    }

    /// Elements `start .. start + len`.
    ///
    /// # Safety
    /// `start + len` is at most `self.len`.
    #[inline(always)]
    pub(super) unsafe fn block(self, start: usize, len: usize) -> Raw {
        if len == 0 {
            return Raw::NONE;
        }
        // SAFETY: per the contract, within the buffer (len > 0, so it exists).
        Raw { ptr: unsafe { self.ptr.add(start) }, len }
    }
}

/// A vector's buffer, once the deferred sums (see [`deferred`](super::deferred)) are done:
/// every operation and every access to the data goes through here.
///
/// # Safety
/// `v` is null or a vector of ours, not destroyed.
#[inline(always)]
pub(super) unsafe fn raw(v: N_Vector) -> Raw {
    flush();
    // SAFETY: per the contract.
    unsafe { buffer(v) }.0
}

/// Whether two buffers share no element.
#[inline(always)]
pub(super) fn disjoint(a: Raw, b: Raw) -> bool {
    let (a0, b0) = (a.ptr as usize, b.ptr as usize);
    a0 + 8 * a.len <= b0 || b0 + 8 * b.len <= a0
}

/// # Safety
/// `r` is a live buffer of at least `n` doubles that nothing else writes meanwhile.
#[inline(always)]
unsafe fn slice<'a>(r: Raw, n: usize) -> &'a [f64] {
    if n == 0 {
        return &[];
    }
    // SAFETY: per the contract; n > 0 means the pointer is non-null.
    unsafe { std::slice::from_raw_parts(r.ptr, n) }
}

/// # Safety
/// As [`slice()`], and nothing else reads or writes it meanwhile.
#[inline(always)]
unsafe fn slice_mut<'a>(r: Raw, n: usize) -> &'a mut [f64] {
    if n == 0 {
        return &mut [];
    }
    // SAFETY: per the contract.
    unsafe { std::slice::from_raw_parts_mut(r.ptr, n) }
}

/// z_i = f(x_i) for every i.
///
/// Vectors are either the same buffer or disjoint ones, so the kernels can work on
/// non-overlapping slices, which the compiler vectorises; any other overlap (possible only
/// through `N_VSetArrayPointer`) takes an element-wise loop on raw pointers.
///
/// # Safety
/// Live buffers, as [`raw`] gives them, or blocks of them.
#[inline(always)]
pub(super) unsafe fn map1(x: Raw, z: Raw, f: impl Fn(f64) -> f64) {
    let n = x.len.min(z.len);
    // SAFETY: n is within both buffers; a mutable slice is made only of a buffer that no
    // other slice covers.
    unsafe {
        if x.ptr == z.ptr {
            slice_mut(z, n).iter_mut().for_each(|z| *z = f(*z));
        } else if disjoint(x, z) {
            slice_mut(z, n).iter_mut().zip(slice(x, n)).for_each(|(z, &x)| *z = f(x));
        } else {
            (0..n).for_each(|i| z.set(i, f(x.get(i))));
        }
    }
}

/// z_i = f(x_i, y_i) for every i; see [`map1`] on aliasing.
///
/// # Safety
/// As [`map1`], for all three.
#[inline(always)]
pub(super) unsafe fn map2(x: Raw, y: Raw, z: Raw, f: impl Fn(f64, f64) -> f64) {
    let n = x.len.min(y.len).min(z.len);
    // SAFETY: as in map1; x and y may share a buffer, both only read.
    unsafe {
        if z.ptr == x.ptr && z.ptr == y.ptr {
            slice_mut(z, n).iter_mut().for_each(|z| *z = f(*z, *z));
        } else if z.ptr == x.ptr && disjoint(z, y) {
            slice_mut(z, n).iter_mut().zip(slice(y, n)).for_each(|(z, &y)| *z = f(*z, y));
        } else if z.ptr == y.ptr && disjoint(z, x) {
            slice_mut(z, n).iter_mut().zip(slice(x, n)).for_each(|(z, &x)| *z = f(x, *z));
        } else if disjoint(z, x) && disjoint(z, y) {
            let (x, y) = (slice(x, n), slice(y, n));
            slice_mut(z, n).iter_mut().zip(x.iter().zip(y)).for_each(|(z, (&x, &y))| *z = f(x, y));
        } else {
            (0..n).for_each(|i| z.set(i, f(x.get(i), y.get(i))));
        }
    }
}
