//! The application layer that the command line and the Python package
//! share: an invocation's arguments checked against its experiment
//! ([`load`], [`prepare`]), and a batch written through the exporters
//! ([`write()`]). Front ends only parse their arguments, name them in errors
//! ([`Arg`]), and show progress and results their own way.

use crate::batch::{self, BatchResult, Options, Shard, Sink, Tracing};
use crate::experiment::{Batch, Document, InputError, MAX_TOTAL_RUNS, Point};
use crate::output::{self, Context, Finished, PointReport};
use crate::protocol::observe::trace::MAX_TRACED_AGENTS;
use serde_json::{Value, json};
use std::io;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Largest `threads` accepted.
pub const MAX_THREADS: usize = 1024;

/// Largest traced runs per point (`trace`).
pub const MAX_TRACE: u64 = 1000;

/// An invocation argument, for front ends to name in their own words
/// (`--threads` on the command line, `threads=` in Python).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Arg {
    /// Runs per point.
    Runs,
    /// Worker threads.
    Threads,
    /// Traced runs per point.
    Trace,
    /// One exactly traced run (point, run).
    TraceRun(usize, u64),
}

/// An argument outside what the experiment allows.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{arg:?}: {msg}")]
pub struct ArgError {
    /// Which argument.
    pub arg: Arg,
    /// What is wrong and what was expected.
    pub msg: String,
}

/// Why an invocation cannot run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input in a file or patch.
    #[error(transparent)]
    Input(#[from] InputError),
    /// An argument out of range.
    #[error(transparent)]
    Arg(#[from] ArgError),
}

fn arg(arg: Arg, msg: impl Into<String>) -> Error {
    ArgError {
        arg,
        msg: msg.into(),
    }
    .into()
}

/// One patch of the document (`--set PATH=VALUE`, Python's `set=`).
#[derive(Clone, Debug)]
pub struct Patch {
    /// Dotted JSON path.
    pub path: String,
    /// The value put there.
    pub value: Value,
    /// Who patched it, as error messages name it.
    pub origin: String,
}

/// Applies patches, then the `runs` and `seed` overrides, to a loaded
/// document. The file's own batch settings must be valid even when the
/// overrides replace them.
pub fn load(
    mut doc: Document,
    set: &[Patch],
    runs: Option<u64>,
    seed: Option<u64>,
    origin: &str,
) -> Result<Document, Error> {
    for p in set {
        doc.check_not_swept(&p.path, &p.origin)?;
        doc.patch(&p.path, p.value.clone(), &p.origin)?;
    }
    doc.batch()?;
    if let Some(r) = runs {
        if r == 0 {
            return Err(arg(Arg::Runs, "expected at least 1"));
        }
        doc.patch("runs", json!(r), origin)?;
    }
    if let Some(s) = seed {
        doc.patch("seed", json!(s), origin)?;
    }
    Ok(doc)
}

/// What a front end asks of a batch besides the document.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// This invocation's slice of the run indices.
    pub shard: Shard,
    /// Traced runs per point.
    pub trace: u64,
    /// Exactly traced runs (point, run).
    pub trace_runs: Vec<(usize, u64)>,
}

/// A checked invocation, ready to [`write()`].
pub struct Invocation {
    /// The document, as patched.
    pub doc: Document,
    /// Batch settings.
    pub batch: Batch,
    /// The sweep points.
    pub points: Vec<Point>,
    /// Worker threads ≥ 1.
    pub threads: usize,
    /// The request it was checked from.
    pub request: Request,
    /// experiment.json's content.
    pub record: Value,
}

/// Checks a request against its document. Every input check of a run
/// happens here, before anything is written (the README's "Outputs").
pub fn prepare(doc: Document, request: Request) -> Result<Invocation, Error> {
    let batch = doc.batch()?;
    let points = doc.points()?;
    let threads = match request.threads {
        Some(0) => return Err(arg(Arg::Threads, "expected at least 1")),
        Some(t) if t > MAX_THREADS => {
            return Err(arg(Arg::Threads, format!("at most {MAX_THREADS}")));
        }
        Some(t) => t,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if request.trace > MAX_TRACE {
        return Err(arg(
            Arg::Trace,
            format!("at most {MAX_TRACE} traced runs per point"),
        ));
    }
    for &(p, r) in &request.trace_runs {
        let which = Arg::TraceRun(p, r);
        if p >= points.len() {
            return Err(arg(
                which,
                format!("the experiment has {} point(s)", points.len()),
            ));
        }
        if r >= batch.runs {
            return Err(arg(
                which,
                format!("the experiment has {} run(s) per point", batch.runs),
            ));
        }
    }
    // The points traced: every one with --trace, else those --trace-run names.
    let traced = points
        .iter()
        .enumerate()
        .filter(|(k, _)| request.trace > 0 || request.trace_runs.iter().any(|&(p, _)| p == *k));
    if let Some((k, most)) = traced
        .map(|(k, p)| (k, p.scenario.agents()))
        .max_by_key(|&(_, n)| n)
        .filter(|&(_, n)| n > MAX_TRACED_AGENTS)
    {
        let (which, whose) = if request.trace > 0 {
            (Arg::Trace, "this experiment has".to_string())
        } else {
            let r = request
                .trace_runs
                .iter()
                .find(|&&(p, _)| p == k)
                .map_or(0, |t| t.1);
            (Arg::TraceRun(k, r), format!("point {k} has"))
        };
        return Err(arg(
            which,
            format!(
                "traces record every agent at every event; at most {MAX_TRACED_AGENTS} agents, {whose} {most}"
            ),
        ));
    }
    if batch.stop.is_some() && request.shard.count > 1 {
        return Err(InputError::new(
            doc.file_of("runs"),
            "runs",
            "`runs.until` stops a point from all of its runs, which no shard sees: run it without --shard, or shard a fixed count (--runs N)",
        )
        .into());
    }
    rule_fits(&doc, &batch, points.len())?;
    let (lo, hi) = request.shard.range(batch.runs);
    let invocation = (hi - lo).saturating_mul(points.len() as u64);
    if invocation > MAX_TOTAL_RUNS {
        return Err(InputError::new(
            doc.file_of("runs"),
            "runs",
            format!("{invocation} runs in this invocation (points × runs of the shard) exceed the limit of {MAX_TOTAL_RUNS}; split it with --shard I/M"),
        )
        .into());
    }
    let record = json!({
        "source": doc.file,
        "shard": [request.shard.index, request.shard.count],
        "document": doc.resolved(&points)?,
    });
    Ok(Invocation {
        doc,
        batch,
        points,
        threads,
        request,
        record,
    })
}

/// What a written batch produced.
pub struct Written {
    /// One report per point.
    pub reports: Vec<PointReport>,
    /// Totals, timing and whether every run finished.
    pub result: BatchResult,
}

/// Runs the batch into the prepared folder `dir` through every exporter.
/// An interrupt stops it after the current chunk; the outputs then hold
/// the runs finished so far (`result.complete` is false).
pub fn write(
    inv: &Invocation,
    dir: &Path,
    command: &[String],
    interrupt: Option<&AtomicBool>,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> io::Result<Written> {
    let tracing = Tracing {
        first: inv.request.trace,
        exact: &inv.request.trace_runs,
    };
    let ctx = Context {
        dir,
        batch: &inv.batch,
        points: &inv.points,
        shard: inv.request.shard,
        tracing,
        record: &inv.record,
        command,
    };
    let opts = Options {
        threads: inv.threads,
        shard: inv.request.shard,
        interrupt,
        progress,
        tracing,
    };
    export(&ctx, |sink| {
        batch::execute(&inv.batch, &inv.points, &opts, sink)
    })
}

/// Feeds runs through every exporter: `feed` calls its sink once per run
/// in (point, run) order, with the trace of a traced run, and returns the
/// batch's totals.
pub fn export(
    ctx: &Context,
    feed: impl FnOnce(&mut Sink<io::Error>) -> io::Result<BatchResult>,
) -> io::Result<Written> {
    let mut exporters = output::exporters();
    for e in &mut exporters {
        e.begin(ctx)?;
    }
    let result = feed(&mut |p, r, m, trace| {
        exporters.iter_mut().try_for_each(|e| {
            e.run(p, r, m)?;
            match trace {
                Some(t) => e.trace(ctx, p, r, t),
                None => Ok(()),
            }
        })
    })?;
    let reports: Vec<PointReport> = ctx
        .points
        .iter()
        .zip(&result.points)
        .map(|(p, a)| PointReport::new(p, a))
        .collect();
    let done = Finished {
        reports: &reports,
        result: &result,
    };
    for e in &mut exporters {
        e.finish(ctx, &done)?;
    }
    Ok(Written { reports, result })
}

/// The progress bar both front ends draw on stderr; the rate is a plain
/// number (indicatif's `{per_sec}` abbreviates it, "12.3k/s").
pub fn progress_bar(total: u64) -> indicatif::ProgressBar {
    let style = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} runs  {rate} runs/s  eta {eta}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    .with_key(
        "rate",
        |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.0}", s.per_sec());
        },
    );
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(style);
    bar
}

/// Warnings about a valid batch that probably does not do what its author
/// meant, one line each (printed on stderr by both front ends): a
/// communication graph in several pieces at t0, and actuator limits under
/// which some agent has no feasible horizon up to t_max. Each is said once
/// per batch, naming the first point where it holds.
pub fn warnings(points: &[Point]) -> Vec<String> {
    let label = |p: &Point| -> String {
        if p.params.is_empty() {
            String::new()
        } else {
            let shown: Vec<String> = p
                .params
                .iter()
                .map(|(k, v)| crate::output::param_label(k, v))
                .collect();
            format!(" ({})", shown.join(", "))
        }
    };
    let mut out = Vec::new();
    let pieces: Vec<(usize, u64)> = points
        .iter()
        .enumerate()
        .filter_map(|(k, p)| {
            let sc = &p.scenario;
            let g = sc.network.graph.as_ref()?;
            sc.network
                .is(crate::topology::TopologyKind::Graph)
                .then(|| g.components_at_t0(sc.agents()))
                .flatten()
                .filter(|c| *c > 1)
                .map(|c| (k, c))
        })
        .collect();
    if let Some(&(k, c)) = pieces.first() {
        out.push(format!(
            "warning: `network.graph`: the communication graph has {c} connected components at t0 at point {k}{} ({} of {} point(s) disconnected): agents in different components never hear of each other (metric graph_components)",
            label(&points[k]),
            pieces.len(),
            points.len()
        ));
    }
    let beyond: Vec<(usize, Vec<usize>)> = points
        .iter()
        .enumerate()
        .map(|(k, p)| (k, crate::protocol::fleet::agents_beyond_limits(&p.scenario)))
        .filter(|(_, a)| !a.is_empty())
        .collect();
    if let Some((k, agents)) = beyond.first() {
        let list: Vec<String> = agents.iter().map(usize::to_string).collect();
        out.push(format!(
            "warning: `actuation.u_max`: at point {k}{} agent(s) {} cannot meet the goal by t_max within (1 − margin)·u_max even over the whole horizon ({} of {} point(s)); they arrive only if clipped replanning brings them in",
            label(&points[*k]),
            list.join(", "),
            beyond.len(),
            points.len()
        ));
    }
    out
}

/// Progress as lines for a log without a terminal: [`ProgressLog::update`]
/// gives a line when [`ProgressLog::EVERY`] has passed since the last one.
pub struct ProgressLog {
    total: u64,
    began: std::time::Instant,
    last: std::time::Instant,
}

impl ProgressLog {
    /// Seconds between two lines.
    pub const EVERY: f64 = 10.0;

    /// A log for `total` runs, starting now.
    pub fn new(total: u64) -> Self {
        let now = std::time::Instant::now();
        ProgressLog {
            total,
            began: now,
            last: now,
        }
    }

    /// The line to print after `done` runs, if one is due.
    pub fn update(&mut self, done: u64) -> Option<String> {
        let now = std::time::Instant::now();
        if now.duration_since(self.last).as_secs_f64() < Self::EVERY {
            return None;
        }
        self.last = now;
        Some(progress_line(
            done,
            self.total,
            now.duration_since(self.began).as_secs_f64(),
        ))
    }
}

/// `progress: 1200/5000 runs (24 %), 118 runs/s, eta 32 s`.
pub fn progress_line(done: u64, total: u64, elapsed: f64) -> String {
    let rate = if elapsed > 0.0 {
        done as f64 / elapsed
    } else {
        0.0
    };
    let pct = if total > 0 {
        100.0 * done as f64 / total as f64
    } else {
        100.0
    };
    let eta = if rate > 0.0 {
        format!("{:.0} s", total.saturating_sub(done) as f64 / rate)
    } else {
        "unknown".into()
    };
    format!("progress: {done}/{total} runs ({pct:.0} %), {rate:.1} runs/s, eta {eta}")
}

/// A stopping rule's most runs over all `points` fit one invocation: its
/// points are never sharded (`runs.until`, the README's "Runs until the
/// answer is known").
pub fn rule_fits(doc: &Document, batch: &Batch, points: usize) -> Result<(), InputError> {
    let most = batch.runs.saturating_mul(points as u64);
    if batch.stop.is_some() && most > MAX_TOTAL_RUNS {
        return Err(InputError::new(
            doc.file_of("runs.max"),
            "runs.max",
            format!(
                "up to {most} runs (points × runs.max) exceed the limit of {MAX_TOTAL_RUNS} runs of one invocation, and a stopping rule is never sharded: lower `runs.max`"
            ),
        ));
    }
    Ok(())
}

/// Runs of an invocation (points × runs of its shard).
pub fn total_runs(inv: &Invocation) -> u64 {
    let (lo, hi) = inv.request.shard.range(inv.batch.runs);
    (hi - lo) * inv.points.len() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_progress_line_says_runs_rate_and_eta() {
        assert_eq!(
            progress_line(1200, 5000, 10.0),
            "progress: 1200/5000 runs (24 %), 120.0 runs/s, eta 32 s"
        );
        assert!(progress_line(0, 10, 0.0).ends_with("eta unknown"));
        let mut log = ProgressLog::new(10);
        assert_eq!(log.update(1), None, "no line before 10 s");
    }

    #[test]
    fn progress_rate_is_a_plain_number() {
        let term = indicatif::InMemoryTerm::new(2, 120);
        let bar = progress_bar(1_000_000);
        bar.set_draw_target(indicatif::ProgressDrawTarget::term_like(Box::new(
            term.clone(),
        )));
        for k in 1..=50 {
            std::thread::sleep(std::time::Duration::from_millis(2));
            bar.set_position(k * 20_000);
        }
        bar.tick();
        let shown = term.contents();
        let rate = shown
            .split_whitespace()
            .rev()
            .skip_while(|w| *w != "runs/s")
            .nth(1)
            .unwrap_or_else(|| panic!("no rate in {shown:?}"));
        assert!(rate.chars().all(|c| c.is_ascii_digit()), "{shown:?}");
    }
}
