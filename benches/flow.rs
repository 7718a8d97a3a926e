//! The exact polynomial advance against a fixed-step RK4 of the same closed
//! loop: a triple integrator replanning by minimum energy at every control
//! instant (Δu = 0.4 s) over 20 s, with two t_f changes at message-arrival
//! instants off the grid (8.0321 s → t_f 16.0275, 12.4884 s → 15.5). A
//! fixed-step simulator sees an event at its next step boundary; the exact
//! flow sees it when it happens. Reported: time per 20 simulated seconds,
//! and the final-state error of RK4 against the exact flow (printed per dt).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rendezvous::plant::chain::{AxisState, Chain, MAX_ORDER};
use rendezvous::poly::Poly;
use std::hint::black_box;

const DU: f64 = 0.4;
const STEPS: u32 = 50;
/// (time, new t_f): t_f changes at message arrivals.
const CHANGES: [(f64, f64); 2] = [(8.0321, 16.0275), (12.4884, 15.5)];

/// Event times in order: control instants and t_f changes, up to the end.
fn events() -> Vec<(f64, Option<f64>)> {
    let mut ev: Vec<(f64, Option<f64>)> = (0..STEPS).map(|j| (j as f64 * DU, None)).collect();
    ev.extend(CHANGES.iter().map(|&(t, tf)| (t, Some(tf))));
    ev.sort_by(|a, b| a.0.total_cmp(&b.0));
    ev
}

fn tf_at(t: f64) -> f64 {
    CHANGES
        .iter()
        .rev()
        .find(|c| c.0 <= t)
        .map_or(20.0, |c| c.1)
}

/// Exact: advance to each event, replan from the true state.
fn exact(chain: &Chain, ev: &[(f64, Option<f64>)], end: f64) -> AxisState {
    let mut x: AxisState = [10.0, 0.0, 0.0, 0.0];
    let mut t = 0.0;
    let mut u = Poly::zero();
    for &(te, _) in ev.iter().filter(|e| e.0 < end) {
        x = chain.flow(&x, &u, te - t);
        t = te;
        u = chain.plan(&x, &[0.0; MAX_ORDER], tf_at(te) - te).0;
    }
    chain.flow(&x, &u, end - t)
}

/// Fixed-step RK4: events are applied at the first step boundary at or
/// after their time, as a time-stepped simulator does.
fn rk4(chain: &Chain, dt: f64, ev: &[(f64, Option<f64>)], end: f64) -> AxisState {
    let n = chain.order();
    let mut x: AxisState = [10.0, 0.0, 0.0, 0.0];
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
    let steps = (end / dt).round() as u64;
    let mut next = 0;
    let mut u = Poly::zero();
    let mut plan_start = 0.0;
    for s in 0..steps {
        let t = s as f64 * dt;
        let mut replan = false;
        while next < ev.len() && ev[next].0 <= t + 1e-12 {
            replan = true;
            next += 1;
        }
        if replan {
            u = chain.plan(&x, &[0.0; MAX_ORDER], tf_at(t) - t).0;
            plan_start = t;
        }
        let tau = t - plan_start;
        let k1 = f(&x, u.eval(tau));
        let k2 = f(&add(&x, &k1, dt / 2.0), u.eval(tau + dt / 2.0));
        let k3 = f(&add(&x, &k2, dt / 2.0), u.eval(tau + dt / 2.0));
        let k4 = f(&add(&x, &k3, dt), u.eval(tau + dt));
        for i in 0..n {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    x
}

fn flow(c: &mut Criterion) {
    let chain = Chain::new(3);
    let ev = events();
    // Compare at 15.2 s, shortly before the final t_f of 15.5 s.
    let end = 15.2;
    let reference = exact(&chain, &ev, end);
    let mut g = c.benchmark_group("flow-closed-loop");
    g.bench_function("exact", |b| b.iter(|| black_box(exact(&chain, &ev, end))));
    for div in [10u32, 100, 1000] {
        let dt = DU / div as f64;
        let x = rk4(&chain, dt, &ev, end);
        let err = (0..3)
            .map(|i| (x[i] - reference[i]).abs())
            .fold(0.0, f64::max);
        eprintln!("rk4 dt = Δu/{div}: max state error at t = {end} s: {err:.3e}");
        g.bench_with_input(BenchmarkId::new("rk4", div), &dt, |b, &dt| {
            b.iter(|| black_box(rk4(&chain, dt, &ev, end)))
        });
    }
    g.finish();
}

criterion_group!(benches, flow);
criterion_main!(benches);
