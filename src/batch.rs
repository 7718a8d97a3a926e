//! Monte Carlo batches: every run of every sweep point, in parallel, with
//! results delivered in (point, run) order whatever the thread count.
//!
//! Runs are processed in chunks; each chunk is computed in parallel by
//! rayon workers (each with its own reusable [`Runner`]), collected by run
//! index, then handed to the sink in order, so memory stays bounded and the
//! output never depends on completion order. The sink takes a chunk while
//! the workers compute the next one, as one more task of the pool (the
//! outputs no longer wait for the simulation, nor the simulation for the
//! outputs; with one thread the two take turns). `--shard I/M` takes the
//! I-th of M contiguous slices of the run indices.
//!
//! The batch also decides which runs are traced ([`Tracing`]): those run
//! with a recorder, and their [`Trace`] reaches the sink beside their
//! metrics, so no exporter re-runs a simulation.

use crate::experiment::{Batch, Point};
use crate::protocol::metrics::RunMetrics;
use crate::protocol::observe::trace::{MAX_TRACED_AGENTS, Trace};
use crate::protocol::{RunId, Runner};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Most runs per parallel chunk.
pub const CHUNK: u64 = 2048;

/// What a chunk should take (s): chunks grow from one run per thread
/// towards [`CHUNK`] while they take less, so progress is reported and an
/// interrupt acted on about this often even for runs of a second or more.
/// Chunk boundaries never reach an output (runs are delivered in run order
/// whatever the chunking).
const CHUNK_SECONDS: f64 = 0.25;

/// A slice of the run indices: shard `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// I, 1 ≤ I ≤ M.
    pub index: u64,
    /// M ≥ 1.
    pub count: u64,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 1, count: 1 }
    }
}

impl Shard {
    /// The run indices `[lo, hi)` of this shard out of `runs`.
    pub fn range(&self, runs: u64) -> (u64, u64) {
        let at = |i: u64| ((i as u128 * runs as u128) / self.count as u128) as u64;
        (at(self.index - 1), at(self.index))
    }
}

/// Whether the points are a sweep (several points, or one with sweep
/// parameters): sweeps get the figures across points.
pub fn is_sweep(points: &[Point]) -> bool {
    points.len() > 1 || points.first().is_some_and(|p| !p.params.is_empty())
}

/// Which runs are traced (`--trace K`, `--trace-run P:R`): in this shard,
/// the first `first` runs of every point and each `exact` (point, run);
/// with a sweep also run 0 of every point of at most
/// [`MAX_TRACED_AGENTS`] agents, for
/// the overlay figure.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tracing<'a> {
    /// Traced runs per point.
    pub first: u64,
    /// Exactly traced runs (point, run).
    pub exact: &'a [(usize, u64)],
}

impl Tracing<'_> {
    /// Whether run `run` of point `point` is traced for its own files (the
    /// first `first` or an exact one; a sweep's overlay run alone is not).
    pub fn writes(&self, point: usize, run: u64) -> bool {
        run < self.first || self.exact.contains(&(point, run))
    }

    /// The traced runs of point `point` in `[lo, hi)`, ascending.
    pub fn runs(&self, points: &[Point], point: usize, (lo, hi): (u64, u64)) -> Vec<u64> {
        let mut runs: Vec<u64> = (lo..hi.min(self.first)).collect();
        runs.extend(
            self.exact
                .iter()
                .filter(|(p, r)| *p == point && (lo..hi).contains(r))
                .map(|(_, r)| *r),
        );
        let overlay = is_sweep(points) && points[point].scenario.agents() <= MAX_TRACED_AGENTS;
        if overlay && lo == 0 && hi > 0 {
            runs.push(0);
        }
        runs.sort_unstable();
        runs.dedup();
        runs
    }
}

/// Run `run` of `point`, traced (what a batch records for a traced run).
pub fn trace(point: &Point, run: u64) -> Trace {
    let id = RunId {
        seed: point.seed,
        run,
    };
    match Runner::new(&point.scenario).try_run_traced(id, None) {
        Some((_, t)) => t,
        None => unreachable!("a run without an abort flag always finishes"),
    }
}

/// Per-point accumulation.
#[derive(Clone, Debug, Default)]
pub struct PointAgg {
    /// Runs done.
    pub runs: u64,
    /// Successful runs.
    pub successes: u64,
    /// Defined values of each metric, in run order.
    pub values: Vec<Vec<f64>>,
    /// Whether the batch's stopping rule (`runs.until`) ended the point
    /// before its most runs.
    pub stopped: bool,
}

impl PointAgg {
    /// Empty accumulation.
    pub fn new() -> Self {
        PointAgg {
            runs: 0,
            successes: 0,
            values: vec![Vec::new(); RunMetrics::NAMES.len()],
            stopped: false,
        }
    }

    /// Adds one run.
    pub fn add(&mut self, m: &RunMetrics) {
        self.runs += 1;
        self.successes += u64::from(m.success);
        for (v, x) in self.values.iter_mut().zip(m.values().iter()) {
            if let Some(x) = x {
                v.push(*x);
            }
        }
    }
}

/// What a batch produced besides the sink's output.
#[derive(Clone, Debug)]
pub struct BatchResult {
    /// One per point.
    pub points: Vec<PointAgg>,
    /// Total events.
    pub events: u64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Threads used.
    pub threads: usize,
    /// False when interrupted.
    pub complete: bool,
}

/// Options of a batch.
pub struct Options<'a> {
    /// Worker threads ≥ 1.
    pub threads: usize,
    /// Shard.
    pub shard: Shard,
    /// Set to stop after the current chunk.
    pub interrupt: Option<&'a AtomicBool>,
    /// Called after each chunk with the number of runs done.
    pub progress: Option<&'a (dyn Fn(u64) + Sync)>,
    /// The traced runs.
    pub tracing: Tracing<'a>,
}

/// What the sink of a batch is given, run by run in (point, run) order:
/// the point, the run, its metrics and, for a traced run, its trace.
pub type Sink<'s, E> =
    dyn FnMut(usize, u64, &RunMetrics, Option<&Trace>) -> Result<(), E> + Send + 's;

/// Runs every point's runs of this shard, calling
/// `sink(point, run, metrics, trace)` in order.
pub fn execute<E: Send>(
    batch: &Batch,
    points: &[Point],
    opts: &Options,
    mut sink: impl FnMut(usize, u64, &RunMetrics, Option<&Trace>) -> Result<(), E> + Send,
) -> Result<BatchResult, E> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.max(1))
        .build()
        .ok();
    let start = Instant::now();
    let mut aggs = Vec::with_capacity(points.len());
    let mut events = 0u64;
    let mut complete = true;
    let mut done = 0u64;
    let threads = opts.threads.max(1) as u64;
    let stopped = || opts.interrupt.is_some_and(|f| f.load(Ordering::SeqCst));
    let mut chunk = threads;
    'points: for (pi, point) in points.iter().enumerate() {
        let sc = &point.scenario;
        let (lo, mut hi) = opts.shard.range(batch.runs);
        let seed = point.seed;
        let traced = opts.tracing.runs(points, pi, (lo, hi));
        let mut agg = PointAgg::new();
        // The chunk computed last and not yet given to the sink; `None`
        // for a run abandoned or skipped on an interrupt.
        let mut pending: Option<(u64, Vec<Option<Done>>)> = None;
        // Runs of this point given to the sink.
        let mut sunk_to = lo;
        let mut at = lo;
        loop {
            // With a stopping rule a chunk ends at the next block boundary
            // at most, so that every boundary is checked.
            let end = |at: u64| match &batch.stop {
                Some(rule) => (at + chunk).min(hi).min((at / rule.block + 1) * rule.block),
                None => (at + chunk).min(hi),
            };
            let next = (!stopped() && at < hi).then(|| (at, end(at)));
            // The pending chunk is sunk while the next one is computed, both
            // as tasks of the pool: whichever worker finishes its part
            // helps with the rest of the other. Only its leading finished
            // runs are sunk: after an interrupt the outputs hold a prefix
            // of the run indices.
            let mut sink_part = || {
                pending.take().map_or(Ok(0), |(from, results)| {
                    let mut n = 0u64;
                    for (m, trace) in results.iter().map_while(Option::as_ref) {
                        events += m.agents.events;
                        agg.add(m);
                        sink(pi, from + n, m, trace.as_deref())?;
                        n += 1;
                    }
                    Ok(n)
                })
            };
            let compute_part = || {
                next.map(|(a, e)| {
                    let began = Instant::now();
                    let results = (a..e)
                        .into_par_iter()
                        .map_init(
                            || Runner::new(sc),
                            |r, run| {
                                if stopped() {
                                    return None;
                                }
                                let id = RunId { seed, run };
                                if traced.binary_search(&run).is_ok() {
                                    let (m, t) = r.try_run_traced(id, opts.interrupt)?;
                                    Some((m, Some(Box::new(t))))
                                } else {
                                    Some((r.try_run(id, &mut (), opts.interrupt)?, None))
                                }
                            },
                        )
                        .collect::<Vec<_>>();
                    (results, began.elapsed().as_secs_f64())
                })
            };
            let (sunk, computed) = match &pool {
                Some(p) => p.install(|| rayon::join(sink_part, compute_part)),
                None => (sink_part(), compute_part()),
            };
            let n = sunk?;
            sunk_to += n;
            if n > 0 {
                done += n;
                if let Some(p) = opts.progress {
                    p(done);
                }
            }
            // The rule sees whole blocks of runs in run order only: the
            // point stops at the first boundary where it holds (the chunk
            // computed meanwhile is dropped), whatever the threads.
            if let Some(rule) = &batch.stop
                && n > 0
                && sunk_to % rule.block == 0
                && sunk_to < hi
                && rule.met(agg.runs, agg.successes, &agg.values)
            {
                hi = sunk_to;
                agg.stopped = true;
                break;
            }
            match (next, computed) {
                (Some((a, e)), Some((results, took))) => {
                    pending = Some((a, results));
                    at = e;
                    chunk = next_chunk(chunk, e - a, took, threads);
                }
                _ => break,
            }
        }
        let interrupted = sunk_to < hi;
        aggs.push(agg);
        if interrupted {
            complete = false;
            break 'points;
        }
    }
    while aggs.len() < points.len() {
        aggs.push(PointAgg::new());
    }
    Ok(BatchResult {
        points: aggs,
        events,
        wall_s: start.elapsed().as_secs_f64(),
        threads: opts.threads.max(1),
        complete,
    })
}

/// A finished run: its metrics and, when traced, its trace.
type Done = (RunMetrics, Option<Box<Trace>>);

/// The size of the next chunk after one of `len` runs took `took` s:
/// scaled towards [`CHUNK_SECONDS`], at most doubling, between one run per
/// thread and [`CHUNK`].
fn next_chunk(chunk: u64, len: u64, took: f64, threads: u64) -> u64 {
    if len < chunk {
        return chunk; // a point's last, short chunk says little
    }
    let per_run = took / len as f64;
    let want = if per_run > 0.0 {
        (CHUNK_SECONDS / per_run).floor().min(CHUNK as f64) as u64
    } else {
        CHUNK
    };
    want.clamp(threads, (2 * chunk).min(CHUNK).max(threads))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_grow_for_fast_runs_and_stay_small_for_slow_ones() {
        // Fast runs: doubling up to the cap.
        let mut c = 2;
        for _ in 0..20 {
            c = next_chunk(c, c, 1e-6 * c as f64, 2);
        }
        assert_eq!(c, CHUNK);
        // Runs of a second: one per thread.
        assert_eq!(next_chunk(64, 64, 64.0, 2), 2);
        assert_eq!(next_chunk(2, 2, 2.0, 2), 2);
        // A short last chunk keeps the size.
        assert_eq!(next_chunk(512, 3, 3.0, 2), 512);
    }

    #[test]
    fn shards_partition_the_runs() {
        for runs in [0u64, 1, 7, 10, 1001] {
            for m in 1..=5u64 {
                let mut next = 0;
                for i in 1..=m {
                    let (lo, hi) = Shard { index: i, count: m }.range(runs);
                    assert_eq!(lo, next);
                    next = hi;
                }
                assert_eq!(next, runs);
            }
        }
    }
}
