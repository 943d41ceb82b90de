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
mod interrupt;

pub use executor::{integrate, Halt, Observer};
pub use interrupt::Interruptible;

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
    /// The run was interrupted from outside ([`Interruptible`]): not recoverable.
    Interrupted,
}

/// Receives the entries of a banded Jacobian, row `i`, column `j`.
pub trait BandSink {
    /// Sets the entry in row `i`, column `j`; only entries within the problem's bandwidths are set.
    fn set(&mut self, i: usize, j: usize, value: f64);
}

/// In an `impl Problem` for a type that extends another problem, reached as `self.$inner`:
/// the methods of the state (size, initial state, bandwidths, Jacobian, projection) forwarded
/// to it, so that only what the extension adds or changes is written out. The right-hand side
/// is left to the impl (an extension may add to it, or refuse to evaluate it).
macro_rules! forward_state {
    ($($inner:tt).+) => {
        fn len(&self) -> usize {
            self.$($inner).+.len()
        }
        fn initial_state(&self) -> Vec<f64> {
            self.$($inner).+.initial_state()
        }
        fn bandwidths(&self) -> (usize, usize) {
            self.$($inner).+.bandwidths()
        }
        fn jacobian<S: $crate::solver::BandSink>(&self, t: f64, y: &[f64], jac: &mut S) {
            self.$($inner).+.jacobian(t, y, jac)
        }
        fn has_projection(&self) -> bool {
            self.$($inner).+.has_projection()
        }
        fn is_admissible(&self, y: &[f64]) -> bool {
            self.$($inner).+.is_admissible(y)
        }
        fn project(&self, y: &mut [f64]) -> bool {
            self.$($inner).+.project(y)
        }
    };
}
pub(crate) use forward_state;

/// A stiff ODE system dy/dt = f(t, y) with a banded Jacobian.
pub trait Problem {
    /// Number of unknowns.
    fn len(&self) -> usize;
    /// Whether the system has no unknowns.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// y(0).
    fn initial_state(&self) -> Vec<f64>;
    /// Lower and upper bandwidths of ∂f/∂y.
    fn bandwidths(&self) -> (usize, usize);
    /// Writes f(t, y) into `dy`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError>;
    /// Writes the band of ∂f/∂y at (t, y).
    fn jacobian<S: BandSink>(&self, t: f64, y: &[f64], jac: &mut S);
    /// Whether [`Problem::project`] does anything; integrators that support projection
    /// (CVODE's BDF) call it after every step when it does.
    fn has_projection(&self) -> bool {
        false
    }
    /// Whether `y` is admissible as it is, so that [`Problem::project`] would leave it
    /// unchanged: a test without a copy of `y`, which the integrators make after every step
    /// before they copy `y` for [`Problem::project`]. Default false: always project.
    fn is_admissible(&self, _y: &[f64]) -> bool {
        false
    }
    /// Moves `y` onto the admissible set if it has left it, returning whether it did.
    fn project(&self, _y: &mut [f64]) -> bool {
        false
    }
    /// Number of quadrature integrands q_k(t, y), whose integrals Q_k(t) = ∫₀ᵗ q_k(s, y(s)) ds
    /// CVODE's methods integrate alongside y (CVODES' quadratures, with error control at the
    /// run's `rtol` and `atol`); read them with [`Integrator::quadratures`]. Default 0: none.
    fn quadrature_count(&self) -> usize {
        0
    }
    /// Writes the `quadrature_count()` integrands q(t, y) into `q`. A recoverable error makes
    /// the integrator retry with a smaller step, as for [`Problem::rhs`].
    fn quadrature(&self, _t: f64, _y: &[f64], _q: &mut [f64]) -> Result<(), RhsError> {
        Ok(())
    }
    /// Number of parameters θ_j whose forward sensitivities s_j = ∂y/∂θ_j CVODE's methods
    /// integrate with y (CVODES' staggered corrector, the s_j in the error test); read them
    /// with [`Integrator::sensitivity`]. Default 0: none.
    fn sensitivity_count(&self) -> usize {
        0
    }
    /// Writes s_j(0) = ∂y(0)/∂θ_j into `s0`, which holds zeros.
    fn initial_sensitivity(&self, _j: usize, _s0: &mut [f64]) {}
    /// A typical size of θ_j, not zero (CVODES' `pbar`): s_j's error weights are those that y
    /// would have at θ_j·s_j, times θ_j, so that a relative change of θ_j is resolved as
    /// finely as y itself (`CVodeSensEEtolerances`, with [`Options::norm`]'s weights).
    fn sensitivity_scale(&self, _j: usize) -> f64 {
        1.0
    }
    /// Writes ṡ_j = (∂f/∂y)(t, y)·s_j + (∂f/∂θ_j)(t, y) into `sdot[j]` for every j, given
    /// `ydot` = f(t, y). A recoverable error makes the integrator retry with a smaller step.
    fn sensitivity_rhs(
        &self,
        _t: f64,
        _y: &[f64],
        _ydot: &[f64],
        _s: &[&[f64]],
        _sdot: &mut [&mut [f64]],
    ) -> Result<(), RhsError> {
        Ok(())
    }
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

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// CVODE BDF, Newton with the analytic band Jacobian, on grainsort's own vector and
    /// band LU (compiled optimised, unlike Debian's -O0 modules). The LU does not pivot,
    /// which Jacobians like the fitted flux's allow (see `band.rs`).
    #[default]
    BdfBand,
    /// As `bdf-band`, on Debian's `NVECTOR_SERIAL`, `SUNBandMatrix` and `SUNLinSol_Band`.
    BdfBandSundials,
    /// As `bdf-band`, with CVODE's banded difference-quotient Jacobian (its `cvLsBandDQJac`,
    /// computed in Rust: `dq.rs`) instead of the analytic one.
    BdfBandDq,
    /// CVODE BDF with a dense matrix, nalgebra's LU with partial pivoting, and the analytic
    /// Jacobian, on grainsort's vector (`dense.rs`).
    BdfDense,
    /// CVODE Adams–Moulton with fixed-point iteration (non-stiff), on grainsort's vector.
    Adams,
    /// ARKODE ERKStep: adaptive explicit Runge–Kutta, Dormand–Prince 5(4).
    Erk,
    /// Classical RK4 at a fixed step set by its stability limit (the explicit baseline).
    ExplicitFixed,
}

impl Method {
    /// All methods, in the order the CLI lists them.
    pub const ALL: [Method; 7] = [
        Method::BdfBand,
        Method::BdfBandSundials,
        Method::BdfBandDq,
        Method::BdfDense,
        Method::Adams,
        Method::Erk,
        Method::ExplicitFixed,
    ];

    /// The name used in scenes and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::BdfBand => "bdf-band",
            Method::BdfBandSundials => "bdf-band-sundials",
            Method::BdfBandDq => "bdf-band-dq",
            Method::BdfDense => "bdf-dense",
            Method::Adams => "adams",
            Method::Erk => "erk",
            Method::ExplicitFixed => "explicit-fixed",
        }
    }

    /// Highest order the method supports; the explicit methods have a fixed order.
    pub fn max_order_limit(self) -> u32 {
        match self {
            Method::Adams => 12,
            Method::ExplicitFixed => 4,
            _ => 5,
        }
    }

    /// Whether the order is fixed (the explicit Runge–Kutta methods).
    pub fn fixed_order(self) -> bool {
        matches!(self, Method::Erk | Method::ExplicitFixed)
    }

    /// Whether the method is one of CVODE's BDF variants.
    pub fn is_bdf(self) -> bool {
        matches!(self, Method::BdfBand | Method::BdfBandSundials | Method::BdfBandDq | Method::BdfDense)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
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
    /// Method: "bdf-band" (default), "bdf-band-sundials", "bdf-band-dq", "bdf-dense", "adams",
    /// "erk" (ARKODE's Dormand–Prince) or "explicit-fixed" (RK4 at its stability limit;
    /// tolerances unused).
    pub method: Method,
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
    /// BDF methods: the most steps one Jacobian serves before a linear-solver setup evaluates
    /// it afresh (CVODE's `CVodeSetJacEvalFrequency`), at least 1. Default (`None`):
    /// [`DEFAULT_JACOBIAN_STEPS`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jacobian_steps: Option<u64>,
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
            rtol: 1e-6,
            atol: 1e-9,
            max_order: None,
            max_steps: 1_000_000,
            initial_step: None,
            stability_limit_detection: false,
            norm: Norm::Rms,
            jacobian_steps: None,
            max_seconds: None,
        }
    }
}

impl Options {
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
/// "interrupted").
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
    /// [`Observer::interrupt`] was set.
    Interrupted,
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
    /// The forward sensitivity s_j = ∂y/∂θ_j of [`Problem::sensitivity_rhs`] at
    /// [`Integrator::time`], interpolated as the state is. `None` when the problem has fewer
    /// sensitivities, and for the methods without them: `erk` and `explicit-fixed`.
    fn sensitivity(&self, _j: usize) -> Option<&[f64]> {
        None
    }
}

/// Builds the integrator for `options.method`, within `options.max_seconds` if given.
pub fn integrator<'a, P: Problem, E: Events>(
    problem: &'a P,
    events: &'a E,
    options: &Options,
) -> Result<Box<dyn Integrator + 'a>, Failure> {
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
