//! Time per run and events per second as the fleet grows: all-to-all with
//! N = 10, 100, 1 000, central unit with N = 10, 1 000, 100 000 and a
//! k-nearest graph (k = 8, 2-D grid) with N = 10 000, 100 000, and the
//! complete graph at N = 1 000 beside all-to-all (experiments/scale-*.json).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rendezvous::experiment::Document;
use rendezvous::protocol::{RunId, Runner};
use std::hint::black_box;
use std::path::Path;

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling");
    g.sample_size(10);
    for name in [
        "scale-all-to-all-10",
        "scale-all-to-all-100",
        "scale-all-to-all-1000",
        "scale-central-10",
        "scale-central-1000",
        "scale-central-100000",
        "scale-graph-complete-1000",
        "scale-k-nearest-10000",
        "scale-k-nearest-100000",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("experiments")
            .join(format!("{name}.json"));
        let p = Document::load(&path).unwrap().points().unwrap();
        let sc = &p[0].scenario;
        let id = RunId {
            seed: p[0].seed,
            run: 0,
        };
        let mut r = Runner::new(sc);
        // Throughput in events: measured once (deterministic for run 0).
        let events = r.run(id, &mut ()).agents.events;
        g.throughput(Throughput::Elements(events));
        g.bench_function(name, |b| b.iter(|| black_box(r.run(id, &mut ()))));
    }
    g.finish();
}

criterion_group!(benches, scaling);
criterion_main!(benches);
