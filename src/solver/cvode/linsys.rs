//! A custom SUNMatrix holding a [`NewtonSystem`], grainsort's band ([`BandLu`]) or dense
//! ([`DenseLu`]) Newton matrix with where its Jacobian comes from, and a direct
//! SUNLinearSolver that factors and solves with it. CVODE's linear-system hook
//! (`CVodeSetLinSysFn`, `callbacks::linear_system`) fills the matrix with I − γJ; CVODE
//! never looks inside either object.

use crate::solver::band::BandLu;
use crate::solver::dense::DenseLu;
use std::ffi::{c_int, c_void};
use std::ptr::null_mut;
use sundials_sys as sys;

/// The Newton matrix I − γJ, its J and its factors.
pub(super) enum Lu {
    /// `bdf-band`, `bdf-band-dq`.
    Band(BandLu),
    /// `bdf-dense`.
    Dense(DenseLu),
}

/// Where J comes from.
#[derive(Debug, Clone, Copy)]
pub(super) enum Jacobian {
    /// The problem's own, [`Problem::jacobian`](crate::solver::Problem::jacobian).
    Analytic,
    /// CVODE's band difference quotients ([`crate::solver::dq`]), whose increments need the
    /// error weights and the step size of the CVODE memory `memory`, the one the matrix is
    /// attached to. It is freed before the matrix (`multistep::Cvode`'s field order), and the
    /// hook reads it only while CVODE runs.
    DifferenceQuotient {
        /// The CVODE memory.
        memory: *mut c_void,
    },
}

/// What the linear-system hook works on.
pub(super) struct NewtonSystem {
    pub lu: Lu,
    pub jacobian: Jacobian,
    /// Whether `lu` holds a J that was evaluated completely: not before the first evaluation,
    /// nor after one that failed part-way (a difference quotient's right-hand side), which
    /// the hook then evaluates afresh even when CVODE would reuse it.
    pub current: bool,
    /// Right-hand sides evaluated for difference quotients, which CVODE does not count: it
    /// counts only those of its own difference quotients (`CVodeGetNumLinRhsEvals`).
    pub rhs_evals: u64,
}

impl NewtonSystem {
    pub fn new(lu: Lu, jacobian: Jacobian) -> Self {
        NewtonSystem { lu, jacobian, current: false, rhs_evals: 0 }
    }

    fn len(&self) -> usize {
        match &self.lu {
            Lu::Band(lu) => lu.len(),
            Lu::Dense(lu) => lu.len(),
        }
    }

    /// Sets the matrix to I − γJ.
    pub fn form(&mut self, gamma: f64) {
        match &mut self.lu {
            Lu::Band(lu) => lu.form(gamma),
            Lu::Dense(lu) => lu.form(gamma),
        }
    }

    fn factor(&mut self) -> bool {
        match &mut self.lu {
            Lu::Band(lu) => lu.factor(),
            Lu::Dense(lu) => lu.factor(),
        }
    }

    fn solve(&self, x: &mut [f64]) -> bool {
        match &self.lu {
            Lu::Band(lu) => lu.solve(x),
            Lu::Dense(lu) => lu.solve(x),
        }
    }
}

/// A matrix owning `system`, or null if SUNDIALS cannot allocate the shell.
///
/// # Safety
/// `ctx` must be a live context that outlives the matrix.
pub(super) unsafe fn matrix(system: NewtonSystem, ctx: sys::SUNContext) -> sys::SUNMatrix {
    // SAFETY: a live context; the new matrix has a zeroed ops table and no content.
    unsafe {
        let a = sys::SUNMatNewEmpty(ctx);
        if a.is_null() {
            return null_mut();
        }
        let ops = &mut *(*a).ops;
        ops.getid = Some(matrix_id);
        ops.destroy = Some(matrix_destroy);
        (*a).content = Box::into_raw(Box::new(system)) as *mut _;
        a
    }
}

/// The system inside a matrix made by [`matrix`]; `None` for a null matrix or any other
/// kind (only grainsort's matrices are `SUNMATRIX_CUSTOM` here).
///
/// # Safety
/// `a` is null or a live matrix, and a matrix made by [`matrix`] is not otherwise borrowed
/// for `'a`.
pub(super) unsafe fn system<'a>(a: sys::SUNMatrix) -> Option<&'a mut NewtonSystem> {
    // SAFETY: a live matrix answers its ID through its own ops table.
    if a.is_null() || unsafe { sys::SUNMatGetID(a) } != sys::SUNMatrix_ID_SUNMATRIX_CUSTOM {
        return None;
    }
    // SAFETY: its content is the boxed NewtonSystem (or null once destroyed), not borrowed elsewhere.
    unsafe { ((*a).content as *mut NewtonSystem).as_mut() }
}

/// [`NewtonSystem::rhs_evals`] of a matrix made by [`matrix`]; 0 for any other matrix.
///
/// # Safety
/// `a` is null or a live matrix, and a matrix made by [`matrix`] is not mutably borrowed.
pub(super) unsafe fn rhs_evals(a: sys::SUNMatrix) -> u64 {
    // SAFETY: a live matrix answers its ID through its own ops table.
    if a.is_null() || unsafe { sys::SUNMatGetID(a) } != sys::SUNMatrix_ID_SUNMATRIX_CUSTOM {
        return 0;
    }
    // SAFETY: its content is the boxed NewtonSystem (or null once destroyed), only read here.
    unsafe { ((*a).content as *const NewtonSystem).as_ref() }.map_or(0, |s| s.rhs_evals)
}

unsafe extern "C" fn matrix_id(_a: sys::SUNMatrix) -> sys::SUNMatrix_ID {
    sys::SUNMatrix_ID_SUNMATRIX_CUSTOM
}

unsafe extern "C" fn matrix_destroy(a: sys::SUNMatrix) {
    if a.is_null() {
        return;
    }
    // SAFETY: the content came from Box::into_raw in `matrix` and is taken once (cleared).
    unsafe {
        let content = std::mem::replace(&mut (*a).content, null_mut()) as *mut NewtonSystem;
        if !content.is_null() {
            drop(Box::from_raw(content));
        }
        sys::SUNMatFreeEmpty(a);
    }
}

/// A direct linear solver for matrices made by [`matrix`], or null.
///
/// # Safety
/// `ctx` must be a live context that outlives the solver.
pub(super) unsafe fn solver(ctx: sys::SUNContext) -> sys::SUNLinearSolver {
    // SAFETY: a live context; the solver has a zeroed ops table and needs no content.
    unsafe {
        let s = sys::SUNLinSolNewEmpty(ctx);
        if s.is_null() {
            return null_mut();
        }
        let ops = &mut *(*s).ops;
        ops.gettype = Some(solver_type);
        ops.getid = Some(solver_id);
        ops.initialize = Some(solver_initialize);
        ops.setup = Some(solver_setup);
        ops.solve = Some(solver_solve);
        ops.free = Some(solver_free);
        s
    }
}

unsafe extern "C" fn solver_type(_s: sys::SUNLinearSolver) -> sys::SUNLinearSolver_Type {
    // Direct: CVODE then scales corrections when γ has changed since the last setup,
    // exactly as with SUNLinSol_Band and SUNLinSol_Dense.
    sys::SUNLinearSolver_Type_SUNLINEARSOLVER_DIRECT
}

unsafe extern "C" fn solver_id(_s: sys::SUNLinearSolver) -> sys::SUNLinearSolver_ID {
    sys::SUNLinearSolver_ID_SUNLINEARSOLVER_CUSTOM
}

unsafe extern "C" fn solver_initialize(_s: sys::SUNLinearSolver) -> c_int {
    0
}

unsafe extern "C" fn solver_setup(_s: sys::SUNLinearSolver, a: sys::SUNMatrix) -> c_int {
    // SAFETY: CVODE passes the matrix it was given, one of ours, borrowed by nothing else.
    match unsafe { system(a) }.map(NewtonSystem::factor) {
        Some(true) => 0,
        Some(false) => sys::SUNLS_LUFACT_FAIL as c_int, // recoverable: CVODE retries a smaller step
        None => sys::SUNLS_MEM_NULL,
    }
}

unsafe extern "C" fn solver_solve(
    _s: sys::SUNLinearSolver,
    a: sys::SUNMatrix,
    x: sys::N_Vector,
    b: sys::N_Vector,
    _tol: f64,
) -> c_int {
    // SAFETY: ours; x and b are vectors with array pointers (ours or serial) whose
    // lengths are checked against the system's before slices are made.
    unsafe {
        let Some(system) = system(a) else { return sys::SUNLS_MEM_NULL };
        let (xp, bp) = (sys::N_VGetArrayPointer(x), sys::N_VGetArrayPointer(b));
        let n = system.len();
        if xp.is_null()
            || bp.is_null()
            || super::index(sys::N_VGetLength(x)) != n
            || super::index(sys::N_VGetLength(b)) != n
        {
            return sys::SUNLS_ILL_INPUT;
        }
        if xp != bp {
            std::ptr::copy_nonoverlapping(bp, xp, n);
        }
        if system.solve(std::slice::from_raw_parts_mut(xp, n)) {
            0
        } else {
            sys::SUNLS_ILL_INPUT
        }
    }
}

unsafe extern "C" fn solver_free(s: sys::SUNLinearSolver) -> c_int {
    // SAFETY: the solver has no content; this frees its ops table and shell once.
    unsafe { sys::SUNLinSolFreeEmpty(s) };
    0
}
