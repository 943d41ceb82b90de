//! The two figures of a run, or of the runs of a sweep overlaid: the final concentration
//! profiles (the paper's Figs. 3, 5 and 6, left) and the centroids over time or distance
//! downstream (right), drawn from the [`Runs`] curves whether they came from a solution or
//! from files.

use super::axes::{decades, Axes, ZERO_GAP};
use super::curves::{CentroidCurve, ProfileCurve, Runs};
use super::draw::{span, Dash, Heading};
use super::figure::{Figure, SceneLines};
use super::labels::{titled, with};
use super::MAX_OVERLAID;
use crate::model::Evolution;
use std::io;
use std::ops::Range;

impl Runs {
    /// The figure of the final profiles, titled "final concentration profiles" after `title`
    /// and the shared scene with the profiles' time when they share one (else each scene's
    /// time is in its label); `None` when no run kept a profile.
    pub fn profiles_svg(&self, title: Option<&str>) -> Option<io::Result<String>> {
        let first = self.profiles.first()?;
        let mut scene = self.scene.clone();
        let mut curves = self.profiles.clone();
        if curves.iter().all(|p| p.tau == first.tau) {
            scene.push(first.time());
        } else {
            curves.iter_mut().for_each(|p| p.label = with(&p.label, &p.time()));
        }
        let heading = Heading { what: titled(title, "final concentration profiles"), scene: scene.join(", ") };
        Some(profiles_figure(heading, &curves))
    }

    /// The figure of the centroids, titled "centroids of A and B" after `title`, against τ or
    /// log₁₀ τ (downstream x'); `None` when no run kept centroids.
    pub fn centroids_svg(&self, title: Option<&str>, log_tau: bool) -> Option<io::Result<String>> {
        if self.centroids.is_empty() {
            return None;
        }
        let heading = Heading { what: titled(title, "centroids of A and B"), scene: self.scene.join(", ") };
        Some(centroids_figure(heading, &self.centroids, log_tau))
    }
}

/// Whether every curve has the same total concentration c(z), to plotting accuracy.
fn totals_coincide(curves: &[ProfileCurve], metres: bool) -> bool {
    let first = curves[0].total(metres);
    let scale = first.iter().fold(0.0f64, |m, p| m.max(p.0.abs())).max(1e-300);
    curves[1..].iter().all(|c| {
        let t = c.total(metres);
        t.len() == first.len()
            && t.iter().zip(&first).all(|(a, b)| (a.1 - b.1).abs() <= 1e-9 && (a.0 - b.0).abs() <= 1e-6 * scale)
    })
}

/// Figure of the final c_A(z), c_B(z) and the total c of each scene, with z = y/h upwards,
/// or y in metres when every run had `[grains]`.
fn profiles_figure(heading: Heading, curves: &[ProfileCurve]) -> io::Result<String> {
    let metres = curves.iter().all(|c| c.si.is_some());
    let c_max = curves.iter().flat_map(|c| c.total(metres).into_iter().map(|p| p.0)).fold(0.0, f64::max);
    let shared_total = curves.len() > 1 && totals_coincide(curves, metres);
    let scenes = curves
        .iter()
        .map(|c| {
            let a = c.heights(metres).iter().zip(&c.c_a).map(|(&z, &v)| (v, z)).collect();
            let b = c.heights(metres).iter().zip(&c.c_b).map(|(&z, &v)| (v, z)).collect();
            let mut lines = vec![(Dash::Solid, a), (Dash::Dashed, b)];
            if !shared_total || curves.len() > MAX_OVERLAID {
                lines.push((Dash::Dotted, c.total(metres)));
            }
            SceneLines { label: c.label.clone(), lines }
        })
        .collect();
    let shared = if shared_total { vec![(Dash::Dotted, curves[0].total(metres))] } else { Vec::new() };
    let total = if shared_total { "total c (all scenes)" } else { "total c" };
    Figure {
        heading,
        axes: Axes {
            x: 0.0..(1.05 * c_max).max(1e-6),
            y: span(curves.iter().flat_map(|c| c.heights(metres).iter().copied())),
            x_desc: "volume concentration c_A, c_B, c",
            y_desc: if metres { "height y above the bed, m" } else { "height z = y/h" },
            log_x: false,
            log_y: false,
            zero_left: false,
        },
        quantities: &[("c_A", Dash::Solid), ("c_B", Dash::Dashed), (total, Dash::Dotted)],
        scenes,
        shared,
    }
    .render()
}

/// Where the times of a centroid figure go on its x axis.
struct TimeAxis {
    log: bool,
    range: Range<f64>,
    /// On a log axis τ = 0 has no place of its own: a decade before the first output stands
    /// for it, as a break, so that every curve starts where its run started.
    from_zero: bool,
}

impl TimeAxis {
    /// The axis of the curves' `times`: from 0 on a linear axis, in whole decades on a log one.
    fn new(times: &[Vec<f64>], log: bool) -> TimeAxis {
        let positive = || times.iter().flat_map(|t| t.iter().copied().filter(|&t| t > 0.0));
        let (first, last) = positive().fold((f64::INFINITY, 0.0f64), |(a, b), t| (a.min(t), b.max(t)));
        let from_zero = log && first.is_finite() && times.iter().any(|t| t.first() == Some(&0.0));
        let range = match (log, first.is_finite()) {
            (true, true) => {
                let d = decades(first.log10()..last.log10());
                if from_zero {
                    (first.log10() - ZERO_GAP)..d.end
                } else {
                    d
                }
            }
            (true, false) => 0.0..1.0,
            (false, _) => 0.0..span(positive()).end,
        };
        TimeAxis { log, range, from_zero }
    }

    /// The place of time `t`: t, or log₁₀ t with 0 at the left end of the break.
    fn x(&self, t: f64) -> f64 {
        match (self.log, t > 0.0) {
            (false, _) => t,
            (true, true) => t.log10(),
            (true, false) => self.range.start,
        }
    }

    /// The lines of z_A and z_B of `curve` at `times`; the stretch from τ = 0 to the first
    /// output, which is not resolved, dotted.
    fn lines(&self, curve: &CentroidCurve, times: &[f64]) -> Vec<(Dash, Vec<(f64, f64)>)> {
        let keep = |t: f64| !self.log || t > 0.0 || self.from_zero;
        let points = |zs: &[f64]| -> Vec<(f64, f64)> {
            times.iter().zip(zs).filter(|(&t, _)| keep(t)).map(|(&t, &z)| (self.x(t), z)).collect()
        };
        let mut lines = Vec::new();
        for (dash, p) in [(Dash::Solid, points(&curve.z_a)), (Dash::Dashed, points(&curve.z_b))] {
            match (self.from_zero && times.first() == Some(&0.0), p.len()) {
                (true, 2..) => {
                    lines.push((Dash::Dotted, p[..2].to_vec()));
                    lines.push((dash, p[1..].to_vec()));
                }
                _ => lines.push((dash, p)),
            }
        }
        lines
    }
}

/// The title of a centroid figure's x axis.
fn time_desc(downstream: bool, seconds: bool, log: bool) -> &'static str {
    match (downstream, seconds, log) {
        (false, true, true) => "time t, s (log scale)",
        (false, true, false) => "time t, s",
        (false, false, true) => "dimensionless time τ (log scale)",
        (false, false, false) => Evolution::Time.described(),
        (true, true, true) => "distance downstream x, m (log scale)",
        (true, true, false) => "distance downstream x, m",
        (true, false, true) => "dimensionless distance x' = x/r_AB (log scale)",
        (true, false, false) => Evolution::Downstream.described(),
    }
}

/// What the dotted stretch from 0 to the first output stands for, in the legend.
fn from_zero_desc(downstream: bool, seconds: bool) -> &'static str {
    match (downstream, seconds) {
        (false, true) => "from t = 0 to the first output",
        (false, false) => "from τ = 0 to the first output",
        (true, true) => "from x = 0 to the first station",
        (true, false) => "from x' = 0 to the first station",
    }
}

/// Figure of the centroids z_A(τ) and z_B(τ) of each scene, against τ or log₁₀ τ.
fn centroids_figure(heading: Heading, curves: &[CentroidCurve], log_tau: bool) -> io::Result<String> {
    // In seconds (downstream metres) when every run had `[grains]`.
    let seconds = curves.iter().all(|c| c.t.is_some());
    let downstream = curves.iter().all(|c| c.downstream);
    let times = |c: &'_ CentroidCurve| -> Vec<f64> {
        match (&c.t, seconds) {
            (Some(t), true) => t.clone(),
            _ => c.tau.clone(),
        }
    };
    let times: Vec<Vec<f64>> = curves.iter().map(times).collect();
    let axis = TimeAxis::new(&times, log_tau);
    let scenes = curves
        .iter()
        .zip(&times)
        .map(|(c, times)| SceneLines { label: c.label.clone(), lines: axis.lines(c, times) })
        .collect();
    let mut quantities = vec![("z_A", Dash::Solid), ("z_B", Dash::Dashed)];
    if axis.from_zero {
        quantities.push((from_zero_desc(downstream, seconds), Dash::Dotted));
    }
    Figure {
        heading,
        axes: Axes {
            x: axis.range.clone(),
            y: span(curves.iter().flat_map(|c| c.z_a.iter().chain(&c.z_b).copied())),
            x_desc: time_desc(downstream, seconds, log_tau),
            y_desc: "centroid height z_A, z_B",
            log_x: log_tau,
            log_y: false,
            zero_left: axis.from_zero,
        },
        quantities: &quantities,
        scenes,
        shared: Vec::new(),
    }
    .render()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coincident_totals_are_drawn_and_named_once() {
        let curve = |label: &str, c: f64| ProfileCurve {
            label: label.into(),
            tau: 1.0,
            z: vec![0.25, 0.75],
            c_a: vec![0.1, 0.2],
            c_b: vec![c - 0.1, c - 0.2],
            si: None,
            downstream: false,
        };
        let h = || Heading { what: "w".into(), scene: "s".into() };
        let same = profiles_figure(h(), &[curve("a", 0.5), curve("b", 0.5)]).unwrap();
        assert_eq!(same.matches("total c").count(), 1, "one legend entry");
        assert!(same.contains("\ntotal c (all scenes)\n"));
        let apart = profiles_figure(h(), &[curve("a", 0.5), curve("b", 0.4)]).unwrap();
        assert!(apart.contains("\ntotal c\n") && !apart.contains("all scenes"));
        // The shared total is drawn once, in its own grey; totals apart in their scenes' colours.
        assert!(same.contains("#5A5A5A") && !apart.contains("#5A5A5A"));
    }
}
