//! `grainsort stress`: runs the stability grid in parallel, writes `stress.csv` and the
//! stability map `stress.svg`, and closes with `N passed, M failed`.

use super::{prepare_out, Exit};
use clap::{Args, ValueEnum};
use grainsort::output::{write_atomic, write_stress, Contents};
use grainsort::scene::CellSpacing;
use grainsort::stress::{self, Case, Report, Verdict, SIZE_RATIOS, SLOPES};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use plotters::coord::ranged1d::SegmentedCoord;
use plotters::coord::types::RangedCoordusize;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Args)]
pub struct StressArgs {
    /// A representative subset that takes about a minute on two cores.
    #[arg(long)]
    quick: bool,
    /// Parallel jobs, 1 to 4096; one per core when absent.
    #[arg(long, short, value_parser = super::sweep::jobs_arg, allow_hyphen_values = true)]
    jobs: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Cell counts to run instead of the grid's 100, 1000, 5000 (full grid only), e.g. `--cells 100,1000`.
    #[arg(long, value_delimiter = ',')]
    cells: Option<Vec<usize>>,
    /// Cell spacing of every scene.
    #[arg(long, value_enum, default_value_t = SpacingArg::Uniform)]
    spacing: SpacingArg,
}

/// Most values of `--cells`: each is a whole grid of scenes, the three of the full grid's
/// 2592 scenes run for hours on a laptop.
const MAX_CELL_COUNTS: usize = 16;

#[derive(Clone, Copy, ValueEnum)]
enum SpacingArg {
    Uniform,
    Clustered,
}

/// Exits 1 when a scene failed; `stress.csv` says which and why.
pub fn main(args: &StressArgs, quiet: bool) -> super::Done {
    let cases = grid(args)?;
    prepare_out(&args.out, Contents::Single)?;
    let pool = super::sweep::pool(args.jobs)?;
    let reports = pool.install(|| run_with_progress(&cases, quiet));

    let written = write_stress(&args.out, &reports).and_then(|csv| Ok(vec![csv, write_map(&args.out, &reports)?]));
    print_failures(&reports);
    let written = super::report_written(written);
    let failed = reports.iter().filter(|r| r.outcome != Verdict::Ok).count();
    say!("{} passed, {failed} failed", reports.len() - failed);
    written?;
    if failed > 0 {
        return Err(Exit::Failed(format!(
            "{failed} of {} scenes failed (see {})",
            reports.len(),
            args.out.join("stress.csv").display()
        )));
    }
    Ok(())
}

/// The scenes `args` ask for, each checked to be a valid scene.
fn grid(args: &StressArgs) -> Result<Vec<Case>, Exit> {
    let spacing = match args.spacing {
        SpacingArg::Uniform => CellSpacing::Uniform,
        SpacingArg::Clustered => CellSpacing::Clustered,
    };
    if let Some(cells) = args.cells.as_ref().filter(|c| c.len() > MAX_CELL_COUNTS) {
        return Err(Exit::BadInput(format!(
            "--cells lists {} cell counts: at most {MAX_CELL_COUNTS}, each a grid of {} scenes",
            cells.len(),
            stress::cases(&SLOPES, &SIZE_RATIOS, &stress::MASS_RATIOS, &stress::RESTITUTIONS, &[2], spacing).len()
        )));
    }
    let cases = match (&args.cells, args.quick) {
        (_, true) => stress::quick_grid(spacing),
        (Some(cells), false) => {
            stress::cases(&SLOPES, &SIZE_RATIOS, &stress::MASS_RATIOS, &stress::RESTITUTIONS, cells, spacing)
        }
        (None, false) => stress::full_grid(spacing),
    };
    if let Some(e) = cases.iter().find_map(|c| c.scene().validate().err()) {
        return Err(Exit::BadInput(format!("--cells: {e}")));
    }
    Ok(cases)
}

/// Evaluates `cases` on the current pool behind a progress bar on a terminal's stderr.
fn run_with_progress(cases: &[Case], quiet: bool) -> Vec<Report> {
    let target = if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(cases.len() as u64), target);
    // A constant template: the fallback is never needed, and no panic is possible.
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes, {msg} [{elapsed} / ~{duration}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let failed = AtomicUsize::new(0);
    let reports = stress::run(cases, |r| {
        if r.outcome != Verdict::Ok {
            failed.fetch_add(1, Ordering::Relaxed);
        }
        bar.set_message(format!("{} failed", failed.load(Ordering::Relaxed)));
        bar.inc(1);
    });
    bar.finish_and_clear();
    reports
}

/// One line per scene that failed: its outcome, scene and details.
fn print_failures(reports: &[Report]) {
    for r in reports.iter().filter(|r| r.outcome != Verdict::Ok) {
        let c = &r.case;
        say!(
            "{}: {} φ = {}°, r = {}, m = {}, e = {}, N = {}: {}",
            r.outcome.kind(),
            c.model.name(),
            c.slope_deg,
            c.size_ratio,
            c.mass_ratio,
            c.restitution,
            c.cells,
            r.message
        );
    }
}

/// The stability map: slope against size ratio, each cell coloured by the worst outcome
/// over the other axes and labelled with its pass count.
fn write_map(dir: &Path, reports: &[Report]) -> std::io::Result<PathBuf> {
    let path = dir.join("stress.svg");
    let mut svg = String::new();
    draw_map(&mut svg, reports).map_err(|e| std::io::Error::other(format!("cannot draw {}: {e}", path.display())))?;
    write_atomic(&path, |w| w.write_all(svg.as_bytes()))?;
    Ok(path)
}

/// Map colours: every scene passed, a typed solver failure, a missed requirement, no scene.
const PASSED: RGBColor = RGBColor(120, 200, 120);
/// See [`PASSED`].
const SOLVER_FAILURE: RGBColor = RGBColor(240, 170, 60);
/// See [`PASSED`].
const VIOLATION: RGBColor = RGBColor(220, 70, 60);
/// See [`PASSED`].
const NOT_RUN: RGBColor = RGBColor(220, 220, 220);

/// The map's axes: slope cells across, size-ratio cells up, labelled at their centres.
type MapChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<SegmentedCoord<RangedCoordusize>, SegmentedCoord<RangedCoordusize>>>;

fn draw_map(svg: &mut String, reports: &[Report]) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::with_string(svg, (900, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot, legend) = root.split_vertically(460);
    let mut chart = ChartBuilder::on(&plot)
        .caption("grainsort stability map: worst outcome over mass ratio, e, model and N", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        // An integer range a..b holds b too: 0..n−1 gives n segments.
        .build_cartesian_2d((0..SLOPES.len() - 1).into_segmented(), (0..SIZE_RATIOS.len() - 1).into_segmented())?;
    // Labels at the centres of the cells.
    let label = |values: &[f64], v: &SegmentValue<usize>, unit: &str| match v {
        SegmentValue::CenterOf(i) => values.get(*i).map(|x| format!("{x}{unit}")).unwrap_or_default(),
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(SLOPES.len())
        .y_labels(SIZE_RATIOS.len())
        .x_label_formatter(&|v| label(&SLOPES, v, "°"))
        .y_label_formatter(&|v| label(&SIZE_RATIOS, v, ""))
        .x_desc("slope φ")
        .y_desc("size ratio r_A/r_B")
        .draw()?;
    let style = ("sans-serif", 14).into_font().into_text_style(&plot).pos(Pos::new(HPos::Center, VPos::Center));
    for (i, &slope) in SLOPES.iter().enumerate() {
        for (j, &ratio) in SIZE_RATIOS.iter().enumerate() {
            let here: Vec<&Report> =
                reports.iter().filter(|r| r.case.slope_deg == slope && r.case.size_ratio == ratio).collect();
            draw_cell(&mut chart, (i, j), &here, &style)?;
        }
    }
    draw_legend(&legend)?;
    root.present()?;
    Ok(())
}

/// Cell `(i, j)` of the map: coloured by the worst outcome of `here`, labelled with its
/// pass count.
fn draw_cell(
    chart: &mut MapChart,
    (i, j): (usize, usize),
    here: &[&Report],
    style: &TextStyle,
) -> Result<(), Box<dyn std::error::Error>> {
    let colour = match here.iter().map(|r| &r.outcome).max() {
        None => NOT_RUN,
        Some(Verdict::Ok) => PASSED,
        Some(Verdict::SolverFailure(_)) => SOLVER_FAILURE,
        Some(Verdict::Violation(_)) => VIOLATION,
    };
    let corners =
        [(SegmentValue::Exact(i), SegmentValue::Exact(j)), (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1))];
    chart.draw_series([Rectangle::new(corners.clone(), colour.filled())])?;
    chart.draw_series([Rectangle::new(corners, WHITE.stroke_width(3))])?;
    let passed = here.iter().filter(|r| r.outcome == Verdict::Ok).count();
    let text = if here.is_empty() { "not run".to_string() } else { format!("{passed}/{}", here.len()) };
    chart.draw_series([Text::new(text, (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)), style.clone())])?;
    Ok(())
}

/// The key to the map's colours, two to a row.
fn draw_legend(legend: &DrawingArea<SVGBackend, Shift>) -> Result<(), Box<dyn std::error::Error>> {
    for (k, (text, colour)) in [
        ("all passed", PASSED),
        ("typed solver failure (partial results kept)", SOLVER_FAILURE),
        ("finished but missed a requirement", VIOLATION),
        ("not in this run", NOT_RUN),
    ]
    .into_iter()
    .enumerate()
    {
        let (x, y) = (70 + 400 * (k as i32 % 2), 5 + 22 * (k as i32 / 2));
        legend.draw(&Rectangle::new([(x, y), (x + 16, y + 16)], colour.filled()))?;
        legend.draw(&Text::new(text, (x + 22, y + 2), ("sans-serif", 12)))?;
    }
    Ok(())
}
