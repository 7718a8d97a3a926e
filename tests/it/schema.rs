//! The JSON Schema of experiment and model files (SPEC §10 rev. 4):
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
