//! Sorting times and final centroids over a slope series, from the library.
//!
//! `cargo run --release --example slope_series`

use grainsort::{simulate, steady_state, ProfileOutput, Scene};

fn main() -> Result<(), grainsort::Error> {
    println!("{:>6} {:>12} {:>12} {:>8} {:>8} {:>8}", "φ [°]", "t_0.5", "t_0.99", "steps", "z_A∞", "z_B∞");
    for slope in [30.0, 25.0, 20.0, 17.5, 15.0] {
        let mut scene = Scene::default();
        scene.physics.slope_deg = slope;
        scene.grid.cells = 400;
        scene.time.end = Some(1e8);
        scene.time.stop_at_progress = Some(0.99);
        scene.output.profiles = ProfileOutput::None;
        let solution = simulate(&scene)?;
        let steady = steady_state(&scene)?;
        let t = |p| solution.time_to_progress(p).unwrap_or(f64::NAN);
        println!(
            "{slope:>6} {:>12.4e} {:>12.4e} {:>8} {:>8.4} {:>8.4}",
            t(0.5),
            t(0.99),
            solution.stats.steps,
            steady.centroids.z_a,
            steady.centroids.z_b
        );
    }
    Ok(())
}
