//! Figures of one traced run (the README's figures): positions (1-D) or plane
//! trajectories with the target's path, equal axis scales and start, end
//! and meeting markers; velocities, accelerations, inputs, and t_f with the
//! communication instants at which each vehicle sent its ETA.

use super::{Chart, Entry, Glyph, LEN, Line, single};
use crate::experiment::Scenario;
use crate::output::write_atomic;
use crate::protocol::observe::trace::{Recorder, Sample};
use std::io;
use std::path::Path;

fn axis_name(ax: usize) -> &'static str {
    ["x", "y", "z"].get(ax).copied().unwrap_or("?")
}

/// The time of the first arrival in a trace (the rendezvous time), if any.
pub(crate) fn meeting_time(rec: &Recorder) -> Option<f64> {
    rec.samples
        .iter()
        .filter(|s| s.t >= s.tf)
        .map(|s| s.t)
        .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.min(t))))
}

/// Plane paths of every agent (axes 0 and 1) and the target's, with start,
/// end (arrival) and meeting-point markers: the series of a trajectory
/// panel.
pub(crate) fn plane_paths(sc: &Scenario, rec: &Recorder, labels: bool) -> Vec<Line> {
    let mut lines = Vec::new();
    let mut times: Vec<f64> = rec.samples.iter().map(|s| s.t).collect();
    times.dedup();
    let two_d = sc.axes() >= 2;
    let at = |s: &Sample, ys: &[f64], k: usize| if two_d { (s.p, ys[k]) } else { (s.t, s.p) };
    let mut starts = Vec::new();
    let mut ends = Vec::new();
    for i in 0..sc.agents() {
        let xs: Vec<&Sample> = rec
            .samples
            .iter()
            .filter(|s| s.agent == i && s.axis == 0)
            .collect();
        let ys: Vec<f64> = if two_d {
            rec.samples
                .iter()
                .filter(|s| s.agent == i && s.axis == 1)
                .map(|s| s.p)
                .collect()
        } else {
            Vec::new()
        };
        let pts: Vec<(f64, f64)> = xs.iter().enumerate().map(|(k, s)| at(s, &ys, k)).collect();
        if let Some(&first) = pts.first() {
            starts.push((i, first));
        }
        let end = xs
            .iter()
            .position(|s| s.t >= s.tf)
            .unwrap_or(pts.len().saturating_sub(1));
        if let Some(&p) = pts.get(end) {
            ends.push((i, p));
        }
        let label = if labels {
            format!("vehicle {}", i + 1)
        } else {
            String::new()
        };
        lines.push(Line::new(label, pts, i, Glyph::Line));
    }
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
    lines.push(Line::new(
        if labels { "target path" } else { "" },
        target,
        0,
        Glyph::Reference,
    ));
    for (i, p) in starts {
        lines.push(Line::new("", vec![p], i, Glyph::Start));
    }
    for (i, p) in ends {
        lines.push(Line::new("", vec![p], i, Glyph::End));
    }
    if let Some(t) = meeting_time(rec) {
        let p = if two_d {
            (sc.target_at(0, t), sc.target_at(1, t))
        } else {
            (t, sc.target_at(0, t))
        };
        lines.push(Line::new("", vec![p], 0, Glyph::Meet));
    }
    lines
}

/// The legend entries of the markers.
pub(crate) fn marker_entries() -> Vec<Entry> {
    [
        ("start", Glyph::Start),
        ("arrival", Glyph::End),
        ("meeting point (target at t*)", Glyph::Meet),
    ]
    .into_iter()
    .map(|(label, glyph)| Entry {
        label: label.into(),
        color: 6,
        glyph,
    })
    .collect()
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
    let per = |f: &dyn Fn(&Sample) -> (f64, f64), agent: usize, axis: usize| -> Vec<(f64, f64)> {
        rec.samples
            .iter()
            .filter(|s| s.agent == agent && s.axis == axis)
            .map(f)
            .collect()
    };
    let mut written = Vec::new();
    let mut emit = |name: &str, svg: String| -> io::Result<()> {
        let file = format!("{prefix}-{name}.svg");
        write_atomic(&dir.join(&file), svg.as_bytes())?;
        written.push(file);
        Ok(())
    };
    let agent_label = |i: usize| format!("vehicle {}", i + 1);
    // Plants other than one chain order give every derivative (LTI: ṗ, p̈).
    let order = sc.order.unwrap_or(3);
    let chart = |what: &str, xdesc: &str, ydesc: String, lines: Vec<Line>| Chart {
        title: format!("{title}: {what}"),
        xdesc: xdesc.into(),
        ydesc,
        lines,
        ..Chart::default()
    };

    // Positions (1-D) or plane paths.
    if sc.axes() == 1 {
        let mut c = chart(
            "positions",
            "time t (s)",
            format!("position p ({LEN})"),
            plane_paths(sc, rec, true),
        );
        c.lines.retain(|l| l.glyph != Glyph::End);
        emit("positions", single(&c, marker_entries())?)?;
    } else {
        let mut c = chart(
            "paths in the plane (x, y)",
            &format!("x ({LEN})"),
            format!("y ({LEN})"),
            plane_paths(sc, rec, true),
        );
        c.equal = true;
        emit("trajectories", single(&c, marker_entries())?)?;
    }

    // Velocities and accelerations, per agent and axis.
    type Component = fn(&Sample) -> f64;
    let derivs: [(&str, String, usize, Component); 2] = [
        ("velocities", format!("velocity v ({LEN}/s)"), 2, |s| s.v),
        (
            "accelerations",
            format!("acceleration a ({LEN}/s²)"),
            2,
            |s| s.a,
        ),
    ];
    for (name, ydesc, need, f) in derivs {
        if order < need {
            continue;
        }
        let mut lines = Vec::new();
        for i in 0..n_agents {
            for ax in 0..sc.axes() {
                let label = if sc.axes() == 1 {
                    agent_label(i)
                } else {
                    format!("vehicle {} ({})", i + 1, axis_name(ax))
                };
                lines.push(Line::new(
                    label,
                    per(&|s| (s.t, f(s)), i, ax),
                    i * sc.axes() + ax,
                    Glyph::Line,
                ));
            }
        }
        emit(
            name,
            single(&chart(name, "time t (s)", ydesc, lines), Vec::new())?,
        )?;
    }

    // Inputs: u (1-D) or ‖u‖ (2-D, 3-D).
    let mut lines = Vec::new();
    for i in 0..n_agents {
        let mut acc: Vec<(f64, f64)> = per(&|s| (s.t, s.u * s.u), i, 0);
        for ax in 1..sc.axes() {
            for (a, b) in acc.iter_mut().zip(per(&|s| (s.t, s.u * s.u), i, ax)) {
                a.1 += b.1;
            }
        }
        let pts = if sc.axes() == 1 {
            per(&|s| (s.t, s.u), i, 0)
        } else {
            acc.into_iter().map(|(t, q)| (t, q.sqrt())).collect()
        };
        lines.push(Line::new(agent_label(i), pts, i, Glyph::Line));
    }
    let unit = match sc.order {
        Some(n) => format!("{LEN}/s^{n}"),
        None => "plant units".to_string(),
    };
    let ydesc = if sc.axes() == 1 {
        format!("input u ({unit})")
    } else {
        format!("input magnitude ‖u‖ ({unit})")
    };
    emit(
        "inputs",
        single(
            &chart("control inputs", "time t (s)", ydesc, lines),
            Vec::new(),
        )?,
    )?;

    // t_f over time (steps through every sample) with dots at the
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
        lines.push(Line::new(agent_label(i), steps, i, Glyph::Line));
        let sent = rec
            .rounds
            .iter()
            .filter(|r| r.agent == i && r.eta.is_some())
            .map(|r| (r.t, r.tf))
            .collect();
        lines.push(Line::new("", sent, i, Glyph::Dots));
    }
    let sent = Entry {
        label: "ETA sent".into(),
        color: 6,
        glyph: Glyph::Dots,
    };
    emit(
        "tf",
        single(
            &chart(
                "final time t_f per vehicle",
                "time t (s)",
                "final time t_f (s)".into(),
                lines,
            ),
            vec![sent],
        )?,
    )?;
    Ok(written)
}
