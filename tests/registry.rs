//! A program's own delay model and disturbance, registered in this process
//! (a test binary of its own: a registry is installed once per process and
//! the other tests expect the built-in models alone).

use rendezvous::actuation::Disturb;
use rendezvous::experiment::{Document, parse_value};
use rendezvous::input::{Check, InputError};
use rendezvous::network::delay::{Delay, Link, LinkShape};
use rendezvous::protocol::{RunId, Runner};
use rendezvous::registry::Registry;
use rendezvous::rng::Stream;
use std::path::Path;
use std::sync::Once;

/// Every message takes `value` seconds (the built-in `constant`, again).
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Fixed {
    value: f64,
}

impl Delay for Fixed {
    fn sample(&self, _rng: &mut Stream, _link: Link) -> Option<f64> {
        Some(self.value)
    }
    fn mean(&self) -> Option<f64> {
        Some(self.value)
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.nonneg(&format!("{path}.value"), self.value).map(|_| ())
    }
}

/// Every input is off by the same relative `bias`: factor 1 + bias.
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Biased {
    bias: f64,
}

impl Disturb for Biased {
    fn draws(&self) -> bool {
        true
    }
    fn draw(&self, _rng: &mut Stream, out: &mut [f64]) {
        out.iter_mut().for_each(|f| *f = 1.0 + self.bias);
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        if self.bias <= -1.0 || !self.bias.is_finite() {
            return Err(c.err(&format!("{path}.bias"), "expected a finite bias > −1"));
        }
        Ok(())
    }
}

fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        Registry::default()
            .delay::<Fixed>("fixed")
            .disturbance::<Biased>("biased")
            .install()
            .unwrap();
    });
}

/// runs.csv-like rows: every metric of `runs` runs of the thesis §3.1.2
/// all-to-all scenario with `patches`.
fn runs(patches: &[(&str, &str)], runs: u64) -> Result<Vec<String>, InputError> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json"))?;
    for (p, v) in patches {
        doc.patch(p, parse_value(v), "test")?;
    }
    let points = doc.points()?;
    let mut r = Runner::new(&points[0].scenario);
    Ok((0..runs)
        .map(|run| {
            let id = RunId {
                seed: points[0].seed,
                run,
            };
            format!("{:?}", r.run(id, &mut ()))
        })
        .collect())
}

#[test]
fn a_registered_delay_model_and_disturbance_run_like_built_in_ones() {
    install();
    let fixed = runs(
        &[("network.delay", r#"{"model": "fixed", "value": 0.3}"#)],
        200,
    )
    .unwrap();
    let constant = runs(
        &[("network.delay", r#"{"model": "constant", "value": 0.3}"#)],
        200,
    )
    .unwrap();
    assert_eq!(fixed, constant);
    // A bias of 0 is no disturbance; a bias of 2 % is not.
    let none = runs(&[("disturbance", r#"{"model": "none"}"#)], 50).unwrap();
    let zero = runs(&[("disturbance", r#"{"model": "biased", "bias": 0}"#)], 50).unwrap();
    let two = runs(
        &[("disturbance", r#"{"model": "biased", "bias": 0.02}"#)],
        50,
    )
    .unwrap();
    assert_eq!(none, zero);
    assert_ne!(none, two);
}

#[test]
fn a_registered_models_bad_parameters_are_reported_at_their_path() {
    install();
    let e = runs(&[("disturbance", r#"{"model": "biased", "bias": -2}"#)], 1).unwrap_err();
    assert_eq!(e.path, "disturbance.bias", "{e}");
    let e = runs(
        &[("network.delay", r#"{"model": "fixed", "value": "x"}"#)],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.delay.value", "{e}");
    let e = runs(&[("network.delay", r#"{"model": "fixd", "value": 1}"#)], 1).unwrap_err();
    assert!(
        e.msg.contains("`fixed`") && e.msg.contains("`constant`"),
        "{e}"
    );
}

#[test]
fn a_registered_model_is_written_back_and_in_the_schema() {
    install();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json")).unwrap();
    doc.patch(
        "network.delay",
        parse_value(r#"{"model": "fixed", "value": 0.25}"#),
        "test",
    )
    .unwrap();
    let resolved = doc.resolved(&doc.points().unwrap()).unwrap();
    assert_eq!(
        resolved["network"]["delay"],
        serde_json::json!({"model": "fixed", "value": 0.25})
    );
    let schema = rendezvous::experiment::schema::experiment_schema();
    let delays = schema["$defs"]["DelayModel"]["oneOf"].as_array().unwrap();
    assert!(
        delays
            .iter()
            .any(|d| d["properties"]["model"]["const"] == "fixed"
                && d["properties"]["value"].is_object()),
        "{delays:?}"
    );
}
