//! Scene validation: every field against its allowed range, and the quantities derived from
//! several fields against what doubles can represent, with errors that name the field and
//! its range.
//!
//! The limits of the derived quantities were measured (docs/stability.md, "Bad input and
//! faults"): [`MIN_TIME`], [`MAX_HORIZON`], [`MAX_OUTPUTS`], [`MAX_PROFILE_VALUES`], [`MAX_DENSE_CELLS`],
//! [`MEAN_X_MARGIN`], [`SIZE_RATIO_RANGE`], [`MAX_SLIP_VELOCITY`], [`GRAIN_RANGE`] and
//! [`MAX_QUADRATURE_RATE`] here, and `model::G_RANGE`, `model::P_RANGE`, `model::MAX_VELOCITY`,
//! `model::MAX_STEADY_ROUNDING` and `discretise::MIN_CELL_WIDTH` where they are used.
//!
//! A scene is validated for what the command computes ([`Scope`]): a steady state has no
//! times, no solver and no profiles held over time.

mod blame;

use super::fields::{Field, Place};
use super::{CellSpacing, ProfileOutput, Scene};
use crate::discretise::{Grid, MIN_CELL_WIDTH};
use crate::model::{Evolution, Grains, Numbers, Physics};
use crate::solver::LinearSolver;
use crate::text;
use blame::blame;
use std::ops::Bound::{self, Excluded, Included, Unbounded};
use std::ops::RangeBounds;

/// Smallest positive time (output times, `solver.initial_step`). CVODE and ARKODE multiply
/// times by step sizes, which underflow below this: with τ_end = 1 and one output, a first
/// output at 1e-155 runs and one at 1e-158 fails with CV_ILL_INPUT ("tout too far back")
/// for every CVODE and ARKODE method.
pub const MIN_TIME: f64 = 1e-140;

/// Longest horizon τ_end, in units of 1/P: the steady state is reached within a few 1/P
/// (docs/model.md §8), and the stress grid runs to 10⁶/P. Far beyond, BDF's steps make γ‖J‖
/// of its Newton matrix I − γJ so large that the LU loses the conserved mean in rounding:
/// measured, CV_CONV_FAILURE from 10¹⁴/P at 10° and 40°, and without the projection onto the
/// mean conservation errors of 1e-10–1e-8 from 10¹²/P; up to 10¹⁰/P at most 2e-14.
pub const MAX_HORIZON: f64 = 1e10;

/// Most output times, listed or counted; each keeps a row of centroids.
pub const MAX_OUTPUTS: usize = 1_000_000;

/// Most profile values kept in memory with `output.profiles = "all"`: grid.cells × the number
/// of output times (τ = 0 included). X, c_A and c_B then take up to 240 MB together.
pub const MAX_PROFILE_VALUES: usize = 10_000_000;

/// Most cells for `bdf-dense`, whose N × N Jacobian and the LU of I − γJ take 16 N² bytes:
/// 256 MB at this limit.
pub const MAX_DENSE_CELLS: usize = 4000;

/// Most cells of any grid.
pub const MAX_CELLS: usize = 10_000_000;

/// |X̄| ≤ ½ − this: the minority fraction keeps at least this share of the layer's X range,
/// 10⁴ times the conservation error a run may have, so its centroid stays defined.
pub const MEAN_X_MARGIN: f64 = 1e-6;

/// r_A/r_B within this range: (r_B/r_A)³ enters the concentrations (docs/model.md §4), and
/// with c ≥ 10⁻¹⁰⁰ (see `model::G_RANGE`) each fraction's mass in a 10⁻¹⁴ cell stays a normal double.
pub const SIZE_RATIO_RANGE: [f64; 2] = [1e-50, 1e50];

/// |slip_velocity| at most this: a slip of 10⁶ √(g r_AB) (10⁵ m/s for 2 mm grains) is beyond
/// any flow, and within it velocities, transport and the distance travelled stay far from
/// overflow (with `model::MAX_VELOCITY` and [`MAX_QUADRATURE_RATE`]).
pub const MAX_SLIP_VELOCITY: f64 = 1e6;

/// Every field of `[grains]` within this range in its SI unit (m, kg/m³, m/s²): the scales
/// back to seconds and metres, √(r_AB/g), √(g r_AB), h √(g r_AB) and r_AB, then stay within
/// 10⁻¹⁰⁰…10¹⁰⁰, so that times, velocities, transport and distances in SI units are finite.
pub const GRAIN_RANGE: [f64; 2] = [1e-50, 1e50];

/// Largest rate of the distance quadrature over `solver.atol`: CVODES weighs the rate ū by
/// 1/atol when the distance is still 0, and a weighted rate past the largest double (1.8e308)
/// fails the first step (measured: ū = 10¹⁰ with atol = 10⁻³⁰⁰, and 10³⁰⁰ with 10⁻⁹, fail
/// with CV_BAD_T; 10⁸ and 10²⁹⁹ run).
pub const MAX_QUADRATURE_RATE: f64 = 1e300;

/// What a scene is validated for: what the command will compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// A time integration (`run`, and every command that runs a scene): every field.
    Run,
    /// The closed-form steady state on the grid (`steady`): the physics and the grid; the
    /// times, the solver and the profiles over time are not used, so not checked.
    Steady,
}

/// Why a scene was refused. Each message is one line naming the field; what it repeats of
/// the input is at most [`text::ECHO_LIMIT`] characters of each part.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// The text is not valid TOML.
    #[error("scene is not valid TOML: {}", text::echo(.0))]
    Syntax(String),
    /// A key is unknown or has the wrong type.
    #[error("scene field `{}`: {}", text::echo(field), text::echo_quoted(message))]
    Field {
        /// Dotted path of the field (`.` for the top level).
        field: String,
        /// The parser's message.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("scene field `{field}` = {} is out of range: allowed {allowed}", text::echo(value))]
    Range {
        /// Dotted field name.
        field: &'static str,
        /// The value given.
        value: String,
        /// The allowed range.
        allowed: String,
    },
    /// A quantity derived from the scene is not a usable double although every field passed
    /// validation. Validation's own checks of the derived quantities are meant to leave this
    /// unused; it is the typed error of the paths that would otherwise panic or return NaN.
    #[error("scene cannot be computed in floating point: {what} (it depends on {fields})")]
    NotComputable {
        /// What could not be computed.
        what: String,
        /// The fields it depends on.
        fields: &'static str,
    },
    /// Two fields that exclude each other were both given.
    #[error("scene fields `{field}` and `{other}` cannot both be given: {why}")]
    Conflict {
        /// The field given first in the scene's order of keys.
        field: &'static str,
        /// The field it excludes.
        other: &'static str,
        /// Why.
        why: &'static str,
    },
    /// A `--set` assignment could not be applied.
    #[error("cannot apply --set {}: {}", text::echo(assignment), text::echo_quoted(why))]
    Override {
        /// The assignment as given.
        assignment: String,
        /// What is wrong with it.
        why: String,
    },
}

impl SceneError {
    pub(crate) fn not_computable(what: String, fields: &'static str) -> SceneError {
        SceneError::NotComputable { what, fields }
    }
}

/// A field's value as a range error repeats it.
trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    /// Every digit, as given: the value must read as the one refused, and `{:?}` keeps it
    /// short (an exponent when large or small).
    fn shown(&self) -> String {
        format!("{self:?}")
    }
}

/// Integers and booleans as written.
macro_rules! shown_as_written {
    ($($t:ty),*) => {$(
        impl Shown for $t {
            fn shown(&self) -> String {
                self.to_string()
            }
        }
    )*};
}

shown_as_written!(usize, u32, u64, bool);

impl Shown for &str {
    fn shown(&self) -> String {
        format!("{:?}", text::echo(self))
    }
}

impl Shown for [f64; 2] {
    fn shown(&self) -> String {
        format!("[{}, {}]", self[0].shown(), self[1].shown())
    }
}

impl Shown for &[f64] {
    /// A few of the values, and how many there are.
    fn shown(&self) -> String {
        const SHOWN: usize = 6;
        let first: Vec<String> = self.iter().take(SHOWN).map(Shown::shown).collect();
        match self.len() {
            n if n <= SHOWN => format!("[{}]", first.join(", ")),
            n => format!("[{}, … ({n} times)]", first.join(", ")),
        }
    }
}

fn range(field: &'static str, value: impl Shown, allowed: impl Into<String>) -> SceneError {
    SceneError::Range { field, value: value.shown(), allowed: allowed.into() }
}

/// Checks that `v` is finite and within `bounds` (NaN never is).
fn within(field: &'static str, v: f64, bounds: (Bound<f64>, Bound<f64>)) -> Result<(), SceneError> {
    if v.is_finite() && bounds.contains(&v) {
        return Ok(());
    }
    Err(range(field, v, format!("a finite number in {}", interval(bounds))))
}

/// `bounds` as an interval, "[lo, hi)" say.
fn interval(bounds: (Bound<f64>, Bound<f64>)) -> String {
    let lo = match bounds.0 {
        Included(lo) => format!("[{}", number(lo)),
        Excluded(lo) => format!("({}", number(lo)),
        Unbounded => "(−∞".into(),
    };
    let hi = match bounds.1 {
        Included(hi) => format!("{}]", number(hi)),
        Excluded(hi) => format!("{})", number(hi)),
        Unbounded => "∞)".into(),
    };
    format!("{lo}, {hi}")
}

fn positive(field: &'static str, v: f64) -> Result<(), SceneError> {
    within(field, v, POSITIVE)
}

/// The range of a physical field, as validation checks it.
pub type FieldRange = (Bound<f64>, Bound<f64>);

/// `alpha`, `mass_ratio` and `depth_ratio`: positive.
pub const POSITIVE: FieldRange = (Excluded(0.0), Unbounded);
/// `slope_deg`: (0°, 90°).
pub const SLOPE_DEG_RANGE: FieldRange = (Excluded(0.0), Excluded(90.0));
/// `restitution`: (0, 1); e = 1 makes G = 0: elastic grains have no dense collisional layer in this model.
pub const RESTITUTION_RANGE: FieldRange = (Excluded(0.0), Excluded(1.0));
/// `max_concentration`: (0.49, 0.7405].
pub const MAX_CONCENTRATION_RANGE: FieldRange = (Excluded(0.49), Included(0.7405));
/// `size_ratio`: [`SIZE_RATIO_RANGE`].
pub const SIZE_RATIO_BOUNDS: FieldRange = (Included(SIZE_RATIO_RANGE[0]), Included(SIZE_RATIO_RANGE[1]));
/// `slip_velocity`: |u₀'| ≤ [`MAX_SLIP_VELOCITY`].
pub const SLIP_VELOCITY_RANGE: FieldRange = (Included(-MAX_SLIP_VELOCITY), Included(MAX_SLIP_VELOCITY));
/// `mean_x`: |X̄| ≤ ½ − [`MEAN_X_MARGIN`].
pub const MEAN_X_RANGE: FieldRange = (Included(MEAN_X_MARGIN - 0.5), Included(0.5 - MEAN_X_MARGIN));
/// Every field of `[grains]`: [`GRAIN_RANGE`].
pub const GRAIN_BOUNDS: FieldRange = (Included(GRAIN_RANGE[0]), Included(GRAIN_RANGE[1]));

impl Scene {
    /// Checks every field, then the quantities derived from several of them, for a time
    /// integration ([`Scope::Run`]); the first violation is returned.
    pub fn validate(&self) -> Result<(), SceneError> {
        self.validate_for(Scope::Run)
    }

    /// Checks the fields that what `scope` computes uses, then the quantities derived from
    /// them; the first violation is returned.
    pub fn validate_for(&self, scope: Scope) -> Result<(), SceneError> {
        let run = scope == Scope::Run;
        self.validate_physics_fields()?;
        if let (Some(eps), true) = (self.accuracy, run) {
            within("accuracy", eps, (Excluded(0.0), Excluded(1.0)))?;
        }
        let [zb, zt] = self.domain();
        if !(2..=MAX_CELLS).contains(&self.grid.cells) {
            return Err(range("grid.cells", self.grid.cells, format!("an integer in [2, {MAX_CELLS}]")));
        }
        if let Some(w) = self.grid.cluster_width {
            within("grid.cluster_width", w, (Included(super::MIN_CLUSTER_WIDTH), Included(1.0)))?;
        }
        within("grid.cluster_fraction", self.grid.cluster_fraction, (Excluded(0.0), Excluded(1.0)))?;
        if run {
            self.validate_time()?;
            self.validate_solver()?;
            if self.solver.configuration().linear_solver == LinearSolver::Dense && self.grid.cells > MAX_DENSE_CELLS {
                return Err(dense_cells(self.grid.cells));
            }
        }
        let cells = self.grid.cells as f64;
        if (zt - zb) / cells < MIN_CELL_WIDTH {
            return Err(range(
                "domain",
                [zb, zt],
                format!(
                    "z_t − z_b ≥ grid.cells × {MIN_CELL_WIDTH:e} = {:e}: narrower cells cannot be resolved in doubles \
                     (their faces and centres merge, and rates ∝ 1/Δz overflow)",
                    cells * MIN_CELL_WIDTH
                ),
            ));
        }
        // Derived quantities must be usable, whatever combination of valid fields gave them.
        let physics = self.physics.with_grains();
        let numbers = physics.numbers().map_err(|limit| blame(&physics, &limit))?;
        if run {
            self.validate_run(&physics, &numbers)?;
        }
        self.validate_cluster(&numbers)
    }

    /// What only a time integration derives: its horizon, first output and step, the profiles
    /// it holds in memory, and the distance quadrature.
    fn validate_run(&self, physics: &Physics, numbers: &Numbers) -> Result<(), SceneError> {
        let longest = MAX_HORIZON * self.pace() / numbers.coefficients.p;
        let end = self.time.end.unwrap_or(longest);
        if end > longest {
            return Err(range(
                "time.end",
                end,
                format!(
                    "τ_end ≤ {MAX_HORIZON:e}/P = {longest:.3e} for these physics (P = {:.3e}): the steady state is \
                     reached within a few 1/P, and far beyond it the Newton solves lose the conserved mean in rounding",
                    numbers.coefficients.p
                ),
            ));
        }
        // At most the horizon, which without `time.end` depends on P.
        if let Some(h) = self.solver.initial_step {
            within("solver.initial_step", h, (Included(MIN_TIME), Included(end)))?;
        }
        self.validate_first_output()?;
        self.validate_memory()?;
        let integrated =
            self.output.transport && self.solver.method.info().quadratures && physics.distance_integrated();
        let fastest = physics.fastest_velocity(&numbers.coefficients);
        let atol = self.solver.atol;
        if integrated && fastest / atol > MAX_QUADRATURE_RATE {
            return Err(range(
                "solver.atol",
                atol,
                format!(
                    "at least max |u'|/{MAX_QUADRATURE_RATE:e} = {:e} with output.transport = true: the distance \
                     quadrature weighs the velocity, up to {} here, by 1/atol; or output.transport = false",
                    fastest / MAX_QUADRATURE_RATE,
                    text::number(fastest)
                ),
            ));
        }
        Ok(())
    }

    /// Every numeric field of the physics against its range: those of `[grains]` when it is
    /// given, else the ratios it would give.
    fn validate_physics_fields(&self) -> Result<(), SceneError> {
        let p = &self.physics;
        let given = p.grains.is_some();
        for field in Field::all() {
            let v = field.get(p);
            match field.place {
                Place::Physics { .. } if given && field.from_grains.is_some() => {}
                Place::Physics { .. } => within(field.key, v, field.range)?,
                Place::Grains { unit, .. } if given && !(v.is_finite() && field.range.contains(&v)) => {
                    return Err(range(field.key, v, format!("a number in {} {unit}", interval(field.range))));
                }
                Place::Grains { .. } => {}
            }
        }
        if let Some(g) = &p.grains {
            validate_grain_ratios(g)?;
        }
        if p.evolution == Evolution::Downstream && p.slip_velocity < 0.0 {
            let allowed = format!(
                "[0, {MAX_SLIP_VELOCITY:e}] with evolution = \"downstream\": every height must move downstream"
            );
            return Err(range("slip_velocity", p.slip_velocity, allowed));
        }
        let [zb, zt] = self.domain();
        within("domain", zb, (Included(0.0), Excluded(1.0)))?;
        within("domain", zt, (Excluded(0.0), Included(1.0)))?;
        if zb >= zt {
            return Err(range("domain", [zb, zt], "[z_b, z_t] with 0 ≤ z_b < z_t ≤ 1"));
        }
        Ok(())
    }

    /// A clustered grid's smallest cells, predicted before it is built, must be resolvable.
    fn validate_cluster(&self, numbers: &Numbers) -> Result<(), SceneError> {
        let g = &self.grid;
        let k = numbers.coefficients.k;
        let interface = crate::model::interface_height(numbers.constant, k, self.domain());
        let (CellSpacing::Clustered, Some(z)) = (g.spacing, interface) else { return Ok(()) };
        let width = self.cluster_width(z);
        let smallest = Grid::clustered_smallest_cell(self.domain(), g.cells, z, width, g.cluster_fraction);
        // The prediction is the continuum limit of the cell density; the margin covers its error.
        let needed = 1.25 * MIN_CELL_WIDTH;
        if smallest >= needed {
            return Ok(());
        }
        let most = (g.cells as f64 * smallest / needed).floor();
        Err(range(
            "grid.cells",
            g.cells,
            format!(
                "at most {most} cells for this cluster (width {width:e}, fraction {}): its smallest cells would be \
                 {smallest:.2e} wide, below the {MIN_CELL_WIDTH:e} doubles resolve; or widen grid.cluster_width",
                g.cluster_fraction
            ),
        ))
    }

    fn validate_time(&self) -> Result<(), SceneError> {
        let t = &self.time;
        if let Some(end) = t.end {
            positive("time.end", end)?;
        }
        if t.end.is_none() && t.spacing != super::Spacing::Auto {
            return Err(range(
                "time.spacing",
                t.spacing.name(),
                "\"auto\" without time.end, whose end is not known before the run (\"linear\" and \"log\" need it)",
            ));
        }
        // Without an end, listed times may lie anywhere before the horizon, checked with P.
        let end = t.end.unwrap_or(f64::MAX);
        if let (Some(_), Some(n)) = (&t.outputs, t.output_count) {
            return Err(range("time.output_count", n, "absent when time.outputs is given"));
        }
        if let Some(list) = &t.outputs {
            if list.len() > MAX_OUTPUTS {
                return Err(SceneError::Range {
                    field: "time.outputs",
                    value: format!("a list of {} times", list.len()),
                    allowed: format!("at most {MAX_OUTPUTS} times"),
                });
            }
            for &v in list {
                within("time.outputs", v, (Included(0.0), Included(end)))?;
                if v > 0.0 && v < MIN_TIME {
                    return Err(range("time.outputs", v, format!("0 or times ≥ {MIN_TIME:e}, {TIME_FLOOR}")));
                }
            }
            if let Some(i) = list.windows(2).position(|w| w[0] >= w[1]) {
                return Err(range(
                    "time.outputs",
                    list.as_slice(),
                    format!(
                        "strictly increasing times: time {} ({}) is not after time {} ({})",
                        i + 2,
                        list[i + 1].shown(),
                        i + 1,
                        list[i].shown()
                    ),
                ));
            }
        }
        if let Some(n) = t.output_count {
            if !(1..=MAX_OUTPUTS).contains(&n) {
                return Err(range("time.output_count", n, format!("an integer in [1, {MAX_OUTPUTS}]")));
            }
        }
        if let Some(p) = t.stop_at_progress {
            within("time.stop_at_progress", p, (Excluded(0.0), Excluded(1.0)))?;
        }
        if let Some(tol) = t.stop_at_steady {
            within("time.stop_at_steady", tol, (Excluded(0.0), Excluded(0.5)))?;
        }
        Ok(())
    }

    fn validate_solver(&self) -> Result<(), SceneError> {
        let s = &self.solver;
        within("solver.rtol", s.rtol, (Excluded(0.0), Excluded(1.0)))?;
        within("solver.atol", s.atol, (Excluded(0.0), Excluded(1.0)))?;
        let info = s.method.info();
        let limit = info.max_order;
        if s.linear_solver != LinearSolver::Band && !info.implicit {
            return Err(range(
                "solver.linear_solver",
                s.linear_solver.name(),
                format!("\"band\" (unset) for {}, which solves no linear system", s.method),
            ));
        }
        if let Some(q) = s.max_order {
            if info.fixed_order && q != limit {
                return Err(range("solver.max_order", q, format!("{limit}, the fixed order of {}", s.method)));
            }
            if q < 1 || q > limit {
                return Err(range("solver.max_order", q, format!("an integer in [1, {limit}] for {}", s.method)));
            }
        }
        if s.max_steps < 1 {
            return Err(range("solver.max_steps", s.max_steps, "an integer ≥ 1"));
        }
        if s.stability_limit_detection && !info.implicit {
            return Err(range(
                "solver.stability_limit_detection",
                true,
                format!("false for {} (it applies to BDF)", s.method),
            ));
        }
        if let Some(k) = s.jacobian_steps {
            if !info.implicit {
                return Err(range("solver.jacobian_steps", k, format!("unset for {} (it applies to BDF)", s.method)));
            }
            if k < 1 {
                return Err(range("solver.jacobian_steps", k, "an integer ≥ 1"));
            }
        }
        if s.norm != crate::solver::Norm::Rms && !info.error_test {
            return Err(range(
                "solver.norm",
                s.norm.name(),
                "\"rms\" for explicit-fixed (it has no error test; its tolerances are unused)",
            ));
        }
        if let Some(w) = s.max_seconds {
            within("solver.max_seconds", w, (Excluded(0.0), Unbounded))?;
        }
        Ok(())
    }

    /// The earliest of the counted output times ([`Scene::output_times`]), which are distinct:
    /// their ratios are at least 1 + 10⁻⁶ for up to [`MAX_OUTPUTS`] of them.
    fn validate_first_output(&self) -> Result<(), SceneError> {
        if self.time.outputs.is_some() {
            return Ok(());
        }
        let first = self.output_times().get(1).copied().unwrap_or(0.0);
        if first >= MIN_TIME {
            return Ok(());
        }
        let allowed = format!("values whose first output time ({first:.3e} here) is ≥ {MIN_TIME:e}, {TIME_FLOOR}");
        Err(match self.time.end {
            Some(end) => range("time.end", end, allowed),
            None => range("time.outputs", "none", format!("listed times: the evolution is too fast for {allowed}")),
        })
    }

    /// What a run holds in memory besides its state: the profiles.
    fn validate_memory(&self) -> Result<(), SceneError> {
        let cells = self.grid.cells;
        let times = self.output_time_count();
        if self.output.profiles == ProfileOutput::All && cells.saturating_mul(times) > MAX_PROFILE_VALUES {
            let list = match (&self.time.outputs, self.time.end) {
                (Some(_), _) => "time.outputs",
                (None, Some(_)) => "time.output_count",
                // Up to the safety horizon: how soon the steady stop comes is not known before.
                (None, None) => "time.output_count up to the horizon 1e10/P of a run without time.end",
            };
            return Err(range(
                "grid.cells",
                cells,
                format!(
                    "grid.cells × the {times} output times of {list} ≤ {MAX_PROFILE_VALUES} with output.profiles = \
                     \"all\", the profiles held in memory: fewer cells or outputs, or output.profiles = \"final\""
                ),
            ));
        }
        Ok(())
    }
}

fn dense_cells(cells: usize) -> SceneError {
    range(
        "grid.cells",
        cells,
        format!(
            "at most {MAX_DENSE_CELLS} with solver.method = \"bdf-dense\", whose N × N matrices take 16 N² bytes (the \
             band methods need none)"
        ),
    )
}

/// The ratios that the fields of `[grains]` give against the ranges of the ratio fields,
/// reported on the grain field that sets each ratio, in metres and kg/m³.
fn validate_grain_ratios(g: &Grains) -> Result<(), SceneError> {
    let [lo, hi] = SIZE_RATIO_RANGE.map(|r| r * g.diameter_b);
    if !(lo..=hi).contains(&g.diameter_a) {
        return Err(range(
            "grains.diameter_a",
            g.diameter_a,
            format!(
                "[{}, {}] m with grains.diameter_b = {} m: r_A/r_B = d_A/d_B within [{:e}, {:e}]",
                number(lo),
                number(hi),
                g.diameter_b,
                SIZE_RATIO_RANGE[0],
                SIZE_RATIO_RANGE[1]
            ),
        ));
    }
    let m = g.mass_ratio();
    if !(m > 0.0 && m.is_finite()) {
        return Err(range(
            "grains.density_a",
            g.density_a,
            format!("values in kg/m³ that give a finite positive m_A/m_B = ρ_A d_A³/(ρ_B d_B³), here {m:e}"),
        ));
    }
    let d = g.depth_ratio();
    if !(d > 0.0 && d.is_finite()) {
        return Err(range(
            "grains.depth",
            g.depth,
            format!("values in m that give a finite positive h/r_AB = 2h/(d_A + d_B), here {d:e}"),
        ));
    }
    Ok(())
}

/// Why output times have a floor, for the messages that enforce it.
const TIME_FLOOR: &str = "below which CVODE's and ARKODE's products of times and steps underflow";

/// A number as short as Rust writes it, in exponent form when far from 1.
pub(crate) fn number(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error(text: &str) -> String {
        Scene::from_toml(text, &[]).unwrap_err().to_string()
    }

    /// Issue #2, test 8: each bad scene names its field.
    #[test]
    fn bad_scenes_name_their_field() {
        for (text, field) in [
            ("[grid]\ncells = 1", "grid.cells"),
            ("[grid]\ncells = 0", "grid.cells"),
            ("[grid]\ncells = -3", "grid.cells"),
            ("slope_deg = 0", "slope_deg"),
            ("slope_deg = 90", "slope_deg"),
            ("slope_deg = -5", "slope_deg"),
            ("restitution = 0", "restitution"),
            ("restitution = 1.2", "restitution"),
            ("size_ratio = 0", "size_ratio"),
            ("size_ratio = -1.1", "size_ratio"),
            ("slope_deg = nan", "slope_deg"),
            ("mass_ratio = inf", "mass_ratio"),
            ("slope = 25", "slope"),
            ("[grid]\nsize = 3", "size"),
            ("[grid]\nspacing = \"log\"", "grid.spacing"),
            ("[grid]\ncluster_width = 0", "grid.cluster_width"),
            ("[grid]\ncluster_width = 1e-8", "grid.cluster_width"),
            ("[grid]\ncluster_width = nan", "grid.cluster_width"),
            ("[grid]\ncluster_fraction = 1", "grid.cluster_fraction"),
            ("[grid]\ncluster_fraction = -0.5", "grid.cluster_fraction"),
            ("domain = [0.0, 1.5]", "domain"),
            ("domain = [-0.1, 0.9]", "domain"),
            ("domain = [0.8, 0.2]", "domain"),
            ("[solver]\nmethod = \"rk4\"", "solver.method"),
            ("[time]\nend = 10\noutputs = [5, 20]", "time.outputs"),
            ("[solver]\nnorm = \"l2\"", "solver.norm"),
            ("[solver]\nmethod = \"explicit-fixed\"\nnorm = \"max\"", "solver.norm"),
        ] {
            let e = error(text);
            assert!(e.contains(field), "{text:?} gave {e:?}, which does not name {field}");
            assert!(!e.contains('\n'), "{e:?} is not one line");
        }
        assert!(error("slope_deg = 95").contains("(0, 90)"));
        assert!(error("[grid]\ncells = 1").contains("[2, 10000000]"));
    }

    fn set(overrides: &[&str]) -> Result<Scene, SceneError> {
        Scene::from_toml("", &overrides.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    /// Issue 10: physics whose derived numbers cannot be computed is refused, naming the field
    /// at fault (not always slope_deg) and the range of it that works with the others as given.
    #[test]
    fn derived_limits_name_the_field_at_fault() {
        for (overrides, field, says) in [
            (&["slope_deg=1"][..], "slope_deg", "round X∞"),
            (&["slope_deg=6", "size_ratio=1e5"], "slope_deg", "round X∞"),
            (&["size_ratio=1e9"], "size_ratio", "round X∞"),
            (&["alpha=1e300"], "alpha", "G = 0"),
            (&["alpha=1e-300"], "alpha", "G = inf"),
            (&["depth_ratio=1e300"], "depth_ratio", "P = 0"),
            (&["slope_deg=89.99999999"], "slope_deg", "P = "),
            (&["size_ratio=1e6", "mean_x=-0.3"], "mean_x", "1 + 3 X̄ (δr + δm)"),
            (&["max_concentration=0.49000000000000005", "coefficients=full", "slope_deg=0.2"], "slope_deg", ""),
        ] {
            let e = set(overrides).unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")) && e.contains(says), "{overrides:?} gave {e}");
            assert!(e.contains("with the other fields as given") && !e.contains('\n'), "{e}");
        }
    }

    /// The range the message gives is the range that works: its ends pass, and just past the
    /// lower end fails.
    #[test]
    fn the_working_range_is_the_one_given() {
        for (overrides, field) in
            [(&["slope_deg=1"][..], "slope_deg"), (&["alpha=1e300"], "alpha"), (&["depth_ratio=1e300"], "depth_ratio")]
        {
            let e = set(overrides).unwrap_err().to_string();
            let allowed = e.split("allowed [").nth(1).and_then(|r| r.split(']').next()).unwrap();
            let (lo, hi) = allowed.split_once(", ").unwrap();
            let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
            // A horizon short enough for every P in the range (MAX_HORIZON is checked apart).
            let with = |v: f64| {
                let mut o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
                o.extend([format!("{field}={v:e}"), "time.end=1e-120".into()]);
                Scene::from_toml("", &o)
            };
            assert!(with(lo).is_ok() && with(hi).is_ok(), "{e}: [{lo}, {hi}]");
            assert!(with(lo * 0.997).is_err() && with(hi * 1.003).is_err(), "{e}");
        }
        assert!(set(&["slope_deg=2.4"]).is_ok() && set(&["slope_deg=2.2"]).is_err(), "the documented 2.3° limit");
    }

    /// Issue 10, reproducers 4–6: times the integrator cannot resolve, domains narrower than
    /// their cells, and what a run would hold in memory.
    #[test]
    fn unresolvable_times_domains_and_sizes_name_their_fields() {
        for (overrides, field) in [
            (&["time.end=100", "time.outputs=[5e-324]"][..], "time.outputs"),
            (&["time.end=100", "time.outputs=[1e-300]"], "time.outputs"),
            (&["solver.initial_step=1e-300"], "solver.initial_step"),
            (&["solver.jacobian_steps=0"], "solver.jacobian_steps"),
            (&["solver.jacobian_steps=5", "solver.method=\"adams\""], "solver.jacobian_steps"),
            (&["time.end=1e-200"], "time.end"),
            (&["time.end=1e-137", "time.spacing=\"log\""], "time.end"),
            (&["time.end=6000", "depth_ratio=1e-10"], "time.end"),
            (&["time.spacing=\"log\""], "time.spacing"),
            (&["time.end=1.4e14"], "time.end"),
            (&["domain=[0.5, 0.5000000000000001]"], "domain"),
            (&["model=wet", "domain=[0.9999999999999999, 1.0]"], "domain"),
            (&["grid.cells=200000"], "grid.cells"),
            (&["grid.cells=5000", "solver.method=\"bdf-dense\""], "grid.cells"),
            (
                &[
                    "domain=[0.5, 0.50000011]",
                    "grid.cells=10000000",
                    "grid.spacing=\"clustered\"",
                    "output.profiles=\"final\"",
                ],
                "grid.cells",
            ),
        ] {
            let e = set(overrides).unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")) && !e.contains('\n'), "{overrides:?} gave {e}");
        }
        let e = set(&["grid.cells=200000"]).unwrap_err().to_string();
        assert!(e.contains("time.output_count") && e.contains("10000000"), "{e}");
        assert!(set(&["time.end=100", "time.outputs=[1e-140]"]).is_ok());
        let linear = |cells: &str| set(&["time.end=6000", "time.spacing=\"linear\"", cells]);
        assert!(linear("grid.cells=163934").is_ok() && linear("grid.cells=163935").is_err(), "163934 × 61 ≤ 10⁷");
        let mut long = Scene::default();
        long.time.outputs = Some((1..=MAX_OUTPUTS + 1).map(|k| k as f64 * 1e-3).collect());
        long.time.end = Some(1e4);
        long.output.profiles = ProfileOutput::None;
        assert!(long.validate().unwrap_err().to_string().contains("`time.outputs`"));
    }

    #[test]
    fn malformed_toml_is_a_syntax_error() {
        let e = error("slope_deg = = 3");
        assert!(e.starts_with("scene is not valid TOML") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn bad_override_is_explained() {
        let e = Scene::from_toml("", &["grid=3".into(), "grid.cells=5".into()]).unwrap_err().to_string();
        assert!(e.contains("`grid` is not a table"), "{e}");
        let e = Scene::from_toml("", &["slope_deg".into()]).unwrap_err().to_string();
        assert!(e.contains("key=value"), "{e}");
        // The rest of a value after a line break would be lost.
        let e = Scene::from_toml("", &["slope_deg=15\ngrid.cells=3".into()]).unwrap_err().to_string();
        assert!(e.contains("slope_deg=15\\ngrid.cells=3") && e.contains("line break") && !e.contains('\n'), "{e}");
    }
}
