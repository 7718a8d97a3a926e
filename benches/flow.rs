//! The exact polynomial advance against a fixed-step RK4 of the same closed
//! loop (triple integrator, minimum-energy replanning every Δu = 0.4 s over
//! 20 s) at dt = Δu/10, Δu/100, Δu/1000: time per simulated second, and the
//! max state error of RK4 against the exact flow (printed once per dt).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rendezvous::dynamics::{AxisState, Chain, MAX_ORDER};
use rendezvous::poly::Poly;
use std::hint::black_box;

const DU: f64 = 0.4;
const TF: f64 = 20.0;
const STEPS: usize = 50; // control intervals

fn exact(chain: &Chain) -> AxisState {
    let mut x: AxisState = [10.0, 0.0, 0.0, 0.0];
    for j in 0..STEPS {
        let t = j as f64 * DU;
        let (u, _) = chain.plan(&x, &[0.0; MAX_ORDER], TF - t);
        x = chain.flow(&x, &u, DU);
    }
    x
}

fn rk4(chain: &Chain, dt: f64, err: &mut f64) -> AxisState {
    let n = chain.order();
    let mut x: AxisState = [10.0, 0.0, 0.0, 0.0];
    let per = (DU / dt).round() as usize;
    let f = |x: &AxisState, u: f64| {
        let mut d = [0.0; MAX_ORDER];
        d[..n - 1].copy_from_slice(&x[1..n]);
        d[n - 1] = u;
        d
    };
    let add = |x: &AxisState, k: &AxisState, h: f64| {
        let mut y = *x;
        for i in 0..n {
            y[i] += h * k[i];
        }
        y
    };
    for j in 0..STEPS {
        let t = j as f64 * DU;
        let (u, _): (Poly, f64) = chain.plan(&x, &[0.0; MAX_ORDER], TF - t);
        let start = x;
        for s in 0..per {
            let tau = s as f64 * dt;
            let k1 = f(&x, u.eval(tau));
            let k2 = f(&add(&x, &k1, dt / 2.0), u.eval(tau + dt / 2.0));
            let k3 = f(&add(&x, &k2, dt / 2.0), u.eval(tau + dt / 2.0));
            let k4 = f(&add(&x, &k3, dt), u.eval(tau + dt));
            for i in 0..n {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        let reference = chain.flow(&start, &u, DU);
        for i in 0..n {
            *err = err.max((x[i] - reference[i]).abs());
        }
    }
    x
}

fn flow(c: &mut Criterion) {
    let chain = Chain::new(3);
    let mut g = c.benchmark_group("flow-20s");
    g.bench_function("exact", |b| b.iter(|| black_box(exact(&chain))));
    let final_exact = exact(&chain);
    for div in [10usize, 100, 1000] {
        let dt = DU / div as f64;
        let mut err = 0.0;
        let end = rk4(&chain, dt, &mut err);
        let drift = (0..3)
            .map(|i| (end[i] - final_exact[i]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "rk4 dt = Δu/{div}: max per-interval state error {err:.3e}, final state error {drift:.3e}"
        );
        g.bench_with_input(BenchmarkId::new("rk4", div), &dt, |b, &dt| {
            b.iter(|| {
                let mut e = 0.0;
                black_box(rk4(&chain, dt, &mut e))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, flow);
criterion_main!(benches);
