//! Property tests (issues 4 and 10): random valid scenes run without panicking, stay within
//! [−½, ½] and conserve; random invalid scenes are refused with an error naming the field;
//! and random scenes over the whole accepted space, and random scene texts, end in a solution
//! whose figures are all finite, a scene error or a typed solver failure, never a panic.

mod common;

use grainsort::model::{CoefficientSet, Model};
use grainsort::scene::{CellSpacing, ProfileOutput, SceneError, Spacing};
use grainsort::solver::Configuration;
use grainsort::{simulate, Mode, Outcome, Physics, Run, Scene, Solution};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::collections::BTreeMap;
use std::time::Instant;

fn valid_scene() -> impl Strategy<Value = Scene> {
    (
        (any::<bool>(), 10.0..40.0f64, 0.5..2.5f64, 0.1..10.0f64, 0.05..0.99f64, -0.1..0.1f64),
        (4usize..40, any::<bool>(), 1e-3..3.0f64, prop_oneof![Just(1e-6), Just(1e-8)]),
    )
        .prop_map(|((wet, slope, size, mass, e, mean), (cells, clustered, horizon, rtol))| {
            let mut s = Scene {
                physics: grainsort::Physics {
                    model: if wet { Model::Wet } else { Model::Dry },
                    slope_deg: slope,
                    size_ratio: size,
                    mass_ratio: mass,
                    restitution: e,
                    mean_x: mean,
                    ..grainsort::Physics::default()
                },
                ..Scene::default()
            };
            s.grid.cells = cells;
            s.grid.spacing = if clustered { CellSpacing::Clustered } else { CellSpacing::Uniform };
            // A short horizon on the scene's own time scale: `horizon` sorting times 1/(P|K|).
            s.time.end = Some(horizon * time_scale(&s.physics));
            s.time.output_count = Some(8);
            s.time.spacing = Spacing::Log;
            s.solver.rtol = rtol;
            s.output.profiles = ProfileOutput::Final;
            s
        })
}

/// The sorting time 1/(P·max(|K|, 1)) of docs/model.md §8, or 1 where it is not a number.
fn time_scale(physics: &Physics) -> f64 {
    let co = physics.coefficients();
    Some(1.0 / (co.p * co.k.abs().max(1.0))).filter(|t| t.is_finite() && *t > 0.0).unwrap_or(1.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// The region the stress grid covers (10°–40°, moderate ratios) must always run: a
    /// regression that makes scenes fail there is caught, not excused as a typed failure.
    #[test]
    fn valid_scenes_stay_bounded_and_conserve(scene in valid_scene()) {
        match simulate(&scene) {
            Ok(s) => {
                prop_assert!(s.overshoot() <= common::bound_tolerance(&scene), "X in [{}, {}]", s.x_min, s.x_max);
                prop_assert!(s.conservation_error <= 1e-12, "conservation error {}", s.conservation_error);
                prop_assert!(s.final_state.iter().all(|x| x.abs() <= 0.5));
                prop_assert_eq!(s.non_finite(), None);
            }
            Err(e) => prop_assert!(false, "{:?}: {e}", scene.physics),
        }
    }
}

/// How the output times of [`any_scene`] are given.
#[derive(Debug, Clone)]
enum Outputs {
    /// `time.output_count`, spaced so.
    Count(usize, Spacing),
    /// `time.outputs` as fractions of τ_end (sorted and deduplicated before use).
    List(Vec<f64>),
}

fn domain() -> impl Strategy<Value = Option<[f64; 2]>> {
    prop_oneof![
        Just(None),
        (0.0..0.95f64, -6.0..0.0f64, any::<bool>()).prop_map(|(zb, width, to_top)| {
            let zt = if to_top { 1.0 } else { (zb + (1.0 - zb) * 10f64.powf(width)).min(1.0) };
            Some([zb, zt])
        }),
    ]
}

/// A scene anywhere in the space a scene file can describe: slopes of 0.5°–89.5°, size and
/// mass ratios over six decades, both closures, every method, random domains, 3–300 cells,
/// rtol 1e-10…1e-2, listed or counted outputs, both models and spacings, and the stops.
/// Horizons are 10⁻³–10 sorting times of the scene itself.
fn any_scene() -> impl Strategy<Value = Scene> {
    let physics = (
        (any::<bool>(), 0.5..89.5f64, -3.0..3.0f64, -3.0..3.0f64, 0.05..0.99f64, -0.45..0.45f64),
        (any::<bool>(), -0.5..0.5f64, 0.0..2.0f64, domain()),
    )
        .prop_map(|((wet, slope, size, mass, e, mean), (full, alpha, depth, domain))| Physics {
            model: if wet { Model::Wet } else { Model::Dry },
            slope_deg: slope,
            size_ratio: 10f64.powf(size),
            mass_ratio: 10f64.powf(mass),
            restitution: e,
            mean_x: mean,
            coefficients: if full { CoefficientSet::Full } else { CoefficientSet::Simplified },
            alpha: 10f64.powf(alpha),
            depth_ratio: 10f64.powf(depth),
            domain,
            ..Physics::default()
        });
    let outputs = prop_oneof![
        (1usize..50, proptest::sample::select(vec![Spacing::Auto, Spacing::Linear, Spacing::Log]))
            .prop_map(|(n, spacing)| Outputs::Count(n, spacing)),
        proptest::collection::vec(0.0..=1.0f64, 1..20).prop_map(Outputs::List),
    ];
    let stops = (proptest::option::weighted(0.3, 0.05..0.99f64), proptest::option::weighted(0.3, -8.0..-2.0f64));
    let solver = (proptest::sample::select(Configuration::ALL.to_vec()), -10.0..-2.0f64, -12.0..-4.0f64);
    let output =
        (proptest::sample::select(vec![ProfileOutput::All, ProfileOutput::Final, ProfileOutput::None]), any::<bool>());
    (
        physics,
        (3usize..=300, any::<bool>(), 0.05..0.95f64),
        (prop_oneof![3 => (-3.0..1.0f64).prop_map(Some), 1 => Just(None)], outputs, stops),
        solver,
        output,
    )
        .prop_map(
            |(
                physics,
                (cells, clustered, fraction),
                (horizon, outputs, (progress, steady)),
                (method, rtol, atol),
                (profiles, centroids),
            )| {
                let mut s = Scene { physics, ..Scene::default() };
                s.grid.cells = cells;
                s.grid.spacing = if clustered { CellSpacing::Clustered } else { CellSpacing::Uniform };
                s.grid.cluster_fraction = fraction;
                // Without an end, to the steady state.
                s.time.end = horizon.map(|h| 10f64.powf(h) * time_scale(&s.physics));
                match outputs {
                    Outputs::Count(n, spacing) => {
                        s.time.output_count = Some(n);
                        s.time.spacing = spacing;
                    }
                    Outputs::List(mut f) => {
                        f.sort_by(f64::total_cmp);
                        f.dedup();
                        s.time.outputs = Some(f.iter().map(|f| f * s.horizon()).collect());
                    }
                }
                s.time.stop_at_progress = progress;
                s.time.stop_at_steady = steady.map(|e| 10f64.powf(e));
                s.solver = s.solver.with_configuration(method);
                s.solver.rtol = 10f64.powf(rtol);
                s.solver.atol = 10f64.powf(atol);
                // Budgets keep every case short; running out of them is a typed failure.
                s.solver.max_steps = MAX_STEPS;
                s.solver.max_seconds = Some(0.25);
                s.output.profiles = profiles;
                s.output.centroids = centroids;
                s
            },
        )
}

/// The step budget of a case: small enough for the test's run time, and for the
/// conservation bound of [`check_solution`].
const MAX_STEPS: u64 = 20_000;

/// What a run that returned `Ok` must satisfy: every figure finite, conservation, the bounds.
///
/// Conservation: the fitted flux telescopes, and so do the explicit stages, Adams'
/// fixed-point corrections and CVODE's and ARKODE's interpolants (combinations of rates with
/// zero weighted sum); a Newton correction with an exact Jacobian, whose weighted column sums
/// are zero, returns Σ W X to its predicted value whatever the residual; the projection keeps
/// Σ W X. What is left is rounding, a few ε per step and per cell of the weighted sum:
/// (20 000 steps + 300 cells) × a few ε ≈ 10⁻¹¹, within 10⁻¹⁰. bdf-band-dq is the exception:
/// its difference-quotient Jacobian has column sums of √ε·|J|, so each Newton solve leaves its
/// residual, below one local error, unconserved; the projection returns every step to the
/// conserved mean (`FiniteVolume::restore_mean`), so an output interpolated between steps
/// carries at most one step's: one local error bound.
///
/// Bounds: BDF steps are projected onto [−½, ½], so an output interpolated between them
/// passes a bound by at most one local error, `Options::local_error_bound`; explicit-fixed
/// projects every step and lands on every output, so never. adams and erk are not projected:
/// each step may leave the bounds by its own local error, and excursions do not grow there
/// (the drift factor 1 − 4X² vanishes at ±½ and diffusion pulls back), so steps × the local
/// error bound.
fn check_solution(scene: &Scene, s: &Solution) -> Result<(), TestCaseError> {
    prop_assert_eq!(s.non_finite(), None);
    let local = scene.solver.local_error_bound(scene.grid.cells, 0.5);
    let conservation = if scene.solver.configuration() == Configuration::BDF_BAND_DQ { local } else { 1e-10 };
    prop_assert!(s.conservation_error <= conservation, "conservation error {:e}", s.conservation_error);
    prop_assert!(s.tau_end <= scene.horizon(), "τ_end {} past {}", s.tau_end, scene.horizon());
    let bound = match scene.solver.configuration() {
        Configuration::EXPLICIT_FIXED => 0.0,
        Configuration::ADAMS | Configuration::ERK => s.stats.steps as f64 * local,
        _ => local,
    };
    prop_assert!(s.overshoot() <= bound, "X in [{}, {}], bound {bound:e}", s.x_min, s.x_max);
    Ok(())
}

/// Outcome counts of a property over many scenes, printed with `--nocapture`.
#[derive(Default)]
struct Tally {
    ok: usize,
    refused: BTreeMap<String, usize>,
    failed: BTreeMap<String, usize>,
    /// Largest overshoot of the unprojected methods, as a fraction of one local error bound.
    unprojected_overshoot: f64,
    /// Largest conservation error of bdf-band-dq, as a fraction of one local error bound.
    dq_conservation: f64,
    /// Largest conservation error of the other methods.
    conservation: f64,
}

impl Tally {
    /// Counts one outcome; checks a solution, and fails on a panic-free but impossible one.
    fn record(&mut self, scene: &Scene, result: Result<Outcome, SceneError>) -> Result<(), TestCaseError> {
        match result {
            Ok(Outcome { solution: s, failure: None, .. }) => {
                check_solution(scene, &s)?;
                let local = scene.solver.local_error_bound(scene.grid.cells, 0.5);
                match scene.solver.configuration() {
                    Configuration::ADAMS | Configuration::ERK => {
                        self.unprojected_overshoot = self.unprojected_overshoot.max(s.overshoot() / local)
                    }
                    Configuration::BDF_BAND_DQ => {
                        self.dq_conservation = self.dq_conservation.max(s.conservation_error / local)
                    }
                    _ => {}
                }
                if scene.solver.configuration() != Configuration::BDF_BAND_DQ {
                    self.conservation = self.conservation.max(s.conservation_error);
                }
                self.ok += 1;
            }
            Err(e) => {
                // Validation's checks of derived quantities must leave the safety net unused.
                prop_assert!(!matches!(e, SceneError::NotComputable { .. }), "{e}");
                *self.refused.entry(refusal(&e)).or_default() += 1;
            }
            Ok(Outcome { solution: partial, failure: Some(f), .. }) => {
                prop_assert!(partial.tau_end <= scene.horizon() && partial.tau_end <= f.tau);
                *self.failed.entry(f.flag_name().to_string()).or_default() += 1;
            }
        }
        Ok(())
    }

    fn failures(&self) -> usize {
        self.failed.values().sum()
    }

    fn print(&self, what: &str, seconds: f64) {
        let refused: usize = self.refused.values().sum();
        println!(
            "{what}: {} ok, {refused} refused {:?}, {} solver failures {:?}; conservation ≤ {:.1e} (bdf-band-dq: \
             {:.1e} local error bounds); adams and erk past ±½ by ≤ {:.2} local error bounds; {seconds:.1} s",
            self.ok,
            self.refused,
            self.failures(),
            self.failed,
            self.conservation,
            self.dq_conservation,
            self.unprojected_overshoot
        );
    }
}

/// The field a scene error names, or its kind.
fn refusal(e: &SceneError) -> String {
    match e {
        SceneError::Range { field, .. } => field.to_string(),
        SceneError::Field { field, .. } => format!("field {field}"),
        SceneError::Syntax(_) => "syntax".into(),
        SceneError::Override { .. } => "override".into(),
        SceneError::Conflict { field, other, .. } => format!("{field} with {other}"),
        SceneError::NotComputable { .. } => "not computable".into(),
    }
}

/// Issue 10: over the whole accepted space, every scene either runs to finite, conserving,
/// bounded figures, or is refused, or fails with a typed solver failure; never a panic.
#[test]
fn the_whole_space_runs_or_fails_cleanly() {
    let start = Instant::now();
    let tally = std::cell::RefCell::new(Tally::default());
    common::runner(CASES, 20261215)
        .run(&any_scene(), |scene| tally.borrow_mut().record(&scene, Run::new(&scene).mode(Mode::Plain).execute()))
        .unwrap_or_else(|e| panic!("{e}"));
    let tally = tally.into_inner();
    tally.print("whole space", start.elapsed().as_secs_f64());
    // Half the space is refused (mostly slopes and ratios whose interface doubles cannot hold);
    // of what runs, the budgets stop the stiff explicit runs and little else.
    let ran = tally.ok + tally.failures();
    assert!(ran * 4 >= CASES as usize, "only {ran} of {CASES} scenes were accepted");
    assert!(
        tally.failures() * 100 <= MAX_FAILURE_PERCENT * ran,
        "{} of {ran} accepted scenes failed",
        tally.failures()
    );
}

/// Cases of [`the_whole_space_runs_or_fails_cleanly`].
const CASES: u32 = 600;

/// Most accepted scenes of the whole space that may end in a typed failure, per cent.
const MAX_FAILURE_PERCENT: usize = 50;

/// Keys of a scene, with the kind of value each takes.
const KEYS: [(&str, Kind); 33] = [
    ("model", Kind::Word(&["dry", "wet"])),
    ("slope_deg", Kind::Number),
    ("restitution", Kind::Number),
    ("max_concentration", Kind::Number),
    ("alpha", Kind::Number),
    ("size_ratio", Kind::Number),
    ("mass_ratio", Kind::Number),
    ("depth_ratio", Kind::Number),
    ("mean_x", Kind::Number),
    ("coefficients", Kind::Word(&["simplified", "full"])),
    ("domain", Kind::Array),
    ("grid.cells", Kind::Integer),
    ("grid.spacing", Kind::Word(&["uniform", "clustered"])),
    ("grid.cluster_width", Kind::Number),
    ("grid.cluster_fraction", Kind::Number),
    ("time.end", Kind::Number),
    ("time.outputs", Kind::Array),
    ("time.output_count", Kind::Integer),
    ("time.spacing", Kind::Word(&["linear", "log"])),
    ("time.stop_at_progress", Kind::Number),
    ("time.stop_at_steady", Kind::Number),
    (
        "solver.method",
        Kind::Word(&["bdf-band", "bdf-band-sundials", "bdf-band-dq", "bdf-dense", "adams", "erk", "explicit-fixed"]),
    ),
    ("solver.rtol", Kind::Number),
    ("solver.atol", Kind::Number),
    ("solver.max_order", Kind::Integer),
    ("solver.max_steps", Kind::Integer),
    ("solver.initial_step", Kind::Number),
    ("solver.stability_limit_detection", Kind::Bool),
    ("solver.jacobian_steps", Kind::Integer),
    ("solver.sensitivity_error_control", Kind::Bool),
    ("output.profiles", Kind::Word(&["all", "final", "none"])),
    ("output.centroids", Kind::Bool),
    ("output.plots", Kind::Bool),
];

/// The kind of value a key takes.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Number,
    Integer,
    Bool,
    Array,
    Word(&'static [&'static str]),
}

/// A value for a key of this kind: mostly of its type, over the magnitudes doubles hold,
/// sometimes of another type.
fn value(kind: Kind) -> BoxedStrategy<String> {
    let stray = prop_oneof![
        (-320.0..320.0f64).prop_map(|e| format!("{:e}", 10f64.powf(e))),
        proptest::sample::select(vec!["nan", "inf", "-inf", "true", "\"x\"", "[]", "-1"]).prop_map(str::to_string),
    ];
    let own = match kind {
        Kind::Number => prop_oneof![
            (-3.0..3.0f64).prop_map(|v| format!("{v}")),
            (0.0..100.0f64).prop_map(|v| format!("{v}")),
            (-30.0..30.0f64).prop_map(|e| format!("{:e}", 10f64.powf(e))),
        ]
        .boxed(),
        Kind::Integer => proptest::sample::select(vec![0i64, 1, 2, 3, 5, 12, 40, 300, 2000, -5, 123_456_789])
            .prop_map(|v| v.to_string())
            .boxed(),
        Kind::Bool => any::<bool>().prop_map(|b| b.to_string()).boxed(),
        Kind::Array => proptest::collection::vec(prop_oneof![0.0..1.0f64, 0.0..1e4f64], 0..5)
            .prop_map(|mut v| {
                v.sort_by(f64::total_cmp);
                format!("{v:?}")
            })
            .boxed(),
        Kind::Word(words) => proptest::sample::select(words.to_vec()).prop_map(|w| format!("\"{w}\"")).boxed(),
    };
    prop_oneof![4 => own, 1 => stray].boxed()
}

/// A scene text of up to eight random keys from [`KEYS`], each under its table.
fn scene_text() -> impl Strategy<Value = String> {
    let pair = proptest::sample::select(KEYS.to_vec()).prop_flat_map(|(key, kind)| (Just(key), value(kind)));
    proptest::collection::vec(pair, 0..8).prop_map(|pairs| {
        let mut tables: BTreeMap<&str, String> = BTreeMap::new();
        let mut top = String::new();
        for (key, value) in pairs {
            match key.split_once('.') {
                Some((table, k)) => tables.entry(table).or_default().push_str(&format!("{k} = {value}\n")),
                None => top.push_str(&format!("{key} = {value}\n")),
            }
        }
        tables.into_iter().fold(top, |text, (t, body)| format!("{text}[{t}]\n{body}"))
    })
}

/// Issue 10: random scene texts from the real keys are parsed, validated and simulated: a
/// scene error, a typed failure or a checked solution, never a panic.
#[test]
fn random_scene_texts_run_or_fail_cleanly() {
    let start = Instant::now();
    let tally = std::cell::RefCell::new(Tally::default());
    common::runner(TEXT_CASES, 20261215)
        .run(&scene_text(), |text| {
            let mut tally = tally.borrow_mut();
            match Scene::from_toml(&text, &[]) {
                Err(e) => {
                    prop_assert!(!e.to_string().contains('\n'), "{e}");
                    *tally.refused.entry(refusal(&e)).or_default() += 1;
                    Ok(())
                }
                Ok(mut scene) => {
                    scene.solver.max_steps = scene.solver.max_steps.min(MAX_STEPS);
                    scene.solver.max_seconds = Some(0.25);
                    tally.record(&scene, Run::new(&scene).mode(Mode::Plain).execute())
                }
            }
        })
        .unwrap_or_else(|e| panic!("{e}"));
    tally.into_inner().print("scene texts", start.elapsed().as_secs_f64());
}

/// Cases of [`random_scene_texts_run_or_fail_cleanly`].
const TEXT_CASES: u32 = 400;

/// Numeric fields: every one refuses these.
const FIELDS: [&str; 18] = [
    "slope_deg",
    "restitution",
    "max_concentration",
    "alpha",
    "size_ratio",
    "mass_ratio",
    "depth_ratio",
    "mean_x",
    "grid.cells",
    "grid.cluster_width",
    "grid.cluster_fraction",
    "time.end",
    "time.stop_at_progress",
    "time.stop_at_steady",
    "solver.rtol",
    "solver.atol",
    "solver.max_steps",
    "solver.initial_step",
];

/// Bounded fields and a value past their upper bound.
const BOUNDED: [(&str, &str); 11] = [
    ("slope_deg", "90.5"),
    ("restitution", "1.5"),
    ("max_concentration", "0.8"),
    ("mean_x", "0.7"),
    ("grid.cluster_width", "2.0"),
    ("grid.cluster_fraction", "1.5"),
    ("time.stop_at_progress", "1.5"),
    ("time.stop_at_steady", "0.7"),
    ("solver.rtol", "2.0"),
    ("solver.atol", "2.0"),
    ("solver.initial_step", "1e15"), // past the horizon, 1e10/P without time.end
];

fn bad_assignment() -> impl Strategy<Value = (String, String)> {
    let universal = (
        proptest::sample::select(FIELDS.to_vec()),
        prop_oneof![Just("nan"), Just("inf"), Just("-inf"), Just("-1e3"), Just("\"ten\"")],
    )
        .prop_map(|(f, v)| (f.to_string(), v.to_string()));
    let zero = proptest::sample::select(FIELDS.iter().filter(|f| **f != "mean_x").copied().collect::<Vec<_>>())
        .prop_map(|f| (f.to_string(), "0".to_string()));
    let above = proptest::sample::select(BOUNDED.to_vec()).prop_map(|(f, v)| (f.to_string(), v.to_string()));
    let unknown = (prop_oneof![Just(""), Just("grid."), Just("time."), Just("solver."), Just("output.")], "[a-z]{1,8}")
        .prop_map(|(table, key)| (format!("{table}x_{key}"), "1".to_string()));
    prop_oneof![universal, zero, above, unknown]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn invalid_values_are_refused_naming_the_field((field, value) in bad_assignment()) {
        // Written into the TOML text (a table per section) and, separately, as a --set override.
        let (table, key) = field.rsplit_once('.').map_or((None, field.as_str()), |(t, k)| (Some(t), k));
        let text = match table {
            Some(t) => format!("[{t}]\n{key} = {value}\n"),
            None => format!("{key} = {value}\n"),
        };
        for result in [Scene::from_toml(&text, &[]), Scene::from_toml("", &[format!("{field}={value}")])] {
            let e = result.expect_err("an invalid scene was accepted").to_string();
            prop_assert!(e.contains(key), "{field} = {value} gave {e:?}");
            prop_assert!(!e.contains('\n'), "{e:?} is not one line");
        }
    }

    #[test]
    fn arbitrary_text_never_panics(text in "[a-z_=\\[\\]\"0-9.,{} \n-]{0,60}", set in "[a-z_.=0-9\\[\\]\" -]{0,20}") {
        // Either a scene or a one-line error: never a panic.
        for result in [Scene::from_toml(&text, &[]), Scene::from_toml("", std::slice::from_ref(&set))] {
            if let Err(e) = result {
                prop_assert!(!e.to_string().contains('\n'));
            }
        }
    }

    #[test]
    fn malformed_toml_is_a_syntax_error(key in "[a-z_]{1,10}", junk in prop_oneof![Just("= ="), Just("[1,"), Just("\"open"), Just("1 2"), Just("{a=")]) {
        let e = Scene::from_toml(&format!("{key} = {junk}\n"), &[]).expect_err("malformed TOML was accepted").to_string();
        prop_assert!(e.starts_with("scene is not valid TOML"), "{e}");
    }
}

/// Issue 22: a random axis of a sweep file, as TOML, and how many values it gives: lists of
/// numbers (and of other values), ranges with counts up to 10¹², bad ends and keys.
fn sweep_axis(key: &'static str) -> impl Strategy<Value = (String, u128)> {
    let item = prop_oneof![
        4 => (-5.0..100.0f64).prop_map(|v| format!("{v:?}")),
        2 => (1i64..3000).prop_map(|v| v.to_string()),
        1 => proptest::sample::select(vec!["\"dry\"", "\"wet\"", "true", "nan", "-inf", "[1.0, 2.0]", "{ a = 1 }"])
            .prop_map(str::to_string),
    ];
    let list = proptest::collection::vec(item, 1..6).prop_map(|v| (format!("[{}]", v.join(", ")), v.len() as u128));
    let end = prop_oneof![
        6 => (-5.0..100.0f64).prop_map(|v| format!("{v:?}")),
        3 => (1i64..5000).prop_map(|v| v.to_string()),
        1 => proptest::sample::select(vec!["nan", "\"x\"", "0", "-1"]).prop_map(str::to_string),
    ];
    let count = prop_oneof![
        3 => 1u64..20,
        3 => (0.0..7.0f64).prop_map(|e| 10f64.powf(e).round() as u64),
        1 => (7.0..12.0f64).prop_map(|e| 10f64.powf(e).round() as u64),
        1 => Just(1_000_000_000_000),
    ];
    let extra = prop_oneof![
        8 => Just(""),
        1 => proptest::sample::select(vec![", spacing = \"log\"", ", spacing = \"cubic\"", ", step = 1"]),
    ];
    let range = (end.clone(), end, count, extra).prop_map(|(from, to, count, extra)| {
        (format!("{{ from = {from}, to = {to}, count = {count}{extra} }}"), count as u128)
    });
    prop_oneof![list, range].prop_map(move |(value, count)| (format!("\"{key}\" = {value}\n"), count))
}

/// A sweep file of one to six random axes over distinct keys (dotted ones among them).
fn sweep_text() -> impl Strategy<Value = (String, u128)> {
    const KEYS: [&str; 10] = [
        "slope_deg",
        "alpha",
        "size_ratio",
        "mass_ratio",
        "grid.cells",
        "time.end",
        "solver.rtol",
        "model",
        "bogus",
        "grid.bogus",
    ];
    proptest::sample::subsequence(KEYS.to_vec(), 1..=6)
        .prop_flat_map(|keys| keys.into_iter().map(sweep_axis).collect::<Vec<_>>())
        .prop_map(|axes| {
            let product = axes.iter().fold(1u128, |p, (_, n)| p.saturating_mul(*n));
            let body: String = axes.into_iter().map(|(line, _)| line).collect();
            (format!("[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\n{body}"), product)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Random sweep files never panic or abort: a one-line error, or a sweep of exactly the
    /// product of its axes' counts, at most MAX_SCENES, whose plan (up to a few hundred scenes)
    /// lists every scene once and whose points are made or refused in one line.
    #[test]
    fn random_sweeps_expand_to_their_product_or_fail_in_one_line((text, product) in sweep_text()) {
        use grainsort::sweep::{Sweep, MAX_SCENES};
        let one_line = |e: &dyn std::fmt::Display| -> Result<(), TestCaseError> {
            prop_assert!(!e.to_string().contains('\n'), "{e}");
            Ok(())
        };
        match Sweep::from_toml(&text) {
            Err(e) => {
                one_line(&e)?;
                // Refused for its size exactly when it is too large (unless an axis was refused first).
                if e.to_string().contains("one sweep may have") {
                    prop_assert!(product > MAX_SCENES as u128, "{text}: {e}");
                }
            }
            Ok(sweep) => {
                let n = sweep.scenes().expect("a parsed sweep has a size");
                prop_assert_eq!(n as u128, product, "{}", text);
                prop_assert!(n <= MAX_SCENES);
                if n <= 300 {
                    match sweep.plan(None, &[], false, None) {
                        Ok(plan) => prop_assert_eq!(plan.todo, (0..n).collect::<Vec<_>>()),
                        Err(e) => one_line(&e)?,
                    }
                }
                for i in [0, n / 2, n - 1] {
                    if let Err(e) = sweep.point(i) {
                        one_line(&e)?;
                    }
                }
                let beyond = sweep.point(n).expect_err("no scene past the last");
                one_line(&beyond)?;
            }
        }
    }
}
