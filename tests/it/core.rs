//! Dynamics and planning end to end: exact goals, Bellman consistency,
//! golden energies, moving targets.

use crate::common::*;
use rendezvous::experiment::Document;
use rendezvous::plant::Plant;
use rendezvous::plant::chain::{Chain, MAX_ORDER};
use serde_json::json;

/// Without disturbance every agent of every shipped experiment reaches its
/// own goal at its own t_f: position and velocity error < 1e-9.
#[test]
fn undisturbed_agents_reach_their_goal_exactly_in_every_shipped_experiment() {
    for file in shipped() {
        // Below u_max = 0.01 the actuator-limit sweep has no feasible
        // horizon: the clipped input flies to t_max and misses by design
        // (actuation.rs tests those levels). Agents that measure the
        // target aim at their tracker's prediction, not the true goal the
        // errors are measured against (sensing.rs tests those).
        for point in points(&file, &[NO_DISTURBANCE])
            .into_iter()
            .filter(|p| p.scenario.limits.is_none_or(|l| l.u_max >= 0.01))
            .filter(|p| p.scenario.sensing.is_none())
        {
            for (k, m) in run(&point, 3).iter().enumerate() {
                let name = format!("{} {:?} run {k}", file.display(), point.params);
                let pos = m.get("max_terminal_error").expect("some agent arrived");
                assert!(pos < 1e-9, "{name}: position error {pos}");
                if point.scenario.order.unwrap_or(1) >= 2 {
                    let vel = m.get("max_terminal_speed_error").unwrap();
                    assert!(vel < 1e-9, "{name}: velocity error {vel}");
                }
            }
        }
    }
}

fn single_agent(n: usize, du: f64) -> rendezvous::experiment::Point {
    let agent = if n >= 2 {
        json!({"position": [4.0], "velocity": [-0.3]})
    } else {
        json!({"position": [4.0]})
    };
    let doc = Document::from_value(
        json!({
            "name": "bellman",
            "dynamics": {"order": n, "axes": 1},
            "network": {"topology": "none"},
            "protocol": {"tf0": 6.0, "control_period": du, "estimator": "plan"},
            "agents": [agent]
        }),
        "inline",
        std::path::Path::new("."),
    )
    .unwrap();
    doc.points().unwrap().remove(0)
}

/// Replanning at every control instant without disturbance reproduces the
/// single open-loop plan (Bellman's principle of optimality), and the
/// energy the run measures equals J* of that plan.
#[test]
fn replanning_without_disturbance_reproduces_the_open_loop_plan() {
    for n in 1..=4 {
        let point = single_agent(n, 0.05);
        let sc = &point.scenario;
        let chain = Chain::new(n);
        let x0 = sc.initial[0].as_chain().unwrap()[0];
        let (u, j_star) = chain.plan(&x0, &[0.0; MAX_ORDER], 6.0);
        let (m, rec, _) = traced(&point, 0);
        assert!(rec.samples.len() > 100);
        for s in &rec.samples {
            let expect = chain.flow(&x0, &u, s.t.min(6.0));
            assert!(
                (s.p - expect[0]).abs() < 1e-9,
                "n={n} t={} p {} vs {}",
                s.t,
                s.p,
                expect[0]
            );
            if n >= 2 {
                assert!((s.v - expect[1]).abs() < 1e-9, "n={n} t={}", s.t);
            }
            if s.t < 6.0 {
                assert!(
                    (s.u - u.eval(s.t)).abs() < 1e-8 * (1.0 + u.eval(s.t).abs()),
                    "n={n} t={}",
                    s.t
                );
            }
        }
        let energy = m.get("energy_total").unwrap();
        assert!(
            (energy - j_star).abs() < 1e-9 * (1.0 + j_star),
            "n={n}: {energy} vs J* {j_star}"
        );
    }
}

/// Thesis eq. 2.31: J* = 1.2 through the whole pipeline.
#[test]
fn thesis_2_2_energy_is_the_golden_value() {
    let p = points("experiments/thesis-2.2-min-energy.json", &[]);
    let m = &run(&p[0], 1)[0];
    assert!((m.get("energy_total").unwrap() - 1.2).abs() < 1e-12);
    // Peak |u| = 1.2 at both ends (u = 12t/25 − 6/5).
    assert!((m.get("peak_input").unwrap() - 1.2).abs() < 1e-12);
    assert_eq!(m.get("rendezvous_time"), Some(5.0));
    assert!(m.success);
}

/// A moving target is intercepted where it will be, with its velocity.
#[test]
fn moving_target_is_intercepted_with_its_velocity() {
    for file in [
        "experiments/thesis-3.2.2.json",
        "experiments/example-1d-moving-target.json",
    ] {
        let p = points(file, &QUIET);
        let (m, rec, runner) = traced(&p[0], 0);
        let sc = &p[0].scenario;
        assert!(m.success, "{file}");
        for a in runner.agents() {
            for ax in 0..sc.axes() {
                let target = sc.target_at(ax, a.arrival_time());
                let (p, v) = (
                    sc.plant(0).position(a.state(), ax),
                    sc.plant(0).velocity(a.state(), ax).unwrap(),
                );
                assert!((p - target).abs() < 1e-9, "{file}");
                assert!(
                    (v - sc.target.velocity_at(a.arrival_time())[ax]).abs() < 1e-9,
                    "{file}"
                );
            }
        }
        assert!(!rec.samples.is_empty());
    }
}

/// Three axes with a moving target: a common t_f, exact interception.
#[test]
fn three_axes_meet_a_moving_target_exactly() {
    let doc = Document::from_value(
        json!({
            "name": "three-d",
            "dynamics": {"order": 3, "axes": 3},
            "target": {"position": [1, -2, 0.5], "velocity": [0.3, 0.1, -0.2]},
            "protocol": {"tf0": 12.0, "control_period": 0.25, "comm_period": 2.0, "estimator": "history-fit"},
            "agents": [{"position": [10, 4, -3]}, {"position": [-5, 8, 6], "velocity": [0.2, 0, 0]}, {"position": [0, -9, 2]}]
        }),
        "inline",
        std::path::Path::new("."),
    )
    .unwrap();
    let p = doc.points().unwrap();
    let (m, _, runner) = traced(&p[0], 0);
    assert!(m.success);
    assert!(m.get("arrival_spread").unwrap() < 1e-9 && m.get("max_miss").unwrap() < 1e-9);
    for a in runner.agents() {
        assert!((a.arrival_time() - 12.0).abs() < 1e-6);
    }
}

/// Observing a run changes nothing: for every shipped experiment (its
/// first and last point), a traced run's metrics are the untraced run's,
/// bit for bit. The runner delivers messages in one loop for both, with
/// the observer's calls compiled in or out, so this guards the two.
#[test]
fn tracing_a_run_changes_none_of_its_metrics() {
    for file in shipped() {
        let pts = points(&file, &[]);
        for point in [pts.first().unwrap(), pts.last().unwrap()] {
            let plain = run(point, 2);
            for (i, m) in plain.iter().enumerate() {
                let (t, rec, _) = traced(point, i as u64);
                assert!(!rec.samples.is_empty(), "{}", file.display());
                assert_eq!(
                    format!("{t:?}"),
                    format!("{m:?}"),
                    "{} run {i}",
                    file.display()
                );
            }
        }
    }
}
