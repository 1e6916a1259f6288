//! Training data: the `labels.jsonl` folders that `wildhand synth` and `wildhand crop`
//! write, read leniently (2D keypoints always; 3D keypoints, masks and the parameters v
//! where present), and batches built from them on several threads, one batch ahead of the
//! trainer, augmented and resized to the network's input.
//!
//! Each batch is a pure function of (seed, step): the sample order is a seeded permutation
//! per epoch and each sample's augmentation draws from its own seed, so a resumed run sees
//! exactly the batches it would have seen.

use crate::config::TrainConfig;
use crate::encoder::{InputMode, heatmaps};
use crate::train::Batch;
use burn::tensor::{Device, Tensor, TensorData};
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use wildhand_data::augment::{Affine, jitter};
use wildhand_model::rng::SplitMix64;

/// The parameters v of a sample (synthetic sets have them).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
pub struct Params {
    /// Shape.
    pub betas: Vec<f64>,
    /// PCA pose coefficients.
    pub pose: Vec<f64>,
    /// Camera rotation R (axis-angle).
    pub rot: [f64; 3],
    /// Translation (pixels of the source image).
    pub t: [f64; 2],
    /// Scale (pixels of the source image per metre).
    pub s: f64,
}

/// One training sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// The image file.
    pub image: PathBuf,
    /// The hand's mask file, if any.
    pub mask: Option<PathBuf>,
    /// 21 2D keypoints (source pixels).
    pub joints2d: Vec<[f64; 2]>,
    /// Which 2D keypoints are labelled.
    pub visible: Vec<bool>,
    /// 21 3D keypoints `R J` (metres), if any.
    pub joints3d: Option<Vec<[f64; 3]>>,
    /// v, if known.
    pub params: Option<Params>,
    /// A left hand (mirrored on loading).
    pub is_left: bool,
}

/// The samples of one or more folders.
#[derive(Clone, Debug, Default)]
pub struct TrainSet {
    /// All samples, folder after folder.
    pub items: Vec<Item>,
}

#[derive(serde::Deserialize)]
struct Line {
    image: String,
    #[serde(default)]
    mask: Option<String>,
    joints2d: Vec<[f64; 2]>,
    #[serde(default)]
    visible: Option<Vec<bool>>,
    #[serde(default)]
    joints3d: Option<Vec<[f64; 3]>>,
    #[serde(default)]
    betas: Option<Vec<f64>>,
    #[serde(default)]
    pose: Option<Vec<f64>>,
    #[serde(default)]
    rot: Option<[f64; 3]>,
    #[serde(default)]
    t: Option<[f64; 2]>,
    #[serde(default)]
    s: Option<f64>,
    #[serde(default)]
    is_left: bool,
}

impl TrainSet {
    /// Reads `DIR/labels.jsonl` for each folder; a bad line is named by file and line.
    pub fn open(dirs: &[PathBuf]) -> Result<TrainSet, String> {
        let mut items = vec![];
        for dir in dirs {
            let path = dir.join("labels.jsonl");
            let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            for (n, line) in text.lines().enumerate() {
                if line.trim().is_empty() {
                    continue;
                }
                let bad = |m: String| format!("{}: line {}: {m}", path.display(), n + 1);
                let l: Line = serde_json::from_str(line).map_err(|e| bad(e.to_string()))?;
                let visible = l.visible.unwrap_or_else(|| vec![true; 21]);
                if l.joints2d.len() != 21 || visible.len() != 21 || l.joints3d.as_ref().is_some_and(|j| j.len() != 21) {
                    return Err(bad("keypoint lists must hold 21 points".into()));
                }
                let finite = l.joints2d.iter().zip(&visible).all(|(p, &v)| !v || p.iter().all(|x| x.is_finite())) && l.joints3d.iter().flatten().flatten().all(|x| x.is_finite());
                if !finite {
                    return Err(bad("a keypoint is not a finite number".into()));
                }
                let params = match (l.betas, l.pose, l.rot, l.t, l.s) {
                    (Some(betas), Some(pose), Some(rot), Some(t), Some(s)) => Some(Params { betas, pose, rot, t, s }),
                    _ => None,
                };
                items.push(Item { image: dir.join(l.image), mask: l.mask.map(|m| dir.join(m)), joints2d: l.joints2d, visible, joints3d: l.joints3d, params, is_left: l.is_left });
            }
        }
        if items.is_empty() {
            return Err(format!("no samples in {}", dirs.iter().map(|d| d.join("labels.jsonl").display().to_string()).collect::<Vec<_>>().join(", ")));
        }
        Ok(TrainSet { items })
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// A batch on the host, ready to become tensors.
#[derive(Clone, Debug, PartialEq)]
pub struct HostBatch {
    /// Samples.
    pub b: usize,
    /// Channels.
    pub c: usize,
    /// Side.
    pub size: usize,
    /// `[B, C, size, size]`.
    pub input: Vec<f32>,
    /// `[B, 21, 2]`.
    pub joints2d: Vec<f32>,
    /// `[B, 21]`.
    pub visible: Vec<f32>,
    /// `[B, 21, 3]`.
    pub joints3d: Vec<f32>,
    /// `[B]`.
    pub has3d: Vec<f32>,
    /// `[B, size, size]`.
    pub masks: Vec<f32>,
    /// `[B]`.
    pub has_mask: Vec<f32>,
    /// `[B, 16 + pose components]`: rot, t, s, betas, pose.
    pub params: Vec<f32>,
    /// `[B]`.
    pub has_params: Vec<f32>,
}

impl HostBatch {
    /// As tensors on `device` (the host buffers move into them).
    pub fn into_device(self, device: &Device) -> Batch {
        let (b, s) = (self.b, self.size);
        let np = self.params.len() / b.max(1);
        let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [b]), device);
        Batch {
            input: Tensor::<4>::from_data(TensorData::new(self.input, [b, self.c, s, s]), device),
            joints2d: Tensor::<3>::from_data(TensorData::new(self.joints2d, [b, 21, 2]), device),
            visible: Tensor::<2>::from_data(TensorData::new(self.visible, [b, 21]), device),
            joints3d: Tensor::<3>::from_data(TensorData::new(self.joints3d, [b, 21, 3]), device),
            has3d: t1(self.has3d),
            masks: Tensor::<3>::from_data(TensorData::new(self.masks, [b, s, s]), device),
            has_mask: t1(self.has_mask),
            params: Tensor::<2>::from_data(TensorData::new(self.params, [b, np]), device),
            has_params: t1(self.has_params),
        }
    }
}

/// The normalisation of RGB input: `(p / 255 - 0.5) / 0.25`.
pub fn normalise(p: u8) -> f32 {
    (p as f32 / 255.0 - 0.5) * 4.0
}

/// The network input `[C, size, size]` of an RGB crop (already `size` square) and, for the
/// 2D modes, its keypoints.
pub fn input_planes(img: Option<&image::RgbImage>, joints2d: &[[f64; 2]], visible: &[bool], mode: InputMode, size: usize, sigma: f64) -> Vec<f32> {
    let mut out = Vec::with_capacity(mode.channels() * size * size);
    if mode != InputMode::Only2d {
        match img {
            Some(img) => {
                for c in 0..3 {
                    out.extend(img.pixels().map(|p| normalise(p.0[c])));
                }
            }
            None => out.resize(3 * size * size, 0.0),
        }
    }
    if mode != InputMode::Rgb {
        out.extend(heatmaps(joints2d, visible, size, sigma));
    }
    out
}

struct One {
    input: Vec<f32>,
    joints2d: Vec<f32>,
    visible: Vec<f32>,
    joints3d: Option<Vec<f32>>,
    mask: Option<Vec<f32>>,
    params: Option<Vec<f32>>,
}

fn load_one(item: &Item, cfg: &TrainConfig, seed: u64) -> Result<One, String> {
    let n = &cfg.net;
    let size = n.size as u32;
    let img = wildhand_render::load_rgb(&item.image).map_err(|e| e.to_string())?;
    let mut rng = SplitMix64::new(seed);
    let a = Affine::random(img.width(), img.height(), size, &cfg.augment, item.is_left, &mut rng);
    let mut crop = a.warp_rgb(&img, size);
    jitter(&mut crop, &cfg.augment, &mut rng);
    let j2: Vec<[f64; 2]> = item.joints2d.iter().map(|p| a.map(*p)).collect();
    let input = input_planes(Some(&crop), &j2, &item.visible, n.encoder().input, n.size, n.heatmap_sigma);
    let mask = match &item.mask {
        Some(m) => {
            let gray = wildhand_render::load_gray(m).map_err(|e| e.to_string())?;
            let warped = a.warp_gray(&gray, size);
            let bin: Vec<u8> = warped.pixels().map(|p| (p.0[0] >= 128) as u8).collect();
            Some(wildhand_seg::soft::soft_mask(&bin, n.size, n.size, cfg.loss.mask_sigma))
        }
        None => None,
    };
    let params = item.params.as_ref().filter(|_| !item.is_left).map(|p| {
        let (rot, t, s) = a.map_camera(p.rot, p.t, p.s);
        let mut v: Vec<f32> = rot.iter().chain(&t).chain(std::iter::once(&s)).map(|&x| x as f32).collect();
        v.extend((0..10).map(|i| p.betas.get(i).copied().unwrap_or(0.0) as f32));
        v.extend((0..n.pose_components).map(|i| p.pose.get(i).copied().unwrap_or(0.0) as f32));
        v
    });
    Ok(One {
        input,
        joints2d: j2.iter().flat_map(|p| [p[0] as f32, p[1] as f32]).collect(),
        visible: item.visible.iter().map(|&v| v as u8 as f32).collect(),
        joints3d: item.joints3d.as_ref().map(|j| j.iter().flat_map(|p| a.map3(*p).map(|x| x as f32)).collect()),
        mask,
        params,
    })
}

/// The sample indices of `step` (a seeded permutation per epoch, epochs back to back).
pub fn indices(len: usize, batch: usize, seed: u64, step: u64) -> Vec<usize> {
    let mut out = Vec::with_capacity(batch);
    let mut cached: Option<(u64, Vec<usize>)> = None;
    for k in 0..batch as u64 {
        let pos = step * batch as u64 + k;
        let (epoch, at) = (pos / len as u64, (pos % len as u64) as usize);
        if cached.as_ref().is_none_or(|(e, _)| *e != epoch) {
            let mut perm: Vec<usize> = (0..len).collect();
            let mut rng = SplitMix64::new(seed ^ 0x5EED_0000_0000 ^ epoch.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            for i in (1..len).rev() {
                let j = (rng.next_u64() % (i as u64 + 1)) as usize;
                perm.swap(i, j);
            }
            cached = Some((epoch, perm));
        }
        out.push(cached.as_ref().map(|(_, p)| p[at]).unwrap_or(0));
    }
    out
}

/// The batch of `step`: samples loaded and augmented in parallel.
pub fn build_batch(set: &TrainSet, cfg: &TrainConfig, step: u64) -> Result<HostBatch, String> {
    let b = cfg.optim.batch;
    let idx = indices(set.len(), b, cfg.optim.seed, step);
    let ones: Vec<One> =
        idx.par_iter().enumerate().map(|(k, &i)| load_one(&set.items[i], cfg, wildhand_render::synth::image_seed(cfg.optim.seed ^ 0xA116, step * b as u64 + k as u64))).collect::<Result<_, _>>()?;
    let n = &cfg.net;
    let ss = n.size * n.size;
    let np = 16 + n.pose_components;
    let mut hb = HostBatch {
        b,
        c: n.encoder().input.channels(),
        size: n.size,
        input: vec![],
        joints2d: vec![],
        visible: vec![],
        joints3d: vec![],
        has3d: vec![],
        masks: vec![],
        has_mask: vec![],
        params: vec![],
        has_params: vec![],
    };
    for o in ones {
        hb.input.extend(o.input);
        hb.joints2d.extend(o.joints2d);
        hb.visible.extend(o.visible);
        hb.has3d.push(o.joints3d.is_some() as u8 as f32);
        hb.joints3d.extend(o.joints3d.unwrap_or_else(|| vec![0.0; 63]));
        hb.has_mask.push(o.mask.is_some() as u8 as f32);
        hb.masks.extend(o.mask.unwrap_or_else(|| vec![0.0; ss]));
        hb.has_params.push(o.params.is_some() as u8 as f32);
        hb.params.extend(o.params.unwrap_or_else(|| vec![0.0; np]));
    }
    Ok(hb)
}

/// Batches built on a background thread, one ahead of the consumer.
pub struct Loader {
    rx: Receiver<(u64, Result<HostBatch, String>)>,
}

impl Loader {
    /// Starts at `step` and goes on until dropped.
    pub fn start(set: Arc<TrainSet>, cfg: TrainConfig, step: u64) -> Loader {
        let (tx, rx): (SyncSender<_>, _) = sync_channel(1);
        std::thread::spawn(move || {
            let pool = (cfg.optim.loader_threads > 0).then(|| rayon::ThreadPoolBuilder::new().num_threads(cfg.optim.loader_threads).build().ok()).flatten();
            let mut s = step;
            loop {
                let b = match &pool {
                    Some(p) => p.install(|| build_batch(&set, &cfg, s)),
                    None => build_batch(&set, &cfg, s),
                };
                if tx.send((s, b)).is_err() {
                    break;
                }
                s += 1;
            }
        });
        Loader { rx }
    }

    /// The next batch and its step.
    pub fn next(&self) -> Result<(u64, HostBatch), String> {
        let (s, b) = self.rx.recv().map_err(|_| "the data loader stopped".to_string())?;
        Ok((s, b?))
    }
}
