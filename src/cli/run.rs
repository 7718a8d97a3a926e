//! `rendezvous run`: validate, prepare the folder, run the batch through
//! the exporters, print the table.

use super::args::RunArgs;
use super::{Usage, flag, load};
use anyhow::Result;
use rendezvous::batch::{self, Options, Shard};
use rendezvous::experiment::{Batch, InputError, MAX_TOTAL_RUNS, Point};
use rendezvous::output::traces::MAX_TRACED_AGENTS;
use rendezvous::output::{self, Context, Finished, PointReport};
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// `I/M` of `--shard`.
pub(crate) fn parse_shard(s: &str) -> Result<Shard> {
    let bad = || {
        flag(
            &format!("--shard {s}"),
            "expected I/M with 1 ≤ I ≤ M, e.g. --shard 2/8",
        )
    };
    let (i, m) = s.split_once('/').ok_or_else(bad)?;
    let index: u64 = i.trim().parse().map_err(|_| bad())?;
    let count: u64 = m.trim().parse().map_err(|_| bad())?;
    if index == 0 || count == 0 || index > count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

/// `P:R` of `--trace-run`, checked against the points and runs.
fn parse_trace_run(s: &str, points: usize, runs: u64) -> Result<(usize, u64)> {
    let bad = |why: &str| flag(&format!("--trace-run {s}"), why);
    let (p, r) = s
        .split_once(':')
        .ok_or_else(|| bad("expected POINT:RUN, e.g. --trace-run 3:17"))?;
    let p: usize = p.trim().parse().map_err(|_| bad("POINT is not a number"))?;
    let r: u64 = r.trim().parse().map_err(|_| bad("RUN is not a number"))?;
    if p >= points {
        return Err(bad(&format!("the experiment has {points} point(s)")));
    }
    if r >= runs {
        return Err(bad(&format!("the experiment has {runs} run(s) per point")));
    }
    Ok((p, r))
}

pub(crate) fn run(a: RunArgs) -> Result<ExitCode> {
    let doc = load(&a.experiment, &a.set, a.runs, a.seed)?;
    let batch = doc.batch()?;
    let points = doc.points()?;
    let shard = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => Shard::default(),
    };
    let threads = match a.threads {
        Some(0) => return Err(flag("--threads", "expected at least 1")),
        Some(t) if t > 1024 => return Err(flag("--threads", "at most 1024")),
        Some(t) => t,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if a.trace > 1000 {
        return Err(flag("--trace", "at most 1000 traced runs per point"));
    }
    let trace_runs = a
        .trace_run
        .iter()
        .map(|s| parse_trace_run(s, points.len(), batch.runs))
        .collect::<Result<Vec<_>>>()?;
    let most = points
        .iter()
        .map(|p| p.scenario.agents())
        .max()
        .unwrap_or(0);
    if (a.trace > 0 || !trace_runs.is_empty()) && most > MAX_TRACED_AGENTS {
        return Err(flag(
            "--trace",
            format!(
                "traces record every agent at every event; at most {MAX_TRACED_AGENTS} agents, this experiment has {most}"
            ),
        ));
    }
    let (lo, hi) = shard.range(batch.runs);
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
        "shard": [shard.index, shard.count],
        "document": doc.resolved(&points)?,
    });
    // Every input check comes before the output folder exists (SPEC §10:
    // nothing written on invalid input).
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(&batch.name));
    output::prepare_dir(&dir, a.force).map_err(Usage)?;
    let command: Vec<String> = std::env::args().collect();
    let ctx = Context {
        dir: &dir,
        batch: &batch,
        points: &points,
        shard,
        trace: a.trace,
        trace_runs: &trace_runs,
        record: &record,
        command: &command,
    };
    run_batch(&ctx, threads)
}

/// The progress bar's look; the rate is a plain number (indicatif's
/// `{per_sec}` abbreviates it, "12.3k/s").
fn progress_style() -> indicatif::ProgressStyle {
    indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {rate} runs/s  eta {eta}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .with_key(
            "rate",
            |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.0}", s.per_sec());
            },
        )
}

fn run_batch(ctx: &Context, threads: usize) -> Result<ExitCode> {
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        // Only the first handler can be installed per process.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    let (lo, hi) = ctx.shard.range(ctx.batch.runs);
    let total = (hi - lo) * ctx.points.len() as u64;
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(progress_style());
        b
    });
    let progress = |done: u64| {
        if let Some(b) = &bar {
            b.set_position(done);
        }
    };
    let mut exporters = output::exporters();
    for e in &mut exporters {
        e.begin(ctx)?;
    }
    let opts = Options {
        threads,
        shard: ctx.shard,
        interrupt: Some(&interrupted),
        progress: Some(&progress),
    };
    let result = batch::execute(ctx.batch, ctx.points, &opts, |p, r, m| {
        exporters.iter_mut().try_for_each(|e| e.run(p, r, m))
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let reports = reports(ctx.points, &result);
    let done = Finished {
        reports: &reports,
        result: &result,
    };
    for e in &mut exporters {
        e.finish(ctx, &done)?;
    }
    super::print_out(&format!(
        "{}outputs in {}",
        output::table::table(&ctx.batch.name, &reports, &result),
        ctx.dir.display()
    ))?;
    if !result.complete {
        eprintln!(
            "interrupted: outputs hold the runs finished so far (summary.json has \"complete\": false)"
        );
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}

/// One report per point.
pub(crate) fn reports(points: &[Point], result: &batch::BatchResult) -> Vec<PointReport> {
    points
        .iter()
        .zip(&result.points)
        .map(|(p, a)| PointReport::new(p, a))
        .collect()
}

/// Writes a merged result through the same exporters a run uses.
pub(crate) fn write_merged(
    out: &Path,
    document: Value,
    batch: &Batch,
    points: &[Point],
    rows: &[output::runs_csv::Row],
    result: batch::BatchResult,
) -> Result<()> {
    let record = json!({"source": "merge", "shard": [1, 1], "document": document});
    let command: Vec<String> = std::env::args().collect();
    let ctx = Context {
        dir: out,
        batch,
        points,
        shard: Shard::default(),
        trace: 0,
        trace_runs: &[],
        record: &record,
        command: &command,
    };
    let mut exporters = output::exporters();
    for e in &mut exporters {
        e.begin(&ctx)?;
    }
    for (p, r, m) in rows {
        for e in &mut exporters {
            e.run(*p, *r, m)?;
        }
    }
    let reports = reports(points, &result);
    let done = Finished {
        reports: &reports,
        result: &result,
    };
    for e in &mut exporters {
        e.finish(&ctx, &done)?;
    }
    super::print_out(output::table::table(&batch.name, &reports, &result).trim_end())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_rate_is_a_plain_number() {
        let term = indicatif::InMemoryTerm::new(2, 120);
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(1_000_000),
            indicatif::ProgressDrawTarget::term_like(Box::new(term.clone())),
        );
        bar.set_style(progress_style());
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
