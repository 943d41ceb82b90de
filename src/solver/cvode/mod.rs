//! SUNDIALS behind a safe interface: CVODE (BDF and Adams, [`multistep`]) and ARKODE's
//! ERKStep ([`arkode`]), each an [`Engine`] behind one [`Driver`] that implements
//! [`Integrator`]. All of grainsort's `unsafe` lives in this module.
//!
//! CVODE is linked as CVODES, its superset with quadratures and forward sensitivities
//! (vendor-notes/): the CVODE calls are the same functions with the same steps, and the
//! additions are used only when a problem asks for them.
//!
//! # Ownership and the order of freeing
//! Each SUNDIALS handle is a private newtype with `Drop`. A [`Driver`] owns, in the order
//! they are freed: the integrator memory and the solvers attached to it (the engine, which
//! frees its memory first), the state vector, the callbacks' [`UserData`] and the context.
//! Each is freed before what it uses: the memory uses the solvers, the vector and the
//! context, and keeps the user-data pointer (its error handler may run until it is freed);
//! vectors and solvers are made with the context. Set-up keeps that order at every step:
//! the context, the user data and the vector are locals declared in reverse order, the
//! memory goes into its engine as soon as it exists, each solver into the engine as soon
//! as it is made, and the engine into the driver before the first set-up call, so a
//! failure anywhere frees what exists in the same order.
//!
//! # The user-data pointer
//! [`UserData`] owns the [`Callbacks`] through the pointer `Box::leak` returned, which is
//! also the pointer SUNDIALS keeps as its user data; the allocation is never reached
//! through a `Box` or a `&mut` again. Both sides, the trampolines SUNDIALS calls and the
//! driver between calls, make only shared references from that pointer, and what the
//! callbacks change (a panic's payload, SUNDIALS' last message) lives in `Cell`s. No
//! reference one side makes can therefore invalidate the pointer or a reference the other
//! holds, under Stacked Borrows and Tree Borrows alike, and even a re-entrant callback
//! would alias no `&mut`. The allocation is freed once, by `Box::from_raw` in
//! [`UserData`]'s `Drop`, which runs after the integrator memory (the only other holder
//! of the pointer) is freed. Miri cannot call C, so it runs only the test in `callbacks`
//! that plays SUNDIALS' part in Rust (`cargo +nightly miri test --lib callbacks`, also
//! with `MIRIFLAGS=-Zmiri-tree-borrows`); for the rest, the argument above stands.
//!
//! # Callbacks
//! Generic `extern "C"` trampolines. Each callback's whole body, from recovering the
//! callbacks to building the slices, runs under `catch_unwind`: a panic is kept, the
//! callback returns −1 (as does every callback after it), and the driver resumes the panic
//! once SUNDIALS has returned, so no unwinding crosses C frames. What SUNDIALS passes to be
//! read is a `&[f64]`; only outputs are `&mut [f64]`.

// Unsafe operations inside `unsafe fn`s need their own `unsafe` block and its reason.
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

mod arkode;
mod callbacks;
mod flags;
mod linsys;
mod multistep;
mod nvector;

use super::{Advance, Events, Failure, FailureKind, Integrator, Method, Norm, Options, Problem, Stats, System};
use callbacks::{
    error_handler, error_weights, quadrature_trampoline, rhs_trampoline, root_trampoline, sensitivity_trampoline,
    Callbacks, UserData,
};
use flags::Return;
use std::ffi::{c_char, c_int, c_long, c_void, CStr};
use std::panic::resume_unwind;
use std::ptr::{null_mut, NonNull};
use sundials_sys as sys;

// The bindings must come from the SUNDIALS 6 we document (vendor-notes/); sundials-sys
// builds its vendored 7.x silently when it cannot read a system 6.x.
const _: () = assert!(
    sys::SUNDIALS_VERSION_MAJOR == 6,
    "sundials-sys is bound to a SUNDIALS other than 6.x (its vendored 7.x?): install \
     libsundials-dev, or set SUNDIALS_INCLUDE_DIR and SUNDIALS_LIBRARY_DIR; see vendor-notes/"
);

/// The version string of the SUNDIALS headers the bindings were generated from.
pub fn sundials_version() -> &'static str {
    CStr::from_bytes_with_nul(sys::SUNDIALS_VERSION).ok().and_then(|s| s.to_str().ok()).unwrap_or("?")
}

/// CVODE (`CVRhsFn`) and ERKStep (`ARKRhsFn`) right-hand sides, and CVODES' quadrature
/// integrands (`CVQuadRhsFn`, the same signature).
type RhsFn = unsafe extern "C" fn(f64, sys::N_Vector, sys::N_Vector, *mut c_void) -> c_int;
/// CVODE (`CVRootFn`) and ERKStep (`ARKRootFn`) event functions.
type RootFn = unsafe extern "C" fn(f64, sys::N_Vector, *mut f64, *mut c_void) -> c_int;
/// CVODE (`CVErrHandlerFn`) and ERKStep (`ARKErrHandlerFn`) error handlers.
type ErrHandlerFn = unsafe extern "C" fn(c_int, *const c_char, *const c_char, *mut c_char, *mut c_void);

/// CVODE's `CVEwtFn` and ERKStep's `ARKEwtFn`: error weights of a state.
type EwtFn = unsafe extern "C" fn(sys::N_Vector, sys::N_Vector, *mut c_void) -> c_int;

/// CVODES' `CVSensRhsFn`: every sensitivity right-hand side at once.
type SensRhsFn = unsafe extern "C" fn(
    c_int,
    f64,
    sys::N_Vector,
    sys::N_Vector,
    *mut sys::N_Vector,
    *mut sys::N_Vector,
    *mut c_void,
    sys::N_Vector,
    sys::N_Vector,
) -> c_int;

/// A getter of a `long` counter (`CVodeGetNumSteps`, `ERKStepGetNumRhsEvals`, …).
type LongGetter = unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int;

/// The result of a SUNDIALS call other than the stepping: its failure, named by the
/// engine's flags.
type Call = Result<(), FailureKind>;

/// A SUNDIALS constructor that returned null (or, for the context, a failure flag): its name.
#[derive(Debug)]
struct Null(&'static str);

/// A constructor's pointer, or which constructor returned null.
fn non_null<T>(call: &'static str, p: *mut T) -> Result<*mut T, Null> {
    if p.is_null() {
        Err(Null(call))
    } else {
        Ok(p)
    }
}

/// A SUNDIALS length or index as a `usize`; none is negative, but a negative one reads 0
/// rather than becoming a huge length.
fn index(i: sys::sunindextype) -> usize {
    usize::try_from(i).unwrap_or(0)
}

/// A getter's output. Getters fail only for a null memory, or for a part the memory
/// lacks (a linear solver, ERKStep's root finding), and the engines read only what they
/// have; a failure is thus a broken invariant. It does not fail the run, whose results stand: it is logged and the value
/// reads as zero. (The step counter the driver budgets with is checked instead.)
fn got<T: Default>(call: &'static str, code: c_int, value: T) -> T {
    if code < 0 {
        log::warn!("{call} failed with flag {code}; the value reads as 0");
        return T::default();
    }
    value
}

/// A destructor's flag: a failure to free can only be reported.
fn freed(call: &'static str, code: c_int) {
    if code != 0 {
        log::warn!("{call} failed with flag {code}");
    }
}

/// The slice of a vector's data, or an empty one if it has no buffer (an empty vector).
///
/// # Safety
/// `v` is a live vector whose buffer holds at least `n` doubles, not written during `'s`.
unsafe fn slice<'s>(v: sys::N_Vector, n: usize) -> &'s [f64] {
    // SAFETY: a live vector, per the contract.
    let data = unsafe { sys::N_VGetArrayPointer(v) };
    if data.is_null() {
        return &[];
    }
    // SAFETY: `n` initialised doubles at `data`, not written while borrowed (the contract).
    unsafe { std::slice::from_raw_parts(data, n) }
}

/// The mutable slice of `n` doubles at `data`, or an empty one for a null pointer.
///
/// # Safety
/// A non-null `data` points at `n` initialised doubles that nothing else reads or writes
/// during `'s`.
unsafe fn raw_slice_mut<'s>(data: *mut f64, n: usize) -> &'s mut [f64] {
    if data.is_null() {
        return &mut [];
    }
    // SAFETY: per the contract.
    unsafe { std::slice::from_raw_parts_mut(data, n) }
}

/// As [`slice`], mutable.
///
/// # Safety
/// `v` is a live vector whose buffer holds at least `n` doubles, which nothing else reads
/// or writes during `'s`.
unsafe fn slice_mut<'s>(v: sys::N_Vector, n: usize) -> &'s mut [f64] {
    // SAFETY: per the contract.
    unsafe { raw_slice_mut(sys::N_VGetArrayPointer(v), n) }
}

struct Context(sys::SUNContext);

impl Context {
    fn new() -> Result<Self, Null> {
        let mut ctx = null_mut();
        // SAFETY: a null communicator is what SUNDIALS 6 expects without MPI; `ctx` is
        // written on success only.
        let code = unsafe { sys::SUNContext_Create(null_mut(), &mut ctx) };
        if code != 0 || ctx.is_null() {
            return Err(Null("SUNContext_Create"));
        }
        Ok(Context(ctx))
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: created by SUNContext_Create; every object made with it is freed first,
        // because the owners declare their handles before the context.
        freed("SUNContext_Free", unsafe { sys::SUNContext_Free(&mut self.0) });
    }
}

/// A vector we own, grainsort's or Debian's `NVECTOR_SERIAL`; its length is its own.
struct Vector(sys::N_Vector);

impl Vector {
    /// A copy of `values` in grainsort's vector (`rust`) or in Debian's `NVECTOR_SERIAL`.
    fn new(values: &[f64], ctx: &Context, rust: bool) -> Result<Self, Null> {
        if rust {
            // SAFETY: the context is live and outlives the vector (owners declare it last).
            return Ok(Vector(non_null("N_VNewEmpty", unsafe { nvector::new(values, ctx.0) })?));
        }
        let len = sys::sunindextype::try_from(values.len()).map_err(|_| Null("N_VNew_Serial"))?;
        // SAFETY: the context is live and outlives the vector.
        let v = Vector(non_null("N_VNew_Serial", unsafe { sys::N_VNew_Serial(len, ctx.0) })?);
        // SAFETY: a fresh vector of `values.len()` doubles that nothing else can reach yet.
        unsafe { slice_mut(v.0, values.len()) }.copy_from_slice(values);
        Ok(v)
    }

    fn len(&self) -> usize {
        // SAFETY: a live vector; every vector type reports its length.
        index(unsafe { sys::N_VGetLength(self.0) })
    }

    fn as_slice(&self) -> &[f64] {
        // SAFETY: a live vector of `len()` doubles. SUNDIALS writes it only inside the
        // stepping call, which takes its owner mutably, so not while this borrow lasts.
        unsafe { slice(self.0, self.len()) }
    }
}

impl Drop for Vector {
    fn drop(&mut self) {
        // SAFETY: created by `Vector::new` and not freed elsewhere; SUNDIALS keeps clones,
        // not it. N_VDestroy dispatches to the vector's own destructor.
        unsafe { sys::N_VDestroy(self.0) };
    }
}

/// An integrator memory, CVODE's or ERKStep's, with the function that frees it.
struct Memory {
    ptr: NonNull<c_void>,
    free: unsafe extern "C" fn(*mut *mut c_void),
}

impl Memory {
    /// # Safety
    /// `ptr` is a live integrator memory that `free` frees, owned by nothing else.
    unsafe fn new(
        ptr: *mut c_void,
        free: unsafe extern "C" fn(*mut *mut c_void),
        call: &'static str,
    ) -> Result<Self, Null> {
        let ptr = NonNull::new(ptr).ok_or(Null(call))?;
        Ok(Memory { ptr, free })
    }

    /// The pointer every SUNDIALS call on this integrator takes.
    fn ptr(&self) -> *mut c_void {
        self.ptr.as_ptr()
    }

    /// A `long` counter, as [`got`] reads it.
    ///
    /// # Safety
    /// `get` is one of this integrator's getters that write one `long`.
    unsafe fn long(&self, call: &'static str, get: LongGetter) -> u64 {
        let mut v: c_long = 0;
        // SAFETY: a live memory and, per the contract, its getter, which writes only `v`.
        let code = unsafe { get(self.ptr(), &mut v) };
        got(call, code, u64::try_from(v).unwrap_or(0))
    }
}

impl Drop for Memory {
    fn drop(&mut self) {
        let mut p = self.ptr();
        // SAFETY: owned and freed once, by its own destructor (`Memory::new`'s contract),
        // before the solvers, vector, user data and context it uses (see the module notes).
        unsafe { (self.free)(&mut p) };
    }
}

/// What CVODE and ERKStep do differently behind one [`Driver`]: the calls themselves,
/// the flags that name their failures, and their own set-up. Every method works on the
/// engine's own live memory; the callbacks the stepping runs reach the driver's
/// [`UserData`] only through shared references (see the module notes), so stepping is
/// safe whatever the caller holds.
///
/// # Safety
/// The methods that register callbacks or their user data are `unsafe`: every trampoline
/// registered with one memory must be for the same `P, E`, and the user data given must
/// be the pointer of a [`UserData<S, E>`] that is freed after the engine.
trait Engine: Sized {
    /// The flag of a failed allocation (`CV_MEM_FAIL`, `ARK_MEM_FAIL`), for constructors
    /// that return null.
    const MEM_FAIL: c_int;
    /// The failure of set-up call `call` with flag `code`.
    fn failed(call: &'static str, code: c_int) -> FailureKind;
    /// What a return of [`Engine::evolve`] means.
    fn classify(code: c_int) -> Return;
    /// Whether the method runs on grainsort's vector rather than Debian's serial one.
    fn rust_vector(options: &Options) -> bool;

    /// Makes the integrator memory for `options.method` (ERKStep's is also initialised at
    /// t = 0 from `y`, with `rhs`).
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn create(ctx: &Context, y: &Vector, rhs: RhsFn, options: &Options) -> Result<Self, FailureKind>;
    /// Initialises the memory at t = 0 from `y`, with `rhs` (CVODE's `CVodeInit`; ERKStep's
    /// was in [`Engine::create`]). Called after the error handler is installed.
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn init(&mut self, y: &Vector, rhs: RhsFn) -> Call;
    /// Installs `handler` with `data` as its user data.
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn set_error_handler(&mut self, handler: ErrHandlerFn, data: *mut c_void) -> Call;
    /// Makes `data` the user data of every callback.
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn set_user_data(&mut self, data: *mut c_void) -> Call;
    /// Scalar relative and absolute tolerances.
    fn set_tolerances(&mut self, rtol: f64, atol: f64) -> Call;
    /// Error weights from `efun` instead of tolerances (`CVodeWFtolerances`).
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn set_weight_function(&mut self, efun: EwtFn) -> Call;
    /// The first step size.
    fn set_init_step(&mut self, h0: f64) -> Call;
    /// Root finding on `count` event functions `g` (at most `c_int::MAX`, as SUNDIALS
    /// counts them).
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn root_init(&mut self, count: usize, g: RootFn) -> Call;
    /// One direction per event function given to [`Engine::root_init`].
    fn set_root_direction(&mut self, directions: &mut [c_int]) -> Call;
    /// No warning about event functions that are zero at the start.
    fn set_no_inactive_root_warn(&mut self) -> Call;
    /// The set-up only this integrator has (order, linear solvers, projection, table),
    /// with the trampolines for `P, E` it needs.
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn configure<S: System, E: Events>(
        &mut self,
        ctx: &Context,
        y: &Vector,
        problem: &Problem<'_, S>,
        options: &Options,
    ) -> Call;

    /// The step limit of the next [`Engine::evolve`].
    fn set_max_steps(&mut self, steps: c_long) -> Call;
    /// Steps towards `tout` (stepping past it and interpolating), leaving the state in `y`
    /// and its time in `t`; returns the stepping function's flag.
    fn evolve(&mut self, tout: f64, y: &mut Vector, t: &mut f64) -> c_int;
    /// Steps taken so far, checked: the driver's step budget depends on it.
    fn num_steps(&self) -> Result<u64, FailureKind>;
    /// After a root return: for each event function given to [`Engine::root_init`],
    /// whether it crossed zero.
    fn root_info(&self, found: &mut [c_int]) -> Call;
    /// The step size being attempted (as [`got`] reads it).
    fn current_step(&self) -> f64;
    /// The counters (as [`got`] reads them).
    fn stats(&self) -> Stats;

    /// Integrates quadratures from `q0` alongside y with `fq` (CVODES' `CVodeQuadInit`), their
    /// error in the step's error test at (`rtol`, `atol`). `Ok(false)`: the engine has none.
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn quadrature_init(&mut self, q0: &Vector, fq: RhsFn, rtol: f64, atol: f64) -> Result<bool, FailureKind>;
    /// The quadratures at the time the last [`Engine::evolve`] returned, into `q`; only called
    /// when [`Engine::quadrature_init`] returned true.
    fn quadratures(&self, q: &mut Vector) -> Call;

    /// Integrates the forward sensitivities from `s0` with `fs` (CVODES' `CVodeSensInit`,
    /// staggered corrector), with error weights scaled by `scales` (`CVodeSetSensParams`'
    /// `pbar`, `CVodeSensEEtolerances`), in the error test when `error_control`. `y` is the
    /// template of vectors a solver needs. `Ok(false)`: the engine has none.
    ///
    /// # Safety
    /// See the trait's.
    unsafe fn sensitivity_init(
        &mut self,
        ctx: &Context,
        y: &Vector,
        s0: &[Vector],
        fs: SensRhsFn,
        scales: &mut [f64],
        error_control: bool,
    ) -> Result<bool, FailureKind>;
    /// The sensitivities at the time the last [`Engine::evolve`] returned, into `s`; only
    /// called when [`Engine::sensitivity_init`] returned true.
    fn sensitivities(&self, s: &mut [Vector]) -> Call;
}

/// An [`Engine`] over a [`Problem`] and its [`Events`], with the logic they share: the
/// set-up, a step budget for the whole run, panics resumed, events and failures reported.
struct Driver<'a, En, S, E> {
    // Freed in this order; see the module notes.
    engine: En,
    y: Vector,
    /// The quadratures at `t`, when the problem has some and the engine integrates them.
    quad: Option<Vector>,
    /// The sensitivities at `t`, likewise; empty when there are none.
    sens: Vec<Vector>,
    data: UserData<'a, S, E>,
    ctx: Context,
    t: f64,
    max_steps: u64,
    method: Method,
    /// Event functions given to the engine: what its root arrays hold.
    n_events: usize,
}

/// CVODE for `options.method`, one of its BDF or Adams variants.
pub(crate) fn cvode<'a, S: System, E: Events>(
    problem: Problem<'a, S>,
    events: &'a E,
    options: &Options,
) -> Result<Box<dyn Integrator + 'a>, Failure> {
    Ok(Box::new(Driver::<multistep::Cvode, S, E>::new(problem, events, options)?))
}

/// ERKStep with the Dormand–Prince 5(4) table. `rtol`, `atol`, `max_steps` and
/// `initial_step` apply; the order is the table's. The problem's projection is not
/// applied: ERKStep has no projection interface.
pub(crate) fn erk<'a, S: System, E: Events>(
    problem: Problem<'a, S>,
    events: &'a E,
    options: &Options,
) -> Result<Box<dyn Integrator + 'a>, Failure> {
    Ok(Box::new(Driver::<arkode::Erk, S, E>::new(problem, events, options)?))
}

/// The failure of a set-up call, with what SUNDIALS said about it if anything.
fn setup_failure(kind: FailureKind, said: String) -> Failure {
    let call = if let FailureKind::Setup { call, .. } = kind { call } else { "set-up" };
    let mut message = format!("{call} failed during set-up");
    if !said.is_empty() {
        message = format!("{message}: {said}");
    }
    Failure { kind, tau: 0.0, step: 0.0, message }
}

impl<'a, En: Engine, S: System, E: Events> Driver<'a, En, S, E> {
    /// Sets the integrator up at t = 0 from the problem's initial state.
    fn new(problem: Problem<'a, S>, events: &'a E, options: &Options) -> Result<Self, Failure> {
        let null = |Null(call)| setup_failure(En::failed(call, En::MEM_FAIL), String::new());
        // Declared in the reverse of the order of freeing (see the module notes).
        let ctx = Context::new().map_err(null)?;
        let initial = problem.system().initial_state();
        let n_events = events.count();
        let spread = match options.norm {
            Norm::Rms => 1.0,
            Norm::Max => (initial.len() as f64).sqrt(),
        };
        let weights = [spread, options.rtol, options.atol];
        let data = UserData::new(Callbacks::new(problem, events, initial.len(), n_events, weights));
        let y = Vector::new(&initial, &ctx, En::rust_vector(options)).map_err(null)?;
        let n_quad = problem.quadrature().map_or(0, |q| q.count());
        let quad = (n_quad > 0)
            .then(|| Vector::new(&vec![0.0; n_quad], &ctx, En::rust_vector(options)))
            .transpose()
            .map_err(null)?;
        let sensitivity = problem.sensitivity();
        let sens = (0..sensitivity.map_or(0, |s| s.count()))
            .map(|j| {
                let mut s0 = vec![0.0; initial.len()];
                if let Some(s) = sensitivity {
                    s.initial(j, &mut s0);
                }
                Vector::new(&s0, &ctx, En::rust_vector(options))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(null)?;
        // SAFETY: the trampoline for P, E, whose user data will be `data`.
        let engine = unsafe { En::create(&ctx, &y, rhs_trampoline::<S, E>, options) }
            .map_err(|kind| setup_failure(kind, data.get().message.take()))?;
        let mut driver = Driver {
            engine,
            y,
            quad,
            sens,
            data,
            ctx,
            t: 0.0,
            max_steps: options.max_steps,
            method: options.method,
            n_events,
        };
        match driver.set_up(&problem, events, options) {
            Ok(()) => Ok(driver),
            Err(kind) => Err(setup_failure(kind, driver.data.get().message.take())),
        }
    }

    fn set_up(&mut self, problem: &Problem<'_, S>, events: &E, options: &Options) -> Call {
        let data = self.data.as_ptr();
        let e = &mut self.engine;
        // SAFETY: the driver's own UserData<S, E>, freed after the engine (field order),
        // and trampolines for P, E alone.
        unsafe {
            // Before CVodeInit, so that its errors are captured with their messages.
            e.set_error_handler(error_handler::<S, E>, data)?;
            e.set_user_data(data)?;
            e.init(&self.y, rhs_trampoline::<S, E>)?;
            e.configure::<S, E>(&self.ctx, &self.y, problem, options)?;
        }
        // SUNDIALS' tolerance setter checks them; the weight function then replaces the
        // weights it would compute.
        e.set_tolerances(options.rtol, options.atol)?;
        // SAFETY: as above; the weights read the tolerances from the driver's user data.
        unsafe { e.set_weight_function(error_weights::<S, E>)? };
        if let Some(h0) = options.initial_step {
            e.set_init_step(h0)?;
        }
        if self.n_events > 0 {
            // SAFETY: as above.
            unsafe { e.root_init(self.n_events, root_trampoline::<S, E>)? };
            // SUNDIALS reads one direction per event function: missing ones are both (0).
            let mut directions = events.directions();
            directions.resize(self.n_events, 0);
            e.set_root_direction(&mut directions)?;
            e.set_no_inactive_root_warn()?;
        }
        if let Some(q) = &self.quad {
            // SAFETY: the trampoline for P, E, as above.
            let on = unsafe { e.quadrature_init(q, quadrature_trampoline::<S, E>, options.rtol, options.atol)? };
            if !on {
                self.quad = None;
            }
        }
        if !self.sens.is_empty() {
            let scale = |j| problem.sensitivity().map_or(1.0, |s| s.scale(j));
            let mut scales: Vec<f64> = (0..self.sens.len()).map(scale).collect();
            let fs = sensitivity_trampoline::<S, E>;
            // SAFETY: the trampoline for P, E, as above.
            if !unsafe {
                e.sensitivity_init(&self.ctx, &self.y, &self.sens, fs, &mut scales, options.sensitivity_error_control)?
            } {
                self.sens.clear();
            }
        }
        Ok(())
    }

    /// Reads what the engine integrates besides the state at the time it returned.
    fn read_extras(&mut self) -> Call {
        if let Some(q) = self.quad.as_mut() {
            self.engine.quadratures(q)?;
        }
        if !self.sens.is_empty() {
            self.engine.sensitivities(&mut self.sens)?;
        }
        Ok(())
    }

    /// A failure at the current time, with the step being attempted and SUNDIALS' message.
    fn failure(&self, kind: FailureKind) -> Failure {
        let message = self.data.get().message.take();
        Failure { kind, tau: self.t, step: self.engine.current_step(), message }
    }
}

impl<En: Engine, S: System, E: Events> Integrator for Driver<'_, En, S, E> {
    fn advance(&mut self, tout: f64) -> Result<Advance, Failure> {
        // max_steps is a budget for the whole run, while SUNDIALS counts per call.
        let taken = self.engine.num_steps().map_err(|kind| self.failure(kind))?;
        let remaining = self.max_steps.saturating_sub(taken);
        let mut t = self.t;
        let outcome = if remaining == 0 {
            Return::TooMuchWork
        } else {
            let limit = c_long::try_from(remaining).unwrap_or(c_long::MAX);
            self.engine.set_max_steps(limit).map_err(|kind| self.failure(kind))?;
            En::classify(self.engine.evolve(tout, &mut self.y, &mut t))
        };
        self.t = t;
        if let Some(payload) = self.data.get().panic.take() {
            resume_unwind(payload);
        }
        // After a failure too, the values at the time reached; a getter's own failure then
        // gives way to the run's.
        let extras = self.read_extras();
        if matches!(outcome, Return::Reached | Return::Root) {
            extras.map_err(|kind| self.failure(kind))?;
        }
        // Whatever flag the interrupted right-hand side made the stepping return (CV_RHSFUNC_FAIL,
        // ARK_RHSFUNC_FAIL, or a linear-solver failure for a difference-quotient Jacobian).
        if self.data.get().interrupted.get() {
            let mut failure = self.failure(FailureKind::Interrupted);
            failure.message = "interrupted".into();
            return Err(failure);
        }
        match outcome {
            Return::Reached => Ok(Advance::Reached),
            Return::Root => {
                let mut found = vec![0 as c_int; self.n_events];
                self.engine.root_info(&mut found).map_err(|kind| self.failure(kind))?;
                Ok(Advance::Event(found.iter().enumerate().filter(|(_, &f)| f != 0).map(|(k, _)| k).collect()))
            }
            // The limit set above is what remains of max_steps, so this is the run's budget.
            Return::TooMuchWork => {
                let mut failure =
                    self.failure(FailureKind::StepBudget { max_steps: self.max_steps, method: self.method });
                if failure.message.is_empty() {
                    failure.message = format!("the step budget max_steps = {} is used up", self.max_steps);
                }
                Err(failure)
            }
            Return::Failed(kind) => Err(self.failure(kind)),
        }
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn state(&self) -> &[f64] {
        self.y.as_slice()
    }

    fn stats(&self) -> Stats {
        self.engine.stats()
    }

    fn quadratures(&self) -> Option<&[f64]> {
        self.quad.as_ref().map(Vector::as_slice)
    }

    fn sensitivity(&self, j: usize) -> Option<&[f64]> {
        self.sens.get(j).map(Vector::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{integrate, integrator, BandSink, Configuration, LinearSolver, Projection, RhsError};
    use std::panic::{catch_unwind, AssertUnwindSafe};

    /// Where [`Decay`] panics.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Site {
        Rhs,
        Jacobian,
        Events,
        Projection,
        /// The right-hand side called by the difference quotients of the linear-system hook.
        DifferenceQuotient,
    }

    /// dy/dt = −y from (1, 2, 3), one event at y₀ = ½ (t = ln 2), panicking at `site` once
    /// y₀ < e^(−1), i.e. past t = 1, where every callback sees the state.
    ///
    /// Every state the integrators form keeps y₁ = 2y₀ exactly (their vector operations act
    /// element-wise and scale exactly by 2, and J is diagonal), while the difference
    /// quotients' first group perturbs y₀ alone: a right-hand side at a state without it is
    /// theirs.
    struct Decay(Option<Site>);

    impl Decay {
        fn check(&self, site: Site, y: &[f64]) {
            let reached = site != Site::DifferenceQuotient || y[1] != 2.0 * y[0];
            if self.0 == Some(site) && reached && y[0] < (-1.0f64).exp() {
                panic!("injected {site:?} panic at y₀ = {}", y[0]);
            }
        }
    }

    impl System for Decay {
        fn len(&self) -> usize {
            3
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![1.0, 2.0, 3.0]
        }
        fn bandwidths(&self) -> (usize, usize) {
            (1, 1)
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            self.check(Site::Rhs, y);
            self.check(Site::DifferenceQuotient, y);
            dy.iter_mut().zip(y).for_each(|(d, y)| *d = -y);
            Ok(())
        }
        fn jacobian<S: BandSink>(&self, _t: f64, y: &[f64], jac: &mut S) {
            self.check(Site::Jacobian, y);
            (0..y.len()).for_each(|i| jac.set(i, i, -1.0));
        }
    }

    impl Projection for Decay {
        fn is_admissible(&self, _: &[f64]) -> bool {
            false
        }
        fn project(&self, y: &mut [f64]) -> bool {
            self.check(Site::Projection, y);
            false
        }
    }

    /// The problem of a [`Decay`]: itself, projected onto itself.
    fn problem(decay: &Decay) -> Problem<'_, Decay> {
        Problem::new(decay).with_projection(decay)
    }

    const BAND: Configuration = Configuration::bdf(LinearSolver::Band);
    const SUNDIALS_BAND: Configuration = Configuration::bdf(LinearSolver::SundialsBand);
    const DQ_BAND: Configuration = Configuration::bdf(LinearSolver::DqBand);
    const DENSE: Configuration = Configuration::bdf(LinearSolver::Dense);
    const ADAMS: Configuration = Configuration::of(Method::Adams);
    const ERK: Configuration = Configuration::of(Method::Erk);

    impl Events for Decay {
        fn count(&self) -> usize {
            1
        }
        fn directions(&self) -> Vec<i32> {
            vec![-1]
        }
        fn eval(&self, _t: f64, y: &[f64], out: &mut [f64]) {
            self.check(Site::Events, y);
            out[0] = y[0] - 0.5;
        }
    }

    fn options(method: Configuration) -> Options {
        Options { rtol: 1e-8, atol: 1e-12, ..Options::default() }.with_configuration(method)
    }

    /// Integrates to t = 2, recording event times.
    fn run(decay: &Decay, method: Configuration) -> Result<(Vec<f64>, Vec<f64>, Stats), Failure> {
        struct Seen(Vec<f64>);
        impl crate::solver::Observer for Seen {
            fn event(&mut self, t: f64, _: usize) {
                self.0.push(t);
            }
        }
        let mut integ = integrator(problem(decay), decay, &options(method))?;
        let mut seen = Seen(Vec::new());
        integrate(integ.as_mut(), [0.5, 2.0], &[], &[], &mut seen)?;
        Ok((integ.state().to_vec(), seen.0, integ.stats()))
    }

    #[test]
    fn every_method_solves_the_decay_and_finds_its_event() {
        for method in [BAND, SUNDIALS_BAND, DQ_BAND, DENSE, ADAMS, ERK] {
            let (y, events, stats) = run(&Decay(None), method).unwrap();
            for (i, yi) in y.iter().enumerate() {
                let exact = (i + 1) as f64 * (-2.0f64).exp();
                assert!((yi - exact).abs() < 1e-6, "{method}: y[{i}] = {yi}, e^(−2)·{} = {exact}", i + 1);
            }
            assert_eq!(events.len(), 1, "{method}: {events:?}");
            assert!((events[0] - 2.0f64.ln()).abs() < 1e-6, "{method}: event at {}", events[0]);
            assert!(stats.steps > 10 && stats.event_evals > 0, "{method}: {stats:?}");
        }
    }

    /// The max norm's weights (√N larger) make every method take more steps for the same
    /// problem, and reach at least the same accuracy.
    #[test]
    fn the_max_norm_tightens_every_methods_test() {
        for method in [BAND, SUNDIALS_BAND, ADAMS, ERK] {
            let problem = Decay(None);
            let steps_and_error = |norm| {
                let options = Options { norm, rtol: 1e-5, atol: 1e-8, ..options(method) };
                let mut integ = integrator(Problem::new(&problem), &(), &options).unwrap();
                integ.advance(2.0).unwrap();
                let exact = |i: usize| (i + 1) as f64 * (-2.0f64).exp();
                let error = integ.state().iter().enumerate().fold(0.0f64, |m, (i, y)| m.max((y - exact(i)).abs()));
                (integ.stats().steps, error)
            };
            let (rms, max) = (steps_and_error(Norm::Rms), steps_and_error(Norm::Max));
            assert!(max.0 > rms.0, "{method}: {} steps with the max norm, {} with rms", max.0, rms.0);
            assert!(max.1 < 1e-4, "{method}: error {} with the max norm", max.1);
        }
    }

    /// Each callback's panic is re-raised once SUNDIALS has returned, with its payload;
    /// the memory is freed during the unwind and a new integrator works.
    #[test]
    fn a_panic_in_any_callback_is_resumed_after_sundials_returns() {
        let cases = [
            (Site::Rhs, &[BAND, SUNDIALS_BAND, DQ_BAND, DENSE, ADAMS, ERK][..]),
            // The linear-system hook with the analytic Jacobian (band and dense), and
            // Debian's band Jacobian function.
            (Site::Jacobian, &[BAND, SUNDIALS_BAND, DENSE]),
            (Site::Events, &[BAND, ADAMS, ERK]),
            (Site::Projection, &[BAND, SUNDIALS_BAND]),
            // The right-hand side inside the linear-system hook.
            (Site::DifferenceQuotient, &[DQ_BAND]),
        ];
        for (site, methods) in cases {
            for &method in methods {
                let problem = Decay(Some(site));
                let payload = catch_unwind(AssertUnwindSafe(|| run(&problem, method))).unwrap_err();
                let msg = payload.downcast_ref::<String>().map(String::as_str).unwrap_or("");
                assert!(msg.starts_with(&format!("injected {site:?} panic")), "{method}, {site:?}: {msg:?}");
            }
        }
        assert!(run(&Decay(None), BAND).is_ok());
        // Only the difference quotients reach their site.
        for method in [BAND, SUNDIALS_BAND, DENSE, ADAMS, ERK] {
            assert!(run(&Decay(Some(Site::DifferenceQuotient)), method).is_ok(), "{method}");
        }
    }

    #[test]
    fn a_failing_setup_call_is_named_with_sundials_message() {
        let setup = |method, change: fn(&mut Options)| {
            let mut o = options(method);
            change(&mut o);
            let problem = Decay(None);
            integrator(Problem::new(&problem), &problem, &o).err().expect("the set-up fails")
        };
        let f = setup(BAND, |o| o.rtol = -1.0);
        assert_eq!(
            f.kind,
            FailureKind::Setup { call: "CVodeSStolerances", flag: "CV_ILL_INPUT", code: sys::CV_ILL_INPUT }
        );
        // The error handler is installed before anything can fail.
        assert_eq!(f.message, "CVodeSStolerances failed during set-up: reltol < 0 illegal.");
        let f = setup(ADAMS, |o| o.max_order = Some(0));
        assert_eq!(
            f.kind,
            FailureKind::Setup { call: "CVodeSetMaxOrd", flag: "CV_ILL_INPUT", code: sys::CV_ILL_INPUT }
        );
        let f = setup(ERK, |o| o.atol = -1.0);
        assert_eq!(f.kind, FailureKind::Setup { call: "ERKStepSStolerances", flag: "ARK_ILL_INPUT", code: -22 });
        assert_eq!((f.flag_name(), f.code(), f.tau, f.step), ("ARK_ILL_INPUT", Some(-22), 0.0, 0.0));
        let problem = Decay(None);
        let f = Driver::<multistep::Cvode, _, _>::new(Problem::new(&problem), &problem, &options(ERK)).err().unwrap();
        assert_eq!(f.kind, FailureKind::Setup { call: "CVodeCreate", flag: "CV_ILL_INPUT", code: sys::CV_ILL_INPUT });
    }

    #[test]
    fn the_step_budget_spans_calls_and_is_typed() {
        for method in [BAND, ERK] {
            let problem = Decay(None);
            let mut integ =
                integrator(Problem::new(&problem), &(), &Options { max_steps: 8, ..options(method) }).unwrap();
            let f = integ.advance(2.0).unwrap_err();
            assert_eq!(f.kind, FailureKind::StepBudget { max_steps: 8, method: method.method });
            assert_eq!(integ.stats().steps, 8);
            assert!(f.tau > 0.0 && f.tau < 2.0 && f.tau == integ.time() && f.step > 0.0, "{f:?}");
            // Nothing is left for a second call, which does not step at all.
            let again = integ.advance(2.0).unwrap_err();
            assert_eq!((again.kind, again.tau), (f.kind, f.tau));
            assert_eq!(again.message, "the step budget max_steps = 8 is used up");
            assert_eq!(integ.stats().steps, 8);
        }
    }
}
