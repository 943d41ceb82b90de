//! The numeric fields of the physics, in one table ([`Parameter::field`]): for each, its scene
//! key, where it lives ([`Physics`] or its [`Grains`]) and how to read and set it, the range
//! scene validation allows, and what blame, sensitivities and fits need of it. Validation
//! checks every field of the table, blames one of them when derived quantities fail, and fits
//! keep to their ranges; a new parameter is a variant of [`Parameter`], its place in
//! [`Parameter::ALL`] and its record.

use super::validate::{
    FieldRange, GRAIN_BOUNDS, MAX_CONCENTRATION_RANGE, MEAN_X_RANGE, POSITIVE, RESTITUTION_RANGE, SIZE_RATIO_BOUNDS,
    SLIP_VELOCITY_RANGE, SLOPE_DEG_RANGE,
};
use crate::model::{Grains, Inputs, Physics};
use num_dual::Dual64;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A parameter of the physics that sensitivities can be taken with respect to and fits can
/// estimate, named by its scene key. Adding one takes a variant, its place in
/// [`Parameter::ALL`] and its record in the crate's table of physics fields, which gives its
/// key, its field, its range and everything else validation, sensitivities and fits read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Parameter {
    /// `slope_deg`, φ in degrees.
    SlopeDeg,
    /// `restitution`, e.
    Restitution,
    /// `alpha`, α.
    Alpha,
    /// `size_ratio`, r_A/r_B.
    SizeRatio,
    /// `mass_ratio`, m_A/m_B.
    MassRatio,
    /// `depth_ratio`, h/r_AB.
    DepthRatio,
    /// `max_concentration`, c_M.
    MaxConcentration,
    /// `mean_x`, X̄.
    MeanX,
    /// `slip_velocity`, u₀'. It moves the grains, not their sorting: every sensitivity of X,
    /// the centroids and t_p to it is zero.
    SlipVelocity,
    /// `grains.diameter_a`, d_A (m), through r_A/r_B, m_A/m_B and h/r_AB.
    DiameterA,
    /// `grains.diameter_b`, d_B (m), through r_A/r_B, m_A/m_B and h/r_AB.
    DiameterB,
    /// `grains.density_a`, ρ_A (kg/m³), through m_A/m_B.
    DensityA,
    /// `grains.density_b`, ρ_B (kg/m³), through m_A/m_B.
    DensityB,
    /// `grains.depth`, h (m), through h/r_AB.
    Depth,
}

/// How the range of a field is searched when validation gives the values that work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scale {
    /// In equal steps of the value.
    Linear,
    /// In equal steps of its logarithm: a positive field whose values span decades.
    Log,
}

/// Where a field lives, with its accessors.
#[derive(Clone, Copy)]
pub(crate) enum Place {
    /// A top-level field of [`Physics`], and its entry in the model's [`Inputs`] if it has one
    /// (`slip_velocity` has none: it moves the grains, not their sorting).
    Physics {
        get: fn(&Physics) -> f64,
        set: fn(&mut Physics) -> &mut f64,
        input: Option<fn(&mut Inputs<Dual64>) -> &mut Dual64>,
    },
    /// A field of `[grains]`, with its SI unit.
    Grains { get: fn(&Grains) -> f64, set: fn(&mut Grains) -> &mut f64, unit: &'static str },
}

/// One numeric field of the physics: a record of the table.
#[derive(Clone, Copy)]
pub(crate) struct Field {
    /// The scene key: the field's name, after `grains.` for a field of `[grains]`.
    pub key: &'static str,
    /// Where it lives.
    pub place: Place,
    /// The range validation allows.
    pub range: FieldRange,
    /// How its range is searched.
    pub scale: Scale,
    /// For a ratio that `[grains]` gives (on every run, in place of the scene's): the field of
    /// `[grains]` that messages name for it.
    pub from_grains: Option<&'static str>,
}

/// The record of the top-level field `$f` of [`Physics`], whose key is its name, and of its
/// entry in [`Inputs`] (`$f` unless given).
macro_rules! top {
    ($f:ident, $range:expr, $scale:ident) => {
        top!($f, $range, $scale, Some(|x| &mut x.$f))
    };
    ($f:ident, $range:expr, $scale:ident, $input:expr) => {
        Field {
            key: stringify!($f),
            place: Place::Physics { get: |p| p.$f, set: |p| &mut p.$f, input: $input },
            range: $range,
            scale: Scale::$scale,
            from_grains: None,
        }
    };
}

/// The record of the field `$f` of [`Grains`], in `$unit`, keyed `grains.$f`.
macro_rules! grain {
    ($f:ident, $unit:literal) => {
        Field {
            key: concat!("grains.", stringify!($f)),
            place: Place::Grains { get: |g| g.$f, set: |g| &mut g.$f, unit: $unit },
            range: GRAIN_BOUNDS,
            scale: Scale::Log,
            from_grains: None,
        }
    };
}

/// `grains.gravity`, a field of the physics but no parameter: it only scales τ to seconds,
/// t = τ·√(r_AB/g), so everything in τ is independent of it.
const GRAVITY: Field = grain!(gravity, "m/s²");

impl Field {
    /// The field's value in `physics`; NaN for a field of `[grains]` that it does not give.
    pub fn get(&self, physics: &Physics) -> f64 {
        match self.place {
            Place::Physics { get, .. } => get(physics),
            Place::Grains { get, .. } => physics.grains.as_ref().map_or(f64::NAN, get),
        }
    }

    /// Sets the field of `physics` to `value` (unchecked: validate the scene after); nothing
    /// for a field of `[grains]` that it does not give. The ratios that `[grains]` gives are
    /// left as they were.
    pub fn set(&self, physics: &mut Physics, value: f64) {
        let field = match self.place {
            Place::Physics { set, .. } => set(physics),
            Place::Grains { set, .. } => match physics.grains.as_mut() {
                Some(g) => set(g),
                None => return,
            },
        };
        *field = value;
    }

    /// Whether it is a field of `[grains]`.
    pub const fn of_grains(&self) -> bool {
        matches!(self.place, Place::Grains { .. })
    }

    /// Every field of the physics: the parameters' in the order of [`Parameter::ALL`], then
    /// `grains.gravity`.
    pub fn all() -> impl Iterator<Item = Field> {
        Parameter::ALL.into_iter().map(Parameter::field).chain([GRAVITY])
    }

    /// The field of scene key `key`, if it is a numeric field of the physics.
    pub fn of_key(key: &str) -> Option<Field> {
        Field::all().find(|f| f.key == key)
    }
}

impl Parameter {
    /// Every parameter, in the order the CLI lists them. `grains.gravity` is not one: it only
    /// scales τ to seconds, t = τ·√(r_AB/g), so everything in τ is independent of it and a
    /// time in seconds has the elasticity −½.
    pub const ALL: [Parameter; 14] = [
        Parameter::SlopeDeg,
        Parameter::Restitution,
        Parameter::Alpha,
        Parameter::SizeRatio,
        Parameter::MassRatio,
        Parameter::DepthRatio,
        Parameter::MaxConcentration,
        Parameter::MeanX,
        Parameter::SlipVelocity,
        Parameter::DiameterA,
        Parameter::DiameterB,
        Parameter::DensityA,
        Parameter::DensityB,
        Parameter::Depth,
    ];

    /// The parameters of every scene, with or without `[grains]`: all but the grains' own,
    /// which come last in [`Parameter::ALL`].
    pub const DIMENSIONLESS: &'static [Parameter] = Parameter::ALL.as_slice().split_at(Parameter::dimensionless()).0;

    /// The table: each parameter's field.
    pub(crate) const fn field(self) -> Field {
        match self {
            Parameter::SlopeDeg => top!(slope_deg, SLOPE_DEG_RANGE, Linear),
            Parameter::Restitution => top!(restitution, RESTITUTION_RANGE, Linear),
            Parameter::Alpha => top!(alpha, POSITIVE, Log),
            Parameter::SizeRatio => {
                Field { from_grains: Some("grains.diameter_a"), ..top!(size_ratio, SIZE_RATIO_BOUNDS, Log) }
            }
            Parameter::MassRatio => Field { from_grains: Some("grains.density_a"), ..top!(mass_ratio, POSITIVE, Log) },
            Parameter::DepthRatio => Field { from_grains: Some("grains.depth"), ..top!(depth_ratio, POSITIVE, Log) },
            Parameter::MaxConcentration => top!(max_concentration, MAX_CONCENTRATION_RANGE, Linear),
            Parameter::MeanX => top!(mean_x, MEAN_X_RANGE, Linear),
            Parameter::SlipVelocity => top!(slip_velocity, SLIP_VELOCITY_RANGE, Linear, None),
            Parameter::DiameterA => grain!(diameter_a, "m"),
            Parameter::DiameterB => grain!(diameter_b, "m"),
            Parameter::DensityA => grain!(density_a, "kg/m³"),
            Parameter::DensityB => grain!(density_b, "kg/m³"),
            Parameter::Depth => grain!(depth, "m"),
        }
    }

    /// How many parameters lead [`Parameter::ALL`] before the first field of `[grains]`;
    /// compiling fails unless every one after is a field of `[grains]`.
    const fn dimensionless() -> usize {
        let all = Parameter::ALL;
        let mut n = 0;
        while n < all.len() && !all[n].field().of_grains() {
            n += 1;
        }
        let mut k = n;
        while k < all.len() {
            assert!(all[k].field().of_grains(), "the fields of [grains] come last in Parameter::ALL");
            k += 1;
        }
        n
    }

    /// The scene key.
    pub fn key(self) -> &'static str {
        self.field().key
    }

    /// Whether the parameter is a field of `[grains]`, which the scene must then give.
    pub fn of_grains(self) -> bool {
        self.field().of_grains()
    }

    /// The parameter's value in `physics`; NaN for a field of `[grains]` that it does not give.
    pub fn value(self, physics: &Physics) -> f64 {
        self.field().get(physics)
    }

    /// Sets the parameter's field of `physics` to `value` (unchecked: validate the scene after);
    /// nothing for a field of `[grains]` that it does not give.
    pub fn set(self, physics: &mut Physics, value: f64) {
        self.field().set(physics, value)
    }

    /// The range scene validation allows for the parameter's field.
    pub fn range(self) -> FieldRange {
        self.field().range
    }

    /// The allowed keys, comma-separated, for messages.
    pub fn allowed() -> String {
        Parameter::ALL.map(Parameter::key).join(", ")
    }
}

impl fmt::Display for Parameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

/// A key that names no [`Parameter`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown parameter `{}`: allowed {allowed}", crate::text::echo(&self.0), allowed = Parameter::allowed())]
pub struct UnknownParameter(pub String);

impl FromStr for Parameter {
    type Err = UnknownParameter;

    fn from_str(key: &str) -> Result<Self, Self::Err> {
        Parameter::ALL.into_iter().find(|p| p.key() == key).ok_or_else(|| UnknownParameter(key.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each key reads back as its parameter and is the key a scene writes its field under;
    /// gravity is the one field of the physics that is no parameter.
    #[test]
    fn every_field_is_written_under_its_key() {
        let mut physics = Physics::default();
        let mut grains = Physics { grains: Some(crate::model::tests::check_grains()), ..Physics::default() };
        for (k, f) in Field::all().enumerate() {
            let v = 1.5 + k as f64;
            let target = if f.of_grains() { &mut grains } else { &mut physics };
            f.set(target, v);
            assert_eq!(f.get(target), v, "{}", f.key);
            let scene = toml::Value::try_from(*target).unwrap();
            let written = match f.key.split_once('.') {
                Some((table, field)) => scene[table][field].as_float(),
                None => scene[f.key].as_float(),
            };
            assert_eq!(written, Some(v), "{} is written under its key", f.key);
        }
        for p in Parameter::ALL {
            assert_eq!(p.key().parse::<Parameter>(), Ok(p));
        }
        let keys: Vec<&str> = Field::all().map(|f| f.key).collect();
        assert_eq!(keys.len(), Parameter::ALL.len() + 1);
        assert_eq!(keys.last(), Some(&"grains.gravity"));
        assert_eq!(Parameter::DIMENSIONLESS.len(), 9);
        assert!(Parameter::ALL.iter().all(|p| p.of_grains() != Parameter::DIMENSIONLESS.contains(p)));
    }
}
