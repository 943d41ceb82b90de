//! The drawing primitives every figure shares: the palette, line styles and markers, fonts,
//! the SVG canvas at [`UNITS_PER_PIXEL`], legends, headings and numbers as labels show them.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io;
use std::ops::Range;

/// SVG units per displayed pixel.
pub const UNITS_PER_PIXEL: u32 = 4;
/// SVG units per displayed pixel, as the integer plotters places things in.
pub(super) const S: i32 = UNITS_PER_PIXEL as i32;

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

pub(super) fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Drawn once for every scene when the scenes' totals coincide.
pub(super) const SHARED: RGBColor = RGBColor(90, 90, 90);

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Dash {
    Solid,
    Dashed,
    Dotted,
}

pub(super) const DASHES: [Dash; 3] = [Dash::Solid, Dash::Dashed, Dash::Dotted];

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
}

pub(super) const MARKERS: [Marker; 4] = [Marker::Circle, Marker::Square, Marker::Triangle, Marker::Diamond];

/// The look of series `i` of a sweep summary: colour, line style and marker all change from
/// one series to the next, so that no two of the first 144 look alike.
pub(super) fn series_style(i: usize) -> (RGBColor, Dash, Marker) {
    (colour(i), DASHES[i % DASHES.len()], MARKERS[i % MARKERS.len()])
}

pub(super) type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;
pub(super) type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
pub(super) type Drawn = Result<(), DrawingAreaErrorKind<io::Error>>;

fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> io::Error {
    io::Error::other(format!("cannot draw plot: {e}"))
}

pub(super) fn font(size: i32) -> FontDesc<'static> {
    ("sans-serif", f64::from(size * S)).into_font()
}

/// Draws a figure of `size` displayed pixels and returns its SVG text.
pub(super) fn render(size: (u32, u32), draw: impl FnOnce(&Area) -> Drawn) -> io::Result<String> {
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
pub(super) fn line(chart: &mut Chart, points: Vec<(f64, f64)>, colour: RGBColor, dash: Dash, width: i32) -> Drawn {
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

pub(super) fn markers(chart: &mut Chart, points: &[(f64, f64)], colour: RGBColor, marker: Marker) -> Drawn {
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
pub(super) struct Entry {
    pub text: String,
    pub colour: RGBColor,
    /// A line in this style, or a filled square when `None` (a scene's colour).
    pub dash: Option<Dash>,
    pub marker: Option<Marker>,
}

impl Entry {
    pub fn line(text: &str, dash: Dash) -> Entry {
        Entry { text: text.into(), colour: BLACK, dash: Some(dash), marker: None }
    }

    pub fn swatch(text: &str, colour: RGBColor) -> Entry {
        Entry { text: text.into(), colour, dash: None, marker: None }
    }
}

pub(super) const ENTRY_HEIGHT: i32 = 24;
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
pub(super) fn legend_column(area: &Area, entries: &[Entry], top: i32) -> Drawn {
    for (row, e) in entries.iter().enumerate().filter(|(_, e)| !e.text.is_empty()) {
        entry(area, e, 12, top + ENTRY_HEIGHT * row as i32)?;
    }
    Ok(())
}

pub(super) fn legend_column_width(entries: &[Entry]) -> i32 {
    entries.iter().map(|e| 12 + KEY_WIDTH + text_width(&e.text, 15) + 12).max().unwrap_or(0)
}

/// The legend as one row, centred in `area`.
pub(super) fn legend_row(area: &Area, entries: &[Entry]) -> Drawn {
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
pub(super) struct Heading {
    pub what: String,
    pub scene: String,
}

pub(super) const HEADING_HEIGHT: u32 = 64;

pub(super) fn heading(area: &Area, h: &Heading) -> Drawn {
    let (w, _) = area.dim_in_pixel();
    let centre = |text: &str, size: i32| (w as i32 - text_width(text, size) * S).max(0) / 2;
    area.draw(&Text::new(h.what.clone(), (centre(&h.what, 21), 10 * S), font(21)))?;
    area.draw(&Text::new(h.scene.clone(), (centre(&h.scene, 16), 38 * S), font(16).color(&RGBColor(60, 60, 60))))
}

/// Smallest and largest of the values, widened a little so that nothing sits on the frame.
pub(super) fn span(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.05 * lo.abs().max(1e-3) };
    (lo - pad)..(hi + pad)
}

pub(super) fn superscript(k: i64) -> String {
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
    }

    #[test]
    fn drawn_at_a_fraction_of_a_pixel() {
        let svg = render((100, 50), |root| root.draw(&PathElement::new(vec![(1, 1), (398, 197)], BLACK))).unwrap();
        assert!(svg.contains(r#"width="100" height="50" viewBox="0 0 400 200""#), "{svg}");
    }
}
