//! SVG plots: final concentration profiles, centroids against τ, and sweep summaries.
//!
//! The plots are drawn from the files a run or a sweep wrote, so that `grainsort plot DIR`
//! and the plots written by `run` and `sweep` are the same. Each figure keeps its legend
//! in a column of its own, clear of the curves.

use super::{context, read_records, run_dir};
use crate::sweep::Record;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fs::File;
use std::io;
use std::io::{BufRead, BufReader};
use std::ops::Range;
use std::path::Path;
use std::path::PathBuf;

/// The final profiles of one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileCurve {
    /// Legend label of the scene ("" for a single run).
    pub label: String,
    /// Cell centres z = y/h.
    pub z: Vec<f64>,
    /// c_A at `z`.
    pub c_a: Vec<f64>,
    /// c_B at `z`.
    pub c_b: Vec<f64>,
}

/// The centroids of one scene over time.
#[derive(Debug, Clone, PartialEq)]
pub struct CentroidCurve {
    /// Legend label of the scene ("" for a single run).
    pub label: String,
    /// τ.
    pub tau: Vec<f64>,
    /// z_A(τ).
    pub z_a: Vec<f64>,
    /// z_B(τ).
    pub z_b: Vec<f64>,
}

const WIDTH: u32 = 960;
const HEIGHT: u32 = 600;
const LEGEND_WIDTH: u32 = 250;
/// Black, green and red as in the paper's figures, then more.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 150, 0),
    RGBColor(210, 0, 0),
    RGBColor(0, 70, 200),
    RGBColor(170, 0, 170),
    RGBColor(230, 130, 0),
    RGBColor(0, 160, 160),
    RGBColor(120, 80, 40),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

#[derive(Clone, Copy)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
}

/// A legend entry: text, colour and line kind.
type Entry = (String, RGBColor, Dash);

fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> io::Error {
    io::Error::other(format!("cannot draw plot: {e}"))
}

fn line<'a>(
    chart: &mut ChartContext<
        'a,
        SVGBackend<'a>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    dash: Dash,
) -> Result<(), DrawingAreaErrorKind<io::Error>> {
    let style = colour.stroke_width(2);
    match dash {
        Dash::Solid => chart.draw_series(LineSeries::new(points, style)).map(|_| ()),
        Dash::Dashed => chart.draw_series(DashedLineSeries::new(points, 10, 6, style)).map(|_| ()),
        Dash::Dotted => chart.draw_series(DashedLineSeries::new(points, 2, 5, colour.stroke_width(1))).map(|_| ()),
    }
}

/// Draws the legend entries in their own area, one per row.
fn legend(area: &DrawingArea<SVGBackend, Shift>, entries: &[Entry]) -> Result<(), DrawingAreaErrorKind<io::Error>> {
    let font = ("sans-serif", 17).into_font();
    for (row, (text, colour, dash)) in entries.iter().enumerate() {
        let y = 60 + 26 * row as i32;
        let segments: &[(i32, i32)] = match dash {
            Dash::Solid => &[(0, 40)],
            Dash::Dashed => &[(0, 12), (18, 30), (36, 40)],
            Dash::Dotted => &[(0, 2), (7, 9), (14, 16), (21, 23), (28, 30), (35, 37)],
        };
        for &(a, b) in segments {
            area.draw(&PathElement::new(vec![(10 + a, y), (10 + b, y)], colour.stroke_width(2)))?;
        }
        area.draw(&Text::new(text.clone(), (58, y - 8), font.clone()))?;
    }
    Ok(())
}

/// Smallest and largest of the values, widened a little so that nothing sits on the frame.
fn span(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.05 * lo.abs().max(1e-3) };
    (lo - pad)..(hi + pad)
}

fn with_label(what: &str, label: &str) -> String {
    if label.is_empty() {
        what.to_string()
    } else {
        format!("{what}, {label}")
    }
}

/// Figure of the final c_A(z), c_B(z) and the total c of each scene (the paper's Figs. 3, 5
/// and 6, left), with z = y/h upwards.
pub fn profiles(path: &Path, title: &str, curves: &[ProfileCurve]) -> io::Result<()> {
    let root = SVGBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let (plot, key) = root.split_horizontally(WIDTH - LEGEND_WIDTH);
    let c_max = curves.iter().flat_map(|c| c.c_a.iter().zip(&c.c_b).map(|(a, b)| a + b)).fold(0.0, f64::max);
    let z = span(curves.iter().flat_map(|c| c.z.iter().copied()));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..(1.05 * c_max).max(1e-6), z)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("volume concentration c_A, c_B, c")
        .y_desc("height z = y/h")
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(plot_error)?;
    let mut entries = Vec::new();
    for (i, c) in curves.iter().enumerate() {
        let total: Vec<(f64, f64)> = c.z.iter().zip(c.c_a.iter().zip(&c.c_b)).map(|(&z, (a, b))| (a + b, z)).collect();
        let a = c.z.iter().zip(&c.c_a).map(|(&z, &v)| (v, z)).collect();
        let b = c.z.iter().zip(&c.c_b).map(|(&z, &v)| (v, z)).collect();
        for (what, points, dash) in
            [("c_A", a, Dash::Solid), ("c_B", b, Dash::Dashed), ("total c", total, Dash::Dotted)]
        {
            line(&mut chart, points, colour(i), dash).map_err(plot_error)?;
            entries.push((with_label(what, &c.label), colour(i), dash));
        }
    }
    legend(&key, &entries).map_err(plot_error)?;
    root.present().map_err(plot_error)
}

/// Figure of the centroids z_A(τ) and z_B(τ) of each scene (the paper's Figs. 4, 5 and 6,
/// right), against τ or log₁₀ τ.
pub fn centroids(path: &Path, title: &str, curves: &[CentroidCurve], log_tau: bool) -> io::Result<()> {
    let root = SVGBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let (plot, key) = root.split_horizontally(WIDTH - LEGEND_WIDTH);
    // On a log axis τ = 0 has no place: the curves start at the first output.
    let x = |t: f64| if log_tau { t.log10() } else { t };
    let keep = |t: f64| !log_tau || t > 0.0;
    let taus = || curves.iter().flat_map(|c| c.tau.iter().copied().filter(|&t| keep(t)).map(x));
    let tau_range = if log_tau { span(taus()) } else { 0.0..span(taus()).end };
    let z_range = span(curves.iter().flat_map(|c| c.z_a.iter().chain(&c.z_b).copied()));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(70)
        .build_cartesian_2d(tau_range, z_range)
        .map_err(plot_error)?;
    // Decades only: 10⁻¹, 10⁰, 10¹, …
    let power = |v: &f64| {
        let k = v.round();
        if (v - k).abs() > 1e-9 {
            return String::new();
        }
        let sup: String = format!("{}", k as i64)
            .chars()
            .map(|c| match c {
                '-' => '⁻',
                d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
            })
            .collect();
        format!("10{sup}")
    };
    let plain = |v: &f64| format!("{v}");
    chart
        .configure_mesh()
        .x_desc(if log_tau { "dimensionless time τ (log scale)" } else { "dimensionless time τ" })
        .y_desc("centroid height z_A, z_B")
        .x_label_formatter(if log_tau { &power } else { &plain })
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(plot_error)?;
    let mut entries = Vec::new();
    for (i, c) in curves.iter().enumerate() {
        for (what, zs, dash) in [("z_A", &c.z_a, Dash::Solid), ("z_B", &c.z_b, Dash::Dashed)] {
            let points = c.tau.iter().zip(zs).filter(|(&t, _)| keep(t)).map(|(&t, &z)| (x(t), z)).collect();
            line(&mut chart, points, colour(i), dash).map_err(plot_error)?;
            entries.push((with_label(what, &c.label), colour(i), dash));
        }
    }
    legend(&key, &entries).map_err(plot_error)?;
    root.present().map_err(plot_error)
}

/// A number as an axis value, if the JSON value is one.
fn number(v: &serde_json::Value) -> Option<f64> {
    v.as_f64()
}

/// Figure of t_0.95, the final centroid separation z_A − z_B and the interface width of a
/// sweep against its numeric axis with the most values; the other axes make the series.
/// `None` when no axis is numeric and varied.
pub fn sweep_summary(path: &Path, title: &str, records: &[Record]) -> io::Result<Option<()>> {
    let Some(first) = records.first() else { return Ok(None) };
    let distinct = |k: &String| {
        let mut vals: Vec<f64> = records.iter().filter_map(|r| r.parameters.get(k).and_then(number)).collect();
        if vals.len() < records.len() {
            return 0; // not numeric everywhere
        }
        vals.sort_by(f64::total_cmp);
        vals.dedup();
        vals.len()
    };
    let Some(axis) = first.parameters.keys().filter(|k| distinct(k) > 1).max_by_key(|k| distinct(k)).cloned() else {
        return Ok(None);
    };
    let mut groups: Vec<(String, Vec<&Record>)> = Vec::new();
    for r in records {
        let label = parameter_label(r.parameters.iter().filter(|(k, _)| **k != axis));
        match groups.iter_mut().find(|(l, _)| *l == label) {
            Some((_, g)) => g.push(r),
            None => groups.push((label, vec![r])),
        }
    }
    let root = SVGBackend::new(path, (WIDTH + 300, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(plot_error)?;
    let panels = root.split_evenly((1, 3));
    type Metric = fn(&Record) -> Option<f64>;
    let metrics: [(&str, Metric); 3] = [
        ("log₁₀ t_0.95 (time to 95 % sorting)", |r| r.t_progress.get("0.95").map(|t| t.log10())),
        ("final separation z_A − z_B", |r| r.separation),
        ("interface width (10–90 % of X)", |r| r.interface_width),
    ];
    let x_name = symbol(&axis);
    for (panel, (name, metric)) in panels.iter().zip(metrics) {
        let xs = span(records.iter().filter_map(|r| number(&r.parameters[&axis])));
        let ys = span(records.iter().filter_map(metric));
        let mut chart = ChartBuilder::on(panel)
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(65)
            .build_cartesian_2d(xs, ys)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc(x_name.clone())
            .y_desc(name)
            .axis_desc_style(("sans-serif", 16))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(plot_error)?;
        for (i, (label, group)) in groups.iter().enumerate() {
            let mut points: Vec<(f64, f64)> =
                group.iter().filter_map(|r| Some((number(&r.parameters[&axis])?, metric(r)?))).collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            line(&mut chart, points.clone(), colour(i), Dash::Solid).map_err(plot_error)?;
            let series =
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, colour(i).filled()))).map_err(plot_error)?;
            if !label.is_empty() {
                series.label(label.clone()).legend(move |(x, y)| Circle::new((x + 8, y), 4, colour(i).filled()));
            }
        }
        if groups.len() > 1 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(plot_error)?;
        }
    }
    root.present().map_err(plot_error)?;
    Ok(Some(()))
}

/// The usual symbol of a scene key, for axis titles and legends.
pub fn symbol(key: &str) -> String {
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

/// A legend label from axis values: `φ = 20°, m_A/m_B = 1.5`.
pub fn parameter_label<'a>(parameters: impl Iterator<Item = (&'a String, &'a serde_json::Value)>) -> String {
    parameters
        .map(|(k, v)| (k, v.as_f64().map_or(v.to_string(), |x| format!("{x}"))))
        .map(|(k, v)| match k.as_str() {
            "slope_deg" => format!("φ = {v}°"),
            "size_ratio" => format!("r_A/r_B = {v}"),
            "mass_ratio" => format!("m_A/m_B = {v}"),
            _ => format!("{k} = {v}"),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn read_csv(path: &Path) -> io::Result<Option<Vec<Vec<f64>>>> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(context(path)(e)),
    };
    let mut rows = Vec::new();
    for line in BufReader::new(file).lines().skip(1) {
        // Empty fields (no progress) read as NaN.
        rows.push(line?.split(',').map(|f| f.parse().unwrap_or(f64::NAN)).collect());
    }
    Ok(Some(rows))
}

/// The last profile of a run directory's `profiles.csv`.
fn final_profile(dir: &Path, label: String) -> io::Result<Option<ProfileCurve>> {
    let Some(rows) = read_csv(&dir.join("profiles.csv"))? else { return Ok(None) };
    let Some(last) = rows.last().map(|r| r[0]) else { return Ok(None) };
    let rows: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] == last).collect();
    Ok(Some(ProfileCurve {
        label,
        z: rows.iter().map(|r| r[1]).collect(),
        c_a: rows.iter().map(|r| r[3]).collect(),
        c_b: rows.iter().map(|r| r[4]).collect(),
    }))
}

fn centroid_curve(dir: &Path, label: String) -> io::Result<Option<CentroidCurve>> {
    let Some(rows) = read_csv(&dir.join("centroids.csv"))? else { return Ok(None) };
    Ok(Some(CentroidCurve {
        label,
        tau: rows.iter().map(|r| r[0]).collect(),
        z_a: rows.iter().map(|r| r[1]).collect(),
        z_b: rows.iter().map(|r| r[2]).collect(),
    }))
}

/// Draws `profiles.svg`, `centroids.svg` and, for a sweep, `sweep.svg` in `dir` from the
/// files a run or a sweep wrote there; returns the paths written.
pub fn plot_dir(dir: &Path, title: &str, log_tau: bool) -> io::Result<Vec<PathBuf>> {
    let mut records = read_records(dir)?;
    records.sort_by_key(|r| r.index);
    let (mut profiles, mut centroids) = (Vec::new(), Vec::new());
    if records.is_empty() {
        profiles.extend(final_profile(dir, String::new())?);
        centroids.extend(centroid_curve(dir, String::new())?);
    }
    for r in &records {
        let label = parameter_label(r.parameters.iter());
        profiles.extend(final_profile(&run_dir(dir, &r.key), label.clone())?);
        centroids.extend(centroid_curve(&run_dir(dir, &r.key), label)?);
    }
    let mut written = Vec::new();
    if !profiles.is_empty() {
        let path = dir.join("profiles.svg");
        self::profiles(&path, &format!("{title}: final concentration profiles"), &profiles)?;
        written.push(path);
    }
    if !centroids.is_empty() {
        let path = dir.join("centroids.svg");
        self::centroids(&path, &format!("{title}: centroids of A and B"), &centroids, log_tau)?;
        written.push(path);
    }
    let path = dir.join("sweep.svg");
    if sweep_summary(&path, title, &records)?.is_some() {
        written.push(path);
    }
    if written.is_empty() {
        return Err(io::Error::new(
            io::ErrorKind::NotFound,
            format!("{}: no profiles.csv, centroids.csv or results.jsonl to plot", dir.display()),
        ));
    }
    Ok(written)
}

/// One panel of a tornado chart: bars (label, value), drawn largest |value| on top.
#[derive(Debug, Clone, PartialEq)]
pub struct TornadoPanel {
    /// Panel caption.
    pub title: String,
    /// The bars.
    pub bars: Vec<(String, f64)>,
}

/// A tornado chart: the panels side by side, each a horizontal bar per label around zero.
pub fn tornado(path: &Path, title: &str, panels: &[TornadoPanel]) -> io::Result<()> {
    let root = SVGBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(plot_error)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(&areas) {
        let mut bars = panel.bars.clone();
        bars.sort_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        let reach = bars.iter().fold(0.0f64, |m, b| m.max(b.1.abs())).max(1e-12) * 1.1;
        let rows = bars.len().max(1) as f64;
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 17))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(130)
            .build_cartesian_2d(-reach..reach, -0.5..rows - 0.5)
            .map_err(plot_error)?;
        let names: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        // Bar k is centred on y = k, where its label goes.
        let label = |y: &f64| {
            if (y - y.round()).abs() > 1e-9 || *y < 0.0 {
                return String::new();
            }
            names.get(y.round() as usize).cloned().unwrap_or_default()
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(bars.len() + 1)
            .x_labels(7)
            .y_label_formatter(&label)
            .x_desc("elasticity ∂ln Q/∂ln θ")
            .axis_desc_style(("sans-serif", 15))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(plot_error)?;
        chart
            .draw_series(bars.iter().enumerate().map(|(k, &(_, v))| {
                // Red where Q grows with θ, blue where it falls.
                let fill = if v >= 0.0 { RGBColor(0xc0, 0x39, 0x2b) } else { RGBColor(0x29, 0x80, 0xb9) };
                Rectangle::new([(0.0, k as f64 - 0.35), (v, k as f64 + 0.35)], fill.filled())
            }))
            .map_err(plot_error)?;
        let axis = PathElement::new(vec![(0.0, -0.5), (0.0, rows - 0.5)], BLACK);
        chart.draw_series(std::iter::once(axis)).map_err(plot_error)?;
    }
    root.present().map_err(plot_error)
}
