//! # wildhand-detect
//!
//! 2D hand detection for photos, so that a user with only an image can start the pipeline:
//! MediaPipe Hands' palm detector and 21-landmark model (Apache-2.0; fetched from the
//! `mediapipe` wheel, never committed), run by our own interpreter for exactly the TFLite
//! operators they use.
#![deny(missing_docs)]

pub mod fbs;
pub mod flat;
pub mod interp;
pub mod json;
pub mod kernels;
pub mod models;
pub mod pack_cache;
pub mod pipeline;
pub mod tflite;
pub mod timing;

pub use pipeline::{Detector, Hand, Options, Palm, Region};

/// Errors of the detector.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A model file that is missing, unreadable or malformed, or a model that cannot run
    /// (the message names the file or the operator).
    #[error("{0}")]
    Models(String),
    /// The models could not be fetched.
    #[error("cannot fetch the detector's models: {0}")]
    Fetch(String),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

impl From<String> for Error {
    fn from(s: String) -> Error {
        Error::Models(s)
    }
}

impl From<&str> for Error {
    fn from(s: &str) -> Error {
        Error::Models(s.to_string())
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A model file's bytes: mapped from the page cache where the system allows (the fp16
/// weights are then packed straight from the file, with no copy in between), else read.
fn map_or_read(p: &std::path::Path) -> Result<bytes::Bytes, String> {
    let f = std::fs::File::open(p).map_err(|e| format!("{}: {e}", p.display()))?;
    // SAFETY: the map is only read, and only while the models are planned: planning leaves
    // no view into it, so it is unmapped when `Detector::open` returns. A file truncated by
    // another process in that window would fault, as with any mapped file.
    match unsafe { memmap2::Mmap::map(&f) } {
        Ok(m) => Ok(bytes::Bytes::from_owner(m)),
        // An empty file, or a file system that cannot map.
        Err(_) => std::fs::read(p).map(bytes::Bytes::from).map_err(|e| format!("{}: {e}", p.display())),
    }
}

impl Detector {
    /// Opens the models in `dir` (see [`models::default_dir`]); `lite` picks the lite
    /// landmark model. Their packed weights are read from, or else written to, the cache
    /// in [`pack_cache::cache_dir`].
    pub fn open(dir: &std::path::Path, lite: bool) -> Result<Detector> {
        Detector::open_with(dir, lite, pack_cache::cache_dir().as_deref())
    }

    /// [`Detector::open`] with the packed weights cached in the folder `cache` (`None`:
    /// packed afresh, nothing written).
    pub fn open_with(dir: &std::path::Path, lite: bool, cache: Option<&std::path::Path>) -> Result<Detector> {
        let (palm, lm) = models::model_paths(dir, lite)?;
        let (pb, lb) = (map_or_read(&palm)?, map_or_read(&lm)?);
        // Panels are read in place from a mapped file only where this machine stores f32s
        // as the file does.
        let cache = cache.filter(|_| cfg!(target_endian = "little"));
        let load = |path: &std::path::Path, bytes: bytes::Bytes| {
            let keyed = cache.map(|d| pack_cache::PackCache::new(d, path, pack_cache::model_hash(&bytes), kernels::level()));
            tflite::Graph::parse_shared(bytes).map(|g| (g, keyed))
        };
        Detector::plan(|| load(&palm, pb), || load(&lm, lb)).map_err(|e| {
            let e = e.to_string();
            Error::Models(format!("{}: {e}", if e.starts_with("palm") { palm.display() } else { lm.display() }))
        })
    }
}
