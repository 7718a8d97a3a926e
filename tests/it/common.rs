//! Shared helpers: loading shipped experiments with patches, running them.

use rendezvous::experiment::{Document, Point, parse_value};
use rendezvous::metrics::RunMetrics;
use rendezvous::observe::trace::Recorder;
use rendezvous::protocol::{RunId, Runner};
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

/// Whether the tests that need ns-3 run: ns-3 is installed and its bridge
/// builds. Without it they are skipped with a note, unless
/// `RENDEZVOUS_REQUIRE_NS3` is set (`.ci/run` sets it after installing
/// ns-3): then a missing ns-3 fails them.
pub fn ns3() -> bool {
    match rendezvous::network::transport::ns3::bridge_program() {
        Ok(_) => true,
        Err(e) if std::env::var_os("RENDEZVOUS_REQUIRE_NS3").is_some() => panic!("{e}"),
        Err(e) => {
            eprintln!("skipped: the ns-3 experiments and tests need ns-3 ({e})");
            false
        }
    }
}

/// Every shipped experiment file, sorted (those naming ns3 only with ns-3).
pub fn all_shipped() -> Vec<PathBuf> {
    let with_ns3 = ns3();
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("experiments"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .filter(|p| with_ns3 || !p.file_name().unwrap().to_string_lossy().contains("ns3"))
        .collect();
    v.sort();
    v
}

/// Loads an experiment (path relative to the crate root) with `--set`-style patches.
pub fn points(path: impl AsRef<Path>, patches: &[(&str, &str)]) -> Vec<Point> {
    let path = root().join(path);
    let mut doc = Document::load(&path).unwrap();
    // A patch that replaces a whole model also drops the sweep axes inside
    // it (the sweep would patch fields the replacement does not have).
    if let Some(sweep) = doc.root.get_mut("sweep").and_then(|s| s.as_object_mut()) {
        sweep.retain(|axis, _| {
            !patches
                .iter()
                .any(|(p, _)| axis.starts_with(&format!("{p}.")))
        });
    }
    for (p, v) in patches {
        doc.patch(p, parse_value(v), "test").unwrap();
    }
    doc.points().unwrap()
}

/// Runs `runs` runs of a point, optionally recording run 0.
pub fn run(point: &Point, runs: u64) -> Vec<RunMetrics> {
    let mut r = Runner::new(&point.scenario);
    (0..runs)
        .map(|run| {
            r.run(
                RunId {
                    seed: point.seed,
                    run,
                },
                &mut (),
            )
        })
        .collect()
}

/// Runs one traced run.
pub fn traced(point: &Point, run: u64) -> (RunMetrics, Recorder, Runner<'_>) {
    let mut r = Runner::new(&point.scenario);
    let mut rec = Recorder::default();
    let m = r.run(
        RunId {
            seed: point.seed,
            run,
        },
        &mut rec,
    );
    (m, rec, r)
}

/// A disturbance that never occurs, and still accepts the `sigma` a
/// disturbance sweep patches in (the `none` model has no fields).
pub const NO_DISTURBANCE: (&str, &str) = (
    "disturbance",
    r#"{"model": "sporadic-multiplicative", "probability": 0, "sigma": 0}"#,
);

/// Patches that switch disturbance and delays (and losses) off.
pub const QUIET: [(&str, &str); 3] = [
    NO_DISTURBANCE,
    ("network.delay", r#"{"model": "none"}"#),
    ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
];

/// The points of an in-memory experiment document (model paths relative
/// to experiments/).
pub fn inline_points(doc: serde_json::Value) -> Vec<Point> {
    Document::from_value(doc, "inline", &root().join("experiments"))
        .unwrap()
        .points()
        .unwrap()
}

/// The validation error of an in-memory experiment document that must be
/// refused (model paths relative to the repository root).
pub fn inline_error(doc: serde_json::Value) -> rendezvous::experiment::InputError {
    Document::from_value(doc, "inline", &root())
        .and_then(|d| d.points())
        .unwrap_err()
}

/// A JSON file's value.
pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A shipped experiment (path relative to the crate root) with its
/// model-file paths made absolute, so the document can be written anywhere.
pub fn relocatable(path: &str) -> serde_json::Value {
    let file = root().join(path);
    let mut doc = read_json(&file);
    let dir = file.parent().unwrap().to_path_buf();
    for key in rendezvous::experiment::MODEL_KEYS {
        if let Some(rel) = doc[key].as_str() {
            doc[key] = serde_json::json!(dir.join(rel).to_string_lossy());
        }
    }
    if let Some(agents) = doc["agents"].as_array_mut() {
        for a in agents {
            if let Some(rel) = a["dynamics"].as_str() {
                a["dynamics"] = serde_json::json!(dir.join(rel).to_string_lossy());
            }
        }
    }
    doc
}

/// The next uniform in [0, 1) of a 64-bit LCG (a cheap, fixed stream for
/// random test cases).
pub fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// Runs' metrics with graph_components cleared (to compare a graph
/// topology with all-to-all, which has no graph), checking that each graph
/// was connected.
pub fn connected(mut m: Vec<RunMetrics>) -> Vec<RunMetrics> {
    for m in &mut m {
        assert_eq!(m.graph.graph_components.take(), Some(1), "{m:?}");
    }
    m
}
