//! The JSON Schema (draft 2020-12) of experiment and model files (the
//! README's "Commands", `rendezvous schema`), generated with schemars from the same types the loader parses,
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
    let mut g = schemars::generate::SchemaSettings::default().into_generator();
    let mut s = serde_json::to_value(g.root_schema_for::<ExperimentDoc>()).unwrap_or(Value::Null);
    // The models a program registered, beside the built-in ones.
    for (def, alts) in crate::registry::installed().schema_alternatives(&mut g) {
        let Some(node) = s.pointer_mut(&format!("/$defs/{def}")) else {
            continue;
        };
        for key in ["anyOf", "oneOf"] {
            if let Some(any) = node.get_mut(key).and_then(Value::as_array_mut) {
                any.extend(alts);
                break;
            }
        }
    }
    // A family with no member at all (a transport when no program
    // registered one) admits no value: `"oneOf": []` is not a valid schema.
    if let Some(defs) = s.get_mut("$defs").and_then(Value::as_object_mut) {
        for node in defs.values_mut() {
            if let Some(o) = node.as_object_mut()
                && o.get("oneOf")
                    .and_then(Value::as_array)
                    .is_some_and(Vec::is_empty)
            {
                o.remove("oneOf");
                o.insert("not".into(), json!({}));
            }
        }
    }
    let more = g.take_definitions(true);
    if let Some(defs) = s.get_mut("$defs").and_then(Value::as_object_mut) {
        for (k, v) in more {
            defs.entry(k).or_insert(v);
        }
    }
    for key in MODEL_KEYS {
        if let Some(p) = s.pointer_mut(&format!("/properties/{key}")) {
            let inner = p.take();
            *p = json!({"anyOf": [
                {"type": "string", "description": "path of a model file, relative to this file"},
                inner
            ]});
        }
    }
    // An agent's own dynamics may be a model file too (protocol.md "Agents").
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

/// The experiment schema, generated once per process.
pub fn cached() -> &'static Value {
    static SCHEMA: std::sync::OnceLock<Value> = std::sync::OnceLock::new();
    SCHEMA.get_or_init(experiment_schema)
}

/// A dotted path the schema does not have: the index of its first unknown
/// segment and the names the schema allows there, nearest first.
#[derive(Clone, Debug, PartialEq)]
pub struct UnknownPath {
    /// Index of the first segment the schema does not allow.
    pub at: usize,
    /// The field names allowed at that level, by edit distance to the
    /// segment (closest first); empty where any name or an index is taken.
    pub nearest: Vec<String>,
}

/// The concrete alternatives of a schema node: `$ref`s resolved against the
/// root's `$defs`, `anyOf`/`oneOf`/`allOf` flattened.
fn alternatives<'a>(root: &'a Value, node: &'a Value, out: &mut Vec<&'a Value>) {
    if let Some(r) = node.get("$ref").and_then(Value::as_str) {
        if let Some(target) = r.strip_prefix('#').and_then(|p| root.pointer(p)) {
            alternatives(root, target, out);
        }
        return;
    }
    let mut combined = false;
    for key in ["anyOf", "oneOf", "allOf"] {
        if let Some(alts) = node.get(key).and_then(Value::as_array) {
            combined = true;
            for a in alts {
                alternatives(root, a, out);
            }
        }
    }
    if !combined || node.get("properties").is_some() {
        out.push(node);
    }
}

/// Checks a dotted path (array elements by index) against the experiment
/// schema: `Ok` when some document the schema allows has a value there.
pub fn check_path(segs: &[&str]) -> Result<(), UnknownPath> {
    let root = cached();
    let mut nodes: Vec<&Value> = vec![root];
    for (i, seg) in segs.iter().enumerate() {
        let mut concrete = Vec::new();
        for n in &nodes {
            alternatives(root, n, &mut concrete);
        }
        let mut next = Vec::new();
        let mut names: Vec<&str> = Vec::new();
        for n in concrete {
            if *n == Value::Bool(true) {
                return Ok(());
            }
            if let Some(props) = n.get("properties").and_then(Value::as_object) {
                names.extend(props.keys().map(String::as_str));
                if let Some(p) = props.get(*seg) {
                    next.push(p);
                }
            }
            match n.get("additionalProperties") {
                Some(Value::Bool(true)) => return Ok(()),
                Some(p @ Value::Object(_)) => next.push(p),
                _ => {}
            }
            if let Some(items) = n.get("items")
                && seg.parse::<usize>().is_ok()
            {
                next.push(items);
            }
        }
        if next.is_empty() {
            names.sort_by_key(|n| (edit_distance(seg, n), *n));
            names.dedup();
            names.retain(|n| *n != "$schema");
            return Err(UnknownPath {
                at: i,
                nearest: names.into_iter().map(String::from).collect(),
            });
        }
        nodes = next;
    }
    Ok(())
}

/// Levenshtein distance (for naming the nearest valid field).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_the_files_omit_are_schema_paths() {
        for p in [
            "actuation.u_max",
            "protocol.delayed.late",
            "trace.dt",
            "success.max_spread",
            "network.link.range",
            "network.relay.hops",
            "network.delay.mu",
            "agents.3.position.1",
            "agents.0.dynamics.A.1.2",
        ] {
            let segs: Vec<&str> = p.split('.').collect();
            assert_eq!(check_path(&segs), Ok(()), "{p}");
        }
    }

    #[test]
    fn unknown_paths_name_the_nearest_fields() {
        let e = check_path(&["network", "delay", "muu"]).unwrap_err();
        assert_eq!(e.at, 2);
        assert_eq!(e.nearest[0], "mu");
        let e = check_path(&["protocl", "tf0"]).unwrap_err();
        assert_eq!((e.at, e.nearest[0].as_str()), (0, "protocol"));
        // An index where an object is expected, a field inside a number.
        assert_eq!(check_path(&["protocol", "0"]).unwrap_err().at, 1);
        assert_eq!(check_path(&["protocol", "tf0", "x"]).unwrap_err().at, 2);
    }
}
