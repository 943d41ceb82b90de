//! The vector under a whole integration, against Debian's.

use super::*;
use crate::solver::cvode::arkode::{
    ERKStepCreate, ERKStepEvolve, ERKStepFree, ERKStepGetNumSteps, ERKStepSStolerances,
};
use std::ffi::c_int;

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
