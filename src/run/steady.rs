//! The closed-form steady state of a scene on its grid, without time integration
//! (docs/model.md §5; the formulas are in [`crate::model`]).

use crate::model::{centroids, concentrations, continuous_constant, interface_height, steady_profile};
use crate::model::{Centroids, Coefficients};
use crate::scene::{Scene, SceneError};
use crate::Warning;
use ndarray::Array1;
use serde::Serialize;

/// The closed-form steady state of a scene, without time integration.
#[derive(Debug, Clone, Serialize)]
pub struct SteadyState {
    /// The resolved scene.
    pub scene: Scene,
    /// Its coefficients.
    pub coefficients: Coefficients,
    /// The constant C of X∞ = ½ tanh(C + (K/2) ln(1 − z)), from the continuous integral.
    pub constant: f64,
    /// Interface height z*, where X∞ = 0, if it lies in the domain.
    pub interface: Option<f64>,
    /// Cell centres of the scene's grid.
    pub z: Array1<f64>,
    /// X∞ at `z`.
    pub x: Array1<f64>,
    /// c_A at `z`.
    pub c_a: Array1<f64>,
    /// c_B at `z`.
    pub c_b: Array1<f64>,
    /// Centroids of the steady profile.
    pub centroids: Centroids,
    /// Physics warnings.
    pub warnings: Vec<Warning>,
}

/// X∞ of docs/model.md §5 on the scene's grid, with C from the continuous conservation integral.
pub fn steady_state(scene: &Scene) -> Result<SteadyState, SceneError> {
    scene.validate_for(crate::scene::Scope::Steady)?;
    let scene = scene.resolved();
    let physics = &scene.physics;
    let co = physics.coefficients();
    let domain = physics.domain();
    let constant = continuous_constant(physics.conserved_weight(&co), co.k, physics.mean_x, domain)
        .map_err(|e| SceneError::not_computable(e.to_string(), "the fields of K"))?;
    let interface = interface_height(constant, co.k, domain);
    let grid = scene.grid()?;
    let z = grid.centres();
    let x = steady_profile(constant, co.k, z);
    let conc: Vec<f64> = z.iter().map(|&z| physics.concentration(co.c, z)).collect();
    let (c_a, c_b): (Vec<f64>, Vec<f64>) =
        x.iter().zip(&conc).map(|(&x, &c)| concentrations(x, c, physics.size_ratio)).unzip();
    let cen = centroids(&x, z, grid.widths(), &conc, physics.size_ratio);
    let figures = [constant, cen.z_a, cen.z_b].into_iter().chain(x.iter().chain(&c_a).chain(&c_b).copied());
    if let Some(v) = figures.chain(interface).find(|v| !v.is_finite()) {
        return Err(SceneError::not_computable(format!("the steady state holds {v}"), "the physics and the grid"));
    }
    Ok(SteadyState {
        centroids: cen,
        warnings: physics.warnings(&co),
        coefficients: co,
        constant,
        interface,
        z: Array1::from(z.to_vec()),
        x: Array1::from(x),
        c_a: Array1::from(c_a),
        c_b: Array1::from(c_b),
        scene,
    })
}
