//! Which field to blame when the derived quantities of valid fields hit a numeric limit, and
//! the range of that field that works with the others as given.

use super::{number, SceneError, Shown};
use crate::model::{NumericLimit, Physics};
use crate::scene::fields::{Field, Scale};
use std::ops::Bound::{self, Excluded, Included, Unbounded};

/// The error for physics whose derived quantities hit `limit`: it names the first field of
/// [`NumericLimit::fields`] that, alone reset to its default, clears every limit, with the
/// range of that field that works when the others are as given.
pub(super) fn blame(physics: &Physics, limit: &NumericLimit) -> SceneError {
    let grains = |f: &&'static str| match (physics.grains, Field::of_key(f).and_then(|k| k.from_grains)) {
        (Some(_), Some(grain)) => grain,
        _ => *f,
    };
    let fields: Vec<&'static str> = limit.fields().iter().map(grains).collect();
    let changed = |name: &&str| read(physics, name) != read(&default_of(physics, name), name);
    let clears = |name: &&str| {
        let mut p = *physics;
        reset(&mut p, name, &default_of(physics, name));
        p.numbers().is_ok()
    };
    let Some(&field) = fields.iter().find(|f| changed(f) && clears(f)) else {
        let field = fields.iter().copied().find(|f| changed(f)).unwrap_or("slope_deg");
        return SceneError::Range {
            field,
            value: read(physics, field),
            allowed: format!(
                "values where not {limit}; no single field reset to its default clears this, so several must change"
            ),
        };
    };
    let default = default_of(physics, field);
    let allowed = match Field::of_key(field) {
        Some(k) => format!("{} with the other fields as given", k.working_range(physics, &default)),
        None => format!("values like its default, {}, with the other fields as given", read(&default, field)),
    };
    SceneError::Range { field, value: read(physics, field), allowed: format!("{allowed}; here {limit}") }
}

/// The physics whose `field` has its default: [`Physics::default`], and for a field of
/// `[grains]` the physics as given with that field set to give the default ratio (d_A = 1.1 d_B,
/// ρ_A d_A³ = ρ_B d_B³, h = 10 r_AB with the diameters given).
fn default_of(physics: &Physics, field: &str) -> Physics {
    let d = Physics::default();
    let grains = physics.grains.map(|g| match field {
        "grains.diameter_a" => g.with_size_ratio(d.size_ratio),
        "grains.density_a" => g.with_mass_ratio(d.mass_ratio),
        "grains.depth" => g.with_depth_ratio(d.depth_ratio),
        _ => g,
    });
    match (field.starts_with("grains."), grains) {
        (true, Some(g)) => Physics { grains: Some(g), ..*physics }.with_grains(),
        _ => d,
    }
}

/// A top-level field, as the scene writes it.
fn read(p: &Physics, field: &str) -> String {
    match (Field::of_key(field), field) {
        (Some(k), _) => k.get(p).shown(),
        (None, "domain") => p.domain().shown(),
        (None, "coefficients") => p.coefficients.name().shown(),
        (None, _) => p.model.name().shown(),
    }
}

/// Sets one top-level field of `p` to its value in `default`.
fn reset(p: &mut Physics, field: &str, default: &Physics) {
    match (Field::of_key(field), field) {
        (Some(k), _) => k.set_resolved(p, k.get(default)),
        (None, "domain") => p.domain = default.domain,
        (None, "coefficients") => p.coefficients = default.coefficients,
        (None, _) => p.model = default.model,
    }
}

/// Bisection steps for each end of a working range: a relative 10⁻⁵ of the searched span.
const RANGE_STEPS: usize = 40;

/// What blame needs of a field: the range of it that works.
impl Field {
    /// Sets the field, and for a field of `[grains]` the ratios that follow from the grains.
    fn set_resolved(&self, p: &mut Physics, v: f64) {
        self.set(p, v);
        if self.of_grains() {
            *p = p.with_grains();
        }
    }

    /// "[lo, hi]": the values around `default`'s (which clears every limit) for which
    /// `physics`, with only this field changed, still does.
    fn working_range(&self, physics: &Physics, default: &Physics) -> String {
        let d = self.get(default);
        let lo = self.end(physics, d, self.range.0, -1.0);
        let hi = self.end(physics, d, self.range.1, 1.0);
        format!("{lo}, {hi}")
    }

    fn passes(&self, physics: &Physics, v: f64) -> bool {
        let mut p = *physics;
        self.set_resolved(&mut p, v);
        p.numbers().is_ok()
    }

    /// One end of the working range, on the side `sign` of the passing value `d`, written with
    /// its bracket: the field's own bound if the value just inside it passes, else the
    /// bisected edge, rounded to the fewest digits that still pass.
    fn end(&self, physics: &Physics, d: f64, bound: Bound<f64>, sign: f64) -> String {
        let log = self.scale == Scale::Log;
        let far = match bound {
            Included(b) => b,
            Excluded(b) if b == 0.0 && log => 1e-300,
            Excluded(b) => b - sign * 1e-9 * b.abs().max(1.0),
            Unbounded => 1e300f64.powf(sign),
        };
        let (open, closed) = if sign < 0.0 { ("(", "[") } else { (")", "]") };
        let bracketed = |v: String, b: &str| if sign < 0.0 { format!("{b}{v}") } else { format!("{v}{b}") };
        if self.passes(physics, far) {
            return match bound {
                Included(b) => bracketed(number(b), closed),
                Excluded(b) => bracketed(number(b), open),
                Unbounded => bracketed(if sign < 0.0 { "−∞" } else { "∞" }.into(), open),
            };
        }
        let (to, from) = (|t: f64| if log { t.exp() } else { t }, |v: f64| if log { v.ln() } else { v });
        let (mut pass, mut fail) = (from(d), from(far));
        for _ in 0..RANGE_STEPS {
            let mid = 0.5 * (pass + fail);
            if self.passes(physics, to(mid)) {
                pass = mid;
            } else {
                fail = mid;
            }
        }
        let pass = to(pass);
        // The edge with the fewest digits that is within 10⁻³ of it, rounded towards d so
        // that it still passes.
        let shown = (1..=17)
            .map(|digits| round_towards(pass, d, digits))
            .find(|&v| (v - pass).abs() <= 1e-3 * pass.abs() && self.passes(physics, v));
        bracketed(number(shown.unwrap_or(pass)), closed)
    }
}

/// `v` to `digits` significant digits, rounded towards `towards`.
fn round_towards(v: f64, towards: f64, digits: i32) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    // Finite and non-zero: the exponent is within ±324.
    let unit = 10f64.powi(v.abs().log10().floor() as i32 + 1 - digits);
    let r = if towards > v { (v / unit).ceil() } else { (v / unit).floor() } * unit;
    // Read back through the decimal text so that the value shown is the one tested.
    format!("{r:.*e}", (digits - 1).max(0) as usize).parse().unwrap_or(r)
}
