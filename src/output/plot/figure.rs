//! A figure of several scenes over the same quantities: overlaid on one set of axes, or as
//! small multiples when there are more than [`MAX_OVERLAID`].

use super::axes::{chart, Axes, LARGE, SMALL};
use super::draw::{
    colour, heading, legend_column, legend_column_width, legend_row, line, render, Dash, Entry, Heading, ENTRY_HEIGHT,
    HEADING_HEIGHT, S, SHARED, UNITS_PER_PIXEL,
};
use super::MAX_OVERLAID;
use plotters::prelude::*;
use std::io;

/// The curves of one scene: its legend label and its lines, one per quantity.
pub(super) struct SceneLines {
    pub label: String,
    pub lines: Vec<(Dash, Vec<(f64, f64)>)>,
}

/// A figure of several scenes over the same quantities.
pub(super) struct Figure<'a> {
    pub heading: Heading,
    pub axes: Axes<'a>,
    /// The quantities and their line styles, as the legend names them.
    pub quantities: &'a [(&'a str, Dash)],
    pub scenes: Vec<SceneLines>,
    /// Lines that are the same for every scene (coincident totals), drawn once.
    pub shared: Vec<(Dash, Vec<(f64, f64)>)>,
}

impl Figure<'_> {
    /// The figure as SVG text: overlaid, or as small multiples beyond [`MAX_OVERLAID`] scenes.
    pub fn render(&self) -> io::Result<String> {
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
