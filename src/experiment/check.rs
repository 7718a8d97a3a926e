//! Validation helpers shared by every model's `validate`.

use super::{Document, InputError};

/// The validation context: turns a JSON path into an [`InputError`] that
/// names the file the value came from (the experiment, an included model
/// file, or the `--set`/sweep patch that put it there).
pub struct Check<'a> {
    doc: &'a Document,
}

impl<'a> Check<'a> {
    /// A context for `doc`.
    pub(crate) fn new(doc: &'a Document) -> Check<'a> {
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
