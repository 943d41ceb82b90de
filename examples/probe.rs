use grainsort::*;
fn main() {
    for (phi, n, stop) in [(25.0, 200, Some(0.99)), (20.0, 400, Some(0.99)), (15.0, 1000, Some(0.99)), (25.0, 200, None), (15.0, 1000, None)] {
        let mut s = Scene { slope_deg: phi, ..Scene::default() };
        s.grid.cells = n;
        s.time.end = 1e9;
        s.time.stop_at_progress = stop;
        if stop.is_none() { s.time.stop_at_steady = Some(1e-9); }
        s.time.output_count = Some(100);
        s.time.spacing = scene::Spacing::Log;
        match simulate(&s) {
            Ok((sol, r)) => println!("{phi} {n} {r}: tau={:.4e} steps={} rhs={} jac={} lu={} cons={:.2e} xmin+0.5={:.2e} xmax-0.5={:.2e} sse={:.2e} wall={:.3}s tp={:?}",
              sol.tau_end, sol.stats.steps, sol.stats.rhs_evals, sol.stats.jacobian_evals, sol.stats.linear_setups, sol.conservation_error, sol.x_min+0.5, sol.x_max-0.5, sol.steady_state_error, sol.wall_seconds, sol.t_progress),
            Err(e) => println!("{phi} {n}: {e}"),
        }
    }
}
