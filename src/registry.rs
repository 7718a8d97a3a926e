//! The registry macro behind every pluggable model family whose file form
//! is `{"model": "<name>", …}`: delay models, loss models, disturbances.
//!
//! `tagged_models!` declares each model's module (`pub mod <file>;`),
//! generates the serde enum (one newtype variant per model, tagged by
//! `model`) and `get`/`get_mut` returning the model as a trait object, so a
//! new model is one file (its struct and trait impl) plus one line in its
//! family's list.

/// See the module docs.
macro_rules! tagged_models {
    (
        $(#[$meta:meta])*
        $vis:vis enum $enum:ident: $tr:ident {
            $($(#[$vmeta:meta])* $variant:ident($module:ident :: $ty:ident) = $tag:literal),* $(,)?
        }
    ) => {
        $(pub mod $module;)*

        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
        #[serde(tag = "model")]
        $vis enum $enum {
            $($(#[$vmeta])* #[serde(rename = $tag)] $variant($module::$ty),)*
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
