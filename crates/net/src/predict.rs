//! Inference: a trained run's encoder on a plain (non-autodiff) device, so batch norm uses
//! its running statistics; v decoded with the CPU hand model in f64.

use crate::config::TrainConfig;
use crate::encoder::{Encoder, EncoderConfig};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use std::path::Path;
use wildhand_model::camera::WeakPerspective;
use wildhand_model::{HandModel, ManoData, Params, PoseConfig, PoseSpace};

/// The parts of a checkpoint file.
pub struct CheckpointParts {
    /// Steps done.
    pub step: u64,
    /// The learning rate.
    pub lr: f64,
    /// The encoder's record.
    pub weights: Vec<u8>,
    /// The optimiser's record.
    pub optim: Vec<u8>,
}

/// The magic bytes of a checkpoint.
pub const CHECKPOINT_MAGIC: &[u8; 8] = b"WHCKPT01";

/// Reads a checkpoint written by [`crate::train::Trainer::save_checkpoint`].
pub fn read_checkpoint(path: &Path) -> Result<CheckpointParts, String> {
    let b = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |m: &str| format!("{}: not a wildhand checkpoint ({m})", path.display());
    if b.len() < 24 || &b[..8] != CHECKPOINT_MAGIC {
        return Err(bad("bad header"));
    }
    let u64_at = |o: usize| -> Result<u64, String> { b.get(o..o + 8).and_then(|s| s.try_into().ok()).map(u64::from_le_bytes).ok_or_else(|| bad("truncated")) };
    let step = u64_at(8)?;
    let lr = f64::from_bits(u64_at(16)?);
    let mut o = 24usize;
    let mut parts = vec![];
    for _ in 0..2 {
        let n = u64_at(o)? as usize;
        let part = o.checked_add(8).and_then(|s| s.checked_add(n).map(|e| (s, e))).and_then(|(s, e)| b.get(s..e)).ok_or_else(|| bad("truncated"))?;
        parts.push(part.to_vec());
        o += 8 + n;
    }
    let optim = parts.pop().unwrap_or_default();
    let weights = parts.pop().unwrap_or_default();
    Ok(CheckpointParts { step, lr, weights, optim })
}

/// Loads an encoder record into `enc`.
pub fn load_weights(enc: Encoder, bytes: Vec<u8>, path: &Path) -> Result<Encoder, String> {
    let record = burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes)).map_err(|e| format!("{}: {e:?}", path.display()))?;
    enc.try_load_record(record).map_err(|e| format!("{}: the weights do not fit this encoder: {e:?}", path.display()))
}

/// One prediction, in crop pixels and metres.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Prediction {
    /// Shape.
    pub betas: Vec<f64>,
    /// PCA pose coefficients.
    pub pose: Vec<f64>,
    /// The camera rotation R (axis-angle).
    pub rot: [f64; 3],
    /// Translation (crop pixels).
    pub t: [f64; 2],
    /// Scale (crop pixels per metre).
    pub s: f64,
    /// `s Pi(R J) + t`, crop pixels, OpenPose order.
    pub joints2d: Vec<[f64; 2]>,
    /// `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
    /// `R V`, metres.
    pub vertices: Vec<[f64; 3]>,
}

/// A trained encoder and the hand model it decodes into.
pub struct Predictor {
    encoder: Encoder,
    model: HandModel<f64>,
    /// The run's configuration.
    pub config: TrainConfig,
    enc: EncoderConfig,
    device: Device,
}

impl Predictor {
    /// The encoder of `checkpoint` (configured by `config`) on `device`, decoding with `model`.
    pub fn new(model: &ManoData, config: TrainConfig, checkpoint: Option<&Path>, device: &Device) -> Result<Predictor, String> {
        let enc = config.net.encoder();
        let mut encoder = Encoder::seeded(&enc, device, config.optim.seed);
        if let Some(path) = checkpoint {
            let parts = read_checkpoint(path)?;
            encoder = load_weights(encoder, parts.weights, path)?;
        }
        let model = HandModel::<f64>::new(model.clone()).map_err(|e| e.to_string())?;
        Ok(Predictor { encoder, model, config, enc, device: device.clone() })
    }

    /// Opens a run folder (`config.json`, `checkpoint.bin`).
    pub fn open(run: &Path, model: &ManoData, device: &Device) -> Result<Predictor, String> {
        let cpath = run.join("config.json");
        let text = std::fs::read_to_string(&cpath).map_err(|e| format!("{}: {e} (is {} a `wildhand train` run folder?)", cpath.display(), run.display()))?;
        let config: TrainConfig = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", cpath.display()))?;
        config.validate().map_err(|e| format!("{}: {e}", cpath.display()))?;
        Predictor::new(model, config, Some(&run.join("checkpoint.bin")), device)
    }

    /// v for inputs `[B, C, size, size]` (flattened), one row per sample.
    pub fn encode(&self, input: &[f32], b: usize) -> Result<Vec<Vec<f32>>, String> {
        let (c, s) = (self.enc.input.channels(), self.enc.size);
        if input.len() != b * c * s * s {
            return Err(format!("the input holds {} values, expected {b} x {c} x {s} x {s}", input.len()));
        }
        let x = Tensor::<4>::from_data(TensorData::new(input.to_vec(), [b, c, s, s]), &self.device);
        let v = self.encoder.forward(x).into_data().try_to_vec::<f32>().map_err(|e| format!("{e:?}"))?;
        Ok(v.chunks(self.enc.outputs()).map(|r| r.to_vec()).collect())
    }

    /// The hand that v describes.
    pub fn decode(&self, v: &[f32]) -> Result<Prediction, String> {
        let np = self.enc.pose_components;
        if v.len() != 16 + np || v.iter().any(|x| !x.is_finite()) {
            return Err(format!("v must hold {} finite values", 16 + np));
        }
        let v: Vec<f64> = v.iter().map(|&x| x as f64).collect();
        let cam = WeakPerspective { rot: [v[0], v[1], v[2]], t: [v[3], v[4]], s: v[5] };
        let (betas, pose) = (v[6..16].to_vec(), v[16..].to_vec());
        let cfg = PoseConfig { space: PoseSpace::Pca(np), flat_hand_mean: false };
        let out = self.model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] }).map_err(|e| e.to_string())?;
        let pts = |f: &[f64]| f.chunks(3).map(|p| cam.rotate(&[p[0], p[1], p[2]])).collect::<Vec<_>>();
        let joints3d = pts(&out.keypoints);
        let joints2d = joints3d.iter().map(|p| [cam.s * p[0] + cam.t[0], cam.s * p[1] + cam.t[1]]).collect();
        Ok(Prediction { betas, pose, rot: cam.rot, t: cam.t, s: cam.s, joints2d, joints3d, vertices: pts(&out.vertices) })
    }

    /// v of the untrained network's last layer alone: the mean hand, centred, at the
    /// typical scale (the "always predict the mean hand" baseline).
    pub fn mean_hand(&self) -> Vec<f32> {
        self.enc.mean_v()
    }

    /// The hand model's faces.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.model.data().faces
    }
}
