//! The thesis protocol end to end: estimators, freeze, 2-D, moving
//! targets, every thesis scenario.

use crate::common::*;
use rendezvous::poly::Poly;
use rendezvous::topology::AnyTopology;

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
        // The actuator-limit sweep's tightest level cannot meet; it has
        // its own tests (actuation.rs).
        for point in points(&file, &QUIET)
            .into_iter()
            .filter(|p| p.scenario.limits.is_none())
        {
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
    // (protocol.md "The events of a run") make no update: about one in ten.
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
                goal[1] = sc.target.velocity_at(s.tf)[0];
                let chain = sc.plant(0).as_chain().unwrap().chain();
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
            if let Some(eta) = rule.axis_eta(
                r.t,
                f64::NAN,
                &model,
                now.p,
                &Poly::new(&[sc.target_at(0, r.t), 0.0]),
            ) {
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

/// Issue 11 item 2 (protocol.md "ETA estimators" cluster rule): undisturbed over a perfect
/// network, held-input ETAs equal t_f to 1e-9 for chains of order 2…4 in
/// 1…3 axes, fixed and moving targets. (Unbalanced companion eigenvalues
/// and a plan solved by the explicit W(1)⁻¹ product split the n = 4
/// four-fold root wider than the cluster radius: 10 + 4.3e-3 on a moving
/// target.)
#[test]
fn held_input_etas_are_exact_for_every_order_and_dimension() {
    use serde_json::json;
    for n in 2..=4 {
        for d in 1..=3usize {
            for moving in [false, true] {
                let at = |k: f64| (0..d).map(|ax| k * (1.0 + ax as f64)).collect::<Vec<_>>();
                let v = if moving { at(0.1) } else { vec![0.0; d] };
                let p = inline_points(json!({
                    "name": "held", "seed": 1, "runs": 1,
                    "dynamics": {"order": n, "axes": d},
                    "target": {"position": vec![0.0; d], "velocity": v},
                    "network": "../models/network/perfect.json",
                    "disturbance": {"model": "none"},
                    "protocol": {"t0": 0, "tf0": 10, "control_period": 0.2, "comm_period": 2,
                                 "estimator": "held-input",
                                 "fusion": {"rule": "min", "fallback": "last-received"}},
                    "agents": [{"position": at(3.0)}, {"position": at(5.0)}, {"position": at(-4.0)}]
                }));
                let (m, rec, _) = traced(&p[0], 0);
                let etas: Vec<_> = rec.rounds.iter().filter_map(|r| r.eta).collect();
                assert!(etas.len() >= 9, "n {n} D {d}: {} ETAs", etas.len());
                for eta in etas {
                    assert!(
                        (eta - 10.0).abs() < 1e-9,
                        "n {n} D {d} moving {moving}: eta {eta}"
                    );
                }
                assert_eq!(m.get("tf_updates"), Some(0.0), "n {n} D {d}");
            }
        }
    }
}

/// Issue 11 item 4 (protocol.md "The events of a run", ε_tf): rounding noise is not an update.
/// Undisturbed (thesis-3.3.1 at σ = 0) no run changes t_f (before: 20 per
/// run), and the central unit broadcasts nothing; with t_freeze = 0 the
/// thesis-2.3 pair is no longer clamped apart by a 1e-14 ETA difference
/// (before: success 0.716; an independent implementation gets 0.967).
#[test]
fn rounding_noise_is_not_an_update() {
    let p = points("experiments/thesis-3.3.1-disturbance-sweep.json", &[]);
    assert_eq!(p[0].params[0].1.as_f64(), Some(0.0));
    for m in run(&p[0], 50) {
        assert_eq!(m.get("tf_updates"), Some(0.0));
        assert_eq!(m.get("clamped_updates"), Some(0.0));
    }
    let c = points("experiments/thesis-3.1.2-central.json", &[NO_DISTURBANCE]);
    for run_index in 0..20 {
        let (m, _, runner) = traced(&c[0], run_index);
        let AnyTopology::CentralUnit(cu) = runner.topology() else {
            panic!()
        };
        assert!(
            cu.decisions.is_empty(),
            "run {run_index}: {:?}",
            cu.decisions
        );
        assert_eq!(m.get("tf_updates"), Some(0.0));
    }
    let two = points(
        "experiments/thesis-2.3-two-vehicles.json",
        &[("protocol.t_freeze", "0")],
    );
    let runs = run(&two[0], 1000);
    let met = runs.iter().filter(|m| m.success).count();
    assert!(met >= 940, "{met} of 1000 met with t_freeze = 0");
}

/// Issue 11 item 3 (protocol.md "ETA estimators"): the held input of a round at t_k is the one
/// applied just before t_k, even when a message landing exactly at t_k
/// replanned first. Messages of round 1 land exactly at t_2 with a
/// constant delay of Δc, or just after it with Δc·(1 + 1e-9): round 2's
/// (late: h_max = Δc) ETAs are the same in both.
#[test]
fn held_input_uses_the_left_limit_at_the_round_instant() {
    let base = "experiments/thesis-3.1.1.json";
    let with = |delay: f64| {
        points(
            base,
            &[
                (
                    "network.delay",
                    &format!(r#"{{"model": "constant", "value": {delay}}}"#),
                ),
                ("network.h_max", "4"),
                ("protocol.estimator", "\"held-input\""),
            ],
        )
        .remove(0)
    };
    let exact = with(4.0);
    let after = with(4.0 * (1.0 + 1e-9));
    let mut replanned = 0;
    for run_index in 0..200 {
        let (_, a, _) = traced(&exact, run_index);
        let (_, b, _) = traced(&after, run_index);
        if a.changes.iter().any(|c| c.t == 8.0) {
            replanned += 1;
        }
        let round2 = |r: &rendezvous::observe::trace::Recorder| -> Vec<Option<f64>> {
            r.rounds
                .iter()
                .filter(|e| e.round == 2)
                .map(|e| e.eta)
                .collect()
        };
        // Equal to rounding: the root step starts from each agent's t_f,
        // which the replanning at t_2 moved in one of the two.
        let (ea, eb) = (round2(&a), round2(&b));
        assert_eq!(ea.len(), eb.len(), "run {run_index}");
        for (x, y) in ea.iter().zip(&eb) {
            match (x, y) {
                (Some(x), Some(y)) => assert!(
                    (x - y).abs() <= 1e-12 * x.abs(),
                    "run {run_index}: {ea:?} vs {eb:?}"
                ),
                _ => assert_eq!(x, y, "run {run_index}"),
            }
        }
    }
    assert!(replanned >= 20, "only {replanned} runs replanned at t_2");
}

/// Issue 11 item 5: the trace's `a` column is the acceleration, which for a
/// double integrator is the applied input u (it read 0).
#[test]
fn trace_acceleration_of_a_double_integrator_is_the_input() {
    let p = points(
        "experiments/thesis-3.1.1.json",
        &[("dynamics", r#"{"order": 2, "axes": 1}"#)],
    );
    let (_, rec, _) = traced(&p[0], 0);
    assert!(rec.samples.iter().any(|s| s.u.abs() > 1e-3));
    for s in &rec.samples {
        assert_eq!(s.a, s.u, "t {} agent {}", s.t, s.agent);
    }
}

/// A run stepped from outside (`start`, `step_until` at arbitrary instants,
/// `finish`) is bit-identical to the same run in one go, for a central
/// unit with delays, a lossy graph with relaying and an LTI fleet with
/// actuator limits; between steps the time reached is the step's and the
/// agents that arrived stay arrived.
#[test]
fn a_run_stepped_from_outside_is_the_run_in_one_go() {
    use rendezvous::protocol::{RunId, Runner};
    for (file, patches) in [
        ("experiments/thesis-3.1.2-central.json", vec![]),
        ("experiments/graph-relay-ring-12.json", vec![]),
        (
            "experiments/lti-quadrotor-moving-target.json",
            vec![("actuation", r#"{"u_max": 100}"#)],
        ),
    ] {
        let points = points(file, &patches);
        let sc = &points[0].scenario;
        let mut r = Runner::new(sc);
        for run in 0..4 {
            let id = RunId {
                seed: points[0].seed,
                run,
            };
            let whole = r.run(id, &mut ());
            r.start(id, &mut ());
            // Uneven steps, some landing exactly on control instants.
            let (mut t, mut arrived) = (sc.clock.t0, 0);
            let mut k = 0;
            while !r.step_until(t, &mut ()) {
                assert_eq!(r.now(), t.min(sc.t_max), "{file}");
                let now = r.agents().iter().filter(|a| a.arrived()).count();
                assert!(now >= arrived, "{file}: an arrival undone");
                arrived = now;
                k += 1;
                t = sc.clock.t0 + 0.37 * k as f64 + if k % 3 == 0 { 0.03 } else { 0.0 };
            }
            assert_eq!(r.finish(&mut ()), whole, "{file} run {run}");
        }
    }
}

/// `lateness` (docs/reference/metrics.md): the last arrival minus tf0,
/// which is rendezvous_time + arrival_spread − tf0 whenever every agent
/// arrived. On thesis-2.3 (the file's seed, 1000 runs) it shows the tail
/// the success rate and the t_f quantiles hide: the thesis estimator's ETA
/// jump just before arrival sends both vehicles away and back, more than
/// 10 s late, in some run.
#[test]
fn lateness_is_the_last_arrival_past_tf0_and_shows_thesis_2_3_s_tail() {
    let p = &points(root().join("experiments/thesis-2.3-two-vehicles.json"), &[])[0];
    let tf0 = p.scenario.tf0;
    let runs = run(p, 1000);
    let mut late = 0;
    for m in &runs {
        let lateness = m.tail.lateness.unwrap();
        if let (Some(t), Some(s)) = (m.arrival.rendezvous_time, m.arrival.arrival_spread) {
            assert!((lateness - (t + s - tf0)).abs() < 1e-9, "{m:?}");
        }
        late += usize::from(lateness > 10.0);
    }
    assert!(late >= 1, "no run more than 10 s late");
    assert!(runs.iter().all(|m| m.success));
    // Without a network nobody changes t_f: every agent arrives at tf0.
    let alone = &points(
        root().join("experiments/thesis-2.3-two-vehicles.json"),
        &[
            ("network", r#"{"topology": "none"}"#),
            ("protocol.comm_period", "null"),
        ],
    )[0];
    for m in run(alone, 20) {
        assert_eq!(m.tail.lateness, Some(0.0), "{m:?}");
    }
}

/// experiments/target-manoeuvring.json: at turn rate 0 the piecewise
/// target is thesis §3.2.2's constant-velocity one, run for run; turning,
/// every agent still meets the target where it is when it arrives.
#[test]
fn a_turning_target_is_met_where_it_is_and_a_straight_one_is_the_thesis_target() {
    let sweep = points(root().join("experiments/target-manoeuvring.json"), &[]);
    let thesis = &points(root().join("experiments/thesis-3.2.2.json"), &[])[0];
    let straight = run(&sweep[0], 100);
    let expect = run(thesis, 100);
    for (a, b) in straight.iter().zip(&expect) {
        assert_eq!(a.values(), b.values());
    }
    // Point 5: ω = 0.1 rad/s, held-input ETAs.
    let turning = &sweep[5];
    assert_eq!(turning.params[0].1, serde_json::json!(0.1));
    let runs = run(turning, 200);
    for m in &runs {
        assert!(m.agents.max_terminal_error.unwrap() < 0.01, "{m:?}");
    }
    let met = runs.iter().filter(|m| m.success).count();
    assert!(met >= 190, "{met} of 200");
}

/// min_separation compares every pair: a fleet beyond
/// `MAX_SEPARATION_AGENTS` is refused where the request comes from (the
/// bound, or the formation offsets that turn the metric on).
#[test]
fn min_separation_refuses_a_fleet_too_large_to_compare_pairwise() {
    let mut doc = relocatable("experiments/thesis-3.1.2-all-to-all.json");
    doc.as_object_mut().unwrap().remove("agents");
    doc["fleet"] = serde_json::json!({"count": 1001, "from": [0], "to": [100]});
    doc["success"] = serde_json::json!({"min_separation": 0.01});
    let err = inline_error(doc.clone());
    assert_eq!(err.path, "success.min_separation", "{err}");
    // `avoidance` turns it on too, and is named when it alone does.
    let mut sized = doc.clone();
    sized.as_object_mut().unwrap().remove("success");
    sized["avoidance"] = serde_json::json!({"radius": 0.1});
    let err = inline_error(sized);
    assert_eq!(err.path, "avoidance", "{err}");
    doc["fleet"]["count"] = serde_json::json!(1000);
    let ok = rendezvous::experiment::Document::from_value(doc, "inline", &root());
    assert!(ok.and_then(|d| d.points()).is_ok());
}

/// README's thesis-2.3 rows (issue 31 item 4): over 2000 runs the thesis's
/// history-fit ETAs leave a tail of late runs (t_f moved seconds late by
/// an ETA jump, the worst by 16 s) that held-input ETAs, following the
/// agents' actual drift, do not (lateness ≤ 0.5 s), at the same success.
#[test]
fn held_input_etas_leave_thesis_2_3_without_a_late_tail() {
    let pts = points("experiments/thesis-2.3-robust-eta.json", &[]);
    let latest = |m: &[rendezvous::metrics::RunMetrics]| {
        m.iter()
            .map(|m| m.get("lateness").unwrap())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let fit = run(&pts[0], 2000);
    let held = run(&pts[1], 2000);
    assert!(latest(&fit) > 2.0, "{}", latest(&fit));
    assert!(latest(&held) <= 0.5, "{}", latest(&held));
    let successes = |m: &[rendezvous::metrics::RunMetrics]| m.iter().filter(|m| m.success).count();
    assert!(successes(&held) >= successes(&fit));
}
