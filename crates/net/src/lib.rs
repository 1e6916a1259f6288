//! # wildhand-net
//!
//! The network side of wildhand, on burn 0.22 (CPU `flex` backend by default). So far: the
//! differentiable decoder, the hand model M(beta, theta) as tensor operations (shape and
//! pose blend shapes, Rodrigues, joint regression, the kinematic chain, linear blend
//! skinning, 21 keypoints) and the weak-perspective camera, equal to `wildhand-model`'s CPU
//! forward function and differentiable end to end ([`decoder`]); the ResNet encoder
//! ([`encoder`]); the paper's losses ([`loss`]); a training step with exact checkpoints
//! ([`train`]); data loading and augmentation ([`data`]); whole runs with logs and resume
//! ([`run`], configured by [`config`]); and inference ([`predict`]).
#![deny(missing_docs)]

pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod decoder;
pub mod encoder;
pub mod loss;
pub mod predict;
pub mod run;
pub mod side;
pub mod train;
pub mod weights;

pub use decoder::{Decoded, Decoder};
use std::path::PathBuf;

/// Errors of the network crate. Each message names the file, the value or the setting
/// (by its name in the configuration, never by a command-line flag).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file that is not a checkpoint written by training.
    #[error("{path}: not a wildhand checkpoint ({why})")]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong with it: `bad header` or `truncated`.
        why: &'static str,
    },
    /// Bytes that are not a network weights file ([`weights`]).
    #[error("{name}: not a wildhand weights file ({why})")]
    NotWeights {
        /// The file, or the name of built-in weights.
        name: String,
        /// What is wrong with it (a bad header, a truncated record, its configuration).
        why: String,
    },
    /// A weights file whose SHA-256 is not the one it must have.
    #[error("{name}: SHA-256 {got} is not the expected {expected}; the weights file is damaged or was replaced")]
    WeightsHash {
        /// The file.
        name: String,
        /// Its SHA-256 (lowercase hex).
        got: String,
        /// The SHA-256 it must have.
        expected: String,
    },
    /// Bytes that are not a side network's weights file ([`side`]).
    #[error("{name}: not a wildhand side network ({why})")]
    NotSideNet {
        /// The file, or the name of the built-in side network.
        name: String,
        /// What is wrong with it (a bad header, a truncated or unreadable record, its shape).
        why: String,
    },
    /// An encoder's or optimiser's record that cannot be read or written.
    #[error("{path}: {err:?}")]
    Record {
        /// The checkpoint or weights file.
        path: PathBuf,
        /// What burn said.
        err: burn::store::RecordError,
    },
    /// Weights whose tensors do not fit the encoder they are loaded into.
    #[error("{path}: the weights do not fit this encoder: {err:?}")]
    WeightsMismatch {
        /// The checkpoint or weights file.
        path: PathBuf,
        /// What burn said.
        err: burn::store::RecordError,
    },
    /// A side network whose record cannot be written.
    #[error("the side network's record: {0:?}")]
    SideRecord(burn::store::RecordError),
    /// A trainer that has lost its encoder (to a load that failed part way).
    #[error("{path}: no encoder")]
    NoEncoder {
        /// The checkpoint being loaded.
        path: PathBuf,
    },
    /// A folder whose `config.json` cannot be read, so not a training run's folder.
    #[error("{config}: {err} (is {run} a `wildhand train` run folder?)")]
    NotARun {
        /// The folder.
        run: PathBuf,
        /// Its `config.json`.
        config: PathBuf,
        /// What the operating system said.
        err: std::io::Error,
    },
    /// A JSON file that does not parse as what it must hold (a run's configuration or data).
    #[error("{path}: {err}")]
    BadJson {
        /// The file.
        path: PathBuf,
        /// What serde said.
        err: serde_json::Error,
    },
    /// A value that cannot be written as JSON.
    #[error("{0}")]
    Json(serde_json::Error),
    /// A configuration, read from a file or weights, that fails [`config::TrainConfig::validate`].
    #[error("{file}: {err}")]
    Config {
        /// The file, or the name of the weights, it came from.
        file: String,
        /// What is wrong with it.
        err: Box<Error>,
    },
    /// A setting outside the values it can take.
    #[error("{name} must be {expected}, not {value}")]
    Setting {
        /// The setting (`net.size`, `optim.lr`, `max_minutes`).
        name: &'static str,
        /// What it must be (`1 to 45`, `positive`).
        expected: &'static str,
        /// The value it has.
        value: String,
    },
    /// A count that is 0 where at least one is needed.
    #[error("{0} must be at least 1")]
    AtLeastOne(
        /// The setting (`net.width`, `optim.batch`, `max_steps`).
        &'static str,
    ),
    /// `net.depth = "mlp"` without a keypoint input, or the other way round.
    #[error("net.depth = \"mlp\" goes with net.input = \"keypoints\" or \"keypoints+depth\" and only with them")]
    MlpInput,
    /// `net.input = "keypoints+depth"` without a `[stream]` whose noise has a depth part:
    /// labelled folders hold no relative depth.
    #[error("net.input = \"keypoints+depth\" trains on the stream alone, with a noise file that has a 'depth' part (`wildhand bench detector-noise` measures one)")]
    StreamDepth,
    /// A hand without relative depth given to a network that reads it.
    #[error("this network reads the landmark model's relative depth, and the hand has none (use the 2D network for keypoints without depth)")]
    NoDepth,
    /// A `[stream]` section with a network that reads image pixels.
    #[error("[stream] makes keypoints only: it needs net.input = \"keypoints\", \"keypoints+depth\" or \"2d\"")]
    StreamInput,
    /// A `[stream]` section with a number out of range (the data crate's message, which
    /// names the setting).
    #[error("{0}")]
    Stream(#[source] wildhand_data::Error),
    /// A `[stream]` that mixes in readings without naming their file.
    #[error("stream.readings_share is above 0 but no stream.readings_file is given")]
    NoReadings,
    /// A run started from a weights file made for another network.
    #[error("{path}: its network ([net]) is not this run's, so its weights cannot start it")]
    InitNet {
        /// The weights file.
        path: std::path::PathBuf,
    },
    /// More pretraining steps than steps.
    #[error("optim.pretrain_steps ({pretrain_steps}) is more than optim.steps ({steps})")]
    PretrainSteps {
        /// `optim.pretrain_steps`.
        pretrain_steps: u64,
        /// `optim.steps`.
        steps: u64,
    },
    /// A device name this build does not know (see [`device::available`]).
    #[error(
        "device {name:?} is not in this build (available: {}; GPU backends need `cargo build --release --features cuda` or `--features wgpu`)",
        device::available().join(", ")
    )]
    UnknownDevice {
        /// The name asked for.
        name: String,
    },
    /// Data folders that hold no labelled sample.
    #[error("no samples in {}", labels.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    NoSamples {
        /// Their `labels.jsonl` files.
        labels: Vec<PathBuf>,
    },
    /// Streamed samples that keep losing their keypoints to the drop rate.
    #[error("no usable keypoint sample in 64 draws (is stream.noise.drop_rate near 1?)")]
    NoStreamSample,
    /// The background data loader has stopped.
    #[error("the data loader stopped")]
    LoaderStopped,
    /// A resumed run given other data than it was made on.
    #[error(
        "{path}: the run was made on other data ({}, fingerprint {}) than given now ({}, fingerprint {}); resume with the run's own data",
        run["source"],
        run["fingerprint"],
        given["source"],
        given["fingerprint"]
    )]
    OtherData {
        /// The run's `data.json`.
        path: PathBuf,
        /// What it holds: the run's data (`source`) and its `fingerprint`.
        run: serde_json::Value,
        /// The data given now, described as `data.json` describes it.
        given: serde_json::Value,
    },
    /// A resumed run given another network, seed or batch size than it was made with.
    #[error("{path}: the run was made with another network, seed or batch size; resume with its own configuration")]
    OtherConfig {
        /// The run's `config.json`.
        path: PathBuf,
    },
    /// A training loss that is not finite.
    #[error("the loss is not finite at step {step} ({losses:?}); the last checkpoint is {checkpoint}")]
    NotFinite {
        /// The step (0-based).
        step: u64,
        /// Its losses.
        losses: train::StepLosses,
        /// The checkpoint last written.
        checkpoint: PathBuf,
    },
    /// A left-hand model given to the shipped network, which decodes into the right hand.
    #[error("the shipped network decodes into the right hand (a left hand is mirrored into it when its keypoints say is_left); use the right-hand model")]
    LeftHandModel,
    /// A hand with fewer than two keypoints to crop it by.
    #[error("fewer than two keypoints with a positive confidence")]
    TooFewKeypoints,
    /// The error of a batch, shared by each of its hands ([`predict::Predictor::predict_keypoints`]).
    #[error(transparent)]
    Batch(std::sync::Arc<Error>),
    /// An encoder input of the wrong length.
    #[error("the input holds {got} values, expected {} x {} x {} x {}", expected[0], expected[1], expected[2], expected[3])]
    InputLength {
        /// Its length.
        got: usize,
        /// The shape it must have: batch, channels, height, width.
        expected: [usize; 4],
    },
    /// An encoder output that cannot be read back.
    #[error("{0:?}")]
    TensorData(burn::tensor::DataError),
    /// A network output v of the wrong length, or not finite.
    #[error("v must hold {expected} finite values")]
    BadV {
        /// The length it must have.
        expected: usize,
    },
    /// Side network training with no training crops.
    #[error("the side network needs training crops (none could be made)")]
    NoSideCrops,
    /// From the hand model.
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// From the data crate.
    #[error(transparent)]
    Data(#[from] wildhand_data::Error),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

impl Error {
    /// An [`Error::Io`] for a file the operating system would not read or write.
    pub(crate) fn io(path: &std::path::Path, err: std::io::Error) -> Error {
        Error::Io(wildhand_io::Error::io(path, err))
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
pub use encoder::{Depth, Encoder, EncoderConfig, InputMode};

/// The devices the network runs on.
pub mod device {
    use burn::tensor::Device;

    /// The device names this build knows: `cpu` always, `cuda`, `wgpu` and `vulkan` when
    /// built with those cargo features.
    pub fn available() -> Vec<&'static str> {
        let mut v = vec!["cpu"];
        if cfg!(feature = "cuda") {
            v.push("cuda");
        }
        if cfg!(feature = "wgpu") {
            v.push("wgpu");
        }
        if cfg!(feature = "vulkan") {
            v.push("vulkan");
        }
        v
    }

    /// The inference device by name (see [`available`]); `cuda:N` picks a GPU.
    pub fn by_name(name: &str) -> Result<Device, crate::Error> {
        let (kind, index) = name.split_once(':').map(|(k, i)| (k, i.parse::<usize>().ok())).unwrap_or((name, None));
        let _ = index;
        match kind {
            "cpu" => Ok(Device::flex()),
            #[cfg(feature = "cuda")]
            "cuda" => Ok(Device::cuda(index.unwrap_or(0))),
            #[cfg(feature = "wgpu")]
            "wgpu" => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(feature = "vulkan")]
            "vulkan" => Ok(Device::vulkan(burn::tensor::DeviceKind::DefaultDevice)),
            other => Err(crate::Error::UnknownDevice { name: other.to_string() }),
        }
    }

    /// The training device: the CPU (`flex`) with autodiff.
    pub fn training() -> Device {
        inference().autodiff()
    }

    /// The inference device: the CPU (`flex`).
    pub fn inference() -> Device {
        Device::flex()
    }
}
