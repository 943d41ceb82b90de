//! Scenes and parameters as titles and legends name them: `dry model, φ = 25°`, `m_A/m_B = 1.5`.

use serde_json::{Map, Value};

/// `what`, after `title` if given, capitalised: the first line of a figure's heading.
pub(super) fn titled(title: Option<&str>, what: &str) -> String {
    capitalise(&title.map_or(what.to_string(), |t| format!("{t}: {what}")))
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

/// The usual symbol of a scene key, for axis titles.
pub(super) fn symbol(key: &str) -> String {
    match key {
        "slope_deg" => "slope φ (degrees)".into(),
        "size_ratio" => "size ratio r_A/r_B".into(),
        "mass_ratio" => "mass ratio m_A/m_B".into(),
        "restitution" => "restitution e".into(),
        "mean_x" => "initial X̄".into(),
        "grid.cells" => "cells N".into(),
        other => other.into(),
    }
}

/// The symbol of a scene key in running text.
pub(super) fn short_symbol(key: &str) -> String {
    match key {
        "slope_deg" => "the slope φ".into(),
        "size_ratio" => "the size ratio r_A/r_B".into(),
        "mass_ratio" => "the mass ratio m_A/m_B".into(),
        "restitution" => "the restitution e".into(),
        "mean_x" => "the initial X̄".into(),
        "grid.cells" => "the number of cells N".into(),
        other => other.into(),
    }
}

/// One parameter as a title or legend shows it: `φ = 20°`, `m_A/m_B = 1.5`, `dry model`.
fn parameter(key: &str, value: &Value) -> String {
    let v = match value {
        Value::String(s) => s.clone(),
        v => v.as_f64().map_or(v.to_string(), |x| format!("{x}")),
    };
    match key {
        "model" => format!("{v} model"),
        "slope_deg" => format!("φ = {v}°"),
        "size_ratio" => format!("r_A/r_B = {v}"),
        "mass_ratio" => format!("m_A/m_B = {v}"),
        "restitution" => format!("e = {v}"),
        "grid.cells" => format!("N = {v}"),
        _ => format!("{k} = {v}", k = key),
    }
}

/// A legend label from axis values: `φ = 20°, m_A/m_B = 1.5`.
pub(super) fn parameter_label<'a>(parameters: impl Iterator<Item = (&'a String, &'a Value)>) -> String {
    parameters.map(|(k, v)| parameter(k, v)).collect::<Vec<_>>().join(", ")
}

/// The parts of a scene (as `summary.json` holds it) that titles show: model, slope, size
/// and mass ratio.
pub(super) fn scene_parts(scene: &Map<String, Value>) -> Vec<String> {
    ["model", "slope_deg", "size_ratio", "mass_ratio"]
        .into_iter()
        .filter_map(|k| scene.get(k).map(|v| parameter(k, v)))
        .collect()
}

/// The parts every scene shares, in the order of the first.
pub(super) fn common(parts: &[Vec<String>]) -> Vec<String> {
    let Some(first) = parts.first() else { return Vec::new() };
    first.iter().filter(|p| parts.iter().all(|q| q.contains(p))).cloned().collect()
}

/// `label`, then `more` after a comma when there is a label.
pub(super) fn with(label: &str, more: &str) -> String {
    if label.is_empty() {
        more.to_string()
    } else {
        format!("{label}, {more}")
    }
}
