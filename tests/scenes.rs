//! Every file under scenes/ is a valid scene or a valid sweep.

use grainsort::sweep::{is_sweep, Sweep};
use grainsort::Scene;
use std::path::{Path, PathBuf};

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            toml_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

#[test]
fn every_shipped_scene_and_sweep_validates() {
    let mut files = Vec::new();
    toml_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"), &mut files);
    let (mut scenes, mut sweeps) = (0, 0);
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let table: toml::Table = text.parse().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if is_sweep(&table) {
            // Planned (no repeated scene), and every scene valid, not only those the plan validates.
            let valid = Sweep::from_toml(&text).and_then(|s| {
                let plan = s.plan(None, &[], false, None)?;
                plan.todo.iter().try_for_each(|&i| s.point(i).map(drop))?;
                Ok(plan.total)
            });
            assert!(valid.unwrap_or_else(|e| panic!("{}: {e}", path.display())) > 0);
            sweeps += 1;
        } else {
            Scene::from_toml(&text, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            scenes += 1;
        }
    }
    // The paper's three studies and the slow slopes, dry and wet, and the default scene.
    assert!(sweeps >= 8 && scenes >= 1, "{sweeps} sweeps, {scenes} scenes in {files:?}");
}
