//! A crate outside grainsort (`examples/dependent-crate`) builds against the library with
//! `default-features = false`, without the command line's or the plots' dependencies, and
//! reads the same t_0.99 as this build.

use grainsort::{simulate, Scene};
use std::path::Path;
use std::process::Command;

fn cargo(args: &[&str]) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(args)
        .args(["--manifest-path", "examples/dependent-crate/Cargo.toml"])
        .env("CARGO_TARGET_DIR", root.join("target/dependent-crate"))
        .current_dir(root)
        .output()
        .expect("cargo runs");
    assert!(out.status.success(), "cargo {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("UTF-8")
}

#[test]
fn a_dependent_crate_uses_the_lean_library() {
    let tree = cargo(&["tree", "--locked", "-e", "normal", "--prefix", "none"]);
    for heavy in ["clap", "indicatif", "env_logger", "plotters"] {
        assert!(!tree.lines().any(|l| l.starts_with(&format!("{heavy} "))), "{heavy} is a dependency:\n{tree}");
    }
    let output = cargo(&["run", "--locked", "--quiet"]);
    let t99: f64 = output
        .lines()
        .find_map(|l| l.strip_prefix("t_0.99 = "))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no t_0.99 in {output}"));
    let overrides = ["slope_deg=22".to_string(), "grid.cells=100".into(), "time.end=1e5".into()];
    let scene = Scene::from_toml("[time]\nstop_at_progress = 0.99", &overrides).unwrap();
    let here = simulate(&scene).unwrap();
    let t_here = here.time_to_progress(0.99).unwrap();
    assert!((t99 / t_here - 1.0).abs() < 1e-6, "the dependent crate's t_0.99 = {t99}, here {t_here}");
    let shape = format!("profiles {} x {}", here.x.nrows(), here.x.ncols());
    assert!(output.contains(&shape), "{output} lacks {shape:?}");
}
