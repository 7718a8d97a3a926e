//! Output files (the README's "Outputs"), all written atomically (temp file + rename).
//!
//! | exporter | file | writes |
//! |---|---|---|
//! | experiment record | [`record`] | `experiment.json` (the composed document, for provenance and `merge`) |
//! | runs | [`runs_csv`] | `runs.csv` and `metrics.csv`, streamed (and read back for `merge`) |
//! | summary | [`summary_json`] | `summary.json` (typed; round-trips) |
//! | summary table | [`summary_csv`] | `summary.csv` |
//! | traces | [`traces`] | `traces/` and `plots/` of traced runs and sweeps ([`plot`]) |
//!
//! An exporter implements [`Exporter`] and is one line in [`exporters`] (a
//! program's own: [`Registry::exporter`]); the files an output folder may
//! be cleared of (`--force`) are derived from that list ([`owned`]). A
//! traced run reaches every exporter's [`Exporter::trace`] with its
//! records: no exporter runs a simulation. [`table`] is the readable summary on stdout.

pub mod plot;
pub mod record;
pub mod runs_csv;
pub mod summary_csv;
pub mod summary_json;
pub mod table;
pub mod traces;

use crate::batch::{BatchResult, PointAgg, Shard, Tracing};
use crate::experiment::{Batch, Point};
use crate::protocol::metrics::RunMetrics;
use crate::protocol::observe::trace::Trace;
use crate::registry::{self, Registry};
use crate::stats::{Summary, quantile_sorted, summarize};

/// Steps of the ECDF quantile grid.
const ECDF_STEPS: usize = 200;
use serde_json::Value;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// What every exporter knows about the invocation.
pub struct Context<'a> {
    /// The output folder.
    pub dir: &'a Path,
    /// Batch settings.
    pub batch: &'a Batch,
    /// The sweep points.
    pub points: &'a [Point],
    /// This invocation's shard.
    pub shard: Shard,
    /// The traced runs (`--trace K`, `--trace-run P:R`).
    pub tracing: Tracing<'a>,
    /// The experiment record (experiment.json's content).
    pub record: &'a Value,
    /// The command line that made the outputs.
    pub command: &'a [String],
}

/// What a finished batch produced.
pub struct Finished<'a> {
    /// One report per point.
    pub reports: &'a [PointReport],
    /// Totals and timing.
    pub result: &'a BatchResult,
}

/// One output format (`Send`: the batch calls the exporters from a worker
/// of its pool).
pub trait Exporter: Send {
    /// The files and folders it writes into an output folder.
    fn owns(&self) -> &'static [&'static str];
    /// Before the first run.
    fn begin(&mut self, _ctx: &Context) -> io::Result<()> {
        Ok(())
    }
    /// After each run, in (point, run) order.
    fn run(&mut self, _point: usize, _run: u64, _m: &RunMetrics) -> io::Result<()> {
        Ok(())
    }
    /// After [`Self::run`] for a traced run (the batch decides which runs
    /// are traced and records them; an exporter never re-runs one).
    fn trace(&mut self, _ctx: &Context, _point: usize, _run: u64, _t: &Trace) -> io::Result<()> {
        Ok(())
    }
    /// After the batch.
    fn finish(&mut self, ctx: &Context, done: &Finished) -> io::Result<()>;
}

/// The built-in exporters, in writing order.
fn builtin() -> Vec<Box<dyn Exporter>> {
    vec![
        Box::new(record::Record),
        Box::new(runs_csv::RunsCsv::default()),
        Box::new(summary_json::SummaryJson),
        Box::new(summary_csv::SummaryCsv),
        Box::new(traces::Traces::default()),
    ]
}

/// The exporters of a batch, in writing order: the built-in ones, then a
/// program's ([`Registry::exporter`]) in their order of registration.
pub fn exporters() -> Vec<Box<dyn Exporter>> {
    exporters_of(registry::installed())
}

/// The built-in exporters and those registered in `r`.
fn exporters_of(r: &Registry) -> Vec<Box<dyn Exporter>> {
    let mut all = builtin();
    all.extend(registered(r).map(|e| (e.0)()));
    all
}

/// A program's output format: it builds a fresh exporter for each batch.
struct Registered(fn() -> Box<dyn Exporter>);

fn registered(r: &Registry) -> impl Iterator<Item = &Registered> {
    r.upper
        .iter()
        .filter_map(|m| m.downcast_ref::<Registered>())
}

impl Registry {
    /// Registers output format `E`: every batch (`run`, `merge`, the
    /// Python package) writes through a fresh `E::default()` after the
    /// built-in exporters, and `--force` clears the files it
    /// [owns](Exporter::owns).
    ///
    /// # Panics
    /// If `E` owns a file or folder that a built-in or registered
    /// exporter owns already: two formats would write over each other.
    pub fn exporter<E: Exporter + Default + 'static>(mut self) -> Self {
        fn build<E: Exporter + Default + 'static>() -> Box<dyn Exporter> {
            Box::new(E::default())
        }
        let existing = exporters_of(&self);
        let taken: Vec<&str> = existing.iter().flat_map(|e| e.owns().to_vec()).collect();
        if let Some(clash) = E::default().owns().iter().find(|f| taken.contains(f)) {
            panic!("an exporter owning `{clash}` exists already");
        }
        self.upper.push(Box::new(Registered(build::<E>)));
        self
    }
}

/// Every file and folder this tool writes into an output folder.
pub fn owned() -> Vec<&'static str> {
    exporters().iter().flat_map(|e| e.owns().to_vec()).collect()
}

/// Number formatting: the shortest digits that round-trip, positional for
/// 1e-5 ≤ |x| < 1e15 (integers without a fraction), scientific outside;
/// undefined or non-finite → empty.
pub fn num(v: Option<f64>) -> String {
    let mut s = String::new();
    num_into(&mut s, v);
    s
}

/// [`num`] written into `out` (cleared first), reusing its allocation.
///
/// Integers go through `itoa` and the other values below 1e15 through
/// `ryu`, whose output there is the standard library's `{}` (from 1e-5 on)
/// and `{:e}` (below) byte for byte (the shortest round-trip digits
/// closest to the value; tested) at a fraction of the cost: one row of
/// runs.csv formats about thirty numbers. The one
/// difference, two candidates equally close (ryu rounds half to even, the
/// standard library half up), needs a value with a short exact expansion,
/// which `may_tie` sends to the standard library.
pub fn num_into(out: &mut String, v: Option<f64>) {
    use std::fmt::Write;
    out.clear();
    match v {
        Some(x) if x.is_finite() => {
            if x == x.trunc() && x.abs() < 1e15 {
                out.push_str(itoa::Buffer::new().format(x as i64));
            } else if x.abs() < 1e15 && !may_tie(x) {
                // Positional from 1e-5 on, scientific below, as the
                // two branches below.
                out.push_str(ryu::Buffer::new().format_finite(x));
            } else if x.abs() >= 1e-5 && x.abs() < 1e15 {
                // Writing into a String cannot fail.
                let _ = write!(out, "{x}");
            } else {
                let _ = write!(out, "{x:e}");
            }
        }
        _ => {}
    }
}

/// Whether two shortest digit strings can be equally close to `x` (finite,
/// not an integer): only when its exact decimal expansion has at most 18
/// significant digits. x = m·2^e with m odd has exactly −e digits after
/// the point; below 1, at most ⌈−E·log₁₀2⌉ + 1 of them are leading zeros
/// (2^E ≤ |x|), so the expansion has at least −e minus that many.
fn may_tie(x: f64) -> bool {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1 << 52) - 1);
    let (m, e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1 << 52), biased - 1075)
    };
    let after_point = -(e + m.trailing_zeros() as i32);
    // E = ⌊log₂|x|⌋.
    let big_e = e + 63 - m.leading_zeros() as i32;
    let zeros = if big_e < 0 {
        (-big_e * 30103 + 99_999) / 100_000 + 1
    } else {
        0
    };
    after_point - zeros <= 18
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

/// The temp file next to `path` that an atomic write goes through.
pub(crate) fn tmp_path(path: &Path) -> PathBuf {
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
/// one unless `force`, in which case this tool's own outputs (and the temp
/// files a killed run of it left) are removed first (nothing else in the
/// folder is touched). `force_is` is how the caller's front end says force
/// (`--force`, `force=True`), for the refusal's message.
pub fn prepare_dir(dir: &Path, force: bool, force_is: &str) -> Result<(), String> {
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
                "{}: output folder exists and is not empty; pass {force_is} to replace its results or choose another output folder",
                dir.display()
            ));
        }
        let owned_names: Vec<String> = owned()
            .into_iter()
            .chain(["summary.txt"])
            .map(String::from)
            .collect();
        // Temporary files a killed run of this tool left behind
        // (`runs.csv.tmp-PID`: the atomic writes' temp files).
        let stale: Vec<String> = fs::read_dir(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|name| {
                name.rsplit_once(".tmp-").is_some_and(|(file, pid)| {
                    !pid.is_empty()
                        && pid.bytes().all(|b| b.is_ascii_digit())
                        && owned_names.iter().any(|o| o == file)
                })
            })
            .collect();
        for name in owned_names.iter().chain(&stale) {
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

/// The quantiles 0 %, 0.5 %, …, 100 % of sorted values (an ECDF drawn
/// with a bounded number of points; empty for no values).
pub(crate) fn ecdf_grid(sorted: &[f64]) -> Vec<f64> {
    (0..=ECDF_STEPS)
        .filter_map(|s| quantile_sorted(sorted, s as f64 / ECDF_STEPS as f64))
        .collect()
}

/// Aggregates of one point, computed once for every output.
pub struct PointReport {
    /// Swept parameters.
    pub params: Vec<(String, Value)>,
    /// Runs.
    pub runs: u64,
    /// Successes.
    pub successes: u64,
    /// Per metric, in [`RunMetrics::NAMES`] order.
    pub metrics: Vec<Summary>,
    /// Quantile grids (0 %, 0.5 %, …, 100 %) of rendezvous_time and
    /// arrival_spread, for the ECDF figure.
    pub ecdf: [Vec<f64>; 2],
}

impl PointReport {
    /// From a point's accumulation.
    pub fn new(point: &Point, agg: &PointAgg) -> PointReport {
        let ecdf_of = ["rendezvous_time", "arrival_spread"]
            .map(|name| RunMetrics::NAMES.iter().position(|m| *m == name));
        let mut ecdf: [Vec<f64>; 2] = Default::default();
        let metrics = agg
            .values
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let mut sorted = v.clone();
                let summary = summarize(&mut sorted); // sorts `sorted`
                if let Some(k) = ecdf_of.iter().position(|e| *e == Some(i)) {
                    ecdf[k] = ecdf_grid(&sorted);
                }
                summary
            })
            .collect();
        PointReport {
            params: point.params.clone(),
            runs: agg.runs,
            successes: agg.successes,
            metrics,
            ecdf,
        }
    }

    /// Success rate; `None` for a point with no runs (an interrupted
    /// batch's points that never ran have no statistics, not a rate of 0).
    pub fn success_rate(&self) -> Option<f64> {
        (self.runs > 0).then(|| self.successes as f64 / self.runs as f64)
    }

    /// Wilson 95 % interval of the success rate (`None` with no runs).
    pub fn success_ci95(&self) -> Option<[f64; 2]> {
        crate::stats::wilson(self.successes, self.runs)
    }

    /// A metric's summary by name.
    pub fn metric(&self, name: &str) -> Summary {
        RunMetrics::NAMES
            .iter()
            .position(|m| *m == name)
            .map(|i| self.metrics[i])
            .unwrap_or_default()
    }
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

#[cfg(test)]
mod tests {
    use super::*;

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

    /// The fast formatters write what the standard library's `{}` and
    /// `{:e}` wrote before them (runs.csv stays byte-identical): random bit
    /// patterns from the smallest subnormal to 1e15, values with few
    /// digits, integers and their neighbours, short exact expansions (where
    /// two shortest candidates can tie), and the ranges' ends.
    #[test]
    fn fast_formatting_is_the_standard_formatting() {
        use rand::{RngExt, SeedableRng};
        let std_form = |x: f64| {
            if x == x.trunc() && x.abs() < 1e15 {
                format!("{}", x as i64)
            } else if x.abs() >= 1e-5 && x.abs() < 1e15 {
                format!("{x}")
            } else {
                format!("{x:e}")
            }
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (lo, hi) = (1u64, 1e15f64.to_bits());
        let mut xs: Vec<f64> = (0..300_000)
            .map(|_| f64::from_bits(rng.random_range(lo..hi)))
            .collect();
        for _ in 0..100_000 {
            let digits = f64::from(rng.random_range(1..100_000u32));
            let x = digits * 10f64.powi(rng.random_range(-9..10));
            xs.extend([x, x.next_up(), x.next_down()]);
        }
        // Short exact expansions, where ties happen (968043305896801.25
        // lies halfway between two 16-digit strings).
        for _ in 0..100_000 {
            let k = rng.random_range(1u64..1 << 50) as f64;
            let f = f64::from(rng.random_range(1..64u32)) / 64.0;
            xs.extend([k + f, (k + f) / 2f64.powi(rng.random_range(0..200))]);
        }
        xs.extend([
            968043305896801.0 + 0.25,
            1e-5,
            1e-5f64.next_up(),
            1e15f64.next_down(),
        ]);
        xs.extend([
            0.1,
            0.3,
            2.0 / 3.0,
            12.5,
            0.25,
            5e-324,
            1e-7,
            2f64.powi(-20),
        ]);
        xs.extend([1e15, -1e15, 9.5e14, 4503599627370497.0, 12345.0, -7.0]);
        let mut out = String::new();
        for x in xs.iter().flat_map(|&x| [x, -x]) {
            num_into(&mut out, Some(x));
            assert_eq!(out, std_form(x), "{x:e}");
        }
    }

    #[test]
    fn owned_files_are_the_registered_exporters_files() {
        let owned = owned();
        for f in [
            "experiment.json",
            "runs.csv",
            "metrics.csv",
            "summary.json",
            "summary.csv",
            "traces",
            "plots",
        ] {
            assert!(owned.contains(&f), "{f}");
        }
    }
}
