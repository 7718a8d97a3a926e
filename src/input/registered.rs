//! The members a program registered: [`Registered`], a resolved one (any
//! open family; [`Owned`] for a stateful one); and, for the families whose file form is
//! `{"model": "<name>", …}` (delay models, disturbances), the table the
//! registry installs, read when a file is deserialised. It holds each member type-erased ([`Any`]) so that this
//! ground floor names no family; a family downcasts its own members back
//! to its trait object ([`parse`]).

use serde::{Serialize, Serializer};
use serde_json::{Map, Value};
use std::any::Any;
use std::sync::{Arc, OnceLock};

/// A registered member as a file named it: its name, its parameters as
/// written, and the model (its parameters deserialised, behind the
/// family's trait).
pub struct Registered<T: ?Sized> {
    /// The `model` name.
    pub name: String,
    /// The parameters (the object without `model`), written back as given.
    pub params: Map<String, Value>,
    /// The model.
    pub model: Arc<T>,
}

impl<T: ?Sized> Registered<T> {
    /// The model.
    #[inline]
    pub fn member(&self) -> &T {
        &self.model
    }
}

impl<T: ?Sized> Clone for Registered<T> {
    fn clone(&self) -> Self {
        Registered {
            name: self.name.clone(),
            params: self.params.clone(),
            model: Arc::clone(&self.model),
        }
    }
}

impl<T: ?Sized> std::fmt::Debug for Registered<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {:?}", self.name, self.params)
    }
}

/// Two members are equal when their names and parameters are.
impl<T: ?Sized> PartialEq for Registered<T> {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name && self.params == other.params
    }
}

impl<T: ?Sized> Serialize for Registered<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut all = Map::with_capacity(self.params.len() + 1);
        all.insert("model".into(), Value::String(self.name.clone()));
        all.extend(self.params.iter().map(|(k, v)| (k.clone(), v.clone())));
        all.serialize(s)
    }
}

/// A model that can be copied behind its trait object: the per-worker
/// copy of a stateful member ([`Owned`]).
pub trait Fresh {
    /// A copy of the model as it stands.
    fn fresh(&self) -> Box<Self>;
}

/// Declares `$copy`, the copy of a stateful family's member behind its
/// trait object `dyn $tr + Send + Sync`, implemented for every
/// `$tr + Clone + Send + Sync` type, and makes that trait object
/// [`Fresh`]: a program's model needs only `Clone`.
macro_rules! fresh_copies {
    ($(#[$meta:meta])* $copy:ident for $tr:ident) => {
        $(#[$meta])*
        pub trait $copy {
            /// A copy of the model with its state.
            fn fresh_box(&self) -> Box<dyn $tr + Send + Sync>;
        }

        impl<T: $tr + Clone + Send + Sync + 'static> $copy for T {
            fn fresh_box(&self) -> Box<dyn $tr + Send + Sync> {
                Box::new(self.clone())
            }
        }

        impl $crate::input::Fresh for dyn $tr + Send + Sync {
            fn fresh(&self) -> Box<Self> {
                self.fresh_box()
            }
        }
    };
}

pub(crate) use fresh_copies;

/// A registered member with state of its own (a loss model's per-link
/// chain): the model as the file gave it, and the instance a run mutates.
/// Every clone (each worker clones its scenario's) gets a fresh copy of
/// the former, so no state is shared between workers.
pub struct Owned<T: ?Sized + Fresh> {
    /// The member as the file named it.
    pub spec: Registered<T>,
    /// The instance a run uses.
    pub run: Box<T>,
}

impl<T: ?Sized + Fresh> Owned<T> {
    /// The member with a fresh instance.
    pub fn new(spec: Registered<T>) -> Self {
        let run = spec.model.fresh();
        Owned { spec, run }
    }

    /// The instance a run uses.
    #[inline]
    pub fn member(&self) -> &T {
        &self.run
    }
}

impl<T: ?Sized + Fresh> From<Registered<T>> for Owned<T> {
    fn from(spec: Registered<T>) -> Self {
        Owned::new(spec)
    }
}

impl<T: ?Sized + Fresh> Clone for Owned<T> {
    fn clone(&self) -> Self {
        Owned::new(self.spec.clone())
    }
}

impl<T: ?Sized + Fresh> std::fmt::Debug for Owned<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.spec.fmt(f)
    }
}

/// Two members are equal when their names and parameters are.
impl<T: ?Sized + Fresh> PartialEq for Owned<T> {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

impl<T: ?Sized + Fresh> Serialize for Owned<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.spec.serialize(s)
    }
}

/// Deserialises a member's parameters into its model, type-erased.
pub type Parse = Box<dyn Fn(Value) -> Result<Box<dyn Any + Send + Sync>, String> + Send + Sync>;
/// A member's parameter schema.
pub type SchemaOf = fn(&mut schemars::SchemaGenerator) -> schemars::Schema;

/// One registered member.
pub struct Entry {
    /// The family (its enum's name: `DelayModel`, `Disturbance`).
    pub family: &'static str,
    /// The `model` name.
    pub name: String,
    /// Its parameters into its model.
    pub parse: Parse,
    /// Its parameter schema.
    pub schema: SchemaOf,
}

static TABLE: OnceLock<Vec<Entry>> = OnceLock::new();

/// Installs the table (once per process; `Err` when one is in use).
pub fn install(entries: Vec<Entry>) -> Result<(), Vec<Entry>> {
    TABLE.set(entries)
}

fn table() -> &'static [Entry] {
    TABLE.get_or_init(Vec::new)
}

/// The registered members of `family`.
pub fn entries(family: &'static str) -> impl Iterator<Item = &'static Entry> {
    table().iter().filter(move |e| e.family == family)
}

/// Member `name` of `family` with parameters `rest`, if one is registered:
/// its model downcast to the family's `Arc<T>`.
pub fn parse<T: ?Sized + 'static>(
    family: &'static str,
    name: &str,
    rest: Value,
) -> Option<Result<Registered<T>, String>> {
    let entry = entries(family).find(|e| e.name == name)?;
    let params = match &rest {
        Value::Object(m) => m.clone(),
        _ => Map::new(),
    };
    Some((entry.parse)(rest).and_then(|model| {
        let model = model
            .downcast::<Arc<T>>()
            .map_err(|_| format!("`{name}` was registered under another family"))?;
        Ok(Registered {
            name: name.to_string(),
            params,
            model: *model,
        })
    }))
}
