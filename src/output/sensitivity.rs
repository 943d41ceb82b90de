//! The files of `grainsort sensitivity`: `sensitivity.json` (derivatives and elasticities of
//! the progress times, final centroids and separation), `sensitivity.csv` (∂X/∂θ at every
//! output) and the tornado chart `tornado.svg`.

use super::{csv_io, run_files, write_json, Contents, OutDir};
use crate::model::Evolution;
use crate::sensitivity::Sensitivities;
use crate::{run, Outcome};
use serde_json::{json, Map, Value};
use std::io;
use std::path::{Path, PathBuf};

/// What `sensitivity.json` holds: `params`, `values`, and `{param: {"derivative", "elasticity"}}`
/// of each progress time (`t_progress`, by level; downstream `l_progress`, the sorting lengths),
/// of the final centroids (`final_centroids`, `z_a` and `z_b`) and of the final separation
/// (`final_separation`).
fn sensitivity_record(sens: &Sensitivities, evolution: Evolution) -> Value {
    let t_progress: Map<String, Value> =
        sens.t_progress.iter().map(|p| (p.level.to_string(), json!(sens.by_param(&p.tau)))).collect();
    let mut record = json!({
        "params": sens.params.iter().map(|p| p.key()).collect::<Vec<_>>(),
        "values": sens.values,
        "final_centroids": {"z_a": sens.by_param(&sens.final_z_a), "z_b": sens.by_param(&sens.final_z_b)},
        "final_separation": sens.by_param(&sens.final_separation),
    });
    let key = match evolution {
        Evolution::Time => "t_progress",
        Evolution::Downstream => "l_progress",
    };
    record[key] = Value::Object(t_progress);
    record
}

/// Writes the run's files (as [`super::write_run`]) with, for a run that completed,
/// `sensitivity.json`, `sensitivity.csv` and, with plots, `tornado.svg`; returns their paths.
/// Each file is whole or absent.
pub fn write_sensitivity(dir: &Path, outcome: &Outcome) -> io::Result<Vec<PathBuf>> {
    let mut out = OutDir::new(dir, Contents::Single)?;
    let solution = &outcome.solution;
    run_files(&mut out, solution, run::Summary::new(outcome));
    if let Some(sens) = &outcome.sensitivities {
        sensitivity_files(&mut out, sens, solution);
    }
    out.finish()
}

/// `sensitivity.json`, `sensitivity.csv` and the tornado chart of `sens`, the sensitivities of
/// `solution`.
fn sensitivity_files(out: &mut OutDir, sens: &Sensitivities, solution: &crate::Solution) {
    let evolution = solution.scene.physics.evolution;
    let record = sensitivity_record(sens, evolution);
    out.write("sensitivity.json", |w| write_json(w, &record));
    out.write("sensitivity.csv", |w| {
        let mut w = csv::Writer::from_writer(w);
        w.write_record([evolution.variable(), "z", "param", "dx"]).map_err(csv_io)?;
        for (j, p) in sens.params.iter().enumerate() {
            for (k, &tau) in sens.tau.iter().enumerate() {
                for (i, &z) in solution.z.iter().enumerate() {
                    w.serialize((tau, z, p.key(), sens.dx[j][[k, i]])).map_err(csv_io)?;
                }
            }
        }
        w.flush()
    });
    #[cfg(feature = "plots")]
    {
        // A parameter whose elasticity is undefined (θ = 0) is named in the caption instead.
        let panel = |title: &str, q: Option<&crate::sensitivity::Derivatives>| {
            let (mut bars, mut undefined) = (Vec::new(), Vec::new());
            for (j, p) in sens.params.iter().enumerate() {
                match q.and_then(|q| q.elasticity[j]) {
                    Some(e) => bars.push((p.key().to_string(), e)),
                    None => undefined.push(p.key()),
                }
            }
            let title = if undefined.is_empty() {
                title.to_string()
            } else {
                format!("{title} ({}: none)", undefined.join(", "))
            };
            super::plot::TornadoPanel { title, bars }
        };
        let panels = [
            panel(&format!("elasticity of {}_0.95", evolution.symbols().1), sens.time_to_progress(0.95)),
            panel("elasticity of the final z_A − z_B", Some(&sens.final_separation)),
        ];
        let p = &solution.scene.physics;
        let model = match p.model {
            crate::Model::Dry => "dry",
            crate::Model::Wet => "wet",
        };
        let scene =
            format!("{model} model, φ = {}°, r_A/r_B = {}, m_A/m_B = {}", p.slope_deg, p.size_ratio, p.mass_ratio);
        let svg = super::plot::tornado("Sensitivities: ∂ln Q / ∂ln θ", &scene, &panels);
        out.write("tornado.svg", |w| w.write_all(svg?.as_bytes()));
    }
}
