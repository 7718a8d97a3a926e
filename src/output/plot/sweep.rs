//! Sweep figures (the README's figures).
//!
//! * The x parameter is the first sweep path, or `plot.x`. Text-valued
//!   (or labelled, or object) parameters make a categorical axis, in sweep
//!   order.
//! * The other swept paths that vary independently of x form groups: one
//!   line per group (up to 12) in `sweep-success.svg` (with Wilson
//!   intervals), `sweep-spread.svg` and `sweep-rendezvous.svg` (median of
//!   arrival spread and rendezvous time, thin 5 %/95 % lines).
//!   Paths zipped with x (determined by it) form no groups.
//! * More than 8 groups, or exactly two numeric paths (x and one other):
//!   `sweep-heatmap.svg`, the success rate on the grid x × group.
//! * `sweep-ecdf.svg`: per point, the ECDFs of rendezvous_time and
//!   arrival_spread.
//! * `sweep-delays.svg` (when traced runs received messages): per point,
//!   the ECDF of the age at arrival (arrival − send time) of every message
//!   of its traced runs.
//! * `sweep-overlay.svg`: one panel per point of the run-0 trajectories
//!   (thesis Figs. 3.29–3.34), plane paths with equal scales and markers.
//!
//! Legends sit beside the data (see the parent module).

use super::run::{marker_entries, plane_paths};
use super::{Area, Bar, Chart, Entry, Glyph, LEN, Line, entries, err, figure, single};
use crate::experiment::Scenario;
use crate::output::write_atomic;
use crate::protocol::observe::trace::Recorder;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde_json::Value;
use std::io;
use std::path::Path;

/// Most groups drawn as separate lines.
pub const MAX_LINES: usize = 12;

/// One sweep point for the sweep figures.
pub struct SweepPoint<'a> {
    /// The point's swept parameters, in sweep order.
    pub params: &'a [(String, Value)],
    /// Success rate (`None`: the point has no runs and is not drawn).
    pub rate: Option<f64>,
    /// Wilson interval (`None` with no runs).
    pub ci: Option<[f64; 2]>,
    /// Arrival spread p05, p50, p95.
    pub spread: [Option<f64>; 3],
    /// Rendezvous time p05, p50, p95.
    pub rendezvous: [Option<f64>; 3],
    /// Quantile grids (sorted) of rendezvous_time and arrival_spread.
    pub ecdf: [&'a [f64]; 2],
    /// Quantile grid (sorted) of the traced runs' message ages (empty:
    /// none).
    pub ages: &'a [f64],
    /// Run-0 trace.
    pub trace: Option<(&'a Scenario, &'a Recorder)>,
}

/// Where each point sits in the sweep figures.
#[derive(Debug, PartialEq)]
pub(crate) struct Layout {
    /// The x path.
    pub x_path: String,
    /// Category names when x is categorical.
    pub xcats: Option<Vec<String>>,
    /// x coordinate per point (the value, or the category index).
    pub xs: Vec<f64>,
    /// Group labels, in first-appearance order.
    pub groups: Vec<String>,
    /// The paths whose values make the groups.
    pub group_paths: Vec<String>,
    /// Group index per point.
    pub group_of: Vec<usize>,
    /// Draw the heatmap.
    pub heatmap: bool,
}

fn text_of(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        other => other.to_string(),
    }
}

/// A parameter value that sits on a numeric axis (a number, not a label).
fn numeric(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// Short names of dotted paths: the path without its top-level section
/// (`network.downlink_delay.mean` → `downlink_delay.mean`, `protocol.tf0`
/// → `tf0`), longer when that suffix is shared by another path.
pub(crate) fn short_names(paths: &[&str]) -> Vec<String> {
    paths
        .iter()
        .map(|p| {
            let parts: Vec<&str> = p.split('.').collect();
            ((parts.len() - 1).max(1)..=parts.len())
                .map(|k| parts[parts.len() - k..].join("."))
                .find(|suffix| {
                    paths
                        .iter()
                        .filter(|q| **q == suffix.as_str() || q.ends_with(&format!(".{suffix}")))
                        .count()
                        <= 1
                })
                .unwrap_or_else(|| p.to_string())
        })
        .collect()
}

/// `name=value` with numbers in short form.
fn label(name: &str, v: &Value) -> String {
    match v {
        Value::Number(n) if n.is_f64() => {
            let s = format!("{:.4}", n.as_f64().unwrap_or(0.0));
            format!("{name}={}", s.trim_end_matches('0').trim_end_matches('.'))
        }
        Value::String(s) => format!("{name}={s}"),
        other => format!("{name}={other}"),
    }
}

/// The labels of one point's parameters.
pub(crate) fn point_label(params: &[(String, Value)]) -> String {
    let paths: Vec<&str> = params.iter().map(|(k, _)| k.as_str()).collect();
    short_names(&paths)
        .iter()
        .zip(params)
        .map(|(n, (_, v))| label(n, v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The layout of `params` (one list per point) with x = `x_path` (or the
/// first path).
pub(crate) fn layout(params: &[&[(String, Value)]], x_path: Option<&str>) -> Layout {
    let paths: Vec<&str> = params
        .first()
        .map(|p| p.iter().map(|(k, _)| k.as_str()).collect())
        .unwrap_or_default();
    let xi = x_path
        .and_then(|x| paths.iter().position(|p| *p == x))
        .unwrap_or(0);
    let value =
        |p: &[(String, Value)], j: usize| p.get(j).map(|(_, v)| v.clone()).unwrap_or(Value::Null);
    let xv: Vec<Value> = params.iter().map(|p| value(p, xi)).collect();
    let all_numeric = !xv.is_empty() && xv.iter().all(|v| numeric(v).is_some());
    let (xcats, xs) = if all_numeric {
        (None, xv.iter().map(|v| numeric(v).unwrap_or(0.0)).collect())
    } else {
        let mut cats: Vec<String> = Vec::new();
        let xs = xv
            .iter()
            .map(|v| {
                let t = text_of(v);
                let i = cats.iter().position(|c| *c == t).unwrap_or_else(|| {
                    cats.push(t);
                    cats.len() - 1
                });
                i as f64
            })
            .collect();
        (Some(cats), xs)
    };
    // Paths other than x that vary independently of it.
    let free: Vec<usize> = (0..paths.len())
        .filter(|&j| j != xi)
        .filter(|&j| {
            let mut seen: Vec<(&Value, Value)> = Vec::new();
            for (k, p) in params.iter().enumerate() {
                let v = value(p, j);
                match seen.iter().find(|(x, _)| **x == xv[k]) {
                    Some((_, w)) if *w != v => return true,
                    Some(_) => {}
                    None => seen.push((&xv[k], v)),
                }
            }
            false
        })
        .collect();
    let short = short_names(&paths);
    let mut groups: Vec<String> = Vec::new();
    let group_of = params
        .iter()
        .map(|p| {
            let key = free
                .iter()
                .map(|&j| label(&short[j], &value(p, j)))
                .collect::<Vec<_>>()
                .join(", ");
            groups.iter().position(|g| *g == key).unwrap_or_else(|| {
                groups.push(key);
                groups.len() - 1
            })
        })
        .collect();
    let two_numeric = free.len() == 1
        && all_numeric
        && params.iter().all(|p| numeric(&value(p, free[0])).is_some());
    let heatmap = groups.len() > 1 && (groups.len() > MAX_LINES || two_numeric);
    Layout {
        x_path: paths
            .get(xi)
            .map(|s| s.to_string())
            .unwrap_or_else(|| "point".into()),
        xcats,
        xs,
        groups,
        group_paths: free.iter().map(|&j| paths[j].to_string()).collect(),
        group_of,
        heatmap,
    }
}

/// The indices of group `g`'s points, ordered by x.
fn members(l: &Layout, g: usize) -> Vec<usize> {
    let mut m: Vec<usize> = (0..l.xs.len()).filter(|&i| l.group_of[i] == g).collect();
    m.sort_by(|&a, &b| l.xs[a].total_cmp(&l.xs[b]));
    m
}

/// Writes the sweep figures; returns the files written.
pub fn sweep_figures(
    dir: &Path,
    title: &str,
    x_path: Option<&str>,
    pts: &[SweepPoint],
) -> io::Result<Vec<String>> {
    let params: Vec<&[(String, Value)]> = pts.iter().map(|p| p.params).collect();
    let l = layout(&params, x_path);
    let mut written = Vec::new();
    let mut emit = |name: &str, svg: String| -> io::Result<()> {
        write_atomic(&dir.join(name), svg.as_bytes())?;
        written.push(name.to_string());
        Ok(())
    };
    let group_label = |g: usize| {
        if l.groups[g].is_empty() {
            String::new() // one group: no legend entry
        } else {
            l.groups[g].clone()
        }
    };
    if l.groups.len() <= MAX_LINES {
        // Success rate with Wilson intervals, one line per group.
        let mut c = Chart {
            title: format!("{title}: success rate (95 % Wilson interval)"),
            xdesc: l.x_path.clone(),
            ydesc: "success rate".into(),
            xcats: l.xcats.as_deref(),
            yrange: Some((-0.02, 1.02)),
            ..Chart::default()
        };
        for g in 0..l.groups.len() {
            let m = members(&l, g);
            let pts_g: Vec<(f64, f64)> = m
                .iter()
                .filter_map(|&i| pts[i].rate.map(|r| (l.xs[i], r)))
                .collect();
            c.lines
                .push(Line::new(group_label(g), pts_g.clone(), g, Glyph::Line));
            c.lines.push(Line::new("", pts_g, g, Glyph::Dots));
            c.bars.extend(m.iter().filter_map(|&i| {
                pts[i].ci.map(|[lo, hi]| Bar {
                    x: l.xs[i],
                    lo,
                    hi,
                    color: g,
                })
            }));
        }
        emit("sweep-success.svg", single(&c, Vec::new())?)?;

        // Arrival spread and rendezvous time: median (solid) and 5 %/95 %
        // (thin) per group.
        let quantiles = |what: &str, ydesc: &str, pick: fn(&SweepPoint) -> [Option<f64>; 3]| {
            let mut c = Chart {
                title: format!("{title}: {what}"),
                xdesc: l.x_path.clone(),
                ydesc: ydesc.into(),
                xcats: l.xcats.as_deref(),
                ..Chart::default()
            };
            for g in 0..l.groups.len() {
                let m = members(&l, g);
                let q = |k: usize| -> Vec<(f64, f64)> {
                    m.iter()
                        .filter_map(|&i| pick(&pts[i])[k].map(|v| (l.xs[i], v)))
                        .collect()
                };
                c.lines
                    .push(Line::new(group_label(g), q(1), g, Glyph::Line));
                c.lines.push(Line::new("", q(0), g, Glyph::Thin));
                c.lines.push(Line::new("", q(2), g, Glyph::Thin));
            }
            let band = Entry {
                label: "thin: 5 % and 95 % quantiles".into(),
                color: 6,
                glyph: Glyph::Thin,
            };
            single(&c, vec![band])
        };
        emit(
            "sweep-spread.svg",
            quantiles("arrival spread", "arrival spread max − min (s)", |p| {
                p.spread
            })?,
        )?;
        emit(
            "sweep-rendezvous.svg",
            quantiles(
                "rendezvous time (the agreed t_f)",
                "first arrival (s)",
                |p| p.rendezvous,
            )?,
        )?;
    }
    if l.heatmap {
        emit("sweep-heatmap.svg", heatmap(title, &l, pts)?)?;
    }

    // ECDFs per point.
    let labels: Vec<String> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| format!("{i}: {}", point_label(p.params)))
        .collect();
    // One line per point of its quantile grid `grids[i]`.
    let ecdf = |grids: Vec<&[f64]>, what: &str, xdesc: &str, of: &str| {
        let lines = grids
            .into_iter()
            .enumerate()
            .map(|(i, q)| {
                let n = q.len().max(2) - 1;
                let pts = q
                    .iter()
                    .enumerate()
                    .map(|(j, v)| (*v, j as f64 / n as f64))
                    .collect();
                Line::new(labels[i].clone(), pts, i, Glyph::Line)
            })
            .collect();
        Chart {
            title: format!("ECDF of {what}"),
            xdesc: xdesc.into(),
            ydesc: format!("fraction of {of} ≤ x"),
            lines,
            yrange: Some((-0.02, 1.02)),
            caption: 18,
            ..Chart::default()
        }
    };
    let panels = [
        ecdf(
            pts.iter().map(|p| p.ecdf[0]).collect(),
            "rendezvous_time",
            "rendezvous time t* (s)",
            "runs",
        ),
        ecdf(
            pts.iter().map(|p| p.ecdf[1]).collect(),
            "arrival_spread",
            "arrival spread (s)",
            "runs",
        ),
    ];
    let legend = entries(&panels[0].lines);
    emit(
        "sweep-ecdf.svg",
        figure(
            Some(&format!("{title}: per-point distributions")),
            &panels,
            2,
            (560, 460),
            &legend,
        )?,
    )?;
    if pts.iter().any(|p| !p.ages.is_empty()) {
        let c = ecdf(
            pts.iter().map(|p| p.ages).collect(),
            "message age at arrival (traced runs)",
            "arrival − send time (s)",
            "messages",
        );
        emit(
            "sweep-delays.svg",
            figure(
                Some(&format!("{title}: message delays")),
                &[c],
                1,
                (640, 460),
                &legend,
            )?,
        )?;
    }

    // Overlay panels of run-0 trajectories.
    let traced: Vec<(usize, &Scenario, &Recorder)> = pts
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.trace.map(|(s, r)| (i, s, r)))
        .collect();
    if let Some(&(_, sc0, _)) = traced.first() {
        let two_d = sc0.axes() >= 2;
        let panels: Vec<Chart> = traced
            .iter()
            .map(|&(i, sc, rec)| Chart {
                title: labels[i].clone(),
                xdesc: if two_d {
                    format!("x ({LEN})")
                } else {
                    "t (s)".into()
                },
                ydesc: if two_d {
                    format!("y ({LEN})")
                } else {
                    format!("p ({LEN})")
                },
                lines: plane_paths(sc, rec, false),
                equal: two_d,
                caption: 14,
                ..Chart::default()
            })
            .collect();
        let mut legend: Vec<Entry> = (0..sc0.agents())
            .map(|i| Entry {
                label: format!("vehicle {}", i + 1),
                color: i,
                glyph: Glyph::Line,
            })
            .collect();
        legend.push(Entry {
            label: "target path".into(),
            color: 0,
            glyph: Glyph::Reference,
        });
        legend.extend(marker_entries());
        emit(
            "sweep-overlay.svg",
            figure(
                Some(&format!("{title}: run-0 trajectories per point")),
                &panels,
                traced.len().min(3),
                (420, 360),
                &legend,
            )?,
        )?;
    }
    Ok(written)
}

/// Viridis-like colour of a value in [0, 1].
fn ramp(v: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 5] = [
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ];
    let v = v.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (v.floor() as usize).min(STOPS.len() - 2);
    let f = v - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The success-rate heatmap over x × group, with a colour bar beside it.
fn heatmap(title: &str, l: &Layout, pts: &[SweepPoint]) -> io::Result<String> {
    let xcats: Vec<String> = match &l.xcats {
        Some(c) => c.clone(),
        None => {
            let mut xs: Vec<f64> = l.xs.clone();
            xs.sort_by(f64::total_cmp);
            xs.dedup();
            xs.iter().map(|x| format!("{x}")).collect()
        }
    };
    let col = |i: usize| -> usize {
        match &l.xcats {
            Some(_) => l.xs[i] as usize,
            None => xcats
                .iter()
                .position(|c| *c == format!("{}", l.xs[i]))
                .unwrap_or(0),
        }
    };
    let (nx, ny) = (xcats.len().max(1), l.groups.len().max(1));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(880);
        let body = left
            .titled(&format!("{title}: success rate"), ("sans-serif", 22))
            .map_err(err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(220)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(0)
            .x_desc(l.x_path.as_str())
            .y_desc(l.group_paths.join(", "))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        let font = TextStyle::from(("sans-serif", 13).into_font());
        for (i, p) in pts.iter().enumerate() {
            // A point with no runs stays an empty cell.
            let Some(rate) = p.rate else { continue };
            let (cx, cy) = (col(i) as f64, l.group_of[i] as f64);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(cx - 0.5, cy - 0.5), (cx + 0.5, cy + 0.5)],
                    ramp(rate).filled(),
                )))
                .map_err(err)?;
            if nx * ny <= 400 {
                let ink = if rate > 0.6 { BLACK } else { WHITE };
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{rate:.2}"),
                        (cx, cy),
                        font.clone()
                            .color(&ink)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )))
                    .map_err(err)?;
            }
        }
        super::draw_categories(&body, &chart, &xcats, -0.5)?;
        let base = body.get_base_pixel();
        for (g, name) in l.groups.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(-0.5, g as f64));
            let s: String = if name.chars().count() > 30 {
                format!("{}…", name.chars().take(29).collect::<String>())
            } else {
                name.clone()
            };
            body.draw(&Text::new(
                s,
                (px - base.0 - 6, py - base.1),
                font.clone().pos(Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(err)?;
        }
        colour_bar(&right)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn colour_bar(area: &Area) -> io::Result<()> {
    let (top, h, x) = (60, 400, 20);
    for k in 0..h {
        let v = 1.0 - k as f64 / (h - 1) as f64;
        area.draw(&Rectangle::new(
            [(x, top + k), (x + 24, top + k + 1)],
            ramp(v).filled(),
        ))
        .map_err(err)?;
    }
    let font = TextStyle::from(("sans-serif", 13).into_font());
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let y = top + ((1.0 - t) * (h - 1) as f64) as i32;
        area.draw(&Text::new(
            format!("{t:.2}"),
            (x + 30, y),
            font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(err)?;
    }
    area.draw(&Text::new(
        "success rate",
        (x - 6, top - 20),
        font.pos(Pos::new(HPos::Left, VPos::Center)),
    ))
    .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn p(v: &[(&str, Value)]) -> Vec<(String, Value)> {
        v.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
    }

    #[test]
    fn other_paths_group_and_zipped_paths_do_not() {
        // a × b, with c zipped to a.
        let mut pts = Vec::new();
        for (a, c) in [(1, 10), (2, 20)] {
            for b in ["x", "y", "z"] {
                pts.push(p(&[
                    ("s.a", json!(a)),
                    ("s.c", json!(c)),
                    ("s.b", json!(b)),
                ]));
            }
        }
        let refs: Vec<&[(String, Value)]> = pts.iter().map(|v| v.as_slice()).collect();
        let l = layout(&refs, None);
        assert_eq!(l.x_path, "s.a");
        assert_eq!(l.xcats, None);
        assert_eq!(l.groups, ["b=x", "b=y", "b=z"]);
        assert_eq!(l.group_paths, ["s.b"]);
        assert_eq!(l.group_of, [0, 1, 2, 0, 1, 2]);
        assert!(!l.heatmap);
        // plot.x = the categorical path: categories in sweep order.
        let l = layout(&refs, Some("s.b"));
        assert_eq!(
            l.xcats.as_deref(),
            Some(&["x".to_string(), "y".into(), "z".into()][..])
        );
        assert_eq!(l.xs, [0.0, 1.0, 2.0, 0.0, 1.0, 2.0]);
        assert_eq!(l.groups.len(), 2, "{:?}", l.groups);
    }

    #[test]
    fn short_names_are_the_shortest_unique_suffixes() {
        assert_eq!(
            short_names(&[
                "network.delay.mean",
                "network.downlink_delay.mean",
                "protocol.tf0"
            ]),
            ["delay.mean", "downlink_delay.mean", "tf0"]
        );
        assert_eq!(short_names(&["a.b", "b"]), ["a.b", "b"]);
        assert_eq!(short_names(&["a.x.m", "b.x.m"]), ["a.x.m", "b.x.m"]);
    }

    #[test]
    fn two_numeric_paths_or_many_groups_make_a_heatmap() {
        let mut pts = Vec::new();
        for a in [1, 2] {
            for b in [0.1, 0.2] {
                pts.push(p(&[("a", json!(a)), ("b", json!(b))]));
            }
        }
        let refs: Vec<&[(String, Value)]> = pts.iter().map(|v| v.as_slice()).collect();
        assert!(layout(&refs, None).heatmap);
        let many: Vec<Vec<(String, Value)>> = (0..20)
            .flat_map(|b| ["u", "v"].map(|a| p(&[("a", json!(a)), ("b", json!(b))])))
            .collect();
        let refs: Vec<&[(String, Value)]> = many.iter().map(|v| v.as_slice()).collect();
        let l = layout(&refs, None);
        assert_eq!(l.groups.len(), 20);
        assert!(l.heatmap);
        let one = [p(&[("a", json!(1))]), p(&[("a", json!(2))])];
        let refs: Vec<&[(String, Value)]> = one.iter().map(|v| v.as_slice()).collect();
        let l = layout(&refs, None);
        assert_eq!(l.groups, [""]);
        assert!(!l.heatmap);
    }
}
