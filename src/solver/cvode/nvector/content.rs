//! What a vector's `content` holds, and the operations that clone and free a vector, report
//! its length and space, and read or replace its buffer.

use super::deferred::flush;
use super::raw::{raw, Raw};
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

/// The content of a vector that owns `buffer`.
pub(super) fn owned_content(buffer: Box<[f64]>) -> *mut std::ffi::c_void {
    let len = buffer.len();
    let data = Box::into_raw(buffer) as *mut f64;
    Box::into_raw(Box::new(Content { data, len, owned: true })) as *mut _
}

/// A vector's buffer as it is (the deferred sums not done), and whether it is owned.
///
/// # Safety
/// As [`raw`].
#[inline(always)]
pub(super) unsafe fn buffer(v: N_Vector) -> (Raw, bool) {
    if v.is_null() {
        return (Raw::NONE, false);
    }
    // SAFETY: our vectors' content is null or a `Content`.
    match unsafe { ((*v).content as *const Content).as_ref() } {
        Some(c) if !c.data.is_null() => (Raw { ptr: c.data, len: c.len }, c.owned),
        _ => (Raw::NONE, false),
    }
}

pub(super) unsafe extern "C" fn get_id(_v: N_Vector) -> sys::N_Vector_ID {
    sys::N_Vector_ID_SUNDIALS_NVEC_CUSTOM
}

/// A new shell with `w`'s context and ops and the given content, or null.
///
/// # Safety
/// `w` is a live vector of ours.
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

pub(super) unsafe extern "C" fn clone(w: N_Vector) -> N_Vector {
    if w.is_null() {
        return null_mut();
    }
    // SAFETY: `w` is one of ours; the clone gets its own zeroed buffer of the same length.
    let len = unsafe { length(w) };
    // SAFETY: `w` is live and ours, as `shell` requires.
    unsafe { shell(w, || owned_content(vec![0.0; len].into_boxed_slice())) }
}

pub(super) unsafe extern "C" fn clone_empty(w: N_Vector) -> N_Vector {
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
/// `v` is a vector of ours, not null and not destroyed.
pub(super) unsafe fn length(v: N_Vector) -> usize {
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

pub(super) unsafe extern "C" fn destroy(v: N_Vector) {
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

pub(super) unsafe extern "C" fn space(v: N_Vector, lrw: *mut sys::sunindextype, liw: *mut sys::sunindextype) {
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

pub(super) unsafe extern "C" fn get_array_pointer(v: N_Vector) -> *mut f64 {
    // SAFETY: one of ours.
    unsafe { raw(v) }.ptr
}

pub(super) unsafe extern "C" fn set_array_pointer(data: *mut f64, v: N_Vector) {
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

pub(super) unsafe extern "C" fn get_length(v: N_Vector) -> sys::sunindextype {
    // SAFETY: one of ours.
    unsafe { length(v) as sys::sunindextype }
}
