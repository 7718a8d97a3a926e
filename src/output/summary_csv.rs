//! `summary.csv`: one row per point: params, runs, success rate and its
//! Wilson interval, each metric's mean, p05, p50 and p95, and `complete`.

use super::runs_csv::param_cell;
use super::{Context, Exporter, Finished, PointReport, num, write_atomic};
use crate::metrics::RunMetrics;
use crate::stats::wilson;
use std::io;

/// The summary.csv text.
pub fn summary_csv(reports: &[PointReport], complete: bool) -> io::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["point".into()];
    if let Some(r) = reports.first() {
        head.extend(r.params.iter().map(|(p, _)| p.clone()));
    }
    head.extend(["runs", "success_rate", "success_ci95_lo", "success_ci95_hi"].map(String::from));
    for m in RunMetrics::NAMES {
        head.extend(["mean", "p05", "p50", "p95"].map(|s| format!("{m}_{s}")));
    }
    head.push("complete".into());
    w.write_record(&head)?;
    for (i, r) in reports.iter().enumerate() {
        let mut row = vec![i.to_string()];
        row.extend(r.params.iter().map(|(_, v)| param_cell(v)));
        let [lo, hi] = wilson(r.successes, r.runs);
        row.push(r.runs.to_string());
        row.push(num(Some(r.success_rate())));
        row.push(num(Some(lo)));
        row.push(num(Some(hi)));
        for s in &r.metrics {
            row.extend([s.mean, s.p05, s.p50, s.p95].map(num));
        }
        row.push(complete.to_string());
        w.write_record(&row)?;
    }
    w.into_inner().map_err(|e| io::Error::other(e.to_string()))
}

/// The summary.csv exporter.
pub struct SummaryCsv;

impl Exporter for SummaryCsv {
    fn owns(&self) -> &'static [&'static str] {
        &["summary.csv"]
    }
    fn finish(&mut self, ctx: &Context, done: &Finished) -> io::Result<()> {
        let text = summary_csv(done.reports, done.result.complete)?;
        write_atomic(&ctx.dir.join("summary.csv"), &text)
    }
}
