//! Bad input as a value: which file, which JSON path, what was expected.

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
