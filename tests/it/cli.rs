//! The command line: every bad input gets exit 2 and a message naming the
//! file and JSON path, and writes nothing; every subcommand works.

use crate::common::root;
use crate::montecarlo::bin;
use serde_json::{Value, json};
use std::path::Path;

/// A small valid experiment with every model inline.
fn base() -> Value {
    json!({
        "name": "cli-base",
        "seed": 3,
        "runs": 4,
        "dynamics": {"order": 3, "axes": 1},
        "target": {"position": [0], "velocity": [0]},
        "network": {"topology": "all-to-all", "delay": {"model": "folded-normal", "mu": 0, "sigma": 0.9}, "h_max": 1.0},
        "disturbance": {"model": "sporadic-multiplicative", "probability": 0.1, "sigma": 0.02},
        "protocol": {"tf0": 20, "control_period": 0.4, "comm_period": 4, "estimator": "history-fit",
                     "fusion": {"rule": "min", "fallback": "last-received"}},
        "agents": [{"position": [10]}, {"position": [15]}, {"position": [20]}]
    })
}

fn set(doc: &mut Value, path: &str, v: Value) {
    let mut cur = doc;
    let segs: Vec<&str> = path.split('.').collect();
    for s in &segs[..segs.len() - 1] {
        cur = match s.parse::<usize>() {
            Ok(i) => &mut cur[i],
            Err(_) => &mut cur[*s],
        };
    }
    let last = segs[segs.len() - 1];
    match last.parse::<usize>() {
        Ok(i) => cur[i] = v,
        Err(_) => cur[last] = v,
    }
}

fn remove(doc: &mut Value, path: &str) {
    let (parent, key) = path.rsplit_once('.').map_or(("", path), |(p, k)| (p, k));
    let mut cur = doc;
    for s in parent.split('.').filter(|s| !s.is_empty()) {
        cur = &mut cur[s];
    }
    cur.as_object_mut().unwrap().remove(key);
}

enum Case {
    /// Set a path to a value.
    Set(&'static str, Value),
    /// Remove a key.
    Remove(&'static str),
    /// Replace the whole file text.
    Text(&'static str),
    /// Extra CLI flags on the valid base.
    Flags(&'static [&'static str]),
}

/// Each case: what is wrong, and the text the message must contain (the
/// offending JSON path, or the flag).
fn cases() -> Vec<(Case, &'static str)> {
    use Case::*;
    vec![
        // Adaptive runs (the README's "Runs until the answer is known").
        (Set("runs", json!(0)), "`runs`"),
        (Set("runs", json!(2.5)), "`runs`"),
        (Set("runs", json!({"max": 10})), "`runs`"),
        (Set("runs", json!({"until": {}, "max": 10})), "`runs.until`"),
        (
            Set(
                "runs",
                json!({"until": {"success_ci95_halfwidth": 0}, "max": 10}),
            ),
            "`runs.until.success_ci95_halfwidth`",
        ),
        (
            Set(
                "runs",
                json!({"until": {"succes_ci95_halfwidth": 0.1}, "max": 10}),
            ),
            "`runs.until.succes_ci95_halfwidth`",
        ),
        (
            Set(
                "runs",
                json!({"until": {"median_ci95_rel": {"energi": 0.1}}, "max": 10}),
            ),
            "`runs.until.median_ci95_rel.energi`",
        ),
        (
            Set(
                "runs",
                json!({"until": {"median_ci95_rel": {"energy": -1}}, "max": 10}),
            ),
            "`runs.until.median_ci95_rel.energy`",
        ),
        (
            Set(
                "runs",
                json!({"until": {"success_ci95_halfwidth": 0.1}, "max": 0}),
            ),
            "`runs.max`",
        ),
        (
            Set(
                "runs",
                json!({"until": {"success_ci95_halfwidth": 0.1}, "max": 10, "block": 0}),
            ),
            "`runs.block`",
        ),
        (
            Set(
                "runs",
                json!({"until": {"success_ci95_halfwidth": 0.1}, "max": 100_000_000u64}),
            ),
            "lower `runs.max`",
        ),
        (Set("protocol.tf0", json!(-1)), "`protocol.tf0`"),
        (Set("protocol.tf0", json!("20")), "`protocol.tf0`"),
        (Set("protocol.tf0", json!(1e308)), "`protocol.t_max`"),
        (
            Set("protocol.control_period", json!(0)),
            "`protocol.control_period`",
        ),
        (
            Set("protocol.control_period", json!(-0.4)),
            "`protocol.control_period`",
        ),
        (
            Set("protocol.control_period", json!(1e-308)),
            "`protocol.control_period`",
        ),
        (
            Set("protocol.comm_period", json!(1.0)),
            "`protocol.comm_period`",
        ),
        (
            Set("protocol.comm_period", json!(1.2)),
            "`protocol.comm_period`",
        ),
        (Remove("protocol.comm_period"), "`protocol.comm_period`"),
        (Set("protocol.t_max", json!(10)), "`protocol.t_max`"),
        (Set("protocol.t_min", json!(0)), "`protocol.t_min`"),
        (Set("protocol.t_freeze", json!(-1)), "`protocol.t_freeze`"),
        (
            Set("protocol.estimator", json!("oracle")),
            "`protocol.estimator`",
        ),
        (
            Set("protocol.fusion.rule", json!("mode")),
            "`protocol.fusion.rule`",
        ),
        (Set("protocol.tff", json!(1)), "`protocol.tff`"),
        (Set("dynamics.order", json!(5)), "`dynamics.order`"),
        (Set("dynamics.order", json!(4)), "`protocol.estimator`"),
        (Set("dynamics.axes", json!(0)), "`dynamics.axes`"),
        (Set("dynamics.axes", json!(-1)), "`dynamics.axes`"),
        // The csma transport (docs/reference/csma.md) replaces the delay model.
        (
            Set(
                "network",
                json!({"transport": {"model": "csma", "data_rate": 5}}),
            ),
            "`network.transport.data_rate`",
        ),
        (
            Set(
                "network",
                json!({"transport": {"model": "csma", "cw_min": 64, "cw_max": 31}}),
            ),
            "`network.transport.cw_min`",
        ),
        (
            Set(
                "network",
                json!({"transport": {"model": "csma", "jitter": -1}}),
            ),
            "`network.transport.jitter`",
        ),
        (
            Set(
                "network",
                json!({"transport": {"model": "csma", "range": 0}}),
            ),
            "`network.transport.range`",
        ),
        // What the issue called a medium is a transport: the refusal says so.
        (
            Set("network.medium", json!({"model": "csma"})),
            "`network.transport: {\"model\": \"csma\", …}`",
        ),
        (Set("network.h_max", json!(5)), "`network.h_max`"),
        (Set("network.h_max", json!(0)), "`network.h_max`"),
        (Set("network.topology", json!("ring")), "`network.topology`"),
        (
            Set("network.delay", json!({"model": "gamma"})),
            "`network.delay.model`",
        ),
        (
            Set(
                "network.delay",
                json!({"model": "uniform", "low": 0.5, "high": 0.1}),
            ),
            "`network.delay.high`",
        ),
        (
            Set("network.delay", json!({"model": "exponential", "mean": 0})),
            "`network.delay.mean`",
        ),
        (
            Set("network.delay.sigma", json!(-0.9)),
            "`network.delay.sigma`",
        ),
        (
            Set("network.loss", json!({"model": "bernoulli", "p": 1.5})),
            "`network.loss.p`",
        ),
        (
            Set(
                "network.loss",
                json!({"model": "gilbert-elliott", "p_good_bad": 0.1, "p_bad_good": -0.2}),
            ),
            "`network.loss.p_bad_good`",
        ),
        (
            Set(
                "network.downlink_delay",
                json!({"model": "constant", "value": 0.1}),
            ),
            "`network.downlink_delay`",
        ),
        (Set("network.link", json!({})), "`network.link`"),
        (
            Set("network.link", json!({"range": 0})),
            "`network.link.range`",
        ),
        (
            Set(
                "network.link",
                json!({"loss_by_distance": {"d50": 3, "width": 0}}),
            ),
            "`network.link.loss_by_distance.width`",
        ),
        (
            Set("network.link", json!({"range": 5, "reach": 2})),
            "`network.link.reach`",
        ),
        (
            Set("disturbance.probability", json!(-0.1)),
            "`disturbance.probability`",
        ),
        (
            Set("disturbance.sigma", json!(-0.02)),
            "`disturbance.sigma`",
        ),
        (Remove("disturbance.sigma"), "`disturbance`"),
        (Set("agents", json!([])), "`agents`"),
        (Remove("agents"), "`agents`"),
        (
            Set("agents.1.position", json!([15, 2])),
            "`agents.1.position`",
        ),
        (
            Set("agents.0.velocity", json!([1, 2])),
            "`agents.0.velocity`",
        ),
        (
            Set("agents.2.position.0", json!(1e300)),
            "`agents.2.position.0`",
        ),
        (
            Set("agents.2.position.0", json!(null)),
            "`agents.2.position.0`",
        ),
        (
            Set("fleet", json!({"count": 3, "from": [0], "to": [1]})),
            "`fleet`",
        ),
        (Set("target.velocity", json!([1, 1])), "`target.velocity`"),
        (Set("success.max_spread", json!(-1)), "`success.max_spread`"),
        (Set("trace.dt", json!(0)), "`trace.dt`"),
        (Set("runs", json!(0)), "`runs`"),
        (Set("runs", json!(-5)), "`runs`"),
        (Set("runs", json!(u64::MAX)), "split it with --shard"),
        (Set("name", json!("a/b")), "`name`"),
        (
            Set("sweep", json!({"protocol.tff": [1, 2]})),
            "`sweep.protocol.tff`",
        ),
        (
            Set("sweep", json!({"protocol.tf0": []})),
            "`sweep.protocol.tf0`",
        ),
        (
            Set("sweep", json!({"network.h_max": [0.5, 7]})),
            "`network.h_max`",
        ),
        (
            Set("dynamics", json!("../no/such/model.json")),
            "model.json",
        ),
        (Set("foo", json!(1)), "`foo`"),
        (
            Set("protocol.delayed", json!({"commit": {"delay": 4}})),
            "`protocol.delayed.commit.delay`",
        ),
        (
            Set("protocol.delayed", json!({"age_compensation": true})),
            "`protocol.delayed.age_compensation`",
        ),
        (
            Set("protocol.delayed.late", json!("keep")),
            "`protocol.delayed.late`",
        ),
        (
            Set("protocol.delayed", json!({"commit": {"delay": 1, "x": 2}})),
            "`protocol.delayed.commit`",
        ),
        (Set("actuation", json!({"u_max": 0})), "`actuation.u_max`"),
        (
            Set("actuation", json!({"u_max": 1, "margin": 1})),
            "`actuation.margin`",
        ),
        (
            Set("actuation", json!({"u_max": 1, "limit": 2})),
            "`actuation.limit`",
        ),
        // Issue 34 item 8: a wrong type inside a model is reported at its
        // field, not at the model.
        (
            Set("network.delay.mu", json!("100ms")),
            "`network.delay.mu`",
        ),
        (
            Set("network.delay.model", json!(3)),
            "`network.delay.model`",
        ),
        (Set("disturbance.sigma", json!("2%")), "`disturbance.sigma`"),
        // Issue 34 item 1: overlapping sweep paths would mislabel data.
        (
            Set(
                "sweep",
                json!({"network.delay.sigma": [0.1], "network.delay": [{"model": "none"}]}),
            ),
            "`network.delay.sigma` lies inside `network.delay`",
        ),
        (
            Set(
                "sweep",
                json!({"network.delay": [{"model": "none"}], "network.delay.sigma": [0.1]}),
            ),
            "overlapping sweep paths",
        ),
        // Issue 34 items 8 and 9: a sweep typo says it is the sweep's, a
        // label given twice is refused.
        (
            Set("sweep", json!({"network.delay.muu": [0.1]})),
            "`sweep.network.delay.muu`",
        ),
        (
            Set(
                "sweep",
                json!({"protocol.tf0": [{"$label": "a", "$value": 20}, {"$label": "a", "$value": 21}]}),
            ),
            "`sweep.protocol.tf0.1`",
        ),
        (
            Text("{\"name\": \"x\", \"protocol\": {\"tf0\": 20, \"tf0\": 30}}"),
            "`protocol.tf0`: the key `tf0` appears twice",
        ),
        (
            Flags(&["--set", "network.delay.muu=1"]),
            "nearest valid ones here: `mu`",
        ),
        // Issue 34 item 9: k-nearest needs k < N.
        (
            Set(
                "network",
                json!({"topology": "graph", "graph": {"kind": "k-nearest", "k": 3}}),
            ),
            "`network.graph.k`: expected k < N = 3",
        ),
        (Text("{\"name\": \"x\", "), "line 1"),
        (Text("[1, 2]"), "expected a JSON object"),
        (Flags(&["--threads", "0"]), "--threads"),
        (Flags(&["--runs", "0"]), "--runs"),
        (Flags(&["--shard", "3/2"]), "--shard"),
        (Flags(&["--shard", "x"]), "--shard"),
        (Flags(&["--shard", "0/2"]), "--shard"),
        (Flags(&["--set", "protocol.tf0"]), "--set"),
        (Flags(&["--set", "protocl.tf0=3"]), "`protocl`"),
        (Flags(&["--set", "agents.9.position=[1]"]), "`agents.9`"),
        (Flags(&["--set", "protocol.tf0=-3"]), "`protocol.tf0`"),
        (Flags(&["--set", "sweep.x=1"]), "`sweep.x`"),
        (Flags(&["--trace", "100000"]), "--trace"),
    ]
}

/// The table of bad inputs: exit 2, the path in the message, no output.
#[test]
fn bad_inputs_exit_2_naming_the_path_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let list = cases();
    assert!(list.len() >= 30);
    for (k, (case, needle)) in list.into_iter().enumerate() {
        let file = tmp.path().join(format!("case{k}.json"));
        let mut doc = base();
        let mut flags: Vec<&str> = Vec::new();
        match &case {
            Case::Set(p, v) => set(&mut doc, p, v.clone()),
            Case::Remove(p) => remove(&mut doc, p),
            Case::Flags(f) => flags.extend(f.iter()),
            Case::Text(_) => {}
        }
        let text = match &case {
            Case::Text(t) => t.to_string(),
            _ => serde_json::to_string_pretty(&doc).unwrap(),
        };
        std::fs::write(&file, text).unwrap();
        let out = tmp.path().join(format!("out{k}"));
        let assert = bin()
            .args(["run"])
            .arg(&file)
            .args(&flags)
            .arg("--out")
            .arg(&out)
            .assert()
            .code(2);
        let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
        assert!(
            stderr.contains(needle),
            "case {k}: {needle:?} not in {stderr:?}"
        );
        if !flags.iter().any(|f| f.starts_with("--"))
            || matches!(case, Case::Flags(f) if f[0] == "--set")
        {
            assert!(
                stderr.contains(&*file.to_string_lossy()) || stderr.contains("command line"),
                "case {k}: no file in {stderr:?}"
            );
        }
        assert!(!out.exists(), "case {k}: output folder created");
        assert_eq!(
            stderr.lines().count(),
            1,
            "case {k}: one clear message, got {stderr:?}"
        );
        // `validate` agrees (flags aside; a run count beyond the
        // per-invocation limit is valid for a sharded run, the README's "Outputs").
        if !matches!(case, Case::Flags(_)) && !needle.contains("--shard") {
            bin().args(["validate"]).arg(&file).assert().code(2);
        }
    }
}

/// `--set` on a path the schema has but the file omits creates the objects
/// along it (issue 34 item 7), and the run uses the value.
#[test]
fn set_creates_the_objects_a_file_omits() {
    let printed = |set: &str| {
        let out = bin()
            .args([
                "validate",
                "experiments/thesis-3.1.1.json",
                "--print",
                "--set",
                set,
            ])
            .current_dir(root())
            .assert()
            .code(0);
        serde_json::from_slice::<Value>(&out.get_output().stdout).unwrap()
    };
    assert_eq!(
        printed("actuation.u_max=1")["actuation"]["u_max"],
        json!(1.0)
    );
    assert_eq!(
        printed("protocol.delayed.late=accept")["protocol"]["delayed"]["late"],
        json!("accept")
    );
    assert_eq!(printed("trace.dt=0.25")["trace"]["dt"], json!(0.25));
    // A sweep creates them too: hops on a graph experiment without relay.
    let tmp = tempfile::tempdir().unwrap();
    let mut doc: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("experiments/graph-geometric-range-sweep.json"))
            .unwrap(),
    )
    .unwrap();
    assert!(doc["network"].get("relay").is_none());
    doc["sweep"] = json!({"network.relay.hops": [0, 2]});
    for key in ["dynamics", "target", "network", "disturbance"] {
        if let Some(rel) = doc[key].as_str() {
            doc[key] = json!(root().join("experiments").join(rel));
        }
    }
    doc["network"]["graph"] = json!({"kind": "ring"});
    doc.as_object_mut().unwrap().remove("plot");
    let file = tmp.path().join("relay.json");
    std::fs::write(&file, doc.to_string()).unwrap();
    let out = bin().args(["validate"]).arg(&file).assert().code(0);
    let said = String::from_utf8_lossy(&out.get_output().stdout).to_string();
    assert!(said.contains("2 point(s)"), "{said}");
}

/// A valid batch that probably does not do what was meant gets a warning
/// on stderr, once per batch (issue 34 item 9); a plain one gets none.
/// `validate` names the plant it validated (it said "n = 0" for LTI).
#[test]
fn disconnected_graphs_and_unreachable_limits_are_warned_about() {
    let validate = |file: &str| {
        let out = bin()
            .args(["validate", file])
            .current_dir(root())
            .assert()
            .code(0);
        let o = out.get_output();
        (
            String::from_utf8_lossy(&o.stdout).to_string(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (_, err) = validate("experiments/graph-geometric-range-sweep.json");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("12 connected components at t0 at point 0"),
        "{err}"
    );
    let (_, err) = validate("experiments/thesis-3.1.1-actuation-sweep.json");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("`actuation.u_max`") && err.contains("agent(s) 2 "),
        "{err}"
    );
    let (said, err) = validate("experiments/thesis-3.1.1.json");
    assert_eq!(err, "");
    assert!(said.contains("chains of order n = 3"), "{said}");
    let (said, _) = validate("experiments/lti-quadrotor-moving-target.json");
    assert!(said.contains("LTI m = 6, k = 2"), "{said}");
}

/// Tracing a large fleet is refused up front (it would record every agent
/// at every event).
#[test]
fn tracing_a_large_fleet_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let a = bin()
        .args([
            "run",
            "experiments/scale-central-1000.json",
            "--trace",
            "1",
            "--out",
        ])
        .arg(&out)
        .assert()
        .code(2);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("--trace"));
    assert!(!out.exists());
}

/// A model file's error names the model file, not only the experiment.
#[test]
fn errors_inside_model_files_name_the_model_file() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("models")).unwrap();
    std::fs::write(
        tmp.path().join("models/net.json"),
        r#"{"topology": "all-to-all", "h_max": -1}"#,
    )
    .unwrap();
    let mut doc = base();
    doc["network"] = json!("models/net.json");
    let file = tmp.path().join("e.json");
    std::fs::write(&file, doc.to_string()).unwrap();
    let a = bin().arg("validate").arg(&file).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("net.json") && err.contains("`network.h_max`"),
        "{err}"
    );
    // A value patched on the command line is blamed on the command line.
    let a = bin()
        .args([
            "validate",
            "experiments/thesis-3.1.1.json",
            "--set",
            "network.h_max=9",
        ])
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("command line (--set network.h_max=9)") && !err.contains("perfect.json"),
        "{err}"
    );
}

#[test]
fn run_validate_fuse_and_merge_succeed_on_good_input() {
    let tmp = tempfile::tempdir().unwrap();
    let a = bin()
        .args(["validate", "experiments/thesis-3.1.1.json"])
        .assert()
        .success();
    assert!(String::from_utf8_lossy(&a.get_output().stdout).contains("valid"));
    let out = tmp.path().join("r");
    let a = bin()
        .args(["run", "experiments/thesis-2.2-min-energy.json", "--out"])
        .arg(&out)
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&a.get_output().stdout).to_string();
    assert!(
        stdout.contains("thesis-2.2-min-energy") && stdout.contains("1.2000"),
        "{stdout}"
    );
    // protocol.md "Agents" golden energy through the whole CLI.
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let mean = s["points"][0]["metrics"]["energy_total"]["mean"]
        .as_f64()
        .unwrap();
    assert!((mean - 1.2).abs() < 1e-12, "{mean}");
    // Refuses to mix into an existing output; --force replaces.
    bin()
        .args(["run", "experiments/thesis-2.2-min-energy.json", "--out"])
        .arg(&out)
        .assert()
        .code(2);
    bin()
        .args([
            "run",
            "experiments/thesis-2.2-min-energy.json",
            "--force",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    // fuse on the protocol.md "Fusion" replay.
    let rounds = tmp.path().join("rounds.json");
    std::fs::write(
        &rounds,
        json!({"topology": "central-unit", "rule": "min", "fallback": "previous-final-time", "h_max": 1.0, "initial_tf": 20.0,
               "rounds": [{"eta": [19.9982, 14.0863, 20.0015], "delay": [1.7243, 2.3702, 1.4989]},
                          {"eta": [16.0275, 19.9977, 37.8605], "delay": [0.0321, 1.0971, 0.6383]},
                          {"eta": [16.0283, 16.0280, 16.0277], "delay": [0.2711, 0.4884, 1.4527]}]})
        .to_string(),
    )
    .unwrap();
    let a = bin().arg("fuse").arg(&rounds).assert().success();
    let v: Value = serde_json::from_slice(&a.get_output().stdout).unwrap();
    let tf: Vec<f64> = v["rounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["tf"][0].as_f64().unwrap())
        .collect();
    assert_eq!(tf, vec![20.0, 16.0275, 16.0275]);
    // fuse errors name the path.
    std::fs::write(&rounds, r#"{"topology": "central-unit", "h_max": 1, "initial_tf": 20, "rounds": [{"eta": [1, 2], "delay": [0.1]}]}"#).unwrap();
    let a = bin().arg("fuse").arg(&rounds).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("`rounds.0`: `eta` has 2 values but `delay` is shaped for 1 agents"),
        "{err}"
    );
    std::fs::write(&rounds, r#"{"topology": "all-to-all", "h_max": 1, "initial_tf": 20, "rounds": [{"eta": [1, 2], "delay": [[0, 1], [1]]}]}"#).unwrap();
    let a = bin().arg("fuse").arg(&rounds).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(
        err.contains("`rounds.0.delay`: expected a 2×2 matrix"),
        "{err}"
    );
    // merge of a missing folder.
    bin()
        .args(["merge", "/nonexistent/dir", "--out"])
        .arg(tmp.path().join("m"))
        .assert()
        .code(2);
    assert!(!tmp.path().join("m").exists());
}

/// The scaling benchmarks' experiments validate; the small ones run and meet
/// without disturbance (the large ones are for `cargo bench`).
#[test]
fn scale_experiments_validate_and_the_small_ones_run() {
    for file in crate::common::all_shipped() {
        let name = file.file_stem().unwrap().to_string_lossy().to_string();
        if !name.starts_with("scale-") {
            continue;
        }
        bin().arg("validate").arg(&file).assert().success();
        if name.ends_with("-10") || name.ends_with("-100") {
            let p = crate::common::points(&file, &crate::common::QUIET);
            let m = &crate::common::run(&p[0], 1)[0];
            assert!(m.success, "{name}");
        }
    }
}

/// Every shipped experiment validates and runs with --trace 1 (with
/// --trace-run 0:0 when a point has more agents than a trace may hold),
/// producing non-empty SVG figures.
#[test]
fn every_shipped_experiment_validates_and_traces() {
    let tmp = tempfile::tempdir().unwrap();
    for file in crate::common::shipped() {
        let rel = file.strip_prefix(root()).unwrap().to_path_buf();
        bin().arg("validate").arg(&rel).assert().success();
        let out = tmp.path().join(file.file_stem().unwrap());
        let p = crate::common::points(&rel, &[]);
        let most = p.iter().map(|p| p.scenario.agents()).max().unwrap();
        let trace = if most > 100 {
            ["--trace-run", "0:0"]
        } else {
            ["--trace", "1"]
        };
        bin()
            .arg("run")
            .arg(&rel)
            .args(["--runs", "2"])
            .args(trace)
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let plots: Vec<_> = std::fs::read_dir(out.join("plots"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert!(plots.len() >= 3, "{}", rel.display());
        for p in plots {
            let svg = std::fs::read_to_string(&p).unwrap();
            assert!(
                svg.starts_with("<svg") && svg.contains("<polyline") || svg.contains("<path"),
                "{}",
                p.display()
            );
            assert!(svg.len() > 1500, "{} is nearly empty", p.display());
        }
        assert!(Path::new(&out.join("traces/point0-run0.csv")).exists());
        let agents = std::fs::read_to_string(out.join("traces/point0-run0-agents.csv")).unwrap();
        assert_eq!(
            agents.lines().count(),
            1 + p[0].scenario.agents(),
            "{}",
            rel.display()
        );
    }
}

/// A trace holds at most 100 agents: --trace over a sweep with a point of
/// 200 is refused naming the count, --trace-run of that point names it,
/// and --trace-run of a small point runs.
#[test]
fn traces_of_too_many_agents_are_refused_per_traced_point() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/csma-density-sweep.json";
    let out = tmp.path().join("o");
    let refused = |args: &[&str], says: &str| {
        let o = bin()
            .args(["run", exp, "--runs", "1", "--out"])
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{said}");
        assert!(said.contains(says), "{said}");
        assert!(!out.exists());
    };
    refused(
        &["--trace", "1"],
        "at most 100 agents, this experiment has 200",
    );
    refused(
        &["--trace-run", "7:0"],
        "at most 100 agents, point 7 has 200",
    );
    bin()
        .args(["run", exp, "--runs", "1", "--trace-run", "5:0", "--out"])
        .arg(&out)
        .assert()
        .success();
    assert!(out.join("traces/point5-run0-agents.csv").exists());
}
