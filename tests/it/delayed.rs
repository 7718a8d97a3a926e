//! Protocol variants for delayed and lost messages (protocol.md "Protocol variants"): each default
//! is the thesis protocol exactly; commit delay, late acceptance, age
//! compensation, predictions and adaptive timeouts do what protocol.md "Protocol variants" says.

use crate::common::{points, run, traced};
use rendezvous::experiment::Point;
use rendezvous::metrics::RunMetrics;

const SWEEP332: &str = "experiments/thesis-3.3.2-delay-sweep.json";

fn point0(path: &str, patches: &[(&str, &str)]) -> Point {
    points(path, patches).swap_remove(0)
}

/// Written-out defaults give the same runs as no `delayed` at all, on the
/// all-to-all, central-unit and graph topologies.
#[test]
fn every_default_is_the_thesis_protocol() {
    let defaults = r#"{"commit": "immediate", "late": "drop", "age_compensation": false,
                       "missing": "fallback", "timeout": {"fixed": 0.5}}"#;
    let central = r#"{"topology": "central-unit", "delay": {"model": "folded-normal", "mu": 0.3, "sigma": 0.2236}, "h_max": 0.5}"#;
    let ring = r#"{"topology": "graph", "graph": {"kind": "ring"}, "delay": {"model": "folded-normal", "mu": 0.3, "sigma": 0.2236}, "h_max": 0.5}"#;
    for network in [None, Some(central), Some(ring)] {
        let mut base = Vec::new();
        if let Some(n) = network {
            base.push(("network", n));
        }
        let mut with = base.clone();
        with.push(("protocol.delayed", defaults));
        let a: Vec<RunMetrics> = run(&point0(SWEEP332, &base), 200);
        let b: Vec<RunMetrics> = run(&point0(SWEEP332, &with), 200);
        assert_eq!(a, b, "{network:?}");
        assert!(
            a.iter().any(|m| m.messages.messages_late > 0),
            "the setting has late messages"
        );
    }
}

/// The best variant of the comparison against the thesis protocol where
/// the thesis protocol collapses (μ = 0.8 s > h_max, thesis §3.3.2: 0.06).
#[test]
fn late_accept_with_a_common_commit_survives_delays_past_the_timeout() {
    // Point 6 of the sweep: μ = 0.8 s.
    let at = |patches: &[(&str, &str)]| {
        let p = points(SWEEP332, patches).swap_remove(6);
        assert_eq!(p.params[0].1, serde_json::json!(0.8));
        p
    };
    let thesis = run(&at(&[]), 400);
    let delayed = r#"{"late": "accept", "commit": {"delay": 1.5}}"#;
    let best = run(&at(&[("protocol.delayed", delayed)]), 400);
    let rate = |v: &[RunMetrics]| v.iter().filter(|m| m.success).count() as f64 / v.len() as f64;
    assert!(rate(&thesis) < 0.15, "thesis {}", rate(&thesis));
    assert!(rate(&best) > 0.97, "variant {}", rate(&best));
    let late: u64 = best.iter().map(|m| m.messages.messages_late).sum();
    let applied: u64 = best
        .iter()
        .filter_map(|m| m.delayed.messages_late_applied)
        .sum();
    assert!(applied > 0 && applied <= late, "{applied} of {late}");
    assert!(
        thesis
            .iter()
            .all(|m| m.delayed.messages_late_applied.is_none())
    );
}

/// With zero network delay a commit delay d gives the same first fused
/// t_f as immediate commit, applied d later, equal at every agent.
#[test]
fn a_commit_delay_applies_the_same_value_d_later() {
    let quiet = ("network.delay", r#"{"model": "none"}"#);
    let d = 0.7;
    let commit = format!(r#"{{"commit": {{"delay": {d}}}}}"#);
    let now = point0(SWEEP332, &[quiet]);
    let later = point0(SWEEP332, &[quiet, ("protocol.delayed", &commit)]);
    let mut compared = 0;
    for r in 0..40 {
        let (_, a, _) = traced(&now, r);
        let (_, b, _) = traced(&later, r);
        let Some(first) = a.changes.first() else {
            continue;
        };
        // Immediate: the round instant; every agent ends the instant on
        // the same value.
        let at_round: Vec<_> = a.changes.iter().filter(|c| c.t == first.t).collect();
        let fused = at_round.last().unwrap().new;
        let committed: Vec<_> = b.changes.iter().filter(|c| c.t == first.t + d).collect();
        assert_eq!(
            committed.len(),
            3,
            "run {r}: every agent commits at t_k + d"
        );
        for c in &committed {
            assert_eq!(c.new, fused, "run {r}");
        }
        assert!(b.changes.iter().all(|c| c.t >= first.t + d), "run {r}");
        compared += 1;
    }
    assert!(compared > 10, "{compared} runs with a change");
}

/// A round whose commit instant falls inside an agent's freeze horizon is
/// skipped: with tf0 = 8, Δc = 4 and d = 3.9 the only round (t = 4)
/// commits at 7.9 ≥ 8 − T_freeze, so t_f never moves; d = 1 moves it.
#[test]
fn a_commit_inside_the_freeze_horizon_skips_the_round() {
    let setup = [
        ("protocol.tf0", "8"),
        ("protocol.comm_period", "4"),
        ("protocol.t_freeze", "0.2"),
        ("network.h_max", "2"),
    ];
    let with = |d: &str| {
        let mut p = setup.to_vec();
        let delayed = format!(r#"{{"commit": {{"delay": {d}}}}}"#);
        let delayed: &'static str = Box::leak(delayed.into_boxed_str());
        p.push(("protocol.delayed", delayed));
        run(&point0(SWEEP332, &p), 100)
    };
    let skipped = with("3.9");
    let applied = with("1");
    assert!(skipped.iter().all(|m| m.agents.tf_updates == 0));
    assert!(applied.iter().any(|m| m.agents.tf_updates > 0));
}

/// An adaptive timeout learns a constant delay: with delay 0.7 > h_max =
/// 0.5 only the first round's messages are late.
#[test]
fn an_adaptive_timeout_converges_to_a_constant_delay() {
    let p = [
        ("network.delay", r#"{"model": "constant", "value": 0.7}"#),
        (
            "protocol.delayed",
            r#"{"timeout": {"adaptive": {"quantile": 0.95, "window": 5}}}"#,
        ),
    ];
    let point = point0(SWEEP332, &p);
    for m in run(&point, 20) {
        // Round 1: 3 agents × 2 receivers, all later than h_max.
        assert_eq!(m.messages.messages_late, 6, "{m:?}");
        assert!(m.messages.messages_delivered >= 6);
    }
    let fixed = run(&point0(SWEEP332, &p[..1]), 5);
    assert!(fixed.iter().all(|m| m.messages.messages_delivered == 0));
}

/// The delay an adaptive timeout learns is the drawn one, not arrival −
/// send time: with a constant 0.8 s, 2.8 − 2 rounds to 0.7999999999999998,
/// and a timeout learnt from that (quantile 1) made every later message
/// late (issue 34 item 12). Now only round 1's are.
#[test]
fn an_adaptive_timeout_learns_the_drawn_delay_exactly() {
    let (sent, delay) = (std::hint::black_box(2.0), 0.8);
    assert!(
        (sent + delay) - sent < delay,
        "the rounding this test is about"
    );
    let p = [
        ("network.delay", r#"{"model": "constant", "value": 0.8}"#),
        (
            "protocol.delayed",
            r#"{"timeout": {"adaptive": {"quantile": 1, "window": 5, "cap": 1}}}"#,
        ),
    ];
    for m in run(&point0(SWEEP332, &p), 20) {
        assert_eq!(m.messages.messages_late, 6, "{m:?}");
        assert!(m.messages.messages_delivered >= 6, "{m:?}");
    }
}

/// A cap below the delay keeps the timeout there: every message late.
#[test]
fn an_adaptive_timeout_never_exceeds_its_cap() {
    let p = [
        ("network.delay", r#"{"model": "constant", "value": 0.7}"#),
        (
            "protocol.delayed",
            r#"{"timeout": {"adaptive": {"quantile": 1, "window": 5, "cap": 0.6}}}"#,
        ),
    ];
    for m in run(&point0(SWEEP332, &p), 5) {
        assert_eq!(m.messages.messages_delivered, 0, "{m:?}");
        assert_eq!(m.messages.messages_late, m.messages.messages_sent);
    }
}

/// A commit delay fixes when a central unit decides: with a decision mode
/// too, the experiment is refused at the commit.
#[test]
fn a_commit_delay_and_a_decision_mode_are_refused_together() {
    use rendezvous::experiment::{Document, parse_value};
    let mut doc = Document::load(&crate::common::root().join(SWEEP332)).unwrap();
    doc.root.as_object_mut().unwrap().remove("sweep");
    let net = r#"{"topology": "central-unit", "decision": "deadline", "h_max": 0.5}"#;
    doc.patch("network", parse_value(net), "test").unwrap();
    doc.patch(
        "protocol.delayed",
        parse_value(r#"{"commit": {"delay": 1}}"#),
        "test",
    )
    .unwrap();
    let e = doc.points().unwrap_err();
    assert_eq!(e.path, "protocol.delayed.commit");
}

/// `missing: "predict"` is no worse than the thesis protocol by more than
/// 0.02 in success at μ = 0.1 s (protocol-delay-comparison, 2000 runs, the
/// file's seed): the damped trend keeps the last ETA when a sender's
/// increments do not persist. The undamped ρ-extrapolation it replaced
/// lost 0.031 here (0.878 vs 0.909).
#[test]
fn predicting_missing_entries_costs_the_thesis_protocol_nothing() {
    let all = points("experiments/protocol-delay-comparison.json", &[]);
    let at = |label: &str| {
        all.iter()
            .find(|p| {
                p.params[0].1 == serde_json::json!(label) && p.params[1].1 == serde_json::json!(0.1)
            })
            .unwrap_or_else(|| panic!("no point {label} at μ = 0.1"))
    };
    let rate = |p: &Point| {
        let v = run(p, 2000);
        v.iter().filter(|m| m.success).count() as f64 / v.len() as f64
    };
    let (thesis, predict) = (rate(at("thesis")), rate(at("predict-missing")));
    assert!(
        predict >= thesis - 0.02,
        "predict {predict} vs thesis {thesis}"
    );
    assert!(thesis > 0.85 && thesis < 0.95, "thesis {thesis}");
}
