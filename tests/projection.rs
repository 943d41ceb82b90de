//! The bound projection after each BDF step (`FiniteVolume::project_bounds`) keeps its
//! correction at the sorting front. Spread over the layer, as it once was, the clipped mass
//! of every projected step landed in the far pure region and moved z_A: on this scene at
//! rtol 1e-2 the trajectory of z_A was 1.3e-3 off, against 4e-6 now.

mod common;

use grainsort::model::Model;
use grainsort::{simulate, Solution};

fn run(rtol: f64) -> Solution {
    let mut s = common::scene(15.0, 200, 1e4);
    s.physics.model = Model::Wet;
    (s.solver.rtol, s.solver.atol) = (rtol, 1e-3 * rtol);
    simulate(&s).unwrap()
}

#[test]
fn a_loose_run_follows_z_a_at_the_front() {
    let (loose, reference) = (run(1e-2), run(1e-11));
    assert_eq!(loose.centroids.len(), reference.centroids.len());
    let error = loose.centroids.iter().zip(&reference.centroids).fold(0.0f64, |m, (a, b)| {
        assert_eq!(a.tau, b.tau);
        m.max((a.z_a - b.z_a).abs())
    });
    // Bounds were projected: the run did overshoot.
    assert!(loose.x_max > 0.5 || loose.x_min < -0.5, "[{}, {}]", loose.x_min, loose.x_max);
    println!("z_A trajectory error at rtol 1e-2: {error:.2e}, {} steps", loose.stats.steps);
    assert!(error < 3e-5, "{error:e}");
    assert!(loose.conservation_error < 1e-13, "{:e}", loose.conservation_error);
}
