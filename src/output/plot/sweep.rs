//! The summary figure of a sweep: t_0.95 (downstream L_0.95), the final centroid separation z_A − z_B and the
//! interface width against the sweep's numeric axis with the most values, one series for each
//! value of the other axes; with more than [`MAX_OVERLAID`] series, a row of panels per value
//! of the next axis. Series differ in colour, line style and marker together.

use super::axes::{chart, Axes, LARGE};
use super::draw::{
    font, heading, legend_column, legend_column_width, line, markers, render, series_style, span, Area, Drawn, Entry,
    Heading, ENTRY_HEIGHT, HEADING_HEIGHT, S, UNITS_PER_PIXEL,
};
use super::labels::{parameter_label, short_symbol, symbol, titled};
use super::MAX_OVERLAID;
use crate::model::Evolution;
use crate::sweep::Record;
use plotters::prelude::*;
use std::io;
use std::ops::Range;

/// A sweep summary's quantity of a record.
type Metric = fn(&Record) -> Option<f64>;

/// The quantities of a sweep summary, each in its own panel: title (the first is [`to_sorting`]'s)
/// and whether log₁₀ is plotted.
const METRICS: [(&str, Metric, bool); 3] = [
    ("", |r| r.summary.time_to_progress(0.95).map(f64::log10), true),
    ("final separation z_A − z_B", |r| r.summary.separation, false),
    ("interface width (X from −0.4 to 0.4)", |r| r.summary.interface_width.filter(|&w| w > 0.0).map(f64::log10), true),
];

/// The symbol and the words of the first panel: the time to 95 % sorting, or for scenes that
/// sort downstream the sorting length.
fn to_sorting(records: &[Record]) -> (&'static str, &'static str) {
    match records.first().map(|r| r.summary.evolution) {
        Some(Evolution::Downstream) => ("L_0.95", "length to 95 % sorting"),
        _ => ("t_0.95", "time to 95 % sorting"),
    }
}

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

/// The label of a record's parameters but those in `skip`.
fn label_without(r: &Record, skip: &[String]) -> String {
    parameter_label(r.parameters.iter().filter(|(k, _)| !skip.contains(k)))
}

/// The records of a sweep laid out as the figure shows them.
struct Sweep<'a> {
    records: &'a [Record],
    /// The numeric axis on x, and its title.
    axis: String,
    x_name: String,
    /// The axis whose values make the rows of panels, when one row would hold too many series.
    row_axis: Option<String>,
    /// The keys a series' label leaves out: the x axis and the rows' axis.
    skip: Vec<String>,
    /// The rows of panels: the row's label ("" for the one row) and its records.
    rows: Vec<(String, Vec<&'a Record>)>,
    /// The series' labels, in the order of their first records.
    series: Vec<String>,
}

impl<'a> Sweep<'a> {
    /// The layout of `records`; `None` when no axis is numeric and varied.
    fn new(records: &'a [Record]) -> Option<Sweep<'a>> {
        let keys: Vec<&str> = records.first()?.parameters.keys().map(String::as_str).collect();
        let count = |k: &str| {
            distinct(
                &records
                    .iter()
                    .map(|r| r.parameters.get(k).map_or(String::new(), |v| v.to_string()))
                    .collect::<Vec<_>>(),
            )
        };
        let axis = keys
            .iter()
            .copied()
            .filter(|&k| numeric(records, k).is_some() && count(k) > 1)
            .max_by_key(|&k| count(k))
            .map(str::to_string)?;
        let series_labels =
            distinct(&records.iter().map(|r| label_without(r, std::slice::from_ref(&axis))).collect::<Vec<_>>());
        let row_axis = (series_labels > MAX_OVERLAID)
            .then(|| {
                keys.iter()
                    .copied()
                    .filter(|&k| k != axis && count(k) > 1)
                    .max_by_key(|&k| count(k))
                    .map(str::to_string)
            })
            .flatten();
        let skip: Vec<String> = [Some(axis.clone()), row_axis.clone()].into_iter().flatten().collect();
        let mut sweep =
            Sweep { records, x_name: symbol(&axis), axis, row_axis, skip, rows: Vec::new(), series: Vec::new() };
        for r in records {
            sweep.add(r);
        }
        Some(sweep)
    }

    /// Puts `r` in its row, and its series in the list when it is new.
    fn add(&mut self, r: &'a Record) {
        let row = self
            .row_axis
            .as_ref()
            .map_or(String::new(), |k| parameter_label(r.parameters.iter().filter(|(key, _)| *key == k)));
        match self.rows.iter_mut().find(|(l, _)| *l == row) {
            Some((_, g)) => g.push(r),
            None => self.rows.push((row, vec![r])),
        }
        let s = label_without(r, &self.skip);
        if !self.series.contains(&s) {
            self.series.push(s);
        }
    }

    /// The value of the x axis of `r`.
    fn x(&self, r: &Record) -> Option<f64> {
        r.parameters.get(&self.axis).and_then(|v| v.as_f64())
    }

    /// The legend: a series an entry, in its colour, line style and marker.
    fn entries(&self) -> Vec<Entry> {
        self.series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.is_empty())
            .map(|(i, s)| {
                let (colour, dash, marker) = series_style(i);
                Entry { text: s.clone(), colour, dash: Some(dash), marker: Some(marker) }
            })
            .collect()
    }

    /// The panel of one quantity for the records of one row, a line with markers a series.
    fn panel(
        &self,
        area: &Area,
        xs: &Range<f64>,
        group: &[&Record],
        (name, metric, log): (&str, Metric, bool),
    ) -> Drawn {
        let ys = span(self.records.iter().filter_map(metric));
        let axes = Axes {
            x: xs.clone(),
            y: ys,
            x_desc: &self.x_name,
            y_desc: name,
            log_x: false,
            log_y: log,
            zero_left: false,
        };
        let mut chart = chart(area, &axes, &LARGE, None, (true, true))?;
        for (i, s) in self.series.iter().enumerate() {
            let mut points: Vec<(f64, Option<f64>)> = group
                .iter()
                .filter(|r| label_without(r, &self.skip) == *s)
                .filter_map(|r| Some((self.x(r)?, metric(r))))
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
        Ok(())
    }
}

/// The summary figure of a sweep's records, titled after `title` with `scene` as the second
/// line. `None` when no axis is numeric and varied.
pub(super) fn sweep_svg(records: &[Record], scene: &str, title: Option<&str>) -> io::Result<Option<String>> {
    let Some(sweep) = Sweep::new(records) else { return Ok(None) };
    let entries = sweep.entries();
    let xs = span(records.iter().filter_map(|r| sweep.x(r)));
    let panel = (380, 320);
    let key_width = if entries.is_empty() { 0 } else { legend_column_width(&entries).max(160) as u32 };
    let row_title = if sweep.row_axis.is_some() { 26 } else { 0 };
    let height = HEADING_HEIGHT + sweep.rows.len() as u32 * (panel.1 + row_title);
    let height = height.max(HEADING_HEIGHT + 40 + (ENTRY_HEIGHT as u32) * entries.len() as u32);
    let (symbol, words) = to_sorting(records);
    let what = format!("{words}, final separation and interface width against {}", short_symbol(&sweep.axis));
    let first = format!("{symbol} ({words})");
    let heading_text = Heading { what: titled(title, &what), scene: scene.to_string() };
    let svg = render((3 * panel.0 + key_width, height), |root| {
        let (top, body) = root.split_vertically(HEADING_HEIGHT * UNITS_PER_PIXEL);
        heading(&top, &heading_text)?;
        let (grid, key) = body.split_horizontally(3 * panel.0 * UNITS_PER_PIXEL);
        legend_column(&key, &entries, LARGE.margin)?;
        let row_areas = grid.split_evenly((sweep.rows.len(), 1));
        for ((row_label, group), area) in sweep.rows.iter().zip(&row_areas) {
            let (title_area, panels) = area.split_vertically(row_title * UNITS_PER_PIXEL);
            if !row_label.is_empty() {
                title_area.draw(&Text::new(row_label.clone(), (12 * S, 4 * S), font(16)))?;
            }
            for (panel, (name, metric, log)) in panels.split_evenly((1, 3)).iter().zip(METRICS) {
                let name = if name.is_empty() { first.as_str() } else { name };
                sweep.panel(panel, &xs, group, (name, metric, log))?;
            }
        }
        Ok(())
    })?;
    Ok(Some(svg))
}
