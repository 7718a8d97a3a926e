//! `rendezvous merge`: combines shard folders into what an unsharded run
//! writes (perf aside: events summed, wall time the slowest shard's).

use super::run::write_merged;
use super::{CLI, Usage};
use crate::batch::{self, PointAgg};
use crate::experiment::Document;
use crate::output::runs_csv::{Row, read_metrics};
use crate::output::summary_json::SummaryDoc;
use crate::output::{self};
use anyhow::Result;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The first JSON path at which `a` and `b` differ (`None`: equal).
fn first_difference(a: &Value, b: &Value, path: &str) -> Option<String> {
    let here = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(v, w, &here(k)) {
                            return Some(d);
                        }
                    }
                    None => return Some(here(k)),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).map(|k| here(k))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(v, w, &here(&i.to_string()))),
        _ if a == b => None,
        _ => Some(if path.is_empty() {
            ".".into()
        } else {
            path.into()
        }),
    }
}

/// Copies a shard's per-run traces and figures (`traces/*`, `plots/point*`)
/// into the merged folder; sweep figures are drawn anew from the merge.
fn carry_traces(shard: &Path, out: &Path) -> Result<()> {
    for sub in ["traces", "plots"] {
        let Ok(entries) = std::fs::read_dir(shard.join(sub)) else {
            continue;
        };
        let mut names: Vec<_> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.file_name())
            .filter(|n| n.to_string_lossy().starts_with("point"))
            .collect();
        names.sort();
        if names.is_empty() {
            continue;
        }
        std::fs::create_dir_all(out.join(sub))?;
        for name in names {
            let bytes = std::fs::read(shard.join(sub).join(&name))?;
            output::write_atomic(&out.join(sub).join(&name), &bytes)?;
        }
    }
    Ok(())
}

pub(crate) fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<ExitCode> {
    let mut document: Option<Value> = None;
    let mut shards_seen = Vec::new();
    let mut rows: Vec<Row> = Vec::new();
    let mut events = 0u64;
    let mut wall: f64 = 0.0;
    let mut threads = 1usize;
    for d in dirs {
        let shown = d.join("experiment.json").display().to_string();
        let text = std::fs::read_to_string(d.join("experiment.json")).map_err(|e| {
            Usage(format!(
                "{shown}: at `.`: cannot read (is {} a run output folder?): {e}",
                d.display()
            ))
        })?;
        let rec: Value =
            serde_json::from_str(&text).map_err(|e| Usage(format!("{shown}: at `.`: {e}")))?;
        let doc = rec
            .get("document")
            .cloned()
            .ok_or_else(|| Usage(format!("{shown}: at `document`: missing")))?;
        match &document {
            None => document = Some(doc),
            Some(d0) => {
                if let Some(at) = first_difference(d0, &doc, "") {
                    return Err(Usage(format!(
                        "{shown}: at `document.{at}`: differs from the first shard's experiment; only shards of one experiment (same seed, runs, patches) merge"
                    ))
                    .into());
                }
            }
        }
        shards_seen.push(rec.get("shard").cloned().unwrap_or(Value::Null));
        let summary_path = d.join("summary.json");
        let summary = SummaryDoc::read(&summary_path).map_err(Usage)?;
        if !summary.complete {
            return Err(Usage(format!(
                "{}: at `complete`: this shard was interrupted; rerun it before merging",
                summary_path.display()
            ))
            .into());
        }
        events += summary.perf.events;
        wall = wall.max(summary.perf.wall_s);
        threads = threads.max(summary.perf.threads);
        read_metrics(&d.join("metrics.csv"), &mut rows).map_err(Usage)?;
    }
    let Some(document) = document else {
        return Err(Usage(format!("{CLI}: merge: no folders given")).into());
    };
    let doc = Document::from_value(document.clone(), "experiment.json (merged)", Path::new("."))?;
    let batch = doc.batch()?;
    if batch.stop.is_some() {
        return Err(Usage(format!(
            "{CLI}: merge: `runs.until` batches are never sharded (each point stops from all of its runs): there is nothing to merge"
        ))
        .into());
    }
    let points = doc.points()?;
    rows.sort_by_key(|(p, r, _)| (*p, *r));
    // Every (point, run) exactly once.
    let expect: Vec<(usize, u64)> = (0..points.len())
        .flat_map(|pi| (0..batch.runs).map(move |r| (pi, r)))
        .collect();
    let got: Vec<(usize, u64)> = rows.iter().map(|(p, r, _)| (*p, *r)).collect();
    if got != expect {
        let missing = expect
            .iter()
            .filter(|k| got.binary_search(k).is_err())
            .count();
        return Err(Usage(format!(
            "{CLI}: merge: the shards do not cover every run exactly once ({} rows, {} expected, {missing} missing); shards seen: {}",
            got.len(),
            expect.len(),
            Value::Array(shards_seen)
        ))
        .into());
    }
    output::prepare_dir(out, force, "--force").map_err(Usage)?;
    let mut aggs: Vec<PointAgg> = points.iter().map(|_| PointAgg::new()).collect();
    for (p, _, m) in &rows {
        aggs[*p].add(m);
    }
    let result = batch::BatchResult {
        points: aggs,
        events,
        wall_s: wall,
        threads,
        complete: true,
    };
    write_merged(out, document, &batch, &points, &rows, result)?;
    for d in dirs {
        carry_traces(d, out)?;
    }
    super::print_out(&format!(
        "merged {} shard folder(s) into {}",
        dirs.len(),
        out.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::first_difference;
    use serde_json::json;

    #[test]
    fn a_document_mismatch_names_the_differing_field() {
        let a = json!({"seed": 1, "network": {"delay": {"mu": 0.1}}, "agents": [1, 2]});
        let b = json!({"seed": 1, "network": {"delay": {"mu": 0.3}}, "agents": [1, 2]});
        assert_eq!(
            first_difference(&a, &b, "").as_deref(),
            Some("network.delay.mu")
        );
        assert_eq!(first_difference(&a, &a, ""), None);
        let c = json!({"seed": 1, "network": {"delay": {"mu": 0.1}}, "agents": [1, 2], "runs": 3});
        assert_eq!(first_difference(&a, &c, "").as_deref(), Some("runs"));
    }
}
