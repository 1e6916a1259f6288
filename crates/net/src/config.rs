//! The training configuration: what `wildhand train --config FILE.toml` reads (every field
//! has the paper's default) and what a run saves beside itself as `config.json`.

use crate::encoder::{Depth, EncoderConfig, InputMode, RotationHead};
use crate::loss::LossWeights;
use serde::{Deserialize, Serialize};
use wildhand_data::augment::AugmentOptions;
use wildhand_data::stream::StreamOptions;

/// The network.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetConfig {
    /// `resnet18`, `resnet34`, `resnet50`, or `mlp` (for `input = "keypoints"`).
    pub depth: DepthName,
    /// `rgb`, `rgb+2d`, `2d` (heat maps), `keypoints` (the 2D input as coordinates), or
    /// `keypoints+depth` (with the landmark model's relative depth of each).
    pub input: InputName,
    /// Width of the first stage (64 in ResNets); the hidden width of the MLP.
    pub width: usize,
    /// Residual blocks of the MLP.
    pub blocks: usize,
    /// How R is output: `axis-angle` (the paper's) or `6d`.
    pub rotation: RotationName,
    /// Pose PCA components predicted (10 in the paper, 6 in its release).
    pub pose_components: usize,
    /// Input side in pixels (320 in the paper, 256 in its release).
    pub size: usize,
    /// Gaussian heat-map sigma (pixels at `size`) for the 2D input modes.
    pub heatmap_sigma: f64,
}

impl Default for NetConfig {
    fn default() -> Self {
        NetConfig {
            depth: DepthName::Resnet50,
            input: InputName::Rgb,
            width: 64,
            blocks: 4,
            rotation: RotationName::AxisAngle,
            pose_components: 10,
            size: wildhand_model::camera::CROP_SIDE as usize,
            heatmap_sigma: 5.0,
        }
    }
}

/// ResNet depth names in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[allow(missing_docs)]
pub enum DepthName {
    Resnet18,
    Resnet34,
    Resnet50,
    Mlp,
}

/// Rotation head names in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum RotationName {
    #[serde(rename = "axis-angle")]
    AxisAngle,
    #[serde(rename = "6d")]
    SixD,
}

/// Input mode names in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum InputName {
    #[serde(rename = "rgb")]
    Rgb,
    #[serde(rename = "rgb+2d")]
    RgbAnd2d,
    #[serde(rename = "2d")]
    Only2d,
    #[serde(rename = "keypoints")]
    Keypoints,
    #[serde(rename = "keypoints+depth")]
    KeypointsDepth,
}

impl NetConfig {
    /// The encoder's settings.
    pub fn encoder(&self) -> EncoderConfig {
        let depth = match self.depth {
            DepthName::Resnet18 => Depth::R18,
            DepthName::Resnet34 => Depth::R34,
            DepthName::Resnet50 => Depth::R50,
            DepthName::Mlp => Depth::Mlp(self.blocks),
        };
        let input = match self.input {
            InputName::Rgb => InputMode::Rgb,
            InputName::RgbAnd2d => InputMode::RgbAnd2d,
            InputName::Only2d => InputMode::Only2d,
            InputName::Keypoints => InputMode::Keypoints,
            InputName::KeypointsDepth => InputMode::KeypointsDepth,
        };
        let rotation = match self.rotation {
            RotationName::AxisAngle => RotationHead::AxisAngle,
            RotationName::SixD => RotationHead::SixD,
        };
        EncoderConfig {
            depth,
            input,
            width: self.width,
            pose_components: self.pose_components,
            size: self.size,
            scale: self.size as f32 / wildhand_model::camera::CROP_SCALE as f32 / wildhand_model::camera::TYPICAL_HAND_M as f32,
            rotation,
        }
    }
}

/// Loss weights in files (the paper's by default; `params` weighs the pre-training stage's
/// supervision of v).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct LossConfig {
    pub w2d: f32,
    pub w3d: f32,
    pub wmask: f32,
    pub wreg: f32,
    /// The weight of |beta|^2 inside Lreg (1e4).
    pub beta: f32,
    /// The weight of the pre-training loss on v (rotation matrix, t/size, s/scale, beta/0.03, theta).
    pub wparams: f32,
    /// Soft-mask fall-off (pixels at `size`).
    pub mask_sigma: f32,
    /// The weight of Llimits, the decoded finger joints' squared excess (degrees) beyond
    /// their anatomical ranges (0, the paper's loss, by default).
    pub wlimits: f32,
}

impl Default for LossConfig {
    fn default() -> Self {
        let w = LossWeights::default();
        LossConfig { w2d: w.w2d, w3d: w.w3d, wmask: w.wmask, wreg: w.wreg, beta: w.beta, wparams: 1.0, mask_sigma: 4.0, wlimits: w.wlimits }
    }
}

impl LossConfig {
    /// The weights of the end-to-end stage.
    pub fn weights(&self) -> LossWeights {
        LossWeights { w2d: self.w2d, w3d: self.w3d, wmask: self.wmask, wreg: self.wreg, beta: self.beta, wlimits: self.wlimits }
    }
}

/// The optimisation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimConfig {
    /// Samples per step.
    pub batch: usize,
    /// Adam's learning rate (1e-4).
    pub lr: f64,
    /// The learning rate at the last step, reached along a half cosine from `lr` (none: `lr`
    /// throughout, the paper's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lr_end: Option<f64>,
    /// Weight decay (1e-5).
    pub weight_decay: f32,
    /// Steps of the pre-training stage (v and keypoints supervised; samples without v are
    /// skipped by that term).
    pub pretrain_steps: u64,
    /// All steps, pre-training included.
    pub steps: u64,
    /// Seed of the initial weights, the sample order and the augmentation.
    pub seed: u64,
    /// Steps between checkpoints.
    pub checkpoint_every: u64,
    /// Data-loading threads (0: all cores); batches are prepared one ahead.
    pub loader_threads: usize,
}

impl OptimConfig {
    /// The learning rate of `step` (0-based): `lr`, or the half cosine to `lr_end`.
    pub fn lr_at(&self, step: u64) -> f64 {
        match self.lr_end {
            None => self.lr,
            Some(end) => {
                let f = step as f64 / (self.steps.max(2) - 1) as f64;
                end + 0.5 * (self.lr - end) * (1.0 + (std::f64::consts::PI * f.min(1.0)).cos())
            }
        }
    }
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig { batch: 16, lr: 1e-4, lr_end: None, weight_decay: 1e-5, pretrain_steps: 10_000, steps: 50_000, seed: 0, checkpoint_every: 500, loader_threads: 0 }
    }
}

/// Everything a run needs.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The network.
    pub net: NetConfig,
    /// The losses.
    pub loss: LossConfig,
    /// The optimisation.
    pub optim: OptimConfig,
    /// The augmentation.
    pub augment: AugmentOptions,
    /// Streaming keypoint samples instead of data folders (the 2D-input network's data).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stream: Option<StreamOptions>,
    /// A weights file (`.whn`) whose encoder a fresh run starts from instead of seeded
    /// weights, for the same `[net]` (relative to the configuration file, which a run's own
    /// configuration records resolved). A resumed run goes on from its checkpoint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

impl TrainConfig {
    /// Checks the values that would otherwise fail deep inside a run.
    pub fn validate(&self) -> Result<(), crate::Error> {
        use crate::Error;
        let n = &self.net;
        if !(1..=45).contains(&n.pose_components) {
            return Err(Error::Setting { name: "net.pose_components", expected: "1 to 45", value: n.pose_components.to_string() });
        }
        if n.size < 32 {
            return Err(Error::Setting { name: "net.size", expected: "at least 32 pixels", value: n.size.to_string() });
        }
        if n.width < 1 {
            return Err(Error::AtLeastOne("net.width"));
        }
        let mlp = n.depth == DepthName::Mlp;
        if mlp != matches!(n.input, InputName::Keypoints | InputName::KeypointsDepth) {
            return Err(Error::MlpInput);
        }
        if mlp && !(1..=64).contains(&n.blocks) {
            return Err(Error::Setting { name: "net.blocks", expected: "1 to 64", value: n.blocks.to_string() });
        }
        if n.input == InputName::KeypointsDepth && self.stream.as_ref().is_none_or(|s| s.noise.depth.is_none()) {
            return Err(Error::StreamDepth);
        }
        if let Some(s) = &self.stream {
            s.validate().map_err(Error::Stream)?;
            if s.readings_share > 0.0 && s.readings_file.is_none() {
                return Err(Error::NoReadings);
            }
            if matches!(n.input, InputName::Rgb | InputName::RgbAnd2d) {
                return Err(Error::StreamInput);
            }
        }
        if self.optim.batch < 1 {
            return Err(Error::AtLeastOne("optim.batch"));
        }
        if !(self.optim.lr > 0.0 && self.optim.lr.is_finite()) {
            return Err(Error::Setting { name: "optim.lr", expected: "positive", value: self.optim.lr.to_string() });
        }
        if let Some(e) = self.optim.lr_end
            && !(e > 0.0 && e.is_finite())
        {
            return Err(Error::Setting { name: "optim.lr_end", expected: "positive", value: e.to_string() });
        }
        if self.optim.steps == 0 {
            return Err(Error::AtLeastOne("optim.steps"));
        }
        if self.optim.pretrain_steps > self.optim.steps {
            return Err(Error::PretrainSteps { pretrain_steps: self.optim.pretrain_steps, steps: self.optim.steps });
        }
        Ok(())
    }
}
