//! The element-wise operations. Each does the same floating-point operations on each element
//! as `nvector_serial.c` 6.4.1, special cases included, so they agree with Debian's to the bit.
//! `N_VLinearSum`'s in-place unit sums may be held back ([`deferred`](super::deferred)) and
//! done later, with the same additions.

use super::deferred::defer;
use super::raw::{map1, map2, raw, Raw};
use std::ffi::c_int;
use sundials_sys::N_Vector;

/// z = a·x + b·y with the rounding of the C code, which factors the scalar out when
/// a = ±b with |a| ≠ 1 (its other special cases round as the general formula does).
///
/// # Safety
/// As [`map2`].
#[inline(always)]
unsafe fn lin(a: f64, x: Raw, b: f64, y: Raw, z: Raw) {
    // SAFETY: every branch passes `lin`'s own contract, which is `map2`'s, on.
    // A product with ±1 is exact, so the forms without it round as a·x + b·y does; they
    // save the multiplications in CVODE's most frequent sums.
    unsafe {
        if a == b && a.abs() != 1.0 {
            map2(x, y, z, |x, y| a * (x + y))
        } else if a == -b && a.abs() != 1.0 {
            map2(x, y, z, |x, y| a * (x - y))
        } else if a == 1.0 && b == 1.0 {
            map2(x, y, z, |x, y| x + y)
        } else if a == 1.0 && b == -1.0 {
            map2(x, y, z, |x, y| x - y)
        } else if a == 1.0 {
            map2(x, y, z, |x, y| x + b * y)
        } else if b == 1.0 {
            map2(x, y, z, |x, y| a * x + y)
        } else {
            map2(x, y, z, |x, y| a * x + b * y)
        }
    }
}

pub(super) unsafe extern "C" fn linear_sum(a: f64, x: N_Vector, b: f64, y: N_Vector, z: N_Vector) {
    // SAFETY: our vectors.
    unsafe {
        if a == 1.0 && b == 1.0 && x == z && defer(x, y) {
            return;
        }
        lin(a, raw(x), b, raw(y), raw(z))
    }
}

pub(super) unsafe extern "C" fn constant(c: f64, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(z), raw(z), |_| c) }
}

pub(super) unsafe extern "C" fn prod(x: N_Vector, y: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map2(raw(x), raw(y), raw(z), |x, y| x * y) }
}

pub(super) unsafe extern "C" fn div(x: N_Vector, y: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map2(raw(x), raw(y), raw(z), |x, y| x / y) }
}

pub(super) unsafe extern "C" fn scale(c: f64, x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| c * x) }
}

pub(super) unsafe extern "C" fn abs(x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), f64::abs) }
}

pub(super) unsafe extern "C" fn inv(x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| 1.0 / x) }
}

pub(super) unsafe extern "C" fn add_const(x: N_Vector, b: f64, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| x + b) }
}

pub(super) unsafe extern "C" fn compare(c: f64, x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| if x.abs() >= c { 1.0 } else { 0.0 }) }
}

pub(super) unsafe extern "C" fn inv_test(x: N_Vector, z: N_Vector) -> c_int {
    // SAFETY: ours; entries of z where x is zero are left as they were, as in C.
    let (x, z) = unsafe { (raw(x), raw(z)) };
    let mut no_zero = true;
    for i in 0..x.len.min(z.len) {
        // SAFETY: i is below both lengths.
        unsafe {
            let xi = x.get(i);
            if xi == 0.0 {
                no_zero = false;
            } else {
                z.set(i, 1.0 / xi);
            }
        }
    }
    no_zero.into()
}

pub(super) unsafe extern "C" fn constr_mask(c: N_Vector, x: N_Vector, m: N_Vector) -> c_int {
    // SAFETY: ours.
    let (c, x, m) = unsafe { (raw(c), raw(x), raw(m)) };
    let mut violated = false;
    for i in 0..c.len.min(x.len).min(m.len) {
        // SAFETY: i is below all three lengths.
        unsafe {
            let (ci, xi) = (c.get(i), x.get(i));
            // |c| = 2: x > 0 (or < 0) required; |c| = 1: x ≥ 0 (or ≤ 0).
            let bad = ci != 0.0 && ((ci.abs() > 1.5 && xi * ci <= 0.0) || (ci.abs() > 0.5 && xi * ci < 0.0));
            m.set(i, if bad { 1.0 } else { 0.0 });
            violated |= bad;
        }
    }
    (!violated).into()
}
