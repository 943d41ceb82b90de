//! The figures of one run, typed once: what `summary.json` holds beside the scene, what each
//! line of a sweep's `results.jsonl` holds beside the scene's key and axis values, and what
//! Python's `Run.summary` and sweep records are. A figure added here reaches all of them.

use super::solution::{by_level, CentroidRow, Solution};
use super::Outcome;
use crate::error::FailureRecord;
use crate::model::{interface_width, Evolution, Grains};
use crate::solver::{Failure, Stats};
use crate::verify::{AccuracyReport, ErrorEstimate};
use serde::{ser::Error as _, Deserialize, Serialize, Serializer};

/// The names a downstream summary gives its figures of the evolution variable (docs/model.md
/// §11): x' where a time run has τ.
const DOWNSTREAM_NAMES: [(&str, &str); 4] = [
    ("tau_end", "distance_end"),
    ("t_progress", "l_progress"),
    ("time_scale_seconds", "length_scale_m"),
    ("t_progress_seconds", "l_progress_m"),
];

/// The scalar results of a run. Serialised with [`named`], a downstream run's figures of its
/// evolution variable carry the names of distance (`distance_end`, `l_progress`, …), which
/// deserialise back into the same fields.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// "end-time", "progress", "steady-state" or "solver-failure"; `None` for a scene that did
    /// not run.
    pub stop_reason: Option<String>,
    /// What the run evolved with: τ, or downstream the distance x' (then every "τ" of these
    /// fields is x', and every "seconds" metres).
    #[serde(default)]
    pub evolution: Evolution,
    /// τ at which the run ended (the failure's τ for a failed run).
    #[serde(alias = "distance_end")]
    pub tau_end: f64,
    /// The first τ of each progress level reached, by level: t_p, or downstream L_p.
    #[serde(with = "by_level", alias = "l_progress")]
    pub t_progress: Vec<(f64, f64)>,
    /// The time unit √(r_AB/g) in seconds (downstream the length r_AB in metres), with
    /// `[grains]` (docs/model.md §10); else null.
    #[serde(default, alias = "length_scale_m")]
    pub time_scale_seconds: Option<f64>,
    /// `t_progress` in seconds (downstream in metres), with `[grains]`; else null.
    #[serde(default, with = "by_level::optional", alias = "l_progress_m")]
    pub t_progress_seconds: Option<Vec<(f64, f64)>>,
    /// Transport of each fraction at the end, and the distance travelled (docs/model.md §9).
    #[serde(default)]
    pub transport: Option<TransportSummary>,
    /// The centroids at the end, when the run computed them.
    pub final_centroids: Option<CentroidRow>,
    /// z_A − z_B at the end.
    #[serde(default)]
    pub separation: Option<f64>,
    /// Width of the final profile's interface, X from −0.4 to 0.4 (`model::interface_width`);
    /// `None` without a saturated profile.
    #[serde(default)]
    pub interface_width: Option<f64>,
    /// Integrator counters.
    pub stats: Stats,
    /// Drift of the weighted mean of X (docs/model.md §7), max over output times.
    pub conservation_error: f64,
    /// Smallest X over output times, before the bound projection.
    #[serde(default)]
    pub x_min: f64,
    /// Largest X over output times, before the bound projection.
    #[serde(default)]
    pub x_max: f64,
    /// Largest change the bound projection made to an output state.
    #[serde(default)]
    pub projection_correction: f64,
    /// max |X − X∞| at the end.
    pub steady_state_error: f64,
    /// Cells across the sorted interface (0.05 < X∞ + ½ < 0.95): the resolution achieved.
    #[serde(default)]
    pub interface_cells: usize,
    /// Integration wall time, seconds.
    pub wall_seconds: f64,
    /// Warnings about the physics or the request, one sentence each.
    pub warnings: Vec<String>,
    /// The failure that ended the run early, if any.
    pub failure: Option<FailureRecord>,
    /// With `--verify` or `--accuracy`: the estimated error of `t_progress`, the final
    /// centroids and the final profile ([`mod@crate::verify`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_estimate: Option<ErrorEstimate>,
    /// Why the error estimate asked for could not be made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_estimate_failure: Option<String>,
    /// With `--accuracy`: the target, the N and tolerances used, the estimate reached and the
    /// refinements made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<AccuracyReport>,
}

/// `transport` of a [`Summary`]: q_A, q_B and ū of the final state and the distance x'(τ_end),
/// dimensionless, and in SI units with `[grains]` (docs/model.md §9–10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransportSummary {
    /// q_A / (h √(g r_AB)).
    pub q_a: f64,
    /// q_B / (h √(g r_AB)).
    pub q_b: f64,
    /// ū / √(g r_AB).
    pub mean_velocity: f64,
    /// x'(τ_end) = x / r_AB; null when the run did not integrate it (`output.transport = false`,
    /// or a method without quadratures).
    pub distance: Option<f64>,
    /// q_A in m²/s, with `[grains]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_a_m2_per_s: Option<f64>,
    /// q_B in m²/s, with `[grains]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_b_m2_per_s: Option<f64>,
    /// ū in m/s, with `[grains]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_velocity_m_per_s: Option<f64>,
    /// The distance travelled in m, with `[grains]` and a distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
}

impl TransportSummary {
    /// The summary of the final state of `solution`.
    pub fn new(solution: &Solution) -> Self {
        let t = solution.transport_of(solution.final_state.as_slice().unwrap_or(&[]));
        let distance = solution.distance();
        let g = solution.scene.physics.grains;
        let si = |scale: fn(&Grains) -> f64, v: f64| g.as_ref().map(|g| scale(g) * v);
        TransportSummary {
            q_a: t.q_a,
            q_b: t.q_b,
            mean_velocity: t.mean_velocity,
            distance,
            q_a_m2_per_s: si(Grains::transport_scale, t.q_a),
            q_b_m2_per_s: si(Grains::transport_scale, t.q_b),
            mean_velocity_m_per_s: si(Grains::velocity_scale, t.mean_velocity),
            distance_m: distance.and_then(|d| si(Grains::r_ab, d)),
        }
    }
}

impl Summary {
    /// The summary of a run that ended with `failure` (if any).
    pub fn of(solution: &Solution, failure: Option<&Failure>) -> Self {
        let evolution = solution.scene.physics.evolution;
        let seconds = solution.scene.physics.grains.map(|g| evolution.scale(&g));
        let t_progress = solution.progress_times();
        let final_centroids = solution.centroids.last().copied();
        Summary {
            stop_reason: Some(solution.stop.kind().into()),
            evolution,
            tau_end: solution.tau_end,
            time_scale_seconds: seconds,
            t_progress_seconds: seconds.map(|s| t_progress.iter().map(|&(l, t)| (l, t * s)).collect()),
            t_progress,
            transport: Some(TransportSummary::new(solution)),
            final_centroids,
            separation: final_centroids.map(|c| c.z_a - c.z_b),
            interface_width: interface_width(&solution.final_state.to_vec(), &solution.z.to_vec()),
            stats: solution.stats,
            conservation_error: solution.conservation_error,
            x_min: solution.x_min,
            x_max: solution.x_max,
            projection_correction: solution.projection_correction,
            steady_state_error: solution.steady_state_error,
            interface_cells: solution.interface_cells,
            wall_seconds: solution.wall_seconds,
            warnings: solution.warnings.iter().map(ToString::to_string).collect(),
            failure: failure.map(FailureRecord::from),
            error_estimate: None,
            error_estimate_failure: None,
            accuracy: None,
        }
    }

    /// The summary of a scene refused before it ran (a sweep's scene validated at its turn):
    /// no figures, and `error` as its failure.
    pub fn refused(error: &crate::Error) -> Self {
        Summary { failure: Some(FailureRecord::from(error)), ..Summary::default() }
    }

    /// t_p at `level`, if the run reached it (levels matched as in [`Solution::time_to_progress`]).
    pub fn time_to_progress(&self, level: f64) -> Option<f64> {
        self.t_progress.iter().find(|(l, _)| super::same_level(*l, level)).map(|&(_, t)| t)
    }

    /// The summary of an outcome: its solution and failure, and its estimate and accuracy
    /// report where asked.
    pub fn new(outcome: &Outcome) -> Self {
        let mut summary = Summary::of(&outcome.solution, outcome.failure.as_ref());
        match &outcome.estimate {
            Some(Ok(e)) => summary.error_estimate = Some(e.clone()),
            Some(Err(e)) => summary.error_estimate_failure = Some(e.to_string()),
            None => {}
        }
        summary.accuracy = outcome.accuracy.clone();
        summary
    }
}

/// `summary` as a map (for `#[serde(flatten, serialize_with = "named")]`), its keys those of
/// its evolution ([`Summary`]).
pub fn named<S: Serializer>(summary: &Summary, s: S) -> Result<S::Ok, S::Error> {
    if summary.evolution == Evolution::Time {
        return summary.serialize(s);
    }
    let mut value = serde_json::to_value(summary).map_err(S::Error::custom)?;
    let rename = |map: &mut serde_json::Map<String, serde_json::Value>| {
        for (time, distance) in DOWNSTREAM_NAMES {
            if let Some(v) = map.remove(time) {
                map.insert(distance.into(), v);
            }
        }
    };
    if let Some(map) = value.as_object_mut() {
        rename(map);
        // The error bars of the sorting lengths, as the lengths are named.
        if let Some(estimate) = map.get_mut("error_estimate").and_then(|e| e.as_object_mut()) {
            rename(estimate);
        }
    }
    value.serialize(s)
}
