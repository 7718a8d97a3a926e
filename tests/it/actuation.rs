//! Actuator limits and feasible final times (protocol.md "Actuator limits"): clipping, the
//! feasible horizon T_feas, earliest arrivals bounding every fusion.

use crate::common::{inline_points, lcg, points, relocatable, run};
use nalgebra::DMatrix;
use rendezvous::actuation::limits::feasible_horizon;
use rendezvous::metrics::RunMetrics;
use rendezvous::plant::chain::ChainPlant;
use rendezvous::plant::lti::LtiPlant;
use rendezvous::plant::{Goal, HorizonGrid, Plant, Spend};
use serde_json::json;

const SWEEP: &str = "experiments/thesis-3.1.1-actuation-sweep.json";

/// thesis-3.1.1 without disturbance and with |u| ≤ 0.1: tf0 = 20 asks the
/// agent at 20 for a peak jerk of 60·20/20³ = 0.15 (rest-to-rest triple
/// integrator), so the input saturates until the first round, where every
/// agent's earliest arrival raises the fleet's t_f; then all three meet
/// together, exactly, never above the limit, and no proposal needs raising
/// on a perfect all-to-all network (every table holds every L).
#[test]
fn a_tight_limit_is_met_by_the_whole_fleet() {
    let pts = points(
        "experiments/thesis-3.1.1.json",
        &[
            ("disturbance", r#"{"model": "none"}"#),
            ("actuation", r#"{"u_max": 0.1}"#),
        ],
    );
    for m in run(&pts[0], 3) {
        assert!(m.success, "{m:?}");
        assert!(m.arrival.peak_input.unwrap() <= 0.1);
        assert!(m.limits.saturated_time.unwrap() > 0.5, "{m:?}");
        assert_eq!(m.limits.infeasible_updates, Some(0));
        assert!(m.arrival.arrival_spread.unwrap() < 1e-9, "{m:?}");
        assert!(m.arrival.max_miss.unwrap() < 1e-6, "{m:?}");
        assert!(m.arrival.rendezvous_time.unwrap() > 20.0, "{m:?}");
    }
}

/// Min fusion does not split the fleet: the three agents agree on the
/// slowest one's earliest arrival, which is exactly the t_f the agent at
/// 20 reaches alone (nothing of the others reaches it before the first
/// round, and its own L is the largest).
#[test]
fn an_infeasible_tf0_is_raised_for_the_whole_fleet() {
    let patches = [
        ("disturbance", r#"{"model": "none"}"#),
        ("actuation", r#"{"u_max": 0.1}"#),
    ];
    let fleet = points("experiments/thesis-3.1.1.json", &patches);
    let mut solo_patches = patches.to_vec();
    solo_patches.push(("agents", r#"[{"position": [20]}]"#));
    let solo = points("experiments/thesis-3.1.1.json", &solo_patches);
    let f = run(&fleet[0], 1)[0];
    let s = run(&solo[0], 1)[0];
    assert!(f.success && s.success);
    assert_eq!(
        f.arrival.rendezvous_time, s.arrival.rendezvous_time,
        "{f:?} vs {s:?}"
    );
    assert!(f.arrival.arrival_spread.unwrap() < 1e-9);
}

/// Every point of the shipped sweep, disturbed: the applied input never
/// exceeds u_max; every run meets down to u_max = 0.003, the input
/// saturates at the tight limits and never at the loosest, and tighter
/// limits never meet before t_f = 20 s; at 0.002 no horizon is feasible,
/// the fleet aims at t_max together (no agent is left behind by min
/// fusion) and misses.
#[test]
fn peak_input_stays_within_u_max_across_the_sweep() {
    let pts = points(SWEEP, &[]);
    assert_eq!(pts.len(), 15);
    for p in &pts {
        let u_max = p.scenario.limits.unwrap().u_max;
        let ms = run(p, 30);
        for m in &ms {
            assert!(
                m.arrival.peak_input.unwrap() <= u_max,
                "u_max {u_max}: {m:?}"
            );
            assert_eq!(m.success, u_max >= 0.003, "u_max {u_max}: {m:?}");
            if u_max <= 0.1 {
                assert!(m.limits.saturated_time.unwrap() > 0.0, "u_max {u_max}");
                assert!(m.arrival.rendezvous_time.unwrap() > 20.0, "u_max {u_max}");
            }
            if u_max <= 0.005 {
                assert_eq!(m.arrival.rendezvous_time, Some(p.scenario.t_max));
                assert_eq!(m.arrival.arrival_spread, Some(0.0));
            }
            if u_max >= 100.0 {
                assert_eq!(m.limits.saturated_time, Some(0.0));
            }
        }
    }
}

/// A limit never reached changes nothing: u_max = 1000 reproduces the
/// unlimited thesis-3.1.1 and formation-hexagon runs metric for metric
/// (min_separation and clamped_updates included; an earliest arrival of
/// t + T_min is not sent).
#[test]
fn a_loose_limit_reproduces_the_unlimited_runs() {
    for file in [
        "experiments/thesis-3.1.1.json",
        "experiments/formation-hexagon.json",
    ] {
        let limited = points(file, &[("actuation", r#"{"u_max": 1000}"#)]);
        let free = points(file, &[]);
        let a = run(&limited[0], 40);
        let b = run(&free[0], 40);
        for (x, y) in a.iter().zip(&b) {
            // Every metric but the two defined only with limits.
            let common = |m: &RunMetrics| -> Vec<Option<f64>> {
                RunMetrics::NAMES
                    .iter()
                    .zip(m.values())
                    .filter(|(name, _)| !matches!(**name, "infeasible_updates" | "saturated_time"))
                    .map(|(_, v)| v)
                    .collect()
            };
            assert_eq!(common(x), common(y), "{file}: {x:?} vs {y:?}");
            assert_eq!(x.limits.saturated_time, Some(0.0));
            assert_eq!(x.limits.infeasible_updates, Some(0));
            assert_eq!(y.limits.saturated_time, None);
        }
    }
}

/// A formation under a tight limit: the input saturates, min_separation
/// is still defined (sampled where an input clips inside an interval) and
/// never above the value a dense sampling of the same runs' traces finds.
#[test]
fn a_formation_under_limits_keeps_its_separation_metric() {
    let pts = points(
        "experiments/formation-hexagon.json",
        &[("actuation", r#"{"u_max": 2}"#)],
    );
    for run_i in 0..4 {
        let (m, rec, _) = crate::common::traced(&pts[0], run_i);
        assert!(m.arrival.peak_input.unwrap() <= 2.0);
        let sep = m.separation.min_separation.unwrap();
        assert!(sep > 0.0 && sep.is_finite());
        // The trace's samples (every agent, every trace step) are points of
        // the same paths, so none is closer than min_separation.
        let mut at: std::collections::BTreeMap<(u64, usize), [f64; 2]> = Default::default();
        for s in &rec.samples {
            at.entry((s.t.to_bits(), s.agent)).or_default()[s.axis] = s.p;
        }
        let mut by_time: std::collections::BTreeMap<u64, Vec<[f64; 2]>> = Default::default();
        for ((t, _), p) in &at {
            by_time.entry(*t).or_default().push(*p);
        }
        let mut sampled = f64::INFINITY;
        for v in by_time.values() {
            for i in 0..v.len() {
                for k in i + 1..v.len() {
                    let d = ((v[i][0] - v[k][0]).powi(2) + (v[i][1] - v[k][1]).powi(2)).sqrt();
                    sampled = sampled.min(d);
                }
            }
        }
        assert!(
            sep <= sampled + 1e-9,
            "run {run_i}: {sep} > sampled {sampled}"
        );
    }
    let any_saturated = run(&pts[0], 20)
        .iter()
        .any(|m| m.limits.saturated_time.unwrap() > 0.0);
    assert!(any_saturated);
}

/// A double integrator at p = 10 moving at v = −2 towards a goal at rest
/// at the origin: peak(T) = max(|8/T − 60/T²|, |60/T² − 4/T|) is ≈ 0.2 at
/// T = 10, rises to 0.27 at T = 15 (a longer horizon must brake harder
/// first) and falls below 0.22 again only near T = 28. With bound 0.22
/// the feasible horizons form two intervals; T_feas is the start of the
/// upper one (found on a dense grid), not the lower interval's boundary.
#[test]
fn two_feasible_intervals_from_a_moving_state_give_the_upper_ones_start() {
    let plant = ChainPlant::new(2, 1);
    let mut x = <ChainPlant as Plant>::State::default();
    x[0][0] = 10.0;
    x[0][1] = -2.0;
    let goal = Goal::default();
    let peak = |t: f64| plant.plan_peak(&x, &goal, t);
    let bound = 0.22;
    let span = 50.0;
    let t_min = 0.1;
    // Dense reference: the feasible set and its last gap.
    let n = 500_000;
    let grid: Vec<f64> = (0..=n)
        .map(|j| t_min + (span - t_min) * j as f64 / n as f64)
        .collect();
    let feasible: Vec<bool> = grid.iter().map(|&t| peak(t) <= bound).collect();
    let intervals =
        feasible.windows(2).filter(|w| !w[0] && w[1]).count() + usize::from(feasible[0]);
    assert_eq!(intervals, 2, "two feasible intervals");
    let last_bad = feasible.iter().rposition(|f| !f).unwrap();
    let (lo, hi) = (grid[last_bad], grid[last_bad + 1]);
    let scan = HorizonGrid::new(span, 0.0125, t_min);
    let t = feasible_horizon(peak, |_, _, _| false, bound, &scan, 1e-9);
    // The peak bound skips grid points and changes nothing.
    let b = plant.bound_of(&x, &goal);
    let fast = feasible_horizon(
        peak,
        |first, last, target| b.over(scan.at(last), scan.at(first)) <= target,
        bound,
        &scan,
        1e-9,
    );
    assert_eq!(fast.to_bits(), t.to_bits());
    assert!(t >= lo && t <= hi + 1e-9, "T_feas {t} not in [{lo}, {hi}]");
    assert!(t > 20.0);
    // The exact root of 8/T − 60/T² = 0.22 above the gap.
    let exact = (8.0 + (64.0f64 - 4.0 * 0.22 * 60.0).sqrt()) / (2.0 * 0.22);
    assert!((t - exact).abs() < 1e-8, "{t} vs {exact}");
}

/// The peak bound only skips work: over random chain states (orders 1–4,
/// moving goals, one to three axes) and limits placed at the peak of a
/// random horizon, T_feas with the bound equals T_feas without it bit for
/// bit, evaluating far fewer plans.
#[test]
fn the_peak_bound_changes_no_feasible_horizon() {
    let mut seed = 21u64;
    let mut next = move || 2.0 * lcg(&mut seed) - 1.0;
    let mut evals = (0u64, 0u64);
    for case in 0..300 {
        let n = 1 + case % 4;
        let d = 1 + case % 3;
        let plant = ChainPlant::new(n, d);
        let mut x = <ChainPlant as Plant>::State::default();
        let mut goal = Goal::default();
        for (ax, xa) in x.iter_mut().enumerate().take(d) {
            for (i, xi) in xa.iter_mut().enumerate().take(n) {
                *xi = 10.0 * next() / (i + 1) as f64;
            }
            goal.position[ax] = 5.0 * next();
            goal.velocity[ax] = 0.5 * next();
        }
        let at = moving(goal, d);
        let span = 20.0 + 40.0 * next().abs();
        let h0 = span * next().abs().max(0.01);
        let bound = plant.plan_peak(&x, &at(h0), h0);
        compare_scans(&plant, &x, &goal, at, bound, span, &mut evals, case);
    }
    let (plain_evals, fast_evals) = evals;
    assert!(
        fast_evals * 3 < plain_evals,
        "{fast_evals} vs {plain_evals}"
    );
    eprintln!("peak evaluations: {fast_evals} with the bound, {plain_evals} without");
}

/// The goal of a target moving at `goal.velocity`, `h` seconds on, on the
/// first `axes` axes.
fn moving(goal: Goal, axes: usize) -> impl Fn(f64) -> Goal {
    move |h| {
        let mut g = goal;
        for ax in 0..axes {
            g.position[ax] += goal.velocity[ax] * h;
        }
        g
    }
}

/// T_feas of `plant` from `x` towards a goal now at `goal` (`at(h)`: the
/// goal h later) by the plain scan and by the scan with the plant's bound:
/// equal bit for bit; adds both counts of peak evaluations to `evals`.
#[allow(clippy::too_many_arguments)]
fn compare_scans<P: Plant>(
    plant: &P,
    x: &P::State,
    goal: &Goal,
    at: impl Fn(f64) -> Goal,
    bound: f64,
    span: f64,
    evals: &mut (u64, u64),
    case: usize,
) {
    let scan = HorizonGrid::new(span, 0.025, 0.1);
    let mut b = plant.scan_bound(x, goal, &scan).unwrap();
    let count = std::cell::Cell::new(0u64);
    let peak = |h: f64| {
        count.set(count.get() + 1);
        plant.plan_peak(x, &at(h), h)
    };
    let plain = feasible_horizon(peak, |_, _, _| false, bound, &scan, 1e-8);
    evals.0 += count.replace(0);
    let fast = feasible_horizon(
        peak,
        |first, last, target| b.proves(first, last, target),
        bound,
        &scan,
        1e-8,
    );
    evals.1 += count.get();
    assert_eq!(
        fast.to_bits(),
        plain.to_bits(),
        "case {case}: {fast} vs {plain}"
    );
}

/// The LTI plant's hull bound only skips work too: over random damped
/// two-axis plants (4 states, 2 inputs, weakly coupled axes), random states,
/// goals moving at random velocities and limits placed at the peak of a
/// random horizon (or far above every peak), T_feas with the bound equals
/// T_feas without it bit for bit, and the bound spares most evaluations.
#[test]
fn the_lti_hull_bound_changes_no_feasible_horizon() {
    let mut seed = 33u64;
    let mut next = move || 2.0 * lcg(&mut seed) - 1.0;
    let mut evals = (0u64, 0u64);
    for case in 0..40 {
        let mut a = DMatrix::zeros(4, 4);
        for axis in 0..2 {
            let (p, v) = (2 * axis, 2 * axis + 1);
            a[(p, v)] = 1.0;
            a[(v, p)] = -0.3 * next().abs();
            a[(v, v)] = -0.5 * next().abs();
        }
        a[(1, 2)] = 0.05 * next();
        a[(3, 0)] = 0.05 * next();
        let mut b = DMatrix::zeros(4, 2);
        b[(1, 0)] = 1.0;
        b[(3, 1)] = 1.0 + 0.5 * next().abs();
        let plant = LtiPlant::new(a, b, &[0, 2], Some(&[1, 3]), None);
        let mut x = [0.0; 12];
        for xi in x.iter_mut().take(4) {
            *xi = 5.0 * next();
        }
        let mut goal = Goal::default();
        for ax in 0..2 {
            goal.position[ax] = 5.0 * next();
            goal.velocity[ax] = 0.5 * next();
        }
        let at = moving(goal, 2);
        let span = 8.0 + 8.0 * next().abs();
        let h0 = span * next().abs().max(0.05);
        let bound = if case % 5 == 4 {
            1e6
        } else {
            plant.plan_peak(&x, &at(h0), h0)
        };
        compare_scans(&plant, &x, &goal, at, bound, span, &mut evals, case);
    }
    let (plain_evals, fast_evals) = evals;
    assert!(
        fast_evals * 3 < plain_evals,
        "{fast_evals} vs {plain_evals}"
    );
    eprintln!("LTI peak evaluations: {fast_evals} with the bound, {plain_evals} without");
}

/// Through a central unit with lossy uplinks the unit may miss the slowest
/// agent's L; that agent then raises the unit's decision to its own
/// earliest arrival (counted in infeasible_updates), and the input still
/// never exceeds the limit.
#[test]
fn lost_earliest_arrivals_are_raised_by_their_agent() {
    let pts = points(
        "experiments/thesis-3.1.2-central.json",
        &[
            ("actuation", r#"{"u_max": 0.1}"#),
            ("network.loss", r#"{"model": "bernoulli", "p": 0.3}"#),
        ],
    );
    let ms = run(&pts[0], 60);
    let raised: u64 = ms
        .iter()
        .map(|m| m.limits.infeasible_updates.unwrap())
        .sum();
    assert!(raised > 0);
    assert!(ms.iter().all(|m| m.arrival.peak_input.unwrap() <= 0.1));
    assert!(ms.iter().filter(|m| m.success).count() >= 50);
}

/// protocol.md "Actuator limits" for LTI plants: the clipped flow (grid-bracketed breakpoints,
/// exact pieces) equals an RK4 reference of ẋ = Ax + B clip(u) at 10⁵
/// steps, with Simpson energy and midpoint-counted saturation, for a
/// damped double integrator (two inputs) and a planar quadrotor (six
/// states, thrust and torque), over a segment where the plan's input
/// crosses the limit.
#[test]
fn lti_clipped_flow_equals_a_fine_step_reference() {
    let quad = (
        DMatrix::from_row_slice(
            6,
            6,
            &[
                0., 0., 0., 1., 0., 0., //
                0., 0., 0., 0., 1., 0., //
                0., 0., 0., 0., 0., 1., //
                0., 0., -9.81, 0., 0., 0., //
                0., 0., 0., 0., 0., 0., //
                0., 0., 0., 0., 0., 0.,
            ],
        ),
        DMatrix::from_row_slice(6, 2, &[0., 0., 0., 0., 0., 0., 0., 0., 1., 0., 0., 10.]),
        vec![0usize, 1],
        vec![3usize, 4],
        [2.0, -1.5, 0.05, 0.3, -0.2, 0.0],
        4.0,
    );
    let drag = (
        DMatrix::from_row_slice(
            4,
            4,
            &[
                0., 1., 0., 0., //
                0., -0.5, 0., 0., //
                0., 0., 0., 1., //
                0., 0., 0., -0.5,
            ],
        ),
        DMatrix::from_row_slice(4, 2, &[0., 0., 1., 0., 0., 0., 0., 1.]),
        vec![0usize, 2],
        vec![1usize, 3],
        [6.0, 0.5, -4.0, 1.0, 0.0, 0.0],
        5.0,
    );
    for (a, b, pos, vel, x0, horizon) in [quad, drag] {
        let m = a.nrows();
        let k = b.ncols();
        let free = LtiPlant::new(a.clone(), b.clone(), &pos, Some(&vel), None);
        let mut x = <LtiPlant as Plant>::State::default();
        x[..6.min(m)].copy_from_slice(&x0[..6.min(m)]);
        let u = free.plan(&x, &Goal::default(), horizon);
        let mut raw = Spend::default();
        free.spend(&u, horizon, &mut raw);
        // A limit at 60 % of the plan's peak: the input clips.
        let lim = 0.6 * raw.peak;
        let plant = free.clone().limited(lim);
        let tau = 0.7 * horizon;
        let (mut state, mut plan, mut spend) = (x, u, Spend::default());
        plant.advance(&mut state, &mut plan, &[1.0; 4], false, tau, &mut spend);
        assert_eq!(spend.peak, lim);
        assert!(spend.saturated > 0.0);
        // Raw and clipped inputs at t (each evaluated once per RK4 point).
        let inputs = |t: f64| -> (Vec<f64>, f64) {
            let clipped = (0..k).map(|c| plant.input(&u, c, t)).collect();
            let raw = (0..k)
                .map(|c| free.input(&u, c, t).abs())
                .fold(0.0, f64::max);
            (clipped, raw)
        };
        let deriv = |z: &[f64], v: &[f64]| -> Vec<f64> {
            (0..m)
                .map(|i| {
                    (0..m).map(|j| a[(i, j)] * z[j]).sum::<f64>()
                        + (0..k).map(|c| b[(i, c)] * v[c]).sum::<f64>()
                })
                .collect()
        };
        let add = |p: &[f64], q: &[f64], w: f64| -> Vec<f64> {
            p.iter().zip(q).map(|(a, b)| a + w * b).collect()
        };
        let sq = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
        let steps = 100_000;
        let h = tau / steps as f64;
        let mut z: Vec<f64> = x[..m].to_vec();
        let (mut energy, mut saturated) = (0.0, 0.0);
        let mut start = inputs(0.0).0;
        for s in 0..steps {
            let t = s as f64 * h;
            let (half, raw_half) = inputs(t + h / 2.0);
            let end = inputs(t + h).0;
            let k1 = deriv(&z, &start);
            let k2 = deriv(&add(&z, &k1, h / 2.0), &half);
            let k3 = deriv(&add(&z, &k2, h / 2.0), &half);
            let k4 = deriv(&add(&z, &k3, h), &end);
            for i in 0..m {
                z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            // Simpson: O(h⁴) for the piecewise smooth square away
            // from the breakpoints.
            energy += h / 12.0 * (sq(&start) + 4.0 * sq(&half) + sq(&end));
            if raw_half > lim {
                saturated += h;
            }
            start = end;
        }
        for i in 0..m {
            let err = (state[i] - z[i]).abs();
            assert!(
                err < 1e-8 * (1.0 + z[i].abs()),
                "m={m} i={i}: {} vs {} ({err})",
                state[i],
                z[i]
            );
        }
        assert!(
            (spend.energy - energy).abs() < 1e-8 * (1.0 + energy),
            "{} vs {energy}",
            spend.energy
        );
        assert!(
            (spend.saturated - saturated).abs() < 1e-4,
            "{} vs {saturated}",
            spend.saturated
        );
        // flow() (traces, misses) is the same clipped flow.
        assert_eq!(plant.flow(&x, &u, tau), state);
    }
}

/// Four planar quadrotors (LTI, thrust and torque) with |u| ≤ 0.3 and a
/// quiet network: the tf0 = 12 s plans saturate, the earliest arrivals
/// move the agreed t_f later than without limits, and the fleet meets
/// together at the target within the limit.
#[test]
fn an_lti_fleet_meets_within_its_limit() {
    let quiet = [
        ("disturbance", r#"{"model": "none"}"#),
        ("network.delay", r#"{"model": "none"}"#),
        ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
    ];
    let free = points("experiments/lti-quadrotor-moving-target.json", &quiet);
    let mut limited = quiet.to_vec();
    limited.push(("actuation", r#"{"u_max": 0.3}"#));
    let limited = points("experiments/lti-quadrotor-moving-target.json", &limited);
    let f = run(&free[0], 1)[0];
    let m = run(&limited[0], 1)[0];
    assert!(f.success && m.success, "{f:?} {m:?}");
    assert!(f.arrival.peak_input.unwrap() > 0.3);
    assert!(m.arrival.peak_input.unwrap() <= 0.3);
    assert!(m.limits.saturated_time.unwrap() > 0.0);
    assert!(
        m.arrival.rendezvous_time.unwrap() > f.arrival.rendezvous_time.unwrap() + 1.0,
        "{m:?}"
    );
    assert!(
        m.arrival.arrival_spread.unwrap() < 1e-9 && m.arrival.max_miss.unwrap() < 1e-6,
        "{m:?}"
    );
}

/// Limits on LTI plants and on formations are accepted, inline too.
#[test]
fn limits_on_lti_plants_and_formations_validate() {
    for file in [
        "experiments/lti-unicycle-cruise.json",
        "experiments/formation-hexagon.json",
        "experiments/thesis-3.1.1.json",
    ] {
        let mut doc = relocatable(file);
        doc["actuation"] = json!({"u_max": 1, "margin": 0});
        assert_eq!(inline_points(doc).len(), 1, "{file}");
    }
}
