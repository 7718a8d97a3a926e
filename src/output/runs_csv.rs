//! `runs.csv` and `metrics.csv`: one row per run, streamed through temp
//! files that appear only when the batch finishes; and the reader `merge`
//! uses to load shards' metrics.csv back.

use super::{Context, Exporter, Finished, num_into, tmp_path};
use crate::protocol::metrics::{RUNS_CSV_METRICS, RunMetrics};
use std::fs::{self, File};
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};

/// The fixed columns before the metrics.
pub const KEY_COLUMNS: [&str; 4] = ["point", "run", "seed", "success"];

struct Open {
    runs: csv::Writer<BufWriter<File>>,
    metrics: csv::Writer<BufWriter<File>>,
    paths: [(PathBuf, PathBuf); 2],
    seed: u64,
    /// Per point, the swept values (runs.csv's last columns).
    params: Vec<Vec<String>>,
    /// The key and metric cells of the current row, reused across rows.
    cells: Vec<String>,
}

/// A swept value as a CSV cell: strings (and labels) as they are, other
/// JSON values in their JSON form.
pub fn param_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The runs/metrics exporter.
#[derive(Default)]
pub struct RunsCsv {
    open: Option<Open>,
}

impl Exporter for RunsCsv {
    fn owns(&self) -> &'static [&'static str] {
        &["runs.csv", "metrics.csv"]
    }

    fn begin(&mut self, ctx: &Context) -> io::Result<()> {
        let runs_path = ctx.dir.join("runs.csv");
        let metrics_path = ctx.dir.join("metrics.csv");
        let open = |p: &Path| -> io::Result<csv::Writer<BufWriter<File>>> {
            Ok(csv::Writer::from_writer(BufWriter::new(File::create(
                tmp_path(p),
            )?)))
        };
        let mut runs = open(&runs_path)?;
        let mut metrics = open(&metrics_path)?;
        let mut head: Vec<&str> = KEY_COLUMNS.to_vec();
        head.extend(&RunMetrics::NAMES[..RUNS_CSV_METRICS]);
        if let Some(p) = ctx.points.first() {
            head.extend(p.params.iter().map(|(path, _)| path.as_str()));
        }
        runs.write_record(&head)?;
        let mut head: Vec<&str> = KEY_COLUMNS.to_vec();
        head.extend(RunMetrics::NAMES);
        metrics.write_record(&head)?;
        self.open = Some(Open {
            runs,
            metrics,
            paths: [
                (tmp_path(&runs_path), runs_path),
                (tmp_path(&metrics_path), metrics_path),
            ],
            seed: ctx.batch.seed,
            params: ctx
                .points
                .iter()
                .map(|p| p.params.iter().map(|(_, v)| param_cell(v)).collect())
                .collect(),
            cells: vec![String::new(); KEY_COLUMNS.len() + RunMetrics::NAMES.len()],
        });
        Ok(())
    }

    fn run(&mut self, point: usize, run: u64, m: &RunMetrics) -> io::Result<()> {
        let Some(o) = &mut self.open else {
            return Ok(());
        };
        let c = &mut o.cells;
        let mut digits = itoa::Buffer::new();
        for (cell, key) in c.iter_mut().zip([point as u64, run, o.seed]) {
            cell.clear();
            cell.push_str(digits.format(key));
        }
        c[3].clear();
        c[3].push_str(if m.success { "true" } else { "false" });
        for (cell, v) in c[KEY_COLUMNS.len()..].iter_mut().zip(m.values()) {
            num_into(cell, v);
        }
        o.metrics.write_record(c.iter())?;
        let params = o.params.get(point).into_iter().flatten();
        o.runs.write_record(
            c[..KEY_COLUMNS.len() + RUNS_CSV_METRICS]
                .iter()
                .chain(params),
        )?;
        Ok(())
    }

    fn finish(&mut self, _ctx: &Context, _done: &Finished) -> io::Result<()> {
        let Some(mut o) = self.open.take() else {
            return Ok(());
        };
        o.runs.flush()?;
        o.metrics.flush()?;
        drop(o.runs);
        drop(o.metrics);
        for (tmp, fin) in &o.paths {
            File::open(tmp)?.sync_all()?;
            fs::rename(tmp, fin)?;
        }
        Ok(())
    }
}

/// One row of metrics.csv read back.
pub type Row = (usize, u64, RunMetrics);

/// Reads a metrics.csv; errors name the file and the row.
pub fn read_metrics(path: &Path, rows: &mut Vec<Row>) -> Result<(), String> {
    let shown = path.display().to_string();
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("{shown}: at `.`: {e}"))?;
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| format!("{shown}: at `row {}`: {e}", line + 1))?;
        let bad = |what: &str| format!("{shown}: at `row {}`: bad {what}", line + 1);
        if rec.len() != KEY_COLUMNS.len() + RunMetrics::NAMES.len() {
            return Err(bad("column count"));
        }
        let point: usize = rec[0].parse().map_err(|_| bad("point"))?;
        let run: u64 = rec[1].parse().map_err(|_| bad("run"))?;
        let success = match &rec[3] {
            "true" => true,
            "false" => false,
            _ => return Err(bad("success")),
        };
        let m = RunMetrics::from_cells(success, rec.iter().skip(KEY_COLUMNS.len())).map_err(bad)?;
        rows.push((point, run, m));
    }
    Ok(())
}
