//! Issue 10's reproducers, end to end through the library: each either computes finite,
//! conserving figures or is refused with an error naming the field at fault; none panics.

use grainsort::scene::DEFAULT_SCENE;
use grainsort::solver::Configuration;
use grainsort::{simulate, steady_state, Error, Scene};

fn scene(overrides: &[&str]) -> Result<Scene, grainsort::SceneError> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::from_toml(DEFAULT_SCENE, &overrides)
}

/// Slopes below 10° and extreme size ratios compute (their steady constant C outgrew the
/// bracket of ±10⁶ and panicked): the closed form is finite and puts A on top, and a run
/// conserves and stays within its bounds.
#[test]
fn slow_slopes_and_large_ratios_compute() {
    for overrides in [
        &["slope_deg=5"][..],
        &["slope_deg=3"],
        &["slope_deg=6", "size_ratio=1.4"],
        &["size_ratio=1e6"],
        &["slope_deg=3", "mean_x=0.123", "grid.spacing=\"clustered\""],
    ] {
        let s = scene(overrides).unwrap_or_else(|e| panic!("{overrides:?}: {e}"));
        let steady = steady_state(&s).unwrap();
        assert!(steady.constant.is_finite() && steady.x.iter().all(|x| x.abs() <= 0.5), "{overrides:?}");
        assert!(steady.centroids.z_a > steady.centroids.z_b, "{overrides:?}: {:?}", steady.centroids);
        let mut s = s;
        // A tenth of the sorting time 1/(P|K|), where the front is still moving.
        let co = s.physics.coefficients();
        s.time.end = Some(0.1 / (co.p * co.k.abs()));
        s.output.profiles = grainsort::ProfileOutput::Final;
        let sol = simulate(&s).unwrap_or_else(|e| panic!("{overrides:?}: {e}"));
        assert_eq!(sol.non_finite(), None, "{overrides:?}");
        assert!(sol.conservation_error <= 1e-12, "{overrides:?}: {:e}", sol.conservation_error);
        assert!(sol.overshoot() <= s.solver.local_error_bound(s.grid.cells, 0.5), "{overrides:?}");
        assert!(sol.centroids.last().unwrap().z_a > 0.5, "{overrides:?}: A rises");
    }
}

/// What cannot be computed is refused before anything runs, naming the field at fault.
#[test]
fn what_cannot_be_computed_is_refused_naming_its_field() {
    for (overrides, field) in [
        (&["slope_deg=1"][..], "slope_deg"),
        (&["domain=[0.9999999999999999, 1.0]"], "domain"),
        (&["size_ratio=1e-300"], "size_ratio"),
        (&["model=wet", "domain=[0.9999999999999999, 1.0]"], "domain"),
        (&["alpha=1e300"], "alpha"),
        (&["depth_ratio=1e300"], "depth_ratio"),
        (&["time.end=100", "time.outputs=[5e-324]"], "time.outputs"),
        (&["time.end=100", "time.outputs=[1e-300]"], "time.outputs"),
        (&["solver.initial_step=1e-300"], "solver.initial_step"),
        (&["domain=[0.5, 0.5000000000000001]"], "domain"),
        (&["grid.cells=1000000"], "grid.cells"),
        (&["slope_deg=15\ngrid.cells=3"], "slope_deg=15\\ngrid.cells=3"),
    ] {
        let e = scene(overrides).expect_err("refused").to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{overrides:?} gave {e}");
    }
    // A scene built in code is validated by simulate and steady_state alike.
    let mut s = Scene::default();
    s.physics.slope_deg = 1.0;
    assert!(matches!(simulate(&s), Err(Error::Scene(_))) && steady_state(&s).is_err());
}

/// Issue 22, item 10: every field whose derived numbers can overflow is bounded in validation,
/// the error naming the field: the slip velocity (1e300 failed in CVODE's set-up with garbage
/// in the message), the velocity of a deep layer of loose grains, the distance quadrature's
/// rate over its absolute tolerance, and the grains in SI units.
#[test]
fn what_would_overflow_downstream_is_refused_naming_its_field() {
    for (overrides, field) in [
        (&["slip_velocity=1e300"][..], "`slip_velocity`"),
        (&["slip_velocity=-1e7"], "`slip_velocity`"),
        (&["alpha=1e22", "depth_ratio=1e60"], "`depth_ratio`"),
        (&["slip_velocity=1e6", "solver.atol=1e-296"], "`solver.atol`"),
    ] {
        let e = scene(overrides).expect_err("refused").to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{overrides:?} gave {e}");
    }
    let grains = [
        ("diameter_a", "6e-3"),
        ("diameter_b", "5e-3"),
        ("density_a", "2650"),
        ("density_b", "2500"),
        ("depth", "0.055"),
    ];
    for (key, value) in [("diameter_a", "1e300"), ("diameter_b", "1e-300"), ("depth", "1e300"), ("gravity", "1e-300")] {
        let lines = grains.iter().filter(|(k, _)| *k != key).map(|(k, v)| format!("{k} = {v}\n"));
        let text = format!("[grains]\n{key} = {value}\n{}", lines.collect::<String>());
        let e = Scene::from_toml(&text, &[]).expect_err("refused").to_string();
        assert!(e.contains(&format!("`grains.{key}`")), "{key} = {value} gave {e}");
    }
    // At the ends of the ranges every figure is finite, the distance travelled included.
    for overrides in [&["slip_velocity=1e6"][..], &["slip_velocity=-1e6", "solver.atol=1e-290"]] {
        let mut s = scene(overrides).unwrap();
        s.time.end = Some(100.0);
        let sol = simulate(&s).unwrap_or_else(|e| panic!("{overrides:?}: {e}"));
        assert_eq!(sol.non_finite(), None, "{overrides:?}");
        let d = sol.distance().expect("integrated");
        assert!((d / (s.physics.slip_velocity * 100.0) - 1.0).abs() < 1e-4, "{overrides:?}: x' = {d:e}");
    }
}

/// Issue 22, item 16: messages show the values given, not Rust's internals, and repeat at
/// most a few hundred characters of any input, however long (a 200 KB line of nested
/// arrays gave a 200 KB error).
#[test]
fn messages_show_values_and_little_of_long_input() {
    let e = scene(&["time.outputs=[1.0, 2.0]", "time.output_count=5"]).unwrap_err().to_string();
    assert!(e.contains("`time.output_count` = 5 ") && !e.contains("Some"), "{e}");
    let nested = format!("slope_deg = {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
    let long_word = format!("model = \"{}\"\n", "w".repeat(100_000));
    let many = format!("[time]\nend = 10.0\noutputs = [{}]\n", vec!["1.0"; 100_000].join(", "));
    let mut errors = Vec::new();
    for text in [&nested, &long_word, &many] {
        errors.push(Scene::from_toml(text, &[]).unwrap_err().to_string());
    }
    let long_set = format!("model={}", "w".repeat(300));
    errors.push(scene(&[&long_set]).unwrap_err().to_string());
    errors.push(scene(&["slope_deg=[[1, 2], [3]]"]).unwrap_err().to_string());
    for e in &errors {
        assert!(e.chars().count() < 420 && !e.contains('\n'), "{} characters: {}", e.len(), &e[..e.len().min(600)]);
    }
    assert!(errors[0].contains("line 1, column") && errors[0].contains("recursion"), "{}", errors[0]);
    assert!(errors[1].contains("expected `dry` or `wet`"), "{}", errors[1]);
    assert!(
        errors[2].contains("`time.outputs`") && errors[2].contains("time 2 (1.0) is not after time 1"),
        "{}",
        errors[2]
    );
}

/// Issue 22, item 11: the steady state is validated for what it computes: no times, no solver,
/// no profiles held over time (200 000 cells were refused citing 113 output times), while
/// what it does compute is still checked.
#[test]
fn a_steady_state_is_validated_for_what_it_computes() {
    for (cells, method, end) in [(200_000, Configuration::BDF_BAND, None), (5000, Configuration::BDF_DENSE, Some(-1.0))]
    {
        let mut s = Scene::default();
        s.grid.cells = cells;
        s.solver = s.solver.with_configuration(method);
        s.time.end = end;
        assert!(simulate(&s).is_err(), "{cells} {method:?}: a run is refused");
        let steady = steady_state(&s).unwrap_or_else(|e| panic!("{cells} {method:?}: {e}"));
        assert_eq!(steady.x.len(), cells);
    }
    let mut s = Scene::default();
    s.grid.cells = 20_000_000;
    assert!(steady_state(&s).unwrap_err().to_string().contains("`grid.cells`"));
    s.grid.cells = 200;
    s.physics.slip_velocity = 1e300;
    assert!(steady_state(&s).unwrap_err().to_string().contains("`slip_velocity`"));
}

/// Issue 22, the class of item 1: a run with sensitivities holds the state and each
/// parameter's sensitivity at every output whatever `output.profiles` says; that size is
/// bounded before the run, naming the cells (20 000 cells × 1000 outputs × 3 held 480 MB).
#[test]
fn sensitivities_held_in_memory_are_bounded_before_the_run() {
    use grainsort::{Parameter, Run};
    let sensitivity = |s: &Scene, params: &[Parameter]| Run::new(s).sensitivities(params).execute();
    let mut s =
        scene(&["grid.cells=20000", "time.end=3000", "time.output_count=1000", "output.profiles=\"none\""]).unwrap();
    let e = sensitivity(&s, &[Parameter::Alpha, Parameter::SlopeDeg]).unwrap_err().to_string();
    assert!(e.contains("`grid.cells`") && e.contains("parameters") && !e.contains('\n'), "{e}");
    s.grid.cells = 100;
    assert!(sensitivity(&s, &[Parameter::Alpha, Parameter::SlopeDeg]).is_ok());
}
