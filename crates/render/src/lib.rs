//! # wildhand-render
//!
//! A z-buffer triangle rasteriser for weak-perspective and pinhole cameras ([`raster`],
//! [`scene`]), overlays and views ([`overlay`]), and the synthetic pre-training data set
//! with its reader ([`synth`]).
#![deny(missing_docs)]

pub mod draw;
pub mod motion;
pub mod overlay;
pub mod photo;
pub mod raster;
pub mod scene;
pub mod synth;

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written, or holds bad data.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Bad arguments.
    #[error("{0}")]
    Invalid(String),
    /// From the data crate (label files).
    #[error(transparent)]
    Data(#[from] wildhand_data::Error),
    /// From the model crate.
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// From the I/O crate (photos, atomic writes).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

impl Error {
    pub(crate) fn file(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Error::File { path: path.to_path_buf(), message: message.to_string() }
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
