//! SVG figures (the README's figures) with plotters: per traced run ([`run`]) and per
//! sweep ([`sweep`]). This file holds what both draw with: the palette, a
//! line chart with optional equal axis scales and categorical x axis, and
//! a legend drawn beside the data (never over it) that wraps into columns
//! and stays inside the figure for any number of entries.
//!
//! Units: positions are in the model's length unit, written `L` in labels
//! (the thesis uses metres), times in seconds.

pub mod run;
pub mod sweep;

pub use run::run_figures;
pub use sweep::{SweepPoint, sweep_figures};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io;

/// The length unit as written in figure labels.
pub(crate) const LEN: &str = "L";

/// Size of the data part of a figure (the legend is added to the right).
const SIZE: (u32, u32) = (900, 560);
/// Width of one legend column, and the height of one legend row.
const LEGEND_COL: u32 = 260;
const LEGEND_ROW: u32 = 18;
/// Most legend columns before entries are elided.
const LEGEND_MAX_COLS: u32 = 3;

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn err<E: std::fmt::Debug>(e: E) -> io::Error {
    io::Error::other(format!("plotting failed: {e:?}"))
}

/// A qualitative palette readable on white (Okabe–Ito, then plotters').
fn color(i: usize) -> RGBColor {
    const OI: [RGBColor; 7] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(120, 120, 120),
    ];
    if i < OI.len() {
        OI[i]
    } else {
        let c = Palette99::pick(i).to_rgba();
        RGBColor(c.0, c.1, c.2)
    }
}

/// Padded bounds of some values.
fn bounds(it: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = it
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * (1.0 + lo.abs().max(hi.abs())));
    (lo - pad, hi + pad)
}

/// How a series or a mark is drawn (and shown in the legend).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Glyph {
    /// A solid line.
    Line,
    /// A thin line (quantile bands).
    Thin,
    /// A grey reference line (the target).
    Reference,
    /// Dots at the points.
    Dots,
    /// A start point (filled circle).
    Start,
    /// An end point (cross).
    End,
    /// The meeting point (black triangle).
    Meet,
}

/// A named series of (x, y) points.
pub(crate) struct Line {
    /// Legend text (empty: no legend entry).
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Palette index.
    pub color: usize,
    /// How it is drawn.
    pub glyph: Glyph,
}

impl Line {
    fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: usize, glyph: Glyph) -> Line {
        Line {
            label: label.into(),
            points,
            color,
            glyph,
        }
    }
}

/// A vertical interval (an error bar) at x.
pub(crate) struct Bar {
    /// Position.
    pub x: f64,
    /// Lower and upper end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Palette index.
    pub color: usize,
}

/// One legend entry.
pub(crate) struct Entry {
    /// Text.
    pub label: String,
    /// Palette index (ignored for reference and meeting glyphs).
    pub color: usize,
    /// Glyph.
    pub glyph: Glyph,
}

/// A chart: what [`draw_chart`] draws into an area.
#[derive(Default)]
pub(crate) struct Chart<'a> {
    /// Caption.
    pub title: String,
    /// Axis descriptions.
    pub xdesc: String,
    /// y axis description.
    pub ydesc: String,
    /// Series.
    pub lines: Vec<Line>,
    /// Error bars.
    pub bars: Vec<Bar>,
    /// Equal axis scales (plane trajectories).
    pub equal: bool,
    /// Categorical x axis: the category names at x = 0, 1, ….
    pub xcats: Option<&'a [String]>,
    /// Fixed y range.
    pub yrange: Option<(f64, f64)>,
    /// Caption font size.
    pub caption: u32,
}

fn style(c: usize, g: Glyph) -> ShapeStyle {
    match g {
        Glyph::Reference => BLACK.mix(0.55).stroke_width(2),
        Glyph::Meet => BLACK.filled(),
        Glyph::Thin => color(c).mix(0.8).stroke_width(1),
        Glyph::Dots | Glyph::Start => color(c).filled(),
        Glyph::Line | Glyph::End => color(c).stroke_width(2),
    }
}

/// Draws glyph `g` centred at pixel `(x, y)` of `area`.
fn draw_glyph(area: &Area, (x, y): (i32, i32), c: usize, g: Glyph, long: bool) -> io::Result<()> {
    let s = style(c, g);
    let half = if long { 11 } else { 0 };
    match g {
        Glyph::Line | Glyph::Thin | Glyph::Reference if long => area
            .draw(&PathElement::new(vec![(x - half, y), (x + half, y)], s))
            .map_err(err),
        Glyph::Line | Glyph::Thin | Glyph::Reference => Ok(()),
        Glyph::Dots => area.draw(&Circle::new((x, y), 3, s)).map_err(err),
        Glyph::Start => area.draw(&Circle::new((x, y), 5, s)).map_err(err),
        Glyph::End => area.draw(&Cross::new((x, y), 5, s)).map_err(err),
        Glyph::Meet => area.draw(&TriangleMarker::new((x, y), 8, s)).map_err(err),
    }
}

/// Legend columns for `n` entries in a figure `height` tall, and how many
/// entries fit (the last row then says how many were left out).
fn legend_layout(n: usize, height: u32) -> (u32, usize) {
    if n == 0 {
        return (0, 0);
    }
    let per_col = ((height.saturating_sub(60)) / LEGEND_ROW).max(1) as usize;
    let cols = n.div_ceil(per_col).min(LEGEND_MAX_COLS as usize);
    (cols as u32, (cols * per_col).min(n))
}

/// Draws the legend into `area` (beside the data).
fn draw_legend(area: &Area, entries: &[Entry]) -> io::Result<()> {
    let (_, h) = area.dim_in_pixel();
    let (cols, fits) = legend_layout(entries.len(), h);
    if cols == 0 {
        return Ok(());
    }
    let per_col = fits.div_ceil(cols as usize);
    let shown = if fits < entries.len() { fits - 1 } else { fits };
    let font = TextStyle::from(("sans-serif", 13).into_font());
    let text = |i: usize, s: &str| -> io::Result<()> {
        let (col, row) = ((i / per_col) as i32, (i % per_col) as i32);
        let x = 12 + col * LEGEND_COL as i32;
        let y = 44 + row * LEGEND_ROW as i32;
        let max = 36;
        let s = if s.chars().count() > max {
            format!("{}…", s.chars().take(max - 1).collect::<String>())
        } else {
            s.to_string()
        };
        area.draw(&Text::new(
            s,
            (x + 30, y),
            font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(err)
    };
    for (i, e) in entries.iter().take(shown).enumerate() {
        let (col, row) = ((i / per_col) as i32, (i % per_col) as i32);
        let at = (
            12 + col * LEGEND_COL as i32 + 12,
            44 + row * LEGEND_ROW as i32,
        );
        draw_glyph(area, at, e.color, e.glyph, true)?;
        text(i, &e.label)?;
    }
    if shown < entries.len() {
        text(shown, &format!("… and {} more", entries.len() - shown))?;
    }
    Ok(())
}

/// Writes category names under the x axis of `chart` (drawn on `area`).
fn draw_categories<DB: DrawingBackend>(
    area: &Area,
    chart: &ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    cats: &[String],
    y: f64,
) -> io::Result<()> {
    let base = area.get_base_pixel();
    let font = TextStyle::from(("sans-serif", 13).into_font());
    let max = (60 / cats.len().max(1)).clamp(6, 24);
    for (i, c) in cats.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64, y));
        let s = if c.chars().count() > max {
            format!("{}…", c.chars().take(max - 1).collect::<String>())
        } else {
            c.clone()
        };
        area.draw(&Text::new(
            s,
            (px - base.0, py - base.1 + 6),
            font.clone().pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(err)?;
    }
    Ok(())
}

/// Draws `c` into `area`.
fn draw_chart(area: &Area, c: &Chart) -> io::Result<()> {
    let caption = if c.caption == 0 { 22 } else { c.caption };
    let body = area
        .titled(&c.title, ("sans-serif", caption))
        .map_err(err)?;
    let (bw, bh) = body.dim_in_pixel();
    let small = caption < 20;
    let (margin, xl, yl) = if small { (8, 34, 52) } else { (14, 44, 70) };
    let xs = c
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.0))
        .chain(c.bars.iter().map(|b| b.x));
    let ys = c
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.1))
        .chain(c.bars.iter().flat_map(|b| [b.lo, b.hi]));
    let (mut x0, mut x1) = match c.xcats {
        Some(cats) => (-0.5, cats.len().max(1) as f64 - 0.5),
        None => bounds(xs),
    };
    let (mut y0, mut y1) = c.yrange.unwrap_or_else(|| bounds(ys));
    if c.equal {
        // The same length per pixel on both axes.
        let pw = (bw as f64 - 2.0 * margin as f64 - yl as f64).max(10.0);
        let ph = (bh as f64 - 2.0 * margin as f64 - xl as f64).max(10.0);
        let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        x0 = cx - scale * pw / 2.0;
        x1 = cx + scale * pw / 2.0;
        y0 = cy - scale * ph / 2.0;
        y1 = cy + scale * ph / 2.0;
    }
    let mut chart = ChartBuilder::on(&body)
        .margin(margin)
        .x_label_area_size(xl)
        .y_label_area_size(yl)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let font = if small { 11 } else { 14 };
    {
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(c.xdesc.as_str())
            .y_desc(c.ydesc.as_str())
            .label_style(("sans-serif", font));
        if c.xcats.is_some() {
            mesh.disable_x_mesh().x_labels(0);
        }
        mesh.draw().map_err(err)?;
    }
    if let Some(cats) = c.xcats {
        draw_categories(&body, &chart, cats, y0)?;
    }
    for l in &c.lines {
        let s = style(l.color, l.glyph);
        match l.glyph {
            Glyph::Line | Glyph::Thin | Glyph::Reference => {
                chart
                    .draw_series(LineSeries::new(l.points.iter().copied(), s))
                    .map_err(err)?;
            }
            g => {
                for &p in &l.points {
                    let (px, py) = chart.backend_coord(&p);
                    let base = body.get_base_pixel();
                    draw_glyph(&body, (px - base.0, py - base.1), l.color, g, false)?;
                }
            }
        }
    }
    for b in &c.bars {
        let s = color(b.color).stroke_width(1);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(b.x, b.lo), (b.x, b.hi)],
                s,
            )))
            .map_err(err)?;
    }
    Ok(())
}

/// The legend entries of a chart's labelled series.
fn entries(lines: &[Line]) -> Vec<Entry> {
    lines
        .iter()
        .filter(|l| !l.label.is_empty())
        .map(|l| Entry {
            label: l.label.clone(),
            color: l.color,
            glyph: l.glyph,
        })
        .collect()
}

/// An SVG of `panels` (rows × cols charts of `panel` pixels each) with one
/// legend beside them.
fn figure(
    title: Option<&str>,
    panels: &[Chart],
    cols: usize,
    panel: (u32, u32),
    legend: &[Entry],
) -> io::Result<String> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let top = if title.is_some() { 36 } else { 0 };
    let data = (panel.0 * cols as u32, panel.1 * rows as u32 + top);
    let (lcols, _) = legend_layout(legend.len(), data.1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (data.0 + lcols * LEGEND_COL, data.1))
            .into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(data.0);
        let left = match title {
            Some(t) => left.titled(t, ("sans-serif", 22)).map_err(err)?,
            None => left,
        };
        for (area, c) in left.split_evenly((rows, cols)).iter().zip(panels) {
            draw_chart(area, c)?;
        }
        draw_legend(&right, legend)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// One chart with the legend of its series (plus `extra` entries).
fn single(c: &Chart, extra: Vec<Entry>) -> io::Result<String> {
    let mut legend = entries(&c.lines);
    legend.extend(extra);
    figure(None, std::slice::from_ref(c), 1, SIZE, &legend)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legends_wrap_into_columns_and_elide_beyond_three() {
        assert_eq!(legend_layout(0, 560), (0, 0));
        assert_eq!(legend_layout(5, 560), (1, 5));
        // 27 rows per column at 560 px: 50 agents take two columns.
        assert_eq!(legend_layout(50, 560), (2, 50));
        let (cols, fits) = legend_layout(500, 560);
        assert_eq!(cols, 3);
        assert!(fits < 500);
    }
}
