//! A sweep's axes: a scene key and its values, listed or a range computed when asked for.

use super::{SweepError, MAX_SCENES};

/// One parameter axis: a scene key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted scene key, e.g. `slope_deg` or `grid.cells`.
    pub key: String,
    /// Its values, in order.
    pub values: Values,
}

/// The values of an axis: a list as given, or a range whose values are computed when asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// The values as listed.
    List(Vec<toml::Value>),
    /// `{ from, to, count[, spacing] }`.
    Range(Range),
}

/// `{ from, to, count[, spacing = "linear" | "log"] }`: `count` values from `from` to `to`,
/// evenly or geometrically spaced; integer ends give rounded integers (for keys such as
/// `grid.cells`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The first value.
    pub from: f64,
    /// The last value.
    pub to: f64,
    /// How many, in [1, [`MAX_SCENES`]].
    pub count: usize,
    /// Geometric spacing.
    pub log: bool,
    /// Both ends are integers: the values are rounded to integers.
    pub integer: bool,
}

impl Range {
    /// Value `k` (from 0) of the range; `k` at least `count` gives the last.
    pub fn get(&self, k: usize) -> toml::Value {
        let s = if self.count <= 1 { 0.0 } else { k.min(self.count - 1) as f64 / (self.count - 1) as f64 };
        let v =
            if self.log { self.from * (self.to / self.from).powf(s) } else { self.from + (self.to - self.from) * s };
        if self.integer {
            toml::Value::Integer(v.round() as i64)
        } else {
            toml::Value::Float(v)
        }
    }
}

impl Values {
    /// How many values.
    pub fn len(&self) -> usize {
        match self {
            Values::List(list) => list.len(),
            Values::Range(r) => r.count,
        }
    }

    /// Never true for an axis of a parsed sweep.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `k` (from 0), if there is one.
    pub fn get(&self, k: usize) -> Option<toml::Value> {
        match self {
            Values::List(list) => list.get(k).cloned(),
            Values::Range(r) => (k < r.count).then(|| r.get(k)),
        }
    }
}

impl Axis {
    pub(super) fn parse(key: String, value: toml::Value) -> Result<Axis, SweepError> {
        let bad = |why: String| SweepError::Axis { axis: key.clone(), why };
        let values = match value {
            toml::Value::Array(list) if list.is_empty() => return Err(bad("empty list of values".into())),
            toml::Value::Array(list) => Values::List(list),
            toml::Value::Table(range) => Values::Range(parse_range(range).map_err(bad)?),
            v => return Err(bad(format!("expected a list of values or {{ from, to, count }}, got {}", v.type_str()))),
        };
        Ok(Axis { key, values })
    }
}

/// A range `{ from, to, count[, spacing] }`, checked: its values are distinct.
fn parse_range(mut range: toml::Table) -> Result<Range, String> {
    let mut number = |name: &str| match range.remove(name) {
        Some(toml::Value::Float(v)) if v.is_finite() => Ok((v, false)),
        Some(toml::Value::Integer(v)) => Ok((v as f64, true)),
        Some(v) => Err(format!("range `{name}` must be a finite number, got {v}")),
        None => Err(format!("range needs `{name}`")),
    };
    let (from, from_int) = number("from")?;
    let (to, to_int) = number("to")?;
    let count = match range.remove("count") {
        Some(toml::Value::Integer(n)) if n >= 1 && n as u64 <= MAX_SCENES as u64 => n as usize,
        Some(v) => {
            return Err(format!(
            "range `count` = {v} is out of range: allowed an integer in [1, {MAX_SCENES}], the most scenes of a sweep"
        ))
        }
        None => return Err("range needs `count`".into()),
    };
    let log = match range.remove("spacing") {
        None => false,
        Some(toml::Value::String(s)) if s == "linear" => false,
        Some(toml::Value::String(s)) if s == "log" => true,
        Some(v) => return Err(format!("range `spacing` = {v}: allowed \"linear\" or \"log\"")),
    };
    if let Some(k) = range.keys().next() {
        return Err(format!("unknown range key `{k}`: allowed from, to, count, spacing"));
    }
    if count == 1 && from != to {
        return Err("range with count = 1 needs from = to".into());
    }
    if log && (from <= 0.0 || to <= 0.0) {
        return Err("log spacing needs from > 0 and to > 0".into());
    }
    let range = Range { from, to, count, log, integer: from_int && to_int };
    // Value by value, without holding them: at most MAX_SCENES comparisons.
    if (1..count).any(|k| range.get(k - 1) == range.get(k)) {
        let kind = if range.integer { "integer range" } else { "range" };
        return Err(format!("{kind} from {from} to {to} has fewer than {count} distinct values"));
    }
    Ok(range)
}
