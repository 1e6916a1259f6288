//! Streaming keypoint samples for the 2D-input network: no images, no files, no epochs.
//!
//! A sample draws v = (R, t, s, beta, theta) as the synthetic set does (R uniform over
//! SO(3), beta in `[-shape_range, shape_range]^10`, theta from one of two distributions:
//! the paper's `U[-pose_range, pose_range]^10`, or natural poses from the model's own PCA
//! prior, `N(0, 1)` per coefficient clipped at 3), poses the hand model, frames its
//! keypoints in a 320-px view as the 2.2x crop frames a real hand, corrupts them with a
//! [`KeypointNoise`] model of the detector, mirrors it into a left hand now and then, and
//! then crops exactly as inference does: 2.2x the box of the *observed* keypoints, left
//! hands mirrored back, resized to the network's side. Every number comes from the
//! sample's seed alone.

use crate::K;
use crate::crop::{CropOptions, CropWindow};
use crate::noise::KeypointNoise;
use serde::{Deserialize, Serialize};
use wildhand_model::camera::{frame_in_crop, uniform_rotation};
use wildhand_model::mirror::Mirror;
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_vec, rodrigues};
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace};

/// The side of the view that a hand is first framed in (pixels).
pub const VIEW: f64 = wildhand_model::camera::CROP_SIDE as f64;

/// How samples are drawn (the `[stream]` table of a training configuration).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamOptions {
    /// Half-range of the uniform pose coefficients (the paper's 2).
    pub pose_range: f64,
    /// Share of samples with natural poses from the prior instead.
    pub natural_share: f64,
    /// Half-range of the uniform shape coefficients (the paper's 0.03).
    pub shape_range: f64,
    /// Share of samples made left hands (mirrored, then mirrored back by the crop).
    pub left_share: f64,
    /// The crop's scale over the observed keypoints' tight box (2.2).
    pub crop_scale: f64,
    /// Multiplies every size in the noise model (1 = as measured).
    pub noise_gain: f64,
    /// The detector's noise, as `wildhand bench detector-noise` measured it; a path given
    /// in a TOML file as `noise_file` is read into here.
    pub noise: KeypointNoise,
    /// A noise file to read into `noise` (relative to the configuration file).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_file: Option<String>,
    /// The detector's readings of photo-like renders to mix in (`wildhand synth-readings`'
    /// `labels.jsonl`; relative to the configuration file, which a run's own configuration
    /// records resolved).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub readings_file: Option<String>,
    /// The share of each batch drawn from those readings (0: the stream alone).
    #[serde(skip_serializing_if = "is_zero")]
    pub readings_share: f64,
    /// A reading is turned in the image plane by up to this many degrees either way.
    #[serde(skip_serializing_if = "is_zero")]
    pub readings_turn_deg: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for StreamOptions {
    fn default() -> Self {
        StreamOptions {
            pose_range: 2.0,
            natural_share: 0.5,
            shape_range: 0.03,
            left_share: 0.5,
            crop_scale: wildhand_model::camera::CROP_SCALE,
            noise_gain: 1.0,
            noise: KeypointNoise::default(),
            noise_file: None,
            readings_file: None,
            readings_share: 0.0,
            readings_turn_deg: 0.0,
        }
    }
}

impl StreamOptions {
    /// Checks every number.
    pub fn validate(&self) -> Result<(), crate::Error> {
        const UNIT: (f64, f64, &str) = (0.0, 1.0, "in [0, 1]");
        const TEN: (f64, f64, &str) = (0.0, 10.0, "in [0, 10]");
        for (name, v, (lo, hi, expected)) in [
            ("pose_range", self.pose_range, TEN),
            ("natural_share", self.natural_share, UNIT),
            ("shape_range", self.shape_range, TEN),
            ("left_share", self.left_share, UNIT),
            ("crop_scale", self.crop_scale, (1.0, 10.0, "in [1, 10]")),
            ("noise_gain", self.noise_gain, TEN),
            ("readings_share", self.readings_share, UNIT),
            ("readings_turn_deg", self.readings_turn_deg, (0.0, 180.0, "in [0, 180]")),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(crate::Error::Range { name: format!("stream.{name}"), expected, value: v });
            }
        }
        self.noise.validate().map_err(|e| e.within("stream.noise"))
    }
}

/// One sample, in the crop of `size` pixels that the network sees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StreamSample {
    /// What the detector would report, crop pixels (the network's input).
    pub observed: Vec<[f64; 2]>,
    /// Their confidences (0 = dropped).
    pub confidence: Vec<f64>,
    /// What the landmark model would report as the keypoints' relative depth (crop
    /// pixels, about their mean), where the noise model has a depth part.
    pub depth: Option<Vec<f64>>,
    /// The true keypoints `s Pi(R J) + t`, crop pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// The true `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
    /// Camera rotation R (axis-angle).
    pub rot: [f64; 3],
    /// Translation, crop pixels.
    pub t: [f64; 2],
    /// Scale, crop pixels per metre.
    pub s: f64,
    /// Shape.
    pub betas: Vec<f64>,
    /// PCA pose coefficients.
    pub pose: Vec<f64>,
    /// Whether it was drawn as a left hand (the crop mirrored it back).
    pub is_left: bool,
    /// Whether the pose came from the natural prior.
    pub natural: bool,
}

/// The same sample in the 320-px view before cropping (what a held-out file holds).
#[derive(Clone, Debug, PartialEq)]
pub struct ViewSample {
    /// Observed keypoints, view pixels (mirrored for a left hand).
    pub observed: [[f64; 2]; K],
    /// Confidences.
    pub confidence: [f64; K],
    /// The observed relative depth (view pixels, about their mean), where the noise model
    /// has a depth part.
    pub depth: Option<[f64; K]>,
    /// True keypoints, view pixels (mirrored for a left hand).
    pub joints2d: [[f64; 2]; K],
    /// True `R J` of the right hand that was drawn, metres (x negated for a left hand).
    pub joints3d: [[f64; 3]; K],
    /// The right hand's camera in the unmirrored view.
    pub rot: [f64; 3],
    /// Its translation.
    pub t: [f64; 2],
    /// Its scale.
    pub s: f64,
    /// Shape.
    pub betas: Vec<f64>,
    /// Pose.
    pub pose: Vec<f64>,
    /// A left hand.
    pub is_left: bool,
    /// A natural pose.
    pub natural: bool,
}

/// Draws the sample of `seed` in the 320-px view. `ncomps` pose coefficients are drawn.
pub fn view_sample(model: &HandModel<f64>, opt: &StreamOptions, ncomps: usize, seed: u64) -> Result<ViewSample, wildhand_model::Error> {
    let mut rng = SplitMix64::new(seed);
    let nb = model.num_betas();
    let betas: Vec<f64> = (0..nb).map(|_| rng.range(-opt.shape_range, opt.shape_range)).collect();
    let natural = rng.uniform() < opt.natural_share;
    let pose: Vec<f64> = (0..ncomps).map(|_| if natural { rng.normal().clamp(-3.0, 3.0) } else { rng.range(-opt.pose_range, opt.pose_range) }).collect();
    let rot = uniform_rotation(&mut rng);
    let cfg = PoseConfig { space: PoseSpace::Pca(ncomps), flat_hand_mean: false };
    let kp = model.keypoints(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
    let rm = rodrigues(&rot);
    let mut joints3d = [[0.0; 3]; K];
    for i in 0..K {
        joints3d[i] = mat_vec(&rm, &[kp[3 * i], kp[3 * i + 1], kp[3 * i + 2]]);
    }
    let (s, t) = frame_in_crop(&joints3d, VIEW, &mut rng);
    let mut joints2d = [[0.0; 2]; K];
    for i in 0..K {
        joints2d[i] = [s * joints3d[i][0] + t[0], s * joints3d[i][1] + t[1]];
    }
    let noise = scaled(&opt.noise, opt.noise_gain);
    let (mut observed, confidence) = noise.apply(&joints2d, &mut rng);
    let is_left = rng.uniform() < opt.left_share;
    // The depth's draws come from a generator of their own, so that a noise model without
    // a depth part draws every other number as before.
    let depth = noise.depth.as_ref().map(|d| {
        let truth: [f64; K] = std::array::from_fn(|i| s * joints3d[i][2]);
        d.apply(&truth, wildhand_model::keypoints::box_side(joints2d), &mut SplitMix64::new(seed ^ DEPTH_SEED))
    });
    let m = Mirror(is_left);
    observed.iter_mut().chain(joints2d.iter_mut()).for_each(|p| *p = m.pixel(*p, VIEW));
    joints3d.iter_mut().for_each(|p| *p = m.point3(*p));
    Ok(ViewSample { observed, confidence, depth, joints2d, joints3d, rot, t, s, betas, pose, is_left, natural })
}

/// Mixed into a sample's seed for its depth's draws.
const DEPTH_SEED: u64 = 0xD3E7_0000_0000_0D3E;

/// The noise model with every size of its 2D part multiplied by `gain` (the depth part
/// is as measured: the photos that set the gain have no depth to compare with).
pub fn scaled(n: &KeypointNoise, gain: f64) -> KeypointNoise {
    KeypointNoise { shift: n.shift * gain, scale: n.scale * gain, joint: n.joint.iter().map(|j| j * gain).collect(), outlier: n.outlier * gain, ..n.clone() }
}

/// The crop of `size` pixels that inference takes of observed keypoints: 2.2x their box,
/// a left hand mirrored. `None` with fewer than two confident points.
pub fn crop_of(observed: &[[f64; 2]], confidence: &[f64], is_left: bool, scale: f64, size: u32) -> Option<CropWindow> {
    let vis: Vec<bool> = confidence.iter().map(|&c| c > 0.0).collect();
    CropWindow::around_points(observed, &vis, is_left, &CropOptions { scale, size, mirror_left: true })
}

/// The sample of `seed`, cropped to `size` pixels as the network sees it; `None` in the
/// rare case that fewer than two keypoints survive the drops (the caller draws again).
pub fn sample(model: &HandModel<f64>, opt: &StreamOptions, ncomps: usize, size: u32, seed: u64) -> Result<Option<StreamSample>, wildhand_model::Error> {
    let v = view_sample(model, opt, ncomps, seed)?;
    let Some(w) = crop_of(&v.observed, &v.confidence, v.is_left, opt.crop_scale, size) else {
        return Ok(None);
    };
    // The crop maps view pixels affinely; for a left hand it undoes the view's mirror, so
    // the right hand's camera maps as u -> map(mirror(u)) with slope +k.
    let m = Mirror(v.is_left);
    let t = w.map(m.pixel(v.t, VIEW));
    let joints3d: Vec<[f64; 3]> = v.joints3d.iter().map(|p| m.point3(*p)).collect();
    Ok(Some(StreamSample {
        observed: v.observed.iter().map(|p| w.map(*p)).collect(),
        confidence: v.confidence.to_vec(),
        depth: v.depth.map(|d| d.iter().map(|z| z * w.k).collect()),
        joints2d: v.joints2d.iter().map(|p| w.map(*p)).collect(),
        joints3d,
        rot: v.rot,
        t,
        s: v.s * w.k,
        betas: v.betas,
        pose: v.pose,
        is_left: v.is_left,
        natural: v.natural,
    }))
}

/// A held-out keypoint file's line (`wildhand synth-keypoints`): a `labels.jsonl` line with
/// no image. `joints2d` holds what the predictors see (the noisy keypoints, view pixels),
/// `truth2d` the noise-free ones, `depth` the noisy relative depth where the noise model has
/// one, and `joints3d` the truth in the image's frame (x negated for a left hand, as a
/// mirrored photo shows it); the camera and parameters are the right hand's.
impl From<ViewSample> for crate::labels::LabelLine {
    fn from(v: ViewSample) -> Self {
        crate::labels::LabelLine {
            joints2d: Some(v.observed.to_vec()),
            visible: Some(v.confidence.to_vec()),
            depth: v.depth.map(|d| d.to_vec()),
            truth2d: Some(v.joints2d.to_vec()),
            joints3d: Some(v.joints3d.to_vec()),
            rot: Some(v.rot),
            t: Some(v.t),
            s: Some(v.s),
            betas: Some(v.betas),
            pose: Some(v.pose),
            is_left: v.is_left,
            natural: Some(v.natural),
            ..Default::default()
        }
    }
}

/// A detector's reading of a rendered hand, ready to train on (a line of `wildhand
/// synth-readings`' `labels.jsonl`): what the network reads, in the right model's frame
/// (image pixels), and the truth in the same frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// The keypoints the network reads.
    pub observed: [[f64; 2]; K],
    /// Their confidences.
    pub confidence: [f64; K],
    /// The relative depth it reads (pixels, about the mean).
    pub depth: [f64; K],
    /// The true keypoints, where the network's weak-perspective camera should draw them.
    pub truth2d: [[f64; 2]; K],
    /// The true `R J` (metres), the camera's axes.
    pub joints3d: [[f64; 3]; K],
}

impl Reading {
    /// The reading of a labels line; the error names what it lacks.
    pub fn from_line(l: &crate::labels::LabelLine) -> std::result::Result<Reading, &'static str> {
        fn arr<T: Copy, const N: usize>(v: Option<&Vec<T>>, what: &'static str) -> std::result::Result<[T; N], &'static str> {
            v.and_then(|v| <[T; N]>::try_from(v.as_slice()).ok()).ok_or(what)
        }
        let r = Reading {
            observed: arr(l.joints2d.as_ref(), "no 21 'joints2d'")?,
            confidence: arr(l.visible.as_ref(), "no 21 'visible'")?,
            depth: arr(l.depth.as_ref(), "no 21 'depth'")?,
            truth2d: arr(l.truth2d.as_ref(), "no 21 'truth2d'")?,
            joints3d: arr(l.joints3d.as_ref(), "no 21 'joints3d'")?,
        };
        let finite = r.observed.iter().chain(&r.truth2d).flatten().chain(&r.confidence).chain(&r.depth).chain(r.joints3d.iter().flatten()).all(|x| x.is_finite());
        if !finite {
            return Err("a value that is not finite");
        }
        Ok(r)
    }

    /// Reads a readings file (every line must be a reading, named by line when not; a file
    /// without any is refused, since a run would then quietly train on the stream alone).
    pub fn read_all(path: &std::path::Path) -> crate::Result<Vec<Reading>> {
        let lines = crate::labels::read(path)?;
        if lines.is_empty() {
            return Err(crate::Error::file(path, "no readings"));
        }
        lines.iter().map(|(n, l)| Reading::from_line(l).map_err(|e| crate::Error::line(path, n + 1, e))).collect()
    }

    /// The reading turned by `angle` (radians) in the image plane about its keypoints'
    /// mean, and cropped to `size` pixels as inference crops it (`scale` times the box):
    /// the keypoints, depth and 2D truth in crop pixels, the 3D truth turned about the
    /// camera's axis to match. `None` with fewer than two confident keypoints.
    pub fn sample(&self, angle: f64, scale: f64, size: u32) -> Option<ReadingSample> {
        let n = self.observed.len() as f64;
        let c = self.observed.iter().fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        let (co, si) = (angle.cos(), angle.sin());
        let turn = |p: &[f64; 2]| {
            let (u, v) = (p[0] - c[0], p[1] - c[1]);
            [c[0] + co * u - si * v, c[1] + si * u + co * v]
        };
        let observed: Vec<[f64; 2]> = self.observed.iter().map(turn).collect();
        let w = crop_of(&observed, &self.confidence, false, scale, size)?;
        Some(ReadingSample {
            observed: observed.iter().map(|p| w.map(*p)).collect(),
            confidence: self.confidence.to_vec(),
            depth: self.depth.iter().map(|z| z * w.k).collect(),
            joints2d: self.truth2d.iter().map(|p| w.map(turn(p))).collect(),
            joints3d: self.joints3d.iter().map(|p| [co * p[0] - si * p[1], si * p[0] + co * p[1], p[2]]).collect(),
        })
    }
}

/// A reading as the network trains on it (see [`Reading::sample`]): no parameters, only
/// the truth's keypoints.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadingSample {
    /// What the network reads, crop pixels.
    pub observed: Vec<[f64; 2]>,
    /// Their confidences.
    pub confidence: Vec<f64>,
    /// The relative depth, crop pixels.
    pub depth: Vec<f64>,
    /// The true keypoints, crop pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// The true `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
}
