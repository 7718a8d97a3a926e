//! `rendezvous run`: parse the flags, check them through the application
//! layer ([`crate::app`]), prepare the folder, run the batch with a
//! progress bar and Ctrl-C, print the table.

use super::args::RunArgs;
use super::{Usage, flag, load};
use crate::app::{self, Arg};
use crate::batch::{self, Shard};
use crate::experiment::{Batch, Point};
use crate::output::{self, Context};
use anyhow::Result;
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

/// `P:R` of `--trace-run` (its range is checked by [`app::prepare`]).
fn parse_trace_run(s: &str) -> Result<(usize, u64)> {
    let bad = |why: &str| flag(&format!("--trace-run {s}"), why);
    let (p, r) = s
        .split_once(':')
        .ok_or_else(|| bad("expected POINT:RUN, e.g. --trace-run 3:17"))?;
    let p: usize = p.trim().parse().map_err(|_| bad("POINT is not a number"))?;
    let r: u64 = r.trim().parse().map_err(|_| bad("RUN is not a number"))?;
    Ok((p, r))
}

pub(crate) fn run(a: RunArgs) -> Result<ExitCode> {
    let doc = load(&a.experiment, &a.set, a.runs, a.seed)?;
    let shard = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => Shard::default(),
    };
    let trace_runs = a
        .trace_run
        .iter()
        .map(|s| parse_trace_run(s))
        .collect::<Result<Vec<_>>>()?;
    let request = app::Request {
        threads: a.threads,
        shard,
        trace: a.trace,
        trace_runs,
    };
    let inv = app::prepare(doc, request).map_err(app_error)?;
    for w in app::warnings(&inv.points) {
        eprintln!("{w}");
    }
    // Every input check comes before the output folder exists (the README's "Outputs":
    // nothing written on invalid input).
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(&inv.batch.name));
    output::prepare_dir(&dir, a.force, "--force").map_err(Usage)?;
    run_batch(&inv, &dir)
}

/// An application-layer error in the command line's words.
pub(crate) fn app_error(e: app::Error) -> anyhow::Error {
    match e {
        app::Error::Input(e) => e.into(),
        app::Error::Arg(app::ArgError { arg, msg }) => {
            let name = match arg {
                Arg::Runs => "--runs".to_string(),
                Arg::Threads => "--threads".to_string(),
                Arg::Trace => "--trace".to_string(),
                Arg::TraceRun(p, r) => format!("--trace-run {p}:{r}"),
            };
            flag(&name, msg)
        }
    }
}

fn run_batch(inv: &app::Invocation, dir: &Path) -> Result<ExitCode> {
    // SIGINT (Ctrl-C) and SIGTERM (`kill`, a scheduler's time limit) both
    // stop the batch within a run's control instant; the outputs are then
    // completed with the runs finished so far.
    let interrupted = Arc::new(AtomicBool::new(false));
    let terminated = Arc::new(AtomicBool::new(false));
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        // A second signal ends the process at once (the first one's flag
        // is set by then), as a user pressing Ctrl-C twice expects.
        for (signal, code) in [(SIGINT, 130), (SIGTERM, 143)] {
            signal_hook::flag::register_conditional_shutdown(signal, code, interrupted.clone())
                .map_err(|e| anyhow::anyhow!("cannot install the signal handler: {e}"))?;
        }
        for (signal, flag) in [
            (SIGINT, &interrupted),
            (SIGTERM, &interrupted),
            (SIGTERM, &terminated),
        ] {
            signal_hook::flag::register(signal, flag.clone())
                .map_err(|e| anyhow::anyhow!("cannot install the signal handler: {e}"))?;
        }
    }
    let total = app::total_runs(inv);
    let bar = std::io::stderr()
        .is_terminal()
        .then(|| app::progress_bar(total));
    let log = std::sync::Mutex::new(app::ProgressLog::new(total));
    let progress = |done: u64| match &bar {
        Some(b) => b.set_position(done),
        // Without a terminal (a batch job's log), a line every ~10 s.
        None => {
            if let Ok(mut log) = log.lock()
                && let Some(line) = log.update(done)
            {
                eprintln!("{line}");
            }
        }
    };
    let command: Vec<String> = std::env::args().collect();
    let written = app::write(inv, dir, &command, Some(&interrupted), Some(&progress))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    super::print_out(&format!(
        "{}outputs in {}",
        output::table::table(&inv.batch.name, &written.reports, &written.result),
        dir.display()
    ))?;
    if !written.result.complete {
        let (what, code) = if terminated.load(Ordering::SeqCst) {
            ("terminated (SIGTERM)", 143)
        } else {
            ("interrupted", 130)
        };
        eprintln!(
            "{what}: outputs hold the runs finished so far (summary.json has \"complete\": false)"
        );
        return Ok(ExitCode::from(code));
    }
    Ok(ExitCode::SUCCESS)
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
        tracing: batch::Tracing::default(),
        record: &record,
        command: &command,
    };
    // The merged runs are not re-run, but a sweep's overlay figure needs
    // the trace of run 0 of every point: those runs are traced afresh.
    let traced: Vec<Vec<u64>> = (0..points.len())
        .map(|p| ctx.tracing.runs(points, p, (0, batch.runs)))
        .collect();
    let written = app::export(&ctx, |sink| {
        for (p, r, m) in rows {
            let trace = traced[*p]
                .binary_search(r)
                .is_ok()
                .then(|| batch::trace(&points[*p], *r));
            sink(*p, *r, m, trace.as_ref())?;
        }
        Ok(result)
    })?;
    super::print_out(
        output::table::table(&batch.name, &written.reports, &written.result).trim_end(),
    )?;
    Ok(())
}
