//! The registry macro behind every pluggable model family whose file form
//! is `{"model": "<name>", …}`: delay models, loss models, disturbances.
//!
//! `tagged_models!` declares each model's module (`pub mod <file>;`),
//! generates the serde enum (one newtype variant per model, tagged by
//! `model`) and `get`/`get_mut` returning the model as a trait object, so a
//! new model is one file (its struct and trait impl) plus one line in its
//! family's list.

/// See the module docs. `open enum` adds the members a program registered
/// (`crate::input::registered`; no `get_mut`: they are shared); `open
/// owned enum` adds stateful ones, each worker mutating its own copy
/// (`crate::input::Owned`).
macro_rules! tagged_models {
    (
        @open $holder:ident,
        $(#[$meta:meta])*
        $vis:vis enum $enum:ident: $tr:ident {
            $($(#[$vmeta:meta])* $variant:ident($module:ident :: $ty:ident) = $tag:literal),* $(,)?
        }
    ) => {
        $(pub mod $module;)*

        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, schemars::JsonSchema)]
        #[serde(tag = "model")]
        $vis enum $enum {
            $($(#[$vmeta])* #[serde(rename = $tag)] $variant($module::$ty),)*
            /// A model a program registered (`rendezvous::registry`).
            #[serde(skip)]
            Registered($crate::input::$holder<dyn $tr + Send + Sync>),
        }

        impl serde::Serialize for $enum {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self {
                    $(Self::$variant(m) => $crate::input::tagged::with_tag($tag, m, s),)*
                    Self::Registered(r) => serde::Serialize::serialize(r, s),
                }
            }
        }

        impl<'de> serde::Deserialize<'de> for $enum {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let family = stringify!($enum);
                $crate::input::tagged::tagged(d, Self::NAMES, Some(family), |tag, rest| match tag {
                    $($tag => Some($crate::input::tagged::params(rest).map(Self::$variant)),)*
                    _ => $crate::input::registered::parse(family, tag, rest)
                        .map(|r| r.map(|r| Self::Registered(r.into()))),
                })
            }
        }

        impl $enum {
            /// The model behind its trait.
            #[inline]
            pub fn get(&self) -> &dyn $tr {
                match self {
                    $(Self::$variant(m) => m,)*
                    Self::Registered(r) => r.member(),
                }
            }
            /// Calls `f` with the model behind its trait from the model's
            /// own match arm, where its type is known: the trait call in
            /// `f` becomes a direct one that can be inlined (a hot path's
            /// alternative to [`Self::get`]).
            #[inline(always)]
            pub fn with<R>(&self, f: impl FnOnce(&dyn $tr) -> R) -> R {
                match self {
                    $(Self::$variant(m) => f(m),)*
                    Self::Registered(r) => f(r.member()),
                }
            }
            /// The built-in `model` names, in registry order.
            pub const NAMES: &'static [&'static str] = &[$($tag),*];
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis open enum $enum:ident: $tr:ident {
            $($(#[$vmeta:meta])* $variant:ident($module:ident :: $ty:ident) = $tag:literal),* $(,)?
        }
    ) => {
        $crate::input::tagged::tagged_models! {
            @open Registered,
            $(#[$meta])*
            $vis enum $enum: $tr {
                $($(#[$vmeta])* $variant($module::$ty) = $tag),*
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis open owned enum $enum:ident: $tr:ident {
            $($(#[$vmeta:meta])* $variant:ident($module:ident :: $ty:ident) = $tag:literal),* $(,)?
        }
    ) => {
        $crate::input::tagged::tagged_models! {
            @open Owned,
            $(#[$meta])*
            $vis enum $enum: $tr {
                $($(#[$vmeta])* $variant($module::$ty) = $tag),*
            }
        }

        impl $enum {
            /// The model behind its trait, mutable (its run state).
            #[inline]
            pub fn get_mut(&mut self) -> &mut dyn $tr {
                match self {
                    $(Self::$variant(m) => m,)*
                    Self::Registered(r) => &mut *r.run,
                }
            }
            /// [`Self::with`], mutable.
            #[inline(always)]
            pub fn with_mut<R>(&mut self, f: impl FnOnce(&mut dyn $tr) -> R) -> R {
                match self {
                    $(Self::$variant(m) => f(m),)*
                    Self::Registered(r) => f(&mut *r.run),
                }
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis enum $enum:ident: $tr:ident {
            $($(#[$vmeta:meta])* $variant:ident($module:ident :: $ty:ident) = $tag:literal),* $(,)?
        }
    ) => {
        $(pub mod $module;)*

        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, schemars::JsonSchema)]
        #[serde(tag = "model")]
        $vis enum $enum {
            $($(#[$vmeta])* #[serde(rename = $tag)] $variant($module::$ty),)*
        }

        impl<'de> serde::Deserialize<'de> for $enum {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                $crate::input::tagged::tagged(d, Self::NAMES, None, |tag, rest| match tag {
                    $($tag => Some($crate::input::tagged::params(rest).map(Self::$variant)),)*
                    _ => None,
                })
            }
        }

        impl $enum {
            /// The model behind its trait.
            #[inline]
            pub fn get(&self) -> &dyn $tr {
                match self { $(Self::$variant(m) => m,)* }
            }
            /// The model behind its trait, mutably (models with run state).
            #[inline]
            pub fn get_mut(&mut self) -> &mut dyn $tr {
                match self { $(Self::$variant(m) => m,)* }
            }
            /// Calls `f` with the model behind its trait from the model's
            /// own match arm, where its type is known: the trait call in
            /// `f` becomes a direct one that can be inlined (a hot path's
            /// alternative to [`Self::get`]).
            #[inline(always)]
            pub fn with<R>(&self, f: impl FnOnce(&dyn $tr) -> R) -> R {
                match self { $(Self::$variant(m) => f(m),)* }
            }
            /// [`Self::with`], mutably.
            #[inline(always)]
            pub fn with_mut<R>(&mut self, f: impl FnOnce(&mut dyn $tr) -> R) -> R {
                match self { $(Self::$variant(m) => f(m),)* }
            }
            /// The `model` names, in registry order.
            pub const NAMES: &'static [&'static str] = &[$($tag),*];
        }
    };
}

pub(crate) use tagged_models;

use serde::de::{DeserializeOwned, Error as _};
use serde_json::Value;

/// Marks a JSON path inside a model in an error message (see [`params`]):
/// `MARK path MARK message`.
pub(crate) const MARK: char = '\u{1}';

/// Deserialises a family member's parameters from the object without its
/// `model` key. A serde enum tagged by `model` buffers the object and loses
/// the path inside it (`"mu": "100ms"` was reported at `network.delay`);
/// this keeps it, carried in the message behind [`MARK`] for
/// [`split_path`] to take out.
pub(crate) fn params<T: DeserializeOwned>(rest: Value) -> Result<T, String> {
    serde_path_to_error::deserialize::<_, T>(rest).map_err(|e| {
        let (path, msg) = full_path(&e);
        format!("{MARK}{path}{MARK}{msg}")
    })
}

/// The dotted path and message of a deserialisation error, the path
/// extended by one a family member carried out in the message ([`MARK`]).
pub(crate) fn full_path(e: &serde_path_to_error::Error<serde_json::Error>) -> (String, String) {
    let path = crate::input::dotted(e.path());
    let (inner, msg) = split_path(&e.inner().to_string());
    let path = match (path.is_empty(), inner.is_empty()) {
        (_, true) => path,
        (true, false) => inner,
        (false, false) => format!("{path}.{inner}"),
    };
    (path, msg)
}

/// `value` serialised as an object with `"model": tag` first (the form an
/// internally tagged serde enum writes).
pub(crate) fn with_tag<T: serde::Serialize, S: serde::Serializer>(
    tag: &str,
    value: &T,
    s: S,
) -> Result<S::Ok, S::Error> {
    use serde::ser::Error as _;
    let mut all = serde_json::Map::new();
    all.insert("model".into(), Value::String(tag.into()));
    match serde_json::to_value(value).map_err(S::Error::custom)? {
        Value::Object(fields) => all.extend(fields),
        Value::Null => {}
        other => return Err(S::Error::custom(format!("a model serialised as {other}"))),
    }
    serde::Serialize::serialize(&all, s)
}

/// A family tagged by `model`: reads the object, picks the member by its
/// tag through `pick` (`None`: no such member) and deserialises its
/// parameters with [`params`]. Errors list the built-in `names` and, for an
/// open `family`, the names a program registered.
pub(crate) fn tagged<'de, D, T>(
    d: D,
    names: &[&str],
    family: Option<&'static str>,
    pick: impl FnOnce(&str, Value) -> Option<Result<T, String>>,
) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let known = || {
        let registered = family
            .into_iter()
            .flat_map(super::registered::entries)
            .map(|e| e.name.as_str());
        list(names.iter().copied().chain(registered))
    };
    let mut map = <serde_json::Map<String, Value> as serde::Deserialize>::deserialize(d)?;
    let tag = match map.remove("model") {
        Some(Value::String(t)) => t,
        Some(other) => {
            return Err(D::Error::custom(format!(
                "{MARK}model{MARK}expected a model name (one of {}), found {other}",
                known()
            )));
        }
        None => {
            return Err(D::Error::custom(format!(
                "missing field `model` (one of {})",
                known()
            )));
        }
    };
    match pick(&tag, Value::Object(map)) {
        Some(r) => r.map_err(D::Error::custom),
        None => Err(D::Error::custom(format!(
            "{MARK}model{MARK}unknown variant `{tag}`, expected one of {}{}",
            known(),
            elsewhere(&tag)
        ))),
    }
}

/// For a name that belongs to another family: where it goes.
fn elsewhere(tag: &str) -> String {
    match tag {
        "csma" | "ns3" => format!(
            " (`{tag}` is a transport, which replaces delay, loss, link and medium: \
             `network.transport: {{\"model\": \"{tag}\", …}}`, docs/reference/{tag}.md)"
        ),
        _ => String::new(),
    }
}

/// `names` as a message lists them: `` `a`, `b` ``.
pub(crate) fn list<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    names
        .into_iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Splits a message made by [`params`] into (path inside the model,
/// message); a message without a path gives an empty one.
pub(crate) fn split_path(msg: &str) -> (String, String) {
    if let Some(rest) = msg.strip_prefix(MARK)
        && let Some((path, msg)) = rest.split_once(MARK)
    {
        return (path.to_string(), msg.to_string());
    }
    (String::new(), msg.to_string())
}

/// `schema` with a `model` key fixed to `name`, `required` or optional.
pub(crate) fn named(mut schema: schemars::Schema, name: &str, required: bool) -> schemars::Schema {
    if let Some(o) = schema.as_object_mut() {
        if let Some(props) = o.get_mut("properties").and_then(|p| p.as_object_mut()) {
            props.insert("model".into(), serde_json::json!({"const": name}));
        }
        if required && let Some(r) = o.get_mut("required").and_then(|r| r.as_array_mut()) {
            r.insert(0, "model".into());
        }
    }
    schema
}

/// [`tagged`] for a family whose `model` key may be left out: an object
/// without one is member `default`.
pub(crate) fn tagged_or<'de, D, T>(
    d: D,
    default: &str,
    names: &[&str],
    family: &'static str,
    pick: impl FnOnce(&str, Value) -> Option<Result<T, String>>,
) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let mut map = <serde_json::Map<String, Value> as serde::Deserialize>::deserialize(d)?;
    if !map.contains_key("model") {
        map.insert("model".into(), Value::String(default.into()));
    }
    tagged(Value::Object(map), names, Some(family), pick)
        .map_err(|e| D::Error::custom(e.to_string()))
}
