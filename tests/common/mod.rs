//! Scenes shared by the integration tests.

use grainsort::scene::ProfileOutput;
use grainsort::Scene;

/// A scene at `slope` on `cells` cells, run to `end` with log-spaced outputs.
pub fn scene(slope: f64, cells: usize, end: f64) -> Scene {
    let mut s = Scene { slope_deg: slope, ..Scene::default() };
    s.grid.cells = cells;
    s.time.end = end;
    s.time.output_count = Some(40);
    s.time.spacing = grainsort::scene::Spacing::Log;
    s.output.profiles = ProfileOutput::Final;
    s
}
