//! One run of thesis-3.1.2-all-to-all and of thesis-3.2.3b (reused runner),
//! a 10 000-run batch on 1 and 2 threads (runs per second), and one run of
//! the thesis-3.2.2 protocol with its triple integrators as a 6-state LTI
//! plant (protocol.md "Agents") under the `plan` and `held-input` estimators, beside
//! the chain fast path with the same estimators; and one run under actuator
//! limits beside the same run without them (issue 34 item 5's targets):
//! lti-quadrotor-moving-target at u_max 100 (never binds) and 0.395 (half
//! its unconstrained p50 peak), thesis-3.1.1 at 100, 0.1 and 0.01.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rendezvous::batch::{Options, Shard, execute};
use rendezvous::experiment::{Batch, Document, Point};
use rendezvous::protocol::{RunId, Runner};
use std::hint::black_box;
use std::path::Path;

fn load(name: &str) -> (Batch, Vec<Point>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments")
        .join(name);
    let doc = Document::load(&path).unwrap();
    (doc.batch().unwrap(), doc.points().unwrap())
}

fn one_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("one-run");
    for name in ["thesis-3.1.2-all-to-all.json", "thesis-3.2.3b.json"] {
        let (_, p) = load(name);
        let sc = &p[0].scenario;
        let seed = p[0].seed;
        let mut r = Runner::new(sc);
        let mut i = 0u64;
        g.bench_function(name.trim_end_matches(".json"), |b| {
            b.iter(|| {
                i += 1;
                black_box(r.run(RunId { seed, run: i }, &mut ()))
            })
        });
    }
    g.finish();
}

fn batch(c: &mut Criterion) {
    let mut g = c.benchmark_group("batch-10000");
    g.sample_size(10);
    g.throughput(Throughput::Elements(10_000));
    let (mut batch, p) = load("thesis-3.1.2-all-to-all.json");
    batch.runs = 10_000;
    for threads in [1usize, 2] {
        g.bench_with_input(
            BenchmarkId::new("thesis-3.1.2-all-to-all", threads),
            &threads,
            |b, &t| {
                let opts = Options {
                    threads: t,
                    shard: Shard::default(),
                    interrupt: None,
                    progress: None,
                    tracing: Default::default(),
                };
                b.iter(|| {
                    let r = execute(&batch, &p, &opts, |_, _, _, _| Ok::<(), ()>(())).unwrap();
                    black_box(r.events)
                })
            },
        );
    }
    g.finish();
}

fn lti(c: &mut Criterion) {
    let mut g = c.benchmark_group("lti-thesis-3.2.2");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/thesis-3.2.2.json");
    for plant in ["chain", "lti"] {
        for est in ["plan", "held-input"] {
            let mut doc = Document::load(&path).unwrap();
            doc.patch("protocol.estimator", serde_json::json!(est), "bench")
                .unwrap();
            if plant == "lti" {
                let m = Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("models/dynamics/triple-integrator-2d-lti.json");
                let model: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(m).unwrap()).unwrap();
                doc.patch("dynamics", model, "bench").unwrap();
            }
            let p = doc.points().unwrap();
            let sc = &p[0].scenario;
            let seed = p[0].seed;
            let mut r = Runner::new(sc);
            let mut i = 0u64;
            g.bench_function(format!("{plant}-{est}"), |b| {
                b.iter(|| {
                    i += 1;
                    black_box(r.run(RunId { seed, run: i }, &mut ()))
                })
            });
        }
    }
    g.finish();
}

fn actuation(c: &mut Criterion) {
    let mut g = c.benchmark_group("actuation");
    g.throughput(Throughput::Elements(16));
    let cases: [(&str, &[Option<f64>]); 2] = [
        (
            "lti-quadrotor-moving-target",
            &[None, Some(100.0), Some(0.395)],
        ),
        ("thesis-3.1.1", &[None, Some(100.0), Some(0.1), Some(0.01)]),
    ];
    for (name, limits) in cases {
        for &u in limits {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("experiments")
                .join(format!("{name}.json"));
            let mut doc = Document::load(&path).unwrap();
            if let Some(u) = u {
                doc.patch("actuation", serde_json::json!({ "u_max": u }), "bench")
                    .unwrap();
            }
            let p = doc.points().unwrap();
            let sc = &p[0].scenario;
            let seed = p[0].seed;
            let mut r = Runner::new(sc);
            let label = u.map_or("unlimited".to_string(), |u| format!("u_max-{u}"));
            // The same 16 runs every iteration: their costs differ widely,
            // and two builds must be timed on the same work.
            g.bench_function(format!("{name}/{label}"), |b| {
                b.iter(|| {
                    for run in 0..16 {
                        black_box(r.run(RunId { seed, run }, &mut ()));
                    }
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, one_run, batch, lti, actuation);
criterion_main!(benches);
