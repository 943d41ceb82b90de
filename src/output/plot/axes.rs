//! The axes of a chart: its frame, a linear mesh, and log₁₀ axes drawn with their own ticks.

use super::draw::{font, number, superscript, Area, Chart, Drawn, S};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io;
use std::ops::Range;

/// The whole decades around a range of log₁₀ values, so that the axis starts and ends on a label.
pub(super) fn decades(range: Range<f64>) -> Range<f64> {
    let (lo, hi) = (range.start.floor(), range.end.ceil());
    lo..hi.max(lo + 1.0)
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
pub(super) const ZERO_GAP: f64 = 0.6;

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
        zero_break(chart, range.start, ys.start)?;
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
    log_labels(chart, frame, vertical_lines, labels)
}

/// Two slanted strokes across the x axis in the middle of the break that starts at `x0`.
fn zero_break(chart: &mut Chart, x0: f64, y0: f64) -> Drawn {
    let mid = chart.backend_coord(&(x0 + ZERO_GAP / 2.0, y0));
    let here = chart.backend_coord(&(x0, y0));
    let m = mid.0 - here.0;
    let (w, h) = (6 * S, 6 * S);
    let stroke = BLACK.stroke_width(S as u32);
    let strokes = EmptyElement::at((x0, y0))
        + Rectangle::new([(m - w, -h / 2), (m + w, h / 2)], WHITE.filled())
        + PathElement::new(vec![(m - w, h), (m, -h)], stroke)
        + PathElement::new(vec![(m, h), (m + w, -h)], stroke);
    chart.draw_series([strokes]).map(drop)
}

/// The tick marks and labels of a log₁₀ axis, below x or left of y.
fn log_labels(chart: &mut Chart, frame: &Frame, vertical_lines: bool, labels: Vec<(f64, String)>) -> Drawn {
    let (xs, ys) = (chart.x_range(), chart.y_range());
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
pub(super) struct Axes<'a> {
    pub x: Range<f64>,
    pub y: Range<f64>,
    pub x_desc: &'a str,
    pub y_desc: &'a str,
    pub log_x: bool,
    pub log_y: bool,
    /// On a log x axis, the first decade is a break and its left end stands for x = 0.
    pub zero_left: bool,
}

/// Sizes in displayed pixels of one chart's margins and labels.
pub(super) struct Frame {
    /// Most labels on a linear axis.
    ticks: usize,
    pub margin: i32,
    x_label_area: i32,
    y_label_area: i32,
    labels: i32,
    descs: i32,
}

pub(super) const LARGE: Frame =
    Frame { ticks: 10, margin: 14, x_label_area: 55, y_label_area: 70, labels: 15, descs: 17 };
pub(super) const SMALL: Frame =
    Frame { ticks: 5, margin: 6, x_label_area: 44, y_label_area: 58, labels: 12, descs: 13 };

/// Builds a chart on `area` with its mesh, labels and, for log axes, decade lines.
pub(super) fn chart<'a, 'b>(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_axis_starts_and_ends_on_a_decade() {
        assert_eq!(decades(1.94..3.58), 1.0..4.0);
    }
}
