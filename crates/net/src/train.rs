//! One training step of the paper's network: the encoder predicts v, the decoder poses the
//! hand model, the camera projects it, and the losses compare with whatever labels a sample
//! has (2D keypoints always; 3D keypoints and masks where present). Adam with the paper's
//! learning rate 1e-4 and weight decay 1e-5 by default.

use crate::decoder::Decoder;
use crate::encoder::{Encoder, EncoderConfig, VLayout};
use crate::loss::{JointRanges, LossWeights, l2d, l3d, lmask, lparams, lreg};
use burn::module::Module;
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
    /// Soft masks `[B, H, W]`, when any sample has one.
    pub masks: Option<Tensor<3>>,
    /// Which samples have masks `[B]` (0/1).
    pub has_mask: Tensor<1>,
    /// The true v `[B, 16 + P]` (rot, t, s, beta, theta), for pre-training.
    pub params: Tensor<2>,
    /// Which samples have v `[B]` (0/1).
    pub has_params: Tensor<1>,
}

/// The loss terms of one step (weighted total first).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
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
    /// Lparams (pre-training only; 0 otherwise).
    pub lparams: f32,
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
    /// The weight of Lparams in the pre-training stage.
    pub wparams: f32,
    /// Weight decay (fixed when the trainer is made; kept for checkpoints).
    weight_decay: f32,
    layout: VLayout,
    size: f32,
    scale: f32,
    /// The joint ranges of Llimits (absent only if the model's anatomy cannot be built).
    ranges: Option<JointRanges>,
}

fn adam(weight_decay: f32) -> ModuleOptimizer {
    let cfg = AdamConfig::new();
    let cfg = if weight_decay > 0.0 { cfg.with_weight_decay(Some(WeightDecayConfig::new(weight_decay))) } else { cfg };
    cfg.init()
}

fn scalar(t: Tensor<1>) -> f32 {
    t.into_data().try_to_vec::<f32>().ok().and_then(|v| v.first().copied()).unwrap_or(f32::NAN)
}

impl Trainer {
    /// A trainer for `model` with the encoder `cfg` on `device` (an autodiff device); the
    /// encoder's initial weights come from `seed`.
    /// An encoder on keypoints trains without masks, so its decoder poses only the
    /// fingertip vertices.
    pub fn new(model: &ManoData, cfg: &EncoderConfig, device: &Device, seed: u64) -> Self {
        let pose = PoseConfig { space: PoseSpace::Pca(cfg.pose_components), flat_hand_mean: false };
        let decoder = if cfg.input.is_keypoints() { Decoder::keypoints_only(model, &pose, device) } else { Decoder::new(model, &pose, device) };
        Trainer {
            encoder: Some(Encoder::seeded(cfg, device, seed)),
            decoder,
            optim: adam(1e-5),
            lr: 1e-4,
            weights: LossWeights::default(),
            wparams: 1.0,
            weight_decay: 1e-5,
            layout: cfg.layout(),
            size: cfg.size as f32,
            scale: cfg.scale,
            ranges: JointRanges::new(model, &pose, device).ok(),
        }
    }

    /// Sets Adam's weight decay (the paper's 1e-5 by default); call before the first step.
    pub fn set_weight_decay(&mut self, weight_decay: f32) {
        self.weight_decay = weight_decay;
        self.optim = adam(weight_decay);
    }

    /// The encoder.
    pub fn encoder(&self) -> &Encoder {
        self.encoder.as_ref().expect("the encoder is only taken out during a step")
    }

    /// From v: 2D keypoints `s Pi(R J) + t`, 3D keypoints `R J`, and (if asked) the
    /// projected vertices.
    fn decode(&self, v: Tensor<2>, vertices: bool) -> (Tensor<3>, Tensor<3>, Option<Tensor<3>>) {
        let [b, _] = v.dims();
        let l = self.layout;
        let r = l.rotation(v.clone()).swap_dims(1, 2);
        let t = v.clone().narrow(1, l.t(), 2).reshape([b, 1, 2]);
        let s = v.clone().narrow(1, l.s(), 1).reshape([b, 1, 1]);
        let zero = Tensor::<2>::zeros([b, 3], &v.device());
        let out = self.decoder.forward(v.clone().narrow(1, l.betas(), 10), v.narrow(1, l.pose_at(), l.pose), zero);
        let project = |p: Tensor<3>| -> Tensor<3> {
            let k = p.dims()[1];
            p.narrow(2, 0, 2) * s.clone() + t.clone().repeat_dim(1, k)
        };
        let j3 = out.keypoints.matmul(r.clone());
        let j2 = project(j3.clone());
        let pv = vertices.then(|| project(out.vertices.matmul(r)));
        (j2, j3, pv)
    }

    /// Replaces the encoder's weights with a weights file's record (`path` names it in
    /// errors); the optimiser's state is untouched.
    pub fn load_weights(&mut self, record: &[u8], path: &std::path::Path) -> Result<(), crate::Error> {
        if let Some(enc) = self.encoder.take() {
            self.encoder = Some(crate::checkpoint::load_weights(enc, record, path)?);
        }
        Ok(())
    }

    /// Writes the encoder's weights, the optimiser's state and the step count to `path`
    /// (through a temporary file and a rename).
    pub fn save_checkpoint(&self, path: &std::path::Path, step: u64) -> Result<(), crate::Error> {
        // Batch norm's running statistics keep their latest update on the side until the
        // next one (burn's RunningState); `valid()` folds it in, so the checkpoint holds the
        // state as of this step and a resumed run predicts as an uninterrupted one.
        let _ = self.encoder().valid();
        let record = |err| crate::Error::Record { path: path.to_path_buf(), err };
        let model = self.encoder().clone().into_record().into_bytes().map_err(record)?;
        let optim = self.optim.to_record().into_bytes().map_err(record)?;
        let mut out = crate::checkpoint::CHECKPOINT_MAGIC.to_vec();
        out.extend_from_slice(&step.to_le_bytes());
        out.extend_from_slice(&self.lr.to_le_bytes());
        for part in [&model[..], &optim[..]] {
            out.extend_from_slice(&(part.len() as u64).to_le_bytes());
            out.extend_from_slice(part);
        }
        Ok(wildhand_io::write_atomic(path, &out)?)
    }

    /// Restores a checkpoint written by [`Trainer::save_checkpoint`] into this trainer (same
    /// encoder configuration); returns the step count.
    pub fn load_checkpoint(&mut self, path: &std::path::Path) -> Result<u64, crate::Error> {
        let parts = crate::checkpoint::read_checkpoint(path)?;
        self.lr = parts.lr;
        let enc = self.encoder.take().ok_or_else(|| crate::Error::NoEncoder { path: path.to_path_buf() })?;
        self.encoder = Some(crate::checkpoint::load_weights(enc, &parts.weights, path)?);
        let orec = burn::optim::OptimizerRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(parts.optim)).map_err(|err| crate::Error::Record { path: path.to_path_buf(), err })?;
        let fresh = adam(self.weight_decay);
        self.optim = std::mem::replace(&mut self.optim, fresh).load_record(orec);
        Ok(parts.step)
    }

    /// One optimisation step of the end-to-end stage; returns the losses before the update.
    pub fn step(&mut self, batch: &Batch) -> StepLosses {
        self.step_stage(batch, false)
    }

    /// One optimisation step; `pretrain` selects the pre-training loss
    /// `w2d L2D + w3d L3D + wmask Lmask + wparams Lparams` (v supervised, no Lreg) instead of
    /// the paper's end-to-end loss.
    pub fn step_stage(&mut self, batch: &Batch, pretrain: bool) -> StepLosses {
        let v = self.encoder().forward(batch.input.clone());
        let vp = pretrain.then(|| v.clone());
        let l = self.layout;
        let betas = v.clone().narrow(1, l.betas(), 10);
        let pose = v.clone().narrow(1, l.pose_at(), l.pose);
        let (j2, j3, pv) = self.decode(v, batch.masks.is_some());
        let w = self.weights;
        let t2 = l2d(j2, batch.joints2d.clone(), batch.visible.clone());
        let t3 = l3d(j3, batch.joints3d.clone(), batch.has3d.clone());
        let tm = match (&batch.masks, pv) {
            (Some(m), Some(pv)) => lmask(m.clone(), pv, batch.has_mask.clone()),
            _ => Tensor::<1>::zeros([1], &batch.has_mask.device()),
        };
        let limits = match (&self.ranges, w.wlimits > 0.0) {
            (Some(r), true) => Some(r.loss(pose.clone()).mul_scalar(w.wlimits)),
            _ => None,
        };
        let tr = lreg(pose, betas, w.beta);
        let common = t2.clone().mul_scalar(w.w2d) + t3.clone().mul_scalar(w.w3d) + tm.clone().mul_scalar(w.wmask);
        let common = match limits {
            Some(l) => common + l,
            None => common,
        };
        let (total, lp) = match vp {
            Some(v) => {
                let rest = v.clone().narrow(1, l.t(), l.len() - l.rot);
                let lp = lparams(l.rotation(v), rest, batch.params.clone(), batch.has_params.clone(), self.size, self.scale);
                (common + lp.clone().mul_scalar(self.wparams), scalar(lp))
            }
            None => (common + tr.clone().mul_scalar(w.wreg), 0.0),
        };
        let losses = StepLosses { total: scalar(total.clone()), l2d: scalar(t2), l3d: scalar(t3), lmask: scalar(tm), lreg: scalar(tr), lparams: lp };
        let grads = GradientsParams::from_grads(total.backward(), self.encoder());
        if let Some(enc) = self.encoder.take() {
            self.encoder = Some(self.optim.step(self.lr, enc, grads));
        }
        losses
    }
}
