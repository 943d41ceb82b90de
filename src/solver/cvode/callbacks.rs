//! What SUNDIALS calls back: the [`Callbacks`] behind its user-data pointer, owned by
//! [`UserData`], and the `extern "C"` trampolines over them (see the parent's notes on
//! the pointer and on panics).

use super::linsys::{self, Jacobian, Lu, NewtonSystem};
use super::{raw_slice_mut, slice, slice_mut};
use crate::solver::{dq, lane_fold, BandSink, Events, Problem, RhsError, System};
use std::any::Any;
use std::cell::Cell;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr::NonNull;
use sundials_sys as sys;

/// What the trampolines see through SUNDIALS' user-data pointer. Only ever shared: what
/// changes is in `Cell`s.
pub(super) struct Callbacks<'a, S, E> {
    problem: Problem<'a, S>,
    events: &'a E,
    /// Length of the state vectors SUNDIALS passes.
    n: usize,
    /// Event functions given to root finding: the length of its `gout`.
    n_events: usize,
    /// s, rtol and atol of the error weights s/(rtol·|y_i| + atol) ([`error_weights`]).
    weights: [f64; 3],
    /// The first panic in a callback, until the driver resumes it.
    pub panic: Cell<Option<Box<dyn Any + Send>>>,
    /// SUNDIALS' last error message, until a failure takes it.
    pub message: Cell<String>,
    /// Whether the right-hand side reported an interrupt, which the driver turns into its failure.
    pub interrupted: Cell<bool>,
}

impl<'a, S, E> Callbacks<'a, S, E> {
    /// Callbacks over state vectors of length `n` and `n_events` event functions, with the
    /// error weights' `[s, rtol, atol]`.
    pub fn new(problem: Problem<'a, S>, events: &'a E, n: usize, n_events: usize, weights: [f64; 3]) -> Self {
        Callbacks {
            problem,
            events,
            n,
            n_events,
            weights,
            panic: Cell::new(None),
            message: Cell::new(String::new()),
            interrupted: Cell::new(false),
        }
    }

    fn panicked(&self) -> bool {
        let payload = self.panic.take();
        let pending = payload.is_some();
        self.panic.set(payload);
        pending
    }
}

/// Owns the [`Callbacks`] through the pointer SUNDIALS keeps as its user data.
pub(super) struct UserData<'a, S, E>(NonNull<Callbacks<'a, S, E>>);

impl<'a, S, E> UserData<'a, S, E> {
    pub fn new(callbacks: Callbacks<'a, S, E>) -> Self {
        UserData(NonNull::from(Box::leak(Box::new(callbacks))))
    }

    /// The pointer to give SUNDIALS, and the only one there is.
    pub fn as_ptr(&self) -> *mut c_void {
        self.0.as_ptr().cast()
    }

    pub fn get(&self) -> &Callbacks<'a, S, E> {
        // SAFETY: allocated in `new` and freed only in `drop`, which needs `&mut self`, so
        // alive while this borrow lasts; every reference to it (the trampolines' included)
        // is shared, so this one aliases no `&mut`.
        unsafe { self.0.as_ref() }
    }
}

impl<S, E> Drop for UserData<'_, S, E> {
    fn drop(&mut self) {
        // SAFETY: the pointer came from `Box::leak` in `new` and is freed once, here; its
        // owner frees the integrator memory, the only other holder of the pointer, first,
        // and no reference from `get` outlives `&mut self`.
        drop(unsafe { Box::from_raw(self.0.as_ptr()) });
    }
}

/// Runs a callback's whole body on the callbacks behind `data`. A panic is kept and
/// reported to SUNDIALS as −1; after one, every callback returns −1 without running.
///
/// # Safety
/// `data` is the pointer of a live [`UserData<S, E>`], as SUNDIALS passes it back to the
/// callbacks the driver registered.
unsafe fn guard<S, E>(data: *mut c_void, body: impl FnOnce(&Callbacks<'_, S, E>) -> c_int) -> c_int {
    // SAFETY: a live `Callbacks<P, E>` per the contract; only shared references are made.
    let cb = unsafe { &*(data as *const Callbacks<'_, S, E>) };
    if cb.panicked() {
        return -1;
    }
    match catch_unwind(AssertUnwindSafe(|| body(cb))) {
        Ok(code) => code,
        Err(payload) => {
            cb.panic.set(Some(payload));
            -1
        }
    }
}

impl<S: System, E: Events> Callbacks<'_, S, E> {
    /// SUNDIALS' return value for a right-hand side's result, the same for the state, the
    /// quadratures and the sensitivities.
    fn status(&self, result: Result<(), RhsError>) -> c_int {
        match result {
            Ok(()) => 0,
            // Unrecoverable (−1): the integrator returns at once, without retrying.
            Err(RhsError::Interrupted) => {
                self.interrupted.set(true);
                -1
            }
            // A recoverable error (1) makes the integrator retry with a smaller step.
            Err(RhsError::NonFinite) => 1,
        }
    }
}

pub(super) unsafe extern "C" fn rhs_trampoline<S: System, E: Events>(
    t: f64,
    y: sys::N_Vector,
    ydot: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        // SAFETY: y (read) and ydot (written) are distinct live vectors of length n.
        let (y, dy) = unsafe { (slice(y, cb.n), slice_mut(ydot, cb.n)) };
        cb.status(cb.problem.rhs(t, y, dy))
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// CVODES' `CVQuadRhsFn`: the problem's quadrature integrands q(t, y).
pub(super) unsafe extern "C" fn quadrature_trampoline<S: System, E: Events>(
    t: f64,
    y: sys::N_Vector,
    yqdot: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        let Some(quadrature) = cb.problem.quadrature() else { return -1 };
        // SAFETY: y (read) is a live vector of length n, yqdot (written) a distinct one of the
        // quadrature's count, the length the driver made it.
        let (y, q) = unsafe { (slice(y, cb.n), slice_mut(yqdot, quadrature.count())) };
        cb.status(quadrature.integrand(t, y, q))
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// CVODES' `CVSensRhsFn`: all the sensitivity right-hand sides at once.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe extern "C" fn sensitivity_trampoline<S: System, E: Events>(
    ns: c_int,
    t: f64,
    y: sys::N_Vector,
    ydot: sys::N_Vector,
    ys: *mut sys::N_Vector,
    ysdot: *mut sys::N_Vector,
    data: *mut c_void,
    _tmp1: sys::N_Vector,
    _tmp2: sys::N_Vector,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        let ns = usize::try_from(ns).unwrap_or(0);
        if ns > 0 && (ys.is_null() || ysdot.is_null()) {
            return -1;
        }
        // SAFETY: y and ydot are live vectors of length n, only read; ys and ysdot are CVODES'
        // arrays of ns live vectors of length n, those of ysdot written here alone and distinct
        // from every vector read.
        let (y, ydot, s, mut sdot) = unsafe {
            let (ys, ysdot) = if ns == 0 {
                (&[][..], &[][..])
            } else {
                (std::slice::from_raw_parts(ys, ns), std::slice::from_raw_parts(ysdot, ns))
            };
            (
                slice(y, cb.n),
                slice(ydot, cb.n),
                ys.iter().map(|&v| slice(v, cb.n)).collect::<Vec<_>>(),
                ysdot.iter().map(|&v| slice_mut(v, cb.n)).collect::<Vec<_>>(),
            )
        };
        match cb.problem.sensitivity() {
            Some(sensitivity) => cb.status(sensitivity.rhs(t, y, ydot, &s, &mut sdot)),
            None => -1,
        }
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// CVODE's `CVEwtFn` and ERKStep's `ARKEwtFn`, in one pass where SUNDIALS' own weights for
/// scalar tolerances take five (absolute value, scale, add, minimum, inverse):
/// w_i = s/(rtol·|y_i| + atol). For [`Norm::Rms`](crate::solver::Norm::Rms) s = 1, the same
/// weights to the bit. For [`Norm::Max`](crate::solver::Norm::Max) s = √N, so that SUNDIALS'
/// weighted RMS norm of an error e is (Σ (e_i/(rtol·|y_i| + atol))²)^½, which bounds every
/// |e_i|/(rtol·|y_i| + atol). A weight that is not finite and positive (a NaN in y) fails
/// the call.
pub(super) unsafe extern "C" fn error_weights<S: System, E: Events>(
    y: sys::N_Vector,
    ewt: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        // SAFETY: y (read) and ewt (written) are distinct live vectors of length n.
        let (y, w) = unsafe { (slice(y, cb.n), slice_mut(ewt, cb.n)) };
        let [spread, rtol, atol] = cb.weights;
        w.iter_mut().zip(y).for_each(|(w, y)| *w = spread / (rtol * y.abs() + atol));
        // The test as a sum (NaN and ∞ carry through it, and weights below √N/atol cannot
        // overflow it) and a minimum, in lanes that vectorise, over weights still in cache.
        let lanes =
            lane_fold(w, w, (0.0, f64::INFINITY), |(sum, least), w, _| (sum + w, if w < least { w } else { least }));
        let (sum, least) = lanes.iter().fold((0.0, f64::INFINITY), |(s, m), &(a, b)| (s + a, m.min(b)));
        if sum.is_finite() && least > 0.0 {
            0
        } else {
            -1
        }
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// A SUNDIALS band matrix's storage seen through [`BandSink`].
pub(super) struct BandStorage<'m> {
    data: &'m mut [f64],
    ldim: usize,
    smu: usize,
}

impl BandSink for BandStorage<'_> {
    #[inline]
    fn set(&mut self, i: usize, j: usize, value: f64) {
        // Column j holds rows j − smu … j + ml, with the diagonal at offset smu.
        self.data[j * self.ldim + self.smu + i - j] = value;
    }
}

impl BandStorage<'_> {
    /// The storage of a SUNDIALS band matrix.
    ///
    /// # Safety
    /// `jac` is a live band matrix that nothing else touches while the result lives.
    unsafe fn of<'m>(jac: sys::SUNMatrix) -> BandStorage<'m> {
        // SAFETY: a band matrix, per the contract: ldim × columns doubles of storage.
        unsafe {
            let (ldim, columns) =
                (super::index(sys::SUNBandMatrix_LDim(jac)), super::index(sys::SUNBandMatrix_Columns(jac)));
            let smu = super::index(sys::SUNBandMatrix_StoredUpperBandwidth(jac));
            BandStorage { data: raw_slice_mut(sys::SUNBandMatrix_Data(jac), ldim * columns), ldim, smu }
        }
    }
}

/// CVODE's Jacobian function for SUNDIALS' band matrix (`bdf-band-sundials`):
/// [`System::jacobian`] into the matrix's storage.
pub(super) unsafe extern "C" fn jacobian<S: System, E: Events>(
    t: f64,
    y: sys::N_Vector,
    _fy: sys::N_Vector,
    jac: sys::SUNMatrix,
    data: *mut c_void,
    _tmp1: sys::N_Vector,
    _tmp2: sys::N_Vector,
    _tmp3: sys::N_Vector,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        // SAFETY: y is a live vector of length n, only read; `jac` is the band matrix we
        // attached, zeroed by CVODE, whose storage nothing else touches during the call.
        let (y, mut storage) = unsafe { (slice(y, cb.n), BandStorage::of(jac)) };
        cb.problem.system().jacobian(t, y, &mut storage);
        0
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// CVODE's linear-system hook for grainsort's systems (`bdf-band`, `bdf-band-dq`,
/// `bdf-dense`): sets the [`NewtonSystem`] in `a` to I − γJ. Like CVODE's own (`cvLsLinSys`), it
/// evaluates J afresh unless `jok` says that the saved one is recent enough for this γ, and
/// tells CVODE through `jcur` before evaluating it, so that a failed evaluation is counted as
/// one. A difference quotient's right-hand side returns its status as the hook's: positive
/// (recoverable) makes CVODE retry with a smaller step, negative ends the run.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe extern "C" fn linear_system<S: System, E: Events>(
    t: f64,
    y: sys::N_Vector,
    fy: sys::N_Vector,
    a: sys::SUNMatrix,
    jok: c_int,
    jcur: *mut c_int,
    gamma: f64,
    data: *mut c_void,
    tmp1: sys::N_Vector,
    tmp2: sys::N_Vector,
    tmp3: sys::N_Vector,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        if jcur.is_null() {
            return -1;
        }
        // SAFETY: `a` is the matrix made by `linsys::matrix`, whose system nothing else
        // references during the call.
        let Some(system) = (unsafe { linsys::system(a) }) else {
            return -1;
        };
        let fresh = jok == 0 || !system.current;
        // SAFETY: CVODE's flag for this call, checked non-null above.
        unsafe { *jcur = fresh.into() };
        if fresh {
            system.current = false;
            let source = system.jacobian;
            let code = match source {
                Jacobian::Analytic => {
                    // SAFETY: y is a live vector of length n, only read.
                    let y = unsafe { slice(y, cb.n) };
                    match &mut system.lu {
                        Lu::Band(lu) => cb.problem.system().jacobian(t, y, &mut lu.jacobian()),
                        Lu::Dense(lu) => cb.problem.system().jacobian(t, y, &mut lu.jacobian()),
                    }
                    0
                }
                // SAFETY: the memory calling this hook, and the hook's own vectors.
                Jacobian::DifferenceQuotient { memory } => unsafe {
                    difference_quotients(cb, memory, t, [y, fy, tmp1, tmp2, tmp3], system)
                },
            };
            if code != 0 {
                return code;
            }
            system.current = true;
        }
        system.form(gamma);
        0
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// J of `system` by CVODE's band difference quotients ([`dq::band_jacobian`]) at (t, y),
/// with f(t, y) = fy, as `cvLsBandDQJac` takes them: tmp1 holds the perturbed f, tmp2 the
/// perturbed y and tmp3 the error weights. Returns the right-hand side's status.
///
/// # Safety
/// `memory` is the live CVODE memory that is calling the linear-system hook; `vectors` are
/// the hook's y, fy, tmp1, tmp2 and tmp3: distinct live vectors of length n, which nothing
/// else reads or writes during the call.
unsafe fn difference_quotients<S: System, E: Events>(
    cb: &Callbacks<'_, S, E>,
    memory: *mut c_void,
    t: f64,
    vectors: [sys::N_Vector; 5],
    system: &mut NewtonSystem,
) -> c_int {
    let [y, fy, tmp1, tmp2, tmp3] = vectors;
    // SAFETY: a live memory, which copies its error weights into tmp3, one of its own scratch
    // vectors and unused by anything else during the hook.
    if unsafe { sys::CVodeGetErrWeights(memory, tmp3) } != 0 {
        return -1;
    }
    // The increments use CVODE's cv_h, the step being attempted. CVodeGetCurrentStep reads
    // cv_next_h, which CVODE 6.4 sets to cv_h at the start of every step and wherever a step
    // is rescaled (cvRescale, and the restart after repeated error-test failures), so at a
    // linear-system setup it is cv_h to the bit. (γ/rl1, the other way to it, differed from
    // it by one rounding in 31 of 221 setups at 15°, N = 1000.)
    let mut h = 0.0;
    // SAFETY: a live memory; the getter only writes `h`.
    if unsafe { sys::CVodeGetCurrentStep(memory, &mut h) } != 0 {
        return -1;
    }
    // SAFETY: fy and tmp3 are live vectors of ours; the norm dispatches to the vector's own
    // operation, as cvLsBandDQJac's `N_VWrmsNorm(fy, cv_ewt)` does, on an exact copy of cv_ewt.
    let fnorm = unsafe { sys::N_VWrmsNorm(fy, tmp3) };
    // SAFETY: per the contract: y, fy and tmp3 only read, tmp1 and tmp2 written, all distinct.
    let (y, fy, ewt, ftemp, ytemp) =
        unsafe { (slice(y, cb.n), slice(fy, cb.n), slice(tmp3, cb.n), slice_mut(tmp1, cb.n), slice_mut(tmp2, cb.n)) };
    let at = dq::Point { t, y, fy, ewt, h, fnorm };
    let evals = &mut system.rhs_evals;
    let result = match &mut system.lu {
        Lu::Band(lu) => dq::band_jacobian(&cb.problem, &at, ytemp, ftemp, &mut lu.jacobian(), evals),
        Lu::Dense(lu) => dq::band_jacobian(&cb.problem, &at, ytemp, ftemp, &mut lu.jacobian(), evals),
    };
    cb.status(result)
}

pub(super) unsafe extern "C" fn root_trampoline<S: System, E: Events>(
    t: f64,
    y: sys::N_Vector,
    gout: *mut f64,
    data: *mut c_void,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        // SAFETY: y is a live vector of length n, only read; gout is SUNDIALS' array of
        // one slot per event function given to root finding, written here alone.
        let (y, out) = unsafe { (slice(y, cb.n), raw_slice_mut(gout, cb.n_events)) };
        cb.events.eval(t, y, out);
        0
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

/// CVODE's `CVProjFn`. `ycur` is only read: CVODE itself adds the correction `corr`, the
/// output, so that ycur + corr is admissible. `err` is null, as error projection is
/// switched off (`CVodeSetProjErrEst`).
pub(super) unsafe extern "C" fn projection<S: System, E: Events>(
    _t: f64,
    ycur: sys::N_Vector,
    corr: sys::N_Vector,
    _eps: f64,
    _err: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    let body = |cb: &Callbacks<'_, S, E>| {
        // SAFETY: ycur (read) and corr (written) are distinct live vectors of length n.
        let (y, corr) = unsafe { (slice(ycur, cb.n), slice_mut(corr, cb.n)) };
        let Some(projection) = cb.problem.projection() else { return -1 };
        if projection.is_admissible(y) {
            corr.fill(0.0);
            return 0;
        }
        corr.copy_from_slice(y);
        if projection.project(corr) {
            corr.iter_mut().zip(y).for_each(|(c, y)| *c -= y);
        } else {
            corr.fill(0.0);
        }
        0
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered.
    unsafe { guard(data, body) }
}

pub(super) unsafe extern "C" fn error_handler<S: System, E: Events>(
    code: c_int,
    module: *const c_char,
    function: *const c_char,
    msg: *mut c_char,
    data: *mut c_void,
) {
    let body = |cb: &Callbacks<'_, S, E>| {
        let text = |p: *const c_char| {
            if p.is_null() {
                return String::new();
            }
            // SAFETY: a NUL-terminated string that SUNDIALS owns for this call.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        };
        let msg = text(msg);
        log::debug!("{}/{}: {msg}", text(module), text(function));
        // ARK_WARNING equals CV_WARNING.
        if code != sys::CV_WARNING {
            cb.message.set(msg);
        }
        0
    };
    // SAFETY: SUNDIALS passes back the user data the driver registered as the handler's.
    unsafe { guard(data, body) };
}

#[cfg(test)]
mod tests {
    //! The user-data pointer's life as SUNDIALS sees it, without SUNDIALS: pure Rust, so
    //! that `cargo +nightly miri test --lib callbacks` checks it under Stacked Borrows, and
    //! with `MIRIFLAGS=-Zmiri-tree-borrows` under Tree Borrows (the other tests call C).
    use super::*;

    /// Three unknowns that never change.
    struct Still;

    impl System for Still {
        fn len(&self) -> usize {
            3
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![0.0; 3]
        }
        fn rhs(&self, _: f64, _: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            dy.fill(0.0);
            Ok(())
        }
        fn bandwidths(&self) -> (usize, usize) {
            (0, 0)
        }
        fn jacobian<B: BandSink>(&self, _: f64, _: &[f64], _: &mut B) {}
    }

    #[test]
    fn the_user_data_pointer_outlives_callbacks_panics_and_driver_borrows() {
        let (problem, events) = (Still, ());
        let data = UserData::new(Callbacks::new(Problem::new(&problem), &events, 3, 0, [1.0, 1e-6, 1e-9]));
        // What SUNDIALS keeps, and a reference the driver holds across its calls.
        let (kept, held) = (data.as_ptr(), data.get());
        let run = |body: fn(&Callbacks<'_, Still, ()>) -> c_int| {
            // SAFETY: `kept` is the pointer of the live `data`.
            unsafe { guard::<Still, ()>(kept, body) }
        };
        assert_eq!(
            run(|cb| {
                cb.message.set("said".into());
                cb.problem.system().len() as c_int
            }),
            3
        );
        assert_eq!(held.message.take(), "said");
        assert_eq!(run(|_| panic!("in a callback")), -1);
        // After a panic, no callback runs until the driver has taken it.
        assert_eq!(run(|_| unreachable!("skipped")), -1);
        let payload = held.panic.take().expect("the panic is kept");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"in a callback"));
        assert_eq!(run(|cb| cb.n as c_int), 3);
        // Freed through the pointer SUNDIALS was given; Miri also checks that nothing leaks.
        drop(data);
    }
}
