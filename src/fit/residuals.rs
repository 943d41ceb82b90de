//! The model at the data: the values m_i and the Jacobian ∂m_i/∂θ_j at every datum, from one
//! run with forward sensitivities on the data's times ([`mod@crate::fit`], "Method").

use super::data::{DataSet, Measurements, TimeUnit};
use super::FitProblem;
use crate::model::{centroids, concentrations};
use crate::run::{Context, Prepared};
use crate::scene::{Scene, SceneError, MAX_OUTPUTS, MAX_PROFILE_VALUES};
use crate::sensitivity::{self, Parameter, Sensitivities};
use crate::solver::System as _;
use crate::{simulate, Error, ProfileOutput, Solution};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
use std::collections::HashSet;
use std::sync::atomic::AtomicBool;

/// Output times the fitted model is drawn at, besides the data's.
const DRAWN_OUTPUTS: usize = 200;

/// The quantity a datum measures.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    /// c_A at a height.
    Ca(f64),
    /// c_B at a height.
    Cb(f64),
    /// z_A.
    Za,
    /// z_B.
    Zb,
}

/// One data value to fit.
#[derive(Debug, Clone, Copy)]
pub(super) struct Observation {
    /// Its data set.
    pub(super) set: usize,
    /// Its time, in `unit`.
    time: f64,
    unit: TimeUnit,
    quantity: Quantity,
    pub(super) value: f64,
    /// Given σ, or `None` for the data set's estimated noise.
    pub(super) sigma: Option<f64>,
}

/// The data values of all data sets, in order.
pub(super) fn observations(data: &[DataSet]) -> Vec<Observation> {
    let mut out = Vec::new();
    for (set, d) in data.iter().enumerate() {
        let unit = d.time_unit;
        match &d.measurements {
            Measurements::Profiles(points) => {
                for p in points {
                    let obs =
                        |quantity, value| Observation { set, time: p.time, unit, quantity, value, sigma: p.sigma };
                    out.push(obs(Quantity::Ca(p.z), p.c_a));
                    if let Some(c_b) = p.c_b {
                        out.push(obs(Quantity::Cb(p.z), c_b));
                    }
                }
            }
            Measurements::Centroids(points) => {
                for p in points {
                    let obs =
                        |quantity, value| Observation { set, time: p.time, unit, quantity, value, sigma: p.sigma };
                    out.push(obs(Quantity::Za, p.z_a));
                    out.push(obs(Quantity::Zb, p.z_b));
                }
            }
        }
    }
    out
}

/// The data's times as τ with the parameters of `scene`, and their derivatives ∂τ_i/∂θ_j
/// along `free` (nonzero for times in seconds and a parameter that moves √(r_AB/g)).
fn data_times(scene: &Scene, obs: &[Observation], free: &[Parameter]) -> (Vec<f64>, DMatrix<f64>) {
    let physics = &scene.physics;
    let tau: Vec<f64> = obs.iter().map(|o| o.unit.tau(o.time, physics)).collect();
    // d ln √(r_AB/g)/dθ_j; τ = t/√(r_AB/g) has −τ times it.
    let dlog: Vec<f64> = free.iter().map(|p| p.time_scale(physics).map_or(0.0, |s| s.eps / s.re)).collect();
    let dtau = DMatrix::from_fn(obs.len(), free.len(), |i, j| match obs[i].unit {
        TimeUnit::Tau => 0.0,
        TimeUnit::Seconds => -tau[i] * dlog[j],
    });
    (tau, dtau)
}

/// The scene the model runs: the data's times `tau` as outputs, no early stop, every profile
/// kept. Data at τ = 0 alone need no evolution: such a run ends at the evolution time.
fn model_scene(scene: &Scene, tau: &[f64], extra_outputs: usize) -> Scene {
    let mut s = scene.clone();
    let last = tau.iter().copied().fold(0.0, f64::max);
    let until = if last > 0.0 { last } else { scene.evolution_time().min(scene.horizon()) };
    s.time.end = Some(until);
    let end = s.horizon();
    let mut times: Vec<f64> = tau.iter().copied().filter(|&t| t > 0.0 && t < end).collect();
    times.extend((1..extra_outputs).map(|k| end * k as f64 / extra_outputs as f64));
    times.sort_by(f64::total_cmp);
    times.dedup();
    s.run_until(until, times);
    s.output.profiles = ProfileOutput::All;
    s.output.plots = false;
    s
}

/// How many output times the fitted model is drawn at besides the data's: [`DRAWN_OUTPUTS`],
/// or fewer where the data's times leave less room in the profiles a run holds.
fn drawn_outputs(scene: &Scene, tau: &[f64]) -> usize {
    let distinct: HashSet<u64> = tau.iter().filter(|&&t| t > 0.0).map(|t| t.to_bits()).collect();
    let room = (MAX_PROFILE_VALUES / scene.grid.cells.max(1)).min(MAX_OUTPUTS).saturating_sub(distinct.len() + 2);
    DRAWN_OUTPUTS.min(room)
}

/// The row of `times` at `tau`: outputs are reported at their requested times exactly.
fn row_at(times: &[f64], tau: f64) -> Option<usize> {
    let k = times.partition_point(|&t| t < tau);
    (times.get(k) == Some(&tau)).then_some(k)
}

/// The two cells whose centres bracket `z`, and the weight of the upper one: piecewise-linear
/// between centres, the outermost cell's value beyond them.
pub(crate) fn bracket(centres: &[f64], z: f64) -> (usize, usize, f64) {
    let n = centres.len();
    let k = centres.partition_point(|&c| c <= z);
    match k {
        0 => (0, 0, 0.0),
        _ if k == n => (n - 1, n - 1, 0.0),
        _ => (k - 1, k, (z - centres[k - 1]) / (centres[k] - centres[k - 1])),
    }
}

/// Where a datum is read: its row `i` among the observations, the output `k` of the solution
/// and the row `ks` of the sensitivities at its time.
#[derive(Clone, Copy)]
struct Datum {
    i: usize,
    k: usize,
    ks: usize,
}

/// One run with sensitivities, read at the data.
struct Reader<'a> {
    prepared: &'a Prepared,
    sol: &'a Solution,
    sens: &'a Sensitivities,
    z: &'a [f64],
    widths: &'a [f64],
    sens_times: &'a [f64],
    sol_times: &'a [f64],
    /// Per parameter, the mixture concentration of each cell and r_A/r_B with their derivatives.
    seeded: Vec<(Vec<Dual64>, Dual64)>,
    /// The same without derivatives, for the rates dX/dτ = f(X) where a datum's time moves.
    conc: Vec<Dual64>,
    ratio: Dual64,
}

impl<'a> Reader<'a> {
    fn new(prepared: &'a Prepared, sol: &'a Solution, sens: &'a Sensitivities) -> Option<Reader<'a>> {
        let physics = &sol.scene.physics;
        let z = sol.z.as_slice()?;
        let seeded = sens
            .params
            .iter()
            .map(|p| {
                let inputs = p.seeded(physics);
                let c = physics.coefficients_of(&inputs).c;
                (z.iter().map(|&z| physics.concentration(c, z)).collect(), inputs.size_ratio)
            })
            .collect();
        Some(Reader {
            prepared,
            sol,
            sens,
            z,
            widths: sol.widths.as_slice()?,
            sens_times: sens.tau.as_slice()?,
            sol_times: sol.tau.as_slice()?,
            seeded,
            conc: sol.concentration.iter().map(|&c| Dual64::from(c)).collect(),
            ratio: Dual64::from(physics.size_ratio),
        })
    }

    /// X at output `k` with its rate dX/dτ = f(X) as the derivative.
    fn rate(&self, k: usize) -> Option<Vec<Dual64>> {
        let x = self.sol.x.row(k).to_vec();
        let mut f = vec![0.0; x.len()];
        self.prepared.layer.op.rhs(self.sol_times[k], &x, &mut f).ok()?;
        Some(x.iter().zip(&f).map(|(&x, &f)| Dual64::new(x, f)).collect())
    }

    /// c_A (`a`) or c_B at `height` at the datum `at`, its derivatives written into its row of
    /// `jac`, and its rate dm/dτ from `rated` (X with dX/dτ), where given.
    fn profile(
        &self,
        a: bool,
        height: f64,
        at: Datum,
        rated: Option<&[Dual64]>,
        jac: &mut DMatrix<f64>,
    ) -> (f64, Option<f64>) {
        let (lo, hi, w) = bracket(self.z, height);
        let pick = |(ca, cb): (Dual64, Dual64)| if a { ca } else { cb };
        let mut value = 0.0;
        for (j, (conc, ratio)) in self.seeded.iter().enumerate() {
            let cell = |c: usize| {
                let x = Dual64::new(self.sol.x[[at.k, c]], self.sens.dx[j][[at.ks, c]]);
                pick(concentrations(x, conc[c], *ratio))
            };
            let v = cell(lo) * (1.0 - w) + cell(hi) * w;
            value = v.re;
            jac[(at.i, j)] = v.eps;
        }
        let mdot = rated.map(|x| {
            let cell = |c: usize| pick(concentrations(x[c], self.conc[c], self.ratio)).eps;
            cell(lo) * (1.0 - w) + cell(hi) * w
        });
        (value, mdot)
    }

    /// z_A (`za`) or z_B at the datum `at`, as [`Reader::profile`].
    fn centroid(
        &self,
        za: bool,
        at: Datum,
        rated: Option<&[Dual64]>,
        jac: &mut DMatrix<f64>,
    ) -> Option<(f64, Option<f64>)> {
        let c = self.sol.centroids.get(at.k)?;
        let (v, d) = if za { (c.z_a, &self.sens.dz_a) } else { (c.z_b, &self.sens.dz_b) };
        for j in 0..self.seeded.len() {
            jac[(at.i, j)] = d[[at.ks, j]];
        }
        let mdot = rated.map(|x| {
            let c = centroids(x, self.z, self.widths, &self.conc, self.ratio);
            if za {
                c.z_a.eps
            } else {
                c.z_b.eps
            }
        });
        Some((v, mdot))
    }
}

/// The model values m_i and ∂m_i/∂θ_j at the observations, at times `tau` moving with θ as
/// `dtau`, from a run with sensitivities.
fn model_at(
    prepared: &Prepared,
    sol: &Solution,
    sens: &Sensitivities,
    obs: &[Observation],
    tau: &[f64],
    dtau: &DMatrix<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let m = sens.params.len();
    let reader = Reader::new(prepared, sol, sens)?;
    let moves = dtau.iter().any(|&d| d != 0.0);
    let mut values = DVector::zeros(obs.len());
    let mut jac = DMatrix::zeros(obs.len(), m);
    for (i, o) in obs.iter().enumerate() {
        let at = Datum { i, ks: row_at(reader.sens_times, tau[i])?, k: row_at(reader.sol_times, tau[i])? };
        let rated = if moves && dtau.row(i).iter().any(|&d| d != 0.0) { Some(reader.rate(at.k)?) } else { None };
        let rated = rated.as_deref();
        // dm/dτ at the datum, where its time moves.
        let (value, mdot) = match o.quantity {
            Quantity::Ca(height) => reader.profile(true, height, at, rated, &mut jac),
            Quantity::Cb(height) => reader.profile(false, height, at, rated, &mut jac),
            Quantity::Za => reader.centroid(true, at, rated, &mut jac)?,
            Quantity::Zb => reader.centroid(false, at, rated, &mut jac)?,
        };
        values[i] = value;
        if let Some(mdot) = mdot {
            for j in 0..m {
                jac[(i, j)] += mdot * dtau[(i, j)];
            }
        }
    }
    Some((values, jac))
}

/// One evaluation of the model: its values m, the unweighted residuals y − m and the
/// Jacobian ∂m/∂θ over every free parameter.
pub(super) struct Evaluation {
    pub(super) values: DVector<f64>,
    pub(super) residuals: DVector<f64>,
    pub(super) jacobian: DMatrix<f64>,
}

impl Evaluation {
    /// The weighted residuals (y − m)/σ and Jacobian (∂m/∂θ)/σ, in the columns `columns`.
    pub(super) fn weighted(&self, sigma: &[f64], columns: &[usize]) -> (DVector<f64>, DMatrix<f64>) {
        let r = DVector::from_fn(sigma.len(), |i, _| self.residuals[i] / sigma[i]);
        let j = DMatrix::from_fn(sigma.len(), columns.len(), |i, c| self.jacobian[(i, columns[c])] / sigma[i]);
        (r, j)
    }
}

/// The scene of `problem` with its free parameters at `theta`.
fn scene_at(problem: &FitProblem, theta: &[f64]) -> Scene {
    let mut scene = problem.scene.clone();
    for (p, &v) in problem.free.iter().zip(theta) {
        p.set(&mut scene.physics, v);
    }
    scene
}

/// The model at the observations `obs` (values `y`) with the free parameters at `theta`: one
/// run with sensitivities, on the data's times converted with these parameters, stopped by
/// `interrupt`.
pub(super) fn evaluate(
    problem: &FitProblem,
    obs: &[Observation],
    y: &DVector<f64>,
    theta: &[f64],
    interrupt: Option<&AtomicBool>,
) -> Result<Evaluation, Error> {
    let scene = scene_at(problem, theta);
    let (tau, dtau) = data_times(&scene, obs, &problem.free);
    let prepared = Prepared::new(&model_scene(&scene, &tau, 0))?;
    let context = Context { observer: &mut (), interrupt };
    let (solution, failure, sens) = sensitivity::integrate(&prepared, &problem.free, context);
    let sens = match (failure, sens) {
        (Some(f), _) => return Err(f.into()),
        (None, sens) => sens.ok_or_else(|| SceneError::not_computable("the sensitivities".into(), "the scene"))?,
    };
    let (values, jacobian) = model_at(&prepared, &solution, &sens, obs, &tau, &dtau).ok_or_else(|| {
        Error::Scene(SceneError::not_computable("the model at the data's times".into(), "time.end and the data's tau"))
    })?;
    Ok(Evaluation { residuals: y - &values, values, jacobian })
}

/// The scene of `problem` with its free parameters at `theta`, and the model there drawn
/// against the data: on the scene's horizon cut to the last datum, with outputs at the data's
/// times and up to [`DRAWN_OUTPUTS`] evenly spaced ones.
pub(super) fn fitted_model(
    problem: &FitProblem,
    obs: &[Observation],
    theta: &[f64],
) -> Result<(Scene, Solution), Error> {
    let scene = scene_at(problem, theta);
    let (tau, _) = data_times(&scene, obs, &problem.free);
    let model = simulate(&model_scene(&scene, &tau, drawn_outputs(&scene, &tau)))?;
    Ok((scene, model))
}

#[cfg(test)]
mod tests {
    use super::super::data::{check_data, CentroidPoint, ProfilePoint};
    use super::*;

    /// The grains of docs/model.md §10's check, 30 cells at 25°, tight tolerances.
    fn grains_scene() -> Scene {
        let mut s = Scene::default();
        s.physics.grains = Some(crate::model::tests::check_grains());
        s.grid.cells = 30;
        s.time.end = Some(3000.0);
        s.solver.rtol = 1e-10;
        s.solver.atol = 1e-13;
        s
    }

    /// Profile and centroid data at 2, 5, 10 and 20 s (τ ≈ 84 … 845 at the scene's grains).
    fn seconds_data(unit: TimeUnit, scale: f64) -> Vec<DataSet> {
        let times = [2.0, 5.0, 10.0, 20.0].map(|t: f64| t / scale);
        let profiles = times
            .iter()
            .flat_map(|&time| {
                [0.2, 0.5, 0.85].map(|z| ProfilePoint { time, z, c_a: 0.25, c_b: Some(0.25), sigma: Some(0.01) })
            })
            .collect();
        let centroids =
            times.iter().map(|&time| CentroidPoint { time, z_a: 0.6, z_b: 0.4, sigma: Some(0.002) }).collect();
        vec![
            DataSet { name: "p".into(), time_unit: unit, measurements: Measurements::Profiles(profiles) },
            DataSet { name: "c".into(), time_unit: unit, measurements: Measurements::Centroids(centroids) },
        ]
    }

    /// Data in seconds with free diameters: the Jacobian, with the data's moving times, is the
    /// central difference of whole runs, whose data times are converted at each θ. The same data
    /// in τ, fixed at the start's conversion (as if converted once, not at every evaluation),
    /// have a Jacobian that misses ṁ·∂τ/∂θ by far more than that agreement.
    #[test]
    fn the_jacobian_of_data_in_seconds_is_the_central_difference_of_whole_runs() {
        let scene = grains_scene();
        let free = vec![Parameter::DiameterA, Parameter::DiameterB, Parameter::Alpha];
        let problem = FitProblem { scene: scene.clone(), data: seconds_data(TimeUnit::Seconds, 1.0), free };
        check_data(&problem.data, &problem.scene).unwrap();
        let obs = observations(&problem.data);
        let y = DVector::from_iterator(obs.len(), obs.iter().map(|o| o.value));
        let theta: Vec<f64> = problem.free.iter().map(|p| p.value(&scene.physics)).collect();
        let e = evaluate(&problem, &obs, &y, &theta, None).unwrap();
        let mut worst: f64 = 0.0;
        for j in 0..theta.len() {
            let h = 1e-5 * theta[j];
            let at = |d: f64| {
                let mut t = theta.clone();
                t[j] += d;
                evaluate(&problem, &obs, &y, &t, None).unwrap().values
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let column = e.jacobian.column(j);
            let scale = column.amax();
            assert!(scale > 0.0);
            worst = worst.max((column - &fd).amax() / scale);
        }
        eprintln!("Jacobian against central differences: largest difference {worst:.2e} of a column's largest entry");
        assert!(worst < 1e-5, "Jacobian against central differences: {worst:e}");
        // In τ at the start's conversion, the times stand still.
        let scale = scene.physics.grains.unwrap().time_scale();
        let fixed = FitProblem { data: seconds_data(TimeUnit::Tau, scale), ..problem.clone() };
        let e_fixed = evaluate(&fixed, &observations(&fixed.data), &y, &theta, None).unwrap();
        assert_eq!(e_fixed.values, e.values, "the same model values at the start");
        let missing =
            (0..2).map(|j| (e.jacobian.column(j) - e_fixed.jacobian.column(j)).amax() / e.jacobian.column(j).amax());
        for (j, m) in missing.enumerate() {
            eprintln!("column {j}: the moving times' term is {m:.2e} of its largest entry");
            assert!(m > 1e-2, "the moving times' share of column {j}: {m:e}");
        }
        // α does not move the time scale: its column is the same.
        assert_eq!(e.jacobian.column(2), e_fixed.jacobian.column(2));
    }

    #[test]
    fn bracket_is_linear_between_centres_and_flat_beyond() {
        let c = [0.1, 0.3, 0.5];
        assert_eq!(bracket(&c, 0.0), (0, 0, 0.0));
        assert_eq!(bracket(&c, 0.6), (2, 2, 0.0));
        let (lo, hi, w) = bracket(&c, 0.35);
        assert_eq!((lo, hi), (1, 2));
        assert!((w - 0.25).abs() < 1e-12);
        assert_eq!(bracket(&c, 0.3), (1, 2, 0.0));
    }
}
