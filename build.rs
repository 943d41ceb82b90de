//! Finds the SUNDIALS headers that sundials-sys binds to, reports the version, and stops
//! the build with a fix when they are not SUNDIALS 6 with CVODES (see vendor-notes/).

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=SUNDIALS_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=SUNDIALS_LIBRARY_DIR");
    // The same search as sundials-sys: SUNDIALS_INCLUDE_DIR, else the compiler's defaults.
    let dirs: Vec<PathBuf> = match std::env::var_os("SUNDIALS_INCLUDE_DIR") {
        Some(d) => vec![d.into()],
        None => ["/usr/local/include", "/usr/include"].iter().map(PathBuf::from).collect(),
    };
    let found = dirs.iter().map(|d| d.join("sundials/sundials_config.h")).find(|p| p.exists());
    let fix = "install Debian's SUNDIALS 6 (`apt-get install libsundials-dev libclang-dev pkg-config`, \
               or run ./setup.sh), or point SUNDIALS_INCLUDE_DIR and SUNDIALS_LIBRARY_DIR at a SUNDIALS 6.x \
               install; see vendor-notes/README.md";
    let Some(config) = found else {
        panic!(
            "no SUNDIALS headers in {:?}: sundials-sys would silently build its vendored SUNDIALS 7.x, which \
             grainsort does not support. Fix: {fix}",
            dirs
        );
    };
    println!("cargo:rerun-if-changed={}", config.display());
    let text = std::fs::read_to_string(&config).expect("readable sundials_config.h");
    let version = text
        .lines()
        .find_map(|l| l.strip_prefix("#define SUNDIALS_VERSION \""))
        .and_then(|v| v.strip_suffix('"'))
        .unwrap_or("unknown")
        .to_string();
    if !version.starts_with("6.") {
        panic!(
            "{} is SUNDIALS {version}; grainsort needs 6.x (Debian bookworm ships 6.4.1). Fix: {fix}",
            config.display()
        );
    }
    // sundials-sys binds CVODES (its `cvodes` feature), which a SUNDIALS built without it lacks.
    let cvodes = config.parent().and_then(|d| d.parent()).map(|d| d.join("cvodes/cvodes.h"));
    if !cvodes.as_ref().is_some_and(|h| h.exists()) {
        panic!(
            "SUNDIALS {version} at {} has no CVODES headers (cvodes/cvodes.h), which grainsort integrates with. \
             Fix: {fix}",
            config.display()
        );
    }
    // `cargo build -vv` shows this; `grainsort --version` prints it.
    println!("grainsort: SUNDIALS {version} from {}", config.display());
    println!("cargo:rustc-env=GRAINSORT_SUNDIALS={version}");
}
