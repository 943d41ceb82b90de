//! A serial `N_Vector` implemented in Rust over one contiguous `f64` buffer.
//!
//! Debian's NVECTOR_SERIAL is compiled at -O0; every O(N) operation CVODE and ARKODE
//! perform goes through this table instead. The element-wise kernels, fused ones included,
//! do the same floating-point operations on each element as `nvector_serial.c` 6.4.1,
//! special cases included, so they agree with Debian's to the bit. The sums (dot products
//! and norms) keep [`LANES`] running sums instead of one: they vectorise, and round
//! differently from the C code's index-order sum, by a few units in the last place.
//!
//! Vectors may alias (CVODE calls `N_VLinearSum(a, x, b, y, y)`), so the kernels never
//! make overlapping slices: one mutable slice of the output, shared slices of the inputs
//! that are disjoint from it, and raw pointers for any other overlap. Every loop runs to
//! the shortest length of the vectors involved, so no access is out of bounds even if
//! vectors of different lengths were mixed. Nothing here can panic: no `extern "C"`
//! function may unwind.

use crate::solver::LANES;
use std::cell::Cell;
use std::ffi::c_int;
use std::ptr::null_mut;
use sundials_sys as sys;
use sys::N_Vector;

/// What a vector's `content` points at: `len` doubles at `data`. `owned` buffers were
/// allocated here as a `Box<[f64]>`; one installed by `N_VSetArrayPointer` is borrowed.
struct Content {
    data: *mut f64,
    len: usize,
    owned: bool,
}

/// Creates a vector holding a copy of `values`, or null if SUNDIALS cannot allocate the shell.
///
/// # Safety
/// `ctx` must be a live SUNDIALS context that outlives the vector and its clones.
pub(super) unsafe fn new(values: &[f64], ctx: sys::SUNContext) -> N_Vector {
    // SAFETY: per the contract, a live context; N_VNewEmpty zeroes the ops table.
    let v = unsafe { sys::N_VNewEmpty(ctx) };
    if v.is_null() {
        return null_mut();
    }
    // SAFETY: `v` is a fresh shell with an ops table and no content.
    unsafe {
        set_ops(&mut *(*v).ops);
        (*v).content = owned_content(values.to_vec().into_boxed_slice());
    }
    v
}

fn owned_content(buffer: Box<[f64]>) -> *mut std::ffi::c_void {
    let len = buffer.len();
    let data = Box::into_raw(buffer) as *mut f64;
    Box::into_raw(Box::new(Content { data, len, owned: true })) as *mut _
}

fn set_ops(o: &mut sys::_generic_N_Vector_Ops) {
    o.nvgetvectorid = Some(get_id);
    o.nvclone = Some(clone);
    o.nvcloneempty = Some(clone_empty);
    o.nvdestroy = Some(destroy);
    o.nvspace = Some(space);
    o.nvgetarraypointer = Some(get_array_pointer);
    o.nvsetarraypointer = Some(set_array_pointer);
    o.nvgetlength = Some(get_length);
    o.nvlinearsum = Some(linear_sum);
    o.nvconst = Some(constant);
    o.nvprod = Some(prod);
    o.nvdiv = Some(div);
    o.nvscale = Some(scale);
    o.nvabs = Some(abs);
    o.nvinv = Some(inv);
    o.nvaddconst = Some(add_const);
    o.nvdotprod = Some(dot_prod);
    o.nvmaxnorm = Some(max_norm);
    o.nvwrmsnorm = Some(wrms_norm);
    o.nvwrmsnormmask = Some(wrms_norm_mask);
    o.nvmin = Some(min);
    o.nvwl2norm = Some(wl2_norm);
    o.nvl1norm = Some(l1_norm);
    o.nvcompare = Some(compare);
    o.nvinvtest = Some(inv_test);
    o.nvconstrmask = Some(constr_mask);
    o.nvminquotient = Some(min_quotient);
    o.nvlinearcombination = Some(linear_combination);
    o.nvscaleaddmulti = Some(scale_add_multi);
    o.nvdotprodmulti = Some(dot_prod_multi);
    o.nvlinearsumvectorarray = Some(linear_sum_vector_array);
    o.nvscalevectorarray = Some(scale_vector_array);
    o.nvconstvectorarray = Some(const_vector_array);
    o.nvwrmsnormvectorarray = Some(wrms_norm_vector_array);
    o.nvwrmsnormmaskvectorarray = Some(wrms_norm_mask_vector_array);
    o.nvscaleaddmultivectorarray = Some(scale_add_multi_vector_array);
    o.nvlinearcombinationvectorarray = Some(linear_combination_vector_array);
}

/// A vector's buffer, or a block of one: `len` doubles from `ptr`; `len` is 0 when there
/// is no buffer.
#[derive(Clone, Copy)]
struct Raw {
    ptr: *mut f64,
    len: usize,
}

impl Raw {
    const NONE: Raw = Raw { ptr: null_mut(), len: 0 };

    /// # Safety
    /// `i` is below `len`.
    #[inline(always)]
    unsafe fn get(self, i: usize) -> f64 {
        // SAFETY: `ptr` points to `len` elements and `i < len` by the contract.
        unsafe { *self.ptr.add(i) }
    }

    /// # Safety
    /// `i` is below `len`.
    #[inline(always)]
    unsafe fn set(self, i: usize, value: f64) {
        // SAFETY: as in `get`; nothing else reads element `i` while it is written.
        unsafe { *self.ptr.add(i) = value }
    }

    /// Elements `start .. start + len`.
    ///
    /// # Safety
    /// `start + len` is at most `self.len`.
    #[inline(always)]
    unsafe fn block(self, start: usize, len: usize) -> Raw {
        if len == 0 {
            return Raw::NONE;
        }
        // SAFETY: per the contract, within the buffer (len > 0, so it exists).
        Raw { ptr: unsafe { self.ptr.add(start) }, len }
    }
}

/// A vector's buffer, once the deferred sums (see [`Deferred`]) are done: every operation
/// and every access to the data goes through here.
///
/// # Safety
/// `v` is null or a vector made by this module and not destroyed.
#[inline(always)]
unsafe fn raw(v: N_Vector) -> Raw {
    flush();
    // SAFETY: per the contract.
    unsafe { buffer(v) }.0
}

/// A vector's buffer as it is (the deferred sums not done), and whether it is owned.
///
/// # Safety
/// As [`raw`].
#[inline(always)]
unsafe fn buffer(v: N_Vector) -> (Raw, bool) {
    if v.is_null() {
        return (Raw::NONE, false);
    }
    // SAFETY: our vectors' content is null or a `Content`.
    match unsafe { ((*v).content as *const Content).as_ref() } {
        Some(c) if !c.data.is_null() => (Raw { ptr: c.data, len: c.len }, c.owned),
        _ => (Raw::NONE, false),
    }
}

/// Whether two buffers share no element.
#[inline(always)]
fn disjoint(a: Raw, b: Raw) -> bool {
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
/// As [`slice`], and nothing else reads or writes it meanwhile.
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
/// Vectors are either the same buffer or disjoint ones, so the kernels below can work on
/// non-overlapping slices, which the compiler vectorises; any other overlap (possible only
/// through `N_VSetArrayPointer`) takes an element-wise loop on raw pointers.
///
/// # Safety
/// Live buffers, as [`raw`] gives them, or blocks of them.
#[inline(always)]
unsafe fn map1(x: Raw, z: Raw, f: impl Fn(f64) -> f64) {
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
unsafe fn map2(x: Raw, y: Raw, z: Raw, f: impl Fn(f64, f64) -> f64) {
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
fn total(acc: [f64; LANES]) -> f64 {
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

/// As [`array`], for `n` scalars.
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

unsafe extern "C" fn get_id(_v: N_Vector) -> sys::N_Vector_ID {
    sys::N_Vector_ID_SUNDIALS_NVEC_CUSTOM
}

/// A new shell with `w`'s context and ops and the given content, or null.
///
/// # Safety
/// `w` is a live vector made by this module.
unsafe fn shell(w: N_Vector, content: impl FnOnce() -> *mut std::ffi::c_void) -> N_Vector {
    // SAFETY: `w` is live, so its context is.
    let v = unsafe { sys::N_VNewEmpty((*w).sunctx) };
    if v.is_null() {
        return null_mut();
    }
    // SAFETY: both vectors are live; N_VCopyOps fails only for missing ops tables.
    if unsafe { sys::N_VCopyOps(w, v) } != 0 {
        // SAFETY: `v` is the shell just made, without content, and nothing else holds it.
        unsafe { sys::N_VFreeEmpty(v) };
        return null_mut();
    }
    // SAFETY: `v` is a fresh shell without content.
    unsafe { (*v).content = content() };
    v
}

unsafe extern "C" fn clone(w: N_Vector) -> N_Vector {
    if w.is_null() {
        return null_mut();
    }
    // SAFETY: `w` is one of ours; the clone gets its own zeroed buffer of the same length.
    let len = unsafe { length(w) };
    // SAFETY: `w` is live and ours, as `shell` requires.
    unsafe { shell(w, || owned_content(vec![0.0; len].into_boxed_slice())) }
}

unsafe extern "C" fn clone_empty(w: N_Vector) -> N_Vector {
    if w.is_null() {
        return null_mut();
    }
    // SAFETY: as in `clone`; the new vector has a length but no buffer yet.
    let len = unsafe { length(w) };
    // SAFETY: `w` is live and ours, as `shell` requires.
    unsafe { shell(w, || Box::into_raw(Box::new(Content { data: null_mut(), len, owned: false })) as *mut _) }
}

/// The length a vector reports, whether or not it has a buffer.
///
/// # Safety
/// As [`raw`].
unsafe fn length(v: N_Vector) -> usize {
    // SAFETY: our vectors' content is null or a `Content`.
    unsafe { ((*v).content as *const Content).as_ref() }.map_or(0, |c| c.len)
}

/// Frees an owned buffer.
///
/// # Safety
/// `c.data` was made by `owned_content` and is not used again.
unsafe fn free_buffer(c: &Content) {
    if c.owned && !c.data.is_null() {
        // SAFETY: it came from Box::into_raw of a `Box<[f64]>` of `c.len` elements.
        drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(c.data, c.len)) });
    }
}

unsafe extern "C" fn destroy(v: N_Vector) {
    if v.is_null() {
        return;
    }
    // The deferred sums may write this buffer.
    flush();
    // SAFETY: one of ours: the content came from Box::into_raw and is taken exactly once
    // (the pointer is cleared), then N_VFreeEmpty frees the ops table and the shell.
    unsafe {
        let content = std::mem::replace(&mut (*v).content, null_mut()) as *mut Content;
        if !content.is_null() {
            let content = Box::from_raw(content);
            free_buffer(&content);
        }
        sys::N_VFreeEmpty(v);
    }
}

unsafe extern "C" fn space(v: N_Vector, lrw: *mut sys::sunindextype, liw: *mut sys::sunindextype) {
    // SAFETY: SUNDIALS passes writable outputs; null ones are skipped.
    unsafe {
        if let Some(lrw) = lrw.as_mut() {
            *lrw = length(v) as sys::sunindextype;
        }
        if let Some(liw) = liw.as_mut() {
            *liw = 1;
        }
    }
}

unsafe extern "C" fn get_array_pointer(v: N_Vector) -> *mut f64 {
    // SAFETY: one of ours.
    unsafe { raw(v) }.ptr
}

unsafe extern "C" fn set_array_pointer(data: *mut f64, v: N_Vector) {
    // The deferred sums may write the buffer about to be freed.
    flush();
    // SAFETY: one of ours; an owned buffer is freed before it is replaced, and the caller
    // keeps the new one alive for the vector's lifetime (SUNDIALS' contract for this op).
    unsafe {
        if let Some(c) = ((*v).content as *mut Content).as_mut() {
            if c.len > 0 {
                free_buffer(c);
                c.data = data;
                c.owned = false;
            }
        }
    }
}

unsafe extern "C" fn get_length(v: N_Vector) -> sys::sunindextype {
    // SAFETY: one of ours.
    unsafe { length(v) as sys::sunindextype }
}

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

unsafe extern "C" fn linear_sum(a: f64, x: N_Vector, b: f64, y: N_Vector, z: N_Vector) {
    // SAFETY: our vectors.
    unsafe {
        if a == 1.0 && b == 1.0 && x == z && defer(x, y) {
            return;
        }
        lin(a, raw(x), b, raw(y), raw(z))
    }
}

/// The in-place sums x ← x + y that [`linear_sum`] has deferred, in order, until any other
/// operation or access to a vector's data ([`raw`], [`destroy`], [`set_array_pointer`]).
///
/// CVODE's predictor (`cvPredict`) applies the Pascal triangle to its history array
/// z_0 … z_q at every step, as q(q+1)/2 separate sums: for k = 1 … q, for j = q … k,
/// z_{j−1} ← z_{j−1} + z_j. Run one by one they pass over memory q(q+1)/2 times (a third
/// of all vector traffic at q = 5); [`flush`] recognises the triangle and does it in one
/// pass, each element's additions in the same order, so to the bit the same result.
/// Anything else deferred runs one sum at a time, as it would have.
///
/// Only owned buffers are deferred: nothing but this module frees them, and it flushes
/// first. The list is per thread: a vector's operations all run on the thread of its
/// integrator, which holds SUNDIALS pointers and so is not `Send`.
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
    static FUSED: Cell<usize> = const { Cell::new(0) };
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
unsafe fn defer(x: N_Vector, y: N_Vector) -> bool {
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
fn flush() {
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

unsafe extern "C" fn constant(c: f64, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(z), raw(z), |_| c) }
}

unsafe extern "C" fn prod(x: N_Vector, y: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map2(raw(x), raw(y), raw(z), |x, y| x * y) }
}

unsafe extern "C" fn div(x: N_Vector, y: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map2(raw(x), raw(y), raw(z), |x, y| x / y) }
}

unsafe extern "C" fn scale(c: f64, x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| c * x) }
}

unsafe extern "C" fn abs(x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), f64::abs) }
}

unsafe extern "C" fn inv(x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| 1.0 / x) }
}

unsafe extern "C" fn add_const(x: N_Vector, b: f64, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| x + b) }
}

/// Σ x_i y_i over elements `start .. start + len`, added to `acc`.
///
/// # Safety
/// Live buffers of at least `start + len` elements.
#[inline(always)]
unsafe fn dot_into(acc: &mut [f64; LANES], x: Raw, y: Raw, start: usize, len: usize) {
    // SAFETY: every i passed to the term is below start + len.
    accumulate(acc, start, len, |i| unsafe { x.get(i) * y.get(i) });
}

unsafe extern "C" fn dot_prod(x: N_Vector, y: N_Vector) -> f64 {
    // SAFETY: ours.
    let (x, y) = unsafe { (raw(x), raw(y)) };
    let mut acc = [0.0; LANES];
    // SAFETY: within both lengths.
    unsafe { dot_into(&mut acc, x, y, 0, x.len.min(y.len)) };
    total(acc)
}

unsafe extern "C" fn max_norm(x: N_Vector) -> f64 {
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

unsafe extern "C" fn wrms_norm(x: N_Vector, w: N_Vector) -> f64 {
    // SAFETY: ours.
    unsafe { rsqrt(weighted_squares(x, w) / length(x) as f64) }
}

unsafe extern "C" fn wrms_norm_mask(x: N_Vector, w: N_Vector, id: N_Vector) -> f64 {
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

unsafe extern "C" fn min(x: N_Vector) -> f64 {
    // SAFETY: ours. The C code starts from x_0; an empty vector gives SUNDIALS' BIG_REAL.
    let first = unsafe { raw(x) };
    if first.len == 0 {
        return f64::MAX;
    }
    // SAFETY: the length is at least 1.
    unsafe { fold(x, first.get(0), |m, x| if x < m { x } else { m }) }
}

unsafe extern "C" fn wl2_norm(x: N_Vector, w: N_Vector) -> f64 {
    // SAFETY: ours.
    rsqrt(unsafe { weighted_squares(x, w) })
}

unsafe extern "C" fn l1_norm(x: N_Vector) -> f64 {
    // SAFETY: ours.
    let x = unsafe { raw(x) };
    // SAFETY: i is below the length.
    lane_sum(x.len, |i| unsafe { x.get(i) }.abs())
}

unsafe extern "C" fn compare(c: f64, x: N_Vector, z: N_Vector) {
    // SAFETY: ours.
    unsafe { map1(raw(x), raw(z), |x| if x.abs() >= c { 1.0 } else { 0.0 }) }
}

unsafe extern "C" fn inv_test(x: N_Vector, z: N_Vector) -> c_int {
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

unsafe extern "C" fn constr_mask(c: N_Vector, x: N_Vector, m: N_Vector) -> c_int {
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

unsafe extern "C" fn min_quotient(num: N_Vector, denom: N_Vector) -> f64 {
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

unsafe extern "C" fn linear_combination(nvec: c_int, c: *mut f64, x: *mut N_Vector, z: N_Vector) -> c_int {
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

unsafe extern "C" fn scale_add_multi(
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

unsafe extern "C" fn dot_prod_multi(nvec: c_int, x: N_Vector, y: *mut N_Vector, dots: *mut f64) -> c_int {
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

unsafe extern "C" fn linear_sum_vector_array(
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

unsafe extern "C" fn scale_vector_array(nvec: c_int, c: *mut f64, x: *mut N_Vector, z: *mut N_Vector) -> c_int {
    // SAFETY: nvec scalars and two arrays of nvec vectors, ours.
    status(|| unsafe {
        for ((&c, &x), &z) in scalars(nvec, c)?.iter().zip(array(nvec, x)?).zip(array(nvec, z)?) {
            scale(c, x, z);
        }
        Some(())
    })
}

unsafe extern "C" fn const_vector_array(nvec: c_int, c: f64, z: *mut N_Vector) -> c_int {
    // SAFETY: nvec vectors, ours.
    status(|| unsafe {
        array(nvec, z)?.iter().for_each(|&z| constant(c, z));
        Some(())
    })
}

unsafe extern "C" fn wrms_norm_vector_array(nvec: c_int, x: *mut N_Vector, w: *mut N_Vector, nrm: *mut f64) -> c_int {
    // SAFETY: two arrays of nvec vectors, ours, and nvec output scalars.
    status(|| unsafe {
        for ((&x, &w), n) in array(nvec, x)?.iter().zip(array(nvec, w)?).zip(scalars(nvec, nrm)?) {
            *n = wrms_norm(x, w);
        }
        Some(())
    })
}

unsafe extern "C" fn wrms_norm_mask_vector_array(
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

unsafe extern "C" fn scale_add_multi_vector_array(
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

unsafe extern "C" fn linear_combination_vector_array(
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

#[cfg(test)]
// Every unsafe block in the tests calls a vector operation on live vectors of one length, made
// by `agree` and `agree_within` below: one reason, said once here rather than at each of the calls.
#[allow(clippy::undocumented_unsafe_blocks)]
mod tests {
    //! Each operation against Debian's `N_VNew_Serial`, fused and array operations enabled,
    //! through SUNDIALS' generic `N_V*` entry points.
    use super::super::{Context, Vector};
    use super::*;
    use proptest::prelude::*;

    /// Six vectors of length n: four with entries in [−2, 2] (some exactly 0, ±1),
    /// positive weights, and a constraint/mask vector with entries in {−2, −1, 0, 1, 2}.
    fn inputs(seed: u64, n: usize) -> Vec<Vec<f64>> {
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut v: Vec<Vec<f64>> = (0..4)
            .map(|_| {
                (0..n)
                    .map(|_| match (next() * 10.0) as u32 {
                        0 => 0.0,
                        1 => 1.0,
                        2 => -1.0,
                        _ => 4.0 * next() - 2.0,
                    })
                    .collect()
            })
            .collect();
        v.push((0..n).map(|_| 0.1 + next()).collect());
        v.push((0..n).map(|_| (5.0 * next()).floor() - 2.0).collect());
        v
    }

    /// Equal to the bit (NaNs aside): the kernels repeat the C code's arithmetic.
    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// Runs `op` on our vectors and on Debian's serial ones made from the same inputs and
    /// checks that every vector's final contents agree to the bit, and the returned scalars
    /// too.
    fn agree(seed: u64, n: usize, op: impl Fn(&[N_Vector]) -> Vec<f64>) -> Result<(), TestCaseError> {
        agree_within(seed, n, 0.0, op)
    }

    /// As [`agree`], but the returned scalars (sums, which we add in lanes) need only agree
    /// to `tol` relative to 1 + |Debian's|: a lost, doubled or misplaced term is off by far
    /// more than the rounding of sums of fewer than 2000 terms of size at most 4.
    fn agree_within(seed: u64, n: usize, tol: f64, op: impl Fn(&[N_Vector]) -> Vec<f64>) -> Result<(), TestCaseError> {
        let ctx = Context::new().unwrap();
        let data = inputs(seed, n);
        let make = |rust: bool| -> Vec<Vector> { data.iter().map(|d| Vector::new(d, &ctx, rust).unwrap()).collect() };
        let (ours, debian) = (make(true), make(false));
        for v in &debian {
            // SAFETY: a live serial vector.
            prop_assert_eq!(unsafe { sys::N_VEnableFusedOps_Serial(v.0, 1) }, 0);
        }
        let handles = |vs: &[Vector]| vs.iter().map(|v| v.0).collect::<Vec<_>>();
        let (r_ours, r_debian) = (op(&handles(&ours)), op(&handles(&debian)));
        prop_assert_eq!(r_ours.len(), r_debian.len());
        for (k, (a, b)) in r_ours.iter().zip(&r_debian).enumerate() {
            let close = same(*a, *b) || (a - b).abs() <= tol * (1.0 + b.abs());
            prop_assert!(close, "result {}: {} vs {}", k, a, b);
        }
        for (k, (a, b)) in ours.iter().zip(&debian).enumerate() {
            for (i, (x, y)) in a.as_slice().iter().zip(b.as_slice()).enumerate() {
                prop_assert!(same(*x, *y), "vector {} entry {}: {} vs {}", k, i, x, y);
            }
        }
        Ok(())
    }

    /// See [`agree_within`].
    const SUM_TOL: f64 = 1e-12;

    /// Scalars that hit every special case of the C kernels.
    const SCALARS: [(f64, f64); 9] = [
        (1.0, 1.0),
        (1.0, -1.0),
        (-1.0, 1.0),
        (2.5, 2.5),
        (2.5, -2.5),
        (0.3, 1.0),
        (-1.0, 0.7),
        (0.3, 0.7),
        (0.0, 0.0),
    ];

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        #[test]
        fn linear_sum_matches_serial(seed: u64, n in 0usize..70) {
            for (a, b) in SCALARS {
                // z distinct, z = x, z = y, and x = y = z.
                for (x, y, z) in [(0, 1, 2), (0, 1, 0), (0, 1, 1), (3, 3, 3)] {
                    agree(seed, n, |v| { unsafe { sys::N_VLinearSum(a, v[x], b, v[y], v[z]) }; vec![] })?;
                }
            }
        }

        #[test]
        fn deferred_sums_match_serial(seed: u64, n in 0usize..70, q in 1usize..=6, cut in 0usize..22) {
            // CVODE's predictor on z_0 … z_q (q = 6 is past the fused orders), with a read
            // after `cut` of the sums (a cut past the last sum reads nothing in between),
            // then the next step's triangle and a sum on other vectors, deferred too.
            let predictor = |v: &[N_Vector], z: &[usize], cut: usize| {
                let mut reads = vec![];
                let sums = (1..=q).flat_map(|k| (k..=q).rev().map(move |j| (j - 1, j)));
                for (i, (a, b)) in sums.enumerate() {
                    if i == cut {
                        reads.push(unsafe { sys::N_VDotProd(v[z[0]], v[z[1]]) });
                    }
                    unsafe { sys::N_VLinearSum(1.0, v[z[a]], 1.0, v[z[b]], v[z[a]]) };
                }
                reads.push(unsafe { sys::N_VDotProd(v[z[0]], v[z[q]]) });
                reads
            };
            let order: Vec<usize> = (0..=q).map(|j| (j + 2) % (q + 1)).collect();
            // Triangles fused (of order 2 or more) in the uncut predictor on our vectors.
            let fused = Cell::new(None);
            agree_within(seed, n.max(1), 1e-13, |v| {
                let more = (0..7).map(|_| unsafe { sys::N_VClone(v[0]) }).collect::<Vec<_>>();
                let mut all = v.to_vec();
                all.extend(&more);
                for (k, &w) in more.iter().enumerate() {
                    unsafe { sys::N_VLinearSum(0.5, v[k % 4], 0.25, v[(k + 1) % 4], w) };
                }
                let z: Vec<usize> = order.iter().map(|&j| 6 + j).collect();
                let mut reads = predictor(&all, &z, cut);
                let before = FUSED.with(Cell::get);
                reads.extend(predictor(&all, &z, usize::MAX));
                if fused.get().is_none() {
                    fused.set(Some(FUSED.with(Cell::get) - before));
                }
                unsafe { sys::N_VLinearSum(1.0, v[0], 1.0, v[1], v[0]) };
                reads.extend(z.iter().map(|&j| unsafe { sys::N_VDotProd(all[j], all[j]) }));
                more.iter().for_each(|&w| unsafe { sys::N_VDestroy(w) });
                reads
            })?;
            // Past order 5 the list fills before the triangle ends; parts of it may be fused.
            if q <= 5 {
                prop_assert_eq!(fused.get(), Some(usize::from(q > 1)));
            }
        }

        #[test]
        fn elementwise_ops_match_serial(seed: u64, n in 0usize..70) {
            for (x, z) in [(0, 1), (0, 0)] {
                for c in [1.0, -1.0, 0.3] {
                    agree(seed, n, |v| { unsafe { sys::N_VScale(c, v[x], v[z]) }; vec![] })?;
                    agree(seed, n, |v| { unsafe { sys::N_VAddConst(v[x], c, v[z]) }; vec![] })?;
                    agree(seed, n, |v| { unsafe { sys::N_VCompare(c, v[x], v[z]) }; vec![] })?;
                }
                agree(seed, n, |v| { unsafe { sys::N_VAbs(v[x], v[z]) }; vec![] })?;
                agree(seed, n, |v| { unsafe { sys::N_VInv(v[x], v[z]) }; vec![] })?;
                agree(seed, n, |v| vec![unsafe { sys::N_VInvTest(v[x], v[z]) } as f64])?;
                agree(seed, n, |v| vec![unsafe { sys::N_VInvTest(v[4], v[z]) } as f64])?;
                agree(seed, n, |v| { unsafe { sys::N_VProd(v[x], v[2], v[z]) }; vec![] })?;
                agree(seed, n, |v| { unsafe { sys::N_VDiv(v[x], v[4], v[z]) }; vec![] })?;
            }
            agree(seed, n, |v| { unsafe { sys::N_VConst(0.7, v[0]) }; vec![] })?;
            agree(seed, n, |v| vec![unsafe { sys::N_VConstrMask(v[5], v[0], v[1]) } as f64])?;
        }

        #[test]
        fn reductions_match_serial(seed: u64, n in 1usize..2000) {
            agree(seed, n, |v| unsafe {
                vec![
                    sys::N_VMaxNorm(v[0]),
                    sys::N_VMin(v[0]),
                    sys::N_VMinQuotient(v[0], v[1]),
                    sys::N_VMinQuotient(v[0], v[3]),
                    sys::N_VGetLength(v[0]) as f64,
                ]
            })?;
            agree_within(seed, n, SUM_TOL, |v| unsafe {
                vec![
                    sys::N_VDotProd(v[0], v[1]),
                    sys::N_VWrmsNorm(v[0], v[4]),
                    sys::N_VWrmsNormMask(v[0], v[4], v[5]),
                    sys::N_VWL2Norm(v[0], v[4]),
                    sys::N_VL1Norm(v[0]),
                ]
            })?;
        }

        #[test]
        fn fused_ops_match_serial(seed: u64, n in 0usize..1200) {
            let c = [1.0, 0.5, -1.0, 2.0, 0.25];
            let dots = [0.0; 4];
            for nvec in [1, 2, 3, 5] {
                // z distinct from the X, and z = X[0] with c_0 = 1 and with c_0 ≠ 1.
                for (z, c0) in [(5, 1.0), (0, 1.0), (0, 3.0)] {
                    agree(seed, n, |v| {
                        let mut c = c;
                        c[0] = c0;
                        let mut x: Vec<_> = v[..nvec].to_vec();
                        unsafe { sys::N_VLinearCombination(nvec as c_int, c.as_mut_ptr(), x.as_mut_ptr(), v[z]) };
                        vec![]
                    })?;
                }
            }
            for nvec in [1, 2] {
                // Z distinct from Y, and Z = Y; x as drawn, x = 0 (whose pass is skipped), and x
                // zero but in a window of up to 17 elements (only whose span is visited).
                let lo = (seed % (n as u64 + 1)) as usize;
                let window = lo..n.min(lo + 1 + (seed / 7 % 17) as usize);
                for (ys, zs) in [([1, 2], [3, 5]), ([1, 2], [1, 2])] {
                    for x_kind in ["drawn", "zero", "window"] {
                        agree(seed, n, |v| {
                            let mut a = c;
                            let mut y: Vec<_> = ys[..nvec].iter().map(|&k| v[k]).collect();
                            let mut z: Vec<_> = zs[..nvec].iter().map(|&k| v[k]).collect();
                            unsafe {
                                if x_kind == "zero" {
                                    sys::N_VConst(0.0, v[0]);
                                } else if x_kind == "window" && n > 0 {
                                    let x = std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(v[0]), n);
                                    x.iter_mut().enumerate().filter(|(i, _)| !window.contains(i)).for_each(|(_, e)| *e = 0.0);
                                }
                                sys::N_VScaleAddMulti(nvec as c_int, a.as_mut_ptr(), v[0], y.as_mut_ptr(), z.as_mut_ptr())
                            };
                            vec![]
                        })?;
                    }
                }
            }
            for nvec in [1, 4] {
                agree_within(seed, n, SUM_TOL, |v| {
                    let mut y: Vec<_> = v[1..1 + nvec].to_vec();
                    let mut d = dots;
                    unsafe { sys::N_VDotProdMulti(nvec as c_int, v[0], y.as_mut_ptr(), d.as_mut_ptr()) };
                    d.to_vec()
                })?;
            }
        }

        /// The one-pass multiple dot product sums each product exactly as the single one.
        #[test]
        fn dot_prod_multi_is_dot_prod(seed: u64, n in 0usize..1200) {
            let ctx = Context::new().unwrap();
            let v: Vec<Vector> = inputs(seed, n).iter().map(|d| Vector::new(d, &ctx, true).unwrap()).collect();
            let mut y: Vec<_> = v[1..5].iter().map(|v| v.0).collect();
            let mut d = [0.0; 4];
            // SAFETY: live vectors of one length, four outputs.
            prop_assert_eq!(unsafe { sys::N_VDotProdMulti(4, v[0].0, y.as_mut_ptr(), d.as_mut_ptr()) }, 0);
            for (k, &yk) in y.iter().enumerate() {
                // SAFETY: as above.
                prop_assert_eq!(d[k].to_bits(), unsafe { sys::N_VDotProd(v[0].0, yk) }.to_bits());
            }
        }

        #[test]
        fn vector_array_ops_match_serial(seed: u64, n in 0usize..1200) {
            for nvec in [1usize, 2] {
                let (xs, ys, zs) = (&[0usize, 1][..nvec], &[2usize, 3][..nvec], &[4usize, 5][..nvec]);
                let pick = |v: &[N_Vector], ks: &[usize]| ks.iter().map(|&k| v[k]).collect::<Vec<_>>();
                for (a, b) in SCALARS {
                    // Z distinct, Z = X, Z = Y.
                    for z in [zs, xs, ys] {
                        agree(seed, n, |v| {
                            let (mut x, mut y, mut z) = (pick(v, xs), pick(v, ys), pick(v, z));
                            unsafe { sys::N_VLinearSumVectorArray(nvec as c_int, a, x.as_mut_ptr(), b, y.as_mut_ptr(), z.as_mut_ptr()) };
                            vec![]
                        })?;
                    }
                }
                for z in [zs, xs] {
                    agree(seed, n, |v| {
                        let (mut c, mut x, mut z) = ([-1.0, 0.3], pick(v, xs), pick(v, z));
                        unsafe { sys::N_VScaleVectorArray(nvec as c_int, c.as_mut_ptr(), x.as_mut_ptr(), z.as_mut_ptr()) };
                        vec![]
                    })?;
                }
                agree(seed, n, |v| {
                    let mut z = pick(v, zs);
                    unsafe { sys::N_VConstVectorArray(nvec as c_int, -0.4, z.as_mut_ptr()) };
                    vec![]
                })?;
                agree_within(seed, n.max(1), SUM_TOL, |v| {
                    let (mut x, mut w, mut nrm) = (pick(v, xs), vec![v[4]; nvec], [0.0; 2]);
                    unsafe {
                        sys::N_VWrmsNormVectorArray(nvec as c_int, x.as_mut_ptr(), w.as_mut_ptr(), nrm.as_mut_ptr());
                        let mut masked = [0.0; 2];
                        sys::N_VWrmsNormMaskVectorArray(nvec as c_int, x.as_mut_ptr(), w.as_mut_ptr(), v[5], masked.as_mut_ptr());
                        vec![nrm[0], nrm[1], masked[0], masked[1]]
                    }
                })?;
                for nsum in [1usize, 2, 3] {
                    // Z[j][i] = a_j X[i] + Y[j][i]: Y and Z are nsum rows of nvec vectors.
                    agree(seed, n, |v| {
                        let mut a = [0.5, -1.0, 2.0];
                        let mut x = pick(v, xs);
                        let mut rows_y: Vec<Vec<N_Vector>> = (0..nsum).map(|j| vec![v[2 + j % 2]; nvec]).collect();
                        let mut rows_z: Vec<Vec<N_Vector>> = (0..nsum).map(|j| vec![v[4 + j % 2]; nvec]).collect();
                        let mut y: Vec<*mut N_Vector> = rows_y.iter_mut().map(|r| r.as_mut_ptr()).collect();
                        let mut z: Vec<*mut N_Vector> = rows_z.iter_mut().map(|r| r.as_mut_ptr()).collect();
                        let code = unsafe {
                            sys::N_VScaleAddMultiVectorArray(nvec as c_int, nsum as c_int, a.as_mut_ptr(), x.as_mut_ptr(), y.as_mut_ptr(), z.as_mut_ptr())
                        };
                        vec![code as f64]
                    })?;
                    // Z[i] = Σ_j c_j X[j][i], with Z distinct and with Z = X[0].
                    for z in [zs, &[0usize, 1][..nvec]] {
                        agree(seed, n, |v| {
                            let mut c = [1.0, -0.5, 3.0];
                            let mut rows: Vec<Vec<N_Vector>> =
                                (0..nsum).map(|j| (0..nvec).map(|i| v[(j + i) % 4]).collect()).collect();
                            let mut x: Vec<*mut N_Vector> = rows.iter_mut().map(|r| r.as_mut_ptr()).collect();
                            let mut z = pick(v, z);
                            let code = unsafe {
                                sys::N_VLinearCombinationVectorArray(nvec as c_int, nsum as c_int, c.as_mut_ptr(), x.as_mut_ptr(), z.as_mut_ptr())
                            };
                            vec![code as f64]
                        })?;
                    }
                }
            }
        }
    }

    use super::super::arkode::{ERKStepCreate, ERKStepEvolve, ERKStepFree, ERKStepGetNumSteps, ERKStepSStolerances};

    /// dy_i/dt = −(1 + i/10) y_i + sin t.
    unsafe extern "C" fn decay(t: f64, y: N_Vector, dy: N_Vector, _: *mut std::ffi::c_void) -> c_int {
        // SAFETY: ERKStep passes two distinct live vectors of one length.
        unsafe {
            let n = sys::N_VGetLength(y) as usize;
            let (y, dy) = (std::slice::from_raw_parts(sys::N_VGetArrayPointer(y), n), sys::N_VGetArrayPointer(dy));
            for (i, yi) in y.iter().enumerate() {
                *dy.add(i) = -(1.0 + i as f64 / 10.0) * yi + t.sin();
            }
        }
        0
    }

    /// ARKODE's explicit Runge–Kutta (the explicit baseline) on our vector and on Debian's:
    /// the same steps, and the same answer to rounding.
    #[test]
    fn erkstep_takes_the_same_steps() {
        let ctx = Context::new().unwrap();
        let y0: Vec<f64> = (0..50).map(|i| (i as f64 * 0.3).cos()).collect();
        let run = |rust: bool| {
            let y = Vector::new(&y0, &ctx, rust).unwrap();
            let (mut t, mut steps) = (0.0, 0);
            // SAFETY: live context and vector; the memory is freed before they are.
            unsafe {
                let mut mem = ERKStepCreate(Some(decay), 0.0, y.0, ctx.0);
                assert!(!mem.is_null());
                assert_eq!(ERKStepSStolerances(mem, 1e-7, 1e-10), 0);
                assert_eq!(ERKStepEvolve(mem, 2.0, y.0, &mut t, 1), 0);
                assert_eq!(ERKStepGetNumSteps(mem, &mut steps), 0);
                ERKStepFree(&mut mem);
            }
            (steps, t, y.as_slice().to_vec())
        };
        let (ours, debian) = (run(true), run(false));
        assert!(ours.0 > 20, "a real integration: {} steps", ours.0);
        // The norms round differently (lanes), by far less than the step controller notices.
        assert_eq!((ours.0, ours.1), (debian.0, debian.1));
        let diff = ours.2.iter().zip(&debian.2).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(diff <= 1e-13, "final states differ by {diff:e}");
    }

    #[test]
    fn fused_ops_reject_empty_arrays() {
        let ctx = Context::new().unwrap();
        let v = Vector::new(&[1.0, 2.0], &ctx, true).unwrap();
        let mut c = [1.0];
        let mut z = [v.0];
        // SAFETY: live vectors (SUNDIALS dispatches on the first); nvec = 0 is invalid
        // input that the ops must refuse.
        assert_eq!(unsafe { sys::N_VLinearCombination(0, c.as_mut_ptr(), null_mut(), v.0) }, -1);
        assert_eq!(unsafe { sys::N_VConstVectorArray(0, 1.0, z.as_mut_ptr()) }, -1);
        assert_eq!(v.as_slice(), [1.0, 2.0]);
    }

    #[test]
    fn clone_destroy_and_borrowed_buffers() {
        let ctx = Context::new().unwrap();
        let v = Vector::new(&[1.0, 2.0, 3.0], &ctx, true).unwrap();
        // SAFETY: every vector below is live until destroyed once; the borrowed buffer
        // outlives the vector it is installed in.
        unsafe {
            assert_eq!(sys::N_VGetVectorID(v.0), sys::N_Vector_ID_SUNDIALS_NVEC_CUSTOM);
            let (mut lrw, mut liw) = (0, 0);
            sys::N_VSpace(v.0, &mut lrw, &mut liw);
            assert_eq!((lrw, liw), (3, 1));

            // A clone has its own zeroed buffer of the same length.
            let w = sys::N_VClone(v.0);
            assert_eq!(sys::N_VGetLength(w), 3);
            assert_ne!(sys::N_VGetArrayPointer(w), sys::N_VGetArrayPointer(v.0));
            sys::N_VScale(2.0, v.0, w);
            assert_eq!(std::slice::from_raw_parts(sys::N_VGetArrayPointer(w), 3), [2.0, 4.0, 6.0]);

            // An owned buffer replaced by a borrowed one is freed; the borrowed one is not.
            let mut borrowed = [7.0, 8.0, 9.0];
            sys::N_VSetArrayPointer(borrowed.as_mut_ptr(), w);
            assert_eq!(sys::N_VGetArrayPointer(w), borrowed.as_mut_ptr());
            assert_eq!(sys::N_VMaxNorm(w), 9.0);
            sys::N_VDestroy(w);
            assert_eq!(borrowed, [7.0, 8.0, 9.0]);

            // An empty clone has a length but no buffer until one is installed.
            let e = sys::N_VCloneEmpty(v.0);
            assert_eq!(sys::N_VGetLength(e), 3);
            assert!(sys::N_VGetArrayPointer(e).is_null());
            assert_eq!(sys::N_VMaxNorm(e), 0.0);
            sys::N_VSetArrayPointer(borrowed.as_mut_ptr(), e);
            assert_eq!(sys::N_VL1Norm(e), 24.0);
            sys::N_VDestroy(e);

            // Arrays of clones, as CVODE allocates them.
            let array = sys::N_VCloneVectorArray(4, v.0);
            assert!(!array.is_null());
            sys::N_VConst(1.5, *array.add(3));
            assert_eq!(sys::N_VL1Norm(*array.add(3)), 4.5);
            sys::N_VDestroyVectorArray(array, 4);
            let empty = sys::N_VCloneEmptyVectorArray(2, v.0);
            sys::N_VDestroyVectorArray(empty, 2);
            sys::N_VDestroy(null_mut());
        }
        assert_eq!(v.as_slice(), [1.0, 2.0, 3.0]);
    }
}
