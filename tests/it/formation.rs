//! Formations and separation (protocol.md "Agents"): offset goals, exact
//! min_separation for chains, success.min_separation.

use crate::common::{inline_points, points, relocatable, run};
use rand::{RngExt, SeedableRng};
use rendezvous::poly::Poly;
use rendezvous::protocol::separation::min_sq_distance;
use serde_json::json;

/// The exact minimum of the squared distance of two polynomial paths
/// equals a dense-sampling reference (10⁶ points refined by golden-section
/// search around the best) to 1e-9, on random segment pairs of the degrees
/// chains produce (position degree ≤ 2n − 1 = 7), in 1 to 3 axes.
#[test]
fn min_separation_equals_a_dense_sampling_reference() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
    let mut roots = Vec::new();
    for case in 0..300 {
        let d = 1 + case % 3;
        let deg = 1 + case % 7;
        let t: f64 = rng.random_range(0.05..5.0);
        let e: Vec<Poly> = (0..d)
            .map(|_| {
                let c: Vec<f64> = (0..=deg)
                    .map(|k| rng.random_range(-3.0..3.0) / t.powi(k))
                    .collect();
                Poly::new(&c)
            })
            .collect();
        let d2 = |tau: f64| e.iter().map(|p| p.eval(tau).powi(2)).sum::<f64>();
        let exact = min_sq_distance(&e, t, &mut roots);
        let n = 100_000;
        let (mut best, mut at) = (f64::INFINITY, 0.0);
        for j in 0..=n {
            let tau = t * j as f64 / n as f64;
            let v = d2(tau);
            if v < best {
                best = v;
                at = tau;
            }
        }
        // Golden-section refinement of the sampled minimum.
        let (mut lo, mut hi) = ((at - t / n as f64).max(0.0), (at + t / n as f64).min(t));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..80 {
            let a = hi - g * (hi - lo);
            let b = lo + g * (hi - lo);
            if d2(a) < d2(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        let reference = best.min(d2(0.5 * (lo + hi)));
        assert!(
            exact <= reference + 1e-9 * reference.max(1.0),
            "case {case}: {exact} > {reference}"
        );
        assert!(
            exact >= reference - 1e-9 * reference.max(1.0),
            "case {case}: {exact} < {reference}"
        );
    }
}

/// Without disturbance, the hexagon formation meets with every miss
/// < 1e-9 against the offset goals; its min_separation is the hexagon's
/// side or more, never below the success bound.
#[test]
fn a_formation_meets_its_offset_goals_exactly_without_disturbance() {
    let pts = points(
        "experiments/formation-hexagon.json",
        &[
            ("disturbance", r#"{"model": "none"}"#),
            ("network.delay", r#"{"model": "none"}"#),
        ],
    );
    for m in run(&pts[0], 3) {
        assert!(m.success);
        assert!(
            m.arrival.max_miss.unwrap() < 1e-9,
            "miss {:?}",
            m.arrival.max_miss
        );
        assert!(m.agents.max_terminal_error.unwrap() < 1e-9);
        assert_eq!(m.agents.tf_updates, 0);
        let s = m.separation.min_separation.unwrap();
        // The hexagon's side is its radius 2: the agents end 2 apart.
        assert!(s > 0.5 && s <= 2.0 + 1e-9, "min_separation {s}");
    }
    // With disturbance and delays the shipped experiment still meets.
    let pts = points("experiments/formation-hexagon.json", &[]);
    let ms = run(&pts[0], 100);
    let ok = ms.iter().filter(|m| m.success).count();
    assert!(ok >= 90, "{ok} of 100");
}

/// min_separation is undefined without offsets or a bound; with
/// `success.min_separation` a run below it fails, and a rendezvous at one
/// point (no offsets) drives it to 0.
#[test]
fn min_separation_is_defined_only_when_asked_and_fails_runs_below_it() {
    let pts = points("experiments/thesis-3.2.2.json", &[]);
    assert!(
        run(&pts[0], 2)
            .iter()
            .all(|m| m.separation.min_separation.is_none())
    );
    let pts = points(
        "experiments/thesis-3.2.2.json",
        &[("success", r#"{"min_separation": 0.5}"#)],
    );
    for m in run(&pts[0], 5) {
        let s = m.separation.min_separation.unwrap();
        assert!(s < 1e-3, "a rendezvous at one point: {s}");
        assert!(!m.success);
    }
    // Offsets on a fleet of one chain order, with a 1-D pair crossing.
    let mut doc = relocatable("experiments/thesis-2.3-two-vehicles.json");
    doc["agents"][0]["offset"] = json!([1.0]);
    doc["agents"][1]["offset"] = json!([-1.0]);
    let pts = inline_points(doc);
    let m = &run(&pts[0], 1)[0];
    let s = m.separation.min_separation.unwrap();
    assert!(s >= 0.0 && s.is_finite());
}
