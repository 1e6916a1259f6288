//! Errors of the hand-model crate.

use std::path::PathBuf;

/// Everything that can go wrong in this crate. Messages are one line and name the file, key
/// or argument at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {err}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        err: std::io::Error,
    },
    /// A model file is malformed: truncated, corrupt, unsupported, or wrongly shaped.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key and shape where there is one.
        message: String,
    },
    /// Model data that is internally inconsistent (shapes that disagree, NaN, a bad tree).
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// An argument to the forward function or a writer is wrong (a count, a shape, NaN).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// A file could not be written (from the I/O crate).
    #[error(transparent)]
    File(#[from] wildhand_io::Error),
}

impl Error {
    /// A [`Error::Format`] for `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format { path: path.into(), message: message.into() }
    }
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), err: source }
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
