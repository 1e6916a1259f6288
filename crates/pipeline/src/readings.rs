//! The detector's readings of photo-like renders, as training samples for the keypoint
//! networks (`wildhand synth-readings`): what the network reads of a found hand when the
//! photo path places it (the keypoints in the view facing the hand, and the landmark
//! model's relative depth; [`facing_keypoints`]), with the render's truth in the same
//! frame. A stream drawn beside the truth imitates the detector's noise; these are its
//! noise, in the views and poses of photos.

use crate::reconstruct::{Solver, Stages, camera_for, facing_keypoints};
use crate::{Error, Result};
use rayon::prelude::*;
use wildhand_data::K;
use wildhand_data::labels::LabelLine;
use wildhand_detect::Detector;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mirror::Mirror;
use wildhand_render::photo::{Photo, RenderSet};

/// `labels.jsonl`'s `source` of a reading.
pub const SOURCE: &str = "detector-reading";

/// The reading of one render's hand, if the detector finds it: a labels line whose
/// `joints2d`, `visible` and `depth` are what the network reads (the right model's frame:
/// a left hand mirrored), `truth2d` the true keypoints in that frame (where weak
/// perspective in the facing view draws them), `joints3d` the true `R J` as the facing
/// camera sees it (metres), and `mirrored` whether the hand is a left one, mirrored into
/// that frame (`is_left` is false: the line is a right hand's). The detector's side is
/// not trusted: a hand whose handedness it reads wrong is read on its true side, with the
/// depth negated as the other side's reading has it.
pub fn reading(stages: &Stages<'_>, det: &Detector, p: &Photo, tiles: usize) -> Result<Option<LabelLine>> {
    let hands = det.detect_searching(&p.image, tiles)?;
    let Some(h) = crate::noise::nearest_hand(&hands, &p.joints2d) else { return Ok(None) };
    reading_of(stages, &stages.found(h, &p.image).keypoints, p)
}

/// [`reading`] of keypoints `found` of `p`'s hand (with the landmark model's depth), from
/// any reader.
pub fn reading_of(stages: &Stages<'_>, found: &Keypoints2d, p: &Photo) -> Result<Option<LabelLine>> {
    let truth = p.pinhole.as_ref().ok_or_else(|| Error::Invalid("readings need renders through a pinhole camera".into()))?;
    let k = if found.is_left == p.is_left { found.clone() } else { found.other_reading() };
    let (w, ht) = p.image.dimensions();
    let (cam, _) = camera_for(w, ht, None, None, None);
    let Ok(first) = stages.solve(&Keypoints2d { depth: None, ..k.clone() }, Solver::Net) else { return Ok(None) };
    let Some((facing, view)) = facing_keypoints(&k, &first, &cam) else { return Ok(None) };
    let Some(depth) = facing.depth else { return Ok(None) };
    // The truth in the facing view: `R J` turned, and the true keypoints drawn by weak
    // perspective at the hand's mean depth there.
    let turned: Vec<[f64; 3]> = truth.joints.iter().map(|q| view.turned(q)).collect();
    let mean_z = turned.iter().map(|q| q[2]).sum::<f64>() / K as f64;
    let c = cam.principal;
    let truth2d: Vec<[f64; 2]> = turned.iter().map(|q| [c[0] + cam.focal * q[0] / mean_z, c[1] + cam.focal * q[1] / mean_z]).collect();
    let m = Mirror(p.is_left);
    Ok(Some(LabelLine {
        joints2d: Some(facing.points.iter().map(|q| m.point2(*q)).collect()),
        visible: Some(facing.confidence.to_vec()),
        depth: Some(depth.to_vec()),
        truth2d: Some(truth2d.into_iter().map(|q| m.point2(q)).collect()),
        joints3d: Some(p.joints3d.iter().map(|q| m.point3(view.turned(q))).collect()),
        mirrored: Some(p.is_left),
        source: Some(SOURCE.into()),
        ..Default::default()
    }))
}

/// The readings of the renders of `set` (those the detector finds), in render order, the
/// renders read in parallel; `progress` is told after each render whether its hand was
/// read.
pub fn readings(stages: &Stages<'_>, det: &Detector, set: &RenderSet<'_>, tiles: usize, progress: &(dyn Fn(bool) + Sync)) -> Result<Vec<LabelLine>> {
    if set.options.focal.is_none() {
        return Err(Error::Invalid("readings need renders through a pinhole camera (a focal length)".into()));
    }
    let read: Vec<Option<LabelLine>> = (0..set.count as u64)
        .into_par_iter()
        .map(|i| {
            let p = set.photo(i)?;
            let r = reading(stages, det, &p, tiles)?;
            progress(r.is_some());
            Ok(r)
        })
        .collect::<Result<_>>()?;
    Ok(read.into_iter().flatten().collect())
}
