//! The native half of the `rendezvous` Python package: thin calls into the
//! application layer ([`rendezvous::app`]) that the command line uses, so a
//! run from Python writes exactly what `rendezvous run` writes. The Python
//! half (`rendezvous/__init__.py`) turns arguments into these calls and the
//! output folder into DataFrames.
//!
//! Bad input raises `rendezvous.InputError` (file, JSON path, message, as
//! the command line prints them); a panic is caught and raised as
//! `RuntimeError`, never unwound into Python.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use rendezvous::app::{self, Arg, Patch};
use rendezvous::experiment::{Document, InputError};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// How often the waiting thread looks for Ctrl-C while a batch runs.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Who argument errors blame.
const ARGUMENTS: &str = "arguments";

/// `rendezvous.InputError(message, file, path, msg)`.
fn input_error(py: Python<'_>, e: &InputError) -> PyErr {
    let made = py
        .import("rendezvous._errors")
        .and_then(|m| m.getattr("InputError"))
        .and_then(|cls| cls.call1((e.to_string(), &e.file, &e.path, &e.msg)));
    match made {
        Ok(obj) => PyErr::from_value(obj),
        Err(err) => err,
    }
}

/// An application error as an [`InputError`] in Python's argument names.
fn app_input(e: app::Error) -> InputError {
    match e {
        app::Error::Input(e) => e,
        app::Error::Arg(app::ArgError { arg, msg }) => {
            let path = match arg {
                Arg::Runs => "runs".to_string(),
                Arg::Threads => "threads".to_string(),
                Arg::Trace => "trace".to_string(),
                Arg::TraceRun(p, r) => format!("trace_runs.({p}, {r})"),
            };
            InputError::new(ARGUMENTS, path, msg)
        }
    }
}

/// Runs `f`, turning a panic into `RuntimeError`.
fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| Err(panicked(&*p)))
}

fn panicked(p: &(dyn std::any::Any + Send)) -> PyErr {
    let what = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_default();
    PyRuntimeError::new_err(format!("internal error (please report it): {what}"))
}

/// The experiment from a file path or from a JSON document (relative model
/// paths against `base`), with `set` patches and overrides applied.
fn load(
    path: Option<&str>,
    document: Option<&str>,
    base: &str,
    set: &[(String, String)],
    runs: Option<u64>,
    seed: Option<u64>,
) -> Result<Document, InputError> {
    let doc = match (path, document) {
        (Some(p), _) => Document::load(Path::new(p))?,
        (None, Some(text)) => {
            let value = serde_json::from_str(text)
                .map_err(|e| InputError::new(ARGUMENTS, "experiment", e.to_string()))?;
            Document::from_value(value, "experiment (dict)", Path::new(base))?
        }
        (None, None) => {
            return Err(InputError::new(
                ARGUMENTS,
                "experiment",
                "expected a path or a dict",
            ));
        }
    };
    let mut patches = Vec::with_capacity(set.len());
    for (path, value) in set {
        let value = serde_json::from_str(value)
            .map_err(|e| InputError::new("set", path.as_str(), e.to_string()))?;
        patches.push(Patch {
            path: path.clone(),
            value,
            origin: "set".into(),
        });
    }
    app::load(doc, &patches, runs, seed, ARGUMENTS).map_err(app_input)
}

/// Checks an experiment; returns the resolved document as JSON text.
#[pyfunction]
#[pyo3(signature = (path, document, base, set))]
fn validate(
    py: Python<'_>,
    path: Option<String>,
    document: Option<String>,
    base: String,
    set: Vec<(String, String)>,
) -> PyResult<String> {
    guarded(|| {
        let resolved = load(
            path.as_deref(),
            document.as_deref(),
            &base,
            &set,
            None,
            None,
        )
        .and_then(|doc| doc.resolved(&doc.points()?));
        match resolved {
            Ok(v) => Ok(v.to_string()),
            Err(e) => Err(input_error(py, &e)),
        }
    })
}

/// Runs an experiment into the folder `out` (as `rendezvous run --out`)
/// with the GIL released; returns whether every run finished. Ctrl-C
/// stops the batch (a run under way is abandoned), leaves the finished
/// runs written with `complete: false`, and raises KeyboardInterrupt.
/// `progress` draws the command line's bar on the terminal; `report`, when
/// given, is called on the calling thread as `report(done, total)` each
/// time the count of finished runs changes (at most every 50 ms); an
/// exception it raises stops the batch like Ctrl-C.
#[pyfunction]
#[pyo3(signature = (path, document, base, set, runs, seed, threads, trace, trace_runs, out, force, progress, command, report=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    path: Option<String>,
    document: Option<String>,
    base: String,
    set: Vec<(String, String)>,
    runs: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    trace: u64,
    trace_runs: Vec<(usize, u64)>,
    out: String,
    force: bool,
    progress: bool,
    command: Vec<String>,
    report: Option<Py<PyAny>>,
) -> PyResult<bool> {
    guarded(|| {
        let request = app::Request {
            threads,
            shard: Default::default(),
            trace,
            trace_runs,
        };
        let inv = load(
            path.as_deref(),
            document.as_deref(),
            &base,
            &set,
            runs,
            seed,
        )
        .and_then(|doc| app::prepare(doc, request).map_err(app_input))
        .map_err(|e| input_error(py, &e))?;
        let dir = Path::new(&out);
        rendezvous::output::prepare_dir(dir, force, "force=True")
            .map_err(|msg| input_error(py, &InputError::new(ARGUMENTS, "out", msg)))?;
        let total = app::total_runs(&inv);
        let bar = progress.then(|| app::progress_bar(total));
        let finished = AtomicU64::new(0);
        let show = |done: u64| {
            finished.store(done, Ordering::Relaxed);
            if let Some(b) = &bar {
                b.set_position(done);
            }
        };
        let interrupt = AtomicBool::new(false);
        let waiter = std::thread::current();
        let (written, signal) = std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r = catch_unwind(AssertUnwindSafe(|| {
                    app::write(&inv, dir, &command, Some(&interrupt), Some(&show))
                }));
                waiter.unpark();
                r
            });
            let mut signal = None;
            let mut reported = None;
            let mut tell = |signal: &mut Option<PyErr>| {
                let done = finished.load(Ordering::Relaxed);
                if let Some(f) = &report
                    && signal.is_none()
                    && reported != Some(done)
                {
                    reported = Some(done);
                    if let Err(e) = f.call1(py, (done, total)) {
                        interrupt.store(true, Ordering::SeqCst);
                        *signal = Some(e);
                    }
                }
            };
            tell(&mut signal);
            while !worker.is_finished() {
                py.detach(|| std::thread::park_timeout(SIGNAL_POLL));
                if signal.is_none()
                    && let Err(e) = py.check_signals()
                {
                    interrupt.store(true, Ordering::SeqCst);
                    signal = Some(e);
                }
                tell(&mut signal);
            }
            let joined = worker.join();
            tell(&mut signal);
            (joined, signal)
        });
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        if let Some(e) = signal {
            return Err(e);
        }
        match written {
            Ok(Ok(Ok(w))) => Ok(w.result.complete),
            Ok(Ok(Err(e))) => Err(PyErr::from(e)),
            Ok(Err(p)) | Err(p) => Err(panicked(&*p)),
        }
    })
}

/// Replays a rounds file (`path`) or document (JSON `text`); returns the
/// result as JSON text.
#[pyfunction]
#[pyo3(signature = (path, text))]
fn fuse(py: Python<'_>, path: Option<String>, text: Option<String>) -> PyResult<String> {
    use rendezvous::protocol::fuse;
    guarded(|| {
        let input = match (&path, &text) {
            (Some(p), _) => fuse::read(Path::new(p)),
            (None, Some(t)) => fuse::parse(t, "rounds (dict)"),
            (None, None) => Err(InputError::new(
                ARGUMENTS,
                "rounds",
                "expected a path or a dict",
            )),
        }
        .map_err(|e| input_error(py, &e))?;
        serde_json::to_string(&fuse::replay(&input))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    })
}

/// The JSON Schema of experiment and model files, as JSON text.
#[pyfunction]
fn schema() -> PyResult<String> {
    guarded(|| Ok(rendezvous::experiment::schema::experiment_schema().to_string()))
}

/// The native module `rendezvous._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(fuse, m)?)?;
    m.add_function(wrap_pyfunction!(schema, m)?)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    let real: Vec<&str> = rendezvous::metrics::RunMetrics::NAMES
        .iter()
        .zip(rendezvous::metrics::RunMetrics::REAL)
        .filter_map(|(n, r)| r.then_some(*n))
        .collect();
    m.add("REAL_METRICS", real)?;
    let counts: Vec<&str> = rendezvous::metrics::RunMetrics::NAMES
        .iter()
        .zip(rendezvous::metrics::RunMetrics::REAL)
        .filter_map(|(n, r)| (!r).then_some(*n))
        .collect();
    m.add("COUNT_METRICS", counts)?;
    Ok(())
}
