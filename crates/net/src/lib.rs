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

/// Errors of the network crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A run, checkpoint, weights file, configuration or input that cannot be used (the
    /// message names the file or the setting).
    #[error("{0}")]
    Net(String),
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

impl From<String> for Error {
    fn from(s: String) -> Error {
        Error::Net(s)
    }
}

impl From<&str> for Error {
    fn from(s: &str) -> Error {
        Error::Net(s.to_string())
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
            other => {
                Err(format!("device {other:?} is not in this build (available: {}; GPU backends need `cargo build --release --features cuda` or `--features wgpu`)", available().join(", ")).into())
            }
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
