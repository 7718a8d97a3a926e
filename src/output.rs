//! Output files (SPEC §10), all written atomically (temp file + rename):
//! `summary.json`, `summary.csv`, `runs.csv` and `metrics.csv` (streamed),
//! `experiment.json` (the composed document, for provenance and `merge`),
//! `traces/` and `plots/`.

use crate::batch::{BatchResult, PointAgg};
use crate::experiment::Point;
use crate::metrics::{METRICS, RunMetrics};
use crate::stats::{Summary, summarize, wilson};
use serde_json::{Map, Value, json};
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The runs.csv columns after point, run, seed, success.
pub const RUNS_CSV_METRICS: usize = 11;

/// Files and folders this tool writes into an output folder.
pub const OWNED: [&str; 8] = [
    "summary.json",
    "summary.csv",
    "runs.csv",
    "metrics.csv",
    "experiment.json",
    "traces",
    "plots",
    "summary.txt",
];

/// Number formatting: the shortest digits that round-trip, positional for
/// 1e-5 ≤ |x| < 1e15 (integers without a fraction), scientific outside;
/// undefined or non-finite → empty.
pub fn num(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => {
            if x == x.trunc() && x.abs() < 1e15 {
                format!("{}", x as i64)
            } else if x.abs() >= 1e-5 && x.abs() < 1e15 {
                format!("{x}")
            } else {
                format!("{x:e}")
            }
        }
        _ => String::new(),
    }
}

/// Writes `bytes` to `path` through a temp file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = tmp_path(path);
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes a small CSV file atomically from a header and rows.
pub fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for row in rows {
        w.write_record(&row)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| io::Error::other(e.to_string()))?;
    write_atomic(path, &bytes)
}

/// Prepares an output folder: creates it, or refuses an existing non-empty
/// one unless `force`, in which case this tool's own outputs are removed
/// first (nothing else in the folder is touched).
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), String> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(format!("{}: exists and is not a folder", dir.display()));
        }
        let non_empty = fs::read_dir(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .next()
            .is_some();
        if non_empty && !force {
            return Err(format!(
                "{}: output folder exists and is not empty; pass --force to replace its results or choose another --out",
                dir.display()
            ));
        }
        for name in OWNED {
            let p = dir.join(name);
            if p.is_dir() {
                fs::remove_dir_all(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            } else if p.exists() {
                fs::remove_file(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            }
        }
    }
    fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))
}

/// Streams runs.csv and metrics.csv; files appear only on [`RunsWriter::finish`].
pub struct RunsWriter {
    runs: csv::Writer<BufWriter<File>>,
    metrics: csv::Writer<BufWriter<File>>,
    paths: [(PathBuf, PathBuf); 2],
}

impl RunsWriter {
    /// Opens temp files in `dir`.
    pub fn new(dir: &Path) -> io::Result<RunsWriter> {
        let runs_path = dir.join("runs.csv");
        let metrics_path = dir.join("metrics.csv");
        let open = |p: &Path| -> io::Result<csv::Writer<BufWriter<File>>> {
            Ok(csv::Writer::from_writer(BufWriter::new(File::create(
                tmp_path(p),
            )?)))
        };
        let mut runs = open(&runs_path)?;
        let mut metrics = open(&metrics_path)?;
        let mut head: Vec<&str> = vec!["point", "run", "seed", "success"];
        head.extend(&METRICS[..RUNS_CSV_METRICS]);
        runs.write_record(&head)?;
        let mut head: Vec<&str> = vec!["point", "run", "seed", "success"];
        head.extend(&METRICS);
        metrics.write_record(&head)?;
        Ok(RunsWriter {
            runs,
            metrics,
            paths: [
                (tmp_path(&runs_path), runs_path),
                (tmp_path(&metrics_path), metrics_path),
            ],
        })
    }

    /// Writes one run's rows.
    pub fn write(&mut self, point: usize, run: u64, seed: u64, m: &RunMetrics) -> io::Result<()> {
        let mut row = vec![
            point.to_string(),
            run.to_string(),
            seed.to_string(),
            m.success.to_string(),
        ];
        row.extend(m.values.iter().map(|v| num(*v)));
        self.metrics.write_record(&row)?;
        row.truncate(4 + RUNS_CSV_METRICS);
        self.runs.write_record(&row)?;
        Ok(())
    }

    /// Flushes and renames into place.
    pub fn finish(mut self) -> io::Result<()> {
        self.runs.flush()?;
        self.metrics.flush()?;
        drop(self.runs);
        drop(self.metrics);
        for (tmp, fin) in &self.paths {
            File::open(tmp)?.sync_all()?;
            fs::rename(tmp, fin)?;
        }
        Ok(())
    }
}

fn summary_json(s: &Summary) -> Value {
    json!({
        "n": s.n, "mean": s.mean, "std": s.std, "min": s.min,
        "p05": s.p05, "p50": s.p50, "p95": s.p95, "max": s.max,
    })
}

/// Aggregates of one point, computed once for every output.
pub struct PointReport {
    /// Swept parameters.
    pub params: Vec<(String, Value)>,
    /// Runs.
    pub runs: u64,
    /// Successes.
    pub successes: u64,
    /// Per metric, in [`METRICS`] order.
    pub metrics: Vec<Summary>,
}

impl PointReport {
    /// From a point's accumulation.
    pub fn new(point: &Point, agg: &PointAgg) -> PointReport {
        PointReport {
            params: point.params.clone(),
            runs: agg.runs,
            successes: agg.successes,
            metrics: agg
                .values
                .iter()
                .map(|v| summarize(&mut v.clone()))
                .collect(),
        }
    }

    /// Success rate (0 when no runs).
    pub fn success_rate(&self) -> f64 {
        if self.runs == 0 {
            0.0
        } else {
            self.successes as f64 / self.runs as f64
        }
    }

    /// A metric's summary by name.
    pub fn metric(&self, name: &str) -> Summary {
        METRICS
            .iter()
            .position(|m| *m == name)
            .map(|i| self.metrics[i])
            .unwrap_or_default()
    }
}

/// The summary.json document.
pub fn summary_document(
    name: &str,
    seed: u64,
    runs: u64,
    reports: &[PointReport],
    batch: &BatchResult,
) -> Value {
    let points: Vec<Value> = reports
        .iter()
        .map(|r| {
            let params: Map<String, Value> = r.params.iter().cloned().collect();
            let metrics: Map<String, Value> = METRICS
                .iter()
                .zip(&r.metrics)
                .map(|(n, s)| (n.to_string(), summary_json(s)))
                .collect();
            json!({
                "params": params,
                "runs": r.runs,
                "success_rate": r.success_rate(),
                "success_ci95": wilson(r.successes, r.runs),
                "metrics": metrics,
            })
        })
        .collect();
    let total_runs: u64 = reports.iter().map(|r| r.runs).sum();
    let wall = batch.wall_s.max(1e-9);
    json!({
        "experiment": name,
        "seed": seed,
        "runs": runs,
        "complete": batch.complete,
        "rng": crate::rng::DERIVATION,
        "points": points,
        "perf": {
            "events": batch.events,
            "wall_s": batch.wall_s,
            "events_per_s": batch.events as f64 / wall,
            "runs_per_s": total_runs as f64 / wall,
            "threads": batch.threads,
        },
    })
}

/// The summary.csv text.
pub fn summary_csv(reports: &[PointReport]) -> io::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["point".into()];
    if let Some(r) = reports.first() {
        head.extend(r.params.iter().map(|(p, _)| p.clone()));
    }
    head.extend(["runs", "success_rate", "success_ci95_lo", "success_ci95_hi"].map(String::from));
    head.extend(METRICS.iter().map(|m| format!("{m}_mean")));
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

/// `leaf=value` for tables and figure labels, numbers to 4 decimals at most.
pub fn param_label(path: &str, v: &Value) -> String {
    let leaf = path.rsplit('.').next().unwrap_or(path);
    match v.as_f64() {
        Some(x) if !v.is_u64() && !v.is_i64() => {
            let s = format!("{x:.4}");
            format!("{leaf}={}", s.trim_end_matches('0').trim_end_matches('.'))
        }
        _ => format!("{leaf}={v}"),
    }
}

fn short(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(x) if x != 0.0 && (x.abs() >= 1e5 || x.abs() < 1e-3) => format!("{x:.2e}"),
        Some(x) => format!("{x:.4}"),
    }
}

/// The human-readable summary table.
pub fn table(name: &str, reports: &[PointReport], batch: &BatchResult) -> String {
    let total: u64 = reports.iter().map(|r| r.runs).sum();
    let wall = batch.wall_s.max(1e-9);
    let mut s = format!(
        "{name}: {total} runs over {} point(s) on {} thread(s) in {:.3} s ({:.0} runs/s, {:.3e} events/s){}\n",
        reports.len(),
        batch.threads,
        batch.wall_s,
        total as f64 / wall,
        batch.events as f64 / wall,
        if batch.complete {
            ""
        } else {
            " — INTERRUPTED, partial results"
        }
    );
    s += &format!(
        "{:<5} {:<28} {:>6} {:>9} {:>17} {:>10} {:>10} {:>10} {:>10} {:>8}\n",
        "point",
        "params",
        "runs",
        "success",
        "95% CI",
        "t_rv p50",
        "spread p95",
        "miss p95",
        "energy p50",
        "tf upd"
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
        let [lo, hi] = wilson(r.successes, r.runs);
        s += &format!(
            "{:<5} {:<28} {:>6} {:>9.4} {:>17} {:>10} {:>10} {:>10} {:>10} {:>8}\n",
            i,
            params,
            r.runs,
            r.success_rate(),
            format!("[{lo:.3}, {hi:.3}]"),
            short(r.metric("rendezvous_time").p50),
            short(r.metric("arrival_spread").p95),
            short(r.metric("max_miss").p95),
            short(r.metric("energy_total").p50),
            short(r.metric("tf_updates").mean),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn numbers_round_trip_in_their_shortest_form() {
        for x in [
            0.1,
            1.2,
            5.0,
            -3.0,
            6.071532165918825e-18,
            1e300,
            123456.789,
            2.5e-5,
            -0.0,
            1e15,
            7e-310,
        ] {
            let s = num(Some(x));
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
        }
        assert_eq!(num(Some(1.2)), "1.2");
        assert_eq!(num(Some(5.0)), "5");
        assert_eq!(num(Some(6.071532165918825e-18)), "6.071532165918825e-18");
        assert_eq!(num(Some(f64::NAN)), "");
        assert_eq!(num(None), "");
    }
}
