//! Bad input as a value, and the checks every model validates its own
//! parameters with. The ground floor of the crate: it imports nothing of
//! the crate, and every model (and the experiment composition above them)
//! imports it, so that no model needs the composition layer to report an
//! error.
//!
//! * [`InputError`] — which file, which JSON path, what was expected.
//! * [`Provenance`] — where the value at a JSON path came from (a file, an
//!   included model file, a `--set` or sweep patch).
//! * [`Check`] — range and shape checks that name the path and its file.
//! * [`dotted`] — a deserialisation path in the dotted form `--set` uses.
//! * [`Choice`] — a family member named in a file: built in, or registered
//!   by a program ([`Registered`] once resolved).
//! * `tagged` — the registry macro of the `{"model": …}` families, and
//!   [`registered`] the members a program added to the open ones.

mod choice;
pub mod registered;
pub(crate) mod tagged;

pub use choice::{Builtins, Choice};
pub use registered::{Fresh, Owned, Registered};

/// Bad input: which file, which JSON path, what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: at `{path}`: {msg}")]
pub struct InputError {
    /// The file (or `command line`).
    pub file: String,
    /// Dotted JSON path of the offending field (`.` for the whole file).
    pub path: String,
    /// What is wrong and what was expected.
    pub msg: String,
}

impl InputError {
    /// An error at `path` in `file`.
    pub fn new(file: impl Into<String>, path: impl Into<String>, msg: impl Into<String>) -> Self {
        let path = path.into();
        InputError {
            file: file.into(),
            path: if path.is_empty() { ".".into() } else { path },
            msg: msg.into(),
        }
    }
}

/// Where the value at a dotted JSON path came from, for error messages.
pub trait Provenance {
    /// The file (or patch) that gave the value at `path`.
    fn file_of(&self, path: &str) -> String;
}

/// The validation context: turns a JSON path into an [`InputError`] that
/// names the file the value came from (the experiment, an included model
/// file, or the `--set`/sweep patch that put it there).
pub struct Check<'a> {
    doc: &'a dyn Provenance,
}

impl<'a> Check<'a> {
    /// A context for `doc`.
    pub fn new(doc: &'a dyn Provenance) -> Check<'a> {
        Check { doc }
    }

    /// An error at `path`.
    pub fn err(&self, path: &str, msg: impl Into<String>) -> InputError {
        InputError::new(self.doc.file_of(path), path, msg)
    }
    /// `v` if finite.
    pub fn finite(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(path, "expected a finite number"))
        }
    }
    /// `v` if finite and > 0.
    pub fn positive(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(path, format!("expected a finite number > 0, got {v}")))
        }
    }
    /// `v` if finite and ≥ 0.
    pub fn nonneg(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(path, format!("expected a finite number ≥ 0, got {v}")))
        }
    }
    /// `v` if a probability in [0, 1].
    pub fn prob(&self, path: &str, v: f64) -> Result<f64, InputError> {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(path, format!("expected a probability in [0, 1], got {v}")))
        }
    }
    /// `v` if it has `d` finite values of magnitude ≤ 1e12.
    pub fn vector(&self, path: &str, v: &[f64], d: usize) -> Result<(), InputError> {
        if v.len() != d {
            return Err(self.err(
                path,
                format!("expected {d} values (one per axis), got {}", v.len()),
            ));
        }
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{path}.{i}"), *x)?;
            if x.abs() > 1e12 {
                return Err(self.err(&format!("{path}.{i}"), "magnitude above 1e12 length units"));
            }
        }
        Ok(())
    }
}

/// A deserialisation path in the dotted form `--set` uses (`agents.0.position`).
pub fn dotted(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let parts: Vec<String> = path
        .iter()
        .map(|s| match s {
            Segment::Seq { index } => index.to_string(),
            Segment::Map { key } => key.clone(),
            Segment::Enum { variant } => variant.clone(),
            Segment::Unknown => "?".into(),
        })
        .collect();
    parts.join(".")
}
