//! The JSON Schema of experiment and model files (the README's "Outputs"):
//! generated from the loader's types and committed (python/tests/test_schema.py
//! validates every shipped file against it); `rendezvous list`.

use crate::common::{all_shipped, read_json, relocatable, root};
use crate::montecarlo::bin;
use serde_json::{Value, json};

fn generated() -> Value {
    let a = bin().arg("schema").assert().success();
    serde_json::from_slice(&a.get_output().stdout).unwrap()
}

/// The committed schema is the generated one (regenerate with
/// `cargo run -- schema > schema/experiment.schema.json`).
#[test]
fn committed_schema_is_the_generated_one() {
    let committed = read_json(&root().join("schema/experiment.schema.json"));
    assert_eq!(committed, generated());
    assert_eq!(
        committed["$schema"],
        json!("https://json-schema.org/draft/2020-12/schema")
    );
}

/// A `"$schema"` key in an experiment or model file is accepted by the
/// schema and ignored by the loader.
#[test]
fn schema_keys_are_accepted_and_ignored() {
    let tmp = tempfile::tempdir().unwrap();
    let mut doc = relocatable("experiments/thesis-3.1.1.json");
    doc["$schema"] = json!("../schema/experiment.schema.json");
    let mut net = read_json(&root().join("models/network/perfect.json"));
    net["$schema"] = json!("experiment.schema.json#/$defs/NetworkModel");
    std::fs::write(tmp.path().join("net.json"), net.to_string()).unwrap();
    doc["network"] = json!("net.json");
    let f = tmp.path().join("e.json");
    std::fs::write(&f, doc.to_string()).unwrap();
    bin().arg("validate").arg(&f).assert().success();
    // The schema declares the key (python/tests/test_schema.py validates
    // every shipped file against the schema).
    let schema = generated();
    assert!(schema["properties"].get("$schema").is_some());
}

/// `rendezvous list` names every shipped experiment with its description.
#[test]
fn list_names_every_shipped_experiment() {
    let a = bin().arg("list").assert().success();
    let out = String::from_utf8_lossy(&a.get_output().stdout).to_string();
    for f in all_shipped() {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let line = out
            .lines()
            .find(|l| l.contains(&name))
            .unwrap_or_else(|| panic!("{name}"));
        let desc = read_json(&f)["description"].as_str().unwrap().to_string();
        let head: String = desc.chars().take(15).collect();
        assert!(line.contains(&head), "{line}");
    }
    assert!(out.contains("models/network/perfect.json"));
}

/// The schema node(s) at a dotted path, through `$ref`, `anyOf`/`oneOf`
/// (every alternative that has the path).
fn nodes_at<'a>(root: &'a Value, path: &str) -> Vec<&'a Value> {
    fn flatten<'a>(root: &'a Value, n: &'a Value, out: &mut Vec<&'a Value>) {
        if let Some(r) = n.get("$ref").and_then(Value::as_str) {
            return flatten(root, root.pointer(&r[1..]).unwrap(), out);
        }
        let mut alts = false;
        for k in ["anyOf", "oneOf"] {
            for a in n.get(k).and_then(Value::as_array).into_iter().flatten() {
                alts = true;
                flatten(root, a, out);
            }
        }
        out.push(n);
        let _ = alts;
    }
    let mut cur = vec![root];
    for seg in path.split('.') {
        let mut flat = Vec::new();
        for n in &cur {
            flatten(root, n, &mut flat);
        }
        cur = flat
            .iter()
            .filter_map(|n| n.get("properties").and_then(|p| p.get(seg)))
            .collect();
    }
    let mut flat = Vec::new();
    for n in &cur {
        flatten(root, n, &mut flat);
    }
    flat
}

/// Whether a numeric range keyword of some node refuses `v`.
fn schema_refuses(root: &Value, path: &str, v: f64) -> bool {
    nodes_at(root, path).iter().any(|n| {
        let k = |name: &str| n.get(name).and_then(Value::as_f64);
        k("minimum").is_some_and(|m| v < m)
            || k("exclusiveMinimum").is_some_and(|m| v <= m)
            || k("maximum").is_some_and(|m| v > m)
            || k("exclusiveMaximum").is_some_and(|m| v >= m)
    })
}

/// Every value range the loader checks on a field is in the schema, so an
/// editor flags it before a run does (issue 34 item 9): for each field and
/// an out-of-range value, the loader refuses it at that path and the
/// schema's minimum/maximum/exclusive bounds refuse it too; the boundary
/// value the loader accepts, the schema accepts.
#[test]
fn the_schema_carries_the_ranges_the_loader_checks() {
    use rendezvous::experiment::{Document, parse_value};
    let schema = generated();
    // (setup patches, path, refused value, accepted value)
    type Case<'a> = (&'a [(&'a str, &'a str)], &'a str, f64, f64);
    let cases: &[Case] = &[
        (&[], "protocol.control_period", 0.0, 0.4),
        (&[], "protocol.t_min", 0.0, 0.1),
        (&[], "protocol.t_freeze", -0.1, 0.0),
        (&[], "network.h_max", 0.0, 0.5),
        (&[], "success.max_spread", -1.0, 0.0),
        (&[], "success.max_miss", -1.0, 0.0),
        (&[], "success.min_separation", -1.0, 0.0),
        (&[], "trace.dt", 0.0, 0.1),
        (&[], "disturbance.probability", 1.5, 1.0),
        (&[], "disturbance.sigma", -0.1, 0.0),
        (&[], "actuation.u_max", 0.0, 1.0),
        (&[("actuation.u_max", "1")], "actuation.margin", 1.0, 0.0),
        (&[], "network.delay.sigma", -1.0, 0.0),
        (
            &[("network.delay", r#"{"model": "exponential", "mean": 1}"#)],
            "network.delay.mean",
            0.0,
            1e9,
        ),
        (
            &[("network.delay", r#"{"model": "constant", "value": 1}"#)],
            "network.delay.value",
            -1.0,
            0.0,
        ),
        (
            &[(
                "network.delay",
                r#"{"model": "uniform", "low": 0, "high": 1}"#,
            )],
            "network.delay.low",
            -1.0,
            0.0,
        ),
        (
            &[("network.loss", r#"{"model": "bernoulli", "p": 0}"#)],
            "network.loss.p",
            1.01,
            1.0,
        ),
        (
            &[("network.medium", r#"{"model": "shared", "rate": 100}"#)],
            "network.medium.rate",
            0.0,
            100.0,
        ),
        (
            &[("network.link", r#"{"range": 5}"#)],
            "network.link.range",
            0.0,
            5.0,
        ),
        (
            &[(
                "protocol.delayed",
                r#"{"timeout": {"adaptive": {"quantile": 0.9, "window": 5}}}"#,
            )],
            "protocol.delayed.timeout.adaptive.quantile",
            0.0,
            1.0,
        ),
    ];
    for (setup, path, bad, good) in cases {
        let mut doc =
            Document::load(&root().join("experiments/thesis-3.3.2-delay-sweep.json")).unwrap();
        doc.root.as_object_mut().unwrap().remove("sweep");
        doc.root.as_object_mut().unwrap().remove("plot");
        for (p, v) in *setup {
            doc.patch(p, parse_value(v), "test").unwrap();
        }
        let mut refused = doc.clone();
        refused.patch(path, json!(bad), "test").unwrap();
        let e = refused
            .points()
            .err()
            .unwrap_or_else(|| panic!("{path} = {bad} accepted"));
        assert_eq!(&e.path, path, "{e}");
        assert!(
            schema_refuses(&schema, path, *bad),
            "the schema accepts {path} = {bad}"
        );
        let mut accepted = doc.clone();
        accepted.patch(path, json!(good), "test").unwrap();
        accepted
            .points()
            .unwrap_or_else(|e| panic!("{path} = {good}: {e}"));
        assert!(
            !schema_refuses(&schema, path, *good),
            "the schema refuses {path} = {good}"
        );
    }
}
