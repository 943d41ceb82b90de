//! Cloning, destroying and borrowed buffers.

use super::*;
use std::ptr::null_mut;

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
