//! Robustness: no panic is reachable from input; numbers stay finite;
//! interrupted runs keep what they finished.

use crate::common::*;
use crate::strategies::{self, bases, mutate, paths};
use proptest::prelude::*;
use rendezvous::experiment::Document;
use rendezvous::protocol::{RunId, Runner};
use serde_json::{Value, json};

proptest! {
    // A fixed seed keeps CI deterministic; PROPTEST_RNG_SEED=N explores others.
    #![proptest_config(strategies::config(2000))]

    /// Mutated documents (deletions, type swaps, extreme numbers) give a
    /// clean error or a valid scenario that runs; never a panic.
    #[test]
    fn mutated_experiments_never_panic(base in 0usize..5, edits in strategies::edits()) {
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
/// lands ε before the agents' arrival) are clamped by T_min, and a clamp
/// landing within ε_tf of t_f changes nothing; nothing non-finite reaches
/// the outputs, and every agent still arrives.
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
        // The late downlink (round 1 at t = 4, landing at 20 − ε, carrying
        // min ETA ≈ 16.5) is clamped to 20 − ε + T_min. protocol.md "The events of a run": that
        // is a change only when it lands more than ε_tf = 2e-8 from t_f = 20.
        let late = rec
            .changes
            .iter()
            .any(|c| (c.t - (20.0 - eps)).abs() < 1e-9);
        let moves = (2e-8 - eps).abs() > 1e-9 * 20.0;
        assert_eq!(late, moves, "ε = {eps}: changes {:?}", rec.changes);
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

/// SIGTERM (a `kill`, a scheduler's time limit) is handled like Ctrl-C and
/// acts inside a long run: a 100 000-agent run of ~200 control instants
/// (seconds each in this profile) is abandoned at its next control instant,
/// the outputs are complete with `"complete": false`, the point that holds
/// no run has null statistics (not a success rate of 0), and the exit
/// status is 143. `--force` removed the temp files a killed run left.
/// (Issue 34 items 2, 3 and 4: before, the batch waited for its whole
/// chunk of runs, left `*.tmp-PID` files on SIGTERM and reported 0.)
#[cfg(unix)]
#[test]
fn sigterm_abandons_a_long_run_and_leaves_complete_files() {
    use std::process::{Command, Stdio};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("runs.csv.tmp-4242"), "half a file").unwrap();
    std::fs::write(out.join("notes.txt.tmp-1"), "not ours").unwrap();
    let exe = assert_cmd::cargo::cargo_bin("rendezvous");
    let child = Command::new(exe)
        .current_dir(root())
        .args(["run", "experiments/scale-k-nearest-100000.json"])
        .args(["--runs", "5", "--threads", "1", "--force"])
        .args(["--set", "protocol.tf0=40", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !out.join("experiment.json").exists() && start.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // Inside the first run (each takes several seconds).
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let signalled = std::time::Instant::now();
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let result = child.wait_with_output().unwrap();
    let took = signalled.elapsed().as_secs_f64();
    assert_eq!(result.status.code(), Some(143));
    // Generous for a loaded machine; waiting for the run to end takes
    // several seconds more, the whole chunk tens of seconds.
    assert!(took < 3.0, "exited {took:.2} s after SIGTERM");
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["complete"], json!(false));
    let p = &s["points"][0];
    assert_eq!(p["runs"], json!(0));
    assert_eq!(p["success_rate"], Value::Null);
    assert_eq!(p["success_ci95"], Value::Null);
    assert_eq!(p["metrics"]["rendezvous_time"]["mean"], Value::Null);
    // summary.csv: no run anywhere, so the success columns are empty at
    // every point and left out; the row says it holds 0 runs.
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("point,runs,complete"), "{csv}");
    assert_eq!(lines.next(), Some("0,0,false"), "{csv}");
    let table = String::from_utf8_lossy(&result.stdout).to_string();
    assert!(
        !table.contains("0.0000"),
        "no success rate for a point without runs: {table}"
    );
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert!(
        !names
            .iter()
            .any(|n| n.starts_with("runs.csv.tmp")
                || n.starts_with("summary") && n.contains(".tmp-")),
        "{names:?}"
    );
    assert!(names.contains(&"notes.txt.tmp-1".to_string()), "{names:?}");
}
