//! Tornado charts: the elasticities of a sensitivity run's outputs as horizontal bars around
//! zero, a panel per output.

use super::draw::{font, heading, number, render, Area, Drawn, Heading, HEADING_HEIGHT, S, UNITS_PER_PIXEL};
use plotters::prelude::*;
use std::io;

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
            tornado_panel(area, panel)?;
        }
        Ok(())
    })
}

/// One panel of a tornado chart on `area`.
fn tornado_panel(area: &Area, panel: &TornadoPanel) -> Drawn {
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
    Ok(())
}
