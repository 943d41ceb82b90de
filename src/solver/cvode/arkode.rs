//! ARKODE's ERKStep (adaptive explicit Runge–Kutta, Dormand–Prince 5(4)) as an
//! [`Engine`], from the same SUNDIALS 6.4.1 as CVODES.
//!
//! sundials-sys links `libsundials_arkode` but generates no bindings for it, so the few
//! functions used are declared here, copied from `arkode/arkode_erkstep.h` of SUNDIALS 6.4.1
//! (the version the parent module asserts). The trampolines and the error handler are the
//! ones CVODE uses: ERKStep's `ARKRhsFn`, `ARKRootFn` and `ARKErrHandlerFn` have the same C
//! signatures as CVODE's, and `ARK_WARNING` equals `CV_WARNING`.

use super::flags::{ark, arkode_return, arkode_setup, Return};
use super::{
    got, Call, Context, Engine, ErrHandlerFn, EwtFn, LongGetter, Memory, Null, RhsFn, RootFn, SensRhsFn, Vector,
};
use crate::solver::{Events, FailureKind, Options, Problem, Stats, System};
use std::ffi::{c_int, c_long, c_void};
use sundials_sys as sys;

/// `ARKODE_DORMAND_PRINCE_7_4_5` of `ARKODE_ERKTableID` (`arkode/arkode_butcher_erk.h`).
const DORMAND_PRINCE_7_4_5: c_int = 8;
/// The order of the Dormand–Prince solution.
const DORMAND_PRINCE_ORDER: u32 = 5;
/// `ARK_NORMAL` (`arkode/arkode.h`): step past tout and interpolate.
const ARK_NORMAL: c_int = 1;

// sundials-sys 0.6.2 links libsundials_arkode but generates no ARKODE bindings (its
// wrapper.h omits the headers): these are the 6.4.1 prototypes of arkode_erkstep.h.
extern "C" {
    pub(super) fn ERKStepCreate(f: Option<RhsFn>, t0: f64, y0: sys::N_Vector, sunctx: sys::SUNContext) -> *mut c_void;
    pub(super) fn ERKStepSStolerances(mem: *mut c_void, reltol: f64, abstol: f64) -> c_int;
    fn ERKStepWFtolerances(mem: *mut c_void, efun: Option<EwtFn>) -> c_int;
    fn ERKStepRootInit(mem: *mut c_void, nrtfn: c_int, g: Option<RootFn>) -> c_int;
    fn ERKStepSetTableNum(mem: *mut c_void, etable: c_int) -> c_int;
    fn ERKStepSetMaxNumSteps(mem: *mut c_void, mxsteps: c_long) -> c_int;
    fn ERKStepSetInitStep(mem: *mut c_void, hin: f64) -> c_int;
    fn ERKStepSetRootDirection(mem: *mut c_void, rootdir: *mut c_int) -> c_int;
    fn ERKStepSetNoInactiveRootWarn(mem: *mut c_void) -> c_int;
    fn ERKStepSetErrHandlerFn(mem: *mut c_void, ehfun: Option<ErrHandlerFn>, eh_data: *mut c_void) -> c_int;
    fn ERKStepSetUserData(mem: *mut c_void, user_data: *mut c_void) -> c_int;
    pub(super) fn ERKStepEvolve(
        mem: *mut c_void,
        tout: f64,
        yout: sys::N_Vector,
        tret: *mut f64,
        itask: c_int,
    ) -> c_int;
    pub(super) fn ERKStepGetNumSteps(mem: *mut c_void, nsteps: *mut c_long) -> c_int;
    fn ERKStepGetNumRhsEvals(mem: *mut c_void, nfevals: *mut c_long) -> c_int;
    fn ERKStepGetNumErrTestFails(mem: *mut c_void, netfails: *mut c_long) -> c_int;
    fn ERKStepGetNumGEvals(mem: *mut c_void, ngevals: *mut c_long) -> c_int;
    fn ERKStepGetLastStep(mem: *mut c_void, hlast: *mut f64) -> c_int;
    fn ERKStepGetCurrentStep(mem: *mut c_void, hcur: *mut f64) -> c_int;
    fn ERKStepGetRootInfo(mem: *mut c_void, rootsfound: *mut c_int) -> c_int;
    pub(super) fn ERKStepFree(mem: *mut *mut c_void);
}

/// Checks the return value of an ERKStep call.
fn check(call: &'static str, code: c_int) -> Call {
    if code < 0 {
        return Err(arkode_setup(call, code));
    }
    Ok(())
}

/// ERKStep's memory, with the Dormand–Prince 7-stage 5(4) table.
pub(super) struct Erk {
    mem: Memory,
    /// Whether root finding is on; ERKStep's event counter fails without it.
    roots: bool,
}

impl Erk {
    fn mem(&self) -> *mut c_void {
        self.mem.ptr()
    }
}

impl Engine for Erk {
    const MEM_FAIL: c_int = ark::ARK_MEM_FAIL;

    fn failed(call: &'static str, code: c_int) -> FailureKind {
        arkode_setup(call, code)
    }

    fn classify(code: c_int) -> Return {
        arkode_return(code)
    }

    fn rust_vector(_options: &Options) -> bool {
        true
    }

    unsafe fn create(ctx: &Context, y: &Vector, rhs: RhsFn, _options: &Options) -> Result<Self, FailureKind> {
        // SAFETY: live context and vector; ERKStep copies y0, and ERKStepFree frees what
        // ERKStepCreate made.
        let mem = unsafe { Memory::new(ERKStepCreate(Some(rhs), 0.0, y.0, ctx.0), ERKStepFree, "ERKStepCreate") };
        Ok(Erk { mem: mem.map_err(|Null(call)| arkode_setup(call, ark::ARK_MEM_FAIL))?, roots: false })
    }

    unsafe fn init(&mut self, _y: &Vector, _rhs: RhsFn) -> Call {
        Ok(())
    }

    unsafe fn set_error_handler(&mut self, handler: ErrHandlerFn, data: *mut c_void) -> Call {
        // SAFETY: live memory; the driver keeps `data` alive until after the memory is freed.
        check("ERKStepSetErrHandlerFn", unsafe { ERKStepSetErrHandlerFn(self.mem(), Some(handler), data) })
    }

    unsafe fn set_user_data(&mut self, data: *mut c_void) -> Call {
        // SAFETY: as for the error handler.
        check("ERKStepSetUserData", unsafe { ERKStepSetUserData(self.mem(), data) })
    }

    fn set_tolerances(&mut self, rtol: f64, atol: f64) -> Call {
        // SAFETY: live memory.
        check("ERKStepSStolerances", unsafe { ERKStepSStolerances(self.mem(), rtol, atol) })
    }

    unsafe fn set_weight_function(&mut self, efun: EwtFn) -> Call {
        // SAFETY: live memory; ERKStep calls efun with the user data set before.
        check("ERKStepWFtolerances", unsafe { ERKStepWFtolerances(self.mem(), Some(efun)) })
    }

    fn set_init_step(&mut self, h0: f64) -> Call {
        // SAFETY: live memory.
        check("ERKStepSetInitStep", unsafe { ERKStepSetInitStep(self.mem(), h0) })
    }

    unsafe fn root_init(&mut self, count: usize, g: RootFn) -> Call {
        let count = c_int::try_from(count).map_err(|_| arkode_setup("ERKStepRootInit", ark::ARK_ILL_INPUT))?;
        // SAFETY: live memory.
        check("ERKStepRootInit", unsafe { ERKStepRootInit(self.mem(), count, Some(g)) })?;
        self.roots = true;
        Ok(())
    }

    fn set_root_direction(&mut self, directions: &mut [c_int]) -> Call {
        // SAFETY: live memory; ERKStep reads one direction per event function, which the
        // driver's slice holds.
        check("ERKStepSetRootDirection", unsafe { ERKStepSetRootDirection(self.mem(), directions.as_mut_ptr()) })
    }

    fn set_no_inactive_root_warn(&mut self) -> Call {
        // SAFETY: live memory.
        check("ERKStepSetNoInactiveRootWarn", unsafe { ERKStepSetNoInactiveRootWarn(self.mem()) })
    }

    unsafe fn configure<S: System, E: Events>(
        &mut self,
        _: &Context,
        _: &Vector,
        _: &Problem<'_, S>,
        _: &Options,
    ) -> Call {
        // SAFETY: live memory.
        check("ERKStepSetTableNum", unsafe { ERKStepSetTableNum(self.mem(), DORMAND_PRINCE_7_4_5) })
    }

    fn set_max_steps(&mut self, steps: c_long) -> Call {
        // SAFETY: live memory.
        check("ERKStepSetMaxNumSteps", unsafe { ERKStepSetMaxNumSteps(self.mem(), steps) })
    }

    fn evolve(&mut self, tout: f64, y: &mut Vector, t: &mut f64) -> c_int {
        // SAFETY: live memory and output vector, which nothing borrows while ERKStepEvolve
        // writes it (`&mut`); the callbacks it runs are sound whatever the caller holds
        // (see the parent's notes on the user-data pointer).
        unsafe { ERKStepEvolve(self.mem(), tout, y.0, t, ARK_NORMAL) }
    }

    fn num_steps(&self) -> Result<u64, FailureKind> {
        let mut steps: c_long = 0;
        // SAFETY: live memory; only `steps` is written.
        check("ERKStepGetNumSteps", unsafe { ERKStepGetNumSteps(self.mem(), &mut steps) })?;
        Ok(u64::try_from(steps).unwrap_or(0))
    }

    fn root_info(&self, found: &mut [c_int]) -> Call {
        // SAFETY: live memory; ERKStep writes one flag per event function, which `found` holds.
        check("ERKStepGetRootInfo", unsafe { ERKStepGetRootInfo(self.mem(), found.as_mut_ptr()) })
    }

    fn current_step(&self) -> f64 {
        let mut step = 0.0;
        // SAFETY: live memory; only `step` is written.
        let code = unsafe { ERKStepGetCurrentStep(self.mem(), &mut step) };
        got("ERKStepGetCurrentStep", code, step)
    }

    fn stats(&self) -> Stats {
        let mem = &self.mem;
        // SAFETY: every use of `long` below passes one of ERKStep's getters of a `long` counter.
        let long = |call, get: LongGetter| unsafe { mem.long(call, get) };
        let mut last_step = 0.0;
        // SAFETY: live memory; the getter writes only its output.
        let code = unsafe { ERKStepGetLastStep(mem.ptr(), &mut last_step) };
        Stats {
            steps: long("ERKStepGetNumSteps", ERKStepGetNumSteps),
            rhs_evals: long("ERKStepGetNumRhsEvals", ERKStepGetNumRhsEvals),
            error_test_fails: long("ERKStepGetNumErrTestFails", ERKStepGetNumErrTestFails),
            event_evals: if self.roots { long("ERKStepGetNumGEvals", ERKStepGetNumGEvals) } else { 0 },
            last_step: got("ERKStepGetLastStep", code, last_step),
            last_order: DORMAND_PRINCE_ORDER,
            ..Stats::default()
        }
    }

    /// ERKStep in SUNDIALS 6.4 has no quadratures.
    unsafe fn quadrature_init(&mut self, _: &Vector, _: RhsFn, _: f64, _: f64) -> Result<bool, FailureKind> {
        Ok(false)
    }

    /// Never called: [`Erk::quadrature_init`] refuses quadratures.
    fn quadratures(&self, _: &mut Vector) -> Call {
        Ok(())
    }

    /// ERKStep has no sensitivity analysis.
    unsafe fn sensitivity_init(
        &mut self,
        _: &Context,
        _: &Vector,
        _: &[Vector],
        _: SensRhsFn,
        _: &mut [f64],
        _: bool,
    ) -> Result<bool, FailureKind> {
        Ok(false)
    }

    /// Never called: [`Erk::sensitivity_init`] refuses sensitivities.
    fn sensitivities(&self, _: &mut [Vector]) -> Call {
        Ok(())
    }
}
