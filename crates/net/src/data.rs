//! Training data: the `labels.jsonl` folders that `wildhand synth` and `wildhand crop`
//! write, read leniently (2D keypoints always; 3D keypoints, masks and the parameters v
//! where present), and batches built from them on several threads, one batch ahead of the
//! trainer, augmented and resized to the network's input.
//!
//! Or, for the 2D-input network, keypoint samples streamed from the hand model
//! ([`wildhand_data::stream`]): no images and no epochs.
//!
//! Each batch is a pure function of (seed, step): the sample order is a seeded permutation
//! per epoch and each sample's augmentation draws from its own seed (a streamed sample is
//! drawn from its own seed), so a resumed run sees exactly the batches it would have seen.

use crate::config::TrainConfig;
use crate::encoder::{InputMode, heatmaps, keypoint_depth_features, keypoint_features};
use crate::train::Batch;
use burn::tensor::{Device, Tensor, TensorData};
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use wildhand_data::augment::{Affine, jitter};
use wildhand_data::stream::{Reading, ReadingSample, StreamOptions};
use wildhand_model::HandModel;
use wildhand_model::rng::SplitMix64;

/// Where a run's samples come from.
pub enum Source {
    /// Labelled folders (`labels.jsonl` with images).
    Folders(TrainSet),
    /// Keypoint samples streamed from the hand model, with the detector's readings of
    /// renders mixed in at `options.readings_share`.
    Stream {
        /// The model the samples pose.
        model: Box<HandModel<f64>>,
        /// How they are drawn.
        options: Box<StreamOptions>,
        /// The readings (`options.readings_file`, read).
        readings: Vec<Reading>,
    },
}

impl Source {
    /// A short description for logs and fingerprints: the folder sample count, or `stream`.
    pub fn describe(&self) -> String {
        match self {
            Source::Folders(set) => format!("{} samples", set.len()),
            Source::Stream { readings, .. } if !readings.is_empty() => format!("streamed keypoints and {} detector readings", readings.len()),
            Source::Stream { .. } => "streamed keypoints".into(),
        }
    }

    /// A 64-bit FNV-1a fingerprint of what the source yields: every sample's files, labels
    /// and side for folders; the stream's options for a stream. A resumed run must see the
    /// same data.
    pub fn fingerprint(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for b in bytes {
                h ^= *b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        match self {
            Source::Folders(set) => {
                eat(&(set.items.len() as u64).to_le_bytes());
                for it in &set.items {
                    eat(it.image.to_string_lossy().as_bytes());
                    eat(&[it.is_left as u8, it.mask.is_some() as u8, it.joints3d.is_some() as u8, it.params.is_some() as u8]);
                    for p in &it.joints2d {
                        eat(&p[0].to_le_bytes());
                        eat(&p[1].to_le_bytes());
                    }
                    eat(&it.visible.iter().map(|&v| v as u8).collect::<Vec<_>>());
                }
            }
            Source::Stream { options, readings, .. } => {
                eat(serde_json::to_string(options).unwrap_or_default().as_bytes());
                // A stream without readings keeps the fingerprint it always had.
                for r in readings {
                    for x in r.observed.iter().chain(&r.truth2d).flatten().chain(&r.confidence).chain(&r.depth).chain(r.joints3d.iter().flatten()) {
                        eat(&x.to_le_bytes());
                    }
                }
            }
        }
        format!("{h:016x}")
    }
}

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

impl TrainSet {
    /// Reads `DIR/labels.jsonl` for each folder; a bad line is named by file and line.
    pub fn open(dirs: &[PathBuf]) -> Result<TrainSet, crate::Error> {
        let mut items = vec![];
        for dir in dirs {
            let path = dir.join("labels.jsonl");
            for (n, l) in wildhand_data::labels::read(&path)? {
                let visible = l.flags();
                let Some(joints2d) = l.joints2d else { return Err(wildhand_data::Error::line(&path, n + 1, "no 'joints2d'").into()) };
                let params = match (l.betas, l.pose, l.rot, l.t, l.s) {
                    (Some(betas), Some(pose), Some(rot), Some(t), Some(s)) => Some(Params { betas, pose, rot, t, s }),
                    _ => None,
                };
                items.push(Item { image: dir.join(l.image), mask: l.mask.map(|m| dir.join(m)), joints2d, visible, joints3d: l.joints3d, params, is_left: l.is_left });
            }
        }
        if items.is_empty() {
            return Err(crate::Error::NoSamples { labels: dirs.iter().map(|d| d.join("labels.jsonl")).collect() });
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
    /// Side of the crop (and of the masks).
    pub size: usize,
    /// Side of the input planes (the crop's, or 1 for keypoint features).
    pub side: usize,
    /// `[B, C, side, side]`.
    pub input: Vec<f32>,
    /// `[B, 21, 2]`.
    pub joints2d: Vec<f32>,
    /// `[B, 21]`.
    pub visible: Vec<f32>,
    /// `[B, 21, 3]`.
    pub joints3d: Vec<f32>,
    /// `[B]`.
    pub has3d: Vec<f32>,
    /// `[B, size, size]`, or empty when no sample has a mask.
    pub masks: Vec<f32>,
    /// `[B]`.
    pub has_mask: Vec<f32>,
    /// `[B, 16 + pose components]`: rot, t, s, betas, pose.
    pub params: Vec<f32>,
    /// `[B]`.
    pub has_params: Vec<f32>,
}

impl HostBatch {
    /// A batch of `b` samples with nothing in it yet.
    pub fn empty(b: usize, enc: &crate::encoder::EncoderConfig, size: usize) -> HostBatch {
        let v = Vec::new;
        HostBatch {
            b,
            c: enc.input.channels(),
            size,
            side: enc.input.side(size),
            input: v(),
            joints2d: v(),
            visible: v(),
            joints3d: v(),
            has3d: v(),
            masks: v(),
            has_mask: v(),
            params: v(),
            has_params: v(),
        }
    }

    /// As tensors on `device` (the host buffers move into them).
    pub fn into_device(self, device: &Device) -> Batch {
        let (b, s) = (self.b, self.size);
        let np = self.params.len() / b.max(1);
        let side = self.side;
        let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [b]), device);
        let masks = (!self.masks.is_empty()).then(|| Tensor::<3>::from_data(TensorData::new(self.masks, [b, s, s]), device));
        Batch {
            input: Tensor::<4>::from_data(TensorData::new(self.input, [b, self.c, side, side]), device),
            joints2d: Tensor::<3>::from_data(TensorData::new(self.joints2d, [b, 21, 2]), device),
            visible: Tensor::<2>::from_data(TensorData::new(self.visible, [b, 21]), device),
            joints3d: Tensor::<3>::from_data(TensorData::new(self.joints3d, [b, 21, 3]), device),
            has3d: t1(self.has3d),
            masks,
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
    if mode.is_keypoints() {
        // A labelled folder holds no relative depth: a depth network reads zeros there
        // (its configuration refuses to train on folders; prediction refuses it first).
        let c: Vec<f64> = visible.iter().map(|&v| v as u8 as f64).collect();
        return keypoint_input(joints2d, &c, Some(&[0.0; 21]), mode, size, sigma);
    }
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

fn load_one(item: &Item, cfg: &TrainConfig, seed: u64) -> Result<One, crate::Error> {
    let n = &cfg.net;
    let size = n.size as u32;
    let img = wildhand_io::photo::load_rgb(&item.image)?;
    let mut rng = SplitMix64::new(seed);
    let a = Affine::random(img.width(), img.height(), size, &cfg.augment, item.is_left, &mut rng);
    let mut crop = a.warp_rgb(&img, size);
    jitter(&mut crop, &cfg.augment, &mut rng);
    let j2: Vec<[f64; 2]> = item.joints2d.iter().map(|p| a.map(*p)).collect();
    let input = input_planes(Some(&crop), &j2, &item.visible, n.encoder().input, n.size, n.heatmap_sigma);
    let mask = match &item.mask {
        Some(m) => {
            let gray = wildhand_io::photo::load_gray(m)?;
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

/// The batch of `step` from either source.
pub fn build_batch(source: &Source, cfg: &TrainConfig, step: u64) -> Result<HostBatch, crate::Error> {
    match source {
        Source::Folders(set) => folder_batch(set, cfg, step),
        Source::Stream { model, options, readings } => stream_batch(model, options, readings, cfg, step),
    }
}

/// The seed of streamed sample `index` of a run seeded `seed`.
pub fn stream_seed(seed: u64, index: u64) -> u64 {
    wildhand_model::rng::image_seed(seed ^ 0x57EA_4D00, index)
}

/// The network input of keypoints in crop pixels (heat maps or features, by mode), with
/// their relative depth (crop pixels) for [`InputMode::KeypointsDepth`] (zeros without).
pub fn keypoint_input(points: &[[f64; 2]], confidence: &[f64], depth: Option<&[f64]>, mode: InputMode, size: usize, sigma: f64) -> Vec<f32> {
    match mode {
        InputMode::Keypoints => keypoint_features(points, confidence, size),
        InputMode::KeypointsDepth => keypoint_depth_features(points, confidence, depth.unwrap_or(&[]), size),
        _ => {
            let vis: Vec<bool> = confidence.iter().map(|&c| c > 0.0).collect();
            heatmaps(points, &vis, size, sigma)
        }
    }
}

/// How many of a batch of `b` come from the readings at `share` (none without readings).
pub fn readings_in_batch(b: usize, share: f64, readings: usize) -> usize {
    if readings == 0 { 0 } else { ((b as f64 * share).round() as usize).min(b) }
}

/// A batch of streamed keypoint samples, drawn in parallel: every sample has its truth
/// (2D, 3D, v), no masks. The first [`readings_in_batch`] come from `readings` instead
/// (drawn in the run's seeded order, each turned in the image plane by a seeded angle),
/// with 2D and 3D truth but no parameters.
pub fn stream_batch(model: &HandModel<f64>, opt: &StreamOptions, readings: &[Reading], cfg: &TrainConfig, step: u64) -> Result<HostBatch, crate::Error> {
    let b = cfg.optim.batch;
    let n = &cfg.net;
    let enc = n.encoder();
    let nr = readings_in_batch(b, opt.readings_share, readings.len());
    let picked = if nr > 0 { indices(readings.len(), nr, cfg.optim.seed ^ 0x4EAD, step) } else { vec![] };
    let turn = opt.readings_turn_deg.to_radians();
    let read: Vec<ReadingSample> = picked
        .par_iter()
        .enumerate()
        .map(|(k, &i)| {
            let mut rng = SplitMix64::new(wildhand_model::rng::image_seed(cfg.optim.seed ^ 0x4EAD_7E5D, step * b as u64 + k as u64));
            let angle = rng.range(-turn, turn);
            readings[i].sample(angle, opt.crop_scale, n.size as u32).ok_or(crate::Error::NoStreamSample)
        })
        .collect::<Result<_, _>>()?;
    let samples: Vec<wildhand_data::stream::StreamSample> = (nr as u64..b as u64)
        .into_par_iter()
        .map(|k| {
            let base = stream_seed(cfg.optim.seed, step * b as u64 + k);
            // A sample whose drops leave fewer than two keypoints is drawn again.
            for attempt in 0..64u64 {
                let seed = base.wrapping_add(attempt.wrapping_mul(0x9E37_79B9_7F4A_7C15));
                if let Some(s) = wildhand_data::stream::sample(model, opt, n.pose_components, n.size as u32, seed)? {
                    return Ok(s);
                }
            }
            Err(crate::Error::NoStreamSample)
        })
        .collect::<Result<_, _>>()?;
    let mut hb = HostBatch::empty(b, &enc, n.size);
    let np = 16 + n.pose_components;
    for r in read {
        hb.input.extend(keypoint_input(&r.observed, &r.confidence, Some(&r.depth), enc.input, n.size, n.heatmap_sigma));
        hb.joints2d.extend(r.joints2d.iter().flat_map(|p| [p[0] as f32, p[1] as f32]));
        hb.visible.extend(std::iter::repeat_n(1.0, 21));
        hb.joints3d.extend(r.joints3d.iter().flat_map(|p| p.map(|x| x as f32)));
        hb.has3d.push(1.0);
        hb.has_mask.push(0.0);
        hb.params.extend(std::iter::repeat_n(0.0, np));
        hb.has_params.push(0.0);
    }
    for s in samples {
        if enc.input == InputMode::KeypointsDepth && s.depth.is_none() {
            return Err(crate::Error::StreamDepth);
        }
        hb.input.extend(keypoint_input(&s.observed, &s.confidence, s.depth.as_deref(), enc.input, n.size, n.heatmap_sigma));
        hb.joints2d.extend(s.joints2d.iter().flat_map(|p| [p[0] as f32, p[1] as f32]));
        hb.visible.extend(std::iter::repeat_n(1.0, 21));
        hb.joints3d.extend(s.joints3d.iter().flat_map(|p| p.map(|x| x as f32)));
        hb.has3d.push(1.0);
        hb.has_mask.push(0.0);
        hb.params.extend(s.rot.iter().chain(&s.t).chain(std::iter::once(&s.s)).chain(&s.betas).chain(&s.pose).map(|&x| x as f32));
        hb.has_params.push(1.0);
    }
    Ok(hb)
}

/// The batch of `step` of labelled folders: samples loaded and augmented in parallel.
pub fn folder_batch(set: &TrainSet, cfg: &TrainConfig, step: u64) -> Result<HostBatch, crate::Error> {
    let b = cfg.optim.batch;
    let idx = indices(set.len(), b, cfg.optim.seed, step);
    let ones: Vec<One> =
        idx.par_iter().enumerate().map(|(k, &i)| load_one(&set.items[i], cfg, wildhand_model::rng::image_seed(cfg.optim.seed ^ 0xA116, step * b as u64 + k as u64))).collect::<Result<_, _>>()?;
    let n = &cfg.net;
    let ss = n.size * n.size;
    let np = 16 + n.pose_components;
    let enc = n.encoder();
    let mut hb = HostBatch::empty(b, &enc, n.size);
    let any_mask = ones.iter().any(|o| o.mask.is_some());
    for o in ones {
        hb.input.extend(o.input);
        hb.joints2d.extend(o.joints2d);
        hb.visible.extend(o.visible);
        hb.has3d.push(o.joints3d.is_some() as u8 as f32);
        hb.joints3d.extend(o.joints3d.unwrap_or_else(|| vec![0.0; 63]));
        hb.has_mask.push(o.mask.is_some() as u8 as f32);
        if any_mask {
            hb.masks.extend(o.mask.unwrap_or_else(|| vec![0.0; ss]));
        }
        hb.has_params.push(o.params.is_some() as u8 as f32);
        hb.params.extend(o.params.unwrap_or_else(|| vec![0.0; np]));
    }
    Ok(hb)
}

/// Batches built on a background thread, one ahead of the consumer.
pub struct Loader {
    rx: Receiver<(u64, Result<HostBatch, crate::Error>)>,
}

impl Loader {
    /// Starts at `step` and goes on until dropped.
    pub fn start(set: Arc<Source>, cfg: TrainConfig, step: u64) -> Loader {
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
    pub fn next(&self) -> Result<(u64, HostBatch), crate::Error> {
        let (s, b) = self.rx.recv().map_err(|_| crate::Error::LoaderStopped)?;
        Ok((s, b?))
    }
}
