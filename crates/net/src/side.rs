//! The side from appearance: a small image network that tells a hand seen from the palm
//! from one seen from the back.
//!
//! A right hand seen from the back and a left hand seen from the palm cast the same 21
//! keypoints (each is the other's depth mirror), so no keypoint network or fit can tell them
//! apart; the pixels can (nails, the palm's creases and tone, knuckles). The network sees a
//! [`SIDE_CROP`]-pixel crop around the keypoints, turned so that the wrist is below the
//! middle finger's base and mirrored so that the index finger's base is left of the little
//! finger's ([`side_crop`]). In that frame the two readings differ only in which face is
//! towards the camera, and the network gives the odds of one of them; with the crop's mirror
//! that is the odds of a left hand ([`SideNet::p_left`]).
//!
//! Trained on photo-like renders (`wildhand net train-side`; see `docs/network.md`) and
//! shipped in the binary, hash-checked (`crates/net/weights/side.whs`).

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use image::RgbImage;
use serde::{Deserialize, Serialize};
use wildhand_model::keypoints::{INDEX_MCP, LITTLE_MCP, MIDDLE_MCP, WRIST};
use wildhand_model::rng::SplitMix64;

/// The crop's side in pixels.
pub const SIDE_CROP: usize = 64;

/// The crop's side over the keypoints' box's longer side (in the turned frame): a margin
/// that keeps the fingertips' nails and the palm's edge.
pub const SIDE_MARGIN: f64 = 1.3;

/// The magic bytes of a side network's weights file.
pub const SIDE_MAGIC: &[u8; 8] = b"WHSIDE01";

/// A crop for the side network.
#[derive(Clone, Debug, PartialEq)]
pub struct SideCrop {
    /// `3 x SIDE_CROP x SIDE_CROP` bytes, channel-major (R, G, B planes).
    pub pixels: Vec<u8>,
    /// Whether the crop was mirrored to put the index finger's base on the left.
    pub mirrored: bool,
}

/// The crop of `img` around `points` (21 keypoints, pixels) that the side network reads:
/// centred on the keypoints' box in a frame turned so that the wrist -> middle finger's base
/// points up, [`SIDE_MARGIN`] times the box's longer side, mirrored when the index finger's
/// base lies right of the little finger's, and sampled at k x k points per pixel (bilinear,
/// the image's edge repeated outside it), k the photo's pixels per crop pixel rounded up
/// (2 to 8), so that a large hand is averaged rather than aliased. `None` when the points are not finite or the
/// wrist and the middle finger's base coincide.
pub fn side_crop(img: &RgbImage, points: &[[f64; 2]]) -> Option<SideCrop> {
    if points.len() < 21 || img.width() == 0 || img.height() == 0 || !points.iter().take(21).all(|p| p[0].is_finite() && p[1].is_finite()) {
        return None;
    }
    let up = [points[MIDDLE_MCP][0] - points[WRIST][0], points[MIDDLE_MCP][1] - points[WRIST][1]];
    let n = up[0].hypot(up[1]);
    if n < 1e-6 {
        return None;
    }
    // ey points from the middle finger's base to the wrist (down the crop); ex is ey turned
    // a quarter, so (ex, ey) is a rotation of the image's axes.
    let ey = [-up[0] / n, -up[1] / n];
    let ex = [ey[1], -ey[0]];
    let turned = |p: [f64; 2]| [p[0] * ex[0] + p[1] * ex[1], p[0] * ey[0] + p[1] * ey[1]];
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points.iter().take(21) {
        let q = turned(*p);
        for a in 0..2 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let side = SIDE_MARGIN * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let mirrored = turned(points[INDEX_MCP])[0] > turned(points[LITTLE_MCP])[0];
    let (w, h) = (img.width() as i64, img.height() as i64);
    let at = |x: i64, y: i64| img.get_pixel(x.clamp(0, w - 1) as u32, y.clamp(0, h - 1) as u32).0;
    let bilinear = |x: f64, y: f64| -> [f64; 3] {
        let (x, y) = (x - 0.5, y - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let mut out = [0.0; 3];
        for (dx, dy, wgt) in [(0, 0, (1.0 - fx) * (1.0 - fy)), (1, 0, fx * (1.0 - fy)), (0, 1, (1.0 - fx) * fy), (1, 1, fx * fy)] {
            let p = at(x0 + dx, y0 + dy);
            for c in 0..3 {
                out[c] += wgt * p[c] as f64;
            }
        }
        out
    };
    let s = SIDE_CROP;
    let k = ((side / s as f64).ceil() as usize).clamp(2, 8);
    let offsets: Vec<(f64, f64)> = (0..k * k).map(|q| (((q % k) as f64 + 0.5) / k as f64, ((q / k) as f64 + 0.5) / k as f64)).collect();
    let mut pixels = vec![0u8; 3 * s * s];
    for j in 0..s {
        for i in 0..s {
            let mut acc = [0.0; 3];
            for &(si, sj) in &offsets {
                let u = ((i as f64 + si) / s as f64 - 0.5) * side;
                let u = if mirrored { -u } else { u };
                let v = ((j as f64 + sj) / s as f64 - 0.5) * side;
                let (tu, tv) = (centre[0] + u, centre[1] + v);
                // Back from the turned frame: p = tu ex + tv ey.
                let px = bilinear(tu * ex[0] + tv * ey[0], tu * ex[1] + tv * ey[1]);
                for c in 0..3 {
                    acc[c] += px[c] / (k * k) as f64;
                }
            }
            for c in 0..3 {
                pixels[(c * s + j) * s + i] = acc[c].round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    Some(SideCrop { pixels, mirrored })
}

/// The side network's shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideConfig {
    /// Channels of each stage (each halves the side).
    pub widths: Vec<usize>,
    /// The crop's side (must be [`SIDE_CROP`]).
    pub crop: usize,
}

impl Default for SideConfig {
    fn default() -> Self {
        SideConfig { widths: vec![16, 32, 64, 96], crop: SIDE_CROP }
    }
}

/// How a side network was trained: written into its weights file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideFile {
    /// The network's shape.
    pub config: SideConfig,
    /// The training run's settings and figures.
    pub training: SideTraining,
}

/// A side network's training run: its settings and its figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideTraining {
    /// Optimisation steps.
    pub steps: usize,
    /// Crops per step.
    pub batch: usize,
    /// Adam's learning rate at the start (it falls as a cosine to a hundredth at the end).
    pub lr: f64,
    /// The seed of the weights, the jitter and the batches.
    pub seed: u64,
    /// Crops drawn from each training photo, each with its keypoints jittered anew.
    pub crops_per_photo: usize,
    /// The keypoint jitter: a normal's deviation, as a share of the keypoints' box side.
    pub jitter: f64,
    /// The training photos.
    pub photos: usize,
    /// The share of the training crops read right at the end.
    pub train_accuracy: f64,
    /// The share of the held-out crops read right, when a held-out set was given.
    pub val_accuracy: Option<f64>,
    /// Held-out crops.
    pub val_crops: usize,
}

#[derive(Module, Debug)]
struct ConvBn {
    conv: Conv2d,
    bn: BatchNorm,
}

impl ConvBn {
    fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        ConvBn {
            conv: Conv2dConfig::new([cin, cout], [3, 3]).with_stride([stride, stride]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).with_bias(false).init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.bn.forward(self.conv.forward(x)))
    }
}

/// The network: per stage a stride-2 and a stride-1 3x3 convolution (batch norm, ReLU),
/// global average pooling and one logit.
#[derive(Module, Debug)]
pub struct SideModel {
    stages: Vec<ConvBn>,
    head: Linear,
}

impl SideModel {
    /// A fresh network of `cfg`'s shape.
    pub fn new(cfg: &SideConfig, device: &Device) -> SideModel {
        let mut stages = vec![];
        let mut cin = 3;
        for &w in &cfg.widths {
            stages.push(ConvBn::new(cin, w, 2, device));
            stages.push(ConvBn::new(w, w, 1, device));
            cin = w;
        }
        SideModel { stages, head: LinearConfig::new(cin, 1).init(device) }
    }

    /// A fresh network whose weights come from `seed` alone (see [`crate::Encoder::seeded`]:
    /// the device's generator is global, so seeding and drawing hold one lock).
    pub fn seeded(cfg: &SideConfig, device: &Device, seed: u64) -> SideModel {
        crate::encoder::with_seed(device, seed, || SideModel::new(cfg, device))
    }

    /// The logits `[B]` of crops `[B, 3, S, S]` (normalised, see [`normalise`]).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<1> {
        let mut y = x;
        for s in &self.stages {
            y = s.forward(y);
        }
        let [n, c, _, _] = y.dims();
        let pooled = burn::tensor::module::adaptive_avg_pool2d(y, [1, 1]).reshape([n, c]);
        self.head.forward(pooled).reshape([n])
    }
}

/// A crop's bytes as the network's input: `(v / 255 - 0.5) / 0.25`, scaled by `gain` per
/// channel first (1 for inference; the training's colour jitter otherwise).
pub fn normalise(pixels: &[u8], gain: [f32; 3], out: &mut Vec<f32>) {
    let plane = pixels.len() / 3;
    for (k, &p) in pixels.iter().enumerate() {
        let g = gain[(k / plane.max(1)).min(2)];
        out.push(((p as f32 * g / 255.0).min(1.0) - 0.5) / 0.25);
    }
}

/// A crop as a photo might give it rather than a clean render: each with probability one
/// half, a loss of resolution (down by a factor of 1 to 2.5 and back up, bilinear) and a
/// Gaussian blur (sigma 0.3 to 1.5 pixels); then sensor noise (sigma 0 to 6 levels).
pub fn degrade(pixels: &[u8], rng: &mut SplitMix64) -> Vec<u8> {
    let s = SIDE_CROP;
    let mut img: Vec<f32> = pixels.iter().map(|&v| v as f32).collect();
    if rng.uniform() < 0.5 {
        let k = rng.range(1.0, 2.5);
        let small = ((s as f64 / k).round() as usize).clamp(8, s);
        let sample = |src: &[f32], from: usize, to: usize| -> Vec<f32> {
            let mut out = vec![0.0f32; 3 * to * to];
            let scale = from as f64 / to as f64;
            for c in 0..3 {
                for j in 0..to {
                    for i in 0..to {
                        let (x, y) = (((i as f64 + 0.5) * scale - 0.5).clamp(0.0, (from - 1) as f64), ((j as f64 + 0.5) * scale - 0.5).clamp(0.0, (from - 1) as f64));
                        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
                        let (x1, y1) = ((x0 + 1).min(from - 1), (y0 + 1).min(from - 1));
                        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
                        let p = |xx: usize, yy: usize| src[(c * from + yy) * from + xx];
                        out[(c * to + j) * to + i] = (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x1, y0)) + fy * ((1.0 - fx) * p(x0, y1) + fx * p(x1, y1));
                    }
                }
            }
            out
        };
        img = sample(&sample(&img, s, small), small, s);
    }
    if rng.uniform() < 0.5 {
        let sigma = rng.range(0.3, 1.5);
        let r = (3.0 * sigma).ceil() as i64;
        let kernel: Vec<f32> = (-r..=r).map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
        let norm: f32 = kernel.iter().sum();
        for pass in 0..2 {
            let src = img.clone();
            for c in 0..3 {
                for j in 0..s {
                    for i in 0..s {
                        let mut acc = 0.0;
                        for (t, w) in kernel.iter().enumerate() {
                            let d = t as i64 - r;
                            let (x, y) = if pass == 0 { ((i as i64 + d).clamp(0, s as i64 - 1) as usize, j) } else { (i, (j as i64 + d).clamp(0, s as i64 - 1) as usize) };
                            acc += w * src[(c * s + y) * s + x];
                        }
                        img[(c * s + j) * s + i] = acc / norm;
                    }
                }
            }
        }
    }
    let noise = rng.range(0.0, 6.0);
    img.iter().map(|&v| (v as f64 + noise * rng.normal()).round().clamp(0.0, 255.0) as u8).collect()
}

/// A side network ready to read crops: its weights on the inference device.
pub struct SideNet {
    model: SideModel,
    device: Device,
    /// Where the weights came from (for messages).
    pub name: String,
    /// The weights file's record of its shape and training.
    pub file: SideFile,
    /// The network's record as the file holds it (written out again unchanged).
    record: Vec<u8>,
}

/// The SHA-256 of `crates/net/weights/side.whs` as committed.
pub const SHIPPED_SIDE_SHA256: &str = "57dcd4d4eac7f636211312edfc84f88379ac7310c25f6b0865512fb6a832b79c";

/// The shipped side network's bytes.
pub static SHIPPED_SIDE: &[u8] = include_bytes!("../weights/side.whs");

impl SideNet {
    /// The side network that ships with wildhand.
    pub fn shipped() -> crate::Result<SideNet> {
        SideNet::from_bytes(SHIPPED_SIDE, "the built-in side network (crates/net/weights/side.whs)")
    }

    /// A side network from a weights file's bytes (see [`SideNet::to_bytes`]).
    pub fn from_bytes(bytes: &[u8], name: &str) -> crate::Result<SideNet> {
        let bad = |why: &str| crate::Error::NotSideNet { name: name.to_string(), why: why.to_string() };
        if bytes.len() < 16 || &bytes[..8] != SIDE_MAGIC {
            return Err(bad("bad header"));
        }
        let n = usize::try_from(u64::from_le_bytes(bytes[8..16].try_into().map_err(|_| bad("truncated"))?)).map_err(|_| bad("truncated"))?;
        let end = 16usize.checked_add(n).filter(|&e| e <= bytes.len()).ok_or_else(|| bad("truncated"))?;
        let file: SideFile = serde_json::from_slice(&bytes[16..end]).map_err(|e| bad(&format!("its record: {e}")))?;
        if file.config.crop != SIDE_CROP || file.config.widths.is_empty() || file.config.widths.iter().any(|&w| w == 0 || w > 1024) {
            return Err(bad("its shape is not one this build reads"));
        }
        let device = crate::device::inference();
        let fresh = SideModel::new(&file.config, &device);
        let mut aligned = burn::tensor::Bytes::from_elems(Vec::<u128>::with_capacity((bytes.len() - end).div_ceil(16)));
        aligned.extend_from_byte_slice_aligned(&bytes[end..], std::mem::align_of::<u128>());
        let record = burn::store::ModuleRecord::from_bytes(aligned).map_err(|e| bad(&format!("{e:?}")))?;
        let model = fresh.try_load_record(record).map_err(|e| bad(&format!("the weights do not fit its shape: {e:?}")))?.valid();
        Ok(SideNet { model, device, name: name.to_string(), file, record: bytes[end..].to_vec() })
    }

    /// The weights file's bytes: the magic, the record of shape and training as JSON after its
    /// length (u64, little-endian), then the network's record.
    pub fn to_bytes(model: &SideModel, file: &SideFile) -> crate::Result<Vec<u8>> {
        let mut record = model.valid().into_record().into_bytes().map_err(crate::Error::SideRecord)?.to_vec();
        renumber_ids(&mut record);
        assemble(file, &record)
    }
}

/// A weights file's bytes from its parts.
fn assemble(file: &SideFile, record: &[u8]) -> crate::Result<Vec<u8>> {
    let json = serde_json::to_vec(file).map_err(crate::Error::Json)?;
    let mut out = SIDE_MAGIC.to_vec();
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(record);
    Ok(out)
}

impl SideNet {
    /// The logits of crops (positive: the face [`label`] calls 1 is towards the camera).
    pub fn logits(&self, crops: &[&SideCrop]) -> Vec<f64> {
        if crops.is_empty() {
            return vec![];
        }
        let mut x = Vec::with_capacity(crops.len() * 3 * SIDE_CROP * SIDE_CROP);
        for c in crops {
            normalise(&c.pixels, [1.0; 3], &mut x);
        }
        let input = Tensor::<4>::from_data(TensorData::new(x, [crops.len(), 3, SIDE_CROP, SIDE_CROP]), &self.device);
        self.model.forward(input).into_data().try_to_vec::<f32>().map(|v| v.into_iter().map(f64::from).collect()).unwrap_or_else(|_| vec![0.0; crops.len()])
    }

    /// The log-odds that the hand whose keypoints are `points` in `img` is a left hand:
    /// `None` where no crop can be made (see [`side_crop`]).
    pub fn left_logit(&self, img: &RgbImage, points: &[[f64; 2]]) -> Option<f64> {
        let crop = side_crop(img, points)?;
        let z = self.logits(&[&crop])[0];
        Some(if crop.mirrored { -z } else { z })
    }
}

/// burn draws every parameter's id at random and writes it into the record's header, so the
/// same weights would give other bytes on every save. The ids only key an optimiser's state,
/// which a weights file does not hold: they are numbered in order instead. The record is
/// `NRUB`, a version (u16), the header's length (u32, little-endian) and the header (CBOR),
/// where each id is the key `param_id` and a 64-bit integer (0x1b and 8 bytes); only the
/// header is touched, each id in place. A record of another layout is left as it is.
fn renumber_ids(record: &mut [u8]) {
    const KEY: &[u8] = b"hparam_id\x1b";
    if record.len() < 10 || &record[..4] != b"NRUB" {
        return;
    }
    let n = u32::from_le_bytes([record[6], record[7], record[8], record[9]]) as usize;
    let end = (10 + n).min(record.len());
    let (mut at, mut k) = (10, 0u64);
    while let Some(p) = record[at..end].windows(KEY.len()).position(|w| w == KEY) {
        let id = at + p + KEY.len();
        if id + 8 > end {
            break;
        }
        k += 1;
        record[id..id + 8].copy_from_slice(&k.to_be_bytes());
        at = id + 8;
    }
}

/// The training label of a crop of a hand: 1 when it is a left hand in an unmirrored crop, or
/// a right hand in a mirrored one (the same face towards the camera).
pub fn label(is_left: bool, mirrored: bool) -> bool {
    is_left != mirrored
}

/// One crop to learn from.
#[derive(Clone, Debug)]
pub struct Example {
    /// The crop.
    pub crop: SideCrop,
    /// Its [`label`].
    pub label: bool,
}

/// The crops of one photo for training: `count` crops, each around `points` moved by a normal
/// of `jitter` times the keypoints' box side (a detector's error), drawn from `rng`.
pub fn examples(img: &RgbImage, points: &[[f64; 2]], is_left: bool, count: usize, jitter: f64, rng: &mut SplitMix64) -> Vec<Example> {
    let side = wildhand_model::keypoints::box_side(points.iter());
    (0..count)
        .filter_map(|k| {
            let moved: Vec<[f64; 2]> = if k == 0 { points.to_vec() } else { points.iter().map(|p| [p[0] + jitter * side * rng.normal(), p[1] + jitter * side * rng.normal()]).collect() };
            side_crop(img, &moved).map(|crop| Example { label: label(is_left, crop.mirrored), crop })
        })
        .collect()
}

/// The share of `examples` that `net` reads right.
pub fn accuracy(net: &SideNet, examples: &[Example]) -> f64 {
    let mut right = 0usize;
    for chunk in examples.chunks(256) {
        let crops: Vec<&SideCrop> = chunk.iter().map(|e| &e.crop).collect();
        for (z, e) in net.logits(&crops).iter().zip(chunk) {
            right += ((*z > 0.0) == e.label) as usize;
        }
    }
    right as f64 / examples.len().max(1) as f64
}

/// Trains a side network on `train` (see [`SideTraining`] for the settings read from
/// `settings`: steps, batch, lr, seed), scores it on `val`, and returns the network and its
/// file record. `progress(step, loss)` is called every 50 steps.
pub fn train(cfg: &SideConfig, mut settings: SideTraining, train: &[Example], val: &[Example], progress: &dyn Fn(usize, f64)) -> crate::Result<(SideNet, SideFile)> {
    if train.is_empty() {
        return Err(crate::Error::NoSideCrops);
    }
    if settings.steps == 0 || settings.batch == 0 {
        return Err(crate::Error::AtLeastOne("steps and batch"));
    }
    let device = crate::device::training();
    let mut model = SideModel::seeded(cfg, &device, settings.seed);
    let mut optim: ModuleOptimizer = AdamConfig::new().init();
    let mut rng = SplitMix64::new(settings.seed ^ 0x5EED_51DE);
    let (b, s) = (settings.batch, SIDE_CROP);
    for step in 0..settings.steps {
        let mut x = Vec::with_capacity(b * 3 * s * s);
        let mut y = Vec::with_capacity(b);
        for _ in 0..b {
            let e = &train[(rng.next_u64() % train.len() as u64) as usize];
            // Light and white balance vary from photo to photo.
            let base = rng.range(0.7, 1.3);
            let gain = [0, 1, 2].map(|_| (base * rng.range(0.9, 1.1)) as f32);
            normalise(&degrade(&e.crop.pixels, &mut rng), gain, &mut x);
            y.push(e.label as u8 as f32);
        }
        let input = Tensor::<4>::from_data(TensorData::new(x, [b, 3, s, s]), &device);
        let target = Tensor::<1>::from_data(TensorData::new(y, [b]), &device);
        let z = model.forward(input);
        // Binary cross-entropy on logits: max(z, 0) - z y + log(1 + exp(-|z|)).
        let loss = (z.clone().clamp_min(0.0) - z.clone() * target + (z.abs().neg().exp() + 1.0).log()).mean();
        let lr = settings.lr * (0.01 + 0.99 * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / settings.steps as f64).cos()));
        if step % 50 == 0 || step + 1 == settings.steps {
            let l = loss.clone().into_data().try_to_vec::<f32>().ok().and_then(|v| v.first().copied()).unwrap_or(f32::NAN);
            progress(step, l as f64);
        }
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(lr, model, grads);
    }
    let mut file = SideFile { config: cfg.clone(), training: settings.clone() };
    let bytes = SideNet::to_bytes(&model, &file)?;
    let net = SideNet::from_bytes(&bytes, "the trained side network")?;
    settings.train_accuracy = accuracy(&net, &train[..train.len().min(4096)]);
    settings.val_accuracy = (!val.is_empty()).then(|| accuracy(&net, val));
    settings.val_crops = val.len();
    file.training = settings;
    let net = SideNet { file: file.clone(), ..net };
    Ok((net, file))
}

/// A network's weights file: its record of shape and training, and its weights as read.
pub fn weights_bytes(net: &SideNet) -> crate::Result<Vec<u8>> {
    assemble(&net.file, &net.record)
}

/// The training crops of a data set folder (`images/` and `labels.jsonl`, as `wildhand synth
/// --photo-like` writes): per photo, `count` crops around its true keypoints, jittered as
/// [`examples`] does with a stream of the photo's own (from `seed` and its line). Returns the
/// crops and the number of photos read.
pub fn folder_examples(dir: &std::path::Path, count: usize, jitter: f64, seed: u64) -> crate::Result<(Vec<Example>, usize)> {
    use rayon::prelude::*;
    let labels = wildhand_data::labels::read(&dir.join("labels.jsonl"))?;
    let per: Vec<crate::Result<Vec<Example>>> = labels
        .par_iter()
        .map(|(line, l)| {
            let pts = l.joints2d.as_ref().filter(|p| p.len() == 21).ok_or_else(|| wildhand_data::Error::line(&dir.join("labels.jsonl"), *line, "no 21 joints2d"))?;
            let img = wildhand_io::photo::load_rgb(&dir.join(&l.image))?;
            let mut rng = SplitMix64::new(wildhand_model::rng::image_seed(seed, *line as u64));
            Ok(examples(&img, pts, l.is_left, count, jitter, &mut rng))
        })
        .collect();
    let mut out = vec![];
    for p in per {
        out.extend(p?);
    }
    Ok((out, labels.len()))
}
