//! Hold-model event storm: pop the earliest event, push one at a random
//! later time, at queue sizes 10, 1 000 and 100 000 — through the kernel's
//! [`Queue`] (agent timer slots rescheduled in place) and through a bare
//! `BinaryHeap<(time, seq)>` in the same group. The ratio is the kernel's
//! overhead.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::RngExt;
use rendezvous::kernel::{Queue, Slot};
use rendezvous::rng::{Purpose, stream};
use rendezvous::time::Time;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::hint::black_box;

const OPS: usize = 100_000;

fn increments() -> Vec<f64> {
    let mut rng = stream(1, 0, Purpose::Network, 0);
    (0..1 << 16)
        .map(|_| -rng.random::<f64>().max(1e-12).ln())
        .collect()
}

fn storm(c: &mut Criterion) {
    let inc = increments();
    let mask = inc.len() - 1;
    let mut g = c.benchmark_group("hold-storm");
    g.throughput(Throughput::Elements(OPS as u64));
    for size in [10usize, 1_000, 100_000] {
        g.bench_with_input(BenchmarkId::new("kernel", size), &size, |b, &size| {
            let mut q = Queue::new();
            for i in 0..size {
                q.schedule(Slot::Arrival(i as u32), Time(inc[i & mask]), i as u32);
            }
            let mut k = size;
            b.iter(|| {
                for _ in 0..OPS {
                    let (slot, key) = q.pop().unwrap();
                    let Slot::Arrival(i) = slot else {
                        unreachable!()
                    };
                    k += 1;
                    q.schedule(slot, Time(key.time().0 + inc[k & mask]), i);
                }
                black_box(q.len())
            });
        });
        g.bench_with_input(BenchmarkId::new("binary-heap", size), &size, |b, &size| {
            let mut h = BinaryHeap::with_capacity(size);
            for i in 0..size {
                h.push(Reverse((Time(inc[i & mask]), i as u64)));
            }
            let mut k = size;
            b.iter(|| {
                for _ in 0..OPS {
                    let Reverse((t, _)) = h.pop().unwrap();
                    k += 1;
                    h.push(Reverse((Time(t.0 + inc[k & mask]), k as u64)));
                }
                black_box(h.len())
            });
        });
    }
    g.finish();
}

criterion_group!(benches, storm);
criterion_main!(benches);
