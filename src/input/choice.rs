//! A family member as an input file names it: one of the crate's built-in
//! models, or a model a program built on the library registered
//! ([`crate::registry::Registry`]), with its parameters.
//!
//! The file form is either the bare name (`"estimator": "plan"`) or an
//! object tagged by `model` whose other keys are the model's parameters
//! (`"estimator": {"model": "my-kalman", "q": 0.1}`). A built-in name
//! deserialises into `K` at once; any other name is kept with its
//! parameters as JSON until validation resolves it through the registry,
//! which deserialises the parameters into the model's own type and reports
//! a bad or unknown one at its JSON path (an unknown name is refused there
//! too, never ignored); resolved, it is a [`super::Registered`].

use super::tagged::MARK;
use serde::de::{DeserializeOwned, Error as _};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{Map, Value};

/// A family whose built-in members are the variants of a unit enum.
pub trait Builtins: Sized + Serialize + DeserializeOwned + schemars::JsonSchema {
    /// The family's name in messages (`estimator`, `fusion rule`).
    const FAMILY: &'static str;
    /// The built-in members' names.
    const NAMES: &'static [&'static str];
}

/// A built-in member of family `K` or a registered one by name (see the
/// module docs).
#[derive(Clone, Debug, PartialEq)]
pub enum Choice<K> {
    /// A built-in model.
    Builtin(K),
    /// Any other name, resolved at validation.
    Named {
        /// The `model` name.
        name: String,
        /// The parameters (the object without its `model` key).
        params: Map<String, Value>,
    },
}

impl<K: Default> Default for Choice<K> {
    fn default() -> Self {
        Choice::Builtin(K::default())
    }
}

impl<K: Default + PartialEq> Choice<K> {
    /// Whether this is the family's default built-in member (a key that
    /// holds it is left out of written documents).
    pub fn is_builtin_default(&self) -> bool {
        matches!(self, Choice::Builtin(k) if *k == K::default())
    }
}

impl<K: Builtins> Choice<K> {
    /// `name` as a built-in member, if it is one.
    fn builtin(name: &str) -> Option<K> {
        K::deserialize(Value::String(name.to_string())).ok()
    }
}

impl<'de, K: Builtins> Deserialize<'de> for Choice<K> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match Value::deserialize(d)? {
            Value::String(name) => Ok(match Self::builtin(&name) {
                Some(k) => Choice::Builtin(k),
                None => Choice::Named {
                    name,
                    params: Map::new(),
                },
            }),
            Value::Object(mut params) => {
                let name = match params.remove("model") {
                    Some(Value::String(name)) => name,
                    Some(other) => {
                        return Err(D::Error::custom(format!(
                            "{MARK}model{MARK}expected a {} name, found {other}",
                            K::FAMILY
                        )));
                    }
                    None => return Err(D::Error::custom("missing field `model`")),
                };
                match Self::builtin(&name) {
                    Some(k) => match params.keys().next() {
                        None => Ok(Choice::Builtin(k)),
                        Some(key) => Err(D::Error::custom(format!(
                            "{MARK}{key}{MARK}the built-in {} `{name}` takes no parameters",
                            K::FAMILY
                        ))),
                    },
                    None => Ok(Choice::Named { name, params }),
                }
            }
            other => Err(D::Error::custom(format!(
                "expected a {} name or an object {{\"model\": …}}, found {other}",
                K::FAMILY
            ))),
        }
    }
}

impl<K: Serialize> Serialize for Choice<K> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Choice::Builtin(k) => k.serialize(s),
            Choice::Named { name, params } if params.is_empty() => s.serialize_str(name),
            Choice::Named { name, params } => {
                let mut all = Map::with_capacity(params.len() + 1);
                all.insert("model".into(), Value::String(name.clone()));
                all.extend(params.iter().map(|(k, v)| (k.clone(), v.clone())));
                all.serialize(s)
            }
        }
    }
}

impl<K: Builtins> schemars::JsonSchema for Choice<K> {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        format!("{}Choice", K::schema_name()).into()
    }

    /// The built-in names, bare or as `{"model": name}`; the schema of an
    /// experiment file adds each registered model's alternatives (see
    /// `experiment::schema`).
    fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
        let names = g.subschema_for::<K>();
        schemars::json_schema!({
            "anyOf": [
                names,
                {
                    "type": "object",
                    "properties": {"model": names},
                    "required": ["model"],
                    "additionalProperties": false
                }
            ]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(rename_all = "kebab-case")]
    enum Rule {
        Min,
        Max,
        Median,
    }

    impl Builtins for Rule {
        const FAMILY: &'static str = "fusion rule";
        const NAMES: &'static [&'static str] = &["min", "max", "median"];
    }

    fn parse(v: Value) -> Result<Choice<Rule>, String> {
        serde_json::from_value(v).map_err(|e| e.to_string())
    }

    #[test]
    fn built_in_names_bare_or_tagged_and_other_names_kept_with_their_parameters() {
        assert_eq!(parse("median".into()), Ok(Choice::Builtin(Rule::Median)));
        assert_eq!(
            parse(serde_json::json!({"model": "max"})),
            Ok(Choice::Builtin(Rule::Max))
        );
        let named = parse(serde_json::json!({"model": "quantile", "q": 0.25})).unwrap();
        let Choice::Named { name, params } = &named else {
            panic!("{named:?}")
        };
        assert_eq!(
            (name.as_str(), &params["q"]),
            ("quantile", &Value::from(0.25))
        );
        // Written back as it was read.
        assert_eq!(
            serde_json::to_value(&named).unwrap(),
            serde_json::json!({"model": "quantile", "q": 0.25})
        );
        assert_eq!(
            serde_json::to_value(Choice::Builtin(Rule::Min)).unwrap(),
            "min"
        );
    }

    #[test]
    fn a_built_in_with_parameters_and_shapeless_values_are_refused() {
        let e = parse(serde_json::json!({"model": "min", "q": 1})).unwrap_err();
        assert!(e.contains("q") && e.contains("takes no parameters"), "{e}");
        assert!(
            parse(serde_json::json!({"q": 1}))
                .unwrap_err()
                .contains("model")
        );
        let e = parse(serde_json::json!(3)).unwrap_err();
        assert!(e.contains("fusion rule name"), "{e}");
        let e = parse(serde_json::json!({"model": 3})).unwrap_err();
        assert!(e.contains("expected a fusion rule name"), "{e}");
    }
}
