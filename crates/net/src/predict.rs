//! Inference: a trained run's encoder on a plain (non-autodiff) device, so batch norm uses
//! its running statistics; v decoded with the CPU hand model in f64.

use crate::checkpoint::{load_weights, load_weights_static, read_checkpoint};
use crate::config::TrainConfig;
use crate::encoder::{Encoder, EncoderConfig};
use burn::tensor::{Device, Tensor, TensorData};
use std::path::Path;
use wildhand_model::camera::WeakPerspective;
use wildhand_model::{HandModel, ManoData, Params, PoseConfig, PoseSpace};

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

/// A prediction in a crop, mapped into the frame the crop was cut from (an unmirrored
/// window): `u = (u' + 0.5) / k + x0`, so `s / k` and `t` alike; 3D is unchanged.
pub fn uncrop(p: Prediction, w: &wildhand_data::crop::CropWindow) -> Prediction {
    Prediction { t: [(p.t[0] + 0.5) / w.k + w.x0, (p.t[1] + 0.5) / w.k + w.y0], s: p.s / w.k, joints2d: p.joints2d.iter().map(|q| w.unmap(*q)).collect(), ..p }
}

/// A trained encoder and the hand model it decodes into.
pub struct Predictor {
    encoder: Encoder,
    model: HandModel<f64>,
    /// The model's anatomy, for the plausibility of what it predicts.
    anatomy: wildhand_model::anatomy::Anatomy,
    /// The run's configuration.
    pub config: TrainConfig,
    enc: EncoderConfig,
    device: Device,
}

/// A hand model of its own, built from a copy of `data`.
fn own_model(data: &ManoData) -> Result<HandModel<f64>, crate::Error> {
    Ok(HandModel::<f64>::new(data.clone())?)
}

impl Predictor {
    /// The hand model it decodes with.
    pub fn model(&self) -> &HandModel<f64> {
        &self.model
    }

    /// The anatomy of that model (built once, with the predictor).
    pub fn anatomy(&self) -> &wildhand_model::anatomy::Anatomy {
        &self.anatomy
    }

    /// A predictor of `encoder`, decoding with `model`.
    fn assemble(encoder: Encoder, model: HandModel<f64>, config: TrainConfig, enc: EncoderConfig, device: &Device) -> Result<Predictor, crate::Error> {
        let anatomy = wildhand_model::anatomy::Anatomy::new(&model)?;
        Ok(Predictor { encoder, model, anatomy, config, enc, device: device.clone() })
    }

    /// The encoder of `checkpoint` (configured by `config`) on `device`, decoding with `model`.
    pub fn new(model: &ManoData, config: TrainConfig, checkpoint: Option<&Path>, device: &Device) -> Result<Predictor, crate::Error> {
        let enc = config.net.encoder();
        let mut encoder = Encoder::seeded(&enc, device, config.optim.seed);
        if let Some(path) = checkpoint {
            let parts = read_checkpoint(path)?;
            encoder = load_weights(encoder, &parts.weights, path)?;
        }
        Predictor::assemble(encoder, own_model(model)?, config, enc, device)
    }

    /// The encoder of a weights file's bytes ([`crate::weights`]) on `device`.
    pub fn from_weights(model: &ManoData, file: &crate::weights::WeightsFile, device: &Device) -> Result<Predictor, crate::Error> {
        Predictor::from_weights_for(own_model(model)?, file, device)
    }

    /// As [`Predictor::from_weights`], decoding with a hand model already built (moved in,
    /// not copied and built again).
    pub fn from_weights_for(model: HandModel<f64>, file: &crate::weights::WeightsFile, device: &Device) -> Result<Predictor, crate::Error> {
        file.config.validate().map_err(|e| crate::Error::Config { file: file.name.clone(), err: Box::new(e) })?;
        let enc = file.config.net.encoder();
        // Every parameter is replaced by the file's, so none is drawn: burn's parameters are
        // initialised lazily, and the random draws cost a whole-process run more than the
        // network's own work.
        let (fresh, path) = (Encoder::new(&enc, device), Path::new(&file.name));
        let encoder = match &file.record {
            std::borrow::Cow::Borrowed(b) => load_weights_static(fresh, b, path)?,
            std::borrow::Cow::Owned(v) => load_weights(fresh, v, path)?,
        };
        Predictor::assemble(encoder, model, file.config.clone(), enc, device)
    }

    /// The network that ships with wildhand (the 2D-input network, its weights read in
    /// place from the binary) on the CPU.
    pub fn shipped(model: &ManoData) -> Result<Predictor, crate::Error> {
        Predictor::shipped_for(own_model(model)?)
    }

    /// As [`Predictor::shipped`], decoding with a hand model already built (moved in, not
    /// copied and built again): a process that fits what the network predicts can run the
    /// fit on [`Predictor::model`].
    pub fn shipped_for(model: HandModel<f64>) -> Result<Predictor, crate::Error> {
        Predictor::built_in(model, crate::weights::shipped)
    }

    /// A built-in network's weights (`file`) on the CPU, decoding with `model`, which must
    /// be a right hand: the shipped networks were trained on the built-in right hand.
    fn built_in(model: HandModel<f64>, file: fn() -> Result<crate::weights::WeightsFile, crate::Error>) -> Result<Predictor, crate::Error> {
        if model.data().side != wildhand_model::Side::Right {
            return Err(crate::Error::LeftHandModel);
        }
        Predictor::from_weights_for(model, &file()?, &crate::device::inference())
    }

    /// The shipped depth-input network, decoding with a copy of `model` (as
    /// [`Predictor::shipped`]).
    pub fn shipped_depth(model: &ManoData) -> Result<Predictor, crate::Error> {
        Predictor::shipped_depth_for(own_model(model)?)
    }

    /// The shipped depth-input network (the keypoints and the landmark model's relative
    /// depth in), decoding with `model` (the built-in right hand, as for
    /// [`Predictor::shipped_for`]).
    pub fn shipped_depth_for(model: HandModel<f64>) -> Result<Predictor, crate::Error> {
        Predictor::built_in(model, crate::weights::shipped_depth)
    }

    /// Whether this network reads keypoints alone (no image pixels).
    pub fn keypoints_only(&self) -> bool {
        matches!(self.enc.input, crate::encoder::InputMode::Keypoints | crate::encoder::InputMode::KeypointsDepth | crate::encoder::InputMode::Only2d)
    }

    /// Whether this network reads the landmark model's relative depth beside the keypoints.
    pub fn reads_depth(&self) -> bool {
        self.enc.input == crate::encoder::InputMode::KeypointsDepth
    }

    /// Hands from 2D keypoints alone (a keypoint or heat-map network), one per entry of
    /// `hands` (points in any image frame, confidences; 0 = missing), in that frame: each is
    /// cropped at 2.2x its confident points' box as the network was trained, without a
    /// mirror (mirror a left hand before and after), encoded in one batch, decoded and
    /// mapped back. A hand with fewer than two confident points is an error of its own.
    pub fn predict_keypoints(&self, hands: &[([[f64; 2]; 21], [f64; 21])]) -> Vec<Result<Prediction, crate::Error>> {
        self.predict_keypoints_with(hands, false)
    }

    /// As [`Predictor::predict_keypoints`]; with `mean_hand` every hand is the mean hand
    /// in its crop (the baseline the network starts from).
    pub fn predict_keypoints_with(&self, hands: &[([[f64; 2]; 21], [f64; 21])], mean_hand: bool) -> Vec<Result<Prediction, crate::Error>> {
        self.predict_keypoints_depth(hands, &[], mean_hand)
    }

    /// As [`Predictor::predict_keypoints_with`], with each hand's relative depth (the
    /// landmark model's, in the same pixels as its points; `depths[k]` for `hands[k]`,
    /// missing entries count as none). A network that reads depth gives
    /// [`crate::Error::NoDepth`] for a hand without it; one that does not ignores it.
    pub fn predict_keypoints_depth(&self, hands: &[([[f64; 2]; 21], [f64; 21])], depths: &[Option<[f64; 21]>], mean_hand: bool) -> Vec<Result<Prediction, crate::Error>> {
        let size = self.enc.size;
        let scale = self.config.stream.as_ref().map_or(wildhand_model::camera::CROP_SCALE, |s| s.crop_scale);
        let windows: Vec<Option<wildhand_data::crop::CropWindow>> = hands.iter().map(|(p, c)| wildhand_data::stream::crop_of(p, c, false, scale, size as u32)).collect();
        let mut input = Vec::with_capacity(hands.len() * self.enc.input_len());
        let mut rows = vec![];
        let mut no_depth = vec![];
        for (k, ((p, c), w)) in hands.iter().zip(&windows).enumerate() {
            if let Some(w) = w {
                // A depth that is not finite is no depth.
                let depth = depths.get(k).copied().flatten().filter(|d| d.iter().all(|z| z.is_finite()));
                if self.reads_depth() && depth.is_none() {
                    no_depth.push(k);
                    continue;
                }
                // The crop scales depth as it scales x and y.
                let z = depth.map(|d| d.map(|z| z * w.k));
                let pts: Vec<[f64; 2]> = p.iter().map(|q| w.map(*q)).collect();
                input.extend(crate::data::keypoint_input(&pts, c, z.as_ref().map(|z| &z[..]), self.enc.input, size, self.config.net.heatmap_sigma));
                rows.push(k);
            }
        }
        let vs = if rows.is_empty() {
            Ok(vec![])
        } else if mean_hand {
            Ok(vec![self.mean_hand(); rows.len()])
        } else {
            self.encode(&input, rows.len())
        };
        let mut out: Vec<Result<Prediction, crate::Error>> = (0..hands.len()).map(|_| Err(crate::Error::TooFewKeypoints)).collect();
        no_depth.iter().for_each(|&k| out[k] = Err(crate::Error::NoDepth));
        match vs {
            Err(e) => {
                let e = std::sync::Arc::new(e);
                rows.iter().for_each(|&k| out[k] = Err(crate::Error::Batch(e.clone())))
            }
            Ok(vs) => {
                for (&k, v) in rows.iter().zip(vs) {
                    let Some(w) = windows[k] else { continue };
                    out[k] = self.decode(&v).map(|p| uncrop(p, &w));
                }
            }
        }
        out
    }

    /// Opens a run folder (`config.json`, `checkpoint.bin`).
    pub fn open(run: &Path, model: &ManoData, device: &Device) -> Result<Predictor, crate::Error> {
        let cpath = run.join("config.json");
        let text = std::fs::read_to_string(&cpath).map_err(|err| crate::Error::NotARun { run: run.to_path_buf(), config: cpath.clone(), err })?;
        let config: TrainConfig = serde_json::from_str(&text).map_err(|err| crate::Error::BadJson { path: cpath.clone(), err })?;
        config.validate().map_err(|e| crate::Error::Config { file: cpath.display().to_string(), err: Box::new(e) })?;
        Predictor::new(model, config, Some(&run.join("checkpoint.bin")), device)
    }

    /// v for inputs `[B, C, size, size]` (flattened), one row per sample.
    pub fn encode(&self, input: &[f32], b: usize) -> Result<Vec<Vec<f32>>, crate::Error> {
        let [c, h, w] = self.enc.input_shape();
        if input.len() != b * c * h * w {
            return Err(crate::Error::InputLength { got: input.len(), expected: [b, c, h, w] });
        }
        let x = Tensor::<4>::from_data(TensorData::new(input.to_vec(), [b, c, h, w]), &self.device);
        let v = self.encoder.forward(x).into_data().try_to_vec::<f32>().map_err(crate::Error::TensorData)?;
        Ok(v.chunks(self.enc.outputs()).map(|r| r.to_vec()).collect())
    }

    /// The hand that v describes.
    pub fn decode(&self, v: &[f32]) -> Result<Prediction, crate::Error> {
        let l = self.enc.layout();
        let np = l.pose;
        if v.len() != l.len() || v.iter().any(|x| !x.is_finite()) {
            return Err(crate::Error::BadV { expected: l.len() });
        }
        let v: Vec<f64> = v.iter().map(|&x| x as f64).collect();
        let rot = wildhand_model::rotation::log_map(&l.rotation_cpu(&v));
        let cam = WeakPerspective { rot, t: [v[l.t()], v[l.t() + 1]], s: v[l.s()] };
        let (betas, pose) = (v[l.betas()..l.betas() + 10].to_vec(), v[l.pose_at()..].to_vec());
        let cfg = PoseConfig { space: PoseSpace::Pca(np), flat_hand_mean: false };
        let out = self.model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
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
