//! The readable summary table `run` and `merge` print.

use super::{PointReport, param_label};
use crate::batch::BatchResult;

fn short(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(x) if x != 0.0 && (x.abs() >= 1e5 || x.abs() < 1e-3) => format!("{x:.2e}"),
        Some(x) => format!("{x:.4}"),
    }
}

/// The human-readable summary table: times in s, the miss in length units
/// L, energy in input²·s; `tf upd/run` is the mean over runs of the
/// per-run total of t_f changes over agents; `late p95|max` the 95th
/// percentile and the largest `lateness`, the last arrival's delay past tf0
/// (docs/reference/metrics.md).
pub fn table(name: &str, reports: &[PointReport], batch: &BatchResult) -> String {
    let total: u64 = reports.iter().map(|r| r.runs).sum();
    let wall = batch.wall_s.max(1e-9);
    let mut s = format!(
        "{name}: {total} runs over {} point(s) on {} thread(s) in {:.3} s ({} runs/s, {:.3e} events/s){}\n",
        reports.len(),
        batch.threads,
        batch.wall_s,
        // Whole runs a second, or two decimals when a run takes seconds.
        match total as f64 / wall {
            r if r >= 10.0 => format!("{r:.0}"),
            r => format!("{r:.2}"),
        },
        batch.events as f64 / wall,
        if batch.complete {
            ""
        } else {
            " — INTERRUPTED, partial results"
        }
    );
    s += &format!(
        "{:<5} {:<28} {:>6} {:>9} {:>17} {:>12} {:>14} {:>12} {:>10} {:>10} {:>17}\n",
        "point",
        "params",
        "runs",
        "success",
        "95% CI",
        "t_rv p50 (s)",
        "spread p95 (s)",
        "miss p95 (L)",
        "energy p50",
        "tf upd/run",
        "late p95|max (s)"
    );
    for (i, r) in reports.iter().enumerate() {
        let params = if r.params.is_empty() {
            "-".to_string()
        } else {
            r.params
                .iter()
                .map(|(p, v)| param_label(p, v))
                .collect::<Vec<_>>()
                .join(",")
        };
        let ci = match r.success_ci95() {
            Some([lo, hi]) => format!("[{lo:.3}, {hi:.3}]"),
            None => "-".into(),
        };
        s += &format!(
            "{:<5} {:<28} {:>6} {:>9} {:>17} {:>12} {:>14} {:>12} {:>10} {:>10} {:>17}\n",
            i,
            params,
            r.runs,
            r.success_rate().map_or("-".into(), |v| format!("{v:.4}")),
            ci,
            short(r.metric("rendezvous_time").p50),
            short(r.metric("arrival_spread").p95),
            short(r.metric("max_miss").p95),
            short(r.metric("energy_total").p50),
            short(r.metric("tf_updates").mean),
            format!(
                "{}|{}",
                short(r.metric("lateness").p95),
                short(r.metric("lateness").max)
            ),
        );
    }
    s
}
