//! The figure of a fit: measured points with their error bars against the fitted model's
//! curves, a panel per kind of data.

use super::axes::{chart, Axes, LARGE};
use super::draw::{
    colour, heading, legend_column, legend_column_width, line, markers, render, span, Area, Drawn, Entry, Heading,
    DASHES, ENTRY_HEIGHT, HEADING_HEIGHT, MARKERS, S, UNITS_PER_PIXEL,
};
use plotters::prelude::*;
use std::io;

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
    let legends: Vec<Vec<Entry>> = panels.iter().map(FitPanel::legend).collect();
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
            panel.draw(&plot)?;
            legend_column(&key, legend, LARGE.margin + 30)?;
        }
        Ok(())
    })
}

impl FitPanel {
    /// The legend: a series an entry, in its colour, line style and marker.
    fn legend(&self) -> Vec<Entry> {
        self.series
            .iter()
            .map(|s| Entry {
                text: s.label.clone(),
                colour: colour(s.colour),
                dash: Some(DASHES[s.style % DASHES.len()]),
                marker: Some(MARKERS[s.style % MARKERS.len()]),
            })
            .collect()
    }

    /// The ends of the error bar of length ±`e` at a point.
    fn ends(&self, (x, y): (f64, f64), e: f64) -> [(f64, f64); 2] {
        match self.errors {
            ErrorAxis::X => [(x - e, y), (x + e, y)],
            ErrorAxis::Y => [(x, y - e), (x, y + e)],
        }
    }

    /// The panel on `plot`, its axes spanning every error bar and curve.
    fn draw(&self, plot: &Area) -> Drawn {
        let bars = |s: &FitSeries| s.points.iter().zip(&s.errors).map(|(&p, &e)| (p, e)).collect::<Vec<_>>();
        let all = || {
            self.series.iter().flat_map(move |s| {
                bars(s).into_iter().flat_map(move |(p, e)| self.ends(p, e)).chain(s.curve.iter().copied())
            })
        };
        let axes = Axes {
            x: span(all().map(|p| p.0)),
            y: span(all().map(|p| p.1)),
            x_desc: &self.x_desc,
            y_desc: &self.y_desc,
            log_x: false,
            log_y: false,
            zero_left: false,
        };
        let mut chart = chart(plot, &axes, &LARGE, Some(&self.title), (true, true))?;
        for s in &self.series {
            let c = colour(s.colour);
            line(&mut chart, s.curve.clone(), c, DASHES[s.style % DASHES.len()], 2)?;
            let style = c.mix(0.8).stroke_width(S as u32 * 3 / 2);
            chart.draw_series(bars(s).into_iter().map(|(p, e)| PathElement::new(self.ends(p, e).to_vec(), style)))?;
            markers(&mut chart, &s.points, c, MARKERS[s.style % MARKERS.len()])?;
        }
        Ok(())
    }
}
