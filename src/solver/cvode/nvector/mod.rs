//! A serial `N_Vector` implemented in Rust over one contiguous `f64` buffer.
//!
//! Debian's NVECTOR_SERIAL is compiled at -O0; every O(N) operation CVODE and ARKODE
//! perform goes through this table instead. Nothing here can panic: no `extern "C"`
//! function may unwind. "Our vectors", in the safety contracts, are those [`new`] makes and
//! their clones.
//!
//! - [`content`]: what a vector holds; cloning, destroying, the buffer's pointer and length.
//! - [`raw`]: the views of a buffer every kernel works on, and how aliasing vectors are met.
//! - [`elementwise`]: the element-wise operations, to the bit those of `nvector_serial.c`.
//! - [`reductions`]: dot products, norms and minima; the sums in lanes.
//! - [`fused`]: the fused and vector-array operations, a block at a time.
//! - [`deferred`]: the in-place sums held back so that CVODE's predictor runs in one pass.

mod content;
mod deferred;
mod elementwise;
mod fused;
mod raw;
mod reductions;
#[cfg(test)]
mod tests;

use std::ptr::null_mut;
use sundials_sys as sys;
use sys::N_Vector;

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
        (*v).content = content::owned_content(values.to_vec().into_boxed_slice());
    }
    v
}

fn set_ops(o: &mut sys::_generic_N_Vector_Ops) {
    o.nvgetvectorid = Some(content::get_id);
    o.nvclone = Some(content::clone);
    o.nvcloneempty = Some(content::clone_empty);
    o.nvdestroy = Some(content::destroy);
    o.nvspace = Some(content::space);
    o.nvgetarraypointer = Some(content::get_array_pointer);
    o.nvsetarraypointer = Some(content::set_array_pointer);
    o.nvgetlength = Some(content::get_length);
    o.nvlinearsum = Some(elementwise::linear_sum);
    o.nvconst = Some(elementwise::constant);
    o.nvprod = Some(elementwise::prod);
    o.nvdiv = Some(elementwise::div);
    o.nvscale = Some(elementwise::scale);
    o.nvabs = Some(elementwise::abs);
    o.nvinv = Some(elementwise::inv);
    o.nvaddconst = Some(elementwise::add_const);
    o.nvdotprod = Some(reductions::dot_prod);
    o.nvmaxnorm = Some(reductions::max_norm);
    o.nvwrmsnorm = Some(reductions::wrms_norm);
    o.nvwrmsnormmask = Some(reductions::wrms_norm_mask);
    o.nvmin = Some(reductions::min);
    o.nvwl2norm = Some(reductions::wl2_norm);
    o.nvl1norm = Some(reductions::l1_norm);
    o.nvcompare = Some(elementwise::compare);
    o.nvinvtest = Some(elementwise::inv_test);
    o.nvconstrmask = Some(elementwise::constr_mask);
    o.nvminquotient = Some(reductions::min_quotient);
    o.nvlinearcombination = Some(fused::linear_combination);
    o.nvscaleaddmulti = Some(fused::scale_add_multi);
    o.nvdotprodmulti = Some(fused::dot_prod_multi);
    o.nvlinearsumvectorarray = Some(fused::linear_sum_vector_array);
    o.nvscalevectorarray = Some(fused::scale_vector_array);
    o.nvconstvectorarray = Some(fused::const_vector_array);
    o.nvwrmsnormvectorarray = Some(fused::wrms_norm_vector_array);
    o.nvwrmsnormmaskvectorarray = Some(fused::wrms_norm_mask_vector_array);
    o.nvscaleaddmultivectorarray = Some(fused::scale_add_multi_vector_array);
    o.nvlinearcombinationvectorarray = Some(fused::linear_combination_vector_array);
}
