//! The tiny networks the net crate's test files train and save.
#![allow(dead_code)]

use wildhand_net::config::{DepthName, InputName, RotationName, TrainConfig};

/// A keypoint MLP of `width` and `blocks` (6D rotation, the 64-px crop), the paper's other
/// settings.
pub fn tiny_mlp(width: usize, blocks: usize) -> TrainConfig {
    let mut c = TrainConfig::default();
    c.net.depth = DepthName::Mlp;
    c.net.input = InputName::Keypoints;
    c.net.rotation = RotationName::SixD;
    c.net.width = width;
    c.net.blocks = blocks;
    c.net.size = 64;
    c
}

/// A 32-wide MLP on streamed keypoints with the shipped recipe's losses (1e4 L3D, 0.1 L2D,
/// v supervised throughout): 60 steps of 32, Adam from 1e-3 to 1e-4, seed 9.
pub fn tiny_stream() -> TrainConfig {
    let mut c = tiny_mlp(32, 2);
    c.loss.w3d = 1e4;
    c.loss.w2d = 0.1;
    c.loss.wmask = 0.0;
    c.loss.wreg = 0.0;
    c.optim.batch = 32;
    c.optim.steps = 60;
    c.optim.pretrain_steps = 60;
    c.optim.lr = 1e-3;
    c.optim.lr_end = Some(1e-4);
    c.optim.weight_decay = 0.0;
    c.optim.checkpoint_every = 20;
    c.optim.seed = 9;
    c.stream = Some(wildhand_data::stream::StreamOptions::default());
    c
}
