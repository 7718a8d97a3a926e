//! One run over the ns-3 transport (docs/reference/ns3.md), reused runner
//! and bridge: ns3-all-to-all-10 as shipped, and its fleet undisturbed
//! with t_f0 = 42 s, so that every run has 20 rounds of 10 broadcasts.
//! Without ns-3 there is nothing to measure (a note says so).

use criterion::{Criterion, criterion_group, criterion_main};
use rendezvous::experiment::Document;
use rendezvous::protocol::{RunId, Runner};
use std::hint::black_box;
use std::path::Path;

fn ns3(c: &mut Criterion) {
    if let Err(e) = rendezvous::network::transport::ns3::bridge_program() {
        eprintln!("ns-3 benchmarks skipped: {e}");
        return;
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/ns3-all-to-all-10.json");
    let mut g = c.benchmark_group("ns3-one-run");
    g.sample_size(20);
    let cases: [(&str, &[(&str, serde_json::Value)]); 2] = [
        ("ns3-all-to-all-10", &[]),
        (
            "10-agents-20-rounds",
            &[
                ("protocol.tf0", serde_json::json!(42)),
                ("disturbance", serde_json::json!({"model": "none"})),
            ],
        ),
    ];
    for (name, patches) in cases {
        let mut doc = Document::load(&path).unwrap();
        for (p, v) in patches {
            doc.patch(p, v.clone(), "bench").unwrap();
        }
        let points = doc.points().unwrap();
        let (sc, seed) = (&points[0].scenario, points[0].seed);
        let mut r = Runner::new(sc);
        let mut i = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                black_box(r.run(RunId { seed, run: i }, &mut ()))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, ns3);
criterion_main!(benches);
