//! Shared helpers: loading shipped experiments with patches, running them.

use rendezvous::experiment::{Document, Point, parse_value};
use rendezvous::metrics::RunMetrics;
use rendezvous::sim::Runner;
use rendezvous::trace::Recorder;
use std::path::{Path, PathBuf};

/// The crate root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every shipped experiment file except the `scale-*` benchmarks, sorted.
pub fn shipped() -> Vec<PathBuf> {
    all_shipped()
        .into_iter()
        .filter(|p| {
            !p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("scale-")
        })
        .collect()
}

/// Every shipped experiment file, sorted.
pub fn all_shipped() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("experiments"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    v
}

/// Loads an experiment (path relative to the crate root) with `--set`-style patches.
pub fn points(path: impl AsRef<Path>, patches: &[(&str, &str)]) -> Vec<Point> {
    let path = root().join(path);
    let mut doc = Document::load(&path).unwrap();
    for (p, v) in patches {
        doc.patch(p, parse_value(v), "test").unwrap();
    }
    doc.points().unwrap()
}

/// Runs `runs` runs of a point, optionally recording run 0.
pub fn run(point: &Point, runs: u64) -> Vec<RunMetrics> {
    let mut r = Runner::new(&point.scenario);
    (0..runs).map(|i| r.run(&point.scenario, i, None)).collect()
}

/// Runs one traced run.
pub fn traced(point: &Point, run: u64) -> (RunMetrics, Recorder, Runner) {
    let mut r = Runner::new(&point.scenario);
    let mut rec = Recorder::default();
    let m = r.run(&point.scenario, run, Some(&mut rec));
    (m, rec, r)
}

/// Patches that switch disturbance and delays (and losses) off.
pub const QUIET: [(&str, &str); 3] = [
    ("disturbance", r#"{"model": "none"}"#),
    ("network.delay", r#"{"model": "none"}"#),
    ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
];
