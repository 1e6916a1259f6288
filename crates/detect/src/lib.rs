//! # wildhand-detect
//!
//! 2D hand detection for photos, so that a user with only an image can start the pipeline:
//! MediaPipe Hands' palm detector and 21-landmark model (Apache-2.0; fetched from the
//! `mediapipe` wheel, never committed), run by our own interpreter for exactly the TFLite
//! operators they use.
#![deny(missing_docs)]

pub mod dump;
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
use std::path::PathBuf;

/// Errors of the detector. Each message names the file, the model or the value.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A TFLite file that does not parse, or that holds what the interpreter does not
    /// support ([`tflite::Graph::parse`]; the message names the tensor, operator or offset).
    #[error("{0}")]
    Parse(String),
    /// A graph the interpreter cannot plan ([`interp::Model::new`]; the message names what
    /// is wrong with its operators or weights).
    #[error("{0}")]
    Plan(String),
    /// A run of a graph that fails ([`interp::Model::run`]; the message names the operator,
    /// tensor or shapes).
    #[error("{0}")]
    Run(String),
    /// An error in one of the detector's two models.
    #[error("{model} model: {err}")]
    Model {
        /// Which: `palm` or `landmark`.
        model: &'static str,
        /// What is wrong with it.
        err: Box<Error>,
    },
    /// An error in a model file.
    #[error("{path}: {err}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        err: Box<Error>,
    },
    /// A model whose inputs or outputs are not those the detector feeds and reads.
    #[error("expected one 1x{side}x{side}x3 input and {outputs} outputs")]
    Interface {
        /// The side of the square RGB input, pixels.
        side: usize,
        /// The number of outputs.
        outputs: usize,
    },
    /// A model output that is not there.
    #[error("no {0}")]
    MissingOutput(
        /// The output (`score output`, `output "Identity_1"`).
        String,
    ),
    /// A model output that holds no value.
    #[error("empty {0}")]
    EmptyOutput(
        /// The output (`presence`, `handedness`).
        &'static str,
    ),
    /// A landmark model output of the wrong length.
    #[error("{landmarks} landmark and {world} world values, expected 63 each")]
    LandmarkCount {
        /// The landmark values.
        landmarks: usize,
        /// The world landmark values.
        world: usize,
    },
    /// A model file that is not in the models' folder.
    #[error("{path}: the hand detector's model is missing; fetch the detector's models or set WILDHAND_MODELS to a folder that has them")]
    ModelMissing {
        /// The file.
        path: PathBuf,
    },
    /// A wheel whose SHA-256 is not the pinned one.
    #[error("{wheel}: SHA-256 {got}, expected {expected} (a different or damaged download)")]
    WheelHash {
        /// The wheel.
        wheel: PathBuf,
        /// Its SHA-256 (lowercase hex).
        got: String,
        /// The SHA-256 it must have.
        expected: String,
    },
    /// A wheel that is not a zip archive.
    #[error("{wheel}: not a wheel (zip): {err}")]
    NotAWheel {
        /// The file.
        wheel: PathBuf,
        /// What the zip reader said.
        err: zip::result::ZipError,
    },
    /// A wheel without one of the files taken from it ([`models::FILES`]).
    #[error("{wheel}: the wheel has no {file}")]
    WheelLacks {
        /// The wheel.
        wheel: PathBuf,
        /// The path inside it.
        file: &'static str,
    },
    /// A file inside a wheel that cannot be read.
    #[error("{wheel}: {file}: {err}")]
    WheelRead {
        /// The wheel.
        wheel: PathBuf,
        /// The path inside it.
        file: &'static str,
        /// What the zip reader said.
        err: std::io::Error,
    },
    /// Python's pip that cannot be started.
    #[error("cannot run {python} -m pip ({err}); download {} yourself and give it as the wheel", models::WHEEL)]
    Pip {
        /// The Python interpreter (`$PYTHON`, else `python3`).
        python: String,
        /// What the operating system said.
        err: std::io::Error,
    },
    /// pip that failed to download the pinned wheel.
    #[error("cannot fetch the detector's models: pip could not download mediapipe 0.10.14 ({status}); download {} yourself and give it as the wheel", models::WHEEL)]
    Fetch {
        /// How pip ended.
        status: std::process::ExitStatus,
    },
    /// pip that ended well without leaving the wheel where it should be.
    #[error("pip finished but {path} is missing")]
    PipNoWheel {
        /// Where the wheel should be.
        path: PathBuf,
    },
    /// Packed matrices of different kernel levels given to one pack cache.
    #[error("pack cache: matrices packed at different levels")]
    PackLevels,
    /// More packed matrices than a pack cache holds.
    #[error("pack cache: too many matrices")]
    PackCount,
    /// A model timing asked for with no thread count or no repetition.
    #[error("the timing needs at least one thread and one repetition")]
    TimingSettings {
        /// The thread counts asked for.
        threads: Vec<usize>,
        /// The repetitions asked for.
        reps: usize,
    },
    /// A thread pool that cannot be started.
    #[error("cannot start {threads} threads: {err}")]
    Threads {
        /// Its size.
        threads: usize,
        /// What rayon said.
        err: rayon::ThreadPoolBuildError,
    },
    /// A timing photo in which the detector's single pass finds no palm.
    #[error("the timing photo has no palm in the detector's single pass")]
    NoTimingPalm,
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

impl Error {
    /// An [`Error::Io`] for a file the operating system would not read or write.
    pub(crate) fn io(path: &std::path::Path, err: std::io::Error) -> Error {
        Error::Io(wildhand_io::Error::io(path, err))
    }

    /// This error, in the model `model` (`palm` or `landmark`).
    pub(crate) fn in_model(self, model: &'static str) -> Error {
        Error::Model { model, err: Box::new(self) }
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A model file's bytes: mapped from the page cache where the system allows (the fp16
/// weights are then packed straight from the file, with no copy in between), else read.
fn map_or_read(p: &std::path::Path) -> Result<bytes::Bytes> {
    let f = std::fs::File::open(p).map_err(|e| Error::io(p, e))?;
    // SAFETY: the map is only read, and only while the models are planned: planning leaves
    // no view into it, so it is unmapped when `Detector::open` returns. A file truncated by
    // another process in that window would fault, as with any mapped file.
    match unsafe { memmap2::Mmap::map(&f) } {
        Ok(m) => Ok(bytes::Bytes::from_owner(m)),
        // An empty file, or a file system that cannot map.
        Err(_) => std::fs::read(p).map(bytes::Bytes::from).map_err(|e| Error::io(p, e)),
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
        // Every error of planning is one model's.
        Detector::plan(|| load(&palm, pb), || load(&lm, lb)).map_err(|err| {
            let path = if matches!(err, Error::Model { model: "palm", .. }) { palm } else { lm };
            Error::File { path, err: Box::new(err) }
        })
    }
}
