//! What a run computed: the [`Solution`] with its rows of centroids and transport, its
//! progress times and its [`StopReason`], and what follows from them.

use super::layer::Velocity;
use crate::model::{centroids, concentrations, transport, Centroids, Coefficients, Transport};
use crate::scene::Scene;
use crate::solver::Stats;
use crate::Warning;
use ndarray::{Array1, Array2};
use serde::{Deserialize, Serialize};

/// A run that reaches `time.end` below this progress draws [`Warning::SortingIncomplete`].
pub const INCOMPLETE_PROGRESS: f64 = 0.99;

/// Why a run ended. None of these is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
#[non_exhaustive]
pub enum StopReason {
    /// τ reached `time.end`.
    EndTime,
    /// Sorting progress reached `time.stop_at_progress`.
    Progress {
        /// The level reached.
        level: f64,
    },
    /// max |X − X∞| fell to `time.stop_at_steady`.
    SteadyState {
        /// The tolerance met.
        tolerance: f64,
    },
    /// The integrator failed: the stop of the partial solution of an [`super::Outcome`] whose
    /// `failure` says why.
    SolverFailure,
}

impl StopReason {
    /// "end-time", "progress", "steady-state" or "solver-failure", as written to the files.
    pub fn kind(&self) -> &'static str {
        match self {
            StopReason::EndTime => "end-time",
            StopReason::Progress { .. } => "progress",
            StopReason::SteadyState { .. } => "steady-state",
            StopReason::SolverFailure => "solver-failure",
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::EndTime => write!(f, "reached the end time"),
            StopReason::Progress { level } => write!(f, "reached {}% sorting progress", level * 100.0),
            StopReason::SteadyState { tolerance } => {
                write!(f, "reached the steady state (max |X − X∞| ≤ {tolerance:.2e})")
            }
            StopReason::SolverFailure => write!(f, "stopped by a solver failure"),
        }
    }
}

/// Centroids and progress at one output time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CentroidRow {
    /// τ.
    pub tau: f64,
    /// Centroid of A.
    pub z_a: f64,
    /// Centroid of B.
    pub z_b: f64,
    /// Sorting progress p(τ); `None` when nothing sorts (K = 0).
    pub progress: Option<f64>,
}

/// The first τ at which sorting progress reached a level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProgressTime {
    /// The level p, in (0, 1).
    pub level: f64,
    /// t_p.
    pub tau: f64,
}

/// The transport of each fraction at one output time (docs/model.md §9), in units of
/// h √(g r_AB) and √(g r_AB), and the distance travelled since τ = 0 over r_AB.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransportRow {
    /// τ.
    pub tau: f64,
    /// q_A = ∫ u' c_A dz.
    pub q_a: f64,
    /// q_B = ∫ u' c_B dz.
    pub q_b: f64,
    /// ū = ∫ u' c dz / ∫ c dz.
    pub mean_velocity: f64,
    /// x' = ∫₀^τ ū dτ, integrated by the solver's quadrature to its tolerances; `None` for the
    /// methods without quadratures (`erk`, `explicit-fixed`) and in runs with sensitivities
    /// ([`crate::Run::sensitivities`]), which integrate no quadrature.
    pub distance: Option<f64>,
}

/// Everything a run computed.
///
/// Profiles are rows of the 2-D arrays: row k of [`Solution::x`], [`Solution::c_a`] and
/// [`Solution::c_b`] is the profile at τ = `tau[k]`, column i the cell centred at `z[i]`.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The resolved scene that was run.
    pub scene: Scene,
    /// Its coefficients.
    pub coefficients: Coefficients,
    /// Why the run ended.
    pub stop: StopReason,
    /// Cell centres z = y/h.
    pub z: Array1<f64>,
    /// Cell widths.
    pub widths: Array1<f64>,
    /// Mixture concentration c(z) at the centres.
    pub concentration: Array1<f64>,
    /// τ of each kept profile (the rows of `x`, `c_a`, `c_b`); which are kept is `output.profiles`.
    pub tau: Array1<f64>,
    /// X = (n_A − n_B)/(2n), `tau.len()` × `z.len()`.
    pub x: Array2<f64>,
    /// Volume concentration of A, as `x`.
    pub c_a: Array2<f64>,
    /// Volume concentration of B, as `x`.
    pub c_b: Array2<f64>,
    /// Centroids at every output time (empty when `output.centroids` is false).
    pub centroids: Vec<CentroidRow>,
    /// Transport at every output time (empty when `output.transport` is false).
    pub transport: Vec<TransportRow>,
    /// The progress levels reached, in increasing order of level; see [`Solution::time_to_progress`].
    pub progress: Vec<ProgressTime>,
    /// τ at which the run ended (the failure time for a partial solution).
    pub tau_end: f64,
    /// X at `tau_end`.
    pub final_state: Array1<f64>,
    /// The discrete steady state X∞ at the centres (docs/model.md §5, C from the discrete sum).
    pub steady_state: Array1<f64>,
    /// max over output times of |mean_w X(τ) − mean_w X(0)| (docs/model.md §7).
    pub conservation_error: f64,
    /// Smallest X over all output times, before the bound projection.
    pub x_min: f64,
    /// Largest X over all output times, before the bound projection.
    pub x_max: f64,
    /// The largest change the bound projection made to any output state (max over cells).
    pub projection_correction: f64,
    /// max |X − X∞| at `tau_end`.
    pub steady_state_error: f64,
    /// Resolution of the sorted interface: the number of cells where 0.05 < X∞ + ½ < 0.95.
    pub interface_cells: usize,
    /// Integrator counters.
    pub stats: Stats,
    /// Wall-clock time of the integration, seconds.
    pub wall_seconds: f64,
    /// Physics outside the range where the model holds, and requests that may not do what they seem to.
    pub warnings: Vec<Warning>,
}

impl Solution {
    /// The first figure of the solution that is not a finite number, named, if any: a run
    /// whose figures are not all finite is not a success.
    pub fn non_finite(&self) -> Option<(&'static str, f64)> {
        let co = &self.coefficients;
        let stop = match self.stop {
            StopReason::Progress { level } => level,
            StopReason::SteadyState { tolerance } => tolerance,
            StopReason::EndTime | StopReason::SolverFailure => 0.0,
        };
        let scalars = [
            ("coefficient J", co.j),
            ("coefficient G", co.g),
            ("coefficient c", co.c),
            ("coefficient H", co.h),
            ("coefficient K", co.k),
            ("coefficient P", co.p),
            ("level or tolerance of the stop", stop),
            ("tau_end", self.tau_end),
            ("conservation_error", self.conservation_error),
            ("x_min", self.x_min),
            ("x_max", self.x_max),
            ("projection_correction", self.projection_correction),
            ("steady_state_error", self.steady_state_error),
            ("stats.last_step", self.stats.last_step),
        ];
        let arrays = [
            ("z", self.z.iter()),
            ("widths", self.widths.iter()),
            ("concentration", self.concentration.iter()),
            ("tau", self.tau.iter()),
            ("final_state", self.final_state.iter()),
            ("steady_state", self.steady_state.iter()),
        ];
        let profiles = [("x", self.x.iter()), ("c_a", self.c_a.iter()), ("c_b", self.c_b.iter())];
        let rows = self.centroids.iter().flat_map(|r| {
            [("centroids: tau", r.tau), ("centroids: z_a", r.z_a), ("centroids: z_b", r.z_b)]
                .into_iter()
                .chain(r.progress.map(|p| ("centroids: progress", p)))
        });
        let times = self.progress.iter().flat_map(|p| [("progress: level", p.level), ("progress: tau", p.tau)]);
        scalars
            .into_iter()
            .chain(arrays.into_iter().flat_map(|(name, v)| v.map(move |&v| (name, v))))
            .chain(profiles.into_iter().flat_map(|(name, v)| v.map(move |&v| (name, v))))
            .chain(rows)
            .chain(times)
            .find(|(_, v)| !v.is_finite())
    }

    /// t_p: the first τ at which sorting progress reached `level`, if the run reached it and
    /// watched it (the levels of [`super::PROGRESS_LEVELS`] and `time.stop_at_progress`). Levels are
    /// matched to within a few ulps, so `0.1 + 0.2` finds 0.3.
    pub fn time_to_progress(&self, level: f64) -> Option<f64> {
        self.progress.iter().find(|p| same_level(p.level, level)).map(|p| p.tau)
    }

    /// The centroids of the final state (those of the last row of [`Solution::centroids`] when
    /// the run kept them).
    pub fn final_centroids(&self) -> Centroids {
        let x = self.final_state.as_slice().unwrap_or(&[]);
        let (z, w, c) = (self.z.as_slice(), self.widths.as_slice(), self.concentration.as_slice());
        centroids(x, z.unwrap_or(&[]), w.unwrap_or(&[]), c.unwrap_or(&[]), self.scene.physics.size_ratio)
    }

    /// Each progress level reached with its t_p, in increasing order of level.
    pub fn progress_times(&self) -> Vec<(f64, f64)> {
        self.progress.iter().map(|p| (p.level, p.tau)).collect()
    }

    /// How far X went past [−½, ½] at any output before the bound projection: 0 when never.
    pub fn overshoot(&self) -> f64 {
        (self.x_max - 0.5).max(-0.5 - self.x_min).max(0.0)
    }

    /// c_A and c_B of a profile of X on this grid.
    pub fn concentrations(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let size_ratio = self.scene.physics.size_ratio;
        x.iter().zip(&self.concentration).map(|(&x, &c)| concentrations(x, c, size_ratio)).unzip()
    }

    /// The grain velocity u' at the cell centres of a profile of X (docs/model.md §9).
    pub fn velocities(&self, x: &[f64]) -> Vec<f64> {
        Velocity::new(&self.scene.physics, &self.coefficients, self.z.as_slice().unwrap_or(&[])).at(x)
    }

    /// u' at every kept profile, as [`Solution::x`]: row k at `tau[k]`.
    pub fn velocity_profiles(&self) -> Array2<f64> {
        let velocity = Velocity::new(&self.scene.physics, &self.coefficients, self.z.as_slice().unwrap_or(&[]));
        let mut u = self.x.clone();
        for mut row in u.rows_mut() {
            row.iter_mut().zip(&velocity.shear).for_each(|(x, &s)| *x = velocity.of(*x, s));
        }
        u
    }

    /// q_A, q_B and ū of a profile of X on this grid (docs/model.md §9).
    pub fn transport_of(&self, x: &[f64]) -> Transport {
        let (widths, conc) = (self.widths.as_slice().unwrap_or(&[]), self.concentration.as_slice().unwrap_or(&[]));
        transport(x, &self.velocities(x), widths, conc, self.scene.physics.size_ratio)
    }

    /// The distance travelled by `tau_end`, x'(τ_end), when the run integrated it.
    pub fn distance(&self) -> Option<f64> {
        self.transport.last().filter(|r| r.tau == self.tau_end).and_then(|r| r.distance)
    }
}

/// Whether two progress levels are the same to within a few ulps, as [`Solution::time_to_progress`]
/// matches them.
pub fn same_level(a: f64, b: f64) -> bool {
    (a - b).abs() <= 4.0 * f64::EPSILON * b.abs()
}

/// Serde for values by progress level, `Vec<(level, value)>` in the library and a map keyed by
/// the level's shortest decimal text ("0.5", "0.99") in the files.
pub mod by_level {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::collections::BTreeMap;

    /// Writes the pairs as a map, in their order.
    pub fn serialize<T: Serialize, S: Serializer>(pairs: &[(f64, T)], s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(pairs.iter().map(|(level, v)| (level.to_string(), v)))
    }

    /// Reads a map back, in increasing order of level.
    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, T)>, D::Error> {
        let map = BTreeMap::<String, T>::deserialize(d)?;
        let mut pairs = map
            .into_iter()
            .map(|(k, v)| k.parse::<f64>().map(|l| (l, v)).map_err(|_| D::Error::custom(format!("level `{k}`"))))
            .collect::<Result<Vec<_>, _>>()?;
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(pairs)
    }

    /// The same for an optional map.
    pub mod optional {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        /// Writes the pairs as a map, or null.
        pub fn serialize<T: Serialize, S: Serializer>(pairs: &Option<Vec<(f64, T)>>, s: S) -> Result<S::Ok, S::Error> {
            match pairs {
                Some(p) => super::serialize(p, s),
                None => s.serialize_none(),
            }
        }

        /// Reads a map, or null.
        pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
            d: D,
        ) -> Result<Option<Vec<(f64, T)>>, D::Error> {
            #[derive(Deserialize)]
            #[serde(bound = "T: Deserialize<'de>")]
            struct Wrap<T>(#[serde(with = "super")] Vec<(f64, T)>);
            Ok(Option::<Wrap<T>>::deserialize(d)?.map(|w| w.0))
        }
    }
}
