//! The `dynamics` object of an experiment or model file: which plant, with
//! its parameters (protocol.md "Agents"). Each built-in plant has its own
//! parameter type; a plant a program registered is `{"model": name, …}`
//! like any open family.

use super::program::DynPlant;
use crate::input::tagged::{self, MARK};
use crate::input::{Registered, registered};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// `"model": "chain"` (or no `model`): D independent chains of n
/// integrators.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChainModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Chain length n (1 = single integrator … 4), per axis.
    pub order: usize,
    /// Number of independent axes D (1…3).
    pub axes: usize,
}

/// `"model": "lti"`: a general linear time-invariant plant x' = Ax + Bu.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LtiModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// The m×m state matrix A, by rows.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// The m×k input matrix B, by rows.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// The state index of the position on each axis (D indices).
    pub position: Vec<usize>,
    /// The state index of the velocity on each axis (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Vec<usize>>,
    /// The goal value of every other state component (m values, default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_rest: Option<Vec<f64>>,
}

/// The dynamics model: a chain (an object without `model`, or
/// `"model": "chain"`), a general LTI plant (`"model": "lti"`), or a plant a
/// program registered (`{"model": name, …}`).
#[derive(Clone, Debug, PartialEq)]
pub enum DynamicsModel {
    /// See [`ChainModel`].
    Chain(ChainModel),
    /// See [`LtiModel`].
    Lti(LtiModel),
    /// A plant a program registered.
    Registered(Registered<dyn DynPlant>),
}

impl DynamicsModel {
    /// The built-in `model` names.
    pub const NAMES: &'static [&'static str] = &["chain", "lti"];
    /// The family's name in the registry and the schema.
    pub(crate) const FAMILY: &'static str = "DynamicsModel";

    /// `axes` chains of `order` integrators.
    pub fn chain(order: usize, axes: usize) -> DynamicsModel {
        DynamicsModel::Chain(ChainModel {
            description: String::new(),
            order,
            axes,
        })
    }
}

/// Each built-in plant's keys that belong to the other, and what to say
/// when one is given to the wrong plant.
const FOREIGN: [(&str, &[&str], &str); 2] = [
    (
        "chain",
        &["A", "B", "position", "velocity", "goal_rest"],
        "only for `\"model\": \"lti\"` (a chain has order and axes)",
    ),
    (
        "lti",
        &["order", "axes"],
        "only for `\"model\": \"chain\"` (an LTI plant's axes are its `position` indices)",
    ),
];

/// The parameters `rest` of built-in plant `tag`, refusing the other
/// plant's keys by name.
fn builtin<T: serde::de::DeserializeOwned>(tag: &str, rest: Value) -> Result<T, String> {
    if let (Some((_, keys, why)), Value::Object(m)) =
        (FOREIGN.iter().find(|(t, ..)| *t == tag), &rest)
        && let Some(key) = keys.iter().find(|k| m.contains_key(**k))
    {
        return Err(format!("{MARK}{key}{MARK}{why}"));
    }
    tagged::params(rest)
}

impl Serialize for DynamicsModel {
    /// `description` first, then `model`, then the parameters.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::Error as _;
        let (tag, params) = match self {
            DynamicsModel::Chain(m) => ("chain", serde_json::to_value(m)),
            DynamicsModel::Lti(m) => ("lti", serde_json::to_value(m)),
            DynamicsModel::Registered(r) => return r.serialize(s),
        };
        let Value::Object(mut params) = params.map_err(S::Error::custom)? else {
            return Err(S::Error::custom(
                "a plant's parameters serialised as a non-object",
            ));
        };
        let mut all = Map::with_capacity(params.len() + 1);
        if let Some(d) = params.shift_remove("description") {
            all.insert("description".into(), d);
        }
        all.insert("model".into(), Value::String(tag.into()));
        all.extend(params);
        all.serialize(s)
    }
}

impl<'de> Deserialize<'de> for DynamicsModel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        tagged::tagged_or(
            d,
            "chain",
            Self::NAMES,
            Self::FAMILY,
            |tag, rest| match tag {
                "chain" => Some(builtin(tag, rest).map(DynamicsModel::Chain)),
                "lti" => Some(builtin(tag, rest).map(DynamicsModel::Lti)),
                _ => registered::parse(Self::FAMILY, tag, rest)
                    .map(|r| r.map(DynamicsModel::Registered)),
            },
        )
    }
}

impl schemars::JsonSchema for DynamicsModel {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        Self::FAMILY.into()
    }
    fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
        // Inline, so that a model file's `$schema` key can be allowed in it.
        let chain = tagged::named(ChainModel::json_schema(g), "chain", false);
        let lti = tagged::named(LtiModel::json_schema(g), "lti", true);
        schemars::json_schema!({"anyOf": [chain, lti]})
    }
}
