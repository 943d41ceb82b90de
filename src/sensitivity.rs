//! Forward sensitivities of a run with respect to the physical parameters: ∂X/∂θ by CVODES'
//! forward sensitivity analysis, and from it the sensitivities of the centroids, of sorting
//! progress and its times t_p, of the final centroids and separation, with elasticities.
//!
//! # The chain of derivatives
//! θ enters the semi-discrete equation only through K and P, which set the face coefficients
//! 2A and A·tanh Δ of the fitted flux (docs/model.md §8), and through the initial state X̄.
//! The flux is linear in its face coefficients, so ∂f/∂θ is the right-hand side of the
//! operator whose face coefficients are their derivatives ([`FiniteVolume::derivative`]), and
//! the sensitivity s = ∂X/∂θ obeys ṡ = J s + ∂f/∂θ with J the exact tridiagonal Jacobian,
//! from s(0) = ∂X̄/∂θ. The face coefficients are proportional to P, so f = P·F(X; K) and
//! X(τ) = Y(Pτ; K, X̄) with Ẏ = F(Y; K): ∂X/∂P = (τ/P)·f(X) without integration. CVODES
//! therefore integrates at most two sensitivities with the state, s_K = ∂X/∂K and
//! s_X̄ = ∂X/∂X̄ through the initial state (staggered corrector, with error weights scaled by |K|
//! and 1, see [`crate::solver::Sensitivity::scale`]: a relative change of K is resolved as finely
//! as X; in the error test only with `solver.sensitivity_error_control`), and every parameter's is
//! chained from them (`Chain`):
//! ∂X/∂θ = s_K·dK/dθ + (τ/P)·f·dP/dθ + s_X̄·dX̄/dθ.
//!
//! Everything from θ to K, P, c(z), the size ratio, the centroids and the discrete steady
//! state is differentiated in forward mode by dual numbers (num-dual) through the same code
//! that computes the values ([`Physics::coefficients_of`], [`centroids`], [`steady_x`]); the
//! steady constant C, defined by Σ W_i X∞(z_i; C, K) = X̄ Σ W_i, by the implicit function
//! theorem. A progress time obeys p(X(t_p), θ) = level, so dt_p/dθ = −(∂p/∂θ)/(∂p/∂τ) at t_p,
//! with ∂p/∂θ total (z_A(0) and z_A(∞) move with θ) and ∂p/∂τ from f at the root. The final
//! quantities are taken at the run's stop, which moves with θ when it is an event: their
//! derivatives add Q̇·dτ_stop/dθ (dt_p/dθ for a progress stop; for the steady-state stop, the
//! same rule on max_i |X_i − X∞_i| at the cell attaining it).
//!
//! The grid is held fixed: on a clustered grid, whose cells follow the steady interface z*
//! and so θ, these are the sensitivities of the discrete problem on the scene's own grid.

use crate::discretise::FiniteVolume;
use crate::model::{centroids, steady_x, velocity_factor_of, Carrier, Centroids, Evolution, Grains, Inputs, Physics};
use crate::run::{self, Context, Prepared};
use crate::scene::{self, Place, SceneError};
use crate::solver::{BandSink, Failure, Integrator, Method, Observer, RhsError, Sensitivity, Stats, System};
use crate::{Solution, StopReason};
use ndarray::{Array1, Array2};
use num_dual::{Dual64, DualNum};
use serde::Serialize;
use std::cell::RefCell;

pub use crate::scene::{Parameter, UnknownParameter};

impl Parameter {
    /// The inputs of `physics` as dual numbers whose derivative part is d/dθ for this θ: the
    /// field itself, or for a field of `[grains]` the three ratios that follow from it
    /// (docs/model.md §10), or nothing for `slip_velocity`. `physics` has its ratios from its
    /// grains, if any ([`Physics::with_grains`]).
    pub fn seeded(self, physics: &Physics) -> Inputs<Dual64> {
        let x = physics.inputs();
        let mut seeded = Inputs {
            slope_deg: Dual64::from(x.slope_deg),
            restitution: Dual64::from(x.restitution),
            max_concentration: Dual64::from(x.max_concentration),
            alpha: Dual64::from(x.alpha),
            size_ratio: Dual64::from(x.size_ratio),
            mass_ratio: Dual64::from(x.mass_ratio),
            depth_ratio: Dual64::from(x.depth_ratio),
            mean_x: Dual64::from(x.mean_x),
        };
        match self.field().place {
            Place::Physics { input: Some(input), .. } => input(&mut seeded).eps = 1.0,
            Place::Physics { input: None, .. } => {}
            Place::Grains { .. } => {
                if let Some(g) = physics.grains {
                    let [da, db, ra, rb, h] = self.seeded_grains(&g);
                    // As Grains::size_ratio, mass_ratio and depth_ratio compute them.
                    seeded.size_ratio = da / db;
                    seeded.mass_ratio = ra / rb * (da / db).powi(3);
                    seeded.depth_ratio = h / ((da + db) * 0.5);
                }
            }
        }
        seeded
    }

    /// d_A, d_B, ρ_A, ρ_B and h of `grains` as dual numbers whose derivative part is d/dθ.
    fn seeded_grains(self, grains: &Grains) -> [Dual64; 5] {
        let seed = |p: Parameter, v: f64| Dual64::new(v, if p == self { 1.0 } else { 0.0 });
        [
            seed(Parameter::DiameterA, grains.diameter_a),
            seed(Parameter::DiameterB, grains.diameter_b),
            seed(Parameter::DensityA, grains.density_a),
            seed(Parameter::DensityB, grains.density_b),
            seed(Parameter::Depth, grains.depth),
        ]
    }

    /// The unit of the evolution variable of `physics`' grains, √(r_AB/g) in time ([`Grains::time_scale`]), r_AB downstream, with its
    /// derivative along this θ; `None` without `[grains]`.
    pub fn time_scale(self, physics: &Physics) -> Option<Dual64> {
        let g = physics.grains?;
        let [da, db, ..] = self.seeded_grains(&g);
        let r_ab = (da + db) * 0.5;
        Some(match physics.evolution {
            Evolution::Time => (r_ab / g.gravity).sqrt(),
            Evolution::Downstream => r_ab,
        })
    }
}

/// The first parameter that `params` lists a second time, if any: each parameter is one
/// direction of the derivatives, asked for once ([`crate::Run::sensitivities`] and [`crate::fit::fit`] refuse a list with
/// a repeat).
pub fn repeated(params: &[Parameter]) -> Option<Parameter> {
    params.iter().enumerate().find_map(|(k, p)| params[..k].contains(p).then_some(*p))
}

/// A scalar result Q of a run with its derivatives dQ/dθ_j, one per parameter of
/// [`Sensitivities::params`], and its elasticities ∂ln Q/∂ln θ_j = (θ_j/Q)·dQ/dθ_j: `None`
/// where θ_j = 0 (mean_x = 0, say) or Q = 0, where a relative change is undefined.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Derivatives {
    /// Q.
    pub value: f64,
    /// dQ/dθ_j.
    pub derivative: Vec<f64>,
    /// ∂ln Q/∂ln θ_j.
    pub elasticity: Vec<Option<f64>>,
}

impl Derivatives {
    fn new(value: f64, derivative: Vec<f64>, theta: &[f64]) -> Self {
        let elasticity = derivative
            .iter()
            .zip(theta)
            .map(|(d, &t)| Some(t * d / value).filter(|e| t != 0.0 && value != 0.0 && e.is_finite()))
            .collect();
        Derivatives { value, derivative, elasticity }
    }
}

/// The sensitivities of a progress time t_p.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProgressSensitivity {
    /// The level p.
    pub level: f64,
    /// t_p and its derivatives.
    pub tau: Derivatives,
}

/// The sensitivities of a run's results ([`crate::Run::sensitivities`]; the run's solution is
/// the [`crate::Outcome`]'s).
#[derive(Debug, Clone)]
pub struct Sensitivities {
    /// The parameters θ_j, in the order of every per-parameter list below.
    pub params: Vec<Parameter>,
    /// Their values.
    pub values: Vec<f64>,
    /// The output times (the rows of `dx`, `dz_a`, `dz_b`, `dprogress`), the stop included.
    pub tau: Array1<f64>,
    /// Per parameter, ∂X/∂θ_j: `tau.len()` × cells (the columns of [`Solution::z`]).
    pub dx: Vec<Array2<f64>>,
    /// dz_A/dθ_j at each output time: `tau.len()` × params.
    pub dz_a: Array2<f64>,
    /// dz_B/dθ_j, as `dz_a`.
    pub dz_b: Array2<f64>,
    /// dp/dθ_j, total (z_A(0) and z_A(∞) move with θ), as `dz_a`; `None` when nothing sorts.
    pub dprogress: Option<Array2<f64>>,
    /// dt_p/dθ_j for each progress level reached, in the order of [`Solution::progress`].
    pub t_progress: Vec<ProgressSensitivity>,
    /// z_A at the stop.
    pub final_z_a: Derivatives,
    /// z_B at the stop.
    pub final_z_b: Derivatives,
    /// z_A − z_B at the stop.
    pub final_separation: Derivatives,
}

/// A quantity's derivative and elasticity with respect to one parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Partial {
    /// dQ/dθ.
    pub derivative: f64,
    /// ∂ln Q/∂ln θ, `None` where it is undefined.
    pub elasticity: Option<f64>,
}

/// The partials of one quantity, by parameter in the order of [`Sensitivities::params`]:
/// [`Sensitivities::by_param`]. Serialises as the map `{param: {"derivative", "elasticity"}}`.
#[derive(Debug, Clone, PartialEq)]
pub struct ByParam(pub Vec<(Parameter, Partial)>);

impl Serialize for ByParam {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_map(self.0.iter().map(|(p, partial)| (p.key(), partial)))
    }
}

impl Sensitivities {
    /// The partials of the quantity `q` (one of this run's), by parameter.
    pub fn by_param(&self, q: &Derivatives) -> ByParam {
        let partials = q.derivative.iter().zip(&q.elasticity);
        ByParam(
            self.params
                .iter()
                .zip(partials)
                .map(|(&p, (&derivative, &elasticity))| (p, Partial { derivative, elasticity }))
                .collect(),
        )
    }

    /// The sensitivities of t_p at `level`, if the run reached it (levels matched as in
    /// [`Solution::time_to_progress`]).
    pub fn time_to_progress(&self, level: f64) -> Option<&Derivatives> {
        self.t_progress.iter().find(|p| run::same_level(p.level, level)).map(|p| &p.tau)
    }
}

/// Refuses sensitivities a run of `prepared` cannot give: with a method that has none, or
/// with respect to a field of `[grains]` in a scene that gives the ratios.
pub(crate) fn check(prepared: &Prepared, params: &[Parameter]) -> Result<(), SceneError> {
    let method = prepared.scene.solver.method;
    if !params.is_empty() && !method.info().sensitivities {
        let with: Vec<&str> = Method::ALL.into_iter().filter(|m| m.info().sensitivities).map(Method::name).collect();
        return Err(SceneError::Range {
            field: "solver.method",
            value: format!("{:?}", method.name()),
            allowed: format!("a method with sensitivities ({}): {method} has none", with.join(", ")),
        });
    }
    if let Some(p) = repeated(params) {
        return Err(SceneError::Range {
            field: "params",
            value: format!("a list with {p} twice"),
            allowed: "each parameter once".into(),
        });
    }
    if let Some(p) = params.iter().find(|p| p.of_grains() && prepared.scene.physics.grains.is_none()) {
        return Err(SceneError::Range {
            field: p.key(),
            value: "a sensitivity parameter".into(),
            allowed: "only in a scene that gives [grains] (this one gives the ratios)".into(),
        });
    }
    // The state and its sensitivities at every output and event (the progress levels and the
    // stop), held until the run ends, and then their derivatives.
    let scene = &prepared.scene;
    let times = prepared.outputs.len() + crate::run::PROGRESS_LEVELS.len() + 2;
    let held = scene.grid.cells.saturating_mul(times).saturating_mul(params.len() + 1);
    if !params.is_empty() && held > MAX_SENSITIVITY_VALUES {
        return Err(SceneError::Range {
            field: "grid.cells",
            value: scene.grid.cells.to_string(),
            allowed: format!(
                "grid.cells × (the {times} output and event times) × (1 + {} parameters) ≤ {MAX_SENSITIVITY_VALUES} \
                 with sensitivities, the states and sensitivities held in memory: fewer cells, outputs or parameters",
                params.len()
            ),
        });
    }
    Ok(())
}

/// Integrates `prepared` with the forward sensitivities of X with respect to `params` (checked
/// by [`check`]), reporting to `context`: the solution, its failure if any, and the
/// sensitivities of a run that completed.
pub(crate) fn integrate(
    prepared: &Prepared,
    params: &[Parameter],
    context: Context,
) -> (Solution, Option<Failure>, Option<Sensitivities>) {
    let physics = &prepared.scene.physics;
    let op = &prepared.layer.op;
    let chain = Chain::new(physics, params);
    let sensitive = SensitivityEquations::new(prepared, op, &chain);
    let mut collector = Collector { records: Vec::new(), pending_output: false, outer: context.observer };
    let inner = Context { observer: &mut collector, interrupt: context.interrupt };
    let (solution, failure) = run::integrate(prepared, Some(&sensitive), inner);
    if failure.is_some() {
        return (solution, failure, None);
    }
    let derive = Derive::new(prepared, &solution, params);
    chain.expand(&mut collector.records, op);
    let sensitivities = derive.all(collector.records, &solution);
    (solution, None, Some(sensitivities))
}

/// Most values a run with sensitivities holds: the state and one sensitivity per parameter at
/// every output and event, whatever `output.profiles` says (3 × `scene::MAX_PROFILE_VALUES`,
/// 240 MB, and as much again for their derivatives once the run ends).
pub const MAX_SENSITIVITY_VALUES: usize = 3 * scene::MAX_PROFILE_VALUES;

/// How every parameter's sensitivity is made from the few that CVODES integrates.
///
/// θ acts on the right-hand side only through K and P, and f = P·F(X; K): the face
/// coefficients are proportional to P. So X(τ; K, P, X̄) = Y(Pτ; K, X̄) with Ẏ = F(Y; K), and
/// ∂X/∂P = (τ/P)·f(X) needs no integration. Then ∂X/∂θ = s_K·dK/dθ + (τ/P)·f·dP/dθ + s_X̄·dX̄/dθ,
/// with s_K = ∂X/∂K and s_X̄ = ∂X/∂X̄ (the initial state, at fixed K and P) the only integrated
/// sensitivities: at most two, whatever the number of parameters, and none for those that act
/// through P alone (`depth_ratio`). Downstream (docs/model.md §11) each cell's rate is divided
/// by the carrier u₀'(z_i) = u_s' + V g(z_i), still with f = P·F: s_V = ∂X/∂V and
/// s_u = ∂X/∂u_s' join them, with ∂f/∂V = −f g/u₀' and ∂f/∂u_s' = −f/u₀'.
struct Chain {
    /// The integrated sensitivities, in CVODES' order.
    bases: Vec<Base>,
    /// Per parameter, dK/dθ, dP/dθ, dX̄/dθ, and downstream dV/dθ and du_s'/dθ (zeros in time).
    dk: Vec<f64>,
    dp: Vec<f64>,
    dmean: Vec<f64>,
    dshear: Vec<f64>,
    dslip: Vec<f64>,
    k: f64,
    p: f64,
}

/// An integrated sensitivity.
#[derive(Clone, Copy, PartialEq)]
enum Base {
    /// ∂X/∂K.
    K,
    /// ∂X/∂X̄ through the initial state.
    MeanX,
    /// Downstream, ∂X/∂V.
    Shear,
    /// Downstream, ∂X/∂u_s'.
    Slip,
}

impl Chain {
    fn new(physics: &Physics, params: &[Parameter]) -> Self {
        let co = physics.coefficients();
        let downstream = !physics.distance_integrated();
        let (mut dk, mut dp, mut dmean) = (Vec::new(), Vec::new(), Vec::new());
        let (mut dshear, mut dslip) = (Vec::new(), Vec::new());
        for &param in params {
            let inputs = param.seeded(physics);
            let cd = physics.coefficients_of(&inputs);
            dk.push(cd.k.eps);
            dp.push(cd.p.eps);
            dmean.push(inputs.mean_x.eps);
            dshear.push(if downstream { velocity_factor_of(&inputs, &cd).eps } else { 0.0 });
            dslip.push(if downstream && param == Parameter::SlipVelocity { 1.0 } else { 0.0 });
        }
        let bases = [(Base::K, &dk), (Base::MeanX, &dmean), (Base::Shear, &dshear), (Base::Slip, &dslip)]
            .into_iter()
            .filter(|(_, d)| d.iter().any(|&d| d != 0.0))
            .map(|(base, _)| base)
            .collect();
        Chain { bases, dk, dp, dmean, dshear, dslip, k: co.k, p: co.p }
    }

    /// Replaces each record's integrated sensitivities by the parameters' own.
    fn expand(&self, records: &mut [Snapshot], op: &FiniteVolume) {
        let at = |b: Base| self.bases.iter().position(|&x| x == b);
        let terms = [(at(Base::K), &self.dk), (at(Base::MeanX), &self.dmean), (at(Base::Shear), &self.dshear)];
        let terms: Vec<(usize, &Vec<f64>)> =
            terms.into_iter().chain([(at(Base::Slip), &self.dslip)]).filter_map(|(b, d)| Some((b?, d))).collect();
        let mut f = Vec::new();
        for r in records {
            f.resize(r.x.len(), 0.0);
            // A state CVODE accepted is finite, so its right-hand side is too.
            let _ = op.rhs(r.t, &r.x, &mut f);
            let scale = r.t / self.p;
            let s = (0..self.dk.len())
                .map(|j| {
                    (0..r.x.len())
                        .map(|i| {
                            let v = self.dp[j] * scale * f[i];
                            terms.iter().fold(v, |v, &(b, d)| v + d[j] * r.s[b][i])
                        })
                        .collect()
                })
                .collect();
            r.s = s;
        }
    }
}

/// The scene's operator with the forward sensitivity equations of a [`Chain`]'s bases.
struct SensitivityEquations<'a> {
    op: &'a FiniteVolume,
    /// Per base, ∂f/∂θ_j.
    derivatives: Vec<Derivative>,
    /// The initial sensitivity of every cell, per base.
    initial: Vec<f64>,
    /// The bases' typical sizes (CVODES' `pbar`).
    scales: Vec<f64>,
    /// J at the state of the last sensitivity right-hand side.
    band: RefCell<Tridiagonal>,
}

/// ∂f/∂θ of one integrated sensitivity.
enum Derivative {
    /// The right-hand side of the operator whose face coefficients are their derivatives.
    Operator(FiniteVolume),
    /// f scaled cell by cell.
    Scaled(Vec<f64>),
    /// Zero: θ enters through the initial state.
    Zero,
}

impl<'a> SensitivityEquations<'a> {
    fn new(prepared: &Prepared, op: &'a FiniteVolume, chain: &Chain) -> Self {
        let physics = &prepared.scene.physics;
        let carrier = physics.carrier(&prepared.coefficients);
        let z = op.grid().centres();
        let (mut derivatives, mut initial, mut scales) = (Vec::new(), Vec::new(), Vec::new());
        for &base in &chain.bases {
            // ∂f/∂K at fixed P; ∂f/∂X̄ = 0 at fixed K and P, X̄ entering through the initial state.
            derivatives.push(match base {
                Base::K => {
                    Derivative::Operator(op.derivative(physics, Dual64::new(chain.k, 1.0), Dual64::from(chain.p)))
                }
                Base::MeanX => Derivative::Zero,
                Base::Shear => Derivative::Scaled(z.iter().map(|&z| -Carrier::shape(z) / carrier.at(z)).collect()),
                Base::Slip => Derivative::Scaled(z.iter().map(|&z| -1.0 / carrier.at(z)).collect()),
            });
            initial.push(if base == Base::MeanX { 1.0 } else { 0.0 });
            // A relative change of K is resolved as finely as X; X̄ lies in (−½, ½), as X does;
            // downstream, changes of V and u_s' as fine as a relative change of V.
            let shear = carrier.at(1.0) - carrier.at(0.0);
            scales.push(match base {
                Base::K if chain.k != 0.0 => chain.k.abs(),
                Base::Shear | Base::Slip if shear > 0.0 => shear,
                _ => 1.0,
            });
        }
        let band = RefCell::new(Tridiagonal::new(op.len()));
        SensitivityEquations { op, derivatives, initial, scales, band }
    }
}

impl Sensitivity for SensitivityEquations<'_> {
    fn count(&self) -> usize {
        self.derivatives.len()
    }
    fn initial(&self, j: usize, s0: &mut [f64]) {
        s0.fill(self.initial[j]);
    }
    fn scale(&self, j: usize) -> f64 {
        self.scales[j]
    }
    fn rhs(&self, t: f64, y: &[f64], _ydot: &[f64], s: &[&[f64]], sdot: &mut [&mut [f64]]) -> Result<(), RhsError> {
        // One Jacobian for all the parameters; SUNDIALS calls back from one thread and never
        // from within a callback, so the borrow is never contended.
        let mut band = self.band.borrow_mut();
        self.op.jacobian(t, y, &mut *band);
        for ((derivative, s), sdot) in self.derivatives.iter().zip(s).zip(sdot.iter_mut()) {
            match derivative {
                Derivative::Operator(d) => d.rhs(t, y, sdot)?,
                Derivative::Scaled(factor) => {
                    self.op.rhs(t, y, sdot)?;
                    sdot.iter_mut().zip(factor).for_each(|(v, f)| *v *= f);
                }
                Derivative::Zero => sdot.fill(0.0),
            }
            band.mul_add(s, sdot);
        }
        Ok(())
    }
}

/// A tridiagonal matrix, filled through [`BandSink`].
struct Tridiagonal {
    lower: Vec<f64>,
    diagonal: Vec<f64>,
    upper: Vec<f64>,
}

impl Tridiagonal {
    fn new(n: usize) -> Self {
        Tridiagonal { lower: vec![0.0; n], diagonal: vec![0.0; n], upper: vec![0.0; n] }
    }

    /// out += A·s.
    fn mul_add(&self, s: &[f64], out: &mut [f64]) {
        let n = s.len();
        for i in 0..n {
            let mut v = self.diagonal[i] * s[i];
            if i > 0 {
                v += self.lower[i] * s[i - 1];
            }
            if i + 1 < n {
                v += self.upper[i] * s[i + 1];
            }
            out[i] += v;
        }
    }
}

impl BandSink for Tridiagonal {
    fn set(&mut self, i: usize, j: usize, value: f64) {
        if j + 1 == i {
            self.lower[i] = value;
        } else if i == j {
            self.diagonal[i] = value;
        } else if i + 1 == j {
            self.upper[i] = value;
        }
    }
}

/// The state and sensitivities at one output or event.
struct Snapshot {
    t: f64,
    x: Vec<f64>,
    s: Vec<Vec<f64>>,
    output: bool,
}

/// Records every time the run reports, outputs and events, and passes it all on to `outer`.
struct Collector<'a> {
    records: Vec<Snapshot>,
    pending_output: bool,
    outer: &'a mut dyn Observer,
}

impl Observer for Collector<'_> {
    fn output(&mut self, t: f64, x: &[f64]) {
        self.pending_output = true;
        self.outer.output(t, x);
    }

    fn event(&mut self, t: f64, index: usize) {
        self.outer.event(t, index);
    }

    fn advanced(&mut self, t: f64, stats: &Stats) {
        self.outer.advanced(t, stats);
    }

    fn reached(&mut self, integ: &dyn Integrator) {
        let s = (0..).map_while(|j| integ.sensitivity(j).map(<[f64]>::to_vec)).collect();
        let output = std::mem::take(&mut self.pending_output);
        self.records.push(Snapshot { t: integ.time(), x: integ.state().to_vec(), s, output });
        self.outer.reached(integ);
    }
}

/// One parameter's dual-number view of the scene: the coefficients, c(z) and r_A/r_B with
/// their derivatives, and the reference centroids of progress.
struct Seeded {
    inputs: Inputs<Dual64>,
    conc: Vec<Dual64>,
    /// z_A(0) and z_A(∞) with their derivatives.
    z_a0: Dual64,
    z_a_inf: Dual64,
    /// X∞ with its derivatives.
    steady: Vec<Dual64>,
}

/// Derives every result from the records of a run.
struct Derive<'a> {
    z: Vec<f64>,
    widths: Vec<f64>,
    steady_state: Vec<f64>,
    stop: StopReason,
    params: Vec<Parameter>,
    op: &'a FiniteVolume,
    seeded: Vec<Seeded>,
    /// c(z) and r_A/r_B without derivatives, for rates in τ.
    conc: Vec<Dual64>,
    size_ratio: Dual64,
}

/// Dual numbers of values with their tangents.
fn duals(x: &[f64], dx: &[f64]) -> Vec<Dual64> {
    x.iter().zip(dx).map(|(&x, &d)| Dual64::new(x, d)).collect()
}

impl<'a> Derive<'a> {
    fn new(prepared: &'a Prepared, solution: &Solution, params: &[Parameter]) -> Self {
        let physics = &prepared.scene.physics;
        let co = prepared.coefficients;
        let op = &prepared.layer.op;
        let z = solution.z.as_slice().unwrap_or(&[]);
        let widths = solution.widths.as_slice().unwrap_or(&[]);
        let c_inf = prepared.layer.steady_constant;
        let total: f64 = op.weights().iter().sum();
        // Σ W_i X∞(z_i; C, K) − X̄ Σ W_i, whose zero defines C.
        let mass = |c: Dual64, k: Dual64, mean: Dual64| {
            z.iter().zip(op.weights()).map(|(&z, &w)| steady_x(c, k, z) * w).sum::<Dual64>() - mean * total
        };
        let mass_c = mass(Dual64::new(c_inf, 1.0), Dual64::from(co.k), Dual64::from(physics.mean_x)).eps;
        // Downstream the weights W_i carry u₀'(z_i), which moves with θ: their relative change.
        let carrier = physics.carrier(&co);
        let seeded = params
            .iter()
            .map(|param| {
                let inputs = param.seeded(physics);
                let cd = physics.coefficients_of(&inputs);
                let conc: Vec<Dual64> = z.iter().map(|&z| physics.concentration(cd.c, z)).collect();
                let (dv, du) = match physics.distance_integrated() {
                    true => (0.0, 0.0),
                    false => (velocity_factor_of(&inputs, &cd).eps, f64::from(*param == Parameter::SlipVelocity)),
                };
                let moving =
                    z.iter().zip(op.weights()).map(|(&z, &w)| w * (du + dv * Carrier::shape(z)) / carrier.at(z));
                let dweights: f64 = moving.clone().zip(z).map(|(dw, &z)| dw * steady_x(c_inf, co.k, z)).sum::<f64>()
                    - physics.mean_x * moving.sum::<f64>();
                // The implicit function theorem on mass(C(θ), K(θ), X̄(θ), W(θ)) = 0.
                let dc = -(mass(Dual64::from(c_inf), cd.k, inputs.mean_x).eps + dweights) / mass_c;
                let steady: Vec<Dual64> = z.iter().map(|&z| steady_x(Dual64::new(c_inf, dc), cd.k, z)).collect();
                let x0 = vec![inputs.mean_x; z.len()];
                let z_a0 = centroids(&x0, z, widths, &conc, inputs.size_ratio).z_a;
                let z_a_inf = centroids(&steady, z, widths, &conc, inputs.size_ratio).z_a;
                Seeded { inputs, conc, z_a0, z_a_inf, steady }
            })
            .collect();
        let conc = solution.concentration.iter().map(|&c| Dual64::from(c)).collect();
        let size_ratio = Dual64::from(physics.size_ratio);
        Derive {
            z: z.to_vec(),
            widths: widths.to_vec(),
            steady_state: solution.steady_state.to_vec(),
            stop: solution.stop,
            params: params.to_vec(),
            op,
            seeded,
            conc,
            size_ratio,
        }
    }

    fn grid(&self) -> (&[f64], &[f64]) {
        (&self.z, &self.widths)
    }

    /// The centroids with their derivatives along θ_j at a record.
    fn centroids(&self, j: usize, r: &Snapshot) -> Centroids<Dual64> {
        let (z, widths) = self.grid();
        let s = &self.seeded[j];
        centroids(&duals(&r.x, &r.s[j]), z, widths, &s.conc, s.inputs.size_ratio)
    }

    /// The centroids with their rates dz/dτ at a record.
    fn rates(&self, r: &Snapshot) -> Centroids<Dual64> {
        let (z, widths) = self.grid();
        let mut f = vec![0.0; r.x.len()];
        // A state CVODE accepted is finite, so its right-hand side is too.
        let _ = self.op.rhs(r.t, &r.x, &mut f);
        centroids(&duals(&r.x, &f), z, widths, &self.conc, self.size_ratio)
    }

    /// p with its derivative along θ_j, from z_A with its; `None` when nothing sorts.
    fn progress(&self, j: usize, z_a: Dual64) -> Option<Dual64> {
        let s = &self.seeded[j];
        let span = s.z_a_inf - s.z_a0;
        (span.re.abs() > 1e-12).then(|| (z_a - s.z_a0) / span)
    }

    /// dt_p/dθ_j at the record of t_p.
    fn progress_time(&self, r: &Snapshot) -> Vec<f64> {
        let rate = self.rates(r).z_a.eps;
        (0..self.params.len())
            .map(|j| {
                let s = &self.seeded[j];
                let dp = self.progress(j, self.centroids(j, r).z_a).map_or(f64::NAN, |p| p.eps);
                -dp / (rate / (s.z_a_inf.re - s.z_a0.re))
            })
            .collect()
    }

    /// dτ_stop/dθ_j: the stop moves with θ when it is an event.
    fn stop_time(&self, stop: &Snapshot, t_progress: &[ProgressSensitivity]) -> Vec<f64> {
        let m = self.params.len();
        match self.stop {
            StopReason::Progress { level } => {
                t_progress.iter().find(|p| p.level == level).map_or_else(|| vec![0.0; m], |p| p.tau.derivative.clone())
            }
            StopReason::SteadyState { .. } => {
                // max_i |X_i − X∞_i| = tolerance at the cell attaining the maximum.
                let (i, _) =
                    stop.x.iter().zip(&self.steady_state).enumerate().fold((0, -1.0), |(bi, bd), (i, (x, xs))| {
                        if (x - xs).abs() > bd {
                            (i, (x - xs).abs())
                        } else {
                            (bi, bd)
                        }
                    });
                let mut f = vec![0.0; stop.x.len()];
                let _ = self.op.rhs(stop.t, &stop.x, &mut f);
                // The sign of X_i − X∞_i cancels between ∂/∂θ and ∂/∂τ.
                (0..m).map(|j| -(stop.s[j][i] - self.seeded[j].steady[i].eps) / f[i]).collect()
            }
            _ => vec![0.0; m],
        }
    }

    fn all(self, mut records: Vec<Snapshot>, solution: &Solution) -> Sensitivities {
        let theta: Vec<f64> = self.params.iter().map(|p| p.value(&solution.scene.physics)).collect();
        if records.is_empty() {
            // The run started at the steady state and never stepped.
            let x = solution.final_state.to_vec();
            let s = self.seeded.iter().map(|s| vec![s.inputs.mean_x.eps; x.len()]).collect();
            records.push(Snapshot { t: solution.tau_end, x, s, output: true });
        }
        let outputs: Vec<&Snapshot> = records.iter().filter(|r| r.output).collect();
        let (dz_a, dz_b, dprogress) = self.centroid_derivatives(&outputs);
        let t_progress = self.progress_times(&records, solution, &theta);
        let stop = records.last().unwrap_or_else(|| unreachable!("a record was pushed above"));
        let [final_z_a, final_z_b, final_separation] = self.final_centroids(stop, &t_progress, &theta);
        Sensitivities {
            params: self.params.clone(),
            values: theta,
            tau: Array1::from_iter(outputs.iter().map(|r| r.t)),
            dx: self.profile_derivatives(&outputs, solution.z.len()),
            dz_a,
            dz_b,
            dprogress,
            t_progress,
            final_z_a,
            final_z_b,
            final_separation,
        }
    }

    /// ∂X/∂θ_j at the outputs, one outputs × `n` cells matrix per parameter.
    fn profile_derivatives(&self, outputs: &[&Snapshot], n: usize) -> Vec<Array2<f64>> {
        (0..self.params.len())
            .map(|j| {
                let rows = outputs.iter().flat_map(|r| r.s[j].iter().copied()).collect();
                Array2::from_shape_vec((outputs.len(), n), rows)
                    .unwrap_or_else(|_| unreachable!("one row of n cells per output"))
            })
            .collect()
    }

    /// ∂z_A/∂θ, ∂z_B/∂θ and ∂p/∂θ at the outputs (outputs × parameters); ∂p/∂θ is `None`
    /// when nothing sorts.
    fn centroid_derivatives(&self, outputs: &[&Snapshot]) -> (Array2<f64>, Array2<f64>, Option<Array2<f64>>) {
        let m = self.params.len();
        let (mut dz_a, mut dz_b) = (Array2::zeros((outputs.len(), m)), Array2::zeros((outputs.len(), m)));
        let mut dprogress = Array2::zeros((outputs.len(), m));
        let mut sorts = true;
        for (k, r) in outputs.iter().enumerate() {
            for j in 0..m {
                let c = self.centroids(j, r);
                dz_a[[k, j]] = c.z_a.eps;
                dz_b[[k, j]] = c.z_b.eps;
                match self.progress(j, c.z_a) {
                    Some(p) => dprogress[[k, j]] = p.eps,
                    None => sorts = false,
                }
            }
        }
        (dz_a, dz_b, sorts.then_some(dprogress))
    }

    /// dt_p/dθ for each progress level the run reached.
    fn progress_times(&self, records: &[Snapshot], solution: &Solution, theta: &[f64]) -> Vec<ProgressSensitivity> {
        solution
            .progress
            .iter()
            .filter_map(|p| {
                let r = records.iter().find(|r| r.t == p.tau)?;
                Some(ProgressSensitivity { level: p.level, tau: Derivatives::new(p.tau, self.progress_time(r), theta) })
            })
            .collect()
    }

    /// z_A, z_B and z_A − z_B at the stop, with total derivatives: the change at a fixed
    /// time plus the rate times the stop's own move.
    fn final_centroids(&self, stop: &Snapshot, t_progress: &[ProgressSensitivity], theta: &[f64]) -> [Derivatives; 3] {
        let m = self.params.len();
        let moves = self.stop_time(stop, t_progress);
        let rates = self.rates(stop);
        let finals: Vec<Centroids<Dual64>> = (0..m).map(|j| self.centroids(j, stop)).collect();
        let total = |q: fn(&Centroids<Dual64>) -> Dual64| {
            let derivative = (0..m).map(|j| q(&finals[j]).eps + q(&rates).eps * moves[j]).collect();
            Derivatives::new(q(&rates).re, derivative, theta)
        };
        [total(|c| c.z_a), total(|c| c.z_b), total(|c| c.z_a - c.z_b)]
    }
}
