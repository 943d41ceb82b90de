//! SVG plots: final concentration profiles, centroids against τ, and sweep summaries.
//!
//! The plots are drawn from the files a run or a sweep wrote, so that `grainsort plot DIR`
//! and the plots written by `run` and `sweep` are the same. Titles name the scene (from each
//! run's `summary.json`); legends sit outside the axes. Up to [`MAX_OVERLAID`] scenes share one
//! set of axes, told apart by colour while the line style tells the quantity; more are drawn
//! as small multiples, one panel per scene on common axes. Sweep summaries tell series apart
//! by colour, line style and marker together.
//!
//! plotters places everything on whole units of its backend, so the figures are drawn in
//! [`UNITS_PER_PIXEL`] SVG units per displayed pixel and shown at their nominal size through
//! the `viewBox`: curves are placed to a fraction of a pixel and steep ones show no stairs.

use super::{read_records, run_dir, Contents, Opened, OutDir, RESULTS};
use crate::model::Evolution;
use crate::sweep::{Damaged, Record};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use std::fs::File;
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The most scenes drawn on one set of axes; more are drawn as small multiples.
pub const MAX_OVERLAID: usize = 12;

/// SVG units per displayed pixel.
pub const UNITS_PER_PIXEL: u32 = 4;
const S: i32 = UNITS_PER_PIXEL as i32;

/// Black, green and red as in the paper's figures, then colours that stay apart on white.
const PALETTE: [RGBColor; 12] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 150, 0),
    RGBColor(210, 0, 0),
    RGBColor(0, 70, 200),
    RGBColor(170, 0, 170),
    RGBColor(230, 130, 0),
    RGBColor(0, 160, 160),
    RGBColor(120, 80, 40),
    RGBColor(130, 130, 130),
    RGBColor(90, 170, 240),
    RGBColor(150, 150, 0),
    RGBColor(240, 100, 170),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Drawn once for every scene when the scenes' totals coincide.
const SHARED: RGBColor = RGBColor(90, 90, 90);

#[derive(Clone, Copy, Debug, PartialEq)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
}

const DASHES: [Dash; 3] = [Dash::Solid, Dash::Dashed, Dash::Dotted];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
}

const MARKERS: [Marker; 4] = [Marker::Circle, Marker::Square, Marker::Triangle, Marker::Diamond];

/// The look of series `i` of a sweep summary: colour, line style and marker all change from
/// one series to the next, so that no two of the first 144 look alike.
fn series_style(i: usize) -> (RGBColor, Dash, Marker) {
    (colour(i), DASHES[i % DASHES.len()], MARKERS[i % MARKERS.len()])
}

type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type Drawn = Result<(), DrawingAreaErrorKind<io::Error>>;

fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> io::Error {
    io::Error::other(format!("cannot draw plot: {e}"))
}

fn font(size: i32) -> FontDesc<'static> {
    ("sans-serif", f64::from(size * S)).into_font()
}

/// Draws a figure of `size` displayed pixels and returns its SVG text.
fn render(size: (u32, u32), draw: impl FnOnce(&Area) -> Drawn) -> io::Result<String> {
    let (w, h) = (size.0 * UNITS_PER_PIXEL, size.1 * UNITS_PER_PIXEL);
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root).map_err(plot_error)?;
        root.present().map_err(plot_error)?;
    }
    // The viewBox keeps the finer units; width and height say how large the figure shows.
    Ok(text.replacen(
        &format!("width=\"{w}\" height=\"{h}\""),
        &format!("width=\"{}\" height=\"{}\"", size.0, size.1),
        1,
    ))
}

/// Draws a curve in one of the line styles; widths are in displayed pixels.
fn line(chart: &mut Chart, points: Vec<(f64, f64)>, colour: RGBColor, dash: Dash, width: i32) -> Drawn {
    let style = colour.stroke_width((width * S) as u32);
    match dash {
        Dash::Solid => chart.draw_series(LineSeries::new(points, style)).map(drop),
        Dash::Dashed => chart.draw_series(DashedLineSeries::new(points, 9 * S, 5 * S, style)).map(drop),
        Dash::Dotted => chart
            .draw_series(DashedLineSeries::new(
                points,
                2 * S,
                4 * S,
                colour.stroke_width((width * S / 2).max(S) as u32),
            ))
            .map(drop),
    }
}

fn markers(chart: &mut Chart, points: &[(f64, f64)], colour: RGBColor, marker: Marker) -> Drawn {
    let style = colour.filled();
    let r = 4 * S;
    let at = |p: (f64, f64)| EmptyElement::at(p);
    match marker {
        Marker::Circle => chart.draw_series(points.iter().map(|&p| Circle::new(p, r, style))).map(drop),
        Marker::Square => {
            chart.draw_series(points.iter().map(|&p| at(p) + Rectangle::new([(-r, -r), (r, r)], style))).map(drop)
        }
        Marker::Triangle => chart
            .draw_series(
                points.iter().map(|&p| at(p) + Polygon::new(vec![(0, -r - S), (r + S, r), (-r - S, r)], style)),
            )
            .map(drop),
        Marker::Diamond => chart
            .draw_series(
                points
                    .iter()
                    .map(|&p| at(p) + Polygon::new(vec![(0, -r - S), (r + S, 0), (0, r + S), (-r - S, 0)], style)),
            )
            .map(drop),
    }
}

/// A legend entry: what it shows, how it is drawn.
#[derive(Clone, Debug)]
struct Entry {
    text: String,
    colour: RGBColor,
    /// A line in this style, or a filled square when `None` (a scene's colour).
    dash: Option<Dash>,
    marker: Option<Marker>,
}

impl Entry {
    fn line(text: &str, dash: Dash) -> Entry {
        Entry { text: text.into(), colour: BLACK, dash: Some(dash), marker: None }
    }

    fn swatch(text: &str, colour: RGBColor) -> Entry {
        Entry { text: text.into(), colour, dash: None, marker: None }
    }
}

const ENTRY_HEIGHT: i32 = 24;
const KEY_WIDTH: i32 = 44;

/// The width of a text in displayed pixels, generously: sans-serif glyphs average about
/// 0.55 of the font size.
fn text_width(text: &str, size: i32) -> i32 {
    (text.chars().count() as f64 * 0.58 * f64::from(size)).ceil() as i32
}

/// Draws one legend entry with its key at (x, y), in displayed pixels.
fn entry(area: &Area, e: &Entry, x: i32, y: i32) -> Drawn {
    let (x, y) = (x * S, y * S);
    let mid = y + ENTRY_HEIGHT * S / 2;
    let key = KEY_WIDTH * S - 8 * S;
    match e.dash {
        Some(dash) => {
            let (segments, width): (&[(i32, i32)], i32) = match dash {
                Dash::Solid => (&[(0, 36)], 2),
                Dash::Dashed => (&[(0, 9), (14, 23), (28, 36)], 2),
                Dash::Dotted => (&[(0, 2), (6, 8), (12, 14), (18, 20), (24, 26), (30, 32), (34, 36)], 1),
            };
            for &(a, b) in segments {
                let path = vec![(x + a * key / 36, mid), (x + b * key / 36, mid)];
                area.draw(&PathElement::new(path, e.colour.stroke_width((width * S) as u32)))?;
            }
        }
        None => area.draw(&Rectangle::new([(x + 8 * S, mid - 7 * S), (x + 22 * S, mid + 7 * S)], e.colour.filled()))?,
    }
    if let Some(m) = e.marker {
        let c = (x + key / 2, mid);
        let r = 4 * S;
        let style = e.colour.filled();
        match m {
            Marker::Circle => area.draw(&Circle::new(c, r, style))?,
            Marker::Square => area.draw(&Rectangle::new([(c.0 - r, c.1 - r), (c.0 + r, c.1 + r)], style))?,
            Marker::Triangle => area
                .draw(&Polygon::new(vec![(c.0, c.1 - r - S), (c.0 + r + S, c.1 + r), (c.0 - r - S, c.1 + r)], style))?,
            Marker::Diamond => area.draw(&Polygon::new(
                vec![(c.0, c.1 - r - S), (c.0 + r + S, c.1), (c.0, c.1 + r + S), (c.0 - r - S, c.1)],
                style,
            ))?,
        }
    }
    let text = Text::new(e.text.clone(), (x + KEY_WIDTH * S, mid - 8 * S), font(15));
    area.draw(&text)
}

/// The legend as a column, one entry a row, from `top`; an entry without text is a gap.
fn legend_column(area: &Area, entries: &[Entry], top: i32) -> Drawn {
    for (row, e) in entries.iter().enumerate().filter(|(_, e)| !e.text.is_empty()) {
        entry(area, e, 12, top + ENTRY_HEIGHT * row as i32)?;
    }
    Ok(())
}

fn legend_column_width(entries: &[Entry]) -> i32 {
    entries.iter().map(|e| 12 + KEY_WIDTH + text_width(&e.text, 15) + 12).max().unwrap_or(0)
}

/// The legend as one row, centred in `area`.
fn legend_row(area: &Area, entries: &[Entry]) -> Drawn {
    let widths: Vec<i32> = entries.iter().map(|e| KEY_WIDTH + text_width(&e.text, 15) + 24).collect();
    let (w, _) = area.dim_in_pixel();
    let mut x = (w as i32 / S - widths.iter().sum::<i32>()).max(0) / 2;
    for (e, width) in entries.iter().zip(widths) {
        entry(area, e, x, 4)?;
        x += width;
    }
    Ok(())
}

/// What a figure shows, and for which scene: the two lines of its title.
#[derive(Debug, Clone, PartialEq)]
struct Heading {
    what: String,
    scene: String,
}

const HEADING_HEIGHT: u32 = 64;

fn heading(area: &Area, h: &Heading) -> Drawn {
    let (w, _) = area.dim_in_pixel();
    let centre = |text: &str, size: i32| (w as i32 - text_width(text, size) * S).max(0) / 2;
    area.draw(&Text::new(h.what.clone(), (centre(&h.what, 21), 10 * S), font(21)))?;
    area.draw(&Text::new(h.scene.clone(), (centre(&h.scene, 16), 38 * S), font(16).color(&RGBColor(60, 60, 60))))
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

/// The whole decades around a range of log₁₀ values, so that the axis starts and ends on a label.
fn decades(range: Range<f64>) -> Range<f64> {
    let (lo, hi) = (range.start.floor(), range.end.ceil());
    lo..hi.max(lo + 1.0)
}

fn superscript(k: i64) -> String {
    k.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect()
}

/// A number for a title or legend, to four significant digits: 6000, 22.5, 1.431·10⁵.
pub(crate) fn number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i64;
    let trim = |s: String| if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if (-3..5).contains(&e) {
        trim(format!("{v:.*}", (3 - e).max(0) as usize))
    } else {
        let m = v / 10f64.powi(e as i32);
        format!("{}·10{}", trim(format!("{m:.3}")), superscript(e))
    }
}

/// Ticks of a log₁₀ axis over `range` (in log₁₀ units): the labelled values with their
/// labels, and the values of faint lines between them. Whole decades when the axis spans two
/// or more, else 1-2-5 or 1…9 times a power of ten, else evenly spaced round values.
fn log_ticks(range: &Range<f64>) -> (Vec<(f64, String)>, Vec<f64>) {
    let (lo, hi) = (range.start, range.end);
    let within = |v: &f64| (lo - 1e-9..=hi + 1e-9).contains(&v.log10());
    let powers = (lo.floor() as i32)..=(hi.ceil() as i32);
    let times = |ms: &[f64]| -> Vec<f64> {
        powers.clone().flat_map(|k| ms.iter().map(move |m| m * 10f64.powi(k))).filter(within).collect()
    };
    let decades: Vec<f64> = times(&[1.0]);
    if decades.len() >= 2 {
        let minor = times(&[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        let every = decades.len().div_ceil(8); // at most 8 labels
        let labels = decades
            .iter()
            .enumerate()
            .filter(|(i, _)| i % every == 0)
            .map(|(_, &v)| (v, format!("10{}", superscript(v.log10().round() as i64))))
            .collect();
        return (labels, minor);
    }
    let plain = |vs: Vec<f64>| vs.into_iter().map(|v| (v, number(v))).collect::<Vec<_>>();
    for ms in [&[1.0, 2.0, 5.0][..], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]] {
        let vs = times(ms);
        if vs.len() >= 3 {
            return (plain(vs), Vec::new());
        }
    }
    let (a, b) = (10f64.powf(lo), 10f64.powf(hi));
    let raw = (b - a) / 4.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * magnitude).find(|&s| s >= raw).unwrap_or(raw);
    let vs = ((a / step).ceil() as i64..=(b / step).floor() as i64).map(|k| k as f64 * step).collect();
    (plain(vs), Vec::new())
}

/// The width, in decades, of the break that stands for τ = 0 on a log τ axis.
const ZERO_GAP: f64 = 0.6;

/// Draws a log₁₀ axis that plotters left bare: lines, tick marks and labels at [`log_ticks`].
/// With `zero_left` (x only), the first [`ZERO_GAP`] is a break: its left end is labelled 0.
fn log_axis(chart: &mut Chart, frame: &Frame, vertical_lines: bool, zero_left: bool) -> Drawn {
    let (xs, ys) = (chart.x_range(), chart.y_range());
    let range = if vertical_lines { xs.clone() } else { ys.clone() };
    let (mut labels, mut minor) = log_ticks(&range);
    if zero_left {
        let first = range.start + ZERO_GAP;
        minor.retain(|&v| v.log10() >= first);
        labels.retain(|(v, _)| v.log10() >= first - 1e-9);
        labels.insert(0, (10f64.powf(range.start), "0".into()));
        // Two slanted strokes across the axis in the middle of the break.
        let mid = chart.backend_coord(&(range.start + ZERO_GAP / 2.0, ys.start));
        let here = chart.backend_coord(&(range.start, ys.start));
        let m = mid.0 - here.0;
        let (w, h) = (6 * S, 6 * S);
        let stroke = BLACK.stroke_width(S as u32);
        let strokes = EmptyElement::at((range.start, ys.start))
            + Rectangle::new([(m - w, -h / 2), (m + w, h / 2)], WHITE.filled())
            + PathElement::new(vec![(m - w, h), (m, -h)], stroke)
            + PathElement::new(vec![(m, h), (m + w, -h)], stroke);
        chart.draw_series([strokes])?;
    }
    let faint = BLACK.mix(0.06).stroke_width(S as u32);
    let bold = BLACK.mix(0.16).stroke_width(S as u32);
    let across = |v: f64| {
        let v = v.log10();
        if vertical_lines {
            vec![(v, ys.start), (v, ys.end)]
        } else {
            vec![(xs.start, v), (xs.end, v)]
        }
    };
    chart.draw_series(minor.iter().map(|&v| PathElement::new(across(v), faint)))?;
    chart.draw_series(labels.iter().map(|(v, _)| PathElement::new(across(*v), bold)))?;
    let tick = 5 * S;
    let style = TextStyle::from(font(frame.labels));
    for (v, text) in labels {
        let v = v.log10();
        if vertical_lines {
            let at = EmptyElement::at((v, ys.start))
                + PathElement::new(vec![(0, 0), (0, tick)], BLACK.stroke_width(S as u32))
                + Text::new(text, (0, tick + 3 * S), style.pos(Pos::new(HPos::Center, VPos::Top)));
            chart.draw_series([at])?;
        } else {
            let at = EmptyElement::at((xs.start, v))
                + PathElement::new(vec![(0, 0), (-tick, 0)], BLACK.stroke_width(S as u32))
                + Text::new(text, (-tick - 3 * S, 0), style.pos(Pos::new(HPos::Right, VPos::Center)));
            chart.draw_series([at])?;
        }
    }
    Ok(())
}

/// Axes of one set of panels: ranges, titles and whether x is log₁₀ τ.
struct Axes<'a> {
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &'a str,
    y_desc: &'a str,
    log_x: bool,
    log_y: bool,
    /// On a log x axis, the first decade is a break and its left end stands for x = 0.
    zero_left: bool,
}

/// Sizes in displayed pixels of one chart's margins and labels.
struct Frame {
    /// Most labels on a linear axis.
    ticks: usize,
    margin: i32,
    x_label_area: i32,
    y_label_area: i32,
    labels: i32,
    descs: i32,
}

const LARGE: Frame = Frame { ticks: 10, margin: 14, x_label_area: 55, y_label_area: 70, labels: 15, descs: 17 };
const SMALL: Frame = Frame { ticks: 5, margin: 6, x_label_area: 44, y_label_area: 58, labels: 12, descs: 13 };

/// Builds a chart on `area` with its mesh, labels and, for log axes, decade lines.
fn chart<'a, 'b>(
    area: &'a Area<'b>,
    axes: &Axes,
    frame: &Frame,
    caption: Option<&str>,
    descs: (bool, bool),
) -> Result<Chart<'a, 'b>, DrawingAreaErrorKind<io::Error>> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(frame.margin * S)
        .x_label_area_size(frame.x_label_area * S)
        .y_label_area_size(frame.y_label_area * S);
    if let Some(c) = caption {
        builder.caption(c, font(frame.descs));
    }
    let mut chart = builder.build_cartesian_2d(axes.x.clone(), axes.y.clone())?;
    let plain = |v: &f64| number(*v);
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&plain)
        .y_label_formatter(&plain)
        .bold_line_style(BLACK.mix(0.16).stroke_width(S as u32))
        .light_line_style(BLACK.mix(0.05).stroke_width(S as u32))
        .axis_style(BLACK.stroke_width(S as u32))
        .set_all_tick_mark_size(5 * S)
        .axis_desc_style(font(frame.descs))
        .label_style(font(frame.labels));
    mesh.max_light_lines(4).x_labels(frame.ticks).y_labels(frame.ticks);
    // A log axis is drawn by `log_axis`.
    if axes.log_x {
        mesh.x_labels(0).x_max_light_lines(0);
    }
    if axes.log_y {
        mesh.y_labels(0).y_max_light_lines(0);
    }
    if descs.0 {
        mesh.x_desc(axes.x_desc);
    }
    if descs.1 {
        mesh.y_desc(axes.y_desc);
    }
    mesh.draw()?;
    if axes.log_x {
        log_axis(&mut chart, frame, true, axes.zero_left)?;
    }
    if axes.log_y {
        log_axis(&mut chart, frame, false, false)?;
    }
    Ok(chart)
}

/// The curves of one scene: its legend label and its lines, one per quantity.
struct SceneLines {
    label: String,
    lines: Vec<(Dash, Vec<(f64, f64)>)>,
}

/// A figure of several scenes over the same quantities.
struct Figure<'a> {
    heading: Heading,
    axes: Axes<'a>,
    /// The quantities and their line styles, as the legend names them.
    quantities: &'a [(&'a str, Dash)],
    scenes: Vec<SceneLines>,
    /// Lines that are the same for every scene (coincident totals), drawn once.
    shared: Vec<(Dash, Vec<(f64, f64)>)>,
}

impl Figure<'_> {
    fn render(&self) -> io::Result<String> {
        if self.scenes.len() > MAX_OVERLAID {
            self.small_multiples()
        } else {
            self.overlaid()
        }
    }

    /// One set of axes, a colour per scene, the legend in a column on the right.
    fn overlaid(&self) -> io::Result<String> {
        let mut entries: Vec<Entry> = self.quantities.iter().map(|&(q, d)| Entry::line(q, d)).collect();
        let named: Vec<Entry> = self
            .scenes
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.label.is_empty())
            .map(|(i, s)| Entry::swatch(&s.label, colour(i)))
            .collect();
        if !named.is_empty() {
            entries.push(Entry::swatch("", WHITE));
            entries.extend(named);
        }
        let plot_width = 720;
        let key_width = legend_column_width(&entries).max(180) as u32;
        let height = (HEADING_HEIGHT as i32 + 60 + ENTRY_HEIGHT * entries.len() as i32).max(620) as u32;
        render((plot_width + key_width, height), |root| {
            let (top, body) = root.split_vertically(HEADING_HEIGHT * UNITS_PER_PIXEL);
            heading(&top, &self.heading)?;
            let (plot, key) = body.split_horizontally(plot_width * UNITS_PER_PIXEL);
            let mut chart = chart(&plot, &self.axes, &LARGE, None, (true, true))?;
            for (dash, points) in &self.shared {
                line(&mut chart, points.clone(), SHARED, *dash, 2)?;
            }
            for (i, s) in self.scenes.iter().enumerate() {
                for (dash, points) in &s.lines {
                    line(&mut chart, points.clone(), colour(i), *dash, 2)?;
                }
            }
            legend_column(&key, &entries, LARGE.margin)
        })
    }

    /// A panel per scene on common axes, titled with the scene; the legend of the quantities above them.
    fn small_multiples(&self) -> io::Result<String> {
        let n = self.scenes.len();
        let cols = (n as f64).sqrt().ceil() as usize;
        let rows = n.div_ceil(cols);
        let (panel_w, panel_h) = (300, 250);
        let key_height = 34;
        let size = (cols as u32 * panel_w + 20, HEADING_HEIGHT + key_height + rows as u32 * panel_h + 10);
        let entries: Vec<Entry> = self.quantities.iter().map(|&(q, d)| Entry::line(q, d)).collect();
        render(size, |root| {
            let (top, rest) = root.split_vertically(HEADING_HEIGHT * UNITS_PER_PIXEL);
            heading(&top, &self.heading)?;
            let (key, grid) = rest.split_vertically(key_height * UNITS_PER_PIXEL);
            legend_row(&key, &entries)?;
            let grid = grid.margin(0, 10 * S, 10 * S, 10 * S);
            for (k, panel) in grid.split_evenly((rows, cols)).iter().enumerate() {
                let Some(s) = self.scenes.get(k) else { break };
                let (row, col) = (k / cols, k % cols);
                let last_row = row == rows - 1 || k + cols >= n;
                let mut chart = chart(panel, &self.axes, &SMALL, Some(&s.label), (last_row, col == 0))?;
                for (dash, points) in &s.lines {
                    line(&mut chart, points.clone(), BLACK, *dash, 2)?;
                }
            }
            Ok(())
        })
    }
}

/// The final profiles of one scene.
#[derive(Debug, Clone, PartialEq)]
struct ProfileCurve {
    /// Legend label of the scene ("" for a single run).
    label: String,
    /// τ of the profile.
    tau: f64,
    /// Cell centres z = y/h.
    z: Vec<f64>,
    /// c_A at `z`.
    c_a: Vec<f64>,
    /// c_B at `z`.
    c_b: Vec<f64>,
    /// The time of the profile in s and the heights y = z h in m, when the run had `[grains]`.
    si: Option<(f64, Vec<f64>)>,
    /// Whether `tau` is the distance x' and the time in s the distance in m (a downstream run).
    downstream: bool,
}

impl ProfileCurve {
    /// The heights to plot: y in m when `metres`, else z.
    fn heights(&self, metres: bool) -> &[f64] {
        match (&self.si, metres) {
            (Some((_, y)), true) => y,
            _ => &self.z,
        }
    }

    fn total(&self, metres: bool) -> Vec<(f64, f64)> {
        self.heights(metres).iter().zip(self.c_a.iter().zip(&self.c_b)).map(|(&z, (a, b))| (a + b, z)).collect()
    }

    /// "τ = …", with the time in seconds when the run had `[grains]`; downstream "x' = …"
    /// and the distance in metres.
    fn time(&self) -> String {
        let (symbol, si, unit) = if self.downstream { ("x'", "x", "m") } else { ("τ", "t", "s") };
        match self.si {
            Some((t, _)) => format!("{symbol} = {} ({si} = {} {unit})", number(self.tau), number(t)),
            None => format!("{symbol} = {}", number(self.tau)),
        }
    }
}

/// The centroids of one scene over time.
#[derive(Debug, Clone, PartialEq)]
struct CentroidCurve {
    /// Legend label of the scene ("" for a single run).
    label: String,
    /// τ.
    tau: Vec<f64>,
    /// z_A(τ).
    z_a: Vec<f64>,
    /// z_B(τ).
    z_b: Vec<f64>,
    /// t in s at each τ, when the run had `[grains]`.
    t: Option<Vec<f64>>,
    /// Whether τ is the distance x' and t the distance in m (a downstream run).
    downstream: bool,
}

/// Whether every curve has the same total concentration c(z), to plotting accuracy.
fn totals_coincide(curves: &[ProfileCurve], metres: bool) -> bool {
    let first = curves[0].total(metres);
    let scale = first.iter().fold(0.0f64, |m, p| m.max(p.0.abs())).max(1e-300);
    curves[1..].iter().all(|c| {
        let t = c.total(metres);
        t.len() == first.len()
            && t.iter().zip(&first).all(|(a, b)| (a.1 - b.1).abs() <= 1e-9 && (a.0 - b.0).abs() <= 1e-6 * scale)
    })
}

/// Figure of the final c_A(z), c_B(z) and the total c of each scene (the paper's Figs. 3, 5
/// and 6, left), with z = y/h upwards, or y in metres when every run had `[grains]`.
fn profiles_svg(heading: Heading, curves: &[ProfileCurve]) -> io::Result<String> {
    let metres = curves.iter().all(|c| c.si.is_some());
    let c_max = curves.iter().flat_map(|c| c.total(metres).into_iter().map(|p| p.0)).fold(0.0, f64::max);
    let shared_total = curves.len() > 1 && totals_coincide(curves, metres);
    let scenes = curves
        .iter()
        .map(|c| {
            let a = c.heights(metres).iter().zip(&c.c_a).map(|(&z, &v)| (v, z)).collect();
            let b = c.heights(metres).iter().zip(&c.c_b).map(|(&z, &v)| (v, z)).collect();
            let mut lines = vec![(Dash::Solid, a), (Dash::Dashed, b)];
            if !shared_total || curves.len() > MAX_OVERLAID {
                lines.push((Dash::Dotted, c.total(metres)));
            }
            SceneLines { label: c.label.clone(), lines }
        })
        .collect();
    let shared = if shared_total { vec![(Dash::Dotted, curves[0].total(metres))] } else { Vec::new() };
    let total = if shared_total { "total c (all scenes)" } else { "total c" };
    Figure {
        heading,
        axes: Axes {
            x: 0.0..(1.05 * c_max).max(1e-6),
            y: span(curves.iter().flat_map(|c| c.heights(metres).iter().copied())),
            x_desc: "volume concentration c_A, c_B, c",
            y_desc: if metres { "height y above the bed, m" } else { "height z = y/h" },
            log_x: false,
            log_y: false,
            zero_left: false,
        },
        quantities: &[("c_A", Dash::Solid), ("c_B", Dash::Dashed), (total, Dash::Dotted)],
        scenes,
        shared,
    }
    .render()
}

/// Figure of the centroids z_A(τ) and z_B(τ) of each scene (the paper's Figs. 4, 5 and 6,
/// right), against τ or log₁₀ τ.
fn centroids_svg(heading: Heading, curves: &[CentroidCurve], log_tau: bool) -> io::Result<String> {
    // In seconds (downstream metres) when every run had `[grains]`.
    let seconds = curves.iter().all(|c| c.t.is_some());
    let downstream = curves.iter().all(|c| c.downstream);
    let times = |c: &'_ CentroidCurve| -> Vec<f64> {
        match (&c.t, seconds) {
            (Some(t), true) => t.clone(),
            _ => c.tau.clone(),
        }
    };
    let times: Vec<Vec<f64>> = curves.iter().map(times).collect();
    let positive = || times.iter().flat_map(|t| t.iter().copied().filter(|&t| t > 0.0));
    let (first, last) = positive().fold((f64::INFINITY, 0.0f64), |(a, b), t| (a.min(t), b.max(t)));
    // On a log axis τ = 0 has no place of its own: a decade before the first output stands
    // for it, as a break, so that every curve starts where its run started.
    let from_zero = log_tau && first.is_finite() && times.iter().any(|t| t.first() == Some(&0.0));
    let tau_range = match (log_tau, first.is_finite()) {
        (true, true) => {
            let d = decades(first.log10()..last.log10());
            if from_zero {
                (first.log10() - ZERO_GAP)..d.end
            } else {
                d
            }
        }
        (true, false) => 0.0..1.0,
        (false, _) => 0.0..span(positive()).end,
    };
    let x = |t: f64| match (log_tau, t > 0.0) {
        (false, _) => t,
        (true, true) => t.log10(),
        (true, false) => tau_range.start,
    };
    let keep = |t: f64| !log_tau || t > 0.0 || from_zero;
    let scenes = curves
        .iter()
        .zip(&times)
        .map(|(c, times)| {
            let points = |zs: &[f64]| -> Vec<(f64, f64)> {
                times.iter().zip(zs).filter(|(&t, _)| keep(t)).map(|(&t, &z)| (x(t), z)).collect()
            };
            let (a, b) = (points(&c.z_a), points(&c.z_b));
            let mut lines = Vec::new();
            // The stretch from τ = 0 to the first output is not resolved: dotted.
            for (dash, p) in [(Dash::Solid, a), (Dash::Dashed, b)] {
                match (from_zero && times.first() == Some(&0.0), p.len()) {
                    (true, 2..) => {
                        lines.push((Dash::Dotted, p[..2].to_vec()));
                        lines.push((dash, p[1..].to_vec()));
                    }
                    _ => lines.push((dash, p)),
                }
            }
            SceneLines { label: c.label.clone(), lines }
        })
        .collect();
    let quantities: &[(&str, Dash)] = if from_zero {
        let dotted = match (downstream, seconds) {
            (false, true) => "from t = 0 to the first output",
            (false, false) => "from τ = 0 to the first output",
            (true, true) => "from x = 0 to the first station",
            (true, false) => "from x' = 0 to the first station",
        };
        &[("z_A", Dash::Solid), ("z_B", Dash::Dashed), (dotted, Dash::Dotted)]
    } else {
        &[("z_A", Dash::Solid), ("z_B", Dash::Dashed)]
    };
    Figure {
        heading,
        axes: Axes {
            x: tau_range.clone(),
            y: span(curves.iter().flat_map(|c| c.z_a.iter().chain(&c.z_b).copied())),
            x_desc: match (downstream, seconds, log_tau) {
                (false, true, true) => "time t, s (log scale)",
                (false, true, false) => "time t, s",
                (false, false, true) => "dimensionless time τ (log scale)",
                (false, false, false) => Evolution::Time.described(),
                (true, true, true) => "distance downstream x, m (log scale)",
                (true, true, false) => "distance downstream x, m",
                (true, false, true) => "dimensionless distance x' = x/r_AB (log scale)",
                (true, false, false) => Evolution::Downstream.described(),
            },
            y_desc: "centroid height z_A, z_B",
            log_x: log_tau,
            log_y: false,
            zero_left: from_zero,
        },
        quantities,
        scenes,
        shared: Vec::new(),
    }
    .render()
}

/// A sweep summary's quantity of a record.
type Metric = fn(&Record) -> Option<f64>;

/// The quantities of a sweep summary, each in its own panel: title and whether log₁₀ is plotted.
const METRICS: [(&str, Metric, bool); 3] = [
    ("t_0.95 (time to 95 % sorting)", |r| r.summary.time_to_progress(0.95).map(f64::log10), true),
    ("final separation z_A − z_B", |r| r.summary.separation, false),
    ("interface width (X from −0.4 to 0.4)", |r| r.summary.interface_width.filter(|&w| w > 0.0).map(f64::log10), true),
];

/// The numeric values of a parameter, if every record has a number there.
fn numeric(records: &[Record], key: &str) -> Option<Vec<f64>> {
    records.iter().map(|r| r.parameters.get(key).and_then(|v| v.as_f64())).collect()
}

fn distinct(values: &[String]) -> usize {
    let mut v = values.to_vec();
    v.sort();
    v.dedup();
    v.len()
}

/// Figure of t_0.95, the final centroid separation z_A − z_B and the interface width of a
/// sweep against its numeric axis with the most values; the other axes make the series. With
/// more than [`MAX_OVERLAID`] series, a row of panels per value of the next axis. `None` when
/// no axis is numeric and varied.
fn sweep_svg(records: &[Record], scene: &str, title: Option<&str>) -> io::Result<Option<String>> {
    let Some(first) = records.first() else { return Ok(None) };
    let keys: Vec<&str> = first.parameters.keys().map(String::as_str).collect();
    let count = |k: &str| {
        distinct(
            &records.iter().map(|r| r.parameters.get(k).map_or(String::new(), |v| v.to_string())).collect::<Vec<_>>(),
        )
    };
    let Some(axis) = keys
        .iter()
        .copied()
        .filter(|&k| numeric(records, k).is_some() && count(k) > 1)
        .max_by_key(|&k| count(k))
        .map(str::to_string)
    else {
        return Ok(None);
    };
    let label_without =
        |r: &Record, skip: &[&str]| parameter_label(r.parameters.iter().filter(|(k, _)| !skip.contains(&k.as_str())));
    let series_labels = distinct(&records.iter().map(|r| label_without(r, &[&axis])).collect::<Vec<_>>());
    // Rows of panels by the next axis, when one set of panels would hold too many series.
    let row_axis = (series_labels > MAX_OVERLAID)
        .then(|| {
            keys.iter().copied().filter(|&k| k != axis && count(k) > 1).max_by_key(|&k| count(k)).map(str::to_string)
        })
        .flatten();
    let skip: Vec<&str> = [Some(axis.as_str()), row_axis.as_deref()].into_iter().flatten().collect();
    let mut rows: Vec<(String, Vec<&Record>)> = Vec::new();
    let mut series: Vec<String> = Vec::new();
    for r in records {
        let row = row_axis
            .as_ref()
            .map_or(String::new(), |k| parameter_label(r.parameters.iter().filter(|(key, _)| *key == k)));
        match rows.iter_mut().find(|(l, _)| *l == row) {
            Some((_, g)) => g.push(r),
            None => rows.push((row, vec![r])),
        }
        let s = label_without(r, &skip);
        if !series.contains(&s) {
            series.push(s);
        }
    }
    let entries: Vec<Entry> = series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.is_empty())
        .map(|(i, s)| {
            let (colour, dash, marker) = series_style(i);
            Entry { text: s.clone(), colour, dash: Some(dash), marker: Some(marker) }
        })
        .collect();
    let xs = span(records.iter().filter_map(|r| r.parameters.get(&axis).and_then(|v| v.as_f64())));
    let x_name = symbol(&axis);
    let panel = (380, 320);
    let key_width = if entries.is_empty() { 0 } else { legend_column_width(&entries).max(160) as u32 };
    let row_title = if row_axis.is_some() { 26 } else { 0 };
    let height = HEADING_HEIGHT + rows.len() as u32 * (panel.1 + row_title);
    let height = height.max(HEADING_HEIGHT + 40 + (ENTRY_HEIGHT as u32) * entries.len() as u32);
    let what = format!(
        "{}time to 95 % sorting, final separation and interface width against {}",
        title.map_or(String::new(), |t| format!("{t}: ")),
        short_symbol(&axis)
    );
    let heading_text = Heading { what: capitalise(&what), scene: scene.to_string() };
    let svg = render((3 * panel.0 + key_width, height), |root| {
        let (top, body) = root.split_vertically(HEADING_HEIGHT * UNITS_PER_PIXEL);
        heading(&top, &heading_text)?;
        let (grid, key) = body.split_horizontally(3 * panel.0 * UNITS_PER_PIXEL);
        legend_column(&key, &entries, LARGE.margin)?;
        let row_areas = grid.split_evenly((rows.len(), 1));
        for ((row_label, group), area) in rows.iter().zip(&row_areas) {
            let (title_area, panels) = area.split_vertically(row_title * UNITS_PER_PIXEL);
            if !row_label.is_empty() {
                title_area.draw(&Text::new(row_label.clone(), (12 * S, 4 * S), font(16)))?;
            }
            for (panel, (name, metric, log)) in panels.split_evenly((1, 3)).iter().zip(METRICS) {
                let ys = span(records.iter().filter_map(metric));
                let axes = Axes {
                    x: xs.clone(),
                    y: ys,
                    x_desc: &x_name,
                    y_desc: name,
                    log_x: false,
                    log_y: log,
                    zero_left: false,
                };
                let mut chart = chart(panel, &axes, &LARGE, None, (true, true))?;
                for (i, s) in series.iter().enumerate() {
                    let mut points: Vec<(f64, Option<f64>)> = group
                        .iter()
                        .filter(|r| label_without(r, &skip) == *s)
                        .filter_map(|r| Some((r.parameters.get(&axis).and_then(|v| v.as_f64())?, metric(r))))
                        .collect();
                    points.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let (colour, dash, marker) = series_style(i);
                    // A missing value breaks the line rather than being bridged.
                    for run in points.split(|p| p.1.is_none()) {
                        let run: Vec<(f64, f64)> = run.iter().filter_map(|&(x, y)| Some((x, y?))).collect();
                        line(&mut chart, run.clone(), colour, dash, 2)?;
                        markers(&mut chart, &run, colour, marker)?;
                    }
                }
            }
        }
        Ok(())
    })?;
    Ok(Some(svg))
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

/// The usual symbol of a scene key, for axis titles.
fn symbol(key: &str) -> String {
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
fn short_symbol(key: &str) -> String {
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
fn parameter(key: &str, value: &serde_json::Value) -> String {
    let v = match value {
        serde_json::Value::String(s) => s.clone(),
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
fn parameter_label<'a>(parameters: impl Iterator<Item = (&'a String, &'a serde_json::Value)>) -> String {
    parameters.map(|(k, v)| parameter(k, v)).collect::<Vec<_>>().join(", ")
}

/// The scene of a run directory as its title shows it, from `summary.json`: model, slope,
/// size and mass ratio. Empty when there is no `summary.json`.
fn scene_parts(dir: &Path) -> io::Result<Vec<String>> {
    let path = dir.join("summary.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(super::context(&path)(e)),
    };
    #[derive(Deserialize)]
    struct Summary {
        scene: serde_json::Map<String, serde_json::Value>,
    }
    let summary: Summary = serde_json::from_str(&text)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {e}", path.display())))?;
    Ok(["model", "slope_deg", "size_ratio", "mass_ratio"]
        .into_iter()
        .filter_map(|k| summary.scene.get(k).map(|v| parameter(k, v)))
        .collect())
}

/// A CSV error as one line naming the file and the line.
fn csv_error(path: &Path, e: &csv::Error) -> io::Error {
    let what = match e.kind() {
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("{len} fields where the header has {expected_len} (a truncated file?)")
        }
        csv::ErrorKind::Deserialize { err, .. } => err.to_string(),
        csv::ErrorKind::Io(err) => err.to_string(),
        _ => e.to_string(),
    };
    let at = e.position().map_or(String::new(), |p| format!(", line {}", p.line()));
    io::Error::new(io::ErrorKind::InvalidData, format!("{}{at}: {what}", path.display()))
}

/// The rows of a CSV file that `keep` keeps, columns by header name; `None` when there is no
/// such file. `keep` adds each row to those kept, read one at a time, so that what is held is
/// what is kept, however long the file.
fn read_csv<T: DeserializeOwned>(path: &Path, mut keep: impl FnMut(&mut Vec<T>, T)) -> io::Result<Option<Vec<T>>> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(super::context(path)(e)),
    };
    let mut rows = Vec::new();
    for row in csv::Reader::from_reader(file).deserialize() {
        keep(&mut rows, row.map_err(|e| csv_error(path, &e))?);
    }
    if rows.is_empty() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: no rows (an empty or truncated file?)", path.display()),
        ));
    }
    Ok(Some(rows))
}

/// Whether the CSV file at `path` is a downstream run's: its first column is `distance`.
fn downstream(path: &Path) -> io::Result<bool> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| csv_error(path, &e))?;
    let headers = reader.headers().map_err(|e| csv_error(path, &e))?;
    Ok(headers.get(0) == Some(Evolution::Downstream.variable()))
}

/// The last profile of a run directory's `profiles.csv`.
fn final_profile(dir: &Path, label: String) -> io::Result<Option<ProfileCurve>> {
    #[derive(Deserialize)]
    struct Row {
        #[serde(alias = "distance")]
        tau: f64,
        z: f64,
        c_a: f64,
        c_b: f64,
        #[serde(alias = "distance_m")]
        t: Option<f64>,
        y: Option<f64>,
    }
    // The rows of the latest time only.
    let last = |rows: &mut Vec<Row>, row: Row| {
        if rows.last().is_some_and(|r| r.tau != row.tau) {
            rows.clear();
        }
        rows.push(row);
    };
    let path = dir.join("profiles.csv");
    let Some(rows) = read_csv(&path, last)? else { return Ok(None) };
    let tau = rows[0].tau;
    Ok(Some(ProfileCurve {
        label,
        tau,
        downstream: downstream(&path)?,
        z: rows.iter().map(|r| r.z).collect(),
        c_a: rows.iter().map(|r| r.c_a).collect(),
        c_b: rows.iter().map(|r| r.c_b).collect(),
        si: rows[0].t.zip(rows.iter().map(|r| r.y).collect()),
    }))
}

fn centroid_curve(dir: &Path, label: String) -> io::Result<Option<CentroidCurve>> {
    #[derive(Deserialize)]
    struct Row {
        #[serde(alias = "distance")]
        tau: f64,
        z_a: f64,
        z_b: f64,
        #[serde(alias = "distance_m")]
        t: Option<f64>,
    }
    let path = dir.join("centroids.csv");
    let Some(rows) = read_csv(&path, |rows: &mut Vec<Row>, row| rows.push(row))? else {
        return Ok(None);
    };
    Ok(Some(CentroidCurve {
        label,
        tau: rows.iter().map(|r| r.tau).collect(),
        z_a: rows.iter().map(|r| r.z_a).collect(),
        z_b: rows.iter().map(|r| r.z_b).collect(),
        t: rows.iter().map(|r| r.t).collect(),
        downstream: downstream(&path)?,
    }))
}

/// The parts every scene shares, in the order of the first.
fn common(parts: &[Vec<String>]) -> Vec<String> {
    let Some(first) = parts.first() else { return Vec::new() };
    first.iter().filter(|p| parts.iter().all(|q| q.contains(p))).cloned().collect()
}

fn with(label: &str, more: &str) -> String {
    if label.is_empty() {
        more.to_string()
    } else {
        format!("{label}, {more}")
    }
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
    let (mut profiles, mut centroids, mut parts) = (Vec::new(), Vec::new(), Vec::new());
    for (label, run) in &runs {
        profiles.extend(final_profile(run, label.clone())?);
        centroids.extend(centroid_curve(run, label.clone())?);
        parts.push(scene_parts(run)?);
    }
    if profiles.is_empty() && centroids.is_empty() && records.is_empty() {
        return Err(io::Error::new(
            io::ErrorKind::NotFound,
            format!("{}: no profiles.csv, centroids.csv or results.jsonl to plot", dir.display()),
        ));
    }
    let scene = common(&parts);
    let named = |what: &str| capitalise(&title.map_or(what.to_string(), |t| format!("{t}: {what}")));
    let mut out = OutDir::new(dir, Contents::Plots)?;
    if !profiles.is_empty() {
        // One time in the title when the profiles share it, else each scene's in its label.
        let tau = profiles[0].tau;
        let mut scene = scene.clone();
        if profiles.iter().all(|p| p.tau == tau) {
            scene.push(profiles[0].time());
        } else {
            profiles.iter_mut().for_each(|p| p.label = with(&p.label, &p.time()));
        }
        let heading = Heading { what: named("final concentration profiles"), scene: scene.join(", ") };
        out.write("profiles.svg", |w| w.write_all(profiles_svg(heading, &profiles)?.as_bytes()));
    }
    if !centroids.is_empty() {
        let heading = Heading { what: named("centroids of A and B"), scene: scene.join(", ") };
        out.write("centroids.svg", |w| w.write_all(centroids_svg(heading, &centroids, log_tau)?.as_bytes()));
    }
    match sweep_svg(&records, &scene.join(", "), title) {
        Ok(Some(svg)) => out.write("sweep.svg", |w| w.write_all(svg.as_bytes())),
        Ok(None) => {}
        Err(e) => out.write("sweep.svg", |_| Err(e)),
    }
    Ok(Plotted { written: out.finish()?, cut })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_as_written() {
        assert_eq!(number(6000.0), "6000");
        assert_eq!(number(22.5), "22.5");
        assert_eq!(number(6080.341), "6080");
        assert_eq!(number(143_000.0), "1.43·10⁵");
        assert_eq!(number(2.5e-4), "2.5·10⁻⁴");
        assert_eq!(decades(1.94..3.58), 1.0..4.0);
    }

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(name), text).unwrap();
    }

    #[test]
    fn a_truncated_csv_is_an_error_naming_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "profiles.csv", "tau,z,x,c_a,c_b\n0,0.25,0,0.1,0.1\n0,0.75,0,0.1,0.1\n6000,0.25,0.1,0.");
        let e = plot_dir(dir.path(), None, false).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("profiles.csv, line 4: 4 fields where the header has 5"), "{text}");
        assert!(!dir.path().join("profiles.svg").exists());

        // A header cut short, an empty file, a value that is not a number.
        for (csv, expected) in [
            ("tau,z,x\n0,0.5,0\n", "line 2: missing field `c_a`"),
            ("", "no rows"),
            ("tau,z,x,c_a,c_b\n0,0.5,0,0.1,abc\n", "line 2: field 4: invalid float literal"),
        ] {
            write(dir.path(), "profiles.csv", csv);
            let text = plot_dir(dir.path(), None, false).unwrap_err().to_string();
            assert!(text.contains("profiles.csv") && text.contains(expected), "{csv:?}: {text}");
        }
    }

    #[test]
    fn columns_are_read_by_name() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "centroids.csv", "progress,z_b,tau,z_a\n,0.5,0,0.5\n0.5,0.4,10,0.6\n");
        let c = centroid_curve(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!((c.tau, c.z_a, c.z_b), (vec![0.0, 10.0], vec![0.5, 0.6], vec![0.5, 0.4]));
        // Only the last profile of several.
        write(
            dir.path(),
            "profiles.csv",
            "tau,z,x,c_a,c_b\n0,0.5,0,0.2,0.2\n0,1,0,0.2,0.2\n5,0.5,0,0.3,0.1\n5,1,0,0.1,0.3\n",
        );
        let p = final_profile(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!((p.tau, p.z, p.c_a), (5.0, vec![0.5, 1.0], vec![0.3, 0.1]));
    }

    /// With `[grains]` the files carry t (s) and y (m), and the plots use them.
    #[test]
    fn runs_in_physical_units_are_plotted_in_seconds_and_metres() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "centroids.csv", "tau,z_a,z_b,progress,t\n0,0.5,0.5,0,0\n10,0.6,0.4,0.5,0.25\n");
        write(
            dir.path(),
            "profiles.csv",
            "tau,z,x,c_a,c_b,u,t,y\n10,0.25,0,0.2,0.2,1,0.25,0.01\n10,0.75,0,0.3,0.1,2,0.25,0.03\n",
        );
        let c = centroid_curve(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!(c.t, Some(vec![0.0, 0.25]));
        let p = final_profile(dir.path(), String::new()).unwrap().unwrap();
        assert_eq!(p.heights(true), [0.01, 0.03]);
        plot_dir(dir.path(), None, false).unwrap();
        let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(read("centroids.svg").contains("time t, s"));
        let profiles = read("profiles.svg");
        assert!(profiles.contains("height y above the bed, m") && profiles.contains("t = 0.25 s"));
    }

    #[test]
    fn coincident_totals_are_drawn_and_named_once() {
        let curve = |label: &str, c: f64| ProfileCurve {
            label: label.into(),
            tau: 1.0,
            z: vec![0.25, 0.75],
            c_a: vec![0.1, 0.2],
            c_b: vec![c - 0.1, c - 0.2],
            si: None,
            downstream: false,
        };
        let h = || Heading { what: "w".into(), scene: "s".into() };
        let same = profiles_svg(h(), &[curve("a", 0.5), curve("b", 0.5)]).unwrap();
        assert_eq!(same.matches("total c").count(), 1, "one legend entry");
        assert!(same.contains("\ntotal c (all scenes)\n"));
        let apart = profiles_svg(h(), &[curve("a", 0.5), curve("b", 0.4)]).unwrap();
        assert!(apart.contains("\ntotal c\n") && !apart.contains("all scenes"));
        // The shared total is drawn once, in its own grey; totals apart in their scenes' colours.
        assert!(same.contains("#5A5A5A") && !apart.contains("#5A5A5A"));
    }

    #[test]
    fn drawn_at_a_fraction_of_a_pixel() {
        let svg = render((100, 50), |root| root.draw(&PathElement::new(vec![(1, 1), (398, 197)], BLACK))).unwrap();
        assert!(svg.contains(r#"width="100" height="50" viewBox="0 0 400 200""#), "{svg}");
    }
}

/// One panel of a tornado chart: bars (label, value), drawn largest |value| on top.
#[derive(Debug, Clone, PartialEq)]
pub struct TornadoPanel {
    /// Panel caption.
    pub title: String,
    /// The bars.
    pub bars: Vec<(String, f64)>,
}

/// A tornado chart, as SVG text: the panels side by side, each a horizontal bar per label
/// around zero, the largest |value| on top. `scene` is the title's second line.
pub fn tornado(title: &str, scene: &str, panels: &[TornadoPanel]) -> io::Result<String> {
    render((960, 520), |root| {
        let (top, body) = root.split_vertically(HEADING_HEIGHT * UNITS_PER_PIXEL);
        heading(&top, &Heading { what: title.to_string(), scene: scene.to_string() })?;
        let areas = body.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            let mut bars = panel.bars.clone();
            bars.sort_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
            // At least ±0.001: a panel whose elasticities are all round-off (the steady state's
            // separation does not depend on h/r_AB, say) reads as zero, not as ±1e-12 ticks.
            let reach = bars.iter().fold(0.0f64, |m, b| m.max(b.1.abs())).max(1e-3) * 1.1;
            let rows = bars.len().max(1) as f64;
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, font(16))
                .margin(15 * S)
                .x_label_area_size(45 * S)
                .y_label_area_size(130 * S)
                .build_cartesian_2d(-reach..reach, -0.5..rows - 0.5)?;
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
                .x_label_formatter(&|v: &f64| number(*v))
                .y_label_formatter(&label)
                .x_desc("elasticity ∂ln Q/∂ln θ")
                .axis_desc_style(font(15))
                .label_style(font(14))
                .draw()?;
            chart.draw_series(bars.iter().enumerate().map(|(k, &(_, v))| {
                // Red where Q grows with θ, blue where it falls.
                let fill = if v >= 0.0 { RGBColor(0xc0, 0x39, 0x2b) } else { RGBColor(0x29, 0x80, 0xb9) };
                Rectangle::new([(0.0, k as f64 - 0.35), (v, k as f64 + 0.35)], fill.filled())
            }))?;
            let axis = PathElement::new(vec![(0.0, -0.5), (0.0, rows - 0.5)], BLACK.stroke_width(S as u32));
            chart.draw_series(std::iter::once(axis))?;
        }
        Ok(())
    })
}

/// Along which axis a [`FitPanel`]'s error bars extend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorAxis {
    /// Horizontal bars (a profile: the measured value is on x).
    X,
    /// Vertical bars (a history: the measured value is on y).
    Y,
}

/// One measured series of a [`FitPanel`] with the model's curve for it, in one colour.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSeries {
    /// Legend text.
    pub label: String,
    /// The colour, by index into the palette.
    pub colour: usize,
    /// The marker of the points and the line style of the curve, by index (solid with
    /// circles, dashed with squares, …).
    pub style: usize,
    /// The measured points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Half-lengths of the points' error bars.
    pub errors: Vec<f64>,
    /// The model's curve.
    pub curve: Vec<(f64, f64)>,
}

/// One panel of a fit figure: measured points with error bars against model curves.
#[derive(Debug, Clone, PartialEq)]
pub struct FitPanel {
    /// Caption.
    pub title: String,
    /// x axis title.
    pub x_desc: String,
    /// y axis title.
    pub y_desc: String,
    /// Along which axis the error bars extend.
    pub errors: ErrorAxis,
    /// The series.
    pub series: Vec<FitSeries>,
}

/// Data against a fitted model, as SVG text: the panels side by side, each with its legend on
/// its right; points with error bars, the model as lines. `scene` is the title's second line.
pub fn fit_figure(title: &str, scene: &str, panels: &[FitPanel]) -> io::Result<String> {
    let plot_width = 560;
    let legends: Vec<Vec<Entry>> = panels
        .iter()
        .map(|p| {
            p.series
                .iter()
                .map(|s| Entry {
                    text: s.label.clone(),
                    colour: colour(s.colour),
                    dash: Some(DASHES[s.style % DASHES.len()]),
                    marker: Some(MARKERS[s.style % MARKERS.len()]),
                })
                .collect()
        })
        .collect();
    let key_widths: Vec<u32> = legends.iter().map(|l| legend_column_width(l).max(120) as u32).collect();
    let rows = legends.iter().map(Vec::len).max().unwrap_or(0) as i32;
    let height = (HEADING_HEIGHT as i32 + 60 + ENTRY_HEIGHT * rows).max(560) as u32;
    let width = key_widths.iter().map(|k| plot_width + k).sum::<u32>().max(plot_width);
    render((width, height), |root| {
        let (top, mut body) = root.split_vertically(HEADING_HEIGHT * UNITS_PER_PIXEL);
        heading(&top, &Heading { what: title.to_string(), scene: scene.to_string() })?;
        for ((panel, legend), key_width) in panels.iter().zip(&legends).zip(&key_widths) {
            let (area, rest) = body.split_horizontally((plot_width + key_width) * UNITS_PER_PIXEL);
            body = rest;
            let (plot, key) = area.split_horizontally(plot_width * UNITS_PER_PIXEL);
            let bars = |s: &FitSeries| s.points.iter().zip(&s.errors).map(|(&p, &e)| (p, e)).collect::<Vec<_>>();
            let ends = |(x, y): (f64, f64), e: f64| match panel.errors {
                ErrorAxis::X => [(x - e, y), (x + e, y)],
                ErrorAxis::Y => [(x, y - e), (x, y + e)],
            };
            let all = || {
                panel.series.iter().flat_map(move |s| {
                    bars(s).into_iter().flat_map(move |(p, e)| ends(p, e)).chain(s.curve.iter().copied())
                })
            };
            let axes = Axes {
                x: span(all().map(|p| p.0)),
                y: span(all().map(|p| p.1)),
                x_desc: &panel.x_desc,
                y_desc: &panel.y_desc,
                log_x: false,
                log_y: false,
                zero_left: false,
            };
            let mut chart = chart(&plot, &axes, &LARGE, Some(&panel.title), (true, true))?;
            for s in &panel.series {
                let c = colour(s.colour);
                line(&mut chart, s.curve.clone(), c, DASHES[s.style % DASHES.len()], 2)?;
                let style = c.mix(0.8).stroke_width(S as u32 * 3 / 2);
                chart.draw_series(bars(s).into_iter().map(|(p, e)| PathElement::new(ends(p, e).to_vec(), style)))?;
                markers(&mut chart, &s.points, c, MARKERS[s.style % MARKERS.len()])?;
            }
            legend_column(&key, legend, LARGE.margin + 30)?;
        }
        Ok(())
    })
}
