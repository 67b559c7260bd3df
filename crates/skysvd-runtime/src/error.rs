//! The library's error type: every failure names what was wrong and where.

use std::path::PathBuf;

/// Errors returned by skysvd (runtime and solver). None of its functions panic on bad input.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An atmosphere description that cannot be used: `source` names the file (or preset),
    /// `key` the offending key path, `reason` what is wrong with it.
    #[error("{source_name}: {key}: {reason}")]
    Config {
        source_name: String,
        key: String,
        reason: String,
    },
    /// A value passed to a computation that lies outside its domain (NaN, out-of-range angle, …).
    #[error("invalid {what}: {reason}")]
    InvalidInput { what: String, reason: String },
    /// A table or model file that is not what it claims to be.
    #[error("{path}: {reason}")]
    Format { path: String, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Other(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn config(source_name: &str, key: &str, reason: impl Into<String>) -> Self {
        Error::Config {
            source_name: source_name.to_string(),
            key: key.to_string(),
            reason: reason.into(),
        }
    }
    pub fn invalid(what: &str, reason: impl Into<String>) -> Self {
        Error::InvalidInput {
            what: what.to_string(),
            reason: reason.into(),
        }
    }
    pub fn format(path: &str, reason: impl Into<String>) -> Self {
        Error::Format {
            path: path.to_string(),
            reason: reason.into(),
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
