//! One training step of the paper's network: the encoder predicts v, the decoder poses the
//! hand model, the camera projects it, and the losses compare with whatever labels a sample
//! has (2D keypoints always; 3D keypoints and masks where present). Adam with the paper's
//! learning rate 1e-4 and weight decay 1e-5 by default.

use crate::decoder::Decoder;
use crate::encoder::{Encoder, EncoderConfig};
use crate::loss::{LossWeights, l2d, l3d, lmask, lreg};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer, decay::WeightDecayConfig};
use burn::tensor::{Device, Tensor};

use wildhand_model::{ManoData, PoseConfig, PoseSpace};

/// A batch, as tensors on the training device.
pub struct Batch {
    /// Inputs `[B, C, H, W]`.
    pub input: Tensor<4>,
    /// 2D keypoints `[B, 21, 2]` (crop pixels).
    pub joints2d: Tensor<3>,
    /// Which 2D keypoints count `[B, 21]` (0/1).
    pub visible: Tensor<2>,
    /// 3D keypoints `[B, 21, 3]` (metres, `R J`).
    pub joints3d: Tensor<3>,
    /// Which samples have 3D labels `[B]` (0/1).
    pub has3d: Tensor<1>,
    /// Soft masks `[B, H, W]`.
    pub masks: Tensor<3>,
    /// Which samples have masks `[B]` (0/1).
    pub has_mask: Tensor<1>,
}

/// The loss terms of one step (weighted total first).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLosses {
    /// The weighted sum.
    pub total: f32,
    /// L2D.
    pub l2d: f32,
    /// L3D.
    pub l3d: f32,
    /// Lmask.
    pub lmask: f32,
    /// Lreg.
    pub lreg: f32,
}

/// Encoder, decoder and optimiser.
pub struct Trainer {
    encoder: Option<Encoder>,
    decoder: Decoder,
    optim: ModuleOptimizer,
    /// Learning rate.
    pub lr: f64,
    /// Loss weights.
    pub weights: LossWeights,
    pose: usize,
}

fn scalar(t: Tensor<1>) -> f32 {
    t.into_data().to_vec::<f32>().map(|v| v[0]).unwrap_or(f32::NAN)
}

impl Trainer {
    /// A trainer for `model` with the encoder `cfg` on `device` (an autodiff device).
    pub fn new(model: &ManoData, cfg: &EncoderConfig, device: &Device) -> Self {
        let pose = PoseConfig { space: PoseSpace::Pca(cfg.pose_components), flat_hand_mean: false };
        Trainer {
            encoder: Some(Encoder::new(cfg, device)),
            decoder: Decoder::new(model, &pose, device),
            optim: AdamConfig::new().with_weight_decay(Some(WeightDecayConfig::new(1e-5))).init(),
            lr: 1e-4,
            weights: LossWeights::default(),
            pose: cfg.pose_components,
        }
    }

    /// The encoder.
    pub fn encoder(&self) -> &Encoder {
        self.encoder.as_ref().expect("the encoder is only taken out during a step")
    }

    /// The predicted 2D and 3D keypoints of a batch (no gradient step).
    pub fn predict(&self, input: Tensor<4>) -> (Tensor<3>, Tensor<3>) {
        let v = self.encoder().forward(input);
        let (j2, j3, _) = self.decode(v, false);
        (j2, j3)
    }

    /// From v: 2D keypoints `s Pi(R J) + t`, 3D keypoints `R J`, and (if asked) the
    /// projected vertices.
    fn decode(&self, v: Tensor<2>, vertices: bool) -> (Tensor<3>, Tensor<3>, Option<Tensor<3>>) {
        let [b, _] = v.dims();
        let r = Decoder::rodrigues(v.clone().narrow(1, 0, 3)).swap_dims(1, 2);
        let t = v.clone().narrow(1, 3, 2).reshape([b, 1, 2]);
        let s = v.clone().narrow(1, 5, 1).reshape([b, 1, 1]);
        let zero = Tensor::<2>::zeros([b, 3], &v.device());
        let out = self.decoder.forward(v.clone().narrow(1, 6, 10), v.narrow(1, 16, self.pose), zero);
        let project = |p: Tensor<3>| -> Tensor<3> {
            let k = p.dims()[1];
            p.narrow(2, 0, 2) * s.clone() + t.clone().repeat_dim(1, k)
        };
        let j3 = out.keypoints.matmul(r.clone());
        let j2 = project(j3.clone());
        let pv = vertices.then(|| project(out.vertices.matmul(r)));
        (j2, j3, pv)
    }

    /// One optimisation step; returns the losses before the update.
    pub fn step(&mut self, batch: &Batch) -> StepLosses {
        let v = self.encoder().forward(batch.input.clone());
        let betas = v.clone().narrow(1, 6, 10);
        let pose = v.clone().narrow(1, 16, self.pose);
        let (j2, j3, pv) = self.decode(v, true);
        let pv = pv.expect("vertices were asked for");
        let w = self.weights;
        let t2 = l2d(j2, batch.joints2d.clone(), batch.visible.clone());
        let t3 = l3d(j3, batch.joints3d.clone(), batch.has3d.clone());
        let tm = lmask(batch.masks.clone(), pv, batch.has_mask.clone());
        let tr = lreg(pose, betas, w.beta);
        let total = t2.clone().mul_scalar(w.w2d) + t3.clone().mul_scalar(w.w3d) + tm.clone().mul_scalar(w.wmask) + tr.clone().mul_scalar(w.wreg);
        let losses = StepLosses { total: scalar(total.clone()), l2d: scalar(t2), l3d: scalar(t3), lmask: scalar(tm), lreg: scalar(tr) };
        let grads = GradientsParams::from_grads(total.backward(), self.encoder());
        if let Some(enc) = self.encoder.take() {
            self.encoder = Some(self.optim.step(self.lr, enc, grads));
        }
        losses
    }
}
