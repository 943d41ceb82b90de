//! The Larcher–Jenkins sorting model (docs/model.md §2–5): coefficients, the dry and wet
//! forms of the equation, the observables and the closed-form steady state.

mod grains;
mod observables;
mod steady;
mod transport;

pub use grains::{Grains, Ratios};
pub use observables::{centroids, concentrations, interface_width, Centroids};
pub use steady::{
    continuous_constant, discrete_constant, interface_height, steady_profile, steady_rounding, steady_x, NoConstant,
    MAX_STEADY_ROUNDING,
};
pub use transport::{transport, velocity, velocity_factor_of, Transport};

use crate::Warning;
use num_dual::DualNum;
use serde::{Deserialize, Serialize};

/// A scalar the coefficient formulas can be evaluated in: `f64` for values, a dual number of
/// num-dual (`Dual64`) for values with their derivatives along one direction, from the same code.
pub trait Scalar: DualNum<Primitive = f64> + Copy {}

impl<D: DualNum<Primitive = f64> + Copy> Scalar for D {}

/// Which form of the sorting equation to solve (docs/model.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// Dry flow: uniform concentration, weight w = 1.
    #[default]
    Dry,
    /// Water-carried bed load: linear concentration c(z) = c_b (1 − z), weight w ∝ 1 − z.
    Wet,
}

impl Model {
    /// The name scenes give it: "dry" or "wet".
    pub fn name(self) -> &'static str {
        match self {
            Model::Dry => "dry",
            Model::Wet => "wet",
        }
    }

    /// Weight w(z) of the conserved quantity ∫ w X dz (proportional to the grain number density).
    pub fn weight(self, z: f64) -> f64 {
        match self {
            Model::Dry => 1.0,
            Model::Wet => 1.0 - z,
        }
    }

    /// Default computational domain [z_b, z_t] (docs/model.md §1).
    pub fn default_domain(self) -> [f64; 2] {
        match self {
            Model::Dry => [0.0, 1.0],
            Model::Wet => [0.1, 0.9],
        }
    }
}

/// What the sorting evolves with (docs/model.md §3 and §11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Evolution {
    /// A flow uniform along the slope, sorting as time τ passes (§3).
    #[default]
    Time,
    /// A steady flow fed at x = 0 with the mixture at X̄, sorting with the distance
    /// x' = x/r_AB downstream, each height carried at the leading-order velocity u₀'(z) (§11).
    Downstream,
}

impl Evolution {
    /// The evolution variable in files and Python: `tau` (τ) or `distance` (x' = x/r_AB).
    pub fn variable(self) -> &'static str {
        match self {
            Evolution::Time => "tau",
            Evolution::Downstream => "distance",
        }
    }

    /// The variable in SI units with `[grains]`: `t` (s) or `distance_m` (m).
    pub fn physical(self) -> &'static str {
        match self {
            Evolution::Time => "t",
            Evolution::Downstream => "distance_m",
        }
    }

    /// The variable's SI unit per dimensionless unit with `grains`: √(r_AB/g) in s, or r_AB in m.
    pub fn scale(self, grains: &Grains) -> f64 {
        match self {
            Evolution::Time => grains.time_scale(),
            Evolution::Downstream => grains.r_ab(),
        }
    }

    /// The variable's symbol, its progress figure's letter (t_p or L_p) and its SI unit, for
    /// what is printed: `("τ", "t", "s")` or `("x'", "L", "m")`.
    pub fn symbols(self) -> (&'static str, &'static str, &'static str) {
        match self {
            Evolution::Time => ("τ", "t", "s"),
            Evolution::Downstream => ("x'", "L", "m"),
        }
    }

    /// The words of a plot's axis: the variable's name and symbol.
    pub fn described(self) -> &'static str {
        match self {
            Evolution::Time => "dimensionless time τ",
            Evolution::Downstream => "dimensionless distance x' = x/r_AB",
        }
    }
}

/// The factor of the evolution's rate in the conservation law at each height: 1 for
/// [`Evolution::Time`], and for [`Evolution::Downstream`] the leading-order velocity
/// u₀'(z) = u_s' + V [1 − (1 − z)^(3/2)] that carries the height to the station
/// (docs/model.md §11), in units of √(g r_AB).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carrier {
    /// u_s', for [`Evolution::Downstream`].
    slip: f64,
    /// V, for [`Evolution::Downstream`]; 0 with `slip` 1 for [`Evolution::Time`].
    shear: f64,
}

impl Carrier {
    /// The factor at height z.
    pub fn at(&self, z: f64) -> f64 {
        self.slip + self.shear * Carrier::shape(z)
    }

    /// ∂u₀'/∂V at height z: 1 − (1 − z)^(3/2) (∂u₀'/∂u_s' is 1).
    pub fn shape(z: f64) -> f64 {
        1.0 - (1.0 - z).powf(1.5)
    }
}

/// Which closure for Γ1, R1, Γ2, R2 (docs/model.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CoefficientSet {
    /// The source's default: Γ1 = 6.17 G, R1 = −4.35 G, Γ2 = 2, R2 = −3.
    #[default]
    Simplified,
    /// The full kinetic-theory expressions.
    Full,
}

impl CoefficientSet {
    /// The name scenes give it: "simplified" or "full".
    pub fn name(self) -> &'static str {
        match self {
            CoefficientSet::Simplified => "simplified",
            CoefficientSet::Full => "full",
        }
    }
}

/// Physical parameters of a two-grain mixture and its flow (docs/model.md §1): the top-level
/// keys of a scene. Each default is given with its field; [`Physics::default`] is the table of
/// docs/model.md §1. Serialised as a scene file gives it ([`Physics::serialize`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Physics {
    /// "dry" (uniform concentration) or "wet" (linear concentration). Default "dry".
    pub model: Model,
    /// Slope φ of the bed in degrees, in (0, 90). Default 25.
    pub slope_deg: f64,
    /// Coefficient of restitution e, in (0, 1). Default 0.65.
    pub restitution: f64,
    /// Maximum concentration c_M, in (0.49, 0.7405]. Default 0.586.
    pub max_concentration: f64,
    /// Correlation-length coefficient α > 0. Default 1 (an assumption, docs/model.md §1).
    pub alpha: f64,
    /// Size ratio r_A/r_B in [10⁻⁵⁰, 10⁵⁰] (`scene::SIZE_RATIO_RANGE`). Default 1.1. With
    /// `grains`, d_A/d_B ([`Physics::with_grains`]).
    pub size_ratio: f64,
    /// Mass ratio m_A/m_B > 0. Default 1. With `grains`, ρ_A d_A³/(ρ_B d_B³).
    pub mass_ratio: f64,
    /// Layer depth h/r_AB > 0, with r_AB = r_A + r_B. Default 10 (an assumption; it only
    /// rescales time and the velocity). With `grains`, 2h/(d_A + d_B).
    pub depth_ratio: f64,
    /// The grains and the layer in SI units, the `[grains]` table (docs/model.md §10). Default
    /// none: results are dimensionless only. A scene file may not give both `[grains]` and any of
    /// `size_ratio`, `mass_ratio`, `depth_ratio`; a library user who sets both gets the ratios
    /// of the grains: [`Physics::with_grains`] (which `Scene::resolved` and every run apply)
    /// overwrites the three fields.
    pub grains: Option<Grains>,
    /// Slip velocity u₀' at the bed in units of √(g r_AB) (docs/model.md §9), |u₀'| ≤ 10⁶
    /// (`scene::MAX_SLIP_VELOCITY`). Default 0.
    pub slip_velocity: f64,
    /// Initial uniform X̄, in [−½ + 10⁻⁶, ½ − 10⁻⁶] (`scene::MEAN_X_MARGIN`). Default 0.
    pub mean_x: f64,
    /// "simplified" or "full" closure for Γ1, R1, Γ2, R2. Default "simplified".
    pub coefficients: CoefficientSet,
    /// [z_b, z_t] within [0, 1]. Default (`None`): the model's, [0, 1] dry and [0.1, 0.9] wet.
    pub domain: Option<[f64; 2]>,
    /// "time" (default): sorting in time in a flow uniform along the slope; "downstream":
    /// sorting with distance in a steady flow fed with the mixed mixture (docs/model.md §11),
    /// where every key of `[time]` is a distance x' = x/r_AB.
    pub evolution: Evolution,
}

impl Serialize for Physics {
    /// The fields as a scene file gives them, so that what is written reads back as it is:
    /// with `grains`, not the three ratios it replaces (a scene may not give both; they follow
    /// from the grains, [`Grains::ratios`]), and neither `grains` nor `domain` when absent (a
    /// null is no scene value).
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut s = serializer.serialize_struct("Physics", 13)?;
        s.serialize_field("model", &self.model)?;
        s.serialize_field("slope_deg", &self.slope_deg)?;
        s.serialize_field("restitution", &self.restitution)?;
        s.serialize_field("max_concentration", &self.max_concentration)?;
        s.serialize_field("alpha", &self.alpha)?;
        for (key, value) in
            [("size_ratio", self.size_ratio), ("mass_ratio", self.mass_ratio), ("depth_ratio", self.depth_ratio)]
        {
            match self.grains {
                None => s.serialize_field(key, &value)?,
                Some(_) => s.skip_field(key)?,
            }
        }
        match &self.grains {
            Some(g) => s.serialize_field("grains", g)?,
            None => s.skip_field("grains")?,
        }
        s.serialize_field("slip_velocity", &self.slip_velocity)?;
        s.serialize_field("mean_x", &self.mean_x)?;
        s.serialize_field("coefficients", &self.coefficients)?;
        match &self.domain {
            Some(d) => s.serialize_field("domain", d)?,
            None => s.skip_field("domain")?,
        }
        s.end()
    }
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            model: Model::Dry,
            slope_deg: 25.0,
            restitution: 0.65,
            max_concentration: 0.586,
            alpha: 1.0,
            size_ratio: 1.1,
            mass_ratio: 1.0,
            depth_ratio: 10.0,
            grains: None,
            slip_velocity: 0.0,
            mean_x: 0.0,
            coefficients: CoefficientSet::Simplified,
            domain: None,
            evolution: Evolution::Time,
        }
    }
}

/// Lower limit of validity of the dense radial distribution function G(c).
pub const C_VALID_MIN: f64 = 0.49;

/// Restitution below which heavier grains rise (simplified coefficients): 4(1+e) = 6.17.
pub const E_MASS_SIGN_CHANGE: f64 = 6.17 / 4.0 - 1.0;

/// The range of G within which c, H (≤ 10²⁰⁰) and K stay far from overflow and underflow.
/// Slopes of 0.5°–89.5° give G = 10¹⁶ … 10⁻²¹ for the default grains.
pub const G_RANGE: [f64; 2] = [1e-100, 1e100];

/// The range of P within which the face coefficients of the finite volumes (∝ P/Δz, with
/// cells down to 10⁻¹⁴) and the time scales ∝ 1/P stay far from overflow and underflow, and
/// above the times CVODE can step through (see `scene::MIN_TIME`).
pub const P_RANGE: [f64; 2] = [1e-100, 1e100];

/// The largest grain velocity |u'| a layer may have ([`Physics::fastest_velocity`]), in units of
/// √(g r_AB): its transport (≤ c_M |u'|), the distance it travels within `scene::MAX_HORIZON`/P
/// (≤ 10²¹⁰ with P ≥ 10⁻¹⁰⁰) and these in SI units (`scene::GRAIN_RANGE`) then stay finite.
pub const MAX_VELOCITY: f64 = 1e100;

/// Why the coefficients or the steady state of a [`Physics`] cannot be computed in doubles.
#[derive(Debug, Clone, PartialEq)]
pub enum NumericLimit {
    /// The composition factor 1 + 3X̄(δr + δm) of G is not positive.
    CompositionFactor(f64),
    /// G is outside [`G_RANGE`].
    G(f64),
    /// P is outside [`P_RANGE`].
    P(f64),
    /// A coefficient is not finite (or c not in (0, c_M]).
    Coefficient {
        /// Its symbol.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// No steady constant C.
    NoConstant(NoConstant),
    /// The fastest grains move faster than [`MAX_VELOCITY`] (or not at a finite speed).
    Velocity(f64),
    /// X∞ carries rounding errors above [`MAX_STEADY_ROUNDING`] near its interface.
    SteadyRounding {
        /// The bound of [`steady_rounding`].
        rounding: f64,
        /// K.
        k: f64,
        /// C.
        c: f64,
    },
}

impl std::fmt::Display for NumericLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NumericLimit::CompositionFactor(v) => {
                write!(f, "1 + 3 X̄ (δr + δm) = {v:.3e} is not positive, so G would not be")
            }
            NumericLimit::G(g) => write!(
                f,
                "G = {g:.3e} is outside [{:e}, {:e}], where c, H, K and P stay far from overflow and underflow",
                G_RANGE[0], G_RANGE[1]
            ),
            NumericLimit::P(p) => write!(
                f,
                "P = {p:.3e} is outside [{:e}, {:e}], where the rates ∝ P/Δz and the time scales ∝ 1/P stay far \
                 from overflow and underflow",
                P_RANGE[0], P_RANGE[1]
            ),
            NumericLimit::Coefficient { name, value } => write!(f, "{name} = {value:e} is not a usable number"),
            NumericLimit::Velocity(u) => write!(
                f,
                "the grains move at up to |u'| = {u:.3e}, beyond {MAX_VELOCITY:e}, where their transport and the \
                 distance they travel stay far from overflow"
            ),
            NumericLimit::NoConstant(e) => write!(f, "{e}"),
            NumericLimit::SteadyRounding { rounding, k, c } => write!(
                f,
                "K = {k:.3e} and C = {c:.3e} make the steady interface 4(1 − z*)/|K| = {:.1e} thin, and doubles \
                 round X∞ there by up to {rounding:.1e}, beyond {MAX_STEADY_ROUNDING:e}",
                // 1 − z* = exp(−2C/K) (docs/model.md §5).
                4.0 * (-2.0 * c / k).exp() / k.abs()
            ),
        }
    }
}

impl NumericLimit {
    /// The scene fields the limited quantity depends on, those most likely to be at fault
    /// first (top-level keys; `domain` and the two enumerations are not numbers).
    pub fn fields(&self) -> &'static [&'static str] {
        match self {
            NumericLimit::CompositionFactor(_) => &["mean_x", "size_ratio", "mass_ratio"],
            NumericLimit::G(_) => &["slope_deg", "alpha", "restitution", "mean_x", "size_ratio", "mass_ratio"],
            NumericLimit::P(_) | NumericLimit::Velocity(_) => {
                &["depth_ratio", "slope_deg", "alpha", "restitution", "mean_x", "size_ratio", "mass_ratio"]
            }
            NumericLimit::Coefficient { .. } => &[
                "slope_deg",
                "size_ratio",
                "mass_ratio",
                "alpha",
                "restitution",
                "max_concentration",
                "mean_x",
                "coefficients",
                "model",
            ],
            NumericLimit::NoConstant(_) | NumericLimit::SteadyRounding { .. } => &[
                "slope_deg",
                "size_ratio",
                "mass_ratio",
                "restitution",
                "alpha",
                "mean_x",
                "domain",
                "max_concentration",
                "coefficients",
                "model",
            ],
        }
    }
}

/// The coefficients and the continuous steady constant C of a [`Physics`] whose numbers
/// passed [`Physics::numbers`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numbers {
    /// The coefficients, all finite.
    pub coefficients: Coefficients,
    /// C of X∞ from the continuous conservation integral (docs/model.md §5).
    pub constant: f64,
}

/// Derived coefficients of a scene (docs/model.md §2), serialised into `summary.json`; in
/// another [`Scalar`] (dual numbers) from [`Physics::coefficients_of`].
///
/// The fields follow Rust's lower-case convention; files name them by their symbols:
/// `j` → `J`, `g` → `G`, `c` → `c`, `h` → `H`, `k` → `K`, `p` → `P`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coefficients<T = f64> {
    /// Shear-stress coefficient J.
    #[serde(rename = "J")]
    pub j: T,
    /// Concentration function G (from the slope).
    #[serde(rename = "G")]
    pub g: T,
    /// Concentration c from inverting G(c); in the wet model this is c_b at the bed.
    pub c: T,
    /// H = dG/dc at the concentration the coefficients are evaluated at.
    #[serde(rename = "H")]
    pub h: T,
    /// Drift strength K.
    #[serde(rename = "K")]
    pub k: T,
    /// Rate P.
    #[serde(rename = "P")]
    pub p: T,
}

/// The numeric inputs of the coefficient formulas (the numeric fields of [`Physics`]) in any
/// [`Scalar`]: seeding one with a unit derivative gives the coefficients' derivatives with
/// respect to it ([`Physics::coefficients_of`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs<D> {
    /// φ in degrees.
    pub slope_deg: D,
    /// e.
    pub restitution: D,
    /// c_M.
    pub max_concentration: D,
    /// α.
    pub alpha: D,
    /// r_A/r_B.
    pub size_ratio: D,
    /// m_A/m_B.
    pub mass_ratio: D,
    /// h/r_AB.
    pub depth_ratio: D,
    /// X̄.
    pub mean_x: D,
}

impl<D: Scalar> Inputs<D> {
    /// δr = r_A/r_B − 1.
    pub fn delta_r(&self) -> D {
        self.size_ratio - 1.0
    }

    /// δm = (m_A − m_B)/(m_A + m_B), from the mass ratio.
    pub fn delta_m(&self) -> D {
        (self.mass_ratio - 1.0) / (self.mass_ratio + 1.0)
    }
}

impl Physics {
    /// The domain [z_b, z_t], with the model's default filled in.
    pub fn domain(&self) -> [f64; 2] {
        self.domain.unwrap_or(self.model.default_domain())
    }

    /// These physics with `size_ratio`, `mass_ratio` and `depth_ratio` those of `grains`, if given.
    pub fn with_grains(&self) -> Physics {
        match self.grains {
            Some(g) => Physics {
                size_ratio: g.size_ratio(),
                mass_ratio: g.mass_ratio(),
                depth_ratio: g.depth_ratio(),
                ..*self
            },
            None => *self,
        }
    }

    /// δr = r_A/r_B − 1.
    pub fn delta_r(&self) -> f64 {
        self.inputs().delta_r()
    }

    /// δm = (m_A − m_B)/(m_A + m_B), from the mass ratio.
    pub fn delta_m(&self) -> f64 {
        self.inputs().delta_m()
    }

    /// The numeric inputs of the coefficient formulas.
    pub fn inputs(&self) -> Inputs<f64> {
        Inputs {
            slope_deg: self.slope_deg,
            restitution: self.restitution,
            max_concentration: self.max_concentration,
            alpha: self.alpha,
            size_ratio: self.size_ratio,
            mass_ratio: self.mass_ratio,
            depth_ratio: self.depth_ratio,
            mean_x: self.mean_x,
        }
    }

    /// The factor of the evolution's rate at each height ([`Carrier`]).
    pub fn carrier(&self, co: &Coefficients) -> Carrier {
        match self.evolution {
            Evolution::Time => Carrier { slip: 1.0, shear: 0.0 },
            Evolution::Downstream => Carrier { slip: self.slip_velocity, shear: self.velocity_factor(co) },
        }
    }

    /// Whether a run integrates the distance x' = ∫ ū dτ that a column travels: in time only,
    /// where downstream the distance is the evolution variable itself.
    pub fn distance_integrated(&self) -> bool {
        self.evolution == Evolution::Time
    }

    /// The weight of the conserved quantity at height z, w(z)·[`Carrier::at`]: ∫ w X dz in time,
    /// the transport excess ∫ w u₀' X dz downstream.
    pub fn conserved_weight(&self, co: &Coefficients) -> impl Fn(f64) -> f64 {
        let (model, carrier) = (self.model, self.carrier(co));
        move |z| model.weight(z) * carrier.at(z)
    }

    /// Volume concentration c(z) of the mixture, given c from [`Coefficients::c`].
    pub fn concentration<D: Scalar>(&self, c: D, z: f64) -> D {
        match self.model {
            Model::Dry => c,
            Model::Wet => c * (1.0 - z),
        }
    }

    /// The concentration the full closure is evaluated at: c itself in the dry model, and the
    /// depth average c_b/2 of the linear profile c_b (1 − z) over the layer in the wet model.
    fn closure_concentration<D: Scalar>(&self, c: D) -> D {
        c * self.closure_share()
    }

    /// c_eval/c of [`Physics::closure_concentration`].
    fn closure_share(&self) -> f64 {
        match self.model {
            Model::Dry => 1.0,
            Model::Wet => 0.5,
        }
    }

    /// All the coefficients of docs/model.md §2.
    pub fn coefficients(&self) -> Coefficients {
        self.coefficients_of(&self.inputs())
    }

    /// The coefficients of docs/model.md §2 at `inputs`, with this physics' model and closure:
    /// with dual numbers, their derivatives too.
    pub fn coefficients_of<D: Scalar>(&self, inputs: &Inputs<D>) -> Coefficients<D> {
        use std::f64::consts::{FRAC_PI_4, PI};
        let num = |v: f64| D::from(v);
        let e = inputs.restitution;
        let cm = inputs.max_concentration;
        let (dr, dm) = (inputs.delta_r(), inputs.delta_m());
        let j = (e + 1.0) / 2.0
            + (e * 3.0 - 1.0) * FRAC_PI_4 * (e + 1.0).powi(2) / (num(24.0) - (num(1.0) - e) * (num(11.0) - e));
        // f64::to_radians, spelled out for any scalar.
        let phi = inputs.slope_deg * (PI / 180.0);
        let base = j * 4.0 / (5.0 * PI.sqrt()) / (e + 1.0) * (num(15.0) / j * (num(1.0) - e * e) / inputs.alpha).cbrt()
            / phi.tan();
        let g = base.powi(9) * (inputs.mean_x * 3.0 * (dr + dm) + 1.0);
        let a = (cm - C_VALID_MIN) * 5.69;
        let c = cm * g / (g + a);
        let c_eval = self.closure_concentration(c);
        // H = a c_M/(c_M − c_eval)², with c_M − c_eval = c_M ((1 − f) G + a)/(G + a) for c_eval = f c
        // written out: the difference itself cancels to nothing once G ≫ 1 (c = c_M to rounding
        // from G ≈ 10¹⁶, at half a degree), while this form holds to G ~ 10¹⁵⁰.
        let f = self.closure_share();
        let h = a * ((g + a) / (g * (1.0 - f) + a)).powi(2) / cm;
        let (gamma1, r1, gamma2, r2) = match self.coefficients {
            CoefficientSet::Simplified => (g * 6.17, g * -4.35, num(2.0), num(-3.0)),
            CoefficientSet::Full => {
                let q = c_eval * (num(3.0) - c_eval) / (num(2.0) - c_eval);
                let denom = g * 4.0 + 1.0 + c_eval * 4.0 * h;
                (
                    g * (179.0 / 29.0) + 105.0 / 116.0,
                    (q + 2.0 - g * (12.0 / 5.0)) * (5.0 / 58.0) + g * 2.0 * (q + 3.0)
                        - c_eval * 12.0 * h * (g * 4.0 + 1.0) / denom,
                    num(2.0),
                    c_eval * -12.0 * h / denom,
                )
            }
        };
        let k = ((e + 1.0) * 2.0 * g * gamma2 - gamma1) * dm + ((e + 1.0) * 2.0 * g * r2 - r1) * dr;
        let p = inputs.depth_ratio.recip().powf(1.5) * (phi.cos() * PI).sqrt() * (num(2.0) / (e + 1.0)).sqrt()
            / (g.powf(1.5) * 128.0);
        Coefficients { j, g, c, h, k, p }
    }

    /// The coefficients and the steady constant, if every derived quantity can be computed
    /// in doubles: G in [`G_RANGE`], P in [`P_RANGE`], c, H and K finite, velocities up to
    /// [`MAX_VELOCITY`], and the steady
    /// state X∞ rounded by at most [`MAX_STEADY_ROUNDING`] near its interface. Otherwise the
    /// first limit reached.
    pub fn numbers(&self) -> Result<Numbers, NumericLimit> {
        let factor = 1.0 + 3.0 * self.mean_x * (self.delta_r() + self.delta_m());
        if !(factor > 0.0 && factor.is_finite()) {
            return Err(NumericLimit::CompositionFactor(factor));
        }
        let co = self.coefficients();
        if !(co.g >= G_RANGE[0] && co.g <= G_RANGE[1]) {
            return Err(NumericLimit::G(co.g));
        }
        if !(co.p >= P_RANGE[0] && co.p <= P_RANGE[1]) {
            return Err(NumericLimit::P(co.p));
        }
        if !(co.c > 0.0 && co.c <= self.max_concentration) {
            return Err(NumericLimit::Coefficient { name: "c", value: co.c });
        }
        for (name, value) in [("J", co.j), ("H", co.h), ("K", co.k)] {
            if !value.is_finite() {
                return Err(NumericLimit::Coefficient { name, value });
            }
        }
        let fastest = self.fastest_velocity(&co);
        if fastest.is_nan() || fastest > MAX_VELOCITY {
            return Err(NumericLimit::Velocity(fastest));
        }
        let domain = self.domain();
        let constant = continuous_constant(self.conserved_weight(&co), co.k, self.mean_x, domain)
            .map_err(NumericLimit::NoConstant)?;
        let rounding = steady_rounding(constant, co.k);
        if rounding.is_nan() || rounding > MAX_STEADY_ROUNDING {
            return Err(NumericLimit::SteadyRounding { rounding, k: co.k, c: constant });
        }
        Ok(Numbers { coefficients: co, constant })
    }

    /// Warnings for physics outside the range where the closures hold; the scene still runs.
    pub fn warnings(&self, co: &Coefficients) -> Vec<Warning> {
        let mut w = Vec::new();
        let c_eval = self.closure_concentration(co.c);
        if co.c < C_VALID_MIN {
            w.push(Warning::LowConcentration { c: co.c, slope_deg: self.slope_deg });
        } else if self.coefficients == CoefficientSet::Full && c_eval < C_VALID_MIN {
            w.push(Warning::FullClosureLowConcentration { c: c_eval });
        }
        if self.delta_m() != 0.0 && (self.restitution - E_MASS_SIGN_CHANGE).abs() < 0.02 {
            w.push(Warning::NearMassSignChange { restitution: self.restitution, sign_change: E_MASS_SIGN_CHANGE });
        }
        if self.size_ratio.max(1.0 / self.size_ratio) > 1.4 {
            w.push(Warning::SizeRatioUntested { size_ratio: self.size_ratio });
        }
        if co.k == 0.0 {
            w.push(Warning::NoDrift);
        }
        w
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The grains of docs/model.md §10's check: d = 6 and 5 mm, ρ = 2650 and 2500 kg/m³,
    /// h = 55 mm (r_A/r_B = 1.2, m_A/m_B = 1.83168, h/r_AB = 10).
    pub(crate) fn check_grains() -> Grains {
        Grains {
            diameter_a: 0.006,
            diameter_b: 0.005,
            density_a: 2650.0,
            density_b: 2500.0,
            depth: 0.055,
            gravity: 9.81,
        }
    }

    pub(super) fn assert_sig(actual: f64, expected: f64, digits: i32) {
        let tol = 0.5 * 10f64.powi(1 - digits) * expected.abs();
        assert!(
            (actual - expected).abs() <= tol,
            "{actual} differs from {expected} beyond {digits} significant digits"
        );
    }

    /// The reference table of docs/model.md §2, to 6 significant digits.
    #[test]
    fn reference_table() {
        let rows = [
            (15.0, 489.442, 0.585347, -271.640, -278.399, 4.37581e-8),
            (20.0, 31.0871, 0.575881, -17.2533, -17.4180, 2.69625e-6),
            (25.0, 3.34287, 0.503694, -1.85530, -1.65228, 7.50924e-5),
            (30.0, 0.488898, 0.276769, -0.271339, -0.122991, 1.31243e-3),
        ];
        for (phi, g, c, k_simple, k_full, p) in rows {
            let simple = Physics { slope_deg: phi, ..Physics::default() };
            let full = Physics { coefficients: CoefficientSet::Full, ..simple };
            let cs = simple.coefficients();
            let cf = full.coefficients();
            assert_sig(cs.j, 0.924685, 6);
            assert_sig(cs.g, g, 6);
            assert_sig(cs.c, c, 6);
            assert_sig(cs.k, k_simple, 6);
            assert_sig(cf.k, k_full, 6);
            assert_sig(cs.p, p, 6);
            assert_eq!(cs.p, cf.p, "P does not depend on the closure");
        }
    }

    #[test]
    fn mass_only_sign_change() {
        let heavy = |e| Physics { size_ratio: 1.0, mass_ratio: 2.0, restitution: e, ..Physics::default() };
        assert_sig(heavy(0.65).coefficients().k, 0.479145, 6);
        assert_sig(heavy(0.5).coefficients().k, -0.401515, 6);
        assert_sig(E_MASS_SIGN_CHANGE, 0.5425, 4);
    }

    #[test]
    fn identical_grains_have_no_drift() {
        let p = Physics { size_ratio: 1.0, mass_ratio: 1.0, ..Physics::default() };
        assert_eq!(p.coefficients().k, 0.0);
        assert!(p.warnings(&p.coefficients()).contains(&Warning::NoDrift));
    }

    #[test]
    fn wet_model_evaluates_the_full_closure_at_the_layer_average() {
        let dry = Physics { slope_deg: 20.0, coefficients: CoefficientSet::Full, ..Physics::default() };
        let wet = Physics { model: Model::Wet, ..dry };
        let (cd, cw) = (dry.coefficients(), wet.coefficients());
        assert_eq!(cd.c, cw.c, "c at the bed is the dry c");
        assert_sig(cw.h, 5.69 * (0.586 - 0.49) * 0.586 / (0.586 - 0.5 * cd.c).powi(2), 12);
        assert!(cw.k != cd.k);
        assert!(wet.warnings(&cw).iter().any(|w| matches!(w, Warning::FullClosureLowConcentration { .. })));
        let simple = |p: Physics| Physics { coefficients: CoefficientSet::Simplified, ..p }.coefficients().k;
        assert_eq!(simple(dry), simple(wet), "the simplified closure does not depend on c");
    }

    #[test]
    fn steep_slope_warns_about_concentration() {
        let p = Physics { slope_deg: 30.0, ..Physics::default() };
        let w = p.warnings(&p.coefficients());
        assert!(w.iter().any(|w| w.to_string().contains("c = 0.2768")), "{w:?}");
        let p = Physics { slope_deg: 20.0, ..Physics::default() };
        assert!(p.warnings(&p.coefficients()).is_empty());
    }

    #[test]
    fn h_keeps_its_digits_on_slow_slopes() {
        for (model, phi) in [(Model::Dry, 25.0), (Model::Dry, 15.0), (Model::Wet, 20.0), (Model::Wet, 12.0)] {
            let p = Physics { model, slope_deg: phi, ..Physics::default() };
            let co = p.coefficients();
            let c_eval = p.closure_concentration(co.c);
            let textbook = 5.69 * (0.586 - 0.49) * 0.586 / (0.586 - c_eval).powi(2);
            assert_sig(co.h, textbook, 10);
        }
        // At half a degree c = c_M in doubles, and H is G²/(a c_M) to leading order.
        let p = Physics { slope_deg: 0.5, ..Physics::default() };
        let co = p.coefficients();
        assert_eq!(co.c, 0.586);
        assert_sig(co.h, co.g * co.g / (5.69 * 0.096 * 0.586), 12);
    }

    /// The limits of `Physics::numbers`, each with the quantity that reaches it.

    #[test]
    fn numbers_name_the_limit_reached() {
        let at = |f: fn(&mut Physics)| {
            let mut p = Physics::default();
            f(&mut p);
            p.numbers()
        };
        assert!(at(|p| p.slope_deg = 3.0).is_ok(), "3° computes");
        assert!(matches!(at(|p| p.slope_deg = 1.0), Err(NumericLimit::SteadyRounding { .. })));
        assert!(matches!(at(|p| p.alpha = 1e300), Err(NumericLimit::G(g)) if g == 0.0));
        assert!(matches!(at(|p| p.alpha = 1e-300), Err(NumericLimit::G(g)) if g.is_infinite()));
        assert!(matches!(at(|p| p.depth_ratio = 1e300), Err(NumericLimit::P(_))));
        assert!(matches!(
            at(|p| {
                p.size_ratio = 1e6;
                p.mean_x = -0.3
            }),
            Err(NumericLimit::CompositionFactor(_))
        ));
        // Identical grains have no interface: only G and P limit them.
        assert!(at(|p| {
            p.size_ratio = 1.0;
            p.slope_deg = 0.01
        })
        .is_ok());
        let ok = at(|p| p.slope_deg = 3.0).unwrap();
        assert_eq!(ok.coefficients, Physics { slope_deg: 3.0, ..Physics::default() }.coefficients());
        assert!(ok.constant < -1e8, "C = {}", ok.constant);
    }
}
