//! A crate that depends on grainsort with `default-features = false`: it runs a scene, reads
//! t_0.99 and the profiles as `grainsort::ndarray` arrays.

use grainsort::ndarray::{Array2, Axis};
use grainsort::{ProfileOutput, Run, Scene, StopReason};

fn main() -> Result<(), grainsort::Error> {
    let overrides = ["slope_deg=22".to_string(), "grid.cells=100".into(), "time.end=1e5".into()];
    let mut scene = Scene::from_toml("[time]\nstop_at_progress = 0.99", &overrides)?;
    scene.output.profiles = ProfileOutput::All;
    // A failed run would be an outcome too, its partial solution kept beside the failure.
    let outcome = Run::new(&scene).execute()?;
    let solution = outcome.into_completed()?;
    assert_eq!(solution.stop, StopReason::Progress { level: 0.99 });
    let t99 = solution.time_to_progress(0.99).expect("the run stopped at 99 %");
    let x: &Array2<f64> = &solution.x;
    let c_a_total = solution.c_a.sum_axis(Axis(1));
    println!("t_0.99 = {t99:.6e}");
    println!("profiles {} x {}", x.nrows(), x.ncols());
    println!("final X at the top cell {:.6}", x[[x.nrows() - 1, x.ncols() - 1]]);
    println!("sum c_A first {:.6} last {:.6}", c_a_total[0], c_a_total[c_a_total.len() - 1]);
    Ok(())
}
