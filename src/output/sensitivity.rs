//! The files of `grainsort sensitivity`: `sensitivity.json` (derivatives and elasticities of
//! the progress times, final centroids and separation), `sensitivity.csv` (∂X/∂θ at every
//! output) and the tornado chart `tornado.svg`.

use super::{create, write_json};
use crate::sensitivity::{Derivatives, Sensitivities};
use serde_json::{json, Map, Value};
use std::io;
use std::path::{Path, PathBuf};

/// `{param: {"derivative": d, "elasticity": e}}` of one quantity.
fn by_param(sens: &Sensitivities, q: &Derivatives) -> Value {
    let entries = sens
        .params
        .iter()
        .enumerate()
        .map(|(j, p)| (p.key().to_string(), json!({"derivative": q.derivative[j], "elasticity": q.elasticity[j]})));
    Value::Object(entries.collect::<Map<_, _>>())
}

/// Writes `sensitivity.json`, `sensitivity.csv` and, with plots, `tornado.svg`; returns their paths.
pub fn write_sensitivity(dir: &Path, sens: &Sensitivities) -> io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let t_progress: Map<String, Value> =
        sens.t_progress.iter().map(|p| (p.level.to_string(), by_param(sens, &p.tau))).collect();
    let record = json!({
        "params": sens.params.iter().map(|p| p.key()).collect::<Vec<_>>(),
        "values": sens.values,
        "t_progress": t_progress,
        "final_centroids": {"z_a": by_param(sens, &sens.final_z_a), "z_b": by_param(sens, &sens.final_z_b)},
        "final_separation": by_param(sens, &sens.final_separation),
    });
    let mut written = vec![write_json(dir, "sensitivity.json", &record)?];
    let (path, mut w) = create(dir, "sensitivity.csv")?;
    w.write_record(["tau", "z", "param", "dx"])?;
    for (j, p) in sens.params.iter().enumerate() {
        for (k, &tau) in sens.tau.iter().enumerate() {
            for (i, &z) in sens.solution.z.iter().enumerate() {
                w.serialize((tau, z, p.key(), sens.dx[j][[k, i]]))?;
            }
        }
    }
    w.flush()?;
    written.push(path);
    #[cfg(feature = "plots")]
    {
        let path = dir.join("tornado.svg");
        // A parameter whose elasticity is undefined (θ = 0) is named in the caption instead.
        let panel = |title: &str, q: Option<&Derivatives>| {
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
            panel("elasticity of t_0.95", sens.time_to_progress(0.95)),
            panel("elasticity of the final z_A − z_B", Some(&sens.final_separation)),
        ];
        super::plot::tornado(&path, "sensitivities: ∂ln Q / ∂ln θ", &panels)?;
        written.push(path);
    }
    Ok(written)
}
