//! # wildhand-pipeline
//!
//! A photo to its hands, over every stage: detection of every hand, the solver that turns
//! each hand's 2D keypoints into a hand (the shipped 2D network, the fit, or the network
//! then the fit; [`solve`]), the one map of a solver's frame into the photo's and the one
//! record of a hand in it ([`hand`]), the hand's place in the camera's frame, the scene
//! and its pictures ([`reconstruct`]); and the measurement of the hand detector's keypoint
//! noise on renders and photos ([`noise`]); and the image networks on photos and data sets
//! ([`predict`]); the keypoint-input networks scored on held-out hands and annotated photos
//! ([`net2d`]); and the 3D benchmark of the whole photo path on photo-like renders
//! ([`photos3d`]).
#![deny(missing_docs)]

pub mod demo;
pub mod hand;
pub mod net2d;
pub mod noise;
pub mod photo;
pub mod photos3d;
pub mod predict;
pub mod readings;
pub mod reconstruct;
pub mod solve;

/// Errors of the pipeline.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// From the hand model.
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// From the renderer.
    #[error(transparent)]
    Render(#[from] wildhand_render::Error),
    /// From the data crate.
    #[error(transparent)]
    Data(#[from] wildhand_data::Error),
    /// From the fit.
    #[error(transparent)]
    Fit(#[from] wildhand_fit::FitError),
    /// From the detector.
    #[error("detector: {0}")]
    Detect(#[from] wildhand_detect::Error),
    /// From the network.
    #[error(transparent)]
    Net(#[from] wildhand_net::Error),
    /// Bad input.
    #[error("{0}")]
    Invalid(String),
    /// A setting out of range, or one that names what the input does not have (a hand or
    /// box the photo lacks): the message starts with the setting's name (`max_hands`,
    /// `hand 3`), which a front end may turn into its own spelling (a flag).
    #[error("{0}")]
    Setting(String),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
    /// From GrabCut.
    #[error(transparent)]
    GrabCut(#[from] wildhand_seg::grabcut::GrabCutError),
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
