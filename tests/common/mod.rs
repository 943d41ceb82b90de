//! Scenes shared by the integration tests.

use grainsort::scene::ProfileOutput;
use grainsort::Scene;

#[allow(dead_code)] // not every test binary that shares this module uses it
/// A scene at `slope` on `cells` cells, run to `end` with log-spaced outputs.
pub fn scene(slope: f64, cells: usize, end: f64) -> Scene {
    let mut s = Scene::default();
    s.physics.slope_deg = slope;
    s.grid.cells = cells;
    s.time.end = Some(end);
    s.time.output_count = Some(40);
    s.time.spacing = grainsort::scene::Spacing::Log;
    s.output.profiles = ProfileOutput::Final;
    s
}

/// How far an output may go past ±½ before the bound projection (see
/// `Options::local_error_bound`).
#[allow(dead_code)] // not every test binary that shares this module checks bounds
pub fn bound_tolerance(scene: &Scene) -> f64 {
    scene.solver.local_error_bound(scene.grid.cells, 0.5)
}

/// The grains of docs/model.md §10's check: d = 6 and 5 mm, ρ = 2650 and 2500 kg/m³,
/// h = 55 mm (r_A/r_B = 1.2, m_A/m_B = 1.83168, h/r_AB = 10).
#[allow(dead_code)] // not every test binary that shares this module uses grains
pub fn check_grains() -> grainsort::model::Grains {
    grainsort::model::Grains {
        diameter_a: 0.006,
        diameter_b: 0.005,
        density_a: 2650.0,
        density_b: 2500.0,
        depth: 0.055,
        gravity: 9.81,
    }
}

/// A property-test runner with the fixed seed `seed` unless PROPTEST_RNG_SEED asks for
/// another, so that the counts and the run time are the same from run to run.
#[allow(dead_code)] // not every test binary that shares this module has property tests
pub fn runner(cases: u32, seed: u64) -> proptest::test_runner::TestRunner {
    use proptest::test_runner::{Config, RngSeed, TestRunner};
    let mut config = Config::with_cases(cases);
    config.failure_persistence = None;
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        config.rng_seed = RngSeed::Fixed(seed);
    }
    TestRunner::new(config)
}
