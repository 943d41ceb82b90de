//! The check of `grainsort::verify`'s error estimates against converged runs, shared by
//! tests/verify.rs and examples/verify_bracket.rs (which prints the table of docs/stability.md).
//!
//! The converged run is written here rather than taken from `verify::comparison_scene`, so
//! that the check does not share the code it checks: 16N cells, rtol 1e-11 (atol scaled
//! alike), ending at the base's τ_end with its output times and no stop.

#![allow(dead_code)] // each binary that includes this uses part of it

use grainsort::scene::{CellSpacing, ProfileOutput};
use grainsort::{simulate, Model, Run, Scene, Solution};

/// Cells of the converged run, as a multiple of the base's.
pub const REFERENCE_REFINEMENT: usize = 16;

/// rtol of the converged run.
pub const REFERENCE_RTOL: f64 = 1e-11;

/// One row of the table: a quantity's estimated error against its true error.
pub struct Row {
    pub scene: String,
    pub quantity: String,
    pub estimated: f64,
    pub spatial: f64,
    pub temporal: f64,
    pub true_error: f64,
}

impl Row {
    /// estimated / true.
    pub fn ratio(&self) -> f64 {
        self.estimated / self.true_error
    }
}

/// A scene of the check: the default physics at `slope`, `model`, `cells`, `spacing`, run to
/// the steady state (the default horizon).
pub fn scene(model: Model, slope: f64, cells: usize, spacing: CellSpacing) -> Scene {
    let mut s = Scene::default();
    s.physics.model = model;
    s.physics.slope_deg = slope;
    s.grid.cells = cells;
    s.grid.spacing = spacing;
    s.output.profiles = ProfileOutput::Final;
    s
}

/// A scene's name in the table.
pub fn name(s: &Scene) -> String {
    let model = match s.physics.model {
        Model::Dry => "dry",
        Model::Wet => "wet",
    };
    let spacing = match s.grid.spacing {
        CellSpacing::Uniform => "uniform",
        CellSpacing::Clustered => "clustered",
    };
    format!("{model} {}° N={} {spacing} rtol {:e}", s.physics.slope_deg, s.grid.cells, s.solver.rtol)
}

/// The converged run for `base`.
fn reference(base: &Solution) -> Solution {
    let mut s = base.scene.clone();
    s.grid.cells *= REFERENCE_REFINEMENT;
    let scale = REFERENCE_RTOL / s.solver.rtol;
    s.solver.rtol = REFERENCE_RTOL;
    s.solver.atol *= scale;
    let end = base.tau_end;
    s.time.outputs = Some(base.scene.output_times().into_iter().filter(|&t| t > 0.0 && t < end).collect());
    s.time.output_count = None;
    s.time.end = Some(end);
    s.time.stop_at_steady = None;
    s.time.stop_at_progress = None;
    s.output.profiles = ProfileOutput::Final;
    s.output.centroids = true;
    simulate(&s).expect("the converged run completes")
}

/// Centroids of the final state of a run.
fn final_centroids(s: &Solution) -> (f64, f64) {
    let c = grainsort::model::centroids(
        s.final_state.as_slice().unwrap(),
        s.z.as_slice().unwrap(),
        s.widths.as_slice().unwrap(),
        s.concentration.as_slice().unwrap(),
        s.scene.physics.size_ratio,
    );
    (c.z_a, c.z_b)
}

/// The reference profile at the base's centres, by cubic Lagrange interpolation through the
/// four nearest reference centres in u = −ln(1 − z): the cell values are point values at the
/// centres, and in z the profile has the logarithmic singularity of the top wall, where even
/// 16N's linear interpolation error would be as large as the base's own error.
fn at_centres(reference: &Solution, z: &[f64]) -> Vec<f64> {
    let u = |z: f64| -(1.0 - z).ln();
    let ur: Vec<f64> = reference.z.iter().map(|&z| u(z)).collect();
    let x = &reference.final_state;
    z.iter()
        .map(|&z| {
            let z = u(z);
            let k = ur.partition_point(|&c| c <= z).clamp(2, ur.len() - 2);
            let mut value = 0.0;
            for i in k - 2..k + 2 {
                let mut weight = 1.0;
                for j in (k - 2..k + 2).filter(|&j| j != i) {
                    weight *= (z - ur[j]) / (ur[i] - ur[j]);
                }
                value += weight * x[i];
            }
            value
        })
        .collect()
}

/// The rows of one scene: every t_p, z_A, z_B and the final profile.
pub fn check(scene: &Scene) -> Vec<Row> {
    let v = Run::new(scene).verify().execute().expect("the scene is valid");
    let est = v.estimate.clone().expect("a verified run").expect("the base and its comparison runs complete");
    let (base, est) = (&v.solution, &est);
    let r = reference(base);
    let name = name(scene);
    let mut rows = Vec::new();
    let mut row = |quantity: String, e: &grainsort::verify::ErrorParts, true_error: f64| {
        rows.push(Row {
            scene: name.clone(),
            quantity,
            estimated: e.total.abs(),
            spatial: e.spatial,
            temporal: e.temporal,
            true_error,
        })
    };
    for p in &base.progress {
        let key = p.level.to_string();
        let e = est.time_to_progress(p.level).expect("every level the base reached is estimated");
        let t_ref = r.time_to_progress(p.level).expect("the converged run reaches every level the base reached");
        row(format!("t_{key}"), e, (p.tau - t_ref).abs());
    }
    let (za, zb) = final_centroids(base);
    let (za_ref, zb_ref) = final_centroids(&r);
    row("z_a".into(), &est.z_a, (za - za_ref).abs());
    row("z_b".into(), &est.z_b, (zb - zb_ref).abs());
    let xr = at_centres(&r, base.z.as_slice().unwrap());
    let dx = base.final_state.iter().zip(&xr).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    row("profile".into(), &est.profile, dx);
    rows
}

/// The scenes of the table in docs/stability.md: slopes 15°–30°, both models, both spacings.
pub fn scenes() -> Vec<Scene> {
    use CellSpacing::{Clustered, Uniform};
    vec![
        // Its interface spans 2 cells (Warning::UnresolvedInterface): see docs/stability.md.
        scene(Model::Dry, 15.0, 100, Uniform),
        scene(Model::Dry, 15.0, 100, Clustered),
        scene(Model::Dry, 20.0, 200, Uniform),
        scene(Model::Dry, 25.0, 150, Clustered),
        scene(Model::Dry, 30.0, 100, Uniform),
        scene(Model::Wet, 20.0, 100, Uniform),
        scene(Model::Wet, 25.0, 200, Clustered),
        scene(Model::Wet, 30.0, 150, Uniform),
        scene(Model::Dry, 20.0, 120, Clustered),
        // Loose tolerances, where the temporal part matters.
        loose(scene(Model::Dry, 25.0, 200, Uniform)),
        loose(scene(Model::Wet, 20.0, 150, Clustered)),
        // The scenes of docs/benchmarks/verify.md.
        scene(Model::Dry, 20.0, 1000, Uniform),
        scene(Model::Dry, 15.0, 400, Clustered),
    ]
}

/// The scene at rtol 1e-3, atol 1e-6.
pub fn loose(mut s: Scene) -> Scene {
    s.solver.rtol = 1e-3;
    s.solver.atol = 1e-6;
    s
}
