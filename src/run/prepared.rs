//! A scene validated and resolved once into what a run takes: nothing downstream reads the
//! scene again.

use super::events::{watched, Watched};
use super::layer::Layer;
use crate::discretise::Grid;
use crate::model::Coefficients;
use crate::scene::{CellSpacing, ProfileOutput, Scene, SceneError};
use crate::solver::Options;
use crate::warning::MIN_INTERFACE_CELLS;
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
            .then_some(Warning::UnresolvedInterface { cells, grid_cells: scene.grid.cells });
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
