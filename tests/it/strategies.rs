//! The shared, bounded and deterministic proptest strategies and helpers:
//! composed shipped documents and the mutations applied to them.

use crate::common::root;
use proptest::prelude::*;
use rendezvous::experiment::Document;
use serde_json::{Value, json};

/// The proptest configuration every property uses: `cases` cases from a
/// fixed seed, so CI is deterministic; `PROPTEST_RNG_SEED=N` explores others.
pub fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(
            std::env::var("PROPTEST_RNG_SEED")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(20_261_212),
        ),
        ..ProptestConfig::default()
    }
}

/// One to three edits: (which path, which mutation).
pub fn edits() -> impl Strategy<Value = Vec<(usize, usize)>> {
    prop::collection::vec((any::<usize>(), any::<usize>()), 1..4)
}

/// Composed shipped documents to mutate (models inlined).
pub fn bases() -> Vec<Value> {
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
pub fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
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

pub fn mutate(doc: &mut Value, path: &[String], op: usize) {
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
