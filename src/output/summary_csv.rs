//! `summary.csv`: one row per point: params, runs, success rate and its
//! Wilson interval, each metric's mean, std, p05, p50 and p95, and
//! `complete`; columns empty at every point are left out.

use super::runs_csv::param_cell;
use super::{Context, Exporter, Finished, PointReport, num, write_atomic};
use crate::protocol::metrics::RunMetrics;
use std::io;

/// The summary.csv text. A column empty at every point (a metric whose
/// feature is off, a std from fewer than two values) is left out, the
/// others keep their order.
pub fn summary_csv(reports: &[PointReport], complete: bool) -> io::Result<Vec<u8>> {
    let mut head: Vec<String> = vec!["point".into()];
    if let Some(r) = reports.first() {
        head.extend(r.params.iter().map(|(p, _)| p.clone()));
    }
    head.extend(["runs", "success_rate", "success_ci95_lo", "success_ci95_hi"].map(String::from));
    for m in RunMetrics::NAMES {
        head.extend(["mean", "std", "p05", "p50", "p95"].map(|s| format!("{m}_{s}")));
    }
    head.push("complete".into());
    let rows: Vec<Vec<String>> = reports
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut row = vec![i.to_string()];
            row.extend(r.params.iter().map(|(_, v)| param_cell(v)));
            let ci = r.success_ci95();
            row.push(r.runs.to_string());
            row.push(num(r.success_rate()));
            row.push(num(ci.map(|c| c[0])));
            row.push(num(ci.map(|c| c[1])));
            for s in &r.metrics {
                row.extend([s.mean, s.std, s.p05, s.p50, s.p95].map(num));
            }
            row.push(complete.to_string());
            row
        })
        .collect();
    let keep: Vec<bool> = (0..head.len())
        .map(|c| rows.iter().any(|row| !row[c].is_empty()))
        .collect();
    let kept = |cells: &[String]| -> Vec<String> {
        cells
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(c, _)| c.clone())
            .collect()
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(kept(&head))?;
    for row in &rows {
        w.write_record(kept(row))?;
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
