//! The downstream version (docs/model.md §11), end to end: its far field against the closed
//! form and the check values, conservation of the transport excess, the plug-flow limit against
//! the time run, second-order convergence of the sorting lengths, and the command line's files.

use grainsort::model::{Evolution, Model};
use grainsort::{simulate, steady_state, Scene, Solution, StopReason};
use std::process::Command;

/// The default scene sorting downstream, with `model`, slope and u_s' = `slip_in_v`·V.
fn downstream(model: Model, slope_deg: f64, slip_in_v: f64) -> Scene {
    let mut s = Scene::default();
    s.physics.model = model;
    s.physics.slope_deg = slope_deg;
    s.physics.evolution = Evolution::Downstream;
    let co = s.physics.coefficients();
    s.physics.slip_velocity = slip_in_v * s.physics.velocity_factor(&co);
    s
}

/// Σ W_i ω(z_i) X_i / Σ W_i ω(z_i) of the final profile, with ω the weight `carrier` gives.
fn weighted_mean(s: &Solution, weight: impl Fn(f64) -> f64) -> f64 {
    let (mut sum, mut total) = (0.0, 0.0);
    for ((&z, &w), &x) in s.z.iter().zip(&s.widths).zip(&s.final_state) {
        sum += w * weight(z) * x;
        total += w * weight(z);
    }
    sum / total
}

/// The far fields of docs/model.md §11 from `steady_state`, and a run that stops on its own at
/// the discrete one, conserving ∫ w u₀' X dz to rounding but not ∫ w X dz.
#[test]
fn a_downstream_run_sorts_to_the_far_field_conserving_the_transport_excess() {
    for (model, slope, slip, c) in [
        (Model::Dry, 25.0, 0.0, -1.163309),
        (Model::Dry, 25.0, 1.0, -0.929548),
        (Model::Wet, 25.0, 0.0, -0.686333),
        (Model::Dry, 20.0, 0.0, -9.756726),
    ] {
        let s = downstream(model, slope, slip);
        let far = steady_state(&s).unwrap();
        assert!((far.constant - c).abs() < 5e-7, "{model:?} {slope}° u_s' = {slip} V: C = {}", far.constant);
        if slope < 25.0 {
            continue;
        }
        let run = simulate(&s).unwrap();
        assert!(matches!(run.stop, StopReason::SteadyState { .. }), "{:?}", run.stop);
        assert!(run.steady_state_error <= s.default_steady_tolerance(), "{}", run.steady_state_error);
        let co = run.coefficients;
        let physics = &run.scene.physics;
        let excess = weighted_mean(&run, physics.conserved_weight(&co));
        let plain = weighted_mean(&run, |z| physics.model.weight(z));
        assert!(excess.abs() < 1e-13 && run.conservation_error < 1e-13, "{model:?}: {excess:e}");
        assert!(plain.abs() > 1e-3, "{model:?}: ∫ w X dz moves as the fast layers sort ({plain:e})");
    }
}

/// With u_s' ≫ V every height moves at about u_s': L_p/u_s' tends to the time run's t_p with
/// a relative difference of order V/u_s'.
#[test]
fn the_plug_flow_limit_is_the_time_run() {
    let mut time = Scene::default();
    time.grid.cells = 100;
    let t = simulate(&time).unwrap();
    let mut differences = Vec::new();
    for ratio in [20.0, 200.0] {
        let mut s = downstream(Model::Dry, 25.0, ratio);
        s.grid.cells = 100;
        let run = simulate(&s).unwrap();
        let worst = [0.5, 0.9, 0.99]
            .into_iter()
            .map(|level| {
                let l = run.time_to_progress(level).unwrap() / s.physics.slip_velocity;
                (l / t.time_to_progress(level).unwrap() - 1.0).abs()
            })
            .fold(0.0, f64::max);
        eprintln!("u_s' = {ratio} V: largest |L_p/u_s' − t_p|/t_p = {worst:.3e}");
        assert!(worst < 1.0 / ratio, "u_s' = {ratio} V: {worst:e} is not O(V/u_s')");
        differences.push(worst);
    }
    let order = differences[0] / differences[1];
    assert!((5.0..20.0).contains(&order), "the difference falls as V/u_s' (×10): ×{order:.2}");
}

/// L_p and the final centroids converge at second order on N, 2N, 4N, dry without slip (the
/// singular bed velocity) and wet.
#[test]
fn sorting_lengths_converge_at_second_order() {
    for model in [Model::Dry, Model::Wet] {
        let lengths: Vec<(f64, f64)> = [50, 100, 200]
            .into_iter()
            .map(|n| {
                let mut s = downstream(model, 25.0, 0.0);
                s.grid.cells = n;
                s.solver.rtol = 1e-10;
                s.solver.atol = 1e-13;
                let run = simulate(&s).unwrap();
                (run.time_to_progress(0.5).unwrap(), run.time_to_progress(0.9).unwrap())
            })
            .collect();
        for (name, get) in [("L_0.5", (|l: &(f64, f64)| l.0) as fn(&(f64, f64)) -> f64), ("L_0.9", |l| l.1)] {
            let order = ((get(&lengths[0]) - get(&lengths[1])) / (get(&lengths[1]) - get(&lengths[2]))).log2();
            eprintln!("{model:?} {name}: observed order {order:.3}");
            assert!((1.8..2.3).contains(&order), "{model:?} {name}: order {order}");
        }
    }
}

fn grainsort(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grainsort")).args(args).output().unwrap()
}

/// The command line writes distances where a time run writes times, its sensitivities of L_p
/// among them, and refuses a `[distance]` table and a backward slip with one line each.
#[test]
fn the_command_line_names_distances() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let set = ["--set", "evolution=\"downstream\"", "--set", "grid.cells=40"];
    let o = grainsort(&[&["-q", "run", "--out", out][..], &set].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first = |file: &str| std::fs::read_to_string(dir.path().join(file)).unwrap().lines().next().unwrap().to_owned();
    assert_eq!(first("profiles.csv"), "distance,z,x,c_a,c_b,u");
    assert_eq!(first("centroids.csv"), "distance,z_a,z_b,progress");
    assert_eq!(first("transport.csv"), "distance,q_a,q_b,mean_velocity");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["evolution"], "downstream");
    assert!(summary["l_progress"]["0.99"].as_f64().unwrap() < summary["distance_end"].as_f64().unwrap());
    assert!(summary.get("t_progress").is_none() && summary.get("tau_end").is_none(), "{summary}");
    let o = grainsort(&[&["-q", "run", "--verify", "--out", out][..], &set].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let verified: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap()).unwrap();
    let estimate = &verified["error_estimate"];
    assert!(estimate["l_progress"]["0.99"]["total"].is_f64() && estimate.get("t_progress").is_none(), "{estimate}");
    for (extra, field) in
        [(&["--set", "slip_velocity=-1"][..], "`slip_velocity`"), (&["--set", "distance.end=10.0"][..], "`distance`")]
    {
        let o = grainsort(&[&["-q", "run", "--out", out][..], &set, extra].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(field) && err.lines().count() == 1, "{err}");
    }
    let o = grainsort(&[&["-q", "sensitivity", "--params", "alpha,slip_velocity", "--out", out][..], &set].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(first("sensitivity.csv"), "distance,z,param,dx");
    let sens: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sensitivity.json")).unwrap()).unwrap();
    let dl = &sens["l_progress"]["0.5"]["slip_velocity"]["derivative"];
    assert!(dl.as_f64().is_some_and(|d| d > 0.0), "faster grains sort further down: {sens}");
}

/// A fit recovers α from concentration profiles measured at three stations, given as `distance`
/// (x') and, with `[grains]`, as `x_m` in metres.
#[test]
fn a_fit_recovers_alpha_from_station_profiles() {
    use grainsort::fit::{fit, FitOptions, FitProblem};
    use grainsort::Parameter;
    let mut truth = downstream(Model::Dry, 25.0, 0.0);
    truth.grid.cells = 40;
    truth.physics.alpha = 1.3;
    truth.physics.grains = Some(grainsort::model::Grains {
        diameter_a: 0.0055,
        diameter_b: 0.005,
        density_a: 2500.0,
        density_b: 2500.0,
        depth: 0.0525,
        gravity: 9.81,
    });
    let r_ab = 0.00525;
    let stations = [2000.0, 5000.0, 10_000.0];
    truth.time.outputs = Some(stations.to_vec());
    truth.time.output_count = None;
    truth.time.end = Some(10_000.0);
    let run = simulate(&truth).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (column, scale) in [("distance", 1.0), ("x_m", r_ab)] {
        let mut text = format!("{column},z,c_a\n");
        for (k, &x) in run.tau.iter().enumerate().filter(|(_, x)| stations.contains(x)) {
            for i in (0..run.z.len()).step_by(4) {
                text += &format!("{},{},{}\n", x * scale, run.z[i], run.c_a[[k, i]]);
            }
        }
        let path = dir.path().join(format!("{column}.csv"));
        std::fs::write(&path, text).unwrap();
        let mut start = truth.clone();
        start.physics.alpha = 1.0;
        start.time = Scene::default().time;
        let data = vec![grainsort::output::read_data(&path, &start).unwrap()];
        let r = fit(&FitProblem { scene: start, data, free: vec![Parameter::Alpha] }, &FitOptions::default(), None)
            .unwrap();
        let alpha = &r.params[0];
        eprintln!("{column}: α = {} ± {:?}, from 1.0", alpha.estimate, alpha.std_error);
        assert!(r.converged() && (alpha.estimate - 1.3).abs() < 1e-5, "{column}: {alpha:?} {:?}", r.warnings);
    }
    // A time scene's data do not give distances, nor a downstream scene's τ.
    let path = dir.path().join("distance.csv");
    let e = grainsort::output::read_data(&path, &Scene::default()).unwrap_err().to_string();
    assert!(e.contains("`distance`") && e.contains("downstream") && !e.contains('\n'), "{e}");
}
