//! The integration methods and the linear solvers of the implicit ones, each with what it
//! can do, in one table per enum: adding a method is its variant, its row in
//! [`Method::info`] and its engine.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Integration method: `solver.method` of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Method {
    /// CVODE's BDF with Newton's method on the band Jacobian, solved by `solver.linear_solver`.
    #[default]
    Bdf,
    /// CVODE's Adams–Moulton with fixed-point iteration (non-stiff).
    Adams,
    /// ARKODE's ERKStep: adaptive explicit Runge–Kutta, Dormand–Prince 5(4).
    Erk,
    /// Classical RK4 at a fixed step set by its stability limit (the explicit baseline).
    ExplicitFixed,
}

/// What a method can do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodInfo {
    /// The name in scenes and on the command line.
    pub name: &'static str,
    /// Highest order; the order of a fixed-order method.
    pub max_order: u32,
    /// Whether the order is fixed.
    pub fixed_order: bool,
    /// Whether it solves a linear system with the Jacobian (`solver.linear_solver` applies,
    /// and with it `solver.jacobian_steps` and `solver.stability_limit_detection`).
    pub implicit: bool,
    /// Whether it returns every step to the problem's admissible set ([`super::Projection`]).
    pub projects: bool,
    /// Whether it integrates [`super::Quadrature`]s.
    pub quadratures: bool,
    /// Whether it integrates [`super::Sensitivity`]s.
    pub sensitivities: bool,
    /// Whether it controls its error by the tolerances (`solver.rtol`, `atol`, `norm`).
    pub error_test: bool,
}

impl Method {
    /// Every method, in the order the documentation lists them.
    pub const ALL: [Method; 4] = [Method::Bdf, Method::Adams, Method::Erk, Method::ExplicitFixed];

    /// What the method can do.
    pub const fn info(self) -> MethodInfo {
        const fn cvode(name: &'static str, max_order: u32, implicit: bool) -> MethodInfo {
            MethodInfo {
                name,
                max_order,
                fixed_order: false,
                implicit,
                projects: implicit,
                quadratures: true,
                sensitivities: true,
                error_test: true,
            }
        }
        match self {
            Method::Bdf => cvode("bdf", 5, true),
            Method::Adams => cvode("adams", 12, false),
            Method::Erk => MethodInfo {
                name: "erk",
                max_order: 5,
                fixed_order: true,
                implicit: false,
                projects: false,
                quadratures: false,
                sensitivities: false,
                error_test: true,
            },
            Method::ExplicitFixed => MethodInfo {
                name: "explicit-fixed",
                max_order: 4,
                fixed_order: true,
                implicit: false,
                projects: true,
                quadratures: false,
                sensitivities: false,
                error_test: false,
            },
        }
    }

    /// The name used in scenes and on the command line.
    pub fn name(self) -> &'static str {
        self.info().name
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The linear solver of an implicit method: `solver.linear_solver` of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum LinearSolver {
    /// The analytic band Jacobian, factored by grainsort's band LU on grainsort's vector
    /// (compiled optimised, unlike Debian's -O0 modules). The LU does not pivot, which
    /// Jacobians like the fitted flux's allow (see `band.rs`).
    #[default]
    Band,
    /// The analytic band Jacobian in Debian's `SUNBandMatrix` and `SUNLinSol_Band`, on its
    /// `NVECTOR_SERIAL`.
    SundialsBand,
    /// CVODE's banded difference-quotient Jacobian (its `cvLsBandDQJac`, computed in Rust:
    /// `dq.rs`), factored by grainsort's band LU.
    DqBand,
    /// The analytic Jacobian in a dense matrix, nalgebra's LU with partial pivoting (`dense.rs`).
    Dense,
}

impl LinearSolver {
    /// Every linear solver.
    pub const ALL: [LinearSolver; 4] =
        [LinearSolver::Band, LinearSolver::SundialsBand, LinearSolver::DqBand, LinearSolver::Dense];

    /// The name used in scenes.
    pub fn name(self) -> &'static str {
        match self {
            LinearSolver::Band => "band",
            LinearSolver::SundialsBand => "sundials-band",
            LinearSolver::DqBand => "dq-band",
            LinearSolver::Dense => "dense",
        }
    }
}

impl fmt::Display for LinearSolver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A method with its linear solver, as one name: `bdf-band` (BDF on grainsort's band LU),
/// `bdf-band-sundials`, `bdf-band-dq`, `bdf-dense`, `adams`, `erk`, `explicit-fixed` — how
/// comparisons and benchmarks name what they ran, and the `solver.method` values of scenes
/// from before the linear solver had its own key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Configuration {
    /// The method.
    pub method: Method,
    /// Its linear solver; [`LinearSolver::Band`] for the methods that have none.
    pub linear_solver: LinearSolver,
}

impl Configuration {
    /// `bdf-band`, the default.
    pub const BDF_BAND: Configuration = Configuration::bdf(LinearSolver::Band);
    /// `bdf-band-sundials`.
    pub const BDF_BAND_SUNDIALS: Configuration = Configuration::bdf(LinearSolver::SundialsBand);
    /// `bdf-band-dq`.
    pub const BDF_BAND_DQ: Configuration = Configuration::bdf(LinearSolver::DqBand);
    /// `bdf-dense`.
    pub const BDF_DENSE: Configuration = Configuration::bdf(LinearSolver::Dense);
    /// `adams`.
    pub const ADAMS: Configuration = Configuration::of(Method::Adams);
    /// `erk`.
    pub const ERK: Configuration = Configuration::of(Method::Erk);
    /// `explicit-fixed`.
    pub const EXPLICIT_FIXED: Configuration = Configuration::of(Method::ExplicitFixed);

    /// Every method with each of its linear solvers, in the order the documentation lists them.
    pub const ALL: [Configuration; 7] = [
        Configuration::BDF_BAND,
        Configuration::BDF_BAND_SUNDIALS,
        Configuration::BDF_BAND_DQ,
        Configuration::BDF_DENSE,
        Configuration::ADAMS,
        Configuration::ERK,
        Configuration::EXPLICIT_FIXED,
    ];

    /// BDF on `linear_solver`.
    pub const fn bdf(linear_solver: LinearSolver) -> Self {
        Configuration { method: Method::Bdf, linear_solver }
    }

    /// `method` with the default linear solver.
    pub const fn of(method: Method) -> Self {
        Configuration { method, linear_solver: LinearSolver::Band }
    }

    /// The one name: `bdf-` and the linear solver for BDF, the method's name otherwise.
    pub fn name(self) -> &'static str {
        match (self.method, self.linear_solver) {
            (Method::Bdf, LinearSolver::Band) => "bdf-band",
            (Method::Bdf, LinearSolver::SundialsBand) => "bdf-band-sundials",
            (Method::Bdf, LinearSolver::DqBand) => "bdf-band-dq",
            (Method::Bdf, LinearSolver::Dense) => "bdf-dense",
            (method, _) => method.name(),
        }
    }

    /// The configuration of a name of [`Configuration::name`] or of [`Method::name`].
    pub fn parse(name: &str) -> Option<Self> {
        let all = Configuration::ALL.into_iter();
        all.clone()
            .find(|c| c.name() == name)
            .or_else(|| all.map(|c| c.method).find(|m| m.name() == name).map(Self::of))
    }

    /// Every accepted name, for messages.
    pub fn names() -> String {
        let methods = Method::ALL.map(Method::name);
        let legacy = Configuration::ALL.map(Configuration::name);
        let mut names: Vec<&str> = methods.into_iter().chain(legacy).collect();
        names.dedup();
        names.join(", ")
    }
}

impl fmt::Display for Configuration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Its [`Configuration::name`].
impl Serialize for Configuration {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl std::str::FromStr for Configuration {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let unknown = || format!("unknown method `{}`: allowed {}", crate::text::echo(name), Configuration::names());
        Configuration::parse(name).ok_or_else(unknown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_configuration_is_named_once_and_parses_back() {
        let names: Vec<&str> = Configuration::ALL.iter().map(|c| c.name()).collect();
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
        for c in Configuration::ALL {
            assert_eq!(Configuration::parse(c.name()), Some(c));
        }
        assert_eq!(Configuration::parse("bdf"), Some(Configuration::bdf(LinearSolver::Band)));
        assert_eq!(Configuration::parse("rk4"), None);
        assert!("rk4".parse::<Configuration>().unwrap_err().contains("bdf-band-sundials"));
    }

    #[test]
    fn only_the_implicit_methods_have_linear_solvers() {
        for m in Method::ALL {
            let i = m.info();
            assert_eq!(i.implicit, m == Method::Bdf);
            assert!(!i.sensitivities || i.error_test, "{m}: sensitivities need the error test");
        }
    }
}
