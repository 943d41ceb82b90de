//! The iterations of a fit: Levenberg–Marquardt over the parameters the data see, the noise
//! of data sets without `sigma` re-estimated between rounds, and the least visible parameter
//! held at its start until every fitted one is visible ([`mod@crate::fit`], "Identifiability").

use super::data::SIGMA_RANGE;
use super::identifiability::{plausible_change, sight, sights, Sight};
use super::minimise::{bounds, minimise};
use super::residuals::{evaluate, observations, Evaluation, Observation};
use super::result::Side;
use super::{FitError, FitOptions, FitProblem};
use nalgebra::DVector;
use std::sync::atomic::{AtomicBool, Ordering};

/// What a fit holds fixed: the problem, its data values, and the free parameters' ranges
/// and starts.
pub(super) struct Setup<'a> {
    pub(super) problem: &'a FitProblem,
    options: &'a FitOptions,
    interrupt: Option<&'a AtomicBool>,
    pub(super) obs: Vec<Observation>,
    /// The data values.
    y: DVector<f64>,
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
    pub(super) start: Vec<f64>,
    /// The scene's (rtol, atol).
    pub(super) tolerances: (f64, f64),
    /// Whether each data set's σ is estimated: it has no `sigma`.
    pub(super) estimated: Vec<bool>,
}

impl<'a> Setup<'a> {
    /// The fit of `problem`, whose scene and data are valid; refused with no more data
    /// values than free parameters.
    pub(super) fn new(
        problem: &'a FitProblem,
        options: &'a FitOptions,
        interrupt: Option<&'a AtomicBool>,
    ) -> Result<Setup<'a>, FitError> {
        let free = &problem.free;
        let obs = observations(&problem.data);
        let (n, m) = (obs.len(), free.len());
        if n <= m {
            return Err(FitError::Free(format!("{m} free parameters need more than the {n} data values given")));
        }
        let (lo, hi) = free.iter().map(|&p| bounds(p)).unzip();
        Ok(Setup {
            problem,
            options,
            interrupt,
            y: DVector::from_iterator(n, obs.iter().map(|o| o.value)),
            obs,
            lo,
            hi,
            start: free.iter().map(|p| p.value(&problem.scene.physics)).collect(),
            tolerances: (problem.scene.solver.rtol, problem.scene.solver.atol),
            estimated: problem.data.iter().map(|d| !d.has_sigma()).collect(),
        })
    }

    fn interrupted(&self) -> bool {
        self.interrupt.is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// The model at `theta`; [`FitError::Interrupted`] once the interrupt is set.
    fn run(&self, theta: &[f64]) -> Result<Evaluation, FitError> {
        match evaluate(self.problem, &self.obs, &self.y, theta, self.interrupt) {
            _ if self.interrupted() => Err(FitError::Interrupted),
            e => e.map_err(FitError::from),
        }
    }

    /// Each parameter's plausible change at `theta`.
    pub(super) fn deltas(&self, theta: &[f64]) -> Vec<f64> {
        self.problem.free.iter().zip(theta).map(|(&p, &v)| plausible_change(p, v)).collect()
    }

    /// Each datum's σ: its own, or its data set's of `set_sigma`.
    pub(super) fn sigmas(&self, set_sigma: &[f64]) -> Vec<f64> {
        self.obs.iter().map(|o| o.sigma.unwrap_or(set_sigma[o.set])).collect()
    }
}

/// Where a fit stands.
pub(super) struct State {
    pub(super) theta: Vec<f64>,
    /// The model at `theta`.
    pub(super) current: Evaluation,
    /// Each data set's σ: estimated between rounds where it has no `sigma`.
    pub(super) set_sigma: Vec<f64>,
    /// The parameters held at their start, with their visibility when they were.
    pub(super) blind: Vec<Option<Sight>>,
    pub(super) on_bound: Vec<Option<Side>>,
    /// The held parameters fitted again, each at most once.
    retried: Vec<bool>,
    /// Levenberg–Marquardt iterations, over every round.
    pub(super) iterations: usize,
    /// Model runs.
    pub(super) evaluations: usize,
    /// Whether the last minimisation converged.
    pub(super) converged: bool,
}

/// Fits the free parameters of `setup`; where the fit ends.
pub(super) fn search(setup: &Setup) -> Result<State, FitError> {
    let mut state = State::start(setup)?;
    loop {
        let active = state.active();
        state.fit_active(setup, &active)?;
        if !state.revise(setup, &active)? {
            return Ok(state);
        }
    }
}

impl State {
    /// The model at the start. A parameter below the model's accuracy there is held from the
    /// first iteration: its steps would follow rounding errors. The others are judged at the
    /// estimate.
    fn start(setup: &Setup) -> Result<State, FitError> {
        let m = setup.start.len();
        let theta = setup.start.clone();
        let current = setup.run(&theta)?;
        // Each data set without sigma has one unknown σ, estimated between rounds.
        let set_sigma = vec![1.0; setup.problem.data.len()];
        let (sigma, delta) = (setup.sigmas(&set_sigma), setup.deltas(&theta));
        let blind = (0..m)
            .map(|j| {
                let s = sight(&current, &sigma, &delta, setup.tolerances, j, &[]);
                (s.solver < 1.0).then_some(s)
            })
            .collect();
        Ok(State {
            theta,
            current,
            set_sigma,
            blind,
            on_bound: vec![None; m],
            retried: vec![false; m],
            iterations: 0,
            evaluations: 1,
            converged: true,
        })
    }

    /// The parameters fitted: those not held at their start.
    pub(super) fn active(&self) -> Vec<usize> {
        (0..self.blind.len()).filter(|&j| self.blind[j].is_none()).collect()
    }

    /// Fits the `active` parameters, the noise of the data sets without sigma re-estimated
    /// after each round until it settles, in at most 4 rounds.
    fn fit_active(&mut self, setup: &Setup, active: &[usize]) -> Result<(), FitError> {
        for _round in 0..4 {
            let sigma = setup.sigmas(&self.set_sigma);
            // With every parameter blind, only the noise is estimated, at the start.
            if !active.is_empty() {
                self.minimise(setup, active, &sigma)?;
            }
            let changed = self.estimate_noise(setup, active.len());
            // One unknown σ for all the data scales every weight alike and leaves the optimum where it is.
            if !changed || (setup.problem.data.len() == 1 && setup.estimated[0]) {
                break;
            }
        }
        Ok(())
    }

    /// Minimises the cost with the weights 1/`sigma` over the `active` parameters, from `theta`.
    fn minimise(&mut self, setup: &Setup, active: &[usize], sigma: &[f64]) -> Result<(), FitError> {
        let base = self.theta.clone();
        let full = |t: &[f64]| {
            let mut th = base.clone();
            for (&j, &v) in active.iter().zip(t) {
                th[j] = v;
            }
            th
        };
        let sub = |v: &[f64]| -> Vec<f64> { active.iter().map(|&j| v[j]).collect() };
        // The lowest-cost run, which is the estimate's: taken without running it again. (Only
        // an estimate that is not, the start, keeps `current`.)
        let mut best: Option<(f64, Vec<f64>, Evaluation)> = None;
        let mut evaluations = 0;
        let first = self.current.weighted(sigma, active);
        let min = minimise(sub(&self.theta), first, &sub(&setup.lo), &sub(&setup.hi), setup.options, |t| {
            evaluations += 1;
            let th = full(t);
            let e = setup.run(&th).ok()?;
            let w = e.weighted(sigma, active);
            let cost = w.0.norm_squared();
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, th, e));
            }
            Some(w)
        });
        self.evaluations += evaluations;
        if setup.interrupted() {
            return Err(FitError::Interrupted);
        }
        self.iterations += min.iterations;
        self.converged = min.converged;
        for (&j, &side) in active.iter().zip(&min.active) {
            self.on_bound[j] = side;
        }
        let estimate = full(&min.theta);
        if let Some((_, t, e)) = best.filter(|b| b.1 == estimate) {
            (self.theta, self.current) = (t, e);
        } else if estimate != self.theta {
            self.evaluations += 1;
            self.current = setup.run(&estimate)?;
            self.theta = estimate;
        }
        Ok(())
    }

    /// The noise of each data set without sigma, from its share of the degrees of freedom
    /// with `fitted` parameters; whether any moved by more than 0.1 %.
    fn estimate_noise(&mut self, setup: &Setup, fitted: usize) -> bool {
        let (obs, n) = (&setup.obs, setup.obs.len());
        let mut changed = false;
        for (s, sigma_s) in self.set_sigma.iter_mut().enumerate() {
            if !setup.estimated[s] {
                continue;
            }
            let idx: Vec<usize> = (0..n).filter(|&i| obs[i].set == s).collect();
            let ss: f64 = idx.iter().map(|&i| self.current.residuals[i].powi(2)).sum();
            let dof = idx.len() as f64 * (n - fitted) as f64 / n as f64;
            let new = (ss / dof).sqrt().max(SIGMA_RANGE[0]);
            changed |= (new / *sigma_s - 1.0).abs() > 1e-3;
            *sigma_s = new;
        }
        changed
    }

    /// At the estimate of the `active` parameters, the least visible one under 1 goes back to
    /// its start, for the others to be fitted again; or else a held one the data see again is
    /// freed. Whether either happened, and the fit goes on.
    fn revise(&mut self, setup: &Setup, active: &[usize]) -> Result<bool, FitError> {
        let (sigma, delta) = (setup.sigmas(&self.set_sigma), setup.deltas(&self.theta));
        let worst = active
            .iter()
            .copied()
            .zip(sights(&self.current, &sigma, &delta, setup.tolerances, active))
            .filter(|(_, s)| s.visibility() < 1.0)
            .min_by(|a, b| a.1.visibility().total_cmp(&b.1.visibility()));
        match worst {
            Some((j, s)) => {
                self.hold(setup, j, s)?;
                Ok(true)
            }
            None => Ok(self.free_again(setup, active, &sigma, &delta)),
        }
    }

    /// A parameter that lost sight at an estimate the iterations wandered to (a plateau where
    /// the data see it no more, say) and sees again from here, with the `active` ones fitted
    /// at its start, is fitted again from here: once. Whether there is one.
    fn free_again(&mut self, setup: &Setup, active: &[usize], sigma: &[f64], delta: &[f64]) -> bool {
        let again = (0..self.blind.len()).find(|&j| {
            let mut with = active.to_vec();
            with.push(j);
            self.blind[j].is_some()
                && !self.retried[j]
                && sight(&self.current, sigma, delta, setup.tolerances, j, &with).visibility() >= 1.0
        });
        if let Some(j) = again {
            (self.retried[j], self.blind[j]) = (true, None);
        }
        again.is_some()
    }

    /// Holds parameter `j`, of visibility `s`, at its start, and runs the model there.
    fn hold(&mut self, setup: &Setup, j: usize, s: Sight) -> Result<(), FitError> {
        self.blind[j] = Some(s);
        self.on_bound[j] = None;
        self.theta[j] = setup.start[j];
        self.evaluations += 1;
        self.current = match setup.run(&self.theta) {
            Ok(e) => e,
            // The others' estimates with this one's start may not run: all from the start, then.
            Err(_) => {
                self.theta.clone_from(&setup.start);
                self.evaluations += 1;
                setup.run(&self.theta)?
            }
        };
        Ok(())
    }
}
