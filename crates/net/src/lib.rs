//! # wildhand-net
//!
//! The network side of wildhand, on burn 0.22 (CPU `flex` backend by default). So far: the
//! differentiable decoder, the hand model M(beta, theta) as tensor operations (shape and
//! pose blend shapes, Rodrigues, joint regression, the kinematic chain, linear blend
//! skinning, 21 keypoints) and the weak-perspective camera, equal to `wildhand-model`'s CPU
//! forward function and differentiable end to end ([`decoder`]); the ResNet encoder
//! ([`encoder`]); the paper's losses ([`loss`]). Training and prediction build on them.
#![deny(missing_docs)]

pub mod decoder;
pub mod encoder;
pub mod loss;
pub mod train;

pub use decoder::{Decoded, Decoder};
pub use encoder::{Depth, Encoder, EncoderConfig, InputMode};
