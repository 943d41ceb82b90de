//! The one place that names return flags and maps them to [`FailureKind`]s.

use crate::solver::{FailureKind, Method};
use sundials_sys as sys;

/// What a return of the stepping function (`CVode`, `ERKStepEvolve`) means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Return {
    /// The output time (or a stop time) was reached.
    Reached,
    /// An event function crossed zero.
    Root,
    /// The step limit was hit; it is the driver's whole-run budget, which it sets before
    /// every call.
    TooMuchWork,
    /// Any other failure.
    Failed(FailureKind),
}

/// The meaning of a `CVode` return.
pub(super) fn cvode_return(code: i32) -> Return {
    match code {
        sys::CV_SUCCESS | sys::CV_TSTOP_RETURN => Return::Reached,
        sys::CV_ROOT_RETURN => Return::Root,
        sys::CV_TOO_MUCH_WORK => Return::TooMuchWork,
        _ => Return::Failed(FailureKind::Cvode { code }),
    }
}

/// The meaning of an `ERKStepEvolve` return.
pub(super) fn arkode_return(code: i32) -> Return {
    match code {
        ark::ARK_SUCCESS | ark::ARK_TSTOP_RETURN => Return::Reached,
        ark::ARK_ROOT_RETURN => Return::Root,
        ark::ARK_TOO_MUCH_WORK => Return::TooMuchWork,
        _ => Return::Failed(FailureKind::Arkode { code }),
    }
}

/// A failed CVODE set-up call (`CV_*` flags).
pub(super) fn cvode_setup(call: &'static str, code: i32) -> FailureKind {
    FailureKind::Setup { call, flag: cv_name(code), code }
}

/// A failed call of CVODE's linear-solver interface (`CVLS_*` flags).
pub(super) fn cvls_setup(call: &'static str, code: i32) -> FailureKind {
    FailureKind::Setup { call, flag: cvls_name(code), code }
}

/// A failed ERKStep set-up call (`ARK_*` flags).
pub(super) fn arkode_setup(call: &'static str, code: i32) -> FailureKind {
    FailureKind::Setup { call, flag: ark_name(code), code }
}

impl FailureKind {
    /// The readable flag: SUNDIALS' name for a SUNDIALS flag (`CV_CONV_FAILURE`,
    /// `ARK_TOO_MUCH_WORK`, `CVLS_ILL_INPUT`, …) or grainsort's (`EXPLICIT_TOO_MUCH_WORK`,
    /// `EXPLICIT_RHS_FAIL`, `WALL_BUDGET_EXCEEDED`, `INTERRUPTED`, `UNSUPPORTED`). A used-up step budget keeps the name
    /// of the integrator's own step limit, so files and messages read as before.
    pub fn flag_name(&self) -> &'static str {
        match *self {
            FailureKind::Cvode { code } => cv_name(code),
            FailureKind::Arkode { code } => ark_name(code),
            FailureKind::StepBudget { method: Method::Erk, .. } => "ARK_TOO_MUCH_WORK",
            FailureKind::StepBudget { method: Method::ExplicitFixed, .. } => "EXPLICIT_TOO_MUCH_WORK",
            FailureKind::StepBudget { .. } => "CV_TOO_MUCH_WORK",
            FailureKind::WallBudget { .. } => "WALL_BUDGET_EXCEEDED",
            FailureKind::Setup { flag, .. } => flag,
            FailureKind::ExplicitRhs(_) => "EXPLICIT_RHS_FAIL",
            FailureKind::Interrupted => "INTERRUPTED",
            FailureKind::NonFinite { .. } => "NOT_COMPUTABLE",
            FailureKind::Unsupported { .. } => "UNSUPPORTED",
        }
    }

    /// The numeric SUNDIALS flag: the returned one, or for a used-up step budget the
    /// `*_TOO_MUCH_WORK` its integrator reports it with. `None` for grainsort's own
    /// failures (wall budget, `explicit-fixed`, an interrupt).
    pub fn code(&self) -> Option<i32> {
        match *self {
            FailureKind::Cvode { code } | FailureKind::Arkode { code } | FailureKind::Setup { code, .. } => Some(code),
            FailureKind::StepBudget { method: Method::Erk, .. } => Some(ark::ARK_TOO_MUCH_WORK),
            FailureKind::StepBudget { method: Method::ExplicitFixed, .. } => None,
            FailureKind::StepBudget { .. } => Some(sys::CV_TOO_MUCH_WORK),
            FailureKind::WallBudget { .. }
            | FailureKind::ExplicitRhs(_)
            | FailureKind::Interrupted
            | FailureKind::NonFinite { .. }
            | FailureKind::Unsupported { .. } => None,
        }
    }
}

/// Name of a CVODE (`CV_*`) return flag.
pub fn cv_name(code: i32) -> &'static str {
    match code {
        sys::CV_SUCCESS => "CV_SUCCESS",
        sys::CV_TSTOP_RETURN => "CV_TSTOP_RETURN",
        sys::CV_ROOT_RETURN => "CV_ROOT_RETURN",
        sys::CV_WARNING => "CV_WARNING",
        sys::CV_TOO_MUCH_WORK => "CV_TOO_MUCH_WORK",
        sys::CV_TOO_MUCH_ACC => "CV_TOO_MUCH_ACC",
        sys::CV_ERR_FAILURE => "CV_ERR_FAILURE",
        sys::CV_CONV_FAILURE => "CV_CONV_FAILURE",
        sys::CV_LINIT_FAIL => "CV_LINIT_FAIL",
        sys::CV_LSETUP_FAIL => "CV_LSETUP_FAIL",
        sys::CV_LSOLVE_FAIL => "CV_LSOLVE_FAIL",
        sys::CV_RHSFUNC_FAIL => "CV_RHSFUNC_FAIL",
        sys::CV_FIRST_RHSFUNC_ERR => "CV_FIRST_RHSFUNC_ERR",
        sys::CV_REPTD_RHSFUNC_ERR => "CV_REPTD_RHSFUNC_ERR",
        sys::CV_UNREC_RHSFUNC_ERR => "CV_UNREC_RHSFUNC_ERR",
        sys::CV_RTFUNC_FAIL => "CV_RTFUNC_FAIL",
        sys::CV_NLS_INIT_FAIL => "CV_NLS_INIT_FAIL",
        sys::CV_NLS_SETUP_FAIL => "CV_NLS_SETUP_FAIL",
        sys::CV_CONSTR_FAIL => "CV_CONSTR_FAIL",
        sys::CV_NLS_FAIL => "CV_NLS_FAIL",
        sys::CV_MEM_FAIL => "CV_MEM_FAIL",
        sys::CV_MEM_NULL => "CV_MEM_NULL",
        sys::CV_ILL_INPUT => "CV_ILL_INPUT",
        sys::CV_NO_MALLOC => "CV_NO_MALLOC",
        sys::CV_BAD_K => "CV_BAD_K",
        sys::CV_BAD_T => "CV_BAD_T",
        sys::CV_BAD_DKY => "CV_BAD_DKY",
        sys::CV_TOO_CLOSE => "CV_TOO_CLOSE",
        sys::CV_VECTOROP_ERR => "CV_VECTOROP_ERR",
        sys::CV_PROJ_MEM_NULL => "CV_PROJ_MEM_NULL",
        sys::CV_PROJFUNC_FAIL => "CV_PROJFUNC_FAIL",
        sys::CV_REPTD_PROJFUNC_ERR => "CV_REPTD_PROJFUNC_ERR",
        sys::CV_CONTEXT_ERR => "CV_CONTEXT_ERR",
        _ => "CV_UNRECOGNIZED_ERR",
    }
}

/// Name of a CVODE linear-solver interface (`CVLS_*`) return flag.
pub fn cvls_name(code: i32) -> &'static str {
    match code {
        0 => "CVLS_SUCCESS",
        sys::CVLS_MEM_NULL => "CVLS_MEM_NULL",
        sys::CVLS_LMEM_NULL => "CVLS_LMEM_NULL",
        sys::CVLS_ILL_INPUT => "CVLS_ILL_INPUT",
        sys::CVLS_MEM_FAIL => "CVLS_MEM_FAIL",
        sys::CVLS_PMEM_NULL => "CVLS_PMEM_NULL",
        sys::CVLS_JACFUNC_UNRECVR => "CVLS_JACFUNC_UNRECVR",
        sys::CVLS_JACFUNC_RECVR => "CVLS_JACFUNC_RECVR",
        sys::CVLS_SUNMAT_FAIL => "CVLS_SUNMAT_FAIL",
        sys::CVLS_SUNLS_FAIL => "CVLS_SUNLS_FAIL",
        _ => "CVLS_UNRECOGNIZED_ERR",
    }
}

/// ARKODE's return flags (`arkode/arkode.h` of SUNDIALS 6.4.1), those ERKStep can return;
/// sundials-sys generates no ARKODE bindings.
pub mod ark {
    pub const ARK_SUCCESS: i32 = 0;
    pub const ARK_TSTOP_RETURN: i32 = 1;
    pub const ARK_ROOT_RETURN: i32 = 2;
    pub const ARK_WARNING: i32 = 99;
    pub const ARK_TOO_MUCH_WORK: i32 = -1;
    pub const ARK_TOO_MUCH_ACC: i32 = -2;
    pub const ARK_ERR_FAILURE: i32 = -3;
    pub const ARK_RHSFUNC_FAIL: i32 = -8;
    pub const ARK_FIRST_RHSFUNC_ERR: i32 = -9;
    pub const ARK_REPTD_RHSFUNC_ERR: i32 = -10;
    pub const ARK_UNREC_RHSFUNC_ERR: i32 = -11;
    pub const ARK_RTFUNC_FAIL: i32 = -12;
    pub const ARK_CONSTR_FAIL: i32 = -19;
    pub const ARK_MEM_FAIL: i32 = -20;
    pub const ARK_MEM_NULL: i32 = -21;
    pub const ARK_ILL_INPUT: i32 = -22;
    pub const ARK_NO_MALLOC: i32 = -23;
    pub const ARK_BAD_K: i32 = -24;
    pub const ARK_BAD_T: i32 = -25;
    pub const ARK_BAD_DKY: i32 = -26;
    pub const ARK_TOO_CLOSE: i32 = -27;
    pub const ARK_VECTOROP_ERR: i32 = -28;
    pub const ARK_POSTPROCESS_STEP_FAIL: i32 = -37;
    pub const ARK_POSTPROCESS_STAGE_FAIL: i32 = -38;
    pub const ARK_INTERP_FAIL: i32 = -40;
    pub const ARK_INVALID_TABLE: i32 = -41;
    pub const ARK_CONTEXT_ERR: i32 = -42;
}

/// Name of an ARKODE (`ARK_*`) return flag.
pub fn ark_name(code: i32) -> &'static str {
    use ark::*;
    match code {
        ARK_SUCCESS => "ARK_SUCCESS",
        ARK_TSTOP_RETURN => "ARK_TSTOP_RETURN",
        ARK_ROOT_RETURN => "ARK_ROOT_RETURN",
        ARK_WARNING => "ARK_WARNING",
        ARK_TOO_MUCH_WORK => "ARK_TOO_MUCH_WORK",
        ARK_TOO_MUCH_ACC => "ARK_TOO_MUCH_ACC",
        ARK_ERR_FAILURE => "ARK_ERR_FAILURE",
        ARK_RHSFUNC_FAIL => "ARK_RHSFUNC_FAIL",
        ARK_FIRST_RHSFUNC_ERR => "ARK_FIRST_RHSFUNC_ERR",
        ARK_REPTD_RHSFUNC_ERR => "ARK_REPTD_RHSFUNC_ERR",
        ARK_UNREC_RHSFUNC_ERR => "ARK_UNREC_RHSFUNC_ERR",
        ARK_RTFUNC_FAIL => "ARK_RTFUNC_FAIL",
        ARK_CONSTR_FAIL => "ARK_CONSTR_FAIL",
        ARK_MEM_FAIL => "ARK_MEM_FAIL",
        ARK_MEM_NULL => "ARK_MEM_NULL",
        ARK_ILL_INPUT => "ARK_ILL_INPUT",
        ARK_NO_MALLOC => "ARK_NO_MALLOC",
        ARK_BAD_K => "ARK_BAD_K",
        ARK_BAD_T => "ARK_BAD_T",
        ARK_BAD_DKY => "ARK_BAD_DKY",
        ARK_TOO_CLOSE => "ARK_TOO_CLOSE",
        ARK_VECTOROP_ERR => "ARK_VECTOROP_ERR",
        ARK_POSTPROCESS_STEP_FAIL => "ARK_POSTPROCESS_STEP_FAIL",
        ARK_POSTPROCESS_STAGE_FAIL => "ARK_POSTPROCESS_STAGE_FAIL",
        ARK_INTERP_FAIL => "ARK_INTERP_FAIL",
        ARK_INVALID_TABLE => "ARK_INVALID_TABLE",
        ARK_CONTEXT_ERR => "ARK_CONTEXT_ERR",
        _ => "ARK_UNRECOGNIZED_ERROR",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_map_to_kinds() {
        assert_eq!(cvode_return(sys::CV_TSTOP_RETURN), Return::Reached);
        assert_eq!(cvode_return(sys::CV_ROOT_RETURN), Return::Root);
        assert_eq!(cvode_return(sys::CV_TOO_MUCH_WORK), Return::TooMuchWork);
        assert_eq!(cvode_return(sys::CV_CONV_FAILURE), Return::Failed(FailureKind::Cvode { code: -4 }));
        assert_eq!(arkode_return(ark::ARK_ROOT_RETURN), Return::Root);
        assert_eq!(arkode_return(ark::ARK_TOO_MUCH_WORK), Return::TooMuchWork);
        assert_eq!(arkode_return(ark::ARK_ERR_FAILURE), Return::Failed(FailureKind::Arkode { code: -3 }));
        let setup = cvls_setup("CVodeSetLinearSolver", sys::CVLS_ILL_INPUT);
        assert_eq!((setup.flag_name(), setup.code()), ("CVLS_ILL_INPUT", Some(-3)));
    }

    #[test]
    fn step_budgets_keep_their_integrators_names() {
        let budget = |method| FailureKind::StepBudget { max_steps: 5, method };
        let named = |method| (budget(method).flag_name(), budget(method).code());
        assert_eq!(named(Method::Bdf), ("CV_TOO_MUCH_WORK", Some(-1)));
        assert_eq!(named(Method::Adams), ("CV_TOO_MUCH_WORK", Some(-1)));
        assert_eq!(named(Method::Erk), ("ARK_TOO_MUCH_WORK", Some(-1)));
        assert_eq!(named(Method::ExplicitFixed), ("EXPLICIT_TOO_MUCH_WORK", None));
    }

    #[test]
    fn names_match_codes() {
        assert_eq!(cv_name(-1), "CV_TOO_MUCH_WORK");
        assert_eq!(cv_name(-8), "CV_RHSFUNC_FAIL");
        assert_eq!(cvls_name(-3), "CVLS_ILL_INPUT");
        assert_eq!(cv_name(-1234), "CV_UNRECOGNIZED_ERR");
        assert_eq!(ark_name(-8), "ARK_RHSFUNC_FAIL");
        assert_eq!(ark_name(-1234), "ARK_UNRECOGNIZED_ERROR");
    }
}
