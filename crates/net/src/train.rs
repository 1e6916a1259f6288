//! One training step of the paper's network: the encoder predicts v, the decoder poses the
//! hand model, the camera projects it, and the losses compare with whatever labels a sample
//! has (2D keypoints always; 3D keypoints and masks where present). Adam with the paper's
//! learning rate 1e-4 and weight decay 1e-5 by default.

use crate::decoder::Decoder;
use crate::encoder::{Encoder, EncoderConfig};
use crate::loss::{LossWeights, l2d, l3d, lmask, lreg};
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
    t.into_data().try_to_vec::<f32>().ok().and_then(|v| v.first().copied()).unwrap_or(f32::NAN)
}

impl Trainer {
    /// A trainer for `model` with the encoder `cfg` on `device` (an autodiff device); the
    /// encoder's initial weights come from `seed`.
    pub fn new(model: &ManoData, cfg: &EncoderConfig, device: &Device, seed: u64) -> Self {
        device.seed(seed);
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

    /// Writes the encoder's weights, the optimiser's state and the step count to `path`
    /// (through a temporary file and a rename).
    pub fn save_checkpoint(&self, path: &std::path::Path, step: u64) -> Result<(), String> {
        let model = self.encoder().clone().into_record().into_bytes().map_err(|e| format!("{}: {e:?}", path.display()))?;
        let optim = self.optim.to_record().into_bytes().map_err(|e| format!("{}: {e:?}", path.display()))?;
        let mut out = b"WHCKPT01".to_vec();
        out.extend_from_slice(&step.to_le_bytes());
        out.extend_from_slice(&self.lr.to_le_bytes());
        for part in [&model[..], &optim[..]] {
            out.extend_from_slice(&(part.len() as u64).to_le_bytes());
            out.extend_from_slice(part);
        }
        wildhand_model::mesh_io::write_atomic(path, &out).map_err(|e| e.to_string())
    }

    /// Restores a checkpoint written by [`Trainer::save_checkpoint`] into this trainer (same
    /// encoder configuration); returns the step count.
    pub fn load_checkpoint(&mut self, path: &std::path::Path) -> Result<u64, String> {
        let b = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let bad = |m: &str| format!("{}: not a wildhand checkpoint ({m})", path.display());
        if b.len() < 24 || &b[..8] != b"WHCKPT01" {
            return Err(bad("bad header"));
        }
        let u64_at = |o: usize| -> Result<u64, String> { b.get(o..o + 8).map(|s| u64::from_le_bytes(s.try_into().unwrap_or([0; 8]))).ok_or_else(|| bad("truncated")) };
        let step = u64_at(8)?;
        self.lr = f64::from_le_bytes(b[16..24].try_into().map_err(|_| bad("truncated"))?);
        let mut o = 24;
        let mut parts = vec![];
        for _ in 0..2 {
            let n = u64_at(o)? as usize;
            let part = b.get(o + 8..o + 8 + n).ok_or_else(|| bad("truncated"))?;
            parts.push(burn::tensor::Bytes::from_bytes_vec(part.to_vec()));
            o += 8 + n;
        }
        let optim_bytes = parts.pop().ok_or_else(|| bad("no optimiser"))?;
        let model_bytes = parts.pop().ok_or_else(|| bad("no weights"))?;
        let record = burn::store::ModuleRecord::from_bytes(model_bytes).map_err(|e| format!("{}: {e:?}", path.display()))?;
        let enc = self.encoder.take().ok_or_else(|| bad("no encoder"))?;
        self.encoder = Some(enc.try_load_record(record).map_err(|e| format!("{}: weights do not fit this encoder: {e:?}", path.display()))?);
        let orec = burn::optim::OptimizerRecord::from_bytes(optim_bytes).map_err(|e| format!("{}: {e:?}", path.display()))?;
        let fresh = AdamConfig::new().with_weight_decay(Some(WeightDecayConfig::new(1e-5))).init();
        self.optim = std::mem::replace(&mut self.optim, fresh).load_record(orec);
        Ok(step)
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
