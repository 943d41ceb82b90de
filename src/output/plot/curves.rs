//! The curves a run's figures are drawn from: its final profiles and its centroids, with the
//! run's scene as a heading names it. They are made from a [`Solution`] here and from a run's
//! files by `read`, with the same values: what `profiles.csv` and `centroids.csv` hold.

use super::draw::number;
use super::labels::scene_parts;
use crate::model::Evolution;
use crate::Solution;
use std::io;

/// The final profiles of one scene.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ProfileCurve {
    /// Legend label of the scene ("" for a single run).
    pub label: String,
    /// τ of the profile.
    pub tau: f64,
    /// Cell centres z = y/h.
    pub z: Vec<f64>,
    /// c_A at `z`.
    pub c_a: Vec<f64>,
    /// c_B at `z`.
    pub c_b: Vec<f64>,
    /// The time of the profile in s and the heights y = z h in m, when the run had `[grains]`.
    pub si: Option<(f64, Vec<f64>)>,
    /// Whether `tau` is the distance x' and the time in s the distance in m (a downstream run).
    pub downstream: bool,
}

impl ProfileCurve {
    /// The last profile `solution` kept, with the time in s and the heights in m that
    /// `profiles.csv` gives it with `[grains]`; `None` when it kept none.
    pub fn of(solution: &Solution, label: String) -> Option<ProfileCurve> {
        let k = solution.tau.len().checked_sub(1)?;
        let physics = &solution.scene.physics;
        let (tau, z) = (solution.tau[k], solution.z.to_vec());
        let si = physics.grains.map(|g| (tau * physics.evolution.scale(&g), z.iter().map(|z| z * g.depth).collect()));
        Some(ProfileCurve {
            label,
            tau,
            c_a: solution.c_a.row(k).to_vec(),
            c_b: solution.c_b.row(k).to_vec(),
            z,
            si,
            downstream: physics.evolution == Evolution::Downstream,
        })
    }

    /// The heights to plot: y in m when `metres`, else z.
    pub fn heights(&self, metres: bool) -> &[f64] {
        match (&self.si, metres) {
            (Some((_, y)), true) => y,
            _ => &self.z,
        }
    }

    /// The total concentration c = c_A + c_B against height.
    pub fn total(&self, metres: bool) -> Vec<(f64, f64)> {
        self.heights(metres).iter().zip(self.c_a.iter().zip(&self.c_b)).map(|(&z, (a, b))| (a + b, z)).collect()
    }

    /// "τ = …", with the time in seconds when the run had `[grains]`; downstream "x' = …"
    /// and the distance in metres.
    pub fn time(&self) -> String {
        let (symbol, si, unit) = if self.downstream { ("x'", "x", "m") } else { ("τ", "t", "s") };
        match self.si {
            Some((t, _)) => format!("{symbol} = {} ({si} = {} {unit})", number(self.tau), number(t)),
            None => format!("{symbol} = {}", number(self.tau)),
        }
    }
}

/// The centroids of one scene over time.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct CentroidCurve {
    /// Legend label of the scene ("" for a single run).
    pub label: String,
    /// τ.
    pub tau: Vec<f64>,
    /// z_A(τ).
    pub z_a: Vec<f64>,
    /// z_B(τ).
    pub z_b: Vec<f64>,
    /// t in s at each τ, when the run had `[grains]`.
    pub t: Option<Vec<f64>>,
    /// Whether τ is the distance x' and t the distance in m (a downstream run).
    pub downstream: bool,
}

impl CentroidCurve {
    /// The centroids `solution` kept, with the times in s that `centroids.csv` gives them
    /// with `[grains]`; `None` when it kept none.
    pub fn of(solution: &Solution, label: String) -> Option<CentroidCurve> {
        let rows = &solution.centroids;
        if rows.is_empty() {
            return None;
        }
        let physics = &solution.scene.physics;
        let scale = physics.grains.map(|g| physics.evolution.scale(&g));
        Some(CentroidCurve {
            label,
            tau: rows.iter().map(|r| r.tau).collect(),
            z_a: rows.iter().map(|r| r.z_a).collect(),
            z_b: rows.iter().map(|r| r.z_b).collect(),
            t: scale.map(|s| rows.iter().map(|r| r.tau * s).collect()),
            downstream: physics.evolution == Evolution::Downstream,
        })
    }
}

/// The curves of the runs that one pair of figures shows, one per run that has them, and
/// the parts of their scenes they all share ("dry model", "φ = 25°"), for the headings.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Runs {
    pub profiles: Vec<ProfileCurve>,
    pub centroids: Vec<CentroidCurve>,
    pub scene: Vec<String>,
}

impl Runs {
    /// The curves of `solution` alone, its scene named from the scene as `summary.json`
    /// holds it.
    pub fn of(solution: &Solution) -> io::Result<Runs> {
        let scene = serde_json::to_value(&solution.scene).map_err(io::Error::other)?;
        Ok(Runs {
            profiles: ProfileCurve::of(solution, String::new()).into_iter().collect(),
            centroids: CentroidCurve::of(solution, String::new()).into_iter().collect(),
            scene: scene.as_object().map(scene_parts).unwrap_or_default(),
        })
    }
}
