//! `summary.csv`: one row per point (params, success rate and interval,
//! each metric's mean).

use super::{Context, Exporter, Finished, PointReport, num, write_atomic};
use crate::metrics::RunMetrics;
use crate::stats::wilson;
use serde_json::Value;
use std::io;

/// The summary.csv text.
pub fn summary_csv(reports: &[PointReport]) -> io::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["point".into()];
    if let Some(r) = reports.first() {
        head.extend(r.params.iter().map(|(p, _)| p.clone()));
    }
    head.extend(["runs", "success_rate", "success_ci95_lo", "success_ci95_hi"].map(String::from));
    head.extend(RunMetrics::NAMES.iter().map(|m| format!("{m}_mean")));
    w.write_record(&head)?;
    for (i, r) in reports.iter().enumerate() {
        let mut row = vec![i.to_string()];
        row.extend(r.params.iter().map(|(_, v)| match v {
            Value::String(s) => s.clone(),
            other => other.to_string(),
        }));
        let [lo, hi] = wilson(r.successes, r.runs);
        row.push(r.runs.to_string());
        row.push(num(Some(r.success_rate())));
        row.push(num(Some(lo)));
        row.push(num(Some(hi)));
        row.extend(r.metrics.iter().map(|s| num(s.mean)));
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
        write_atomic(&ctx.dir.join("summary.csv"), &summary_csv(done.reports)?)
    }
}
