//! General LTI plants (protocol.md "Agents"): plan, flow and energy against an
//! independent reference; chain-as-LTI against the chain fast path;
//! undisturbed fleets; heterogeneous fleets; validation errors.

use crate::common::{inline_points, points, read_json, relocatable, root, run, shipped};
use crate::montecarlo::bin;
use nalgebra::{DMatrix, DVector};
use rendezvous::plant::lti::{LtiPlant, MAX_STATES};
use rendezvous::plant::{AnySignal, Goal, Plant, Spend};
use serde_json::json;

/// e^M by a Taylor series with scaling and squaring (the test's own
/// reference; the plant uses nalgebra's Padé exponential).
fn expm_ref(m: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = m.iter().map(|v| v.abs()).sum::<f64>();
    let mut s = 0;
    while norm / 2f64.powi(s) > 0.25 {
        s += 1;
    }
    let a = m / 2f64.powi(s);
    let n = m.nrows();
    let mut e = DMatrix::identity(n, n);
    let mut term = DMatrix::identity(n, n);
    for k in 1..30 {
        term = &term * &a / k as f64;
        e += &term;
    }
    for _ in 0..s {
        e = &e * &e;
    }
    e
}

/// ∫₀ᵀ f(σ) dσ by 8-point Gauss–Legendre on `pieces` equal pieces.
fn quad(t: f64, pieces: usize, f: impl Fn(f64) -> DMatrix<f64>) -> DMatrix<f64> {
    const X: [f64; 4] = [
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    let h = t / pieces as f64;
    let mut acc: Option<DMatrix<f64>> = None;
    for p in 0..pieces {
        let mid = (p as f64 + 0.5) * h;
        for (x, w) in X.iter().zip(&W) {
            for sgn in [-1.0, 1.0] {
                let v = f(mid + sgn * x * h / 2.0) * (w * h / 2.0);
                acc = Some(match acc {
                    Some(a) => a + v,
                    None => v,
                });
            }
        }
    }
    acc.unwrap()
}

struct Case {
    name: &'static str,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    position: Vec<usize>,
    velocity: Vec<usize>,
    x0: Vec<f64>,
    goal: (Vec<f64>, Vec<f64>),
    t: f64,
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "damped oscillator (ω = 2, ζ = 0.1)",
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            position: vec![0],
            velocity: vec![1],
            x0: vec![3.0, -1.0],
            goal: (vec![0.5], vec![0.0]),
            t: 6.0,
        },
        Case {
            name: "stiff mode λ = −50 over T = 30",
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, -50.0]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            position: vec![0],
            velocity: vec![1],
            x0: vec![4.0, 0.5],
            goal: (vec![-2.0], vec![0.1]),
            t: 30.0,
        },
        Case {
            name: "unstable mode (eigenvalues ±1)",
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            position: vec![0],
            velocity: vec![1],
            x0: vec![1.0, 0.0],
            goal: (vec![0.0], vec![0.0]),
            t: 8.0,
        },
        Case {
            name: "coupled 2-axis (Clohessy–Wiltshire, n = 0.1)",
            a: DMatrix::from_row_slice(
                4,
                4,
                &[
                    0.0, 0.0, 1.0, 0.0, //
                    0.0, 0.0, 0.0, 1.0, //
                    0.03, 0.0, 0.0, 0.2, //
                    0.0, 0.0, -0.2, 0.0,
                ],
            ),
            b: DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]),
            position: vec![0, 1],
            velocity: vec![2, 3],
            x0: vec![5.0, -20.0, 0.0, 0.3],
            goal: (vec![1.0, 2.0], vec![0.0, -0.1]),
            t: 20.0,
        },
    ]
}

fn state(v: &[f64]) -> [f64; MAX_STATES] {
    let mut s = [0.0; MAX_STATES];
    s[..v.len()].copy_from_slice(v);
    s
}

fn goal_of(c: &Case) -> Goal {
    let mut g = Goal::default();
    g.position[..c.goal.0.len()].copy_from_slice(&c.goal.0);
    g.velocity[..c.goal.1.len()].copy_from_slice(&c.goal.1);
    g
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale.max(a.abs()).max(b.abs())
}

/// protocol.md "Agents": the Gramian (scaling and doubling), the plan's trajectory and
/// its exact energy equal a reference built in the test (Taylor exponential,
/// Gauss–Legendre quadrature of W(T) and of the forced response) to 1e-9
/// relative. One plan is flown in segments of 0.2 s (advance and shift, as
/// between events) and, separately, replanned from the reached state at
/// every segment as the simulator does (the same trajectory in exact
/// arithmetic: principle of optimality). The stiff case is the one a
/// costate propagated forward by e^{−Aᵀτ} gets wrong (2e-9 in energy at
/// 0.2 s segments, 10⁵× at 0.5 s): the signal is anchored at the plan's end.
#[test]
fn lti_plan_flow_and_energy_match_an_independent_reference() {
    for c in cases() {
        let m = c.a.nrows();
        let plant = LtiPlant::new(
            c.a.clone(),
            c.b.clone(),
            &c.position,
            Some(&c.velocity),
            None,
        );
        let at = c.a.transpose();
        let bbt = &c.b * c.b.transpose();
        let e = |s: f64| expm_ref(&(&c.a * s));
        // W(T) by quadrature.
        let w_ref = quad(c.t, 3000, |s| {
            let es = e(s);
            &es * &bbt * es.transpose()
        });
        let (w, phi) = plant.gramian(c.t);
        let wscale = w_ref.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for i in 0..m {
            for j in 0..m {
                let r = rel(w[(i, j)], w_ref[(i, j)], 1e-12 * wscale);
                assert!(
                    r < 1e-9,
                    "{}: W[{i},{j}] {} vs {} ({r:e})",
                    c.name,
                    w[(i, j)],
                    w_ref[(i, j)]
                );
            }
        }
        let phi_ref = e(c.t);
        assert!(
            (&phi - &phi_ref).norm() <= 1e-10 * phi_ref.norm(),
            "{}: e^(AT)",
            c.name
        );

        // Reference plan: λ = W⁻¹ d, u(s) = Bᵀ e^{Aᵀ(T−s)} λ, J = ½ dᵀ W⁻¹ d.
        let x0 = DVector::from_column_slice(&c.x0);
        let mut xg = DVector::zeros(m);
        for (ax, &k) in c.position.iter().enumerate() {
            xg[k] = c.goal.0[ax];
            xg[c.velocity[ax]] = c.goal.1[ax];
        }
        let d = &xg - &phi_ref * &x0;
        let lambda = w_ref.clone().lu().solve(&d).unwrap();
        let j_ref = 0.5 * d.dot(&lambda);
        let x_ref = |t: f64| -> DVector<f64> {
            let forced = quad(t, 600, |s| {
                let v = e(t - s) * &c.b * c.b.transpose() * expm_ref(&(&at * (c.t - s))) * &lambda;
                DMatrix::from_column_slice(m, 1, v.as_slice())
            });
            e(t) * &x0 + forced.column(0)
        };

        // Fly it: advance exactly, accumulate energy.
        for replan in [false, true] {
            let goal = goal_of(&c);
            let mut x = rendezvous::plant::AnyState::Lti(state(&c.x0));
            let any = rendezvous::plant::AnyPlant::Lti(plant.clone());
            let mut spend = Spend::default();
            let steps = (c.t / 0.2).round() as usize;
            let checks = [steps / 3, 2 * steps / 3, steps];
            let mut u: AnySignal = any.plan(&x, &goal, c.t);
            for k in 0..steps {
                let t = k as f64 * 0.2;
                if replan {
                    u = any.plan(&x, &goal, c.t - t);
                }
                assert!(!any.failed(&u), "{}: plan failed at t = {t}", c.name);
                any.advance(&mut x, &mut u, &[1.0; 4], false, 0.2, &mut spend);
                if checks.contains(&(k + 1)) {
                    let tr = (k + 1) as f64 * 0.2;
                    let reference = x_ref(tr);
                    let xs = x.as_lti().unwrap();
                    let scale = reference.amax().max(1.0);
                    for i in 0..m {
                        let r = (xs[i] - reference[i]).abs() / scale;
                        assert!(
                            r < 1e-9,
                            "{}: x[{i}] at t = {tr}: {} vs {} ({r:e})",
                            c.name,
                            xs[i],
                            reference[i]
                        );
                    }
                }
            }
            let r = rel(spend.energy, j_ref, 0.0);
            assert!(
                r < 1e-9,
                "{}: energy {} vs J* {} ({r:e})",
                c.name,
                spend.energy,
                j_ref
            );
            // The goal is reached (the last check was at T).
            let xs = x.as_lti().unwrap();
            for i in 0..m {
                assert!(
                    (xs[i] - xg[i]).abs() < 1e-9 * (1.0 + x0.amax()),
                    "{}: goal x[{i}]",
                    c.name
                );
            }
        }
    }
}

/// A horizon whose Gramian does not factorise fails the plan (flagged,
/// never a NaN); validation refuses such horizons for shipped inputs.
#[test]
fn a_singular_gramian_fails_the_plan_instead_of_writing_nan() {
    let plant = rendezvous::plant::AnyPlant::Lti(LtiPlant::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
        &[0],
        Some(&[1]),
        None,
    ));
    let x = rendezvous::plant::AnyState::Lti(state(&[1.0, 0.0]));
    let u = plant.plan(&x, &Goal::default(), 0.0);
    assert!(plant.failed(&u));
    let ok = plant.plan(&x, &Goal::default(), 1.0);
    assert!(!plant.failed(&ok));
}

/// The LTI form of a shipped chain's dynamics: axis-major state
/// [p, v, …] per axis, one input per axis.
fn chain_as_lti(order: usize, axes: usize) -> serde_json::Value {
    let m = order * axes;
    let mut a = vec![vec![0.0; m]; m];
    let mut b = vec![vec![0.0; axes]; m];
    for ax in 0..axes {
        for i in 0..order - 1 {
            a[ax * order + i][ax * order + i + 1] = 1.0;
        }
        b[ax * order + order - 1][ax] = 1.0;
    }
    let mut model = json!({
        "model": "lti", "A": a, "B": b,
        "position": (0..axes).map(|ax| ax * order).collect::<Vec<_>>(),
    });
    if order >= 2 {
        model["velocity"] = json!((0..axes).map(|ax| ax * order + 1).collect::<Vec<_>>());
    }
    model
}

/// protocol.md "Agents": a chain written as an LTI plant gives the fast path's results
/// to 1e-9 relative with the `plan` estimator and the disturbance on, for
/// every metric but the sampled peak_input — over the first runs of every
/// shipped chain experiment (first sweep point).
#[test]
fn chain_as_lti_reproduces_the_chain_fast_path() {
    let mut compared = 0;
    for file in shipped() {
        let doc = read_json(&file);
        let dynamics = if let Some(rel) = doc["dynamics"].as_str() {
            read_json(&file.parent().unwrap().join(rel))
        } else {
            doc["dynamics"].clone()
        };
        // Under actuator limits an LTI plant's peaks are sampled (the
        // chain's are exact), so T_feas and with it t_f differ by more.
        if dynamics["model"].as_str().unwrap_or("chain") != "chain"
            || doc.get("actuation").is_some()
        {
            continue;
        }
        // A sweep of the estimator would override the patch to `plan`.
        if doc["sweep"].get("protocol.estimator").is_some() {
            continue;
        }
        let order = dynamics["order"].as_u64().unwrap() as usize;
        let axes = dynamics["axes"].as_u64().unwrap() as usize;
        // Accelerations given per agent are a chain-only field.
        if doc["agents"]
            .as_array()
            .is_some_and(|l| l.iter().any(|a| a.get("acceleration").is_some()))
        {
            continue;
        }
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let rel_path = format!("experiments/{name}");
        let chain = points(&rel_path, &[("protocol.estimator", "\"plan\"")]);
        let lti_model = chain_as_lti(order, axes).to_string();
        let lti = points(
            &rel_path,
            &[("protocol.estimator", "\"plan\""), ("dynamics", &lti_model)],
        );
        let a = run(&chain[0], 4);
        let b = run(&lti[0], 4);
        for (run_i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(x.success, y.success, "{name} run {run_i}: success");
            for (k, metric) in rendezvous::metrics::RunMetrics::NAMES.iter().enumerate() {
                if *metric == "peak_input" || *metric == "numerical_failures" {
                    continue;
                }
                let (u, v) = (x.values()[k], y.values()[k]);
                match (u, v) {
                    (Some(u), Some(v)) => assert!(
                        (u - v).abs() <= 1e-9 * u.abs().max(v.abs()).max(1.0),
                        "{name} run {run_i}: {metric} {u} vs {v}"
                    ),
                    (None, None) => {}
                    _ => panic!("{name} run {run_i}: {metric} {u:?} vs {v:?}"),
                }
            }
            // The sampled peak is below the exact one and close to it.
            let (pu, pv) = (x.arrival.peak_input.unwrap(), y.arrival.peak_input.unwrap());
            assert!(
                pv <= pu * (1.0 + 1e-9) && pv >= 0.9 * pu,
                "{name}: peak {pu} vs {pv}"
            );
            assert_eq!(y.plant.numerical_failures, Some(0));
        }
        compared += 1;
    }
    assert!(compared >= 15, "only {compared} chain experiments compared");
}

/// protocol.md "Agents"'s matched-arrival test: an undisturbed LTI fleet on a perfect
/// network with held-input ETAs never changes t_f, and meets exactly.
#[test]
fn undisturbed_lti_fleets_report_no_tf_updates() {
    for file in [
        "experiments/lti-quadrotor-moving-target.json",
        "experiments/lti-orbital-rendezvous.json",
        "experiments/lti-unicycle-cruise.json",
        "experiments/lti-heterogeneous-fleet.json",
    ] {
        let pts = points(
            file,
            &[
                ("disturbance", r#"{"model": "none"}"#),
                ("network.delay", r#"{"model": "none"}"#),
                ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
            ],
        );
        for m in run(&pts[0], 3) {
            assert_eq!(m.agents.tf_updates, 0, "{file}");
            assert!(m.success, "{file}");
            assert!(
                m.arrival.max_miss.unwrap() < 1e-9,
                "{file}: miss {:?}",
                m.arrival.max_miss
            );
            assert_eq!(m.arrival.arrival_spread, Some(0.0), "{file}");
        }
    }
}

/// Every shipped LTI experiment runs and mostly succeeds (the thesis-style
/// disturbance and networks on), with no numerical failure.
#[test]
fn shipped_lti_experiments_meet() {
    for (file, min_success) in [
        ("experiments/lti-quadrotor-moving-target.json", 0.9),
        ("experiments/lti-orbital-rendezvous.json", 0.95),
        ("experiments/lti-unicycle-cruise.json", 0.95),
        ("experiments/lti-heterogeneous-fleet.json", 0.95),
    ] {
        let pts = points(file, &[]);
        let ms = run(&pts[0], 100);
        let ok = ms.iter().filter(|m| m.success).count() as f64 / ms.len() as f64;
        assert!(ok >= min_success, "{file}: success {ok}");
        assert!(
            ms.iter().all(|m| m.plant.numerical_failures == Some(0)),
            "{file}"
        );
    }
}

/// A heterogeneous fleet: each agent keeps its own plant (a chain agent
/// with a chain-only field beside an LTI agent), and an inline plant equal
/// to another agent's shares it.
#[test]
fn heterogeneous_fleets_give_each_agent_its_plant() {
    let mut doc = relocatable("experiments/lti-heterogeneous-fleet.json");
    let quad = root().join("models/dynamics/quadrotor-planar.json");
    doc["agents"][0]["acceleration"] = json!([0.1, 0.0]);
    doc["agents"][2]["dynamics"] = read_json(&quad);
    doc["agents"].as_array_mut().unwrap().push(json!({
        "dynamics": quad.to_string_lossy(), "position": [5, 5]
    }));
    let pts = inline_points(doc);
    let sc = &pts[0].scenario;
    assert_eq!(
        sc.plants.len(),
        3,
        "chain, damped, quadrotor (shared by agents 2 and 3)"
    );
    assert_eq!(sc.plant_of, vec![0, 1, 2, 2]);
    assert!(sc.order.is_none());
    for m in run(&pts[0], 20) {
        assert_eq!(m.plant.numerical_failures, Some(0));
        assert!(m.arrival.rendezvous_time.is_some());
    }
}

fn write(dir: &std::path::Path, name: &str, v: &serde_json::Value) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, v.to_string()).unwrap();
    p
}

/// Bad LTI plants: exit 2 with the file and the JSON path named.
#[test]
fn bad_lti_plants_are_refused_with_the_file_and_path() {
    let tmp = tempfile::tempdir().unwrap();
    let good = read_json(&root().join("models/dynamics/damped-double-integrator-2d.json"));
    let mut uncontrollable = good.clone();
    // Axis y has no input: (A, B) is not controllable.
    uncontrollable["B"] = json!([[0], [1], [0], [0]]);
    let mut non_square = good.clone();
    non_square["A"] = json!([[0, 1, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]);
    let mut bad_b = good.clone();
    bad_b["B"] = json!([[0, 0], [1, 0], [0, 1]]);
    let mut bad_index = good.clone();
    bad_index["position"] = json!([0, 7]);
    let mut chain_field = good.clone();
    chain_field["order"] = json!(2);
    for (model, path, words) in [
        (&uncontrollable, "`dynamics`", "not controllable"),
        (&non_square, "`dynamics.A`", "square"),
        (&bad_b, "`dynamics.B`", "rows"),
        (&bad_index, "`dynamics.position.1`", "out of range"),
        (&chain_field, "`dynamics.order`", "chain"),
    ] {
        let mf = write(tmp.path(), "plant.json", model);
        let mut doc = relocatable("experiments/lti-unicycle-cruise.json");
        doc["dynamics"] = json!(mf.to_string_lossy());
        let f = write(tmp.path(), "e.json", &doc);
        let a = bin().arg("validate").arg(&f).assert().code(2);
        let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
        assert!(err.contains("plant.json"), "names the model file: {err}");
        assert!(err.contains(path), "names {path}: {err}");
        assert!(err.contains(words), "says {words}: {err}");
    }
    // history-fit needs chains.
    let mut doc = relocatable("experiments/lti-unicycle-cruise.json");
    doc["protocol"]["estimator"] = json!("history-fit");
    let f = write(tmp.path(), "e.json", &doc);
    let a = bin().arg("validate").arg(&f).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("protocol.estimator") && err.contains("held-input"),
        "{err}"
    );
    // A per-agent plant with another number of axes.
    let mut doc = relocatable("experiments/lti-heterogeneous-fleet.json");
    doc["agents"][1]["dynamics"] = json!({"order": 2, "axes": 1});
    let f = write(tmp.path(), "e.json", &doc);
    let a = bin().arg("validate").arg(&f).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("agents.1.dynamics") && err.contains("axes"),
        "{err}"
    );
    // An LTI agent's full state of the wrong length.
    let mut doc = relocatable("experiments/lti-unicycle-cruise.json");
    doc["agents"][0] = json!({"state": [1, 2, 3]});
    let f = write(tmp.path(), "e.json", &doc);
    let a = bin().arg("validate").arg(&f).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("agents.0.state") && err.contains("4 values"),
        "{err}"
    );
}

/// An unstable plant (eigenvalues ±0.5) with held-input ETAs and a strong
/// disturbance runs with finite metrics (a NaN fails a debug assertion);
/// over a horizon where its scaled Gramian is numerically singular
/// (e^{−2λT} below 10⁻¹²) validation refuses it, naming `dynamics`.
#[test]
fn an_unstable_plant_with_held_input_never_panics_or_writes_nan() {
    let mut doc = relocatable("experiments/lti-unicycle-cruise.json");
    doc["dynamics"] = json!({
        "model": "lti", "A": [[0, 1], [0.25, 0]], "B": [[0], [1]],
        "position": [0], "velocity": [1]
    });
    doc["target"] = json!({"position": [0]});
    doc["agents"] = json!([{"position": [3]}, {"position": [-2]}, {"position": [5]}]);
    doc["disturbance"] =
        json!({"model": "sporadic-multiplicative", "probability": 0.5, "sigma": 0.2});
    doc["protocol"]["t_max"] = json!(25.0);
    let pts = inline_points(doc.clone());
    let ms = run(&pts[0], 30);
    assert!(
        ms.iter()
            .all(|m| m.arrival.rendezvous_time.is_some() && m.plant.numerical_failures == Some(0))
    );
    assert!(ms.iter().any(|m| m.agents.tf_updates > 0));
    doc["protocol"]["t_max"] = json!(200.0);
    let err = crate::common::inline_error(doc);
    assert_eq!(err.path, "dynamics", "{err:?}");
    assert!(err.msg.contains("reciprocal condition number"), "{err:?}");
}
