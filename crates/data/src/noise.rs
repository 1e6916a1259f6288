//! A model of how a 2D keypoint detector's output differs from the truth, in units of the
//! hand's tight keypoint box (the side of the smallest square around the 21 true
//! keypoints), so that it carries over between image sizes and crops.
//!
//! A detection is the truth moved, as a whole, by a shift and a scale about its centroid,
//! then joint by joint by a fixed offset in the hand's own frame (the detector's idea of
//! where a joint sits differs from the hand model's: a bias), and by independent Gaussian
//! noise of a per-joint size; a joint is an outlier now and then (a much wider Gaussian),
//! and a joint is dropped (confidence 0) now and then. The hand's frame has its "up" axis
//! from the true wrist to the true middle-finger base and its "across" axis a quarter turn
//! clockwise from it in the image. `wildhand bench detector-noise` measures the numbers on the detector itself
//! and writes this file; `configs/detector_noise.json` is that measurement.

use crate::{Error, K};
use serde::{Deserialize, Serialize};
use std::path::Path;
use wildhand_model::keypoints::{MIDDLE_MCP, WRIST};
use wildhand_model::rng::SplitMix64;

/// The noise model (the file format of `configs/detector_noise.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeypointNoise {
    /// Standard deviation of the shift of the whole hand, per axis (box units).
    pub shift: f64,
    /// Standard deviation of the relative scale of the whole hand about its centroid.
    pub scale: f64,
    /// Standard deviation of each joint's own error, per axis (box units), OpenPose order.
    pub joint: Vec<f64>,
    /// Each joint's mean offset `[across, up]` in the hand's frame (box units).
    #[serde(default = "zero_bias")]
    pub bias: Vec<[f64; 2]>,
    /// Chance that a joint is an outlier.
    pub outlier_rate: f64,
    /// Standard deviation of an outlier's error, per axis (box units).
    pub outlier: f64,
    /// Chance that a joint is dropped (confidence 0).
    pub drop_rate: f64,
    /// The noise of the landmark model's relative depth, where it was measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<DepthNoise>,
    /// Where the numbers come from: the command that measured them and what it saw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measured: Option<serde_json::Value>,
}

fn zero_bias() -> Vec<[f64; 2]> {
    vec![[0.0; 2]; K]
}

/// The hand's frame of true keypoints: unit `(across, up)` image vectors (see the module).
pub fn hand_frame(truth: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let (w, m) = (truth[WRIST], truth[MIDDLE_MCP]);
    let (dx, dy) = (m[0] - w[0], m[1] - w[1]);
    let n = (dx * dx + dy * dy).sqrt();
    let up = if n > 1e-12 { [dx / n, dy / n] } else { [0.0, -1.0] };
    // A quarter turn clockwise on screen (v points down): (x, y) -> (-y, x).
    ([-up[1], up[0]], up)
}

impl Default for KeypointNoise {
    /// No noise at all.
    fn default() -> Self {
        KeypointNoise { shift: 0.0, scale: 0.0, joint: vec![0.0; K], bias: zero_bias(), outlier_rate: 0.0, outlier: 0.0, drop_rate: 0.0, depth: None, measured: None }
    }
}

impl KeypointNoise {
    /// Checks that every number is finite and in range.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, count) in [("joint", self.joint.len()), ("bias", self.bias.len())] {
            if count != K {
                return Err(Error::Count { name, count, expected: "21" });
            }
        }
        if let Some(b) = self.bias.iter().flatten().find(|b| !(b.is_finite() && b.abs() <= 1.0)) {
            return Err(Error::Range { name: "'bias' values".into(), expected: "finite and within 1 box side", value: *b });
        }
        let sizes = [("shift", self.shift), ("scale", self.scale), ("outlier", self.outlier)];
        for (name, v) in sizes.iter().copied().chain(self.joint.iter().map(|&v| ("joint", v))) {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(Error::Range { name: format!("'{name}'"), expected: "a finite number in [0, 1] (box units)", value: v });
            }
        }
        for (name, v) in [("outlier_rate", self.outlier_rate), ("drop_rate", self.drop_rate)] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(Error::Range { name: format!("'{name}'"), expected: "a probability in [0, 1]", value: v });
            }
        }
        if let Some(d) = &self.depth {
            d.validate().map_err(|e| e.within("'depth'"))?;
        }
        Ok(())
    }

    /// Reads and checks a noise file.
    pub fn read(path: &Path) -> Result<KeypointNoise, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
        let n: KeypointNoise = serde_json::from_str(&text).map_err(|e| Error::file(path, e))?;
        n.validate().map_err(|e| Error::file(path, e))?;
        Ok(n)
    }

    /// Corrupts true keypoints (pixels) as the detector would: returns the observed points
    /// and their confidences (0 for dropped ones). Draws from `rng` alone.
    pub fn apply(&self, truth: &[[f64; 2]; K], rng: &mut SplitMix64) -> ([[f64; 2]; K], [f64; K]) {
        let side = wildhand_model::keypoints::box_side(truth);
        let c = centroid(truth);
        let (across, up) = hand_frame(truth);
        let shift = [self.shift * rng.normal() * side, self.shift * rng.normal() * side];
        let k = 1.0 + self.scale * rng.normal();
        let mut out = [[0.0; 2]; K];
        let mut conf = [1.0; K];
        for i in 0..K {
            let sd = if rng.uniform() < self.outlier_rate { self.outlier } else { self.joint.get(i).copied().unwrap_or(0.0) };
            let b = self.bias.get(i).copied().unwrap_or([0.0; 2]);
            for d in 0..2 {
                let offset = (b[0] * across[d] + b[1] * up[d]) * side;
                out[i][d] = c[d] + k * (truth[i][d] - c[d]) + shift[d] + offset + sd * side * rng.normal();
            }
            if rng.uniform() < self.drop_rate {
                conf[i] = 0.0;
            }
        }
        (out, conf)
    }
}

/// The mean of the points.
pub fn centroid(points: &[[f64; 2]]) -> [f64; 2] {
    let n = points.len().max(1) as f64;
    let s = points.iter().fold([0.0; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
    [s[0] / n, s[1] / n]
}

/// Measures a noise model from pairs of (truth, detection), pixels. Per hand: the shift of
/// the centroid (in the hand's frame) and the least-squares scale about it; their spreads
/// about their medians give `shift` and `scale` (robust standard deviations). What remains,
/// in the hand's frame, with the typical shift and scale left in, gives each joint's bias
/// (the median) and size (1.4826 times the median absolute deviation about the bias), and
/// outliers are the residuals beyond four sizes. Returns `None` for no pairs.
pub fn measure(pairs: &[([[f64; 2]; K], [[f64; 2]; K])], drop_rate: f64) -> Option<KeypointNoise> {
    if pairs.is_empty() {
        return None;
    }
    // Per hand: the scale by least squares (det - cd = k (truth - ct)), unbiased by
    // independent joint noise, and the centroid's shift in the hand's frame.
    struct Hand {
        side: f64,
        ct: [f64; 2],
        cd: [f64; 2],
        k: f64,
        frame: ([f64; 2], [f64; 2]),
    }
    let hands: Vec<Hand> = pairs
        .iter()
        .map(|(truth, det)| {
            let (ct, cd) = (centroid(truth), centroid(det));
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..K {
                for d in 0..2 {
                    num += (det[i][d] - cd[d]) * (truth[i][d] - ct[d]);
                    den += (truth[i][d] - ct[d]).powi(2);
                }
            }
            Hand { side: wildhand_model::keypoints::box_side(truth).max(1e-9), ct, cd, k: num / den.max(1e-18), frame: hand_frame(truth) }
        })
        .collect();
    let in_frame = |e: [f64; 2], f: &([f64; 2], [f64; 2])| [e[0] * f.0[0] + e[1] * f.0[1], e[0] * f.1[0] + e[1] * f.1[1]];
    let kmed = median(&hands.iter().map(|h| h.k).collect::<Vec<_>>());
    let shifts: Vec<[f64; 2]> = hands.iter().map(|h| in_frame([(h.cd[0] - h.ct[0]) / h.side, (h.cd[1] - h.ct[1]) / h.side], &h.frame)).collect();
    let smed = [median(&shifts.iter().map(|s| s[0]).collect::<Vec<_>>()), median(&shifts.iter().map(|s| s[1]).collect::<Vec<_>>())];
    let scales: Vec<f64> = hands.iter().map(|h| h.k / kmed - 1.0).collect();
    let shift_dev: Vec<f64> = shifts.iter().flat_map(|s| [s[0] - smed[0], s[1] - smed[1]]).collect();
    // Residuals per joint in the hand's frame, [across, up], after the hand's own shift and
    // its scale relative to the typical one; the typical shift and scale stay in them and
    // so in the bias.
    let mut resid: Vec<[Vec<f64>; 2]> = vec![[vec![], vec![]]; K];
    for ((truth, det), h) in pairs.iter().zip(&hands) {
        let k = h.k / kmed;
        for i in 0..K {
            let e = [0, 1].map(|d| (det[i][d] - (h.cd[d] + k * (truth[i][d] - h.ct[d]))) / h.side);
            let e = in_frame(e, &h.frame);
            resid[i][0].push(e[0] + smed[0]);
            resid[i][1].push(e[1] + smed[1]);
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    // The bias is the median offset (robust to outliers); the size is the robust spread
    // about it, pooled over both axes.
    let bias: Vec<[f64; 2]> = resid.iter().map(|r| [median(&r[0]), median(&r[1])]).collect();
    let centred: Vec<Vec<f64>> = resid.iter().zip(&bias).map(|(r, b)| r[0].iter().map(|x| x - b[0]).chain(r[1].iter().map(|x| x - b[1])).collect()).collect();
    let joint: Vec<f64> = centred.iter().map(|r| robust_sd(r)).collect();
    let (mut out, mut n) = (vec![], 0usize);
    for (i, r) in centred.iter().enumerate() {
        for &x in r {
            n += 1;
            if x.abs() > 4.0 * joint[i].max(1e-6) {
                out.push(x);
            }
        }
    }
    // The per-hand shift and scale are estimates: part of their spread is the joints' own
    // noise, which the model adds again; take it out (variances add).
    let (mut var_k, mut var_s) = (0.0, 0.0);
    for (truth, h) in pairs.iter().map(|p| &p.0).zip(&hands) {
        let u: Vec<f64> = (0..K).flat_map(|i| [0, 1].map(move |d| (truth[i][d] - h.ct[d]) / h.side)).collect();
        let uu: f64 = u.iter().map(|x| x * x).sum();
        var_k += (0..2 * K).map(|c| joint[c / 2].powi(2) * u[c] * u[c]).sum::<f64>() / (uu * uu).max(1e-18);
        var_s += joint.iter().map(|j| j * j).sum::<f64>() / (K * K) as f64;
    }
    let nh = hands.len() as f64;
    let deconvolve = |sd: f64, var: f64| (sd * sd - var / nh).max(0.0).sqrt();
    Some(KeypointNoise {
        shift: deconvolve(robust_sd(&shift_dev), var_s),
        scale: deconvolve(robust_sd(&scales), var_k),
        joint,
        bias,
        outlier_rate: out.len() as f64 / n.max(1) as f64,
        outlier: if out.is_empty() { 0.0 } else { rms(&out) },
        drop_rate,
        depth: None,
        measured: None,
    })
}

/// How the landmark model's relative depth differs from the truth, in units of the hand's
/// tight keypoint box. A hand's 21 depths, each taken about their mean, are the true ones
/// times a slope of the hand's own (the model's depth is on a scale of its own, and now
/// and then reversed), plus a fixed offset per joint (a bias), plus independent Gaussian
/// noise of a per-joint size. The slopes are kept as they were measured, as quantiles, so
/// that a draw meets weak, strong and reversed hands as often as the measurement did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthNoise {
    /// The per-hand slope's quantiles at evenly spaced levels from 0 to 1 (at least two,
    /// ascending).
    pub slope: Vec<f64>,
    /// Each joint's mean offset (box units), OpenPose order.
    pub bias: Vec<f64>,
    /// Each joint's noise, standard deviation (box units).
    pub joint: Vec<f64>,
}

/// Each value less the mean of all.
pub fn centred(v: &[f64; K]) -> [f64; K] {
    let m = v.iter().sum::<f64>() / K as f64;
    v.map(|x| x - m)
}

impl DepthNoise {
    /// Checks the lengths and that every number is finite and in range.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, count, ok, expected) in
            [("slope", self.slope.len(), self.slope.len() >= 2, "at least 2"), ("bias", self.bias.len(), self.bias.len() == K, "21"), ("joint", self.joint.len(), self.joint.len() == K, "21")]
        {
            if !ok {
                return Err(Error::Count { name, count, expected });
            }
        }
        if let Some(v) = self.slope.iter().find(|v| !(v.is_finite() && v.abs() <= 10.0)) {
            return Err(Error::Range { name: "'slope' values".into(), expected: "finite and within [-10, 10]", value: *v });
        }
        if self.slope.windows(2).any(|w| w[1] < w[0]) {
            return Err(Error::Unordered("slope"));
        }
        if let Some(v) = self.bias.iter().find(|v| !(v.is_finite() && v.abs() <= 1.0)) {
            return Err(Error::Range { name: "'bias' values".into(), expected: "finite and within 1 box side", value: *v });
        }
        if let Some(v) = self.joint.iter().find(|v| !(v.is_finite() && (0.0..=1.0).contains(*v))) {
            return Err(Error::Range { name: "'joint' values".into(), expected: "finite numbers in [0, 1] (box units)", value: *v });
        }
        Ok(())
    }

    /// The slope at level `u` in [0, 1], by linear interpolation between the quantiles.
    pub fn slope_at(&self, u: f64) -> f64 {
        let n = self.slope.len() - 1;
        let x = u.clamp(0.0, 1.0) * n as f64;
        let i = (x.floor() as usize).min(n.saturating_sub(1));
        let f = x - i as f64;
        self.slope[i] * (1.0 - f) + self.slope[(i + 1).min(n)] * f
    }

    /// Corrupts true relative depths (pixels, any common offset; `side` the true keypoint
    /// box's side in the same pixels) as the landmark model would: returns depths about
    /// their mean, in pixels. Draws from `rng` alone.
    pub fn apply(&self, truth: &[f64; K], side: f64, rng: &mut SplitMix64) -> [f64; K] {
        let a = self.slope_at(rng.uniform());
        let g = centred(truth);
        let mut out = [0.0; K];
        for i in 0..K {
            out[i] = (a * g[i] / side + self.bias[i] + self.joint[i] * rng.normal()) * side;
        }
        centred(&out)
    }
}

/// Levels of the measured slope quantiles ([`DepthNoise::slope`] holds this many).
pub const SLOPE_LEVELS: usize = 21;

/// Measures a depth noise model from (true depths, measured depths, box side) per hand,
/// pixels (any offset: both are taken about their mean). Per hand the least-squares slope
/// of the measured on the true; the slopes' quantiles; per joint the median residual (the
/// bias) and the robust spread about it. Hands whose true depths are all but equal (a
/// spread under 1e-6 box sides) give no slope and are left out. `None` for no hands.
pub fn measure_depth(hands: &[([f64; K], [f64; K], f64)]) -> Option<DepthNoise> {
    let mut slopes = vec![];
    let mut resid: Vec<Vec<f64>> = vec![vec![]; K];
    for (truth, det, side) in hands {
        let side = side.max(1e-9);
        let g = centred(truth).map(|x| x / side);
        let d = centred(det).map(|x| x / side);
        let gg: f64 = g.iter().map(|x| x * x).sum();
        if !(gg > 1e-12 && d.iter().all(|x| x.is_finite())) {
            continue;
        }
        let a = g.iter().zip(&d).map(|(x, y)| x * y).sum::<f64>() / gg;
        slopes.push(a);
        for i in 0..K {
            resid[i].push(d[i] - a * g[i]);
        }
    }
    if slopes.is_empty() {
        return None;
    }
    slopes.sort_by(f64::total_cmp);
    let q = |u: f64| {
        let x = u * (slopes.len() - 1) as f64;
        let i = x.floor() as usize;
        let f = x - i as f64;
        slopes[i] * (1.0 - f) + slopes[(i + 1).min(slopes.len() - 1)] * f
    };
    let slope = (0..SLOPE_LEVELS).map(|k| q(k as f64 / (SLOPE_LEVELS - 1) as f64)).collect();
    let bias: Vec<f64> = resid.iter().map(|r| median(r)).collect();
    let joint = resid.iter().zip(&bias).map(|(r, b)| robust_sd(&r.iter().map(|x| x - b).collect::<Vec<_>>())).collect();
    Some(DepthNoise { slope, bias, joint })
}

/// The median (0 for none).
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut a = v.to_vec();
    a.sort_by(|x, y| x.total_cmp(y));
    let m = a.len() / 2;
    if a.len() % 2 == 1 { a[m] } else { 0.5 * (a[m - 1] + a[m]) }
}

/// 1.4826 times the median absolute value (the standard deviation of a centred Gaussian).
pub fn robust_sd(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut a: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    a.sort_by(|x, y| x.total_cmp(y));
    let m = a.len() / 2;
    let med = if a.len() % 2 == 1 { a[m] } else { 0.5 * (a[m - 1] + a[m]) };
    1.4826 * med
}
