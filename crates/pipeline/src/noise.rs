//! The detector's keypoint noise, measured: photo-like renders with known keypoints
//! ([`wildhand_render::photo`]) and annotated photos, each run through the detector; the
//! detected hand nearest the truth is compared with it in units of the true keypoint box.
//!
//! The model that results takes its shape (per-joint sizes, shift, scale, outliers) from
//! the renders, where there are many hands, and its magnitude from the photos, where the
//! errors are real: every size is multiplied by the ratio of the photos' RMS error to the
//! renders'. Renders of a clean model on a background are easier than photos; the photos
//! (two in the reference set) are too few for a shape of their own.
//!
//! The landmark model's relative depth is measured on the renders alone (the photos have
//! no depth to compare with), against the truth `s (R J)_z`, as the depth the reconstruction
//! would read: where the detector's handedness is wrong, the reading on the true side takes
//! the depth mirrored, so there it is negated.

use crate::{Error, Result};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use wildhand_data::K;
use wildhand_data::noise::{DepthNoise, KeypointNoise, measure, measure_depth};
use wildhand_detect::Detector;
use wildhand_model::HandModel;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::keypoints::box_side;
use wildhand_render::photo::{PhotoOptions, hand_photo};
use wildhand_render::synth::Backgrounds;

/// What one set of images gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SetReport {
    /// Images tried.
    pub images: usize,
    /// Images where a hand was found near the truth (mean error under 0.3 box sides).
    pub found: usize,
    /// Root mean square error per axis over every joint of the found hands (box units).
    pub rms: f64,
    /// Mean keypoint distance (box units).
    pub mean_distance: f64,
    /// Mean keypoint distance (pixels).
    pub mean_distance_px: f64,
    /// The noise model these pairs alone give (`null` with none found).
    pub model: Option<KeypointNoise>,
}

/// The whole measurement.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NoiseReport {
    /// The renders.
    pub renders: SetReport,
    /// The annotated photos.
    pub photos: SetReport,
    /// The photos' RMS over the renders' (1 without photos).
    pub gain: f64,
    /// The model to train with: the renders' model times the gain, with the renders'
    /// depth part as measured.
    pub model: KeypointNoise,
    /// The relative depth's measurement on the renders (`null` with none found); its
    /// model is `model.depth`.
    pub depth: Option<DepthReport>,
}

/// What the renders gave of the landmark model's relative depth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DepthReport {
    /// Hands measured.
    pub hands: usize,
    /// Of them, those whose handedness was wrong (their depth taken mirrored).
    pub side_wrong: usize,
    /// The median per-hand slope of the measured depth on the true.
    pub slope_median: f64,
    /// The share of hands with a negative slope (depth reversed).
    pub reversed: f64,
    /// The median per-hand correlation of measured with true depth.
    pub correlation_median: f64,
    /// The same over the hands whose handedness was wrong (their depth mirrored).
    pub correlation_median_side_wrong: f64,
}

fn depth_report(hands: &[([f64; K], [f64; K], f64)], wrong: &[bool]) -> Option<(DepthReport, DepthNoise)> {
    let model = measure_depth(hands)?;
    let side_wrong = wrong.iter().filter(|w| **w).count();
    let corr_wrong: Vec<f64> = hands.iter().zip(wrong).filter(|(_, w)| **w).map(|((t, d, _), _)| crate::reconstruct::correlation(d, t)).filter(|c| c.is_finite()).collect();
    let slope_median = model.slope[model.slope.len() / 2];
    let corr: Vec<f64> = hands.iter().map(|(t, d, _)| crate::reconstruct::correlation(d, t)).filter(|c| c.is_finite()).collect();
    // A hand's slope has its correlation's sign.
    let reversed = corr.iter().filter(|c| **c < 0.0).count() as f64 / corr.len().max(1) as f64;
    let r = DepthReport {
        hands: hands.len(),
        side_wrong,
        slope_median,
        reversed,
        correlation_median: wildhand_data::noise::median(&corr),
        correlation_median_side_wrong: wildhand_data::noise::median(&corr_wrong),
    };
    Some((r, model))
}

/// A detected hand counts as the true one when its keypoints lie within this share of the
/// true keypoint box's side of the truth, on average.
pub const FOUND_WITHIN: f64 = 0.3;

/// Of `hands`, the one nearest `truth` (mean keypoint distance), if within
/// [`FOUND_WITHIN`] box sides.
pub fn nearest_hand<'a>(hands: &'a [wildhand_detect::Hand], truth: &[[f64; 2]; K]) -> Option<&'a wildhand_detect::Hand> {
    let side = box_side(truth).max(1e-9);
    let dist = |h: &wildhand_detect::Hand| h.keypoints.iter().zip(truth).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum::<f64>() / K as f64;
    hands.iter().min_by(|a, b| dist(a).total_cmp(&dist(b))).filter(|h| dist(h) < FOUND_WITHIN * side)
}

/// The keypoints of the hand `det` finds nearest `truth` in `img`, if within
/// [`FOUND_WITHIN`] box sides.
pub fn nearest(det: &Detector, img: &image::RgbImage, truth: &[[f64; 2]; K], tiles: usize) -> Result<Option<[[f64; 2]; K]>> {
    Ok(nearest_hand(&det.detect_searching(img, tiles)?, truth).map(|h| h.keypoints))
}

fn report(images: usize, pairs: &[([[f64; 2]; K], [[f64; 2]; K])], drop_rate: f64) -> SetReport {
    let (mut sq, mut d, mut dpx, mut n) = (0.0, 0.0, 0.0, 0usize);
    for (t, h) in pairs {
        let side = box_side(t).max(1e-9);
        for i in 0..K {
            let (ex, ey) = (h[i][0] - t[i][0], h[i][1] - t[i][1]);
            sq += (ex * ex + ey * ey) / (side * side) / 2.0;
            let e = (ex * ex + ey * ey).sqrt();
            d += e / side;
            dpx += e;
            n += 1;
        }
    }
    let nf = n.max(1) as f64;
    SetReport { images, found: pairs.len(), rms: (sq / nf).sqrt(), mean_distance: d / nf, mean_distance_px: dpx / nf, model: measure(pairs, drop_rate) }
}

/// Reads the `image_N.jpg` + `image_N.json` pairs of a folder (any image with a keypoint
/// JSON of the same stem).
pub fn annotated_photos(dir: &Path) -> Result<Vec<(PathBuf, Keypoints2d)>> {
    let mut out = vec![];
    let entries = std::fs::read_dir(dir).map_err(|e| Error::Invalid(format!("{}: {e}", dir.display())))?;
    let mut files: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.sort();
    for f in files {
        let is_img = f.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"));
        let json = f.with_extension("json");
        if is_img && json.exists() {
            out.push((f, Keypoints2d::read(&json)?));
        }
    }
    if out.is_empty() {
        return Err(Error::Invalid(format!("{}: no photo with a keypoint JSON of the same name", dir.display())));
    }
    Ok(out)
}

/// Measures the detector on `count` renders (seeded) and on annotated photos; every
/// joint of a photo annotation must be labelled for it to count. `drop_rate` goes into the
/// model as it is (the detector itself never drops a keypoint).
pub fn measure_detector(
    det: &Detector,
    model: &HandModel<f64>,
    bg: &Backgrounds,
    photo: &PhotoOptions,
    count: usize,
    seed: u64,
    photos: &[(PathBuf, Keypoints2d)],
    tiles: usize,
    drop_rate: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<NoiseReport> {
    type Found = (([[f64; 2]; K], [[f64; 2]; K]), ([f64; K], [f64; K], f64), bool);
    let found: Vec<Option<Found>> = (0..count as u64)
        .into_par_iter()
        .map(|i| {
            let p = hand_photo(model, bg, photo, wildhand_model::rng::image_seed(seed, i))?;
            let r = nearest_hand(&det.detect_searching(&p.image, tiles)?, &p.joints2d).map(|h| {
                let truth: [f64; K] = std::array::from_fn(|j| p.camera.s * p.joints3d[j][2]);
                let wrong = h.is_left != p.is_left;
                let depth = if wrong { h.depth.map(|z| -z) } else { h.depth };
                ((p.joints2d, h.keypoints), (truth, depth, box_side(p.joints2d)), wrong)
            });
            progress();
            Ok(r)
        })
        .collect::<Result<_>>()?;
    let found: Vec<Found> = found.into_iter().flatten().collect();
    let pairs: Vec<_> = found.iter().map(|f| f.0).collect();
    let depths: Vec<_> = found.iter().map(|f| f.1).collect();
    let depth = depth_report(&depths, &found.iter().map(|f| f.2).collect::<Vec<_>>());
    let mut photo_pairs = vec![];
    for (path, kp) in photos {
        if kp.confidence.iter().any(|&c| c <= 0.0) {
            continue;
        }
        let img = wildhand_io::photo::load_rgb(path)?;
        if let Some(h) = nearest(det, &img, &kp.points, tiles)? {
            photo_pairs.push((kp.points, h));
        }
    }
    let renders = report(count, &pairs, drop_rate);
    let photos_r = report(photos.len(), &photo_pairs, drop_rate);
    let base = renders.model.clone().ok_or_else(|| Error::Invalid(format!("the detector found none of the {count} renders")))?;
    let gain = if photo_pairs.is_empty() || renders.rms <= 0.0 { 1.0 } else { photos_r.rms / renders.rms };
    let mut model = wildhand_data::stream::scaled(&base, gain);
    let (depth, depth_model) = depth.unzip();
    model.depth = depth_model;
    Ok(NoiseReport { renders, photos: photos_r, gain, model, depth })
}
