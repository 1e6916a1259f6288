//! The keypoint-input networks scored: on held-out hands streamed from the hand model with
//! a noise model, and from the detector's keypoints on annotated photos (`wildhand bench
//! net2d`).

use crate::Result;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_data::stream::{StreamOptions, ViewSample, view_sample};
use wildhand_detect::Detector;
use wildhand_model::HandModel;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_net::predict::Predictor;

use crate::hand::ToImage;

/// How many held-out hands are predicted one at a time for the single-hand timing.
const TIMED_ALONE: usize = 200;

/// A network on held-out streamed hands. Fields in the order printed.
#[derive(Clone, Debug, Serialize)]
pub struct HeldOutScore {
    /// How many held-out hands were predicted.
    pub cases: usize,
    /// Root-aligned 3D error, millimetres (21 joints, as `eval` counts them).
    pub epe3d_mm: f64,
    /// Milliseconds per hand, predicted in one batch.
    pub ms_per_hand_batched: f64,
    /// Milliseconds per hand, predicted one at a time (the first 200).
    pub ms_per_hand_single: f64,
    /// PA-MPJPE, millimetres.
    pub pa_mpjpe_mm: f64,
}

/// Scores `p` on `cases` hands streamed with `opt` from `seed` (the training stream's
/// seeding, [`wildhand_net::data::stream_seed`]): each hand is read as the right model sees
/// it ([`ToImage::as_right`]) and its prediction mapped back before scoring.
pub fn held_out(p: &Predictor, model: &HandModel<f64>, opt: &StreamOptions, cases: usize, seed: u64) -> Result<HeldOutScore> {
    let hands: Vec<ViewSample> = (0..cases as u64).map(|i| view_sample(model, opt, 10, wildhand_net::data::stream_seed(seed, i))).collect::<Result<_, _>>()?;
    let inputs: Vec<([[f64; 2]; 21], [f64; 21])> = hands.iter().map(|c| (c.observed.map(|q| ToImage::as_right(c.is_left).point(q)), c.confidence)).collect();
    let depths: Vec<Option<[f64; 21]>> = hands.iter().map(|c| c.depth).collect();
    let t = Instant::now();
    for (x, d) in inputs.iter().zip(&depths).take(TIMED_ALONE) {
        let _ = p.predict_keypoints_depth(std::slice::from_ref(x), std::slice::from_ref(d), false);
    }
    let one = t.elapsed().as_secs_f64() / inputs.len().clamp(1, TIMED_ALONE) as f64;
    let t = Instant::now();
    let preds = p.predict_keypoints_depth(&inputs, &depths, false);
    let batched = t.elapsed().as_secs_f64() / inputs.len().max(1) as f64;
    let pairs: Vec<wildhand_eval::Pair> = hands
        .iter()
        .zip(&preds)
        .filter_map(|(c, r)| {
            let q = r.as_ref().ok()?;
            let j3: Vec<[f64; 3]> = q.joints3d.iter().map(|x| ToImage::as_right(c.is_left).point3(*x)).collect();
            Some(wildhand_eval::Pair { gt3d: Some(c.joints3d.to_vec()), pred3d: Some(j3), visible: vec![true; 21], ..Default::default() })
        })
        .collect();
    let m = wildhand_eval::evaluate("synth-keypoints", "held-out", &pairs, &wildhand_eval::EvalOptions::default());
    Ok(HeldOutScore {
        cases: pairs.len(),
        epe3d_mm: m.epe3d_mm.unwrap_or(f64::NAN),
        ms_per_hand_batched: 1000.0 * batched,
        ms_per_hand_single: 1000.0 * one,
        pa_mpjpe_mm: m.pa_mpjpe_mm.unwrap_or(f64::NAN),
    })
}

/// One annotated photo: the detector's error against the annotation and the network's,
/// from the detector's hand nearest the annotation. Fields in the order printed.
#[derive(Clone, Debug, Serialize)]
pub struct PhotoRow {
    /// The detector's mean keypoint error against the annotation, pixels (found only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector_px: Option<f64>,
    /// Whether the detector found a hand.
    pub found: bool,
    /// The network's mean keypoint error from the detector's keypoints, pixels (found only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub network_px: Option<f64>,
    /// The photo.
    pub photo: PathBuf,
    /// The network's error over the detector's (found only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio: Option<f64>,
}

/// The mean distance of two keypoint sets over the annotation's labelled points (pixels).
fn mean_px(a: &[[f64; 2]], b: &Keypoints2d) -> f64 {
    let d: Vec<f64> = a.iter().zip(&b.points).zip(&b.confidence).filter(|(_, c)| **c > 0.0).map(|((p, q), _)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).collect();
    d.iter().sum::<f64>() / d.len().max(1) as f64
}

/// Per annotated photo of `dir` ([`crate::noise::annotated_photos`]): the detector's error
/// (searching up to `tiles`) and the network's from its keypoints, with their depth.
pub fn photo_rows(p: &Predictor, det: &Detector, dir: &Path, tiles: usize) -> Result<Vec<PhotoRow>> {
    let mut rows = vec![];
    for (path, ann) in crate::noise::annotated_photos(dir)? {
        let img = wildhand_io::photo::load_rgb(&path)?;
        let hands = det.detect_searching(&img, tiles)?;
        let Some(h) = hands.iter().min_by(|a, b| mean_px(&a.keypoints, &ann).total_cmp(&mean_px(&b.keypoints, &ann))) else {
            rows.push(PhotoRow { detector_px: None, found: false, network_px: None, photo: path, ratio: None });
            continue;
        };
        let k = Keypoints2d { points: h.keypoints, confidence: [1.0; 21], depth: Some(h.depth), is_left: h.is_left };
        let j2 = crate::predict::keypoint_record(p, &k)?.joints2d;
        let (d, n) = (mean_px(&h.keypoints, &ann), mean_px(&j2, &ann));
        rows.push(PhotoRow { detector_px: Some(d), found: true, network_px: Some(n), photo: path, ratio: Some(n / d.max(1e-9)) });
    }
    Ok(rows)
}
