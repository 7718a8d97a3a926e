//! SVG figures (SPEC §11) with plotters: per traced run (positions or plane
//! trajectories with the target's path, velocities, accelerations, inputs,
//! t_f at communication instants) and per sweep (success rate with its
//! Wilson interval, arrival spread, overlay panels of run-0 trajectories).

use crate::experiment::Scenario;
use crate::observe::trace::{Recorder, Sample};
use crate::output::write_atomic;
use plotters::prelude::*;
use std::io;
use std::path::Path;

const SIZE: (u32, u32) = (900, 560);

fn err<E: std::fmt::Debug>(e: E) -> io::Error {
    io::Error::other(format!("plotting failed: {e:?}"))
}

fn color(i: usize) -> RGBColor {
    // A qualitative palette readable on white (Okabe–Ito, then plotters').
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

/// A named line of (x, y) points.
pub struct Line {
    /// Legend text (empty: no legend entry).
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Palette index.
    pub color: usize,
    /// Draw as a grey reference line.
    pub reference: bool,
    /// Draw circles at the points instead of a line.
    pub markers: bool,
}

/// Draws lines into an SVG string.
fn line_chart(
    title: &str,
    xdesc: &str,
    ydesc: &str,
    lines: &[Line],
    square: bool,
) -> io::Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (mut x0, mut x1) = bounds(lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)));
        let (mut y0, mut y1) = bounds(lines.iter().flat_map(|l| l.points.iter().map(|p| p.1)));
        if square {
            // Equal scales so plane paths are not distorted.
            let w = (x1 - x0).max(y1 - y0);
            let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            x0 = cx - w / 2.0;
            x1 = cx + w / 2.0;
            y0 = cy - w / 2.0;
            y1 = cy + w / 2.0;
        }
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(xdesc)
            .y_desc(ydesc)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for l in lines {
            let style: ShapeStyle = if l.reference {
                BLACK.mix(0.55).stroke_width(2)
            } else {
                color(l.color).stroke_width(2)
            };
            if l.markers {
                chart
                    .draw_series(l.points.iter().map(|p| Circle::new(*p, 4, style.filled())))
                    .map_err(err)?;
                continue;
            }
            let series = chart
                .draw_series(LineSeries::new(l.points.iter().copied(), style))
                .map_err(err)?;
            if !l.label.is_empty() {
                series
                    .label(l.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
            }
        }
        if lines.iter().any(|l| !l.label.is_empty()) {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn axis_name(ax: usize) -> &'static str {
    ["x", "y", "z"].get(ax).copied().unwrap_or("?")
}

/// Writes the figures of one traced run as `<prefix>-<figure>.svg` into `dir`.
/// Returns the files written.
pub fn run_figures(
    dir: &Path,
    prefix: &str,
    sc: &Scenario,
    rec: &Recorder,
    title: &str,
) -> io::Result<Vec<String>> {
    let n_agents = sc.agents();
    let per =
        |f: &dyn Fn(&Sample) -> Option<(f64, f64)>, agent: usize, axis: usize| -> Vec<(f64, f64)> {
            rec.samples
                .iter()
                .filter(|s| s.agent == agent && s.axis == axis)
                .filter_map(f)
                .collect()
        };
    let times: Vec<f64> = {
        let mut t: Vec<f64> = rec.samples.iter().map(|s| s.t).collect();
        t.dedup();
        t
    };
    let mut written = Vec::new();
    let mut emit = |name: &str, svg: String| -> io::Result<()> {
        let file = format!("{prefix}-{name}.svg");
        write_atomic(&dir.join(&file), svg.as_bytes())?;
        written.push(file);
        Ok(())
    };
    let agent_label = |i: usize| format!("vehicle {}", i + 1);
    let u_unit = format!("m/s^{}", sc.order.unwrap_or(1));

    // Positions.
    let mut lines = Vec::new();
    if sc.axes() == 1 {
        for i in 0..n_agents {
            lines.push(Line {
                label: agent_label(i),
                points: per(&|s| Some((s.t, s.p)), i, 0),
                color: i,
                reference: false,
                markers: false,
            });
        }
        lines.push(Line {
            label: "target".into(),
            points: times.iter().map(|&t| (t, sc.target_at(0, t))).collect(),
            color: 0,
            reference: true,
            markers: false,
        });
        emit(
            "positions",
            line_chart(
                &format!("{title}: positions"),
                "time t (s)",
                "position p (m)",
                &lines,
                false,
            )?,
        )?;
    } else {
        for i in 0..n_agents {
            let xs = per(&|s| Some((s.t, s.p)), i, 0);
            let ys = per(&|s| Some((s.t, s.p)), i, 1);
            lines.push(Line {
                label: agent_label(i),
                points: xs.iter().zip(&ys).map(|(a, b)| (a.1, b.1)).collect(),
                color: i,
                reference: false,
                markers: false,
            });
        }
        lines.push(Line {
            label: "target path".into(),
            points: times
                .iter()
                .map(|&t| (sc.target_at(0, t), sc.target_at(1, t)))
                .collect(),
            color: 0,
            reference: true,
            markers: false,
        });
        emit(
            "trajectories",
            line_chart(
                &format!("{title}: paths in the plane"),
                "x (m)",
                "y (m)",
                &lines,
                true,
            )?,
        )?;
    }

    // Velocities and accelerations, per agent and axis.
    type Component = fn(&Sample) -> f64;
    let derivs: [(&str, &str, usize, Component); 2] = [
        ("velocities", "velocity v (m/s)", 2, |s| s.v),
        ("accelerations", "acceleration a (m/s²)", 3, |s| s.a),
    ];
    for (name, ydesc, need, f) in derivs {
        if sc.order.unwrap_or(1) < need {
            continue;
        }
        let mut lines = Vec::new();
        for i in 0..n_agents {
            for ax in 0..sc.axes() {
                lines.push(Line {
                    label: if sc.axes() == 1 {
                        agent_label(i)
                    } else {
                        format!("vehicle {} ({})", i + 1, axis_name(ax))
                    },
                    points: per(&|s| Some((s.t, f(s))), i, ax),
                    color: i * sc.axes() + ax,
                    reference: false,
                    markers: false,
                });
            }
        }
        emit(
            name,
            line_chart(
                &format!("{title}: {name}"),
                "time t (s)",
                ydesc,
                &lines,
                false,
            )?,
        )?;
    }

    // Inputs: u (1-D) or ‖u‖ (2-D, 3-D).
    let mut lines = Vec::new();
    for i in 0..n_agents {
        let pts: Vec<(f64, f64)> = if sc.axes() == 1 {
            per(&|s| Some((s.t, s.u)), i, 0)
        } else {
            let mut acc: Vec<(f64, f64)> = per(&|s| Some((s.t, s.u * s.u)), i, 0);
            for ax in 1..sc.axes() {
                for (a, b) in acc.iter_mut().zip(per(&|s| Some((s.t, s.u * s.u)), i, ax)) {
                    a.1 += b.1;
                }
            }
            acc.into_iter().map(|(t, q)| (t, q.sqrt())).collect()
        };
        lines.push(Line {
            label: agent_label(i),
            points: pts,
            color: i,
            reference: false,
            markers: false,
        });
    }
    let ydesc = if sc.axes() == 1 {
        format!("input u ({u_unit})")
    } else {
        format!("input magnitude ‖u‖ ({u_unit})")
    };
    emit(
        "inputs",
        line_chart(
            &format!("{title}: control inputs"),
            "time t (s)",
            &ydesc,
            &lines,
            false,
        )?,
    )?;

    // t_f over time (steps through every sample) with circles at the
    // communication instants where the vehicle sent its ETA.
    let mut lines = Vec::new();
    for i in 0..n_agents {
        let mut steps: Vec<(f64, f64)> = Vec::new();
        for s in rec.samples.iter().filter(|s| s.agent == i && s.axis == 0) {
            if let Some(&(_, prev)) = steps.last().filter(|p| p.1 != s.tf) {
                steps.push((s.t, prev));
            }
            steps.push((s.t, s.tf));
        }
        lines.push(Line {
            label: agent_label(i),
            points: steps,
            color: i,
            reference: false,
            markers: false,
        });
        lines.push(Line {
            label: String::new(),
            points: rec
                .rounds
                .iter()
                .filter(|r| r.agent == i && r.eta.is_some())
                .map(|r| (r.t, r.tf))
                .collect(),
            color: i,
            reference: false,
            markers: true,
        });
    }
    emit(
        "tf",
        line_chart(
            &format!("{title}: final time t_f per vehicle"),
            "time t (s)",
            "final time t_f (s)",
            &lines,
            false,
        )?,
    )?;
    Ok(written)
}

/// One sweep point for the sweep figures.
pub struct SweepPoint<'a> {
    /// x value (the first swept parameter, or the point index).
    pub x: f64,
    /// Legend/panel text.
    pub label: String,
    /// Success rate.
    pub rate: f64,
    /// Wilson interval.
    pub ci: [f64; 2],
    /// Arrival spread p05, p50, p95.
    pub spread: [Option<f64>; 3],
    /// Run-0 trace.
    pub trace: Option<(&'a Scenario, &'a Recorder)>,
}

/// Writes sweep-success.svg, sweep-spread.svg and sweep-overlay.svg.
pub fn sweep_figures(
    dir: &Path,
    title: &str,
    xdesc: &str,
    pts: &[SweepPoint],
) -> io::Result<Vec<String>> {
    let mut written = Vec::new();
    // Success rate with Wilson CI as error bars.
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (x0, x1) = bounds(pts.iter().map(|p| p.x));
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{title}: success rate (95 % Wilson interval)"),
                ("sans-serif", 22),
            )
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, -0.02f64..1.02f64)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(xdesc)
            .y_desc("success rate")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        let c = color(0);
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.x, p.rate)),
                c.stroke_width(2),
            ))
            .map_err(err)?;
        chart
            .draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.x, p.rate), 4, c.filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(
                pts.iter().map(|p| {
                    PathElement::new(vec![(p.x, p.ci[0]), (p.x, p.ci[1])], c.stroke_width(1))
                }),
            )
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    write_atomic(&dir.join("sweep-success.svg"), svg.as_bytes())?;
    written.push("sweep-success.svg".to_string());

    // Arrival spread p50 with p05–p95.
    let lines = vec![
        Line {
            label: "median".into(),
            points: pts
                .iter()
                .filter_map(|p| p.spread[1].map(|v| (p.x, v)))
                .collect(),
            color: 1,
            reference: false,
            markers: false,
        },
        Line {
            label: "5 % / 95 % quantiles".into(),
            points: pts
                .iter()
                .filter_map(|p| p.spread[2].map(|v| (p.x, v)))
                .collect(),
            color: 0,
            reference: true,
            markers: false,
        },
        Line {
            label: String::new(),
            points: pts
                .iter()
                .filter_map(|p| p.spread[0].map(|v| (p.x, v)))
                .collect(),
            color: 0,
            reference: true,
            markers: false,
        },
    ];
    let svg = line_chart(
        &format!("{title}: arrival spread"),
        xdesc,
        "arrival spread max − min (s)",
        &lines,
        false,
    )?;
    write_atomic(&dir.join("sweep-spread.svg"), svg.as_bytes())?;
    written.push("sweep-spread.svg".to_string());

    // Overlay panels of run-0 trajectories.
    let traced: Vec<&SweepPoint> = pts.iter().filter(|p| p.trace.is_some()).collect();
    if !traced.is_empty() {
        let cols = traced.len().min(3);
        let rows = traced.len().div_ceil(cols);
        let size = (420 * cols as u32, 340 * rows as u32);
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let root = root
                .titled(
                    &format!("{title}: run-0 trajectories per point"),
                    ("sans-serif", 22),
                )
                .map_err(err)?;
            let panels = root.split_evenly((rows, cols));
            for (panel, p) in panels.iter().zip(&traced) {
                let Some((sc, rec)) = p.trace else { continue };
                let two_d = sc.axes() >= 2;
                let series: Vec<Vec<(f64, f64)>> = (0..sc.agents())
                    .map(|i| {
                        let xs = rec.samples.iter().filter(|s| s.agent == i && s.axis == 0);
                        if two_d {
                            let ys: Vec<f64> = rec
                                .samples
                                .iter()
                                .filter(|s| s.agent == i && s.axis == 1)
                                .map(|s| s.p)
                                .collect();
                            xs.zip(ys).map(|(s, y)| (s.p, y)).collect()
                        } else {
                            xs.map(|s| (s.t, s.p)).collect()
                        }
                    })
                    .collect();
                let (x0, x1) = bounds(series.iter().flatten().map(|p| p.0));
                let (y0, y1) = bounds(series.iter().flatten().map(|p| p.1));
                let mut chart = ChartBuilder::on(panel)
                    .caption(&p.label, ("sans-serif", 15))
                    .margin(8)
                    .x_label_area_size(30)
                    .y_label_area_size(44)
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .x_desc(if two_d { "x (m)" } else { "t (s)" })
                    .y_desc(if two_d { "y (m)" } else { "p (m)" })
                    .label_style(("sans-serif", 11))
                    .draw()
                    .map_err(err)?;
                // The target's path (grey) over the traced times.
                let mut times: Vec<f64> = rec.samples.iter().map(|s| s.t).collect();
                times.dedup();
                let target: Vec<(f64, f64)> = times
                    .iter()
                    .map(|&t| {
                        if two_d {
                            (sc.target_at(0, t), sc.target_at(1, t))
                        } else {
                            (t, sc.target_at(0, t))
                        }
                    })
                    .collect();
                chart
                    .draw_series(LineSeries::new(target, BLACK.mix(0.55).stroke_width(2)))
                    .map_err(err)?;
                for (i, s) in series.into_iter().enumerate() {
                    chart
                        .draw_series(LineSeries::new(s, color(i).stroke_width(2)))
                        .map_err(err)?;
                }
            }
            root.present().map_err(err)?;
        }
        write_atomic(&dir.join("sweep-overlay.svg"), svg.as_bytes())?;
        written.push("sweep-overlay.svg".to_string());
    }
    Ok(written)
}
