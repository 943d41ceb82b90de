//! CVODE's linear multistep methods as an [`Engine`]: BDF with grainsort's band or dense LU
//! through the linear-system hook, or with Debian's band solver (`bdf-band-sundials`), and
//! Adams with fixed-point iteration.

use super::callbacks::{jacobian, linear_system, projection};
use super::flags::{cvls_setup, cvode_return, cvode_setup, Return};
use super::linsys::{self, Jacobian, Lu, NewtonSystem};
use super::{
    freed, got, non_null, Call, Context, Engine, ErrHandlerFn, EwtFn, LongGetter, Memory, Null, RhsFn, RootFn,
    SensRhsFn, Vector,
};
use crate::solver::band::BandLu;
use crate::solver::dense::DenseLu;
use crate::solver::{
    Configuration, Events, FailureKind, LinearSolver, Method, Options, Problem, Stats, System, DEFAULT_JACOBIAN_STEPS,
};
use std::ffi::{c_int, c_long, c_void};
use sundials_sys as sys;

/// Checks the return value of a CVODE call.
fn check(call: &'static str, code: c_int) -> Call {
    if code < 0 {
        return Err(cvode_setup(call, code));
    }
    Ok(())
}

/// Checks the return value of a call of CVODE's linear-solver interface.
fn check_ls(call: &'static str, code: c_int) -> Call {
    if code != 0 {
        return Err(cvls_setup(call, code));
    }
    Ok(())
}

/// A constructor that returned null.
fn null(Null(call): Null) -> FailureKind {
    cvode_setup(call, sys::CV_MEM_FAIL)
}

struct Matrix(sys::SUNMatrix);

impl Drop for Matrix {
    fn drop(&mut self) {
        // SAFETY: created by SUNBandMatrix or `linsys::matrix`; CVODE does not free it. SUNMatDestroy dispatches to the matrix's own destructor.
        unsafe { sys::SUNMatDestroy(self.0) };
    }
}

struct LinearSolverHandle(sys::SUNLinearSolver);

impl Drop for LinearSolverHandle {
    fn drop(&mut self) {
        // SAFETY: created by SUNLinSol_Band or `linsys::solver`; CVODE does not free it.
        freed("SUNLinSolFree", unsafe { sys::SUNLinSolFree(self.0) });
    }
}

struct NonlinearSolver(sys::SUNNonlinearSolver);

impl Drop for NonlinearSolver {
    fn drop(&mut self) {
        // SAFETY: created by SUNNonlinSol_FixedPoint; a user-attached solver is not freed by CVODE.
        freed("SUNNonlinSolFree", unsafe { sys::SUNNonlinSolFree(self.0) });
    }
}

/// CVODE's memory and the solvers attached to it.
pub(super) struct Cvode {
    // Freed in this order: the memory before the solvers it uses.
    mem: Memory,
    nonlinear: Option<NonlinearSolver>,
    /// Adams' fixed-point iteration for the sensitivities; BDF's Newton one is CVODES' own.
    nonlinear_sens: Option<NonlinearSolver>,
    linear: Option<LinearSolverHandle>,
    matrix: Option<Matrix>,
}

impl Cvode {
    fn mem(&self) -> *mut c_void {
        self.mem.ptr()
    }

    /// Attaches `matrix` and `solver` (`CVodeSetLinearSolver`), each owned here as soon as
    /// it exists.
    fn attach(
        &mut self,
        matrix: Result<sys::SUNMatrix, Null>,
        solver: impl FnOnce(sys::SUNMatrix) -> Result<sys::SUNLinearSolver, Null>,
    ) -> Call {
        let a = matrix.map_err(null)?;
        self.matrix = Some(Matrix(a));
        let ls = solver(a).map_err(null)?;
        self.linear = Some(LinearSolverHandle(ls));
        // SAFETY: live memory, and a matrix and solver that it uses and that outlive it.
        check_ls("CVodeSetLinearSolver", unsafe { sys::CVodeSetLinearSolver(self.mem(), ls, a) })
    }
}

impl Engine for Cvode {
    const MEM_FAIL: c_int = sys::CV_MEM_FAIL;

    fn failed(call: &'static str, code: c_int) -> FailureKind {
        cvode_setup(call, code)
    }

    fn classify(code: c_int) -> Return {
        cvode_return(code)
    }

    fn rust_vector(options: &Options) -> bool {
        // Debian's band linear solver accepts only its own serial vector; every other method
        // has grainsort's linear solver, or none.
        options.configuration() != Configuration::bdf(LinearSolver::SundialsBand)
    }

    unsafe fn create(ctx: &Context, _y: &Vector, _rhs: RhsFn, options: &Options) -> Result<Self, FailureKind> {
        let lmm = match options.method {
            Method::Adams => sys::CV_ADAMS,
            Method::Erk | Method::ExplicitFixed => return Err(cvode_setup("CVodeCreate", sys::CV_ILL_INPUT)),
            _ => sys::CV_BDF,
        };
        // SAFETY: a live context; CVodeFree frees what CVodeCreate made.
        let mem = unsafe { Memory::new(sys::CVodeCreate(lmm, ctx.0), sys::CVodeFree, "CVodeCreate") }.map_err(null)?;
        Ok(Cvode { mem, nonlinear: None, nonlinear_sens: None, linear: None, matrix: None })
    }

    unsafe fn init(&mut self, y: &Vector, rhs: RhsFn) -> Call {
        // SAFETY: live memory and vector; CVODE copies y0.
        check("CVodeInit", unsafe { sys::CVodeInit(self.mem(), Some(rhs), 0.0, y.0) })
    }

    unsafe fn set_error_handler(&mut self, handler: ErrHandlerFn, data: *mut c_void) -> Call {
        // SAFETY: live memory; the driver keeps `data` alive until after the memory is freed.
        check("CVodeSetErrHandlerFn", unsafe { sys::CVodeSetErrHandlerFn(self.mem(), Some(handler), data) })
    }

    unsafe fn set_user_data(&mut self, data: *mut c_void) -> Call {
        // SAFETY: as for the error handler.
        check("CVodeSetUserData", unsafe { sys::CVodeSetUserData(self.mem(), data) })
    }

    fn set_tolerances(&mut self, rtol: f64, atol: f64) -> Call {
        // SAFETY: live memory.
        check("CVodeSStolerances", unsafe { sys::CVodeSStolerances(self.mem(), rtol, atol) })
    }

    unsafe fn set_weight_function(&mut self, efun: EwtFn) -> Call {
        // SAFETY: live memory; CVODE calls efun with the user data set before.
        check("CVodeWFtolerances", unsafe { sys::CVodeWFtolerances(self.mem(), Some(efun)) })
    }

    fn set_init_step(&mut self, h0: f64) -> Call {
        // SAFETY: live memory.
        check("CVodeSetInitStep", unsafe { sys::CVodeSetInitStep(self.mem(), h0) })
    }

    unsafe fn root_init(&mut self, count: usize, g: RootFn) -> Call {
        let count = c_int::try_from(count).map_err(|_| cvode_setup("CVodeRootInit", sys::CV_ILL_INPUT))?;
        // SAFETY: live memory.
        check("CVodeRootInit", unsafe { sys::CVodeRootInit(self.mem(), count, Some(g)) })
    }

    fn set_root_direction(&mut self, directions: &mut [c_int]) -> Call {
        // SAFETY: live memory; CVODE reads one direction per event function, which the
        // driver's slice holds.
        check("CVodeSetRootDirection", unsafe { sys::CVodeSetRootDirection(self.mem(), directions.as_mut_ptr()) })
    }

    fn set_no_inactive_root_warn(&mut self) -> Call {
        // SAFETY: live memory.
        check("CVodeSetNoInactiveRootWarn", unsafe { sys::CVodeSetNoInactiveRootWarn(self.mem()) })
    }

    unsafe fn configure<S: System, E: Events>(
        &mut self,
        ctx: &Context,
        y: &Vector,
        problem: &Problem<'_, S>,
        options: &Options,
    ) -> Call {
        let mem = self.mem();
        let order = options.max_order.unwrap_or(options.method.info().max_order);
        let order = c_int::try_from(order).map_err(|_| cvode_setup("CVodeSetMaxOrd", sys::CV_ILL_INPUT))?;
        // SAFETY: live memory.
        check("CVodeSetMaxOrd", unsafe { sys::CVodeSetMaxOrd(mem, order) })?;
        if options.method.info().implicit {
            let on = options.stability_limit_detection.into();
            // SAFETY: live memory.
            check("CVodeSetStabLimDet", unsafe { sys::CVodeSetStabLimDet(mem, on) })?;
        }
        let n = y.len();
        let (lower, upper) = problem.system().bandwidths();
        // Every constructor below gets a live context, which outlives what is made
        // with it; `y` is a live serial vector where Debian's solver is used.
        match (options.method, options.linear_solver) {
            (Method::Bdf, LinearSolver::Band | LinearSolver::DqBand | LinearSolver::Dense) => {
                let lu = match options.linear_solver {
                    LinearSolver::Dense => Lu::Dense(DenseLu::new(n)),
                    _ => Lu::Band(BandLu::new(n, lower, upper)),
                };
                // The difference quotients read the error weights and step size from this
                // memory, which is freed before the matrix (field order).
                let source = match options.linear_solver {
                    LinearSolver::DqBand => Jacobian::DifferenceQuotient { memory: mem },
                    _ => Jacobian::Analytic,
                };
                // SAFETY: as above.
                let a = unsafe { linsys::matrix(NewtonSystem::new(lu, source), ctx.0) };
                self.attach(non_null("SUNMatNewEmpty", a), |_| {
                    // SAFETY: as above.
                    non_null("SUNLinSolNewEmpty", unsafe { linsys::solver(ctx.0) })
                })?;
                // SAFETY: live memory with the linear solver attached.
                check_ls("CVodeSetLinSysFn", unsafe { sys::CVodeSetLinSysFn(mem, Some(linear_system::<S, E>)) })?;
            }
            (Method::Bdf, LinearSolver::SundialsBand) => {
                let (n, lower, upper) =
                    (n as sys::sunindextype, lower as sys::sunindextype, upper as sys::sunindextype);
                // SAFETY: as above.
                let a = non_null("SUNBandMatrix", unsafe { sys::SUNBandMatrix(n, upper, lower, ctx.0) });
                // SAFETY: as above.
                self.attach(a, |a| non_null("SUNLinSol_Band", unsafe { sys::SUNLinSol_Band(y.0, a, ctx.0) }))?;
                // SAFETY: live memory with the linear solver attached.
                check_ls("CVodeSetJacFn", unsafe { sys::CVodeSetJacFn(mem, Some(jacobian::<S, E>)) })?;
            }
            (Method::Adams, _) => {
                // SAFETY: as above.
                let nls = non_null("SUNNonlinSol_FixedPoint", unsafe { sys::SUNNonlinSol_FixedPoint(y.0, 0, ctx.0) })
                    .map_err(null)?;
                self.nonlinear = Some(NonlinearSolver(nls));
                // SAFETY: live memory and a solver that outlives it.
                check("CVodeSetNonlinearSolver", unsafe { sys::CVodeSetNonlinearSolver(mem, nls) })?;
            }
            // Refused by `create`.
            _ => return Err(cvode_setup("CVodeCreate", sys::CV_ILL_INPUT)),
        }
        if options.method.info().implicit {
            let steps = options.jacobian_steps.unwrap_or(DEFAULT_JACOBIAN_STEPS);
            let steps =
                c_long::try_from(steps).map_err(|_| cvode_setup("CVodeSetJacEvalFrequency", sys::CV_ILL_INPUT))?;
            // SAFETY: live memory with the linear solver attached.
            check_ls("CVodeSetJacEvalFrequency", unsafe { sys::CVodeSetJacEvalFrequency(mem, steps) })?;
        }
        if problem.projection().is_some() && options.method.info().projects {
            // SAFETY: live memory.
            check("CVodeSetProjFn", unsafe { sys::CVodeSetProjFn(mem, Some(projection::<S, E>)) })?;
            // The correction only clips overshoots of the size of the local error;
            // the error estimate stays as computed.
            // SAFETY: live memory with a projection function.
            check("CVodeSetProjErrEst", unsafe { sys::CVodeSetProjErrEst(mem, 0) })?;
        }
        Ok(())
    }

    fn set_max_steps(&mut self, steps: c_long) -> Call {
        // SAFETY: live memory.
        check("CVodeSetMaxNumSteps", unsafe { sys::CVodeSetMaxNumSteps(self.mem(), steps) })
    }

    fn evolve(&mut self, tout: f64, y: &mut Vector, t: &mut f64) -> c_int {
        // SAFETY: live memory and output vector, which nothing borrows while CVode writes
        // it (`&mut`); the callbacks it runs are sound whatever the caller holds (see the
        // parent's notes on the user-data pointer).
        unsafe { sys::CVode(self.mem(), tout, y.0, t, sys::CV_NORMAL) }
    }

    fn num_steps(&self) -> Result<u64, FailureKind> {
        let mut steps: c_long = 0;
        // SAFETY: live memory; only `steps` is written.
        check("CVodeGetNumSteps", unsafe { sys::CVodeGetNumSteps(self.mem(), &mut steps) })?;
        Ok(u64::try_from(steps).unwrap_or(0))
    }

    fn root_info(&self, found: &mut [c_int]) -> Call {
        // SAFETY: live memory; CVODE writes one flag per event function, which `found` holds.
        check("CVodeGetRootInfo", unsafe { sys::CVodeGetRootInfo(self.mem(), found.as_mut_ptr()) })
    }

    fn current_step(&self) -> f64 {
        let mut step = 0.0;
        // SAFETY: live memory; only `step` is written.
        let code = unsafe { sys::CVodeGetCurrentStep(self.mem(), &mut step) };
        got("CVodeGetCurrentStep", code, step)
    }

    fn stats(&self) -> Stats {
        let mem = &self.mem;
        // SAFETY: every use of `long` below passes one of CVODE's getters of a `long` counter.
        let long = |call, get: LongGetter| unsafe { mem.long(call, get) };
        // The linear solver's getters fail without one (Adams).
        let ls = |call, get: LongGetter| if self.linear.is_some() { long(call, get) } else { 0 };
        let (mut last_step, mut last_order) = (0.0, 0);
        // SAFETY: live memory; the getters write only their outputs.
        let (step_code, order_code) = unsafe {
            (sys::CVodeGetLastStep(mem.ptr(), &mut last_step), sys::CVodeGetLastOrder(mem.ptr(), &mut last_order))
        };
        // Our linear-system hook's difference quotients, which CVODE does not count, besides
        // its own (none in these methods, which give it no difference quotient to take).
        // SAFETY: the attached matrix, Debian's or ours, live; the hook borrows ours only
        // inside CVode, which needs `&mut self`.
        let ours = self.matrix.as_ref().map_or(0, |m| unsafe { linsys::rhs_evals(m.0) });
        let rhs_evals_jacobian = ls("CVodeGetNumLinRhsEvals", sys::CVodeGetNumLinRhsEvals) + ours;
        Stats {
            steps: long("CVodeGetNumSteps", sys::CVodeGetNumSteps),
            rhs_evals: long("CVodeGetNumRhsEvals", sys::CVodeGetNumRhsEvals) + rhs_evals_jacobian,
            rhs_evals_jacobian,
            jacobian_evals: ls("CVodeGetNumJacEvals", sys::CVodeGetNumJacEvals),
            linear_setups: long("CVodeGetNumLinSolvSetups", sys::CVodeGetNumLinSolvSetups),
            nonlinear_iters: long("CVodeGetNumNonlinSolvIters", sys::CVodeGetNumNonlinSolvIters),
            nonlinear_conv_fails: long("CVodeGetNumNonlinSolvConvFails", sys::CVodeGetNumNonlinSolvConvFails),
            error_test_fails: long("CVodeGetNumErrTestFails", sys::CVodeGetNumErrTestFails),
            event_evals: long("CVodeGetNumGEvals", sys::CVodeGetNumGEvals),
            last_step: got("CVodeGetLastStep", step_code, last_step),
            last_order: u32::try_from(got("CVodeGetLastOrder", order_code, last_order)).unwrap_or(0),
        }
    }

    unsafe fn quadrature_init(&mut self, q0: &Vector, fq: RhsFn, rtol: f64, atol: f64) -> Result<bool, FailureKind> {
        let mem = self.mem();
        // SAFETY: live memory and vector; CVODES copies q0 into vectors of its own.
        check("CVodeQuadInit", unsafe { sys::CVodeQuadInit(mem, Some(fq), q0.0) })?;
        // SAFETY: live memory with quadratures.
        check("CVodeQuadSStolerances", unsafe { sys::CVodeQuadSStolerances(mem, rtol, atol) })?;
        // In the error test, so that an integral is as accurate as the state; on the default
        // scene this costs no step (docs/stability.md, "Quadratures").
        // SAFETY: live memory with quadratures.
        check("CVodeSetQuadErrCon", unsafe { sys::CVodeSetQuadErrCon(mem, 1) })?;
        Ok(true)
    }

    unsafe fn sensitivity_init(
        &mut self,
        ctx: &Context,
        y: &Vector,
        s0: &[Vector],
        fs: SensRhsFn,
        scales: &mut [f64],
        error_control: bool,
    ) -> Result<bool, FailureKind> {
        let mem = self.mem();
        let count = c_int::try_from(s0.len()).map_err(|_| cvode_setup("CVodeSensInit", sys::CV_ILL_INPUT))?;
        let mut vectors: Vec<sys::N_Vector> = s0.iter().map(|v| v.0).collect();
        // Staggered: the state's Newton iteration converges first and the sensitivities, linear
        // in s, reuse its matrix.
        // SAFETY: live memory; an array of `count` live vectors, which CVODES copies.
        let code = unsafe { sys::CVodeSensInit(mem, count, sys::CV_STAGGERED, Some(fs), vectors.as_mut_ptr()) };
        check("CVodeSensInit", code)?;
        // SAFETY: live memory with sensitivities; CVODES copies one scale per sensitivity and
        // reads neither p (no difference quotients) nor plist.
        let code =
            unsafe { sys::CVodeSetSensParams(mem, std::ptr::null_mut(), scales.as_mut_ptr(), std::ptr::null_mut()) };
        check("CVodeSetSensParams", code)?;
        // SAFETY: live memory with sensitivities.
        check("CVodeSensEEtolerances", unsafe { sys::CVodeSensEEtolerances(mem) })?;
        // SAFETY: live memory with sensitivities.
        check("CVodeSetSensErrCon", unsafe { sys::CVodeSetSensErrCon(mem, error_control.into()) })?;
        if self.linear.is_none() {
            // Adams iterates without a linear solver: the sensitivities get a fixed point too.
            // SAFETY: a live context and template vector, which outlive the solver.
            let nls = non_null("SUNNonlinSol_FixedPointSens", unsafe {
                sys::SUNNonlinSol_FixedPointSens(count, y.0, 0, ctx.0)
            })
            .map_err(null)?;
            self.nonlinear_sens = Some(NonlinearSolver(nls));
            // SAFETY: live memory and a solver that outlives it.
            check("CVodeSetNonlinearSolverSensStg", unsafe { sys::CVodeSetNonlinearSolverSensStg(mem, nls) })?;
        }
        Ok(true)
    }

    fn sensitivities(&self, s: &mut [Vector]) -> Call {
        let mut t = 0.0;
        let mut vectors: Vec<sys::N_Vector> = s.iter().map(|v| v.0).collect();
        // SAFETY: live memory with one sensitivity per vector (the trait's contract); CVODES
        // writes only t and the vectors' buffers, which nothing else borrows (`&mut`).
        check("CVodeGetSens", unsafe { sys::CVodeGetSens(self.mem(), &mut t, vectors.as_mut_ptr()) })
    }

    fn quadratures(&self, q: &mut Vector) -> Call {
        let mut t = 0.0;
        // SAFETY: live memory with quadratures (the trait's contract); CVODES writes only t
        // and q's buffer, which nothing else borrows (`&mut`).
        check("CVodeGetQuad", unsafe { sys::CVodeGetQuad(self.mem(), &mut t, q.0) })
    }
}

#[cfg(test)]
mod tests {
    //! The linear-system hook's difference quotients through CVODE: what they count and how
    //! the right-hand side's failures inside them reach CVODE.
    use crate::solver::{integrator, BandSink, Configuration, FailureKind, LinearSolver, Options, Problem, RhsError};
    use crate::solver::{Stats, System};
    use std::cell::Cell;

    /// dy/dt = −y from (1, 2, 3), counting its right-hand sides. Every state CVODE forms keeps
    /// y₁ = 2y₀ exactly (its vector operations act element-wise, scale exactly by 2, and J is
    /// diagonal), while the difference quotients' first group perturbs y₀ alone: such a
    /// state is one of theirs. The first `failures` of those fail with `error` once t > ½.
    struct Decay {
        calls: Cell<u64>,
        failures: Cell<u64>,
        error: RhsError,
    }

    impl Decay {
        fn new(failures: u64, error: RhsError) -> Self {
            Decay { calls: Cell::new(0), failures: Cell::new(failures), error }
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
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            self.calls.set(self.calls.get() + 1);
            if t > 0.5 && y[1] != 2.0 * y[0] && self.failures.get() > 0 {
                self.failures.set(self.failures.get() - 1);
                return Err(self.error);
            }
            dy.iter_mut().zip(y).for_each(|(d, y)| *d = -y);
            Ok(())
        }
        fn jacobian<S: BandSink>(&self, _t: f64, _y: &[f64], jac: &mut S) {
            (0..3).for_each(|i| jac.set(i, i, -1.0));
        }
    }

    const DQ: Configuration = Configuration::bdf(LinearSolver::DqBand);

    fn run(problem: &Decay, method: Configuration) -> Result<(Vec<f64>, Stats), crate::solver::Failure> {
        let options = Options { rtol: 1e-8, atol: 1e-12, ..Options::default() }.with_configuration(method);
        let mut integ = integrator(Problem::new(problem), &(), &options)?;
        integ.advance(2.0)?;
        Ok((integ.state().to_vec(), integ.stats()))
    }

    #[test]
    fn every_right_hand_side_is_counted() {
        for method in LinearSolver::ALL.map(Configuration::bdf) {
            let problem = Decay::new(0, RhsError::NonFinite);
            let (y, stats) = run(&problem, method).unwrap();
            assert!((y[2] - 3.0 * (-2.0f64).exp()).abs() < 1e-7, "{method}: {y:?}");
            assert_eq!(stats.rhs_evals, problem.calls.get(), "{method}: {stats:?}");
            let per_jacobian = if method == DQ { 3 } else { 0 };
            assert_eq!(stats.rhs_evals_jacobian, per_jacobian * stats.jacobian_evals, "{method}: {stats:?}");
        }
    }

    /// A recoverable failure inside the difference quotients makes CVODE retry with a smaller
    /// step, as it does for its own; the failing evaluation is counted, and the failed
    /// Jacobian is one of CVODE's evaluations, so each failure leaves two of its three
    /// evaluations untaken.
    #[test]
    fn a_recoverable_failure_in_the_difference_quotients_is_retried() {
        let clean = run(&Decay::new(0, RhsError::NonFinite), DQ).unwrap().1;
        let problem = Decay::new(2, RhsError::NonFinite);
        let (y, stats) = run(&problem, DQ).unwrap();
        assert_eq!(problem.failures.get(), 0, "both failures happened");
        assert!((y[2] - 3.0 * (-2.0f64).exp()).abs() < 1e-7, "{y:?}");
        assert_eq!(stats.rhs_evals, problem.calls.get(), "{stats:?}");
        assert_eq!(stats.rhs_evals_jacobian, 3 * stats.jacobian_evals - 2 * 2, "{stats:?}");
        assert!(stats.nonlinear_conv_fails >= clean.nonlinear_conv_fails + 2, "{stats:?} against {clean:?}");
    }

    /// An interrupt inside the difference quotients ends the run at once, as an interrupt.
    #[test]
    fn an_interrupt_in_the_difference_quotients_ends_the_run() {
        let problem = Decay::new(1, RhsError::Interrupted);
        let failure = run(&problem, DQ).unwrap_err();
        assert_eq!(failure.kind, FailureKind::Interrupted, "{failure:?}");
        assert!(failure.tau > 0.5 && failure.tau < 2.0, "{failure:?}");
    }
}
