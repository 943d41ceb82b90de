//! A scene validated and resolved once into what a run takes: nothing downstream reads the
//! scene again.

use super::events::{watched, Watched};
use super::layer::steady_constant;
use super::layer::Layer;
use crate::discretise::{FiniteVolume, Grid};
use crate::model::{steady_profile, Coefficients};
use crate::scene::{CellSpacing, ProfileOutput, Scene, SceneError};
use crate::solver::Options;
use crate::warning::{Allowed, MIN_INTERFACE_CELLS};
use crate::Warning;

/// What a run records, from the scene's `[output]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Requests {
    /// Which profiles to keep.
    pub profiles: ProfileOutput,
    /// Centroids and progress at every output.
    pub centroids: bool,
    /// The transport at every output, and the distance integrated along the run.
    pub transport: bool,
}

/// A scene validated, with every default that depends on other fields filled in, and
/// everything a run needs computed from it: coefficients, grid and operator, the discrete
/// steady state, output times, events, requests and the warnings known before the run.
pub struct Prepared {
    pub(crate) scene: Scene,
    pub(crate) coefficients: Coefficients,
    pub(crate) layer: Layer,
    pub(crate) outputs: Vec<f64>,
    pub(crate) ticks: Vec<f64>,
    pub(crate) expected_end: f64,
    pub(crate) events: Vec<Watched>,
    pub(crate) requests: Requests,
    pub(crate) options: Options,
    /// Warnings about the physics and the request, in that order.
    pub(crate) warnings: Vec<Warning>,
    /// [`Warning::UnresolvedInterface`], if the grid does not resolve the steady interface.
    pub(crate) interface_warning: Option<Warning>,
}

impl Prepared {
    /// Validates `scene` and prepares its run; the first violation is the error.
    pub fn new(scene: &Scene) -> Result<Prepared, SceneError> {
        scene.validate()?;
        let scene = scene.resolved();
        let coefficients = scene.physics.coefficients();
        let layer = Layer::new(&scene.physics, &coefficients, scene.grid()?)?;
        let t = &scene.time;
        let events = watched(&layer, t.stop_at_progress, t.stop_at_steady);
        let outputs = scene.output_times();
        let expected_end = scene.expected_end();
        let o = &scene.output;
        let requests = Requests { profiles: o.profiles, centroids: o.centroids, transport: o.transport };
        let mut warnings = scene.physics.warnings(&coefficients);
        if !layer.sorts() && t.stop_at_progress.is_some() {
            warnings.push(Warning::StopAtProgressIgnored);
        }
        if scene.grid.spacing == CellSpacing::Clustered && matches!(scene.interface(), Ok(None)) {
            warnings.push(Warning::ClusteredWithoutInterface);
        }
        if o.profiles == ProfileOutput::Final && !o.centroids {
            warnings.push(Warning::OnlyFinalProfile);
        }
        let cells = layer.interface_cells();
        let interface_warning = (layer.saturated() && cells < MIN_INTERFACE_CELLS)
            .then(|| unresolved_interface(&scene, &coefficients, cells));
        Ok(Prepared {
            ticks: ticks(&outputs, expected_end),
            outputs,
            expected_end,
            events,
            requests,
            options: scene.solver,
            warnings,
            interface_warning,
            coefficients,
            layer,
            scene,
        })
    }

    /// The resolved scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Its coefficients.
    pub fn coefficients(&self) -> &Coefficients {
        &self.coefficients
    }

    /// The finite-volume grid.
    pub fn grid(&self) -> &Grid {
        self.layer.op.grid()
    }

    /// The output times, τ = 0 first and the horizon last.
    pub fn output_times(&self) -> &[f64] {
        &self.outputs
    }

    /// When the run is expected to end, for progress bars: `time.end`, or about when it reaches
    /// the steady state.
    pub fn expected_end(&self) -> f64 {
        self.expected_end
    }
}

/// Times at which only [`crate::solver::Observer::advanced`] is called, for progress reporting:
/// 99 log-spaced from the first output time, so that CVODE's initial step (estimated from the
/// first tout) is the same with and without them.
fn ticks(outputs: &[f64], end: f64) -> Vec<f64> {
    let first = outputs.iter().copied().find(|&t| t > 0.0).unwrap_or(end);
    let ratio = end / first;
    let tick = |k: usize| match ratio.is_finite() {
        true => first * ratio.powf(k as f64 / 100.0),
        // In logarithms when end/first overflows (τ_end > 10¹⁶⁸ with first outputs near MIN_TIME).
        false => (first.ln() + (end.ln() - first.ln()) * k as f64 / 100.0).exp(),
    };
    (1..100).map(tick).collect()
}

/// |X∞| below this is the sorted interface (0.05 < X∞ + ½ < 0.95), whose cells
/// [`super::Solution::interface_cells`] counts.
pub(crate) const INTERFACE_X: f64 = 0.45;

/// The cells of a profile across the interface.
pub(crate) fn across_interface(x: &[f64]) -> usize {
    x.iter().filter(|x| x.abs() < INTERFACE_X).count()
}

/// The cells of `scene`'s grid across the interface of its discrete steady state.
fn interface_cells(scene: &Scene, co: &Coefficients) -> Result<usize, SceneError> {
    let op = FiniteVolume::new(&scene.physics, co, scene.grid()?);
    let c = steady_constant(&op, co.k, scene.physics.mean_x)?;
    Ok(across_interface(&steady_profile(c, co.k, op.grid().centres())))
}

/// [`Warning::UnresolvedInterface`] for a resolved `scene` whose grid has `cells` across the
/// interface, with the grids that resolve it. The interface is where |X∞| < 0.45: with
/// X∞ = ½ tanh(C + (K/2) ln(1 − z)), between 1 − exp(2(±atanh 0.9 − C)/K), about
/// 5.9 (1 − z*)/|K| wide. The uniform grid puts [`MIN_INTERFACE_CELLS`] + 1 cells across that
/// width (one for the discrete C, which shifts the interface by a fraction of a cell); the
/// clustered one (at the default cluster width, the scene's fraction) is the smallest whose
/// discrete steady state has [`MIN_INTERFACE_CELLS`] across, found by counting them.
fn unresolved_interface(scene: &Scene, co: &Coefficients, cells: usize) -> Warning {
    let [zb, zt] = scene.domain();
    let physics = &scene.physics;
    let width = crate::model::continuous_constant(physics.conserved_weight(co), co.k, physics.mean_x, [zb, zt]).map_or(
        0.0,
        |c| {
            let edge = |x: f64| (1.0 - (2.0 * (x - c) / co.k).exp()).clamp(zb, zt);
            let a = (2.0 * INTERFACE_X).atanh();
            (edge(a) - edge(-a)).abs()
        },
    );
    let uniform = ((MIN_INTERFACE_CELLS + 1) as f64 * (zt - zb) / width).ceil();
    // `as` saturates: an interface too thin for doubles asks for usize::MAX cells.
    let uniform = uniform.max(2.0) as usize;
    let with = |cells: usize, spacing: CellSpacing| {
        let mut s = scene.clone();
        (s.grid.cells, s.grid.spacing, s.grid.cluster_width) = (cells, spacing, None);
        s
    };
    let uniform_allowed = if uniform > crate::scene::MAX_CELLS {
        Allowed::TooManyCells
    } else {
        let mut s = with(uniform, CellSpacing::Uniform);
        match s.validate() {
            Ok(()) => Allowed::Yes,
            Err(_) => {
                s.output.profiles = ProfileOutput::Final;
                if s.validate().is_ok() {
                    Allowed::WithFinalProfile
                } else {
                    Allowed::No
                }
            }
        }
    };
    let resolves = |n: usize| {
        let s = with(n, CellSpacing::Clustered);
        s.validate().is_ok() && interface_cells(&s, co).is_ok_and(|c| c >= MIN_INTERFACE_CELLS)
    };
    // Doubling to a grid that resolves it, then bisecting down to the fewest cells that do.
    let mut hi = 2 * MIN_INTERFACE_CELLS;
    while hi <= crate::scene::MAX_CELLS / 2 && !resolves(hi) {
        hi *= 2;
    }
    let clustered = resolves(hi).then(|| {
        let mut lo = hi / 2;
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if resolves(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    });
    Warning::UnresolvedInterface { cells, width, uniform, uniform_allowed, clustered }
}
