//! The JSON Schema of experiment and model files (SPEC §10 rev. 4):
//! generated from the loader's types, committed, and accepting exactly the
//! shipped files' shapes; `rendezvous list`.

use crate::common::{all_shipped, read_json, relocatable, root};
use crate::montecarlo::bin;
use serde_json::{Value, json};

fn generated() -> Value {
    let a = bin().arg("schema").assert().success();
    serde_json::from_slice(&a.get_output().stdout).unwrap()
}

/// A validator for `$defs/<def>` of the schema (the root when `None`).
fn validator(schema: &Value, def: Option<&str>) -> jsonschema::Validator {
    let s = match def {
        None => schema.clone(),
        Some(d) => json!({
            "$schema": schema["$schema"],
            "$ref": format!("#/$defs/{d}"),
            "$defs": schema["$defs"],
        }),
    };
    jsonschema::validator_for(&s).unwrap()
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

/// Every shipped experiment and model file validates; an unknown field and
/// a wrong type do not.
#[test]
fn shipped_files_validate_and_bad_ones_do_not() {
    let schema = generated();
    let exp = validator(&schema, None);
    for f in all_shipped() {
        let v = read_json(&f);
        let errors: Vec<String> = exp.iter_errors(&v).map(|e| e.to_string()).collect();
        assert!(errors.is_empty(), "{}: {errors:?}", f.display());
    }
    for (dir, def) in [
        ("dynamics", "DynamicsModel"),
        ("target", "TargetModel"),
        ("network", "NetworkModel"),
        ("disturbance", "Disturbance"),
    ] {
        let val = validator(&schema, Some(def));
        let mut n = 0;
        for e in std::fs::read_dir(root().join("models").join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "json") && !p.to_string_lossy().contains("delays")
            {
                let v = read_json(&p);
                let errors: Vec<String> = val.iter_errors(&v).map(|e| e.to_string()).collect();
                assert!(errors.is_empty(), "{}: {errors:?}", p.display());
                n += 1;
            }
        }
        assert!(n > 0, "{dir}");
    }
    let good = read_json(&root().join("experiments/thesis-3.1.2-central.json"));
    assert!(exp.is_valid(&good));
    let mut unknown = good.clone();
    unknown["protocol"]["tf00"] = json!(20);
    assert!(!exp.is_valid(&unknown));
    let mut wrong = good.clone();
    wrong["runs"] = json!("many");
    assert!(!exp.is_valid(&wrong));
    let mut bad_model = good.clone();
    bad_model["network"] =
        json!({"topology": "central-unit", "delay": {"model": "folded-normal", "mu": 0}});
    assert!(!exp.is_valid(&bad_model), "folded-normal without sigma");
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
    let schema = generated();
    assert!(validator(&schema, None).is_valid(&doc));
    assert!(validator(&schema, Some("NetworkModel")).is_valid(&net));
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
