//! `explicit-fixed`: the classical fourth-order Runge–Kutta method at a fixed step set by
//! its stability limit, the baseline whose step count shows the N² law of explicit methods
//! on a diffusion problem.
//!
//! On the real negative axis RK4 is stable for h·ρ ≤ 2.785, ρ the spectral radius of ∂f/∂y.
//! ρ is bounded by Gershgorin's theorem, max_i Σ_j |J_ij|, from [`System::jacobian`] at the
//! current state, recomputed every [`ESTIMATE_EVERY`] steps, and the step is
//! h = [`SAFETY`] · 2.785 / ρ. For a conservative diffusion operator ρ ∝ 1/Δz², hence
//! steps ∝ N². Steps are shortened to land exactly on every requested time; an event is
//! located by regula falsi (Illinois) on the length of a trial step from the step's start,
//! and the integrator then lands on its crossed side. Tolerances are not used. The wall
//! budget (`max_seconds`) is checked at each estimate.

use super::budget::Clock;
use super::System;
use super::{Advance, BandSink, Events, Failure, FailureKind, Integrator, Method, Options, Problem, RhsError, Stats};

/// Stability interval of classical RK4 on the real negative axis, h·ρ.
const RK4_REAL_LIMIT: f64 = 2.785;
/// Fraction of the stability limit used, for the growth of ρ between estimates.
pub const SAFETY: f64 = 0.9;
/// Steps between spectral-radius estimates.
pub const ESTIMATE_EVERY: u64 = 100;
/// Relative width (of the step) to which an event time is bracketed.
const EVENT_TOLERANCE: f64 = 1e-10;

/// Row sums of |J_ij|, the Gershgorin bound of the spectral radius.
struct Gershgorin(Vec<f64>);

impl BandSink for Gershgorin {
    fn set(&mut self, i: usize, _j: usize, value: f64) {
        self.0[i] += value.abs();
    }
}

/// Fixed-step RK4 over a [`Problem`] and its [`Events`].
pub(crate) struct ExplicitFixed<'a, S, E> {
    problem: Problem<'a, S>,
    events: &'a E,
    directions: Vec<i32>,
    t: f64,
    y: Vec<f64>,
    /// The stages k1 … k4; k1 = f(t, y) between steps.
    k: [Vec<f64>; 4],
    /// Event functions at (t, y).
    g: Vec<f64>,
    /// Stability-limited step, and the step count at its estimate.
    h: f64,
    estimated_at: Option<u64>,
    // Work space: stage argument, trial state, trial events.
    stage: Vec<f64>,
    trial: Vec<f64>,
    g_trial: Vec<f64>,
    stats: Stats,
    max_steps: u64,
    budget: Option<Clock>,
}

impl<'a, S: System, E: Events> ExplicitFixed<'a, S, E> {
    /// Starts at t = 0 from the problem's initial state; only `max_steps` and
    /// `max_seconds` apply.
    pub fn new(problem: Problem<'a, S>, events: &'a E, options: &Options) -> Result<Self, Failure> {
        let n = problem.system().len();
        let mut s = ExplicitFixed {
            problem,
            events,
            directions: events.directions(),
            t: 0.0,
            y: problem.system().initial_state(),
            g: vec![0.0; events.count()],
            h: 0.0,
            estimated_at: None,
            k: std::array::from_fn(|_| vec![0.0; n]),
            stage: vec![0.0; n],
            trial: vec![0.0; n],
            g_trial: vec![0.0; events.count()],
            stats: Stats { last_order: 4, ..Stats::default() },
            max_steps: options.max_steps,
            budget: options.max_seconds.map(Clock::new),
        };
        s.eval_rhs_at_state()?;
        s.eval_events_at_state();
        Ok(s)
    }

    /// k[stage] = f(t, y).
    fn rhs(&mut self, t: f64, y: &[f64], stage: usize) -> Result<(), Failure> {
        self.stats.rhs_evals += 1;
        self.problem.rhs(t, y, &mut self.k[stage]).map_err(|e| match e {
            // `self.t` is the time of the state kept: the step's start, or its end once accepted.
            RhsError::Interrupted => {
                Failure { kind: FailureKind::Interrupted, tau: self.t, step: self.h, message: "interrupted".into() }
            }
            RhsError::NonFinite => {
                let message =
                    "the right-hand side is not finite: is ρ growing faster than it is re-estimated?".to_string();
                Failure { kind: FailureKind::ExplicitRhs(e), tau: t, step: self.h, message }
            }
        })
    }

    fn eval_rhs_at_state(&mut self) -> Result<(), Failure> {
        let y = std::mem::take(&mut self.y);
        let r = self.rhs(self.t, &y, 0);
        self.y = y;
        r
    }

    fn eval_events_at_state(&mut self) {
        if !self.g.is_empty() {
            self.stats.event_evals += 1;
            self.events.eval(self.t, &self.y, &mut self.g);
        }
    }

    /// Re-estimates the stability-limited step when due, and checks the budget then.
    fn update_step(&mut self) -> Result<(), Failure> {
        if self.estimated_at.is_some_and(|at| self.stats.steps < at + ESTIMATE_EVERY) {
            return Ok(());
        }
        if let Some(clock) = &self.budget {
            clock.check(self.t, self.h)?;
        }
        let mut rows = Gershgorin(vec![0.0; self.y.len()]);
        self.problem.system().jacobian(self.t, &self.y, &mut rows);
        self.stats.jacobian_evals += 1;
        let rho = rows.0.iter().fold(0.0f64, |m, &r| m.max(r));
        self.h = if rho > 0.0 { SAFETY * RK4_REAL_LIMIT / rho } else { f64::INFINITY };
        self.estimated_at = Some(self.stats.steps);
        Ok(())
    }

    /// One RK4 step of length `s` from (t, y) into `trial`; f(t, y) is already known.
    fn trial_step(&mut self, s: f64) -> Result<(), Failure> {
        let (t, n) = (self.t, self.y.len());
        for (stage, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
            for i in 0..n {
                self.stage[i] = self.y[i] + c * s * self.k[stage - 1][i];
            }
            let stage_y = std::mem::take(&mut self.stage);
            let r = self.rhs(t + c * s, &stage_y, stage);
            self.stage = stage_y;
            r?;
        }
        let [k1, k2, k3, k4] = &self.k;
        for i in 0..n {
            self.trial[i] = self.y[i] + s / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        Ok(())
    }

    fn eval_trial_events(&mut self, s: f64) {
        self.stats.event_evals += 1;
        self.events.eval(self.t + s, &self.trial, &mut self.g_trial);
    }

    fn crossed(&self, k: usize, before: f64, after: f64) -> bool {
        let rising = before < 0.0 && after >= 0.0;
        let falling = before > 0.0 && after <= 0.0;
        match self.directions[k] {
            1 => rising,
            -1 => falling,
            _ => rising || falling,
        }
    }

    fn crossings(&self) -> Vec<usize> {
        (0..self.g.len()).filter(|&k| self.crossed(k, self.g[k], self.g_trial[k])).collect()
    }

    /// The shortest step at whose end an event of `fired` (crossed over a step `s`) has
    /// crossed, to a bracket of [`EVENT_TOLERANCE`]·s; leaves that step in `trial`.
    fn locate(&mut self, s: f64, fired: &[usize]) -> Result<f64, Failure> {
        // The event whose linear estimate comes first is the one to bracket.
        let estimate = |g0: f64, g1: f64| s * g0 / (g0 - g1);
        let k = *fired
            .iter()
            .min_by(|&&a, &&b| estimate(self.g[a], self.g_trial[a]).total_cmp(&estimate(self.g[b], self.g_trial[b])))
            .expect("at least one event fired");
        let (mut a, mut ga) = (0.0, self.g[k]);
        let (mut b, mut gb) = (s, self.g_trial[k]);
        let mut side = 0;
        // Illinois converges superlinearly; the cap only guards against a pathological g.
        for _ in 0..100 {
            if b - a <= EVENT_TOLERANCE * s {
                break;
            }
            let c = (a * gb - b * ga) / (gb - ga);
            let c = if c > a && c < b { c } else { 0.5 * (a + b) };
            self.trial_step(c)?;
            self.eval_trial_events(c);
            let gc = self.g_trial[k];
            if self.crossed(k, ga, gc) {
                (b, gb) = (c, gc);
                if side == 1 {
                    ga *= 0.5; // Illinois: halve the stale end
                }
                side = 1;
            } else {
                (a, ga) = (c, gc);
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            }
        }
        self.trial_step(b)?;
        self.eval_trial_events(b);
        Ok(b)
    }

    /// Makes `trial` (a step of length `s`, or the landing time `t_end` exactly) the state.
    fn accept(&mut self, s: f64, t_end: Option<f64>) -> Result<(), Failure> {
        std::mem::swap(&mut self.y, &mut self.trial);
        let projected = self.problem.project(&mut self.y);
        self.t = t_end.unwrap_or(self.t + s);
        self.stats.steps += 1;
        self.stats.last_step = s;
        self.eval_rhs_at_state()?;
        std::mem::swap(&mut self.g, &mut self.g_trial);
        if projected {
            self.eval_events_at_state();
        }
        Ok(())
    }
}

impl<S: System, E: Events> Integrator for ExplicitFixed<'_, S, E> {
    fn advance(&mut self, tout: f64) -> Result<Advance, Failure> {
        while self.t < tout {
            if self.stats.steps >= self.max_steps {
                let message = format!("the step budget max_steps = {} is used up", self.max_steps);
                let kind = FailureKind::StepBudget { max_steps: self.max_steps, method: Method::ExplicitFixed };
                return Err(Failure { kind, tau: self.t, step: self.h, message });
            }
            self.update_step()?;
            let lands = self.t + self.h >= tout;
            let s = if lands { tout - self.t } else { self.h };
            self.trial_step(s)?;
            if !self.g.is_empty() {
                self.eval_trial_events(s);
                let fired = self.crossings();
                if !fired.is_empty() {
                    let at = self.locate(s, &fired)?;
                    let fired = self.crossings();
                    self.accept(at, (at == s && lands).then_some(tout))?;
                    return Ok(Advance::Event(fired));
                }
            }
            self.accept(s, lands.then_some(tout))?;
        }
        Ok(Advance::Reached)
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn state(&self) -> &[f64] {
        &self.y
    }

    fn stats(&self) -> Stats {
        self.stats
    }
}
