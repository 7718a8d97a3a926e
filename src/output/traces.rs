//! Traced runs: `traces/` (state samples, the per-round ETA log, t_f
//! changes, per-agent results) and `plots/` (per-run figures, and for a
//! sweep the success, spread and overlay figures).
//!
//! The batch decides which runs are traced ([`crate::batch::Tracing`]) and
//! hands each one's [`Trace`] over after its metrics: files are written for
//! the first K runs of each point in this shard (`--trace K`) and every
//! `--trace-run P:R` in this shard; run 0 of every point of a sweep is kept
//! for the overlay figure, and the ages of the messages of every traced
//! run of a point make its line of the sweep's delay ECDF.

use super::plot::{self, SweepPoint};
use super::{Context, Exporter, Finished, PointReport, ecdf_grid, num, write_csv};
use crate::batch::is_sweep;
use crate::experiment::Point;
use crate::network::{Node, NodeId};
use crate::protocol::observe::trace::{Recorder, Trace};
use std::io;
use std::path::Path;

/// The traces and plots exporter: run 0 of each point, kept for a sweep's
/// overlay figure, and per point the ages of the traced runs' messages.
#[derive(Default)]
pub struct Traces {
    overlay: Vec<Option<Recorder>>,
    ages: Vec<Vec<f64>>,
}

impl Exporter for Traces {
    fn owns(&self) -> &'static [&'static str] {
        &["traces", "plots"]
    }

    fn begin(&mut self, ctx: &Context) -> io::Result<()> {
        self.overlay = vec![None; ctx.points.len()];
        self.ages = vec![Vec::new(); ctx.points.len()];
        Ok(())
    }

    fn trace(&mut self, ctx: &Context, pi: usize, run: u64, t: &Trace) -> io::Result<()> {
        if ctx.tracing.writes(pi, run) {
            let traces = ctx.dir.join("traces");
            let plots = ctx.dir.join("plots");
            std::fs::create_dir_all(&traces)?;
            std::fs::create_dir_all(&plots)?;
            let prefix = format!("point{pi}-run{run}");
            write_traces(&traces, &prefix, &t.records)?;
            write_agents(&traces, &prefix, t)?;
            let title = format!("{} (point {pi}, run {run})", ctx.batch.name);
            let sc = &ctx.points[pi].scenario;
            plot::run_figures(&plots, &prefix, sc, &t.records, &title)?;
        }
        if run == 0
            && is_sweep(ctx.points)
            && let Some(slot) = self.overlay.get_mut(pi)
        {
            *slot = Some(t.records.clone());
        }
        if is_sweep(ctx.points)
            && let Some(ages) = self.ages.get_mut(pi)
        {
            ages.extend(t.records.messages.iter().map(|m| m.t - m.sent));
        }
        Ok(())
    }

    fn finish(&mut self, ctx: &Context, done: &Finished) -> io::Result<()> {
        if is_sweep(ctx.points) && ctx.shard.index == 1 {
            let plots = ctx.dir.join("plots");
            std::fs::create_dir_all(&plots)?;
            sweep_plots(
                &plots,
                &ctx.batch.name,
                ctx.batch.plot_x.as_deref(),
                ctx.points,
                done.reports,
                &self.overlay,
                &mut self.ages,
            )?;
        }
        Ok(())
    }
}

fn sweep_plots(
    dir: &Path,
    name: &str,
    x_path: Option<&str>,
    points: &[Point],
    reports: &[PointReport],
    overlay: &[Option<Recorder>],
    ages: &mut [Vec<f64>],
) -> io::Result<()> {
    // Sorted, the ages do not depend on the order the runs came in.
    let ages: Vec<Vec<f64>> = ages
        .iter_mut()
        .map(|a| {
            a.sort_by(f64::total_cmp);
            ecdf_grid(a)
        })
        .collect();
    let pts: Vec<SweepPoint> = points
        .iter()
        .zip(reports)
        .zip(overlay)
        .zip(&ages)
        .map(|(((p, r), rec), ages)| {
            let s = r.metric("arrival_spread");
            let rv = r.metric("rendezvous_time");
            SweepPoint {
                params: &p.params,
                rate: r.success_rate(),
                ci: r.success_ci95(),
                spread: [s.p05, s.p50, s.p95],
                rendezvous: [rv.p05, rv.p50, rv.p95],
                ecdf: [&r.ecdf[0], &r.ecdf[1]],
                ages,
                trace: rec.as_ref().map(|rec| (&p.scenario, rec)),
            }
        })
        .collect();
    plot::sweep_figures(dir, name, x_path, &pts)?;
    Ok(())
}

/// The trace CSVs of one run: samples, rounds, t_f changes.
fn write_traces(dir: &Path, prefix: &str, rec: &Recorder) -> io::Result<()> {
    let f = |v: f64| num(Some(v));
    write_csv(
        &dir.join(format!("{prefix}.csv")),
        &["t", "agent", "axis", "p", "v", "a", "u", "tf"],
        rec.samples.iter().map(|s| {
            vec![
                f(s.t),
                s.agent.to_string(),
                s.axis.to_string(),
                f(s.p),
                f(s.v),
                f(s.a),
                f(s.u),
                f(s.tf),
            ]
        }),
    )?;
    write_csv(
        &dir.join(format!("{prefix}-rounds.csv")),
        &["round", "t", "agent", "eta", "tf"],
        rec.rounds.iter().map(|r| {
            vec![
                r.round.to_string(),
                f(r.t),
                r.agent.to_string(),
                num(r.eta),
                f(r.tf),
            ]
        }),
    )?;
    let node = |n: NodeId| match n.node() {
        Node::Agent(i) => i.to_string(),
        Node::Infra(0) => "unit".to_string(),
        Node::Infra(k) => format!("infra{k}"),
    };
    write_csv(
        &dir.join(format!("{prefix}-messages.csv")),
        &[
            "t", "from", "to", "origin", "round", "sent", "age", "late", "hops",
        ],
        rec.messages.iter().map(|m| {
            vec![
                f(m.t),
                node(m.from),
                node(m.to),
                node(m.origin),
                m.round.to_string(),
                f(m.sent),
                f(m.t - m.sent),
                m.late.to_string(),
                m.hops.to_string(),
            ]
        }),
    )?;
    write_csv(
        &dir.join(format!("{prefix}-tf.csv")),
        &["t", "agent", "old_tf", "new_tf", "clamped"],
        rec.changes.iter().map(|c| {
            vec![
                f(c.t),
                c.agent.to_string(),
                f(c.old),
                f(c.new),
                c.clamped.to_string(),
            ]
        }),
    )
}

/// Per-agent results of a traced run (metrics.md's per-agent metrics).
fn write_agents(dir: &Path, prefix: &str, t: &Trace) -> io::Result<()> {
    let f = |v: f64| num(Some(v));
    let miss = &t.miss;
    write_csv(
        &dir.join(format!("{prefix}-agents.csv")),
        &[
            "agent",
            "arrived",
            "arrival_time",
            "miss",
            "terminal_error",
            "terminal_speed_error",
            "energy",
            "peak_input",
            "tf_updates",
            "clamped_updates",
        ],
        t.agents.iter().enumerate().map(|(i, a)| {
            let at_arrival = |v: f64| if a.arrived { f(v) } else { String::new() };
            vec![
                i.to_string(),
                a.arrived.to_string(),
                at_arrival(a.arrival_time),
                f(miss.get(i).copied().unwrap_or(0.0)),
                at_arrival(a.terminal_error),
                at_arrival(a.terminal_speed_error),
                f(a.spend.energy),
                f(a.spend.peak),
                a.tf_updates.to_string(),
                a.clamped.to_string(),
            ]
        }),
    )
}
