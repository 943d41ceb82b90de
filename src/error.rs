//! The error of [`crate::simulate`], the shorthand that drops a failed run's partial solution,
//! and the typed record of a failed run that files hold.

use crate::scene::SceneError;
use crate::solver::Failure;
use crate::verify::EstimateFailure;
use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

/// Why [`crate::simulate`] returned no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The run failed; [`crate::Run`] keeps its partial solution in the [`crate::Outcome`].
    #[error("solver failed: {0}")]
    Solver(#[from] Failure),
}

/// Why a run failed, typed, as files and Python hold it: for a solver failure exactly what
/// [`Failure`] serialises to (`summary.json`'s `failure`: `kind`, `flag`, `code`, `tau`, `step`,
/// `message`); for a run whose numbers were not computable (a non-finite solution) the kind
/// `not-computable` (flag `NOT_COMPUTABLE`), and for a scene refused when it was run the kind
/// `invalid-scene` (flag `INVALID_SCENE`), both without code, τ or step and with the one-line
/// error as the message.
///
/// A sweep record written before failures were typed held a sentence instead; it reads back
/// ([`FailureRecord::from_sentence`]) with its flag, τ, step and message, the kind `unknown`
/// (or `not-computable`) and no code.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailureRecord {
    /// The failure's kind: a [`crate::solver::FailureKind`]'s name (`cvode`, `step-budget`, …),
    /// `not-computable`, `invalid-scene`, or `unknown` for an old record.
    pub kind: String,
    /// The readable flag, e.g. `CV_TOO_MUCH_WORK`.
    pub flag: String,
    /// SUNDIALS' numeric flag, where it has one.
    pub code: Option<i32>,
    /// The time reached, for a solver failure.
    pub tau: Option<f64>,
    /// The step size being attempted, for a solver failure.
    pub step: Option<f64>,
    /// The integrator's own message (possibly empty), or the error's one line.
    pub message: String,
}

/// The `kind` of a scene refused as not computable.
pub const NOT_COMPUTABLE: &str = "not-computable";

impl From<&Failure> for FailureRecord {
    fn from(f: &Failure) -> FailureRecord {
        FailureRecord {
            kind: f.kind.name().into(),
            flag: f.flag_name().into(),
            code: f.code(),
            tau: Some(f.tau),
            step: Some(f.step),
            message: f.message.clone(),
        }
    }
}

impl From<&Error> for FailureRecord {
    fn from(e: &Error) -> FailureRecord {
        match e {
            Error::Solver(failure) => failure.into(),
            Error::Scene(e) => {
                let (kind, flag) = match e {
                    SceneError::NotComputable { .. } => (NOT_COMPUTABLE, "NOT_COMPUTABLE"),
                    _ => ("invalid-scene", "INVALID_SCENE"),
                };
                FailureRecord {
                    kind: kind.into(),
                    flag: flag.into(),
                    code: None,
                    tau: None,
                    step: None,
                    message: e.to_string(),
                }
            }
        }
    }
}

impl From<&EstimateFailure> for FailureRecord {
    fn from(e: &EstimateFailure) -> FailureRecord {
        match e {
            EstimateFailure::Failed { failure, .. } => failure.into(),
            EstimateFailure::Refused { error, .. } => (&Error::Scene(error.clone())).into(),
        }
    }
}

impl FailureRecord {
    /// The record of an old sentence: `solver failed: FLAG at τ = T with step size H[: MESSAGE]`
    /// (the display of [`Error::Solver`]) gives its flag, τ, step and message; any other sentence
    /// is the message of a failure of kind `unknown` (`not-computable` for the display of
    /// [`SceneError::NotComputable`]).
    pub fn from_sentence(text: &str) -> FailureRecord {
        let solver = || -> Option<FailureRecord> {
            let rest = text.strip_prefix("solver failed: ")?;
            let (flag, rest) = rest.split_once(" at τ = ")?;
            let (tau, rest) = rest.split_once(" with step size ")?;
            let (step, message) = rest.split_once(": ").unwrap_or((rest, ""));
            Some(FailureRecord {
                kind: "unknown".into(),
                flag: flag.into(),
                code: None,
                tau: Some(tau.parse().ok()?),
                step: Some(step.parse().ok()?),
                message: message.into(),
            })
        };
        solver().unwrap_or_else(|| {
            let not_computable = text.starts_with("scene cannot be computed");
            FailureRecord {
                kind: if not_computable { NOT_COMPUTABLE } else { "unknown" }.into(),
                flag: if not_computable { "NOT_COMPUTABLE" } else { "" }.into(),
                code: None,
                tau: None,
                step: None,
                message: text.into(),
            }
        })
    }
}

/// The object, or an old record's sentence ([`FailureRecord::from_sentence`]).
impl<'de> Deserialize<'de> for FailureRecord {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<FailureRecord, D::Error> {
        #[derive(Deserialize)]
        struct Typed {
            kind: String,
            flag: String,
            code: Option<i32>,
            tau: Option<f64>,
            step: Option<f64>,
            message: String,
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Either {
            Typed(Typed),
            Sentence(String),
        }
        Ok(match Either::deserialize(d)? {
            Either::Typed(Typed { kind, flag, code, tau, step, message }) => {
                FailureRecord { kind, flag, code, tau, step, message }
            }
            Either::Sentence(text) => FailureRecord::from_sentence(&text),
        })
    }
}

/// As the error it records was displayed: `FLAG at τ = … with step size …[: message]` for a
/// solver failure, the message otherwise.
impl fmt::Display for FailureRecord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.tau, self.step) {
            (Some(tau), Some(step)) => {
                write!(f, "{} at τ = {tau:.6e} with step size {step:.3e}", self.flag)?;
                if !self.message.is_empty() {
                    write!(f, ": {}", self.message)?;
                }
                Ok(())
            }
            _ => f.write_str(&self.message),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::FailureKind;

    /// A record is what `summary.json` holds, and reads back; so do the sentences of old records.
    #[test]
    fn a_failure_record_is_the_failure_and_old_sentences_read() {
        let failure = Failure { kind: FailureKind::Interrupted, tau: 12.5, step: 0.25, message: "stopped".into() };
        let record = FailureRecord::from(&failure);
        assert_eq!(serde_json::to_value(&record).unwrap(), serde_json::to_value(&failure).unwrap());
        let back: FailureRecord = serde_json::from_value(serde_json::to_value(&record).unwrap()).unwrap();
        assert_eq!(back, record);
        assert_eq!(record.to_string(), failure.to_string());

        let sentence = format!("solver failed: {failure}");
        let old: FailureRecord = serde_json::from_value(sentence.into()).unwrap();
        assert_eq!((old.kind.as_str(), old.flag.as_str(), old.code), ("unknown", "INTERRUPTED", None));
        assert_eq!((old.tau, old.step, old.message.as_str()), (Some(12.5), Some(0.25), "stopped"));

        let e = Error::Scene(SceneError::NotComputable { what: "z_a is NaN".into(), fields: "the physics" });
        let record = FailureRecord::from(&e);
        assert_eq!((record.kind.as_str(), record.tau, record.message.clone()), (NOT_COMPUTABLE, None, e.to_string()));
        let old = FailureRecord::from_sentence(&e.to_string());
        assert_eq!(old, FailureRecord { code: None, ..record.clone() });
        assert_eq!(record.to_string(), e.to_string());
        let odd = FailureRecord::from_sentence("wall budget");
        assert_eq!((odd.kind.as_str(), odd.message.as_str(), odd.tau), ("unknown", "wall budget", None));
    }
}
