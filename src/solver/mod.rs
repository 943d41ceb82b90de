//! Time integration: the [`Problem`] every integrator solves, the methods, their options
//! and statistics, and the executor that drives an integrator through output times and
//! events (roots) to a [`Halt`].

pub mod band;
mod budget;
// All of grainsort's `unsafe` is in this module; the crate denies it everywhere else.
#[allow(unsafe_code)]
pub(crate) mod cvode;
pub mod dense;
pub(crate) mod dq;
mod executor;
mod explicit;
mod method;
mod problem;

pub use executor::{integrate, Halt, Observer};
pub use method::{Configuration, LinearSolver, Method, MethodInfo};
pub use problem::{Problem, Projection, Quadrature, Sensitivity, System};

use serde::{Deserialize, Serialize, Serializer};
use std::fmt;
use std::time::Duration;

/// Running sums kept by the sums over a state that run at every step (norms, dot products,
/// conserved mass, centroids): element i goes to sum i mod `LANES`, so the additions are
/// independent and vectorise, where a single running sum is a chain of dependent additions
/// (4 cycles each). They round differently from an index-order sum, by a few units in the
/// last place.
pub(crate) const LANES: usize = 8;

/// Folds `f` over the pairs (x_i, y_i) of two slices (to the shorter one's length) in
/// [`LANES`]: pair i updates the running value of lane i mod `LANES`, which starts at `init`.
/// Whole blocks of `LANES` pairs are fixed-size arrays, so the compiler unrolls and
/// vectorises them; the lanes are returned for the caller to combine.
#[inline(always)]
pub(crate) fn lane_fold<U: Copy, T: Copy>(x: &[f64], y: &[U], init: T, f: impl Fn(T, f64, U) -> T) -> [T; LANES] {
    let n = x.len().min(y.len());
    let ((xs, x_tail), (ys, y_tail)) = (x[..n].as_chunks::<LANES>(), y[..n].as_chunks::<LANES>());
    let mut acc = [init; LANES];
    for (xs, ys) in xs.iter().zip(ys) {
        for l in 0..LANES {
            acc[l] = f(acc[l], xs[l], ys[l]);
        }
    }
    for ((a, &x), &y) in acc.iter_mut().zip(x_tail).zip(y_tail) {
        *a = f(*a, x, y);
    }
    acc
}

/// A right-hand-side failure: one the integrator may recover from with a smaller step, or an
/// interrupt, which ends the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RhsError {
    /// The state held a NaN or an infinity.
    NonFinite,
    /// The run was interrupted from outside ([`Problem::with_interrupt`]): not recoverable.
    Interrupted,
}

/// Receives the entries of a banded Jacobian, row `i`, column `j`.
pub trait BandSink {
    /// Sets the entry in row `i`, column `j`; only entries within the problem's bandwidths are set.
    fn set(&mut self, i: usize, j: usize, value: f64);
}

/// Scalar functions g_k(t, y) whose zero crossings the integrator locates (CVODE's roots).
pub trait Events {
    /// Number of event functions.
    fn count(&self) -> usize;
    /// Direction of crossing to report for each: +1 rising, −1 falling, 0 both.
    fn directions(&self) -> Vec<i32>;
    /// Evaluates all event functions.
    fn eval(&self, t: f64, y: &[f64], out: &mut [f64]);
}

/// No events.
impl Events for () {
    fn count(&self) -> usize {
        0
    }
    fn directions(&self) -> Vec<i32> {
        Vec::new()
    }
    fn eval(&self, _: f64, _: &[f64], _: &mut [f64]) {}
}

/// The norm of the local error test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Norm {
    /// SUNDIALS' weighted root-mean-square over the N components, with weights
    /// 1/(rtol·|y_i| + atol): one component's error may reach √N·(rtol·|y_i| + atol).
    #[default]
    Rms,
    /// The same test with the weights √N/(rtol·|y_i| + atol) (`CVodeWFtolerances`,
    /// `ERKStepWFtolerances`): a weighted RMS ≤ 1 then implies that every component's error is
    /// at most rtol·|y_i| + atol, so the test bounds the largest one (docs/stability.md,
    /// "Error norm").
    Max,
}

impl Norm {
    /// The name used in scenes.
    pub fn name(self) -> &'static str {
        match self {
            Norm::Rms => "rms",
            Norm::Max => "max",
        }
    }
}

/// [`Options::jacobian_steps`] when unset: a fresh Jacobian at every linear-solver setup, where
/// CVODE's own default keeps one for up to 51 steps. The band Jacobian costs about one
/// right-hand side, and a stale one slows Newton's convergence on this nonlinear flux, which
/// CVODE answers with smaller steps: at equal error the fresh Jacobian saves steps and time
/// (docs/benchmarks/equal-error.md, "Step-count study").
pub const DEFAULT_JACOBIAN_STEPS: u64 = 1;

/// Integrator settings: the `[solver]` section of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// Method: "bdf" (default), "adams", "erk" (ARKODE's Dormand–Prince) or "explicit-fixed"
    /// (RK4 at its stability limit; tolerances unused). A scene may also name BDF with its
    /// linear solver in one ([`Configuration`]: "bdf-band", "bdf-band-sundials", "bdf-band-dq",
    /// "bdf-dense").
    pub method: Method,
    /// The linear solver of BDF: "band" (default), "sundials-band", "dq-band" or "dense"
    /// ([`LinearSolver`]); only "band" for the other methods, which solve none.
    pub linear_solver: LinearSolver,
    /// Relative tolerance in (0, 1). Default 1e-6.
    pub rtol: f64,
    /// Absolute tolerance in (0, 1). Default 1e-9.
    pub atol: f64,
    /// Maximum order, 1–5 for BDF and 1–12 for Adams; erk (5) and explicit-fixed (4) have a
    /// fixed order. Default (`None`): the method's maximum.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_order: Option<u32>,
    /// Step budget for the whole run, at least 1. Default 1 000 000.
    pub max_steps: u64,
    /// First step size > 0. Default (`None`): the integrator's estimate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial_step: Option<f64>,
    /// BDF stability-limit detection (CVODE's `CVodeSetStabLimDet`). Default false.
    pub stability_limit_detection: bool,
    /// Norm of the local error test: "rms" (default, SUNDIALS' own) or "max", which bounds
    /// every cell's error by the tolerances; not for explicit-fixed, which has no error test.
    /// At equal error neither is the faster everywhere (docs/benchmarks/equal-error.md): "max"
    /// needs a looser rtol for the same error but takes as many steps, so the default stays
    /// SUNDIALS' own.
    pub norm: Norm,
    /// BDF: the most steps one Jacobian serves before a linear-solver setup evaluates it afresh
    /// (CVODE's `CVodeSetJacEvalFrequency`), at least 1. Default (`None`):
    /// [`DEFAULT_JACOBIAN_STEPS`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jacobian_steps: Option<u64>,
    /// Whether forward sensitivities take part in the local error test (CVODES'
    /// `CVodeSetSensErrCon`), which then holds them to the tolerances as it holds the state.
    /// Default false, CVODES' own default: the sensitivities take about the state's steps, each
    /// solved to the corrector's convergence. At rtol 1e-6 the derivatives of the times to
    /// progress then stay within rtol (5e-8–1.3e-7 relative against an rtol 1e-10 run at 15°,
    /// 6e-9–5e-8 with the error test) and those of the profiles within 1.5e-4 of their largest
    /// value (2e-5 with it), for 0.76× the time (docs/benchmarks/sensitivity.md).
    pub sensitivity_error_control: bool,
    /// Wall-clock budget in seconds; the run stops with a [`FailureKind::WallBudget`]
    /// failure when it is used up. Any positive value works (a budget beyond
    /// [`Duration::MAX`] is that). `None`: no budget.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_seconds: Option<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::default(),
            linear_solver: LinearSolver::default(),
            rtol: 1e-6,
            atol: 1e-9,
            max_order: None,
            max_steps: 1_000_000,
            initial_step: None,
            stability_limit_detection: false,
            norm: Norm::Rms,
            jacobian_steps: None,
            sensitivity_error_control: false,
            max_seconds: None,
        }
    }
}

impl Options {
    /// The method with its linear solver, as one name (`bdf-band`, `adams`, …).
    pub fn configuration(&self) -> Configuration {
        let linear_solver = if self.method.info().implicit { self.linear_solver } else { LinearSolver::Band };
        Configuration { method: self.method, linear_solver }
    }

    /// `configuration`'s method and linear solver.
    pub fn with_configuration(self, configuration: Configuration) -> Options {
        Options { method: configuration.method, linear_solver: configuration.linear_solver, ..self }
    }

    /// The largest error in one of `cells` components near `value` that the local error test
    /// accepts. With [`Norm::Rms`] CVODE bounds the weighted RMS norm of the error by 1, with
    /// weights 1/(rtol·|y| + atol), so one component alone may reach √N·(rtol·|value| + atol);
    /// with [`Norm::Max`] the weights carry the √N and the bound is rtol·|value| + atol. An
    /// output interpolated between steps projected onto [−½, ½] can pass a bound by this much.
    pub fn local_error_bound(&self, cells: usize, value: f64) -> f64 {
        let spread = match self.norm {
            Norm::Rms => (cells as f64).sqrt(),
            Norm::Max => 1.0,
        };
        spread * (self.rtol * value.abs() + self.atol)
    }
}

/// Integrator counters, as CVODE reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Stats {
    /// Internal steps taken.
    pub steps: u64,
    /// All right-hand-side evaluations, those for difference-quotient Jacobians included.
    pub rhs_evals: u64,
    /// Right-hand-side evaluations spent on difference-quotient Jacobians.
    pub rhs_evals_jacobian: u64,
    /// Jacobian evaluations (analytic or difference-quotient).
    pub jacobian_evals: u64,
    /// Linear-solver setups, i.e. LU factorisations of I − γJ.
    pub linear_setups: u64,
    /// Nonlinear-solver iterations.
    pub nonlinear_iters: u64,
    /// Nonlinear-solver convergence failures.
    pub nonlinear_conv_fails: u64,
    /// Local error-test failures.
    pub error_test_fails: u64,
    /// Event-function evaluations.
    pub event_evals: u64,
    /// Size of the last step taken.
    pub last_step: f64,
    /// Order of the last step taken.
    pub last_order: u32,
}

/// What went wrong, typed. The readable flag names and numeric codes are
/// [`FailureKind::flag_name`] and [`FailureKind::code`]; JSON holds the kind as its
/// kebab-case name ("cvode", "arkode", "step-budget", "wall-budget", "setup", "explicit-rhs",
/// "interrupted", "not-computable", "unsupported").
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum FailureKind {
    /// CVODE's `CVode` returned the failure flag `code` (a negative `CV_*`).
    Cvode {
        /// The flag.
        code: i32,
    },
    /// ARKODE's `ERKStepEvolve` returned the failure flag `code` (a negative `ARK_*`).
    Arkode {
        /// The flag.
        code: i32,
    },
    /// The step budget of the whole run, [`Options::max_steps`], is used up. Its flag
    /// name stays the one the integrator has for it (`CV_TOO_MUCH_WORK`,
    /// `ARK_TOO_MUCH_WORK`, `EXPLICIT_TOO_MUCH_WORK`), as before the kind was typed.
    StepBudget {
        /// The budget.
        max_steps: u64,
        /// The method that took the steps.
        method: Method,
    },
    /// The wall-clock budget, [`Options::max_seconds`], is used up (`WALL_BUDGET_EXCEEDED`).
    WallBudget {
        /// The budget.
        budget: Duration,
    },
    /// A SUNDIALS call other than the stepping itself failed: one of the set-up, or a
    /// setter or getter between steps, which fails only on a broken invariant.
    Setup {
        /// The function, e.g. `CVodeSStolerances`.
        call: &'static str,
        /// Its readable return flag, e.g. `CV_ILL_INPUT`; `*_MEM_FAIL` for a
        /// constructor that returned null.
        flag: &'static str,
        /// Its numeric return flag.
        code: i32,
    },
    /// The right-hand side failed in `explicit-fixed`, which cannot retry with a smaller
    /// step (`EXPLICIT_RHS_FAIL`).
    ExplicitRhs(RhsError),
    /// The run was interrupted from outside (`INTERRUPTED`): the flag of
    /// [`Problem::with_interrupt`] was set.
    Interrupted,
    /// The run completed, but a figure of its solution is not a finite number
    /// (`NOT_COMPUTABLE`): the physics, grid and tolerances together are beyond what
    /// doubles resolve. A rerun repeats it.
    NonFinite {
        /// The figure, e.g. "centroids: z_a".
        figure: &'static str,
    },
    /// The method cannot integrate what the problem asks of it (`UNSUPPORTED`).
    Unsupported {
        /// The method.
        method: Method,
        /// What it lacks, e.g. "sensitivities".
        capability: &'static str,
    },
}

impl FailureKind {
    /// The kind's name in JSON.
    pub fn name(&self) -> &'static str {
        match self {
            FailureKind::Cvode { .. } => "cvode",
            FailureKind::Arkode { .. } => "arkode",
            FailureKind::StepBudget { .. } => "step-budget",
            FailureKind::WallBudget { .. } => "wall-budget",
            FailureKind::Setup { .. } => "setup",
            FailureKind::ExplicitRhs(_) => "explicit-rhs",
            FailureKind::Interrupted => "interrupted",
            FailureKind::NonFinite { .. } => "not-computable",
            FailureKind::Unsupported { .. } => "unsupported",
        }
    }
}

impl Serialize for FailureKind {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// An integrator failure, with where it happened.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// What went wrong.
    pub kind: FailureKind,
    /// Time reached.
    pub tau: f64,
    /// Step size being attempted.
    pub step: f64,
    /// The integrator's own message, where it gave one.
    pub message: String,
}

impl Failure {
    /// The readable flag, e.g. `CV_TOO_MUCH_WORK` or `WALL_BUDGET_EXCEEDED`.
    pub fn flag_name(&self) -> &'static str {
        self.kind.flag_name()
    }

    /// The numeric SUNDIALS flag, where SUNDIALS has one for the failure.
    pub fn code(&self) -> Option<i32> {
        self.kind.code()
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} at τ = {:.6e} with step size {:.3e}", self.flag_name(), self.tau, self.step)?;
        if !self.message.is_empty() {
            write!(f, ": {}", self.message)?;
        }
        Ok(())
    }
}

impl std::error::Error for Failure {}

/// `{ "kind", "flag", "code", "tau", "step", "message" }`, as in `summary.json`.
impl Serialize for Failure {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Record<'f> {
            kind: FailureKind,
            flag: &'static str,
            code: Option<i32>,
            tau: f64,
            step: f64,
            message: &'f str,
        }
        let (kind, flag, code) = (self.kind, self.flag_name(), self.code());
        Record { kind, flag, code, tau: self.tau, step: self.step, message: &self.message }.serialize(s)
    }
}

/// What [`Integrator::advance`] reached.
#[derive(Debug, Clone, PartialEq)]
pub enum Advance {
    /// The requested output time.
    Reached,
    /// An event: the indices of the event functions that crossed zero at the current time.
    Event(Vec<usize>),
}

/// A stepping integrator over a problem, positioned at [`Integrator::time`].
pub trait Integrator {
    /// Advances to `tout`, or to the first event before it.
    fn advance(&mut self, tout: f64) -> Result<Advance, Failure>;
    /// Current time of [`Integrator::state`].
    fn time(&self) -> f64;
    /// The state at [`Integrator::time`].
    fn state(&self) -> &[f64];
    /// Counters so far.
    fn stats(&self) -> Stats;
    /// The integrals Q(t) = ∫₀ᵗ q(s, y(s)) ds of the problem's [`Problem::quadrature`]
    /// integrands at [`Integrator::time`], interpolated at output times and events exactly as
    /// the state is. `None` when the problem has no quadratures, and for the methods without
    /// them: `erk` (ARKODE 6.4's ERKStep has no quadrature) and `explicit-fixed`.
    fn quadratures(&self) -> Option<&[f64]> {
        None
    }
    /// The forward sensitivity s_j = ∂y/∂θ_j of [`Sensitivity::rhs`] at
    /// [`Integrator::time`], interpolated as the state is. `None` when the problem has fewer
    /// sensitivities, and for the methods without them: `erk` and `explicit-fixed`.
    fn sensitivity(&self, _j: usize) -> Option<&[f64]> {
        None
    }
}

/// Builds the integrator for `options.method` on `problem`, within `options.max_seconds` if given.
///
/// The methods without quadratures integrate none ([`Integrator::quadratures`] is `None`);
/// sensitivities asked of a method without them are a [`FailureKind::Unsupported`] failure
/// (callers refuse the request before, naming the method: this is the backstop).
pub fn integrator<'a, S: System, E: Events>(
    problem: Problem<'a, S>,
    events: &'a E,
    options: &Options,
) -> Result<Box<dyn Integrator + 'a>, Failure> {
    let info = options.method.info();
    if problem.sensitivity().is_some() && !info.sensitivities {
        let message = format!("{} integrates no sensitivities", options.method);
        let kind = FailureKind::Unsupported { method: options.method, capability: "sensitivities" };
        return Err(Failure { kind, tau: 0.0, step: 0.0, message });
    }
    let integ: Box<dyn Integrator + 'a> = match options.method {
        Method::Erk => cvode::erk(problem, events, options)?,
        // It checks its budget between steps itself.
        Method::ExplicitFixed => return Ok(Box::new(explicit::ExplicitFixed::new(problem, events, options)?)),
        _ => cvode::cvode(problem, events, options)?,
    };
    Ok(match options.max_seconds {
        Some(seconds) => Box::new(budget::Budget::new(integ, seconds)),
        None => integ,
    })
}
