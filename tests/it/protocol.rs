//! The thesis protocol end to end: estimators, freeze, 2-D, moving
//! targets, every thesis scenario.

use crate::common::*;

/// history-fit on an undisturbed run returns t_f to 1e-6 at every round;
/// held-input with w = 0 returns it to 1e-9.
#[test]
fn estimators_return_tf_on_undisturbed_runs() {
    for (estimator, tol) in [("history-fit", 1e-6), ("held-input", 1e-9)] {
        for file in [
            "experiments/thesis-3.1.1.json",
            "experiments/thesis-3.2.2.json",
            "experiments/thesis-2.3-two-vehicles.json",
        ] {
            let p = points(
                file,
                &[
                    QUIET[0],
                    QUIET[1],
                    QUIET[2],
                    ("protocol.estimator", &format!("\"{estimator}\"")),
                ],
            );
            let (_, rec, _) = traced(&p[0], 0);
            let sent: Vec<_> = rec
                .rounds
                .iter()
                .filter_map(|r| r.eta.map(|e| (r, e)))
                .collect();
            assert!(!sent.is_empty(), "{file}");
            for (r, eta) in sent {
                assert!(
                    (eta - r.tf).abs() < tol,
                    "{estimator} {file} round {} agent {}: eta {eta} tf {}",
                    r.round,
                    r.agent,
                    r.tf
                );
            }
        }
    }
}

/// With disturbance and delays switched off, every thesis scenario meets
/// exactly: arrival spread and miss below 1e-9.
#[test]
fn every_thesis_scenario_meets_exactly_when_undisturbed() {
    for file in shipped()
        .into_iter()
        .filter(|f| f.to_string_lossy().contains("thesis-"))
    {
        for point in points(&file, &QUIET) {
            for m in run(&point, 2) {
                let spread = m.get("arrival_spread").unwrap();
                let miss = m.get("max_miss").unwrap();
                assert!(
                    spread < 1e-9 && miss < 1e-9,
                    "{}: spread {spread} miss {miss}",
                    file.display()
                );
                assert!(m.success);
            }
        }
    }
}

/// Thesis §3.1.1 with its ±2 % disturbance: t_f changes at communication
/// instants and the vehicles still meet in the large majority of runs.
#[test]
fn thesis_3_1_1_updates_tf_and_mostly_meets() {
    let p = points("experiments/thesis-3.1.1.json", &[]);
    let runs = run(&p[0], 400);
    let updated = runs
        .iter()
        .filter(|m| m.get("tf_updates").unwrap() > 0.0)
        .count();
    let met = runs.iter().filter(|m| m.success).count();
    // Runs whose disturbance never moves the min ETA by more than ε_tf
    // (SPEC §3 rev. 4) make no update: about one in ten.
    assert!(updated > 320, "{updated} of 400 runs changed t_f");
    assert!(met as f64 >= 0.9 * 400.0, "{met} of 400 met");
    // Changes happen only at communication instants (perfect network: zero delay).
    let (_, rec, _) = traced(&p[0], 3);
    assert!(!rec.changes.is_empty());
    for c in &rec.changes {
        let k = c.t / 4.0;
        assert!((k - k.round()).abs() < 1e-12, "change at {}", c.t);
    }
    // The trace holds the input's left and right limits at a change.
    let c = &rec.changes[0];
    let at: Vec<f64> = rec
        .samples
        .iter()
        .filter(|s| s.t == c.t && s.agent == c.agent && s.axis == 0)
        .map(|s| s.u)
        .collect();
    assert_eq!(at.len(), 2, "two rows at the change instant {}", c.t);
    assert_ne!(at[0], at[1], "the input jumps when t_f changes");
}

/// Freeze: within T_freeze of t_f an agent neither sends nor accepts.
#[test]
fn frozen_agents_neither_send_nor_accept() {
    // T_freeze = 17 with tf0 = 20: every agent is frozen from t = 3 on, so
    // no round (t = 4, 8, …) sends anything and t_f never moves.
    let p = points(
        "experiments/thesis-3.1.1.json",
        &[("protocol.t_freeze", "17")],
    );
    for m in run(&p[0], 10) {
        assert_eq!(m.get("messages_sent"), Some(0.0));
        assert_eq!(m.get("tf_updates"), Some(0.0));
        assert_eq!(m.get("rendezvous_time"), Some(20.0));
    }
    // Frequent rounds and T_freeze = 1: no change is ever accepted by an
    // agent that was within T_freeze of its t_f.
    let p = points(
        "experiments/thesis-3.1.1.json",
        &[
            ("protocol.control_period", "0.1"),
            ("protocol.comm_period", "0.5"),
            ("protocol.t_freeze", "1.0"),
        ],
    );
    for run_index in 0..20 {
        let (_, rec, _) = traced(&p[0], run_index);
        for c in &rec.changes {
            assert!(
                c.old - c.t >= 1.0,
                "run {run_index}: accepted a change at {} with t_f {}",
                c.t,
                c.old
            );
        }
        for r in rec.rounds.iter().filter(|r| r.eta.is_none()) {
            // Not sending means arrived or frozen at that instant.
            assert!(
                r.tf - r.t < 1.0 || r.tf <= r.t,
                "run {run_index}: silent at {} with t_f {}",
                r.t,
                r.tf
            );
        }
    }
}

/// Common random numbers: changing only the network leaves every agent's
/// disturbance draws unchanged on the control instants both runs share.
#[test]
fn changing_the_delay_model_keeps_the_disturbance_draws() {
    let a = points("experiments/thesis-3.1.2-all-to-all.json", &[]);
    let b = points(
        "experiments/thesis-3.1.2-all-to-all.json",
        &[(
            "network.delay",
            r#"{"model": "uniform", "low": 0.0, "high": 0.3}"#,
        )],
    );
    for run_index in 0..10 {
        let (_, ra, _) = traced(&a[0], run_index);
        let (_, rb, _) = traced(&b[0], run_index);
        let mut shared = 0;
        for agent in 0..3 {
            let da: Vec<_> = ra.draws.iter().filter(|d| d.0 == agent).collect();
            let db: Vec<_> = rb.draws.iter().filter(|d| d.0 == agent).collect();
            for (x, y) in da.iter().zip(&db) {
                assert_eq!(x, y, "run {run_index} agent {agent}");
                shared += 1;
            }
        }
        assert!(shared > 60);
    }
}

/// After all events of a communication instant (round, zero-delay
/// messages, control step) the input is the minimum-energy plan from the
/// exact state at t_k to the goal at the fused t_f, times the disturbance
/// factor drawn at that control instant.
#[test]
fn input_after_a_round_is_the_plan_to_the_fused_tf() {
    use rendezvous::plant::chain::MAX_ORDER;
    let p = points("experiments/thesis-3.1.1.json", &[]);
    let sc = &p[0].scenario;
    let m = sc.clock.m.unwrap();
    for run_index in 0..5 {
        let (_, rec, _) = traced(&p[0], run_index);
        let mut checked = 0;
        for k in 1..5u64 {
            let tk = sc.clock.round(k).unwrap().0;
            for agent in 0..sc.agents() {
                // The last sample at t_k is the state after all its events.
                let Some(s) = rec
                    .samples
                    .iter()
                    .rev()
                    .find(|s| s.t == tk && s.agent == agent)
                else {
                    continue;
                };
                if s.tf - tk < sc.t_min {
                    continue; // kept plan or arrived
                }
                let Some(draw) = rec.draws.iter().find(|d| d.0 == agent && d.1 == k * m) else {
                    continue;
                };
                let x = [s.p, s.v, s.a, 0.0];
                let mut goal = [0.0; MAX_ORDER];
                goal[0] = sc.target_at(0, s.tf);
                goal[1] = sc.target_v[0];
                let chain = sc.plant.as_chain().unwrap().chain();
                let (u, _) = chain.plan(&x, &goal, s.tf - tk);
                let expect = draw.2[0] * u.eval(0.0);
                assert!(
                    (s.u - expect).abs() < 1e-9 * (1.0 + expect.abs()),
                    "run {run_index} k {k} agent {agent}: {} vs {expect}",
                    s.u
                );
                checked += 1;
            }
        }
        assert!(checked >= 6, "run {run_index}: only {checked} checks");
    }
}

/// The logged history-fit ETA of each round equals the estimate recomputed
/// from the traced velocities at t_k − jΔu, j = 2n−2 … 0, and the position
/// at t_k: the window is the last 2n−1 control instants including t_k
/// itself, taken before that instant's control step.
#[test]
fn logged_etas_match_the_history_fit_of_the_traced_velocities() {
    use rendezvous::estimate::Estimate;
    use rendezvous::estimate::history_fit::HistoryFit;
    use rendezvous::estimate::root_rule::RootRule;
    let p = points("experiments/thesis-3.1.1.json", &[]);
    let sc = &p[0].scenario;
    let est = HistoryFit::new(&sc.estimator_setup());
    let mut rule = RootRule::new(sc.clock.t0, sc.t_max);
    let mut compared = 0;
    for run_index in 0..5 {
        let (_, rec, _) = traced(&p[0], run_index);
        for r in rec.rounds.iter().filter(|r| r.eta.is_some()) {
            let at = |t: f64| {
                rec.samples
                    .iter()
                    .find(|s| s.agent == r.agent && (s.t - t).abs() < 1e-9)
                    .copied()
            };
            let window: Option<Vec<f64>> = (0..5)
                .rev()
                .map(|j| at(r.t - j as f64 * sc.clock.du).map(|s| s.v))
                .collect();
            let (Some(window), Some(now)) = (window, at(r.t)) else {
                continue;
            };
            let model = est.position_model(&window, now.p);
            if let Some(eta) = rule.axis_eta(r.t, &model, now.p, sc.target_at(0, r.t), 0.0) {
                let logged = r.eta.unwrap();
                assert!(
                    (eta - logged).abs() < 1e-9 * logged,
                    "run {run_index} round {} agent {}: {eta} vs {logged}",
                    r.round,
                    r.agent
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 20, "{compared}");
}
