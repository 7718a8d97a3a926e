//! Issue: reliability — no panic is reachable from input; numbers stay
//! finite; interrupted runs keep what they finished.

use crate::common::*;
use proptest::prelude::*;
use rendezvous::experiment::Document;
use rendezvous::protocol::{RunId, Runner};
use serde_json::{Value, json};

/// Composed shipped documents to mutate (models inlined).
fn bases() -> Vec<Value> {
    [
        "experiments/thesis-3.1.2-central.json",
        "experiments/thesis-3.2.3b.json",
        "experiments/example-1d-moving-target.json",
        "experiments/example-2d-moving-target.json",
        "experiments/thesis-3.3.2-delay-sweep.json",
    ]
    .iter()
    .map(|f| Document::load(&root().join(f)).unwrap().root)
    .collect()
}

/// Every path in a document (objects and arrays, depth first).
fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                prefix.push(k.clone());
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                prefix.push(i.to_string());
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn nasty(k: usize) -> Value {
    match k % 16 {
        0 => Value::Null,
        1 => json!(true),
        2 => json!("x"),
        3 => json!([]),
        4 => json!({}),
        5 => json!(1e308),
        6 => json!(-1e308),
        7 => json!(-0.0),
        8 => json!(1e-308),
        9 => json!(0),
        10 => json!(-1),
        11 => json!(1e9),
        12 => json!(u64::MAX),
        13 => json!(3.7),
        14 => json!([1e308, -0.0]),
        _ => json!({"model": "none"}),
    }
}

fn mutate(doc: &mut Value, path: &[String], op: usize) {
    let Some((last, parent)) = path.split_last() else {
        return;
    };
    let mut cur = doc;
    for s in parent {
        cur = match cur {
            Value::Object(m) => m.get_mut(s).unwrap(),
            Value::Array(a) => &mut a[s.parse::<usize>().unwrap()],
            _ => return,
        };
    }
    match cur {
        Value::Object(m) => {
            if op.is_multiple_of(5) {
                m.remove(last);
            } else {
                m.insert(last.clone(), nasty(op));
            }
        }
        Value::Array(a) => {
            let i: usize = last.parse().unwrap();
            if op.is_multiple_of(5) {
                a.remove(i);
            } else {
                a[i] = nasty(op);
            }
        }
        _ => {}
    }
}

proptest! {
    // A fixed seed keeps CI deterministic; PROPTEST_RNG_SEED=N explores others.
    #![proptest_config(ProptestConfig {
        cases: 2000,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(
            std::env::var("PROPTEST_RNG_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(20_261_212),
        ),
        ..ProptestConfig::default()
    })]

    /// Mutated documents (deletions, type swaps, extreme numbers) give a
    /// clean error or a valid scenario that runs; never a panic.
    #[test]
    fn mutated_experiments_never_panic(base in 0usize..5, edits in prop::collection::vec((any::<usize>(), any::<usize>()), 1..4)) {
        let mut doc = bases()[base].clone();
        for (p, op) in edits {
            let mut all = Vec::new();
            paths(&doc, &mut Vec::new(), &mut all);
            if all.is_empty() { break; }
            let path = all[p % all.len()].clone();
            mutate(&mut doc, &path, op);
        }
        let Ok(d) = Document::from_value(doc, "mutated", &root().join("experiments")) else { return Ok(()) };
        let Ok(points) = d.points() else { return Ok(()) };
        let sc = &points[0].scenario;
        // Run what stays small; validation bounds the rest.
        let instants = (sc.t_max - sc.clock.t0) / sc.clock.du;
        if instants <= 2000.0 && sc.agents() <= 20 {
            let m = Runner::new(sc).run(RunId { seed: points[0].seed, run: 0 }, &mut ());
            for v in m.values().iter().flatten() {
                prop_assert!(v.is_finite());
            }
        }
    }
}

/// t_f updates arriving arbitrarily close to t_f (a delayed downlink that
/// lands ε before the agents' arrival) are clamped by T_min; nothing
/// non-finite reaches the outputs, and every agent still arrives.
#[test]
fn tf_updates_arbitrarily_close_to_tf_stay_finite() {
    for exp in 1..=14 {
        let eps = 10f64.powi(-exp);
        let p = points(
            "experiments/thesis-3.1.2-central.json",
            &[
                ("network.delay", r#"{"model": "none"}"#),
                (
                    "network.downlink_delay",
                    &format!(r#"{{"model": "constant", "value": {}}}"#, 16.0 - eps),
                ),
                ("protocol.estimator", "\"held-input\""),
                ("protocol.t_min", "2e-8"),
                ("protocol.t_freeze", "0"),
                ("disturbance.probability", "1"),
                ("disturbance.sigma", "0.05"),
            ],
        );
        let (m, rec, runner) = traced(&p[0], 0);
        assert!(runner.agents().iter().all(|a| a.arrived()), "ε = {eps}");
        for v in m.values().iter().flatten() {
            assert!(v.is_finite(), "ε = {eps}: {m:?}");
        }
        for s in &rec.samples {
            assert!(
                s.p.is_finite() && s.v.is_finite() && s.a.is_finite() && s.u.is_finite(),
                "ε = {eps}"
            );
        }
        // The late downlink (round 1 at t = 4, landing at 20 − ε) really
        // arrived just before t_f and was applied or clamped.
        assert!(
            rec.changes
                .iter()
                .any(|c| (c.t - (20.0 - eps)).abs() < 1e-9),
            "ε = {eps}: no change near t_f: {:?}",
            rec.changes
        );
    }
}

/// Ctrl-C: the runner stops between chunks, writes complete files for the
/// runs done so far with "complete": false, and exits 130.
#[cfg(unix)]
#[test]
fn sigint_keeps_finished_runs_and_exits_130() {
    use std::process::{Command, Stdio};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let exe = assert_cmd::cargo::cargo_bin("rendezvous");
    let mut child = Command::new(exe)
        .current_dir(root())
        .args([
            "run",
            "experiments/thesis-3.2.3b.json",
            "--runs",
            "5000000",
            "--threads",
            "2",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the run is under way (its experiment record is written first).
    let start = std::time::Instant::now();
    while !out.join("experiment.json").exists() && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130));
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["complete"], json!(false));
    let done = s["points"][0]["runs"].as_u64().unwrap();
    assert!(done > 0 && done < 5_000_000, "{done}");
    let rows = std::fs::read_to_string(out.join("runs.csv"))
        .unwrap()
        .lines()
        .count() as u64;
    assert_eq!(rows, done + 1, "runs.csv holds exactly the finished runs");
    // No temp file is left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(!name.contains(".tmp-"), "{name}");
    }
    // An interrupted shard is refused by merge.
    let exe = assert_cmd::cargo::cargo_bin("rendezvous");
    let st = Command::new(exe)
        .args(["merge"])
        .arg(&out)
        .arg("--out")
        .arg(tmp.path().join("m"))
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
}
