//! What an integrator solves, as capabilities: a [`System`] (right-hand side and band
//! Jacobian) that every method needs, and the optional [`Projection`], [`Quadrature`] and
//! [`Sensitivity`] a [`Problem`] adds to it. A problem is assembled from parts rather than
//! by wrapping one system in another, so no part can be lost on the way to the integrator.

use super::{BandSink, RhsError};
use std::sync::atomic::{AtomicBool, Ordering};

/// A stiff ODE system dy/dt = f(t, y) with a banded Jacobian.
pub trait System {
    /// Number of unknowns.
    fn len(&self) -> usize;
    /// Whether the system has no unknowns.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// y(0).
    fn initial_state(&self) -> Vec<f64>;
    /// Writes f(t, y) into `dy`. A [`RhsError::NonFinite`] makes the integrator retry with a
    /// smaller step.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError>;
    /// Lower and upper bandwidths of ∂f/∂y.
    fn bandwidths(&self) -> (usize, usize);
    /// Writes the band of ∂f/∂y at (t, y).
    fn jacobian<S: BandSink>(&self, t: f64, y: &[f64], jac: &mut S);
}

/// An admissible set that the state is returned to after every step, by the methods that
/// project (CVODE's BDF and `explicit-fixed`).
pub trait Projection {
    /// Whether `y` is admissible as it is, so that [`Projection::project`] would leave it
    /// unchanged: a test without a copy of `y`, made after every step before `y` is copied
    /// for the projection.
    fn is_admissible(&self, y: &[f64]) -> bool;
    /// Moves `y` onto the admissible set if it has left it, returning whether it did.
    fn project(&self, y: &mut [f64]) -> bool;
}

/// Integrands q_k(t, y) whose integrals Q_k(t) = ∫₀ᵗ q_k(s, y(s)) ds CVODE's methods
/// integrate alongside y (CVODES' quadratures, with error control at the run's `rtol` and
/// `atol`); read them with [`super::Integrator::quadratures`].
pub trait Quadrature {
    /// Number of integrands.
    fn count(&self) -> usize;
    /// Writes the [`Quadrature::count`] integrands q(t, y) into `q`. A recoverable error makes
    /// the integrator retry with a smaller step, as for [`System::rhs`].
    fn integrand(&self, t: f64, y: &[f64], q: &mut [f64]) -> Result<(), RhsError>;
}

/// Parameters θ_j whose forward sensitivities s_j = ∂y/∂θ_j CVODE's methods integrate with y
/// (CVODES' staggered corrector; the s_j in the error test with
/// [`super::Options::sensitivity_error_control`]); read them with
/// [`super::Integrator::sensitivity`].
pub trait Sensitivity {
    /// Number of parameters.
    fn count(&self) -> usize;
    /// Writes s_j(0) = ∂y(0)/∂θ_j into `s0`, which holds zeros.
    fn initial(&self, j: usize, s0: &mut [f64]);
    /// A typical size of θ_j, not zero (CVODES' `pbar`): s_j's error weights are those that y
    /// would have at θ_j·s_j, times θ_j, so that a relative change of θ_j is resolved as
    /// finely as y itself (`CVodeSensEEtolerances`, with [`super::Options::norm`]'s weights).
    fn scale(&self, j: usize) -> f64;
    /// Writes ṡ_j = (∂f/∂y)(t, y)·s_j + (∂f/∂θ_j)(t, y) into `sdot[j]` for every j, given
    /// `ydot` = f(t, y). A recoverable error makes the integrator retry with a smaller step.
    fn rhs(&self, t: f64, y: &[f64], ydot: &[f64], s: &[&[f64]], sdot: &mut [&mut [f64]]) -> Result<(), RhsError>;
}

/// What the integrator builder ([`super::integrator`]) takes: a [`System`] with the
/// capabilities the run asks for, and a flag that interrupts it.
pub struct Problem<'a, S> {
    system: &'a S,
    projection: Option<&'a dyn Projection>,
    quadrature: Option<&'a dyn Quadrature>,
    sensitivity: Option<&'a dyn Sensitivity>,
    interrupt: Option<&'a AtomicBool>,
}

// Every part is a shared reference, whatever `S` is.
impl<S> Clone for Problem<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for Problem<'_, S> {}

impl<'a, S: System> Problem<'a, S> {
    /// `system` alone: no projection, quadratures or sensitivities, not interruptible.
    pub fn new(system: &'a S) -> Self {
        Problem { system, projection: None, quadrature: None, sensitivity: None, interrupt: None }
    }

    /// With the state projected onto `projection`'s admissible set after every step.
    pub fn with_projection(self, projection: &'a dyn Projection) -> Self {
        Problem { projection: Some(projection), ..self }
    }

    /// With `quadrature`'s integrals integrated alongside the state.
    pub fn with_quadrature(self, quadrature: &'a dyn Quadrature) -> Self {
        Problem { quadrature: Some(quadrature), ..self }
    }

    /// With `sensitivity`'s forward sensitivities integrated alongside the state.
    pub fn with_sensitivity(self, sensitivity: &'a dyn Sensitivity) -> Self {
        Problem { sensitivity: Some(sensitivity), ..self }
    }

    /// Interrupted once `flag` is set, from any thread (e.g. on Ctrl-C): every evaluation of
    /// the right-hand side checks it first (one relaxed load against its O(N) work), so the
    /// integrator stops within one evaluation wherever it is, even inside a long step or a
    /// Newton iteration, with a [`super::FailureKind::Interrupted`] failure at the time
    /// reached, its results kept. `None`: never.
    pub fn with_interrupt(self, flag: Option<&'a AtomicBool>) -> Self {
        Problem { interrupt: flag, ..self }
    }

    /// The system.
    pub fn system(&self) -> &'a S {
        self.system
    }

    /// The projection, if any.
    pub fn projection(&self) -> Option<&'a dyn Projection> {
        self.projection
    }

    /// The quadratures, if any.
    pub fn quadrature(&self) -> Option<&'a dyn Quadrature> {
        self.quadrature
    }

    /// The sensitivities, if any.
    pub fn sensitivity(&self) -> Option<&'a dyn Sensitivity> {
        self.sensitivity
    }

    /// f(t, y) into `dy`, or [`RhsError::Interrupted`] once the interrupt flag is set: what
    /// every integrator calls, the difference quotients of a Jacobian included.
    pub fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        // Relaxed: the flag orders nothing else, and the next evaluation sees it soon enough.
        if self.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Err(RhsError::Interrupted);
        }
        self.system.rhs(t, y, dy)
    }

    /// Projects `y` if the problem has a projection and `y` is not admissible; whether it changed.
    pub fn project(&self, y: &mut [f64]) -> bool {
        self.projection.is_some_and(|p| !p.is_admissible(y) && p.project(y))
    }
}
