//! `summary.json` (the README's "Outputs"), as typed structs that serialise to the
//! documented shape and deserialise back (`merge` reads shards' summaries).

use super::{Context, Exporter, Finished, PointReport, write_atomic};
use crate::batch::BatchResult;
use crate::experiment::Batch;
use crate::protocol::metrics::RunMetrics;
use crate::stats::Summary;
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::io;
use std::path::Path;

/// One sweep point's aggregates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// Swept path → value.
    pub params: IndexMap<String, Value>,
    /// Runs.
    pub runs: u64,
    /// Successes / runs; null for a point with no runs.
    pub success_rate: Option<f64>,
    /// Wilson 95 % interval of the success rate; null with no runs.
    pub success_ci95: Option<[f64; 2]>,
    /// Per metric, in output order.
    pub metrics: IndexMap<String, Summary>,
    /// With `runs.until`: `"until"` when the precision was reached before
    /// the most runs, `"max"` when the point ran them all (absent without
    /// a stopping rule, and for a point an interrupt cut short).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<String>,
}

/// Throughput of the invocation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Perf {
    /// Queue pops over all runs.
    pub events: u64,
    /// Wall time (s).
    pub wall_s: f64,
    /// events / wall_s.
    pub events_per_s: f64,
    /// runs / wall_s.
    pub runs_per_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// The tool that wrote the outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    /// `rendezvous`.
    pub name: String,
    /// The crate version.
    pub version: String,
}

impl Default for Tool {
    fn default() -> Self {
        Tool {
            name: env!("CARGO_PKG_NAME").into(),
            version: env!("CARGO_PKG_VERSION").into(),
        }
    }
}

/// The whole summary.json document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryDoc {
    /// Experiment name.
    pub experiment: String,
    /// Experiment seed.
    pub seed: u64,
    /// Runs per point (with `runs.until`, the most).
    pub runs: u64,
    /// The stopping rule, as validated (absent for a fixed count).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until: Option<Value>,
    /// False when interrupted.
    pub complete: bool,
    /// The RNG stream derivation (protocol.md "Randomness").
    pub rng: String,
    /// The tool and its version.
    pub tool: Tool,
    /// The command line (argument list) that made the outputs.
    pub command: Vec<String>,
    /// One entry per sweep point.
    pub points: Vec<PointSummary>,
    /// Throughput.
    pub perf: Perf,
}

impl SummaryDoc {
    /// The summary of a finished batch.
    pub fn new(
        batch: &Batch,
        reports: &[PointReport],
        result: &BatchResult,
        command: &[String],
    ) -> SummaryDoc {
        let points = reports
            .iter()
            .zip(&result.points)
            .map(|(r, agg)| PointSummary {
                params: r.params.iter().cloned().collect(),
                runs: r.runs,
                success_rate: r.success_rate(),
                success_ci95: r.success_ci95(),
                metrics: RunMetrics::NAMES
                    .iter()
                    .zip(&r.metrics)
                    .map(|(n, s)| (n.to_string(), *s))
                    .collect(),
                stopped_by: batch.stop.as_ref().and_then(|_| {
                    if agg.stopped {
                        Some("until".into())
                    } else if r.runs >= batch.runs {
                        Some("max".into())
                    } else {
                        None
                    }
                }),
            })
            .collect();
        let total_runs: u64 = reports.iter().map(|r| r.runs).sum();
        let wall = result.wall_s.max(1e-9);
        SummaryDoc {
            experiment: batch.name.clone(),
            seed: batch.seed,
            runs: batch.runs,
            until: batch.stop.as_ref().map(|s| s.describe()),
            complete: result.complete,
            rng: crate::rng::DERIVATION.into(),
            tool: Tool::default(),
            command: command.to_vec(),
            points,
            perf: Perf {
                events: result.events,
                wall_s: result.wall_s,
                events_per_s: result.events as f64 / wall,
                runs_per_s: total_runs as f64 / wall,
                threads: result.threads,
            },
        }
    }

    /// Reads a summary.json.
    pub fn read(path: &Path) -> Result<SummaryDoc, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: at `.`: cannot read: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: at `.`: {e}", path.display()))
    }
}

/// The summary.json exporter.
pub struct SummaryJson;

impl Exporter for SummaryJson {
    fn owns(&self) -> &'static [&'static str] {
        &["summary.json"]
    }
    fn finish(&mut self, ctx: &Context, done: &Finished) -> io::Result<()> {
        let doc = SummaryDoc::new(ctx.batch, done.reports, done.result, ctx.command);
        let text = serde_json::to_string_pretty(&doc).map_err(io::Error::other)?;
        write_atomic(&ctx.dir.join("summary.json"), text.as_bytes())
    }
}
