//! # wildhand-seg
//!
//! Hand masks for the paper's mask loss: GrabCut (Rother, Kolmogorov and Blake 2004, as
//! OpenCV implements it) seeded from 2D keypoints, on a grid Boykov-Kolmogorov max-flow,
//! and a soft mask for sampling in the loss.
#![deny(missing_docs)]

pub mod grabcut;
pub mod maxflow;
pub mod seed;
pub mod soft;

pub use grabcut::{GrabCutOptions, Label, grabcut};
pub use seed::{SeedMode, seed_mask};
