//! MediaPipe Hands' pipeline on one image, as its graphs configure it: the palm detector
//! on the letterboxed image (192 px, values in [0, 1]), SSD anchor decoding, weighted
//! non-max suppression, the rotated square region around each palm (rotation from the wrist
//! to the middle finger's base, scaled 2.6x and shifted up half a box), the landmark model
//! on the upright 224 px warp of that region, and the landmarks mapped back to pixels.

use crate::interp::{Model, Value};
use crate::pack_cache::PackCache;
use crate::tflite::Graph;
use image::RgbImage;
use rayon::prelude::*;

/// Settings of the pipeline (MediaPipe's defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// At most this many hands.
    pub max_hands: usize,
    /// Palm score threshold.
    pub palm_score: f32,
    /// IoU above which palms are merged.
    pub nms_iou: f32,
    /// Hand presence threshold (the landmark model's own score).
    pub presence: f32,
    /// Extra passes of the palm detector over overlapping square tiles, for hands too
    /// small to find in the whole image: level 1 tiles the image with squares of its short
    /// side, level 2 adds squares of half that, and so on (0: MediaPipe's single pass).
    pub tile_levels: usize,
    /// The least score of a near-miss: a palm the single pass saw but scored under
    /// `palm_score`, which [`Detector::detect_searching`] looks at again, zoomed in.
    pub near_miss: f32,
    /// The most near-misses looked at again.
    pub zoom_tiles: usize,
    /// A zoomed tile's side over the near-miss's box side: the palm then fills a quarter of
    /// the palm model's input, inside the range its anchors were trained on.
    pub zoom: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options { max_hands: 2, palm_score: 0.5, nms_iou: 0.3, presence: 0.5, tile_levels: 0, near_miss: 0.01, zoom_tiles: 8, zoom: 4.0 }
    }
}

/// A palm: box and 7 keypoints in image pixels, and its score.
#[derive(Clone, Debug, PartialEq)]
pub struct Palm {
    /// `[xmin, ymin, xmax, ymax]`, pixels.
    pub bbox: [f64; 4],
    /// 7 palm keypoints (0 wrist, 2 middle finger base), pixels.
    pub keypoints: [[f64; 2]; 7],
    /// Sigmoid score.
    pub score: f32,
}

/// A rotated rectangle in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Centre x.
    pub cx: f64,
    /// Centre y.
    pub cy: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
    /// Rotation (radians; the crop's x axis is `(cos r, sin r)` in the image).
    pub rotation: f64,
}

impl Region {
    /// Whether the image point `(x, y)` lies in the region scaled by `scale` about its
    /// centre.
    pub fn contains(&self, x: f64, y: f64, scale: f64) -> bool {
        let (dx, dy) = (x - self.cx, y - self.cy);
        let (c, s) = (self.rotation.cos(), self.rotation.sin());
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        u.abs() <= self.w * scale / 2.0 && v.abs() <= self.h * scale / 2.0
    }

    /// The image point of a point `(u, v)` of the region's unit square.
    pub fn to_image(&self, u: f64, v: f64) -> [f64; 2] {
        let (c, s) = (self.rotation.cos(), self.rotation.sin());
        let (x, y) = ((u - 0.5) * self.w, (v - 0.5) * self.h);
        [self.cx + c * x - s * y, self.cy + s * x + c * y]
    }
}

/// One detected hand.
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    /// 21 landmarks in OpenPose order, image pixels.
    pub keypoints: [[f64; 2]; 21],
    /// Their relative depth (the model's z, in crop pixels scaled to the image).
    pub depth: [f64; 21],
    /// The landmark model's world landmarks (its fourth output): the 21 keypoints in
    /// metres about the hand's centre, turned from the region's axes into the image's
    /// (x right, y down, z away from the camera), as MediaPipe's world landmarks are.
    pub world: [[f64; 3]; 21],
    /// The landmark model's hand presence score.
    pub presence: f32,
    /// The palm detector's score.
    pub palm_score: f32,
    /// Whether it is a left hand (for an unmirrored photo).
    pub is_left: bool,
    /// The handedness score behind `is_left` (above 0.5: a right hand).
    pub handedness: f32,
    /// The region the landmarks were read in.
    pub region: Region,
}

/// What the landmark model says of a hand beyond its 2D keypoints, as it says it: the
/// record `detect`'s JSON, `hands.json` and `frames.jsonl` carry (`detector`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evidence {
    /// The handedness score (above 0.5: a right hand, as the photo shows it).
    pub handedness: f32,
    /// Each keypoint's relative depth (the model's z scaled to the image's pixels; smaller
    /// is nearer the camera, the wrist near 0).
    pub depth: Vec<f64>,
    /// The world landmarks: metres about the hand's centre, the image's axes (x right,
    /// y down, z away from the camera).
    pub world: Vec<[f64; 3]>,
}

impl Hand {
    /// The landmark model's evidence on the hand.
    pub fn evidence(&self) -> Evidence {
        Evidence { handedness: self.handedness, depth: self.depth.to_vec(), world: self.world.to_vec() }
    }
}

/// The landmark model's raw outputs: 63 landmark values (224 px crop coordinates), the
/// presence and handedness scores, and 63 world landmark values (metres, the crop's axes).
pub type LandmarkOutputs = (Vec<f32>, f32, f32, Vec<f32>);

/// SSD anchors of the palm model: 24x24x2 at stride 8 and 12x12x6 at stride 16 (2016),
/// centres in [0, 1], unit size.
pub fn anchors() -> Vec<[f32; 2]> {
    let mut out = vec![];
    for (stride, per) in [(8usize, 2usize), (16, 6)] {
        let n = 192usize.div_ceil(stride);
        for y in 0..n {
            for x in 0..n {
                for _ in 0..per {
                    out.push([(x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32]);
                }
            }
        }
    }
    out
}

/// A byte's value in [0, 1], as `b as f32 / 255.0` gives it.
static UNIT: std::sync::LazyLock<[f32; 256]> = std::sync::LazyLock::new(|| std::array::from_fn(|b| b as f32 / 255.0));

/// Bilinear sample of `img` at continuous pixel position (pixel centres at +0.5), zero
/// outside; values in [0, 1]. `unit` maps a byte to its value.
#[inline(always)]
fn sample(img: &RgbImage, unit: &[f32; 256], x: f64, y: f64, out: &mut [f32]) {
    let (px, py) = (x - 0.5, y - 0.5);
    let (w, h) = (img.width() as f64, img.height() as f64);
    // All four taps inside: floor(px) + 1 < w is px < w - 1 for a whole w, and the floor of
    // a non-negative value is its truncation.
    if px >= 0.0 && py >= 0.0 && px < w - 1.0 && py < h - 1.0 {
        // Under `w - 1`, so inside `i32`, whose conversion costs less than `usize`'s.
        let (xi, yi) = (px as i32 as usize, py as i32 as usize);
        let (fx, fy) = ((px - xi as f64) as f32, (py - yi as f64) as f32);
        let stride = 3 * img.width() as usize;
        let at = yi * stride + 3 * xi;
        let raw = img.as_raw();
        let (top, bottom) = (&raw[at..at + 6], &raw[at + stride..at + stride + 6]);
        for k in 0..3 {
            let (a, b, c, d) = (unit[top[k] as usize], unit[top[k + 3] as usize], unit[bottom[k] as usize], unit[bottom[k + 3] as usize]);
            out[k] = (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy;
        }
    } else {
        sample_at_border(img, unit, px, py, out);
    }
}

/// [`sample`] where a tap falls on or past the image's edge.
#[cold]
#[inline(never)]
fn sample_at_border(img: &RgbImage, unit: &[f32; 256], px: f64, py: f64, out: &mut [f32]) {
    let (w, h) = (img.width() as f64, img.height() as f64);
    // Every tap black (both columns or both rows of them beyond the replicated border): the
    // sum below would be 0 (a letterbox's bars).
    if px < -2.0 || py < -2.0 || px >= w + 1.0 || py >= h + 1.0 {
        out.fill(0.0);
        return;
    }
    let (x0, y0) = (px.floor(), py.floor());
    let (fx, fy) = ((px - x0) as f32, (py - y0) as f32);
    let get = |xx: f64, yy: f64| -> [f32; 3] {
        // Clamp to the border (replicate), as MediaPipe's image-to-tensor does inside the
        // image; points outside the image are black.
        if xx < -1.0 || yy < -1.0 || xx > w || yy > h {
            return [0.0; 3];
        }
        let p = img.get_pixel(xx.clamp(0.0, w - 1.0) as u32, yy.clamp(0.0, h - 1.0) as u32).0;
        [unit[p[0] as usize], unit[p[1] as usize], unit[p[2] as usize]]
    };
    let (a, b, c, d) = (get(x0, y0), get(x0 + 1.0, y0), get(x0, y0 + 1.0), get(x0 + 1.0, y0 + 1.0));
    for k in 0..3 {
        out[k] = (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy;
    }
}

/// The `size` x `size` input (NHWC, [0, 1]) of a region of `img`.
pub fn warp(img: &RgbImage, r: &Region, size: usize) -> Value {
    // From this thread's buffer pool: a new allocation costs its page faults at every pass
    // (0.4-0.6 ms for a model input here). Every value is written below.
    let mut data = crate::interp::scratch(size * size * 3);
    // `Region::to_image`'s arithmetic, its per-column and per-row terms computed once: the
    // same operations in the same order, so the same values, without two divisions and
    // four products at every pixel.
    let (c, s) = (r.rotation.cos(), r.rotation.sin());
    let unit_of = |i: usize| (i as f64 + 0.5) / size as f64 - 0.5;
    let cols: Vec<(f64, f64)> = (0..size).map(|i| unit_of(i) * r.w).map(|x| (c * x, s * x)).collect();
    let unit = &*UNIT;
    // Rows side by side: the sampling is a photo's one serial step before each model.
    data.par_chunks_mut(3 * size.max(1)).enumerate().for_each(|(j, row)| {
        let y = unit_of(j) * r.h;
        let (sy, cy) = (s * y, c * y);
        for (px, &(cx, sx)) in row.chunks_exact_mut(3).zip(&cols) {
            sample(img, unit, r.cx + cx - sy, r.cy + sx + cy, px);
        }
    });
    Value { data, shape: vec![1, size, size, 3] }
}

/// The palm model's outputs, told apart by their last dimension: the regressors (18 per
/// anchor) and the scores.
fn palm_outputs(out: Vec<Value>) -> Result<(Vec<f32>, Vec<f32>), crate::Error> {
    let (mut reg, mut sc) = (None, None);
    for v in out {
        match v.shape.last() {
            Some(18) => reg = Some(v.data),
            Some(1) => sc = Some(v.data),
            _ => {}
        }
    }
    let missing = |output: &str| crate::Error::MissingOutput(output.to_string()).in_model("palm");
    Ok((reg.ok_or_else(|| missing("18-value regressor output"))?, sc.ok_or_else(|| missing("score output"))?))
}

/// The letterbox region: the image's long side fits `size`, centred.
pub fn letterbox(img: &RgbImage) -> Region {
    let (w, h) = (img.width() as f64, img.height() as f64);
    let side = w.max(h);
    Region { cx: w / 2.0, cy: h / 2.0, w: side, h: side, rotation: 0.0 }
}

/// The tight box of a hand's keypoints, `[u0, v0, u1, v1]`.
pub fn keypoint_box(h: &Hand) -> [f64; 4] {
    wildhand_model::keypoints::tight_box(h.keypoints.iter())
}

/// Whether two detections are one hand: their keypoint boxes overlap by more than half
/// (intersection over union).
pub fn same_hand(a: &Hand, b: &Hand) -> bool {
    iou(&keypoint_box(a), &keypoint_box(b)) > 0.5
}

fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Decodes the palm model's outputs (`regressors [2016 x 18]`, `scores [2016]`) into palms
/// in the letterbox's unit square, then merges overlapping ones by score-weighted averaging.
pub fn decode_palms(regressors: &[f32], scores: &[f32], opt: &Options) -> Vec<Palm> {
    let mut cands: Vec<Palm> = vec![];
    decode_candidates(regressors, scores, opt, &mut cands);
    weighted_nms(cands, opt.nms_iou as f64, usize::MAX)
}

/// Every anchor's palm with a score of at least `opt.palm_score` (the letterbox's unit
/// square).
fn decode_candidates(regressors: &[f32], scores: &[f32], opt: &Options, cands: &mut Vec<Palm>) {
    decode_above(regressors, scores, opt.palm_score, cands)
}

/// Every anchor's palm with a score of at least `threshold`.
fn decode_above(regressors: &[f32], scores: &[f32], threshold: f32, cands: &mut Vec<Palm>) {
    let anchors = anchors();
    for (i, a) in anchors.iter().enumerate() {
        let (Some(r), Some(&raw)) = (regressors.get(i * 18..i * 18 + 18), scores.get(i)) else { break };
        let score = 1.0 / (1.0 + (-raw.clamp(-100.0, 100.0)).exp());
        if score < threshold {
            continue;
        }
        let (cx, cy) = (r[0] as f64 / 192.0 + a[0] as f64, r[1] as f64 / 192.0 + a[1] as f64);
        let (w, h) = (r[2] as f64 / 192.0, r[3] as f64 / 192.0);
        let mut kp = [[0.0; 2]; 7];
        for (k, p) in kp.iter_mut().enumerate() {
            *p = [r[4 + 2 * k] as f64 / 192.0 + a[0] as f64, r[5 + 2 * k] as f64 / 192.0 + a[1] as f64];
        }
        cands.push(Palm { bbox: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0], keypoints: kp, score });
    }
}

/// MediaPipe's weighted non-max suppression: the best palm absorbs every other whose IoU
/// with it exceeds `threshold`, its box and keypoints becoming their score-weighted mean.
pub fn weighted_nms(mut cands: Vec<Palm>, threshold: f64, max: usize) -> Vec<Palm> {
    cands.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = vec![];
    while let Some(top) = cands.first().cloned() {
        let (group, rest): (Vec<Palm>, Vec<Palm>) = cands.into_iter().partition(|c| iou(&top.bbox, &c.bbox) > threshold);
        cands = rest;
        let total: f64 = group.iter().map(|c| c.score as f64).sum();
        let mut merged = Palm { bbox: [0.0; 4], keypoints: [[0.0; 2]; 7], score: top.score };
        for c in &group {
            let w = c.score as f64 / total;
            for k in 0..4 {
                merged.bbox[k] += w * c.bbox[k];
            }
            for k in 0..7 {
                merged.keypoints[k][0] += w * c.keypoints[k][0];
                merged.keypoints[k][1] += w * c.keypoints[k][1];
            }
        }
        out.push(merged);
        if out.len() >= max {
            break;
        }
    }
    out
}

/// The smallest tile the palm search looks at (pixels).
pub const MIN_TILE: f64 = 64.0;

/// The most tiles of one level the palm search looks at.
pub const MAX_TILES: usize = 64;

/// The square regions the palm detector looks at: the letterbox of the whole image, then
/// for each tile level overlapping squares (half a side apart) covering the image.
pub fn palm_regions(w: u32, h: u32, levels: usize) -> Vec<Region> {
    let (wf, hf) = (w as f64, h as f64);
    let mut out = vec![Region { cx: wf / 2.0, cy: hf / 2.0, w: wf.max(hf), h: wf.max(hf), rotation: 0.0 }];
    for l in 1..=levels {
        let side = wf.min(hf) / (1u64 << (l - 1)) as f64;
        // A tile smaller than a hand can be is not searched, nor a strip of more tiles than
        // a photo has room for hands: a 60000 x 2 image would otherwise ask for 60000.
        let count = ((wf / side).ceil() * (hf / side).ceil()) as usize;
        if side < MIN_TILE || count > MAX_TILES {
            break;
        }
        let steps = |len: f64| -> usize { (((len - side) / (side / 2.0)).ceil().max(0.0)) as usize + 1 };
        let (nx, ny) = (steps(wf), steps(hf));
        for j in 0..ny {
            for i in 0..nx {
                let x0 = if nx > 1 { (wf - side) * i as f64 / (nx - 1) as f64 } else { (wf - side) / 2.0 };
                let y0 = if ny > 1 { (hf - side) * j as f64 / (ny - 1) as f64 } else { (hf - side) / 2.0 };
                out.push(Region { cx: x0 + side / 2.0, cy: y0 + side / 2.0, w: side, h: side, rotation: 0.0 });
            }
        }
    }
    out
}

/// Square regions zoomed in on near-misses, best first, at most `max`: each centred on the
/// near-miss's box, `zoom` times its side (at least the palm model's 192 px input, so a
/// tile is never enlarged). A near-miss inside a region in `looked` (where the landmark
/// model has already looked, at its own resolution) or in the central half of an earlier
/// tile is passed over.
pub fn zoom_regions(near: &[Palm], looked: &[Region], zoom: f64, max: usize) -> Vec<Region> {
    let mut out: Vec<Region> = vec![];
    for p in near {
        if out.len() >= max {
            break;
        }
        let (cx, cy) = ((p.bbox[0] + p.bbox[2]) / 2.0, (p.bbox[1] + p.bbox[3]) / 2.0);
        if looked.iter().any(|r| r.contains(cx, cy, 1.0)) || out.iter().any(|r| r.contains(cx, cy, 0.5)) {
            continue;
        }
        let side = ((p.bbox[2] - p.bbox[0]).max(p.bbox[3] - p.bbox[1]) * zoom).max(192.0);
        if side.is_finite() && cx.is_finite() && cy.is_finite() {
            out.push(Region { cx, cy, w: side, h: side, rotation: 0.0 });
        }
    }
    out
}

/// The hand region of a palm (in image pixels): rotation from keypoint 0 to keypoint 2
/// made upright, the box squared on its long side, scaled 2.6x and shifted by -0.5 of its
/// height along the hand's axis.
pub fn hand_region(p: &Palm) -> Region {
    let (x0, y0) = (p.keypoints[0][0], p.keypoints[0][1]);
    let (x1, y1) = (p.keypoints[2][0], p.keypoints[2][1]);
    let r = std::f64::consts::FRAC_PI_2 - (-(y1 - y0)).atan2(x1 - x0);
    let rotation = r - 2.0 * std::f64::consts::PI * ((r + std::f64::consts::PI) / (2.0 * std::f64::consts::PI)).floor();
    let (w, h) = (p.bbox[2] - p.bbox[0], p.bbox[3] - p.bbox[1]);
    let (mut cx, mut cy) = ((p.bbox[0] + p.bbox[2]) / 2.0, (p.bbox[1] + p.bbox[3]) / 2.0);
    let shift_y = -0.5;
    cx += -h * shift_y * rotation.sin();
    cy += h * shift_y * rotation.cos();
    let side = w.max(h) * 2.6;
    Region { cx, cy, w: side, h: side, rotation }
}

/// The two models. A clone shares them (it is cheap): give each caller its own
/// [`Options`] (a request's `max_hands`) over one set of models.
#[derive(Clone)]
pub struct Detector {
    palm: std::sync::Arc<Model>,
    landmark: std::sync::Arc<Model>,
    /// Settings.
    pub options: Options,
}

impl Detector {
    /// From the models' bytes.
    pub fn from_bytes(palm: &[u8], landmark: &[u8]) -> Result<Detector, crate::Error> {
        Detector::plan(|| Graph::parse(palm).map(|g| (g, None)), || Graph::parse(landmark).map(|g| (g, None)))
    }

    /// From the models' bytes, held and read in place while the models are planned (their
    /// fp16 weights are packed from them, not from a copy).
    pub fn from_shared(palm: bytes::Bytes, landmark: bytes::Bytes) -> Result<Detector, crate::Error> {
        Detector::plan(move || Graph::parse_shared(palm).map(|g| (g, None)), move || Graph::parse_shared(landmark).map(|g| (g, None)))
    }

    /// Plans the two models side by side, each with its packed weights from its cache
    /// where that holds them (else packed, and the cache written; one that cannot be
    /// written is passed over: the next process packs again).
    pub(crate) fn plan(
        palm: impl FnOnce() -> Result<(Graph, Option<PackCache>), crate::Error> + Send,
        landmark: impl FnOnce() -> Result<(Graph, Option<PackCache>), crate::Error> + Send,
    ) -> Result<Detector, crate::Error> {
        let shape_ok = |g: &Graph, s: usize| g.inputs.len() == 1 && g.tensors[g.inputs[0]].shape == [1, s, s, 3];
        let check = |g: Result<(Graph, Option<PackCache>), crate::Error>, what: &'static str, side: usize, outputs: usize| -> Result<Model, crate::Error> {
            let (g, cache) = g.map_err(|e| e.in_model(what))?;
            if !shape_ok(&g, side) || g.outputs.len() != outputs {
                return Err(crate::Error::Interface { side, outputs }.in_model(what));
            }
            let cached = cache.as_ref().map(PackCache::read).unwrap_or_default();
            let (model, reused) = Model::with_packs(g, cached).map_err(|e| e.in_model(what))?;
            let packs = model.packs();
            if let Some(c) = &cache
                && reused < packs.len()
            {
                let _ = c.write(&packs);
            }
            Ok(model)
        };
        // The two models are read and planned side by side.
        let (palm, landmark) = rayon::join(|| check(palm(), "palm", 192, 2), || check(landmark(), "landmark", 224, 4));
        Ok(Detector { palm: std::sync::Arc::new(palm?), landmark: std::sync::Arc::new(landmark?), options: Options::default() })
    }

    /// The palm model's raw outputs (regressors, scores) for an input.
    pub fn run_palm(&self, input: &Value) -> Result<(Vec<f32>, Vec<f32>), crate::Error> {
        palm_outputs(self.palm.run(std::slice::from_ref(input))?)
    }

    /// The landmark model's raw outputs for an input: 63 landmark values (224 px crop
    /// coordinates), presence, handedness, and 63 world landmark values (metres, the
    /// crop's axes).
    pub fn run_landmark(&self, input: &Value) -> Result<LandmarkOutputs, crate::Error> {
        self.landmark_outputs(self.landmark.run(std::slice::from_ref(input))?)
    }

    /// The landmark model's outputs by name.
    fn landmark_outputs(&self, out: Vec<Value>) -> Result<LandmarkOutputs, crate::Error> {
        let name = |n: &str| -> Result<Vec<f32>, crate::Error> {
            let i = self.landmark.graph().output_named(n).ok_or_else(|| crate::Error::MissingOutput(format!("output {n:?}")).in_model("landmark"))?;
            let k = self.landmark.graph().outputs.iter().position(|&o| o == i).unwrap_or(0);
            Ok(out[k].data.clone())
        };
        let lm = name("Identity")?;
        let presence = *name("Identity_1")?.first().ok_or(crate::Error::EmptyOutput("presence"))?;
        let handed = *name("Identity_2")?.first().ok_or(crate::Error::EmptyOutput("handedness"))?;
        let world = name("Identity_3")?;
        if lm.len() != 63 || world.len() != 63 {
            return Err(crate::Error::LandmarkCount { landmarks: lm.len(), world: world.len() }.in_model("landmark"));
        }
        Ok((lm, presence, handed, world))
    }

    /// Palms in image pixels (the whole image, then the tiles of `options.tile_levels`),
    /// merged across regions.
    pub fn palms(&self, img: &RgbImage) -> Result<Vec<Palm>, crate::Error> {
        self.palms_with(img, self.options.tile_levels)
    }

    /// Palms from the whole image and `levels` tile levels.
    pub fn palms_with(&self, img: &RgbImage, levels: usize) -> Result<Vec<Palm>, crate::Error> {
        self.palms_in(img, &palm_regions(img.width(), img.height(), levels))
    }

    /// Palms scoring at least `options.palm_score` in each of `regions`, in image pixels,
    /// merged across them.
    pub fn palms_in(&self, img: &RgbImage, regions: &[Region]) -> Result<Vec<Palm>, crate::Error> {
        let mut cands = vec![];
        for region in regions {
            cands.extend(self.candidates(img, region, self.options.palm_score)?);
        }
        Ok(weighted_nms(cands, self.options.nms_iou as f64, usize::MAX))
    }

    /// The palm model's candidates in one region scoring at least `threshold`, in image
    /// pixels, unmerged.
    fn candidates(&self, img: &RgbImage, region: &Region, threshold: f32) -> Result<Vec<Palm>, crate::Error> {
        // The sampled input is the model's to keep: its buffer goes back to this thread's
        // pool after the first layer, with no copy.
        let (reg, sc) = palm_outputs(self.palm.run_owned(vec![warp(img, region, 192)])?)?;
        let mut local = vec![];
        decode_above(&reg, &sc, threshold, &mut local);
        let to = |u: f64, v: f64| region.to_image(u, v);
        Ok(local
            .into_iter()
            .map(|p| {
                let (a, b) = (to(p.bbox[0], p.bbox[1]), to(p.bbox[2], p.bbox[3]));
                Palm { bbox: [a[0], a[1], b[0], b[1]], keypoints: p.keypoints.map(|k| to(k[0], k[1])), score: p.score }
            })
            .collect())
    }

    /// MediaPipe's single pass over the whole image: its palms, and its near-misses (merged
    /// candidates scoring from `options.near_miss` to under `options.palm_score`), best
    /// first.
    pub fn first_pass(&self, img: &RgbImage) -> Result<(Vec<Palm>, Vec<Palm>), crate::Error> {
        let all = self.candidates(img, &letterbox(img), self.options.near_miss.min(self.options.palm_score))?;
        let (found, near): (Vec<Palm>, Vec<Palm>) = all.into_iter().partition(|p| p.score >= self.options.palm_score);
        let iou_max = self.options.nms_iou as f64;
        let found = weighted_nms(found, iou_max, usize::MAX);
        let near = weighted_nms(near, iou_max, usize::MAX).into_iter().filter(|n| found.iter().all(|f| iou(&f.bbox, &n.bbox) <= iou_max)).collect();
        Ok((found, near))
    }

    /// The hand in a region.
    pub fn landmarks(&self, img: &RgbImage, region: &Region, palm_score: f32) -> Result<Hand, crate::Error> {
        let (lm, presence, handed, wl) = self.landmark_outputs(self.landmark.run_owned(vec![warp(img, region, 224)])?)?;
        let mut keypoints = [[0.0; 2]; 21];
        let mut depth = [0.0; 21];
        let mut world = [[0.0; 3]; 21];
        let (c, s) = (region.rotation.cos(), region.rotation.sin());
        for k in 0..21 {
            keypoints[k] = region.to_image(lm[3 * k] as f64 / 224.0, lm[3 * k + 1] as f64 / 224.0);
            depth[k] = lm[3 * k + 2] as f64 / 224.0 * region.w;
            let (x, y) = (wl[3 * k] as f64, wl[3 * k + 1] as f64);
            world[k] = [c * x - s * y, s * x + c * y, wl[3 * k + 2] as f64];
        }
        // The handedness output scores a right hand as the photo shows it: both annotated
        // right hands of the reference photos score 0.67 and 0.87. (MediaPipe's labels
        // assume a mirrored selfie image and swap the names.)
        Ok(Hand { keypoints, depth, world, presence, palm_score, is_left: handed < 0.5, handedness: handed, region: *region })
    }

    /// MediaPipe's single pass first. While it finds fewer than `options.max_hands` hands
    /// and `max_levels` is not 0, the palm model looks again, zoomed in, at the single
    /// pass's near-misses: a hand too small for the letterbox to show the model (a palm
    /// under about a tenth of the image's long side) scores low there but in the right
    /// place. Only while that finds no hand either, grid tiles up to `max_levels` levels.
    ///
    /// The search runs on one of rayon's workers (handed to the pool when called from
    /// outside it), so that its model passes fork from a worker and its buffers come back to
    /// that worker's pool: see [`crate::interp::Model::run`].
    pub fn detect_searching(&self, img: &RgbImage, max_levels: usize) -> Result<Vec<Hand>, crate::Error> {
        crate::interp::on_pool(|| self.search(img, max_levels))
    }

    fn search(&self, img: &RgbImage, max_levels: usize) -> Result<Vec<Hand>, crate::Error> {
        let (found, near) = self.first_pass(img)?;
        let mut hands = self.hands_from(img, &found, vec![])?;
        if max_levels == 0 || hands.len() >= self.options.max_hands {
            return Ok(hands);
        }
        // Best near-misses first, until the hands are all found. While several hands are
        // wanted, as many tiles at once as there are threads: two palm passes side by side
        // take less than two passes one after the other, each split across both cores. While
        // one is wanted, one tile at a time, split across the cores: the best near-miss's
        // tile is the likeliest to hold it, and one pass split ends sooner than two side by
        // side (image_0, one hand: the whole process 0.91x).
        let looked: Vec<Region> = found.iter().map(hand_region).collect();
        let tiles = zoom_regions(&near, &looked, self.options.zoom, self.options.zoom_tiles);
        let mut rest = &tiles[..];
        while !rest.is_empty() {
            let at_once = if self.options.max_hands - hands.len() == 1 { 1 } else { rayon::current_num_threads().max(1) };
            let (chunk, after) = rest.split_at(at_once.min(rest.len()));
            rest = after;
            let cands: Vec<Vec<Palm>> = chunk.par_iter().map(|r| self.candidates(img, r, self.options.palm_score)).collect::<Result<_, _>>()?;
            let palms = weighted_nms(cands.concat(), self.options.nms_iou as f64, usize::MAX);
            hands = self.hands_from(img, &palms, hands)?;
            if hands.len() >= self.options.max_hands {
                return Ok(hands);
            }
        }
        if !hands.is_empty() {
            return Ok(hands);
        }
        for level in 1..=max_levels {
            let hands = self.detect_at(img, level)?;
            if !hands.is_empty() {
                return Ok(hands);
            }
        }
        Ok(vec![])
    }

    /// `out` and the hands of `palms` (most confident first) that are present and not
    /// already in it, up to `options.max_hands`. The landmark model runs on as many palms
    /// at once as there are threads and hands still wanted: two passes on two cores take what
    /// one takes, where one pass gains less from splitting its rows; but while one hand is
    /// wanted, one pass split over both cores ends sooner, and the next palm runs only when
    /// that one is not a new hand.
    fn hands_from(&self, img: &RgbImage, palms: &[Palm], mut out: Vec<Hand>) -> Result<Vec<Hand>, crate::Error> {
        let mut next = 0;
        while out.len() < self.options.max_hands && next < palms.len() {
            let at_once = rayon::current_num_threads().max(1).min(self.options.max_hands - out.len());
            let chunk = &palms[next..(next + at_once).min(palms.len())];
            next += chunk.len();
            let hands: Vec<Hand> = chunk.par_iter().map(|p| self.landmarks(img, &hand_region(p), p.score)).collect::<Result<_, _>>()?;
            for h in hands {
                // Two palms of one hand (a palm and its finger tips, or two tiles) give the
                // same keypoints: keep the more confident palm's.
                if h.presence >= self.options.presence && !out.iter().any(|o: &Hand| same_hand(o, &h)) {
                    out.push(h);
                    if out.len() >= self.options.max_hands {
                        return Ok(out);
                    }
                }
            }
        }
        Ok(out)
    }

    /// Every hand in the image (up to `options.max_hands`), most confident palm first.
    pub fn detect(&self, img: &RgbImage) -> Result<Vec<Hand>, crate::Error> {
        crate::interp::on_pool(|| self.detect_at(img, self.options.tile_levels))
    }

    fn detect_at(&self, img: &RgbImage, levels: usize) -> Result<Vec<Hand>, crate::Error> {
        let palms = self.palms_with(img, levels)?;
        self.hands_from(img, &palms, vec![])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn palm(cx: f64, cy: f64, side: f64, score: f32) -> Palm {
        Palm { bbox: [cx - side / 2.0, cy - side / 2.0, cx + side / 2.0, cy + side / 2.0], keypoints: [[cx, cy]; 7], score }
    }

    #[test]
    fn a_turned_region_contains_what_its_square_covers() {
        let r = Region { cx: 100.0, cy: 50.0, w: 40.0, h: 20.0, rotation: std::f64::consts::FRAC_PI_2 };
        // Turned a quarter: the 40 px side runs along y.
        assert!(r.contains(100.0, 69.0, 1.0) && !r.contains(119.0, 50.0, 1.0) && r.contains(109.0, 50.0, 1.0));
        assert!(!r.contains(100.0, 69.0, 0.5) && r.contains(100.0, 59.0, 0.5));
    }

    #[test]
    fn warp_samples_bilinearly_replicating_the_border_and_black_outside() {
        // A small photo of distinct values, and a turned region that reaches past its
        // edges: every output pixel against bilinear interpolation written out here, with
        // pixel centres at +0.5, the border replicated up to a pixel out, black beyond. Then
        // a region far larger than the photo, most of whose pixels have every tap black.
        let (w, h) = (7u32, 5u32);
        let img = RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 30 + y) as u8, (y * 40 + x) as u8, ((x + y) * 17) as u8]));
        let texel = |x: f64, y: f64, k: usize| -> f64 {
            if x < -1.0 || y < -1.0 || x > w as f64 || y > h as f64 {
                return 0.0;
            }
            let (xi, yi) = (x.clamp(0.0, w as f64 - 1.0) as u32, y.clamp(0.0, h as f64 - 1.0) as u32);
            img.get_pixel(xi, yi).0[k] as f64 / 255.0
        };
        for (r, size) in [(Region { cx: 3.0, cy: 2.5, w: 9.0, h: 7.0, rotation: 0.4 }, 11), (Region { cx: 3.5, cy: 2.5, w: 30.0, h: 30.0, rotation: -0.2 }, 23)] {
            // The output comes from this thread's buffer pool: one of NaNs waits there, so
            // that a value the sampling skipped shows.
            crate::interp::give_back(vec![f32::NAN; size * size * 3]);
            let got = warp(&img, &r, size);
            let (c, s) = (r.rotation.cos(), r.rotation.sin());
            let (mut inside, mut black) = (0, 0);
            for j in 0..size {
                for i in 0..size {
                    let (u, v) = ((i as f64 + 0.5) / size as f64 - 0.5, (j as f64 + 0.5) / size as f64 - 0.5);
                    let (x, y) = (r.cx + c * u * r.w - s * v * r.h - 0.5, r.cy + s * u * r.w + c * v * r.h - 0.5);
                    let (x0, y0) = (x.floor(), y.floor());
                    let (fx, fy) = (x - x0, y - y0);
                    if x0 >= 0.0 && y0 >= 0.0 && x0 + 1.0 < w as f64 && y0 + 1.0 < h as f64 {
                        inside += 1;
                    }
                    if [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)].iter().all(|(dx, dy)| (0..3).all(|k| texel(x0 + dx, y0 + dy, k) == 0.0)) && x0 + 1.0 < -1.0 {
                        black += 1;
                    }
                    for k in 0..3 {
                        let top = texel(x0, y0, k) * (1.0 - fx) + texel(x0 + 1.0, y0, k) * fx;
                        let bottom = texel(x0, y0 + 1.0, k) * (1.0 - fx) + texel(x0 + 1.0, y0 + 1.0, k) * fx;
                        let want = top * (1.0 - fy) + bottom * fy;
                        let at = (j * size + i) * 3 + k;
                        assert!((got.data[at] as f64 - want).abs() < 1e-5, "pixel ({i}, {j}) channel {k}: {} against {want}", got.data[at]);
                    }
                }
            }
            // Each of the sampler's paths ran: taps all inside, taps at or past the edge, and
            // (in the large region) taps all beyond it.
            assert!(inside > 10 && inside < size * size - 10, "{inside} of {} inside", size * size);
            assert!(size < 20 || black > 20, "{black} of {} black", size * size);
        }
    }

    #[test]
    fn zoom_tiles_skip_what_was_looked_at_and_what_a_tile_covers() {
        let looked = [Region { cx: 0.0, cy: 0.0, w: 100.0, h: 100.0, rotation: 0.0 }];
        let near = [
            palm(10.0, 10.0, 60.0, 0.4),   // inside a looked-at region
            palm(500.0, 500.0, 60.0, 0.3), // the first tile: 240 px, at least 192
            palm(540.0, 520.0, 60.0, 0.2), // in that tile's central half
            palm(900.0, 100.0, 20.0, 0.1), // a small one: 80 px, raised to 192
            palm(300.0, 900.0, 60.0, 0.05),
        ];
        let t = zoom_regions(&near, &looked, 4.0, 8);
        let centres: Vec<(f64, f64, f64)> = t.iter().map(|r| (r.cx, r.cy, r.w)).collect();
        assert_eq!(centres, vec![(500.0, 500.0, 240.0), (900.0, 100.0, 192.0), (300.0, 900.0, 240.0)]);
        assert_eq!(zoom_regions(&near, &looked, 4.0, 2).len(), 2);
        assert!(zoom_regions(&[palm(f64::NAN, 0.0, 10.0, 0.2)], &[], 4.0, 8).is_empty());
    }
}
