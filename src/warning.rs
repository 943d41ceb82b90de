//! Warnings: physics outside the range where the model's closures hold, and requests that do
//! not do what they seem to. A warned scene still runs.

use crate::model::C_VALID_MIN;
use crate::text;
use serde::{Serialize, Serializer};
use std::fmt;

/// Something a user should know about a scene or its run; files hold its text.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// c from inverting G(c) is below [`C_VALID_MIN`], where the dense radial distribution
    /// function no longer holds.
    LowConcentration {
        /// c at the bed.
        c: f64,
        /// The slope, degrees.
        slope_deg: f64,
    },
    /// The full closure is evaluated at a depth-averaged c below [`C_VALID_MIN`].
    FullClosureLowConcentration {
        /// The concentration the closure is evaluated at.
        c: f64,
    },
    /// e is close to the restitution at which mass sorting changes sign.
    NearMassSignChange {
        /// e.
        restitution: f64,
        /// The restitution of the sign change.
        sign_change: f64,
    },
    /// A size ratio beyond the source's tested range.
    SizeRatioUntested {
        /// r_A/r_B.
        size_ratio: f64,
    },
    /// K = 0: nothing sorts.
    NoDrift,
    /// `time.stop_at_progress` cannot apply, because progress is undefined when nothing sorts.
    StopAtProgressIgnored,
    /// A clustered grid was asked for, but the steady state has no interface in the domain.
    ClusteredWithoutInterface,
    /// Only the final profile is kept; if that is the sorted state, the closed form gives it.
    OnlyFinalProfile,
    /// The scene's `accuracy` was not applied: a plain run (or a sweep's or a sensitivity's)
    /// does not refine itself; [`crate::Run::accuracy`], `run --accuracy` and Python's `simulate` do.
    AccuracyNotApplied,
    /// The run reached `time.end` before sorting was done.
    SortingIncomplete {
        /// The sorting progress at the end.
        progress: f64,
        /// τ_end.
        tau_end: f64,
    },
    /// The sorted interface of the discrete steady state spans fewer than
    /// 8 cells: the profile and the times near the end are not resolved.
    UnresolvedInterface {
        /// Cells across the interface (0.05 < X∞ + ½ < 0.95).
        cells: usize,
        /// Its width in z, from the closed form: about 5.9 (1 − z*)/|K|.
        width: f64,
        /// The uniform grid.cells that put 8 cells across it.
        uniform: usize,
        /// Whether this scene may have that many uniform cells.
        uniform_allowed: Allowed,
        /// The fewest grid.cells of a clustered grid (at the default `grid.cluster_width`)
        /// that resolve it, counted on its discrete steady state; `None` when none the scene
        /// allows does.
        clustered: Option<usize>,
    },
}

/// Whether a scene may have the grid a warning advises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Allowed {
    /// As it is.
    Yes,
    /// With `output.profiles = "final"`: every profile would not fit in memory
    /// (`scene::MAX_PROFILE_VALUES`).
    WithFinalProfile,
    /// No: more than `scene::MAX_CELLS`.
    TooManyCells,
    /// No: another limit of the scene (`bdf-dense`'s cells, the smallest cell).
    No,
}

/// Fewer cells than this across the sorted interface draw [`Warning::UnresolvedInterface`]:
/// with so few, the interface's shape and the late progress times are set by the grid.
pub const MIN_INTERFACE_CELLS: usize = 8;

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Warning::LowConcentration { c, slope_deg } => write!(
                f,
                "c = {c:.4} < {C_VALID_MIN}: the dense radial distribution function G(c) used to find c holds only \
                 for {C_VALID_MIN} ≤ c < c_M (slope {}° is steep for these grains)",
                text::number(slope_deg)
            ),
            Warning::FullClosureLowConcentration { c } => write!(
                f,
                "the full coefficients are evaluated at the depth-averaged c = {c:.4} < {C_VALID_MIN}, outside the \
                 range of G(c)"
            ),
            Warning::NearMassSignChange { restitution, sign_change } => write!(
                f,
                "restitution {} is within 0.02 of e = {sign_change:.4}, where mass sorting changes sign: \
                 its direction is sensitive to e here",
                text::number(restitution)
            ),
            Warning::SizeRatioUntested { size_ratio } => {
                write!(
                    f,
                    "size ratio {} is beyond 1.4, the largest the source's model was tested at",
                    text::number(size_ratio)
                )
            }
            Warning::NoDrift => f.write_str("K = 0: the grains are kinetically identical and do not sort"),
            Warning::StopAtProgressIgnored => {
                f.write_str("stop_at_progress is ignored: nothing sorts, so progress is undefined")
            }
            Warning::ClusteredWithoutInterface => f.write_str(
                "grid.spacing = \"clustered\": the steady state has no interface inside the domain, so the grid is \
                 uniform",
            ),
            Warning::OnlyFinalProfile => f.write_str(
                "only the final profile is requested: if that is the sorted state, the closed-form steady state \
                 gives it with no time integration",
            ),
            Warning::AccuracyNotApplied => f.write_str(
                "accuracy is not applied to this run: grainsort run and Python's simulate refine to it, as does the \
                 library's Run::accuracy",
            ),
            Warning::SortingIncomplete { progress, tau_end } => write!(
                f,
                "sorting is only {:.1} % done at time.end = {}: set a later time.end (or \
                 time.stop_at_steady with a long one) for the sorted state",
                100.0 * progress,
                text::number(tau_end)
            ),
            Warning::UnresolvedInterface { cells, width, uniform, uniform_allowed, clustered } => {
                write!(
                    f,
                    "the sorted interface spans {cells} cell(s), fewer than {MIN_INTERFACE_CELLS}, of its width {}: ",
                    text::sig(width, 2)
                )?;
                match clustered {
                    Some(n) => write!(f, "set grid.spacing = \"clustered\" with grid.cells = {n}")?,
                    None => f.write_str("no clustered grid this scene allows resolves it")?,
                }
                let most = crate::scene::MAX_CELLS;
                match uniform_allowed {
                    Allowed::Yes => {
                        write!(f, "; or uniform grid.cells = {uniform}, which put {MIN_INTERFACE_CELLS} across it")
                    }
                    Allowed::WithFinalProfile => write!(
                        f,
                        "; or uniform grid.cells = {uniform}, which put {MIN_INTERFACE_CELLS} across it, with \
                         output.profiles = \"final\" (every profile would not fit in memory)"
                    ),
                    Allowed::TooManyCells => write!(
                        f,
                        "; {MIN_INTERFACE_CELLS} uniform cells across it would take grid.cells = {uniform}, more than \
                         the {most} a grid may have"
                    ),
                    Allowed::No => write!(
                        f,
                        "; {MIN_INTERFACE_CELLS} uniform cells across it would take grid.cells = {uniform}, more than \
                         this scene allows"
                    ),
                }
            }
        }
    }
}

impl Serialize for Warning {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}
