//! The JSON Schema (draft 2020-12) of experiment and model files (SPEC §10
//! rev. 4), generated with schemars from the same types the loader parses,
//! so it cannot drift from what is accepted. Two things the types do not
//! say are added here: a model field of an experiment may be the path of a
//! model file, and experiment and model files may carry a `"$schema"` key
//! (which the loader drops).

use super::MODEL_KEYS;
use super::model::ExperimentDoc;
use serde_json::{Value, json};

/// The `$defs` entries that are the root of a model file.
const MODEL_ROOTS: [&str; 4] = [
    "DynamicsModel",
    "TargetModel",
    "NetworkModel",
    "Disturbance",
];

/// Adds a `"$schema"` string property to an object schema and to every
/// alternative of a tagged family.
fn allow_schema_key(v: &mut Value) {
    if let Some(props) = v.get_mut("properties").and_then(Value::as_object_mut) {
        props.insert("$schema".into(), json!({"type": "string"}));
    }
    for key in ["oneOf", "anyOf"] {
        if let Some(alts) = v.get_mut(key).and_then(Value::as_array_mut) {
            alts.iter_mut().for_each(allow_schema_key);
        }
    }
}

/// The schema of an experiment file; model files validate against its
/// `$defs` DynamicsModel, TargetModel, NetworkModel and Disturbance.
pub fn experiment_schema() -> Value {
    let mut s = serde_json::to_value(schemars::schema_for!(ExperimentDoc)).unwrap_or(Value::Null);
    for key in MODEL_KEYS {
        if let Some(p) = s.pointer_mut(&format!("/properties/{key}")) {
            let inner = p.take();
            *p = json!({"anyOf": [
                {"type": "string", "description": "path of a model file, relative to this file"},
                inner
            ]});
        }
    }
    // An agent's own dynamics may be a model file too (SPEC §13).
    if let Some(p) = s.pointer_mut("/$defs/AgentInit/properties/dynamics") {
        let inner = p.take();
        *p = json!({"anyOf": [
            {"type": "string", "description": "path of a model file, relative to this file"},
            inner
        ]});
    }
    allow_schema_key(&mut s);
    for def in MODEL_ROOTS {
        if let Some(d) = s.pointer_mut(&format!("/$defs/{def}")) {
            allow_schema_key(d);
        }
    }
    if let Some(o) = s.as_object_mut() {
        o.insert("title".into(), json!("rendezvous experiment file"));
    }
    s
}
