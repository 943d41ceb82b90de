//! SVG plots: final concentration profiles, centroids against τ, sweep summaries, tornado
//! charts of sensitivities and fits against their data.
//!
//! A run's two figures are drawn from curves: [`profiles_svg`] and [`centroids_svg`] make
//! them from a [`Solution`] in memory, and [`plot_dir`] reads them from the files a run or a
//! sweep wrote (`read`), so that `grainsort plot DIR`, the plots written by `run` and `sweep`
//! and the figures of a solution that was never written are the same. Titles name the scene
//! (a solution's, or each run's `summary.json`); legends sit outside the axes. Up to
//! [`MAX_OVERLAID`] scenes share one set of axes, told apart by colour while the line style
//! tells the quantity; more are drawn as small multiples, one panel per scene on common axes.
//! Sweep summaries tell series apart by colour, line style and marker together.
//!
//! The pieces: `draw` (palette, line styles, fonts, legends, headings, number labels), `axes`
//! (frames, linear and log₁₀ axes), `figure` (several scenes overlaid or as small multiples),
//! `curves` (a run's curves, and those of a [`Solution`]), `read` (the curves of a run's
//! files), `run` (the profile and centroid figures), `labels` (scenes and parameters as titles
//! name them), `sweep`, [`tornado`] and [`fit_figure`].
//!
//! plotters places everything on whole units of its backend, so the figures are drawn in
//! [`UNITS_PER_PIXEL`] SVG units per displayed pixel and shown at their nominal size through
//! the `viewBox`: curves are placed to a fraction of a pixel and steep ones show no stairs.

mod axes;
mod curves;
mod draw;
mod figure;
mod fit;
mod labels;
mod read;
mod run;
mod sweep;
mod tornado;

pub(crate) use draw::number;
pub use draw::UNITS_PER_PIXEL;
pub use fit::{fit_figure, ErrorAxis, FitPanel, FitSeries};
pub use tornado::{tornado, TornadoPanel};

use super::{read_records, run_dir, Contents, Opened, OutDir, RESULTS};
use crate::sweep::Damaged;
use crate::Solution;
use curves::Runs;
use labels::parameter_label;
use std::io;
use std::path::{Path, PathBuf};

/// The most scenes drawn on one set of axes; more are drawn as small multiples.
pub const MAX_OVERLAID: usize = 12;

/// The final concentration profiles of `solution`, as SVG text: c_A, c_B and the total c
/// against the height z = y/h at the last profile the run kept, the `profiles.svg` that
/// [`plot_dir`] draws from the run's `profiles.csv`. Titled "final concentration profiles",
/// after `title` if given, over the scene and the profile's τ (downstream x'). With
/// `[grains]` the heights are y in metres and the time is also given in seconds (downstream
/// the distance in metres). Touches no file.
///
/// An error of kind `NotFound` when the solution kept no profile (`output.profiles = "none"`).
///
/// ```
/// use grainsort::output::plot;
/// use grainsort::{simulate, Scene};
///
/// let mut scene = Scene::default();
/// scene.grid.cells = 40;
/// scene.time.end = Some(500.0);
/// let solution = simulate(&scene)?;
/// let svg = plot::profiles_svg(&solution, Some("Default scene"))?;
/// assert!(svg.starts_with("<svg") && svg.contains("Default scene: final concentration profiles"));
/// assert!(svg.contains("τ = 500"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn profiles_svg(solution: &Solution, title: Option<&str>) -> io::Result<String> {
    Runs::of(solution)?.profiles_svg(title).unwrap_or_else(|| Err(not_kept("profile", "output.profiles = \"none\"")))
}

/// The centroids z_A and z_B of `solution` at every output, as SVG text: against τ, or
/// log₁₀ τ with `log_tau` (downstream the distance x'), the `centroids.svg` that
/// [`plot_dir`] draws from the run's `centroids.csv`. Titled "centroids of A and B", after
/// `title` if given, over the scene. With `[grains]` the times are in seconds (downstream the
/// distances in metres). Touches no file.
///
/// An error of kind `NotFound` when the solution kept no centroids (`output.centroids = false`).
///
/// ```
/// use grainsort::model::Evolution;
/// use grainsort::output::plot;
/// use grainsort::{simulate, Scene};
///
/// // Sorting along the flow: the centroids against the distance downstream.
/// let mut scene = Scene::default();
/// scene.physics.evolution = Evolution::Downstream;
/// scene.grid.cells = 40;
/// scene.time.end = Some(500.0);
/// let solution = simulate(&scene)?;
/// let svg = plot::centroids_svg(&solution, None, true)?;
/// assert!(svg.contains("Centroids of A and B") && svg.contains("dimensionless distance"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn centroids_svg(solution: &Solution, title: Option<&str>, log_tau: bool) -> io::Result<String> {
    Runs::of(solution)?
        .centroids_svg(title, log_tau)
        .unwrap_or_else(|| Err(not_kept("centroid", "output.centroids = false")))
}

/// Why there is no figure of a solution: it kept none of `what`, as `request` asks.
fn not_kept(what: &str, request: &str) -> io::Error {
    io::Error::new(io::ErrorKind::NotFound, format!("the solution kept no {what}s to plot ({request})"))
}

/// What [`plot_dir`] drew.
#[derive(Debug, Default)]
pub struct Plotted {
    /// The plots written.
    pub written: Vec<PathBuf>,
    /// The last line of a sweep's `results.jsonl`, cut short (by an interrupted write, or one
    /// still being written), that was left out of the plots.
    pub cut: Option<Damaged>,
}

/// Draws `profiles.svg`, `centroids.svg` and, for a sweep, `sweep.svg` in `dir` from the
/// files a run or a sweep wrote there, and removes those of them it could not draw again.
/// Titles name the scene, after `title` if given. A sweep's records are read as a sweep reads
/// them ([`read_records`]): a last line cut short is left out and returned with the plots;
/// any other damaged line, or a cut line with no whole record before it, is an error naming
/// the line.
///
/// An error of kind `NotFound` means there was nothing to plot; a file that cannot be read
/// (such as a truncated CSV) is named in the error with its line.
pub fn plot_dir(dir: &Path, title: Option<&str>, log_tau: bool) -> io::Result<Plotted> {
    if !dir.is_dir() {
        return Err(io::Error::new(io::ErrorKind::NotFound, format!("{}: not a directory", dir.display())));
    }
    let Opened { mut records, cut } = read_records(dir)?;
    if let (true, Some(cut)) = (records.is_empty(), &cut) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{} line {}: cut short (an interrupted write, or a sweep still writing it), and no whole record \
                 before it to plot",
                dir.join(RESULTS).display(),
                cut.line
            ),
        ));
    }
    records.sort_by_key(|r| r.index);
    let runs: Vec<(String, PathBuf)> = if records.is_empty() {
        vec![(String::new(), dir.to_path_buf())]
    } else {
        records.iter().map(|r| (parameter_label(r.parameters.iter()), run_dir(dir, r))).collect()
    };
    let runs = read::read_runs(&runs)?;
    if runs.profiles.is_empty() && runs.centroids.is_empty() && records.is_empty() {
        return Err(io::Error::new(
            io::ErrorKind::NotFound,
            format!("{}: no profiles.csv, centroids.csv or results.jsonl to plot", dir.display()),
        ));
    }
    let mut out = OutDir::new(dir, Contents::Plots)?;
    if let Some(svg) = runs.profiles_svg(title) {
        out.write("profiles.svg", |w| w.write_all(svg?.as_bytes()));
    }
    if let Some(svg) = runs.centroids_svg(title, log_tau) {
        out.write("centroids.svg", |w| w.write_all(svg?.as_bytes()));
    }
    match sweep::sweep_svg(&records, &runs.scene.join(", "), title) {
        Ok(Some(svg)) => out.write("sweep.svg", |w| w.write_all(svg.as_bytes())),
        Ok(None) => {}
        Err(e) => out.write("sweep.svg", |_| Err(e)),
    }
    Ok(Plotted { written: out.finish()?, cut })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::write_run;
    use crate::{Run, Scene};

    const GRAINS: &str = "[grains]\ndiameter_a = 0.006\ndiameter_b = 0.005\ndensity_a = 2650.0\n\
                          density_b = 2500.0\ndepth = 0.055\n";

    /// A short run of the default scene, with `top` (keys before the tables) and `tables`.
    fn outcome(top: &str, tables: &str) -> crate::Outcome {
        let text = format!("{top}\n[grid]\ncells = 30\n[time]\nend = 500.0\noutput_count = 8\n{tables}");
        Run::new(&Scene::from_toml(&text, &[]).unwrap()).execute().unwrap()
    }

    /// A solution's figures are those `plot_dir` draws after `write_run` wrote its files: the
    /// same curves, read back, drawn by the same code, in time and downstream, in seconds and
    /// metres with `[grains]`.
    #[test]
    fn a_solution_is_drawn_as_its_files_are() {
        let downstream = "evolution = \"downstream\"";
        for (what, top, tables, axis) in [
            ("time", "", "", "dimensionless time τ"),
            ("time, [grains]", "", GRAINS, "time t, s"),
            // SVG text writes ' as &apos;.
            ("downstream", downstream, "", "dimensionless distance x&apos; = x/r_AB"),
            ("downstream, [grains]", downstream, GRAINS, "distance downstream x, m"),
            ("the final profile only", "", "[output]\nprofiles = \"final\"\n", "dimensionless time τ"),
        ] {
            let outcome = outcome(top, tables);
            let solution = &outcome.solution;
            let dir = tempfile::tempdir().unwrap();
            write_run(dir.path(), &outcome).unwrap();
            let read = read::read_runs(&[(String::new(), dir.path().to_path_buf())]).unwrap();
            assert_eq!(Runs::of(solution).unwrap(), read, "{what}");
            for log_tau in [false, true] {
                plot_dir(dir.path(), Some("A run"), log_tau).unwrap();
                let file = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
                let centroids = centroids_svg(solution, Some("A run"), log_tau).unwrap();
                assert!(centroids.contains(axis), "{what}: {axis}");
                assert_eq!(centroids, file("centroids.svg"), "{what}, log τ {log_tau}");
                assert_eq!(profiles_svg(solution, Some("A run")).unwrap(), file("profiles.svg"), "{what}");
            }
        }
    }

    #[test]
    fn a_solution_without_profiles_or_centroids_has_no_figure_of_them() {
        let solution = outcome("", "[output]\nprofiles = \"none\"\ncentroids = false\n").solution;
        let e = profiles_svg(&solution, None).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(e.to_string().contains("output.profiles = \"none\""), "{e}");
        let e = centroids_svg(&solution, None, false).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(e.to_string().contains("output.centroids = false"), "{e}");
    }
}
