//! The `rendezvous` command line (SPEC §10). `main.rs` only calls [`main`].
//!
//! Exit status: 0 success; 2 invalid input (one message naming the file and
//! JSON path; nothing written); 130 interrupted (partial, complete
//! outputs); 1 any other failure.

use crate::batch::{self, Options, Shard};
use crate::experiment::{Document, InputError, Point, parse_value};
use crate::output::{self, PointReport, RunsWriter, write_atomic};
use crate::plot;
use crate::sim::Runner;
use crate::trace::Recorder;
use clap::{Parser, Subcommand};
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Discrete-event network-and-control co-simulator for multi-agent rendezvous.
#[derive(Parser, Debug)]
#[command(name = "rendezvous", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run an experiment (Monte Carlo runs of every sweep point).
    Run {
        /// Experiment file (JSON).
        experiment: PathBuf,
        /// Output folder [default: results/<experiment name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Runs per point (overrides the file's `runs`).
        #[arg(long)]
        runs: Option<u64>,
        /// Experiment seed (overrides the file's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads [default: all cores].
        #[arg(long)]
        threads: Option<usize>,
        /// Patch the experiment at a dotted JSON path before validation
        /// (repeatable), e.g. --set network.delay.sigma=0.45.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Write traces and plots for the first K runs of each point.
        #[arg(long, value_name = "K", default_value_t = 0)]
        trace: u64,
        /// Run only the I-th of M slices of the run indices (for clusters).
        #[arg(long, value_name = "I/M")]
        shard: Option<String>,
        /// Replace this tool's outputs in an existing output folder.
        #[arg(long)]
        force: bool,
    },
    /// Check an experiment file (and --set patches) without running.
    Validate {
        /// Experiment file (JSON).
        experiment: PathBuf,
        /// Patches, as for `run`.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
    },
    /// Replay the fusion of recorded ETAs and delays; JSON on stdout.
    Fuse {
        /// Rounds file (JSON).
        rounds: PathBuf,
    },
    /// Merge shard output folders into one result.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Merged output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace this tool's outputs in an existing output folder.
        #[arg(long)]
        force: bool,
    },
}

/// A failure with its exit status.
#[derive(Debug)]
pub enum Failure {
    /// Exit 2.
    Input(String),
    /// Exit 1.
    Other(anyhow::Error),
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Failure::Input(e.to_string())
    }
}

impl From<std::io::Error> for Failure {
    fn from(e: std::io::Error) -> Self {
        Failure::Other(e.into())
    }
}

/// Entry point for the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(Failure::Input(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::Other(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

const CLI: &str = "command line";

/// Largest fleet that `--trace` (and the sweep overlay figure) records.
pub const MAX_TRACED_AGENTS: usize = 100;

fn load(
    experiment: &Path,
    set: &[String],
    runs: Option<u64>,
    seed: Option<u64>,
) -> Result<Document, Failure> {
    let mut doc = Document::load(experiment)?;
    for s in set {
        let Some((path, value)) = s.split_once('=') else {
            return Err(Failure::Input(format!(
                "{CLI}: --set {s}: expected PATH=VALUE, e.g. --set protocol.tf0=20"
            )));
        };
        doc.patch(
            path.trim(),
            parse_value(value.trim()),
            &format!("{CLI} (--set {s})"),
        )?;
    }
    if let Some(r) = runs {
        if r == 0 {
            return Err(Failure::Input(format!(
                "{CLI}: --runs: expected at least 1"
            )));
        }
        doc.patch("runs", json!(r), CLI)?;
    }
    if let Some(s) = seed {
        doc.patch("seed", json!(s), CLI)?;
    }
    Ok(doc)
}

fn parse_shard(s: &str) -> Result<Shard, Failure> {
    let bad = || {
        Failure::Input(format!(
            "{CLI}: --shard {s}: expected I/M with 1 ≤ I ≤ M, e.g. --shard 2/8"
        ))
    };
    let (i, m) = s.split_once('/').ok_or_else(bad)?;
    let index: u64 = i.trim().parse().map_err(|_| bad())?;
    let count: u64 = m.trim().parse().map_err(|_| bad())?;
    if index == 0 || count == 0 || index > count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

fn dispatch(cli: Cli) -> Result<ExitCode, Failure> {
    match cli.command {
        Command::Validate { experiment, set } => {
            let doc = load(&experiment, &set, None, None)?;
            let points = doc.points()?;
            let sc = &points[0].scenario;
            println!(
                "{}: valid — {} point(s) × {} run(s), {} agent(s), n = {}, D = {}",
                experiment.display(),
                points.len(),
                sc.runs,
                sc.agents(),
                sc.n,
                sc.d
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Fuse { rounds } => {
            let shown = rounds.display().to_string();
            let text = std::fs::read_to_string(&rounds)
                .map_err(|e| Failure::Input(format!("{shown}: at `.`: cannot read file: {e}")))?;
            let input = crate::fuse::parse(&text, &shown)?;
            let out = crate::fuse::replay(&input);
            println!(
                "{}",
                serde_json::to_string_pretty(&out).map_err(|e| Failure::Other(e.into()))?
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            experiment,
            out,
            runs,
            seed,
            threads,
            set,
            trace,
            shard,
            force,
        } => {
            let doc = load(&experiment, &set, runs, seed)?;
            let points = doc.points()?;
            let shard = match shard {
                Some(s) => parse_shard(&s)?,
                None => Shard::default(),
            };
            let threads = match threads {
                Some(0) => {
                    return Err(Failure::Input(format!(
                        "{CLI}: --threads: expected at least 1"
                    )));
                }
                Some(t) if t > 1024 => {
                    return Err(Failure::Input(format!("{CLI}: --threads: at most 1024")));
                }
                Some(t) => t,
                None => std::thread::available_parallelism().map_or(1, |n| n.get()),
            };
            if trace > 1000 {
                return Err(Failure::Input(format!(
                    "{CLI}: --trace: at most 1000 traced runs per point"
                )));
            }
            let most = points
                .iter()
                .map(|p| p.scenario.agents())
                .max()
                .unwrap_or(0);
            if trace > 0 && most > MAX_TRACED_AGENTS {
                return Err(Failure::Input(format!(
                    "{CLI}: --trace: traces record every agent at every event; at most {MAX_TRACED_AGENTS} agents, this experiment has {most}"
                )));
            }
            let name = points[0].scenario.name.clone();
            let dir = out.unwrap_or_else(|| Path::new("results").join(&name));
            output::prepare_dir(&dir, force).map_err(Failure::Input)?;
            run_experiment(&doc, &points, &dir, threads, shard, trace)
        }
        Command::Merge { dirs, out, force } => crate::cli::merge(&dirs, &out, force),
    }
}

fn experiment_record(doc: &Document, shard: Shard) -> Value {
    json!({
        "source": doc.file,
        "shard": [shard.index, shard.count],
        "document": doc.root,
    })
}

fn run_experiment(
    doc: &Document,
    points: &[Point],
    dir: &Path,
    threads: usize,
    shard: Shard,
    trace: u64,
) -> Result<ExitCode, Failure> {
    let first = &points[0].scenario;
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        // Only the first handler can be installed per process; a second
        // call (tests running in-process) keeps the first.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    write_atomic(
        &dir.join("experiment.json"),
        serde_json::to_string_pretty(&experiment_record(doc, shard))
            .map_err(|e| Failure::Other(e.into()))?
            .as_bytes(),
    )?;
    let total: u64 = points
        .iter()
        .map(|p| {
            let (lo, hi) = shard.range(p.scenario.runs);
            hi - lo
        })
        .sum();
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs  {per_sec}  eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let progress = |done: u64| {
        if let Some(b) = &bar {
            b.set_position(done);
        }
    };
    let mut writer = RunsWriter::new(dir)?;
    let seed = first.seed;
    let opts = Options {
        threads,
        shard,
        interrupt: Some(&interrupted),
        progress: Some(&progress),
    };
    let result = batch::execute(points, &opts, |p, r, m| writer.write(p, r, seed, m))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    writer.finish()?;
    let reports: Vec<PointReport> = points
        .iter()
        .zip(&result.points)
        .map(|(p, a)| PointReport::new(p, a))
        .collect();
    finish_outputs(dir, points, &reports, &result, shard, trace)?;
    print!("{}", output::table(&first.name, &reports, &result));
    println!("outputs in {}", dir.display());
    if !result.complete {
        eprintln!(
            "interrupted: outputs hold the runs finished so far (summary.json has \"complete\": false)"
        );
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}

/// summary.json, summary.csv, traces and plots.
fn finish_outputs(
    dir: &Path,
    points: &[Point],
    reports: &[PointReport],
    result: &batch::BatchResult,
    shard: Shard,
    trace: u64,
) -> Result<(), Failure> {
    let first = &points[0].scenario;
    let summary = output::summary_document(&first.name, first.seed, first.runs, reports, result);
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)
            .map_err(|e| Failure::Other(e.into()))?
            .as_bytes(),
    )?;
    write_atomic(&dir.join("summary.csv"), &output::summary_csv(reports)?)?;

    // Traces: the first K runs of each point that fall in this shard; with a
    // sweep, run 0 of every point is also traced for the overlay figure.
    let sweep = points.len() > 1 || !points[0].params.is_empty();
    let mut overlay: Vec<Option<Recorder>> = Vec::new();
    for (pi, p) in points.iter().enumerate() {
        let sc = &p.scenario;
        let (lo, hi) = shard.range(sc.runs);
        let mut runner = Runner::new(sc);
        let mut keep = None;
        for run in lo..hi.min(trace) {
            let mut rec = Recorder::default();
            runner.run(sc, run, Some(&mut rec));
            let traces = dir.join("traces");
            let plots = dir.join("plots");
            std::fs::create_dir_all(&traces)?;
            std::fs::create_dir_all(&plots)?;
            let prefix = format!("point{pi}-run{run}");
            write_traces(&traces, &prefix, &rec)?;
            write_agents(&traces, &prefix, &runner)?;
            let title = format!("{} (point {pi}, run {run})", sc.name);
            plot::run_figures(&plots, &prefix, sc, &rec, &title)?;
            if run == 0 {
                keep = Some(rec);
            }
        }
        if sweep && keep.is_none() && lo == 0 && hi > 0 && sc.agents() <= MAX_TRACED_AGENTS {
            let mut rec = Recorder::default();
            runner.run(sc, 0, Some(&mut rec));
            keep = Some(rec);
        }
        overlay.push(keep);
    }
    if sweep && shard.index == 1 {
        let plots = dir.join("plots");
        std::fs::create_dir_all(&plots)?;
        sweep_plots(&plots, points, reports, &overlay)?;
    }
    Ok(())
}

fn sweep_plots(
    dir: &Path,
    points: &[Point],
    reports: &[PointReport],
    overlay: &[Option<Recorder>],
) -> Result<(), Failure> {
    let xdesc = points[0]
        .params
        .first()
        .map(|(p, _)| p.clone())
        .unwrap_or_else(|| "point".into());
    let pts: Vec<plot::SweepPoint> = points
        .iter()
        .zip(reports)
        .zip(overlay)
        .enumerate()
        .map(|(i, ((p, r), rec))| {
            let x = p
                .params
                .first()
                .and_then(|(_, v)| v.as_f64())
                .unwrap_or(i as f64);
            let label = p
                .params
                .iter()
                .map(|(k, v)| output::param_label(k, v))
                .collect::<Vec<_>>()
                .join(", ");
            let s = r.metric("arrival_spread");
            plot::SweepPoint {
                x,
                label,
                rate: r.success_rate(),
                ci: crate::stats::wilson(r.successes, r.runs),
                spread: [s.p05, s.p50, s.p95],
                trace: rec.as_ref().map(|rec| (&p.scenario, rec)),
            }
        })
        .collect();
    plot::sweep_figures(dir, &points[0].scenario.name, &xdesc, &pts)?;
    Ok(())
}

fn write_traces(dir: &Path, prefix: &str, rec: &Recorder) -> Result<(), Failure> {
    let f = |v: f64| output::num(Some(v));
    output::write_csv(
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
    output::write_csv(
        &dir.join(format!("{prefix}-rounds.csv")),
        &["round", "t", "agent", "eta", "tf"],
        rec.rounds.iter().map(|r| {
            vec![
                r.round.to_string(),
                f(r.t),
                r.agent.to_string(),
                output::num(r.eta),
                f(r.tf),
            ]
        }),
    )?;
    output::write_csv(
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
    )?;
    Ok(())
}

/// Per-agent results of a traced run (SPEC §9's per-agent metrics).
fn write_agents(dir: &Path, prefix: &str, runner: &Runner) -> Result<(), Failure> {
    let f = |v: f64| output::num(Some(v));
    let miss = runner.miss();
    output::write_csv(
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
        runner.agents().iter().enumerate().map(|(i, a)| {
            let at_arrival = |v: f64| if a.arrived { f(v) } else { String::new() };
            vec![
                i.to_string(),
                a.arrived.to_string(),
                at_arrival(a.arrival_time),
                f(miss.get(i).copied().unwrap_or(0.0)),
                at_arrival(a.terminal_error),
                at_arrival(a.terminal_speed_error),
                f(a.energy),
                f(a.peak),
                a.tf_updates.to_string(),
                a.clamped.to_string(),
            ]
        }),
    )?;
    Ok(())
}

/// `rendezvous merge`: combines shard folders into what an unsharded run
/// writes (perf aside: events summed, wall time the slowest shard's).
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<ExitCode, Failure> {
    let mut document: Option<Value> = None;
    let mut shards_seen = Vec::new();
    let mut rows: Vec<(usize, u64, crate::metrics::RunMetrics)> = Vec::new();
    let mut events = 0u64;
    let mut wall: f64 = 0.0;
    let mut threads = 1usize;
    for d in dirs {
        let shown = d.join("experiment.json").display().to_string();
        let text = std::fs::read_to_string(d.join("experiment.json")).map_err(|e| {
            Failure::Input(format!(
                "{shown}: at `.`: cannot read (is {} a run output folder?): {e}",
                d.display()
            ))
        })?;
        let rec: Value = serde_json::from_str(&text)
            .map_err(|e| Failure::Input(format!("{shown}: at `.`: {e}")))?;
        let doc = rec
            .get("document")
            .cloned()
            .ok_or_else(|| Failure::Input(format!("{shown}: at `document`: missing")))?;
        match &document {
            None => document = Some(doc),
            Some(d0) if *d0 != doc => {
                return Err(Failure::Input(format!(
                    "{shown}: at `document`: differs from the first shard's experiment; only shards of one experiment (same seed, runs, patches) merge"
                )));
            }
            _ => {}
        }
        shards_seen.push(rec.get("shard").cloned().unwrap_or(Value::Null));
        let summary_path = d.join("summary.json");
        let summary: Value = std::fs::read_to_string(&summary_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| {
                Failure::Input(format!(
                    "{}: at `.`: missing or unreadable",
                    summary_path.display()
                ))
            })?;
        if summary.get("complete") != Some(&Value::Bool(true)) {
            return Err(Failure::Input(format!(
                "{}: at `complete`: this shard was interrupted; rerun it before merging",
                summary_path.display()
            )));
        }
        let perf = &summary["perf"];
        events += perf["events"].as_u64().unwrap_or(0);
        wall = wall.max(perf["wall_s"].as_f64().unwrap_or(0.0));
        threads = threads.max(perf["threads"].as_u64().unwrap_or(1) as usize);
        read_metrics(&d.join("metrics.csv"), &mut rows)?;
    }
    let Some(document) = document else {
        return Err(Failure::Input(format!("{CLI}: merge: no folders given")));
    };
    let doc = Document::from_value(document.clone(), "experiment.json (merged)", Path::new("."))?;
    let points = doc.points()?;
    rows.sort_by_key(|(p, r, _)| (*p, *r));
    // Every (point, run) exactly once.
    let mut expect = Vec::new();
    for (pi, p) in points.iter().enumerate() {
        for r in 0..p.scenario.runs {
            expect.push((pi, r));
        }
    }
    let got: Vec<(usize, u64)> = rows.iter().map(|(p, r, _)| (*p, *r)).collect();
    if got != expect {
        let missing = expect
            .iter()
            .filter(|k| got.binary_search(k).is_err())
            .count();
        return Err(Failure::Input(format!(
            "{CLI}: merge: the shards do not cover every run exactly once ({} rows, {} expected, {missing} missing); shards seen: {}",
            got.len(),
            expect.len(),
            Value::Array(shards_seen)
        )));
    }
    output::prepare_dir(out, force).map_err(Failure::Input)?;
    let shard = Shard::default();
    write_atomic(
        &out.join("experiment.json"),
        serde_json::to_string_pretty(
            &json!({"source": "merge", "shard": [1, 1], "document": document}),
        )
        .map_err(|e| Failure::Other(e.into()))?
        .as_bytes(),
    )?;
    let mut writer = RunsWriter::new(out)?;
    let mut aggs: Vec<batch::PointAgg> = points.iter().map(|_| batch::PointAgg::new()).collect();
    let seed = points[0].scenario.seed;
    for (p, r, m) in &rows {
        writer.write(*p, *r, seed, m)?;
        aggs[*p].add(m);
    }
    writer.finish()?;
    let result = batch::BatchResult {
        points: aggs,
        events,
        wall_s: wall,
        threads,
        complete: true,
    };
    let reports: Vec<PointReport> = points
        .iter()
        .zip(&result.points)
        .map(|(p, a)| PointReport::new(p, a))
        .collect();
    finish_outputs(out, &points, &reports, &result, shard, 0)?;
    print!(
        "{}",
        output::table(&points[0].scenario.name, &reports, &result)
    );
    println!(
        "merged {} shard folder(s) into {}",
        dirs.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn read_metrics(
    path: &Path,
    rows: &mut Vec<(usize, u64, crate::metrics::RunMetrics)>,
) -> Result<(), Failure> {
    use crate::metrics::{METRICS, RunMetrics};
    let shown = path.display().to_string();
    let mut r = csv::Reader::from_path(path)
        .map_err(|e| Failure::Input(format!("{shown}: at `.`: {e}")))?;
    for (line, rec) in r.records().enumerate() {
        let rec =
            rec.map_err(|e| Failure::Input(format!("{shown}: at `row {}`: {e}", line + 1)))?;
        let bad =
            |what: &str| Failure::Input(format!("{shown}: at `row {}`: bad {what}", line + 1));
        if rec.len() != 4 + METRICS.len() {
            return Err(bad("column count"));
        }
        let point: usize = rec[0].parse().map_err(|_| bad("point"))?;
        let run: u64 = rec[1].parse().map_err(|_| bad("run"))?;
        let success = match &rec[3] {
            "true" => true,
            "false" => false,
            _ => return Err(bad("success")),
        };
        let mut values = [None; METRICS.len()];
        for (k, v) in values.iter_mut().enumerate() {
            let s = &rec[4 + k];
            if !s.is_empty() {
                *v = Some(s.parse::<f64>().map_err(|_| bad(METRICS[k]))?);
            }
        }
        rows.push((point, run, RunMetrics { success, values }));
    }
    Ok(())
}
