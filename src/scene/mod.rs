//! Scenes: the TOML description of one run, its defaults, `--set` overrides and validation.
//!
//! Every default is given where its field is defined. A scene is validated as a whole
//! before anything runs; nothing is clamped silently.

mod fields;
mod validate;

pub use fields::{Parameter, UnknownParameter};
pub use validate::{
    FieldRange, SceneError, Scope, GRAIN_BOUNDS, GRAIN_RANGE, MAX_CELLS, MAX_CONCENTRATION_RANGE, MAX_DENSE_CELLS,
    MAX_HORIZON, MAX_OUTPUTS, MAX_PROFILE_VALUES, MAX_QUADRATURE_RATE, MAX_SLIP_VELOCITY, MEAN_X_MARGIN, MEAN_X_RANGE,
    MIN_TIME, POSITIVE, RESTITUTION_RANGE, SIZE_RATIO_BOUNDS, SIZE_RATIO_RANGE, SLIP_VELOCITY_RANGE, SLOPE_DEG_RANGE,
};

pub(crate) use fields::Place;
pub(crate) use validate::number;

use crate::discretise::{Grid, MIN_CELL_WIDTH};
use crate::model::{continuous_constant, interface_height, Physics};
use crate::solver::{Configuration, Options};
use serde::{Deserialize, Serialize};

/// The embedded default scene (`scenes/default.toml`): docs/model.md §1 with 200 cells.
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/default.toml");

/// One run: physics, grid, times, solver and outputs.
///
/// In TOML the fields of [`Physics`] are the top-level keys (`[grains]` among them), and the
/// others are tables (`[grid]`, `[time]`, `[solver]`, `[output]`). Unknown
/// keys are errors. It serialises (to TOML, JSON, Python) in the same layout, with no nulls (an
/// unset field is absent) and, with `[grains]`, without the ratios it replaces, so that every
/// scene a command writes reads back as it is.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Scene {
    /// The top-level keys: the mixture, its flow and the domain.
    #[serde(flatten)]
    pub physics: Physics,
    /// `[grid]`.
    pub grid: GridSpec,
    /// `[time]`.
    pub time: TimeSpec,
    /// `[solver]`.
    pub solver: Options,
    /// `[output]`.
    pub output: OutputSpec,
    /// Top-level `accuracy`: the relative error, in (0, 1), that every progress time and final
    /// centroid of `grainsort run` must be estimated to meet; the run refines the grid and the
    /// tolerances until it does ([`crate::Run::accuracy`]). [`crate::simulate()`] runs the scene as given,
    /// with [`crate::Warning::AccuracyNotApplied`].
    /// Default: none, one run as given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<f64>,
}

/// The tables of a scene, deserialised apart from its top-level [`Physics`] keys: serde's
/// `flatten` would lose both unknown-key detection and the field paths of errors.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct Tables {
    grid: GridSpec,
    time: TimeSpec,
    solver: Options,
    output: OutputSpec,
}

/// The top-level `accuracy` key, deserialised apart so that its errors name it.
#[derive(Deserialize)]
struct AccuracyKey {
    accuracy: f64,
}

/// The keys of a scene that are tables rather than [`Physics`] fields.
const TABLES: [&str; 4] = ["grid", "time", "solver", "output"];

/// The top-level keys that `[grains]` replaces.
const RATIOS: [&str; 3] = ["size_ratio", "mass_ratio", "depth_ratio"];

/// `[grid]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridSpec {
    /// Number of cells, in [2, 10⁷] ([`MAX_CELLS`]); at most [`MAX_DENSE_CELLS`] with
    /// `bdf-dense`, and cells × output times ≤ [`MAX_PROFILE_VALUES`] with `output.profiles =
    /// "all"`; each cell at least `discretise::MIN_CELL_WIDTH` wide. Default 200.
    pub cells: usize,
    /// "uniform" (default) or "clustered" at the closed-form steady interface z* (docs/model.md §5).
    pub spacing: CellSpacing,
    /// Width of the cluster around z*, in [1e-7, 1]. Default: the steady interface's own
    /// width 4(1 − z*)/|K| (docs/model.md §8), at least 1e-7.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cluster_width: Option<f64>,
    /// Share of the cells put in the cluster, in (0, 1). Default 0.5; half of these lie
    /// within one `cluster_width` of z*.
    pub cluster_fraction: f64,
}

/// How the cells of `[grid]` are spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CellSpacing {
    /// Equal cells.
    #[default]
    Uniform,
    /// Cells clustered at the steady interface z*, which is known before the run; uniform
    /// when the steady state has no interface inside the domain.
    Clustered,
}

/// How `output_count` output times are spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Spacing {
    /// Spanning the evolution, which is known before the run: sorting moves on the time scale
    /// T = 1/(P·max(|K|, 1)) (docs/model.md §8), progress is visible (a few per cent) by
    /// 10⁻³ T, and the steady state is reached by about T. So the times are geometric from
    /// 10⁻³ T to T (or to `end`, if sooner), then five a decade beyond T up to `end`, or up to
    /// the steady stop without `end`.
    #[default]
    Auto,
    /// end·k/n for k = 1 … n; needs `time.end`.
    Linear,
    /// Geometric from end·10⁻⁴ to end, for runs spanning decades of τ; needs `time.end`.
    Log,
}

impl Spacing {
    /// The name used in scenes.
    pub fn name(self) -> &'static str {
        match self {
            Spacing::Auto => "auto",
            Spacing::Linear => "linear",
            Spacing::Log => "log",
        }
    }

    /// Whether plots of these times want a logarithmic τ axis.
    pub fn is_geometric(self) -> bool {
        self != Spacing::Linear
    }
}

/// `[time]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeSpec {
    /// Final time τ_end > 0, at most [`MAX_HORIZON`]/P, and with a first output time of at least
    /// [`MIN_TIME`]. Default `None`: the run ends at the steady state (`stop_at_steady`), whatever
    /// the slope, within [`MAX_HORIZON`]/P at most.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end: Option<f64>,
    /// Explicit output times in [0, end], 0 or at least [`MIN_TIME`], strictly increasing, at most
    /// [`MAX_OUTPUTS`] of them. Exclusive with `output_count`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Vec<f64>>,
    /// Number of output times after τ = 0, spaced by `spacing`, in [1, [`MAX_OUTPUTS`]]. Default 60
    /// when `outputs` is not given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output_count: Option<usize>,
    /// Spacing of the `output_count` times. Default "linear".
    pub spacing: Spacing,
    /// Stop when the sorting progress reaches this value, in (0, 1). Default: no stop.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_at_progress: Option<f64>,
    /// Stop at the steady state: when max |X − X∞| falls to this tolerance, in (0, 0.5).
    /// Default: without `end`, [`Scene::default_steady_tolerance`]; with `end`, no stop.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_at_steady: Option<f64>,
}

/// Which profiles to keep and write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ProfileOutput {
    /// At every output time.
    #[default]
    All,
    /// At the final time only.
    Final,
    /// None.
    None,
}

/// `[output]`: what the run computes and writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Profiles X, c_A, c_B: "all" output times (default), "final" or "none".
    pub profiles: ProfileOutput,
    /// Centroids and progress at every output time. Default true.
    pub centroids: bool,
    /// SVG plots of the written profiles and centroids. Default false.
    pub plots: bool,
    /// `transport.csv` (q_A, q_B, ū and the distance travelled at every output, docs/model.md
    /// §9), with the distance integrated by the solver's quadratures. Default true.
    pub transport: bool,
}

impl Default for GridSpec {
    fn default() -> Self {
        GridSpec { cells: 200, spacing: CellSpacing::Uniform, cluster_width: None, cluster_fraction: 0.5 }
    }
}

impl Default for TimeSpec {
    fn default() -> Self {
        TimeSpec {
            end: None,
            outputs: None,
            output_count: None,
            spacing: Spacing::Auto,
            stop_at_progress: None,
            stop_at_steady: None,
        }
    }
}

impl OutputSpec {
    /// Whether a run's tables are asked for: profiles, centroids or transport. A sweep writes a
    /// folder for a scene only then; otherwise its record is all there is of it.
    pub fn tables(&self) -> bool {
        self.profiles != ProfileOutput::None || self.centroids || self.transport
    }
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { profiles: ProfileOutput::All, centroids: true, plots: false, transport: true }
    }
}

/// Narrowest cluster: its smallest cells, about π·width/(fraction·cells) wide, then stay
/// hundreds of ulps wide up to 10⁷ cells; validation checks the predicted smallest cell of
/// every clustered grid against `discretise::MIN_CELL_WIDTH` all the same.
pub const MIN_CLUSTER_WIDTH: f64 = 1e-7;

/// The fields the steady state depends on, for errors in computing it.
const STEADY_FIELDS: &str = "slope_deg, restitution, alpha, size_ratio, mass_ratio, mean_x, domain";

/// Default number of output times.
pub(crate) const DEFAULT_OUTPUT_COUNT: usize = 60;

/// The first visible change, in units of the evolution time T = 1/(P·max(|K|, 1)): the front
/// sets off on the scale 1/(P|K|), so a few per cent of progress are made by 10⁻³ T.
const FIRST_CHANGE: f64 = 1e-3;

/// Output times a decade beyond T, for runs that go on past it.
const LATE_PER_DECADE: f64 = 5.0;

/// The default `stop_at_steady` is this many times the largest error the error test admits in
/// one cell ([`crate::solver::Options::local_error_bound`] at |X| = ½), at most [`MAX_STEADY_STOP`].
pub const STEADY_STOP_FACTOR: f64 = 10.0;

/// The loosest default `stop_at_steady`.
pub const MAX_STEADY_STOP: f64 = 1e-3;

impl Scene {
    /// Makes the scene run to `end` exactly, with `outputs` as its output times and the centroids
    /// kept, stopping for nothing before it: how a scene is run again to be compared at given
    /// times (the fit's model, verify's comparison runs, compare's reference).
    pub(crate) fn run_until(&mut self, end: f64, outputs: Vec<f64>) {
        self.time.end = Some(end);
        self.time.outputs = Some(outputs);
        self.time.output_count = None;
        self.time.stop_at_progress = None;
        self.time.stop_at_steady = None;
        self.output.centroids = true;
    }

    /// Parses and validates a scene from TOML text, applying `key=value` overrides first.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Scene, SceneError> {
        Self::from_toml_for(text, overrides, Scope::Run)
    }

    /// [`Scene::from_toml`], validated for what `scope` computes ([`Scene::validate_for`]).
    pub fn from_toml_for(text: &str, overrides: &[String], scope: Scope) -> Result<Scene, SceneError> {
        let mut table = parse_table(text)?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::from_table_for(table, scope)
    }

    /// Deserialises and validates a scene from a TOML table.
    pub fn from_table(table: toml::Table) -> Result<Scene, SceneError> {
        Self::from_table_for(table, Scope::Run)
    }

    /// [`Scene::from_table`], validated for what `scope` computes ([`Scene::validate_for`]).
    pub fn from_table_for(table: toml::Table, scope: Scope) -> Result<Scene, SceneError> {
        let scene = Self::deserialize_table(table)?;
        scene.validate_for(scope)?;
        Ok(scene)
    }

    /// Deserialises a scene from a TOML table, naming the field of any error; not validated.
    pub(crate) fn deserialize_table(mut table: toml::Table) -> Result<Scene, SceneError> {
        let mut tables = toml::Table::new();
        for name in TABLES {
            if let Some(v) = table.remove(name) {
                tables.insert(name.to_string(), v);
            }
        }
        if table.contains_key("distance") {
            return Err(SceneError::Field {
                field: "distance".into(),
                message: "there is no [distance] table: a downstream scene (evolution = \"downstream\") gives its \
                          distances x' = x/r_AB in [time], whose keys (time.end, time.outputs, …) are distances there"
                    .into(),
            });
        }
        if table.contains_key("grains") {
            if let Some(ratio) = RATIOS.into_iter().find(|k| table.contains_key(*k)) {
                return Err(SceneError::Conflict {
                    field: ratio,
                    other: "grains",
                    why:
                        "[grains] gives r_A/r_B = d_A/d_B, m_A/m_B = ρ_A d_A³/(ρ_B d_B³) and h/r_AB = 2h/(d_A + d_B); \
                          give the ratios or the grains",
                });
            }
        }
        // Not a field of the physics, but a top-level key all the same.
        let accuracy = match table.remove("accuracy") {
            Some(v) => Some(typed::<AccuracyKey>(toml::Table::from_iter([("accuracy".to_string(), v)]))?.accuracy),
            None => None,
        };
        let physics: Physics = typed(table)?;
        if let Some(toml::Value::Table(solver)) = tables.get_mut("solver") {
            split_configuration(solver)?;
        }
        let Tables { grid, time, solver, output } = typed(tables)?;
        Ok(Scene { physics, grid, time, solver, output, accuracy })
    }

    /// The embedded default scene.
    pub fn embedded_default() -> Scene {
        // The text is compiled in and no input reaches it, so this cannot fail at run time;
        // `embedded_default_is_the_documented_default` proves that it parses and validates.
        Scene::from_toml(DEFAULT_SCENE, &[]).expect("the embedded default scene is valid")
    }

    /// The domain, with the model's default filled in.
    pub fn domain(&self) -> [f64; 2] {
        self.physics.domain()
    }

    /// The scene with every default that depends on other fields filled in: the ratios of
    /// `[grains]` ([`Physics::with_grains`]), the domain, the output count, the steady stop of a
    /// run without `time.end` and the maximum order.
    pub fn resolved(&self) -> Scene {
        let mut s = self.clone();
        s.physics = self.physics.with_grains();
        s.physics.domain = Some(self.domain());
        if s.time.end.is_none() && s.time.stop_at_steady.is_none() {
            s.time.stop_at_steady = Some(self.default_steady_tolerance());
        }
        if s.time.outputs.is_none() && s.time.output_count.is_none() {
            s.time.output_count = Some(DEFAULT_OUTPUT_COUNT);
        }
        s.solver.max_order = Some(self.solver.max_order.unwrap_or(self.solver.method.info().max_order));
        s
    }

    /// The height z* at which the closed-form steady state changes sign, if inside the domain.
    pub fn interface(&self) -> Result<Option<f64>, SceneError> {
        let physics = self.physics.with_grains();
        let co = physics.coefficients();
        let k = co.k;
        let c = continuous_constant(physics.conserved_weight(&co), k, physics.mean_x, self.domain())
            .map_err(|e| SceneError::not_computable(e.to_string(), STEADY_FIELDS))?;
        Ok(interface_height(c, k, self.domain()))
    }

    /// The finite-volume grid.
    pub fn grid(&self) -> Result<Grid, SceneError> {
        let g = &self.grid;
        let centre = if g.spacing == CellSpacing::Clustered { self.interface()? } else { None };
        let grid = match centre {
            Some(z) => Grid::clustered(self.domain(), g.cells, z, self.cluster_width(z), g.cluster_fraction),
            None => Grid::uniform(self.domain(), g.cells),
        };
        match grid.unresolved_cell() {
            None => Ok(grid),
            Some(i) => Err(SceneError::not_computable(
                format!("cell {i} of the grid is narrower than {MIN_CELL_WIDTH:e}"),
                "domain, grid.cells, grid.cluster_width, grid.cluster_fraction",
            )),
        }
    }

    /// `grid.cluster_width`, or its default for an interface at `z`.
    fn cluster_width(&self, z: f64) -> f64 {
        self.grid.cluster_width.unwrap_or_else(|| {
            (4.0 * (1.0 - z) / self.physics.with_grains().coefficients().k.abs()).max(MIN_CLUSTER_WIDTH)
        })
    }

    /// The default `time.stop_at_steady`: [`STEADY_STOP_FACTOR`] × the largest error the
    /// solver's error test admits in one cell at |X| = ½ ([`crate::solver::Options::local_error_bound`]),
    /// at most [`MAX_STEADY_STOP`]. It is 7.1e-5 for the default scene (rms norm, N = 200,
    /// rtol 1e-6, atol 1e-9), and 5e-6 with `solver.norm = "max"`: a state closer to X∞ than
    /// this is closer than the integration can tell apart.
    pub fn default_steady_tolerance(&self) -> f64 {
        (STEADY_STOP_FACTOR * self.solver.local_error_bound(self.grid.cells, 0.5)).min(MAX_STEADY_STOP)
    }

    /// The time scale of the evolution, T = 1/(P·max(|K|, 1)): the sorting front crosses the
    /// layer in 1/(P|K|), and the last of the sorting takes of order 1/P (docs/model.md §8).
    pub fn evolution_time(&self) -> f64 {
        let co = self.physics.with_grains().coefficients();
        self.pace() / (co.p * co.k.abs().max(1.0))
    }

    /// Evolution variable per unit of τ at the fastest height: 1 in time; downstream the
    /// carrier u₀' at the top of the domain, whose layer reaches the far field last.
    fn pace(&self) -> f64 {
        let physics = self.physics.with_grains();
        physics.carrier(&physics.coefficients()).at(self.domain()[1])
    }

    /// The last time a run may reach: `time.end`, or else the safety bound [`MAX_HORIZON`]/P,
    /// far beyond the steady state at which such a run stops.
    pub fn horizon(&self) -> f64 {
        self.time.end.unwrap_or_else(|| MAX_HORIZON * self.pace() / self.physics.with_grains().coefficients().p)
    }

    /// When the run is expected to end: `time.end`, or else about when it reaches the steady
    /// state, the evolution time T (for progress bars).
    pub fn expected_end(&self) -> f64 {
        self.time.end.unwrap_or_else(|| self.evolution_time()).min(self.horizon())
    }

    /// Output times, starting with τ = 0 and ending with the [`Scene::horizon`].
    pub fn output_times(&self) -> Vec<f64> {
        let end = self.horizon();
        let mut times = vec![0.0];
        match (&self.time.outputs, self.time.output_count) {
            (Some(list), _) => times.extend(list.iter().copied().filter(|&t| t > 0.0 && t < end)),
            (None, count) => {
                let n = count.unwrap_or(DEFAULT_OUTPUT_COUNT);
                match (self.time.end, self.time.spacing) {
                    // The last is τ_end exactly, whatever rounding gives.
                    (Some(end), Spacing::Linear) => times.extend((1..n).map(|k| end * k as f64 / n as f64)),
                    (Some(end), Spacing::Log) => {
                        times.extend((1..n).map(|k| end * 10f64.powf(-4.0 * (n - k) as f64 / (n - 1) as f64)))
                    }
                    _ => {
                        let top = self.evolution_time().min(end);
                        let first = FIRST_CHANGE * top;
                        times.extend((1..=n).map(|k| match n {
                            1 => top,
                            _ => first * (top / first).powf((k - 1) as f64 / (n - 1) as f64),
                        }));
                        // Rounding must not put the last of them past the end.
                        times.retain(|&t| t < end);
                        let late = late_count(top, end);
                        times.extend(
                            (1..=late).map(|k| top * 10f64.powf(k as f64 / LATE_PER_DECADE)).filter(|&t| t < end),
                        );
                    }
                }
            }
        }
        times.push(end);
        times
    }

    /// The number of [`Scene::output_times`].
    pub fn output_time_count(&self) -> usize {
        match &self.time.outputs {
            Some(list) => {
                let end = self.horizon();
                2 + list.iter().filter(|&&t| t > 0.0 && t < end).count()
            }
            None => self.output_times().len(),
        }
    }
}

/// How many of the late output times, five a decade beyond `top`, lie before `end`: none when
/// either is not a finite positive number.
fn late_count(top: f64, end: f64) -> usize {
    let decades = (end / top).log10();
    if decades.is_finite() && decades > 0.0 {
        // At most MAX_HORIZON's ten decades beyond the slowest T, and a few more.
        (decades * LATE_PER_DECADE).ceil().min(1000.0) as usize
    } else {
        0
    }
}

/// `solver.method` given as BDF with its linear solver (`"bdf-band-sundials"`, one of the
/// names of [`Configuration`]) becomes `method` and `linear_solver`; a `linear_solver` given
/// beside it must agree.
fn split_configuration(solver: &mut toml::Table) -> Result<(), SceneError> {
    let Some(name) = solver.get("method").and_then(|m| m.as_str()) else { return Ok(()) };
    let Some(c) = Configuration::parse(name) else {
        let names: Vec<String> = Configuration::ALL.iter().map(|c| format!("{:?}", c.name())).collect();
        return Err(SceneError::Field {
            field: "solver.method".into(),
            message: format!(
                "unknown method {name:?}: one of {} (\"bdf\" takes solver.linear_solver)",
                names.join(", ")
            ),
        });
    };
    // A method's own name ("bdf", "adams", …) leaves `solver.linear_solver` as given.
    if name == c.method.name() {
        return Ok(());
    }
    let named = c.linear_solver.name();
    if solver.get("linear_solver").is_some_and(|v| v.as_str() != Some(named)) {
        return Err(SceneError::Conflict {
            field: "solver.method",
            other: "solver.linear_solver",
            why: "the method's name gives its linear solver: give the method as \"bdf\" beside solver.linear_solver",
        });
    }
    solver.insert("method".into(), c.method.name().into());
    solver.insert("linear_solver".into(), named.into());
    Ok(())
}

/// Parses the TOML text of a scene into its table, for [`apply_overrides`] and then
/// [`Scene::from_table`]; a syntax error is one line.
pub fn parse_table(text: &str) -> Result<toml::Table, SceneError> {
    text.parse().map_err(|e: toml::de::Error| SceneError::Syntax(toml_error(text, &e)))
}

/// A TOML parser's error on `text` in one line: where, what, and the start of the text there
/// (the parser's own message repeats the whole line, which may be megabytes long).
pub(crate) fn toml_error(text: &str, e: &toml::de::Error) -> String {
    /// Characters of the text shown at the error.
    const NEAR: usize = 40;
    let what = one_line(&e.message());
    let Some(start) = e.span().map(|s| s.start).filter(|&s| text.is_char_boundary(s)) else { return what };
    let (before, after) = text.split_at(start);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    let here = after.lines().next().unwrap_or("");
    let near: String = here.chars().take(NEAR).collect();
    let more = if here.chars().nth(NEAR).is_some() { "…" } else { "" };
    format!("line {line}, column {column}: {what} (at `{near}{more}`)")
}

/// Condenses a multi-line parser message to one line.
pub(crate) fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string().split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Deserialises `T` from a table; an error names the dotted path of its field.
fn typed<T: serde::de::DeserializeOwned>(table: toml::Table) -> Result<T, SceneError> {
    serde_path_to_error::deserialize(toml::Value::Table(table))
        .map_err(|e| SceneError::Field { field: e.path().to_string(), message: one_line(e.inner()) })
}

impl<'de> Deserialize<'de> for Scene {
    /// Any self-describing format with the layout of a TOML scene; not validated.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Scene, D::Error> {
        Scene::deserialize_table(toml::Table::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// Applies `key=value` (dotted keys for tables, e.g. `grid.cells=800`). The value is read
/// as TOML, and as a plain string when it is not valid TOML (`model=wet`).
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), SceneError> {
    let bad = |why: String| SceneError::Override { assignment: assignment.escape_debug().to_string(), why };
    if assignment.contains(['\n', '\r']) {
        // The value is parsed as one line of TOML: whatever follows a line break would be lost.
        return Err(bad("a line break is not allowed in key=value".into()));
    }
    let (key, raw) = assignment.split_once('=').ok_or_else(|| bad("expected key=value".into()))?;
    let raw = raw.trim();
    // A value that is not one TOML value (`wet`, `1 2`) is a plain string.
    let value = match format!("v = {raw}").parse::<toml::Table>().map(|mut t| (t.remove("v"), t.is_empty())) {
        Ok((Some(v), true)) => v,
        _ => toml::Value::String(raw.to_string()),
    };
    set_dotted(table, key.trim(), value).map_err(bad)
}

/// Applies overrides whose values are already typed (a binding's, say) to a scene table, as
/// `--set key=value` applies its value once read: each dotted key (`grid.cells`) is set,
/// creating the tables on its way. Nothing is validated until the table becomes a scene
/// ([`Scene::from_table`]).
pub fn apply_overrides<'v>(
    table: &mut toml::Table,
    overrides: impl IntoIterator<Item = (&'v str, toml::Value)>,
) -> Result<(), SceneError> {
    for (key, value) in overrides {
        let assignment = format!("{key}={value}");
        set_dotted(table, key, value).map_err(|why| SceneError::Override { assignment, why })?;
    }
    Ok(())
}

/// Sets a dotted key (`grid.cells`) in a scene table, creating intermediate tables.
pub(crate) fn set_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().filter(|k| !k.is_empty()).ok_or("empty key")?;
    let mut node = table;
    for part in parts {
        node = node
            .entry(part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{part}` is not a table"))?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_is_the_documented_default() {
        let s = Scene::embedded_default();
        assert_eq!(s.resolved(), Scene::default().resolved());
        assert_eq!(s.grid.cells, 200);
        assert_eq!(s.physics, Physics::default());
    }

    #[test]
    fn overrides_reach_nested_keys() {
        let s = Scene::from_toml(
            DEFAULT_SCENE,
            &["slope_deg=15".into(), "grid.cells=800".into(), "model=wet".into(), "domain=[0.2, 0.8]".into()],
        )
        .unwrap();
        assert_eq!(
            (s.physics.slope_deg, s.grid.cells, s.physics.model, s.domain()),
            (15.0, 800, crate::Model::Wet, [0.2, 0.8])
        );
    }

    #[test]
    fn typed_overrides_are_the_text_ones() {
        let text =
            ["slope_deg=15".into(), "grid.cells=800".into(), "model=wet".into(), "time.outputs=[1.0, 2.5]".into()];
        let mut table: toml::Table = DEFAULT_SCENE.parse().unwrap();
        let typed = [
            ("slope_deg", toml::Value::Integer(15)),
            ("grid.cells", toml::Value::Integer(800)),
            ("model", toml::Value::String("wet".into())),
            ("time.outputs", toml::Value::Array(vec![1.0.into(), 2.5.into()])),
        ];
        apply_overrides(&mut table, typed).unwrap();
        assert_eq!(Scene::from_table(table).unwrap(), Scene::from_toml(DEFAULT_SCENE, &text).unwrap());
        let mut table = toml::Table::new();
        let e = apply_overrides(&mut table, [("model", "dry".into()), ("model.x", 1.into())]).unwrap_err();
        assert_eq!(e.to_string(), "cannot apply --set model.x=1: `model` is not a table");
    }

    #[test]
    fn wet_default_domain_follows_the_model() {
        let s = Scene::from_toml("model = \"wet\"", &[]).unwrap();
        assert_eq!(s.domain(), [0.1, 0.9]);
        let s = Scene::from_toml(DEFAULT_SCENE, &["model=wet".into()]).unwrap();
        assert_eq!(s.domain(), [0.1, 0.9], "the embedded scene leaves the domain to the model");
    }

    #[test]
    fn output_times_start_at_zero_and_end_at_end() {
        let mut s = Scene::default();
        s.time.end = Some(6000.0);
        s.time.spacing = Spacing::Linear;
        s.time.output_count = Some(4);
        assert_eq!(s.output_times(), vec![0.0, 1500.0, 3000.0, 4500.0, 6000.0]);
        s.time.spacing = Spacing::Log;
        let t = s.output_times();
        assert_eq!(t.len(), 5);
        assert!((t[1] - 0.6).abs() < 1e-12 && t[4] == 6000.0);
        s.time.outputs = Some(vec![10.0, 20.0]);
        s.time.output_count = None;
        assert_eq!(s.output_times(), vec![0.0, 10.0, 20.0, 6000.0]);
    }
}
