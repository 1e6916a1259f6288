//! An image network (RGB, RGB+2D or 2D heat maps) on photos: the crop per hand, the
//! encoder's input planes, the prediction mapped back into the photo as a
//! [`HandRecord`]; one photo, or every sample of a data set in batches.

use crate::hand::{HandRecord, Solved, ToImage};
use crate::{Error, Result};
use rayon::prelude::*;
use wildhand_data::Sample;
use wildhand_data::crop::{CropOptions, CropWindow};
use wildhand_net::data::input_planes;
use wildhand_net::predict::Predictor;

/// How a data set's images are cropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Crop {
    /// [`wildhand_data::crop::CROP_SCALE`] times the tight box of the labelled 2D keypoints
    /// (the paper's protocol).
    Keypoints,
    /// The whole image (synthetic sets and `wildhand crop` folders are crops already).
    Whole,
}

/// The encoder's input planes for the crop `w` of `img` (heat maps from `points`, in the
/// photo's pixels, for the 2D modes).
pub fn planes(p: &Predictor, img: &image::RgbImage, w: CropWindow, points: Option<(&[[f64; 2]], &[bool])>) -> Result<Vec<f32>> {
    let n = &p.config.net;
    let mode = n.encoder().input;
    if p.reads_depth() {
        return Err(Error::Net(wildhand_net::Error::NoDepth));
    }
    if mode != wildhand_net::InputMode::Rgb && points.is_none() {
        return Err(Error::Invalid(format!("this run's input mode ({mode:?}) needs 2D keypoints (--keypoints)")));
    }
    let crop = w.apply(img);
    let (pts, vis): (Vec<[f64; 2]>, Vec<bool>) = match points {
        Some((pts, vis)) => (pts.iter().map(|q| w.map(*q)).collect(), vis.to_vec()),
        None => (vec![[0.0; 2]; 21], vec![false; 21]),
    };
    Ok(input_planes(Some(&crop), &pts, &vis, mode, n.size, n.heatmap_sigma))
}

/// Crops `img` with `w`, encodes it and decodes, mapped back into the photo
/// ([`ToImage::from_window`]: scale, offset and, for a left hand, the mirror). With
/// `mean_hand`, the mean hand the network starts from instead.
pub fn predict_crop(p: &Predictor, img: &image::RgbImage, w: CropWindow, points: Option<(&[[f64; 2]], &[bool])>, mean_hand: bool) -> Result<HandRecord> {
    let v = if mean_hand { p.mean_hand() } else { p.encode(&planes(p, img, w, points)?, 1)?.pop().ok_or_else(|| Error::Invalid("the network gave no output".into()))? };
    Ok(HandRecord::from_frame(Solved::predicted(p.decode(&v)?, p), w.mirrored, ToImage::from_window(&w)))
}

/// Predictions for every sample (cropped per `crop`), in batches of 16; `progress` is
/// called with the number done after each batch.
pub fn predict_samples(p: &Predictor, samples: &[Sample], crop: Crop, mean_hand: bool, progress: &dyn Fn(usize)) -> Result<Vec<(String, HandRecord)>> {
    let size = p.config.net.size as u32;
    let opt = CropOptions { size, ..CropOptions::default() };
    let mut out = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(16) {
        let prepared: Vec<(CropWindow, Vec<f32>)> = chunk
            .par_iter()
            .map(|s| -> Result<(CropWindow, Vec<f32>)> {
                let img = wildhand_io::photo::load_rgb(&s.image)?;
                let w = match crop {
                    Crop::Whole => CropWindow::whole(img.width(), img.height(), size),
                    Crop::Keypoints => CropWindow::around(s, &opt).ok_or_else(|| Error::Invalid(format!("{}: fewer than two labelled keypoints to crop around", s.id)))?,
                };
                let pts = s.joints2d.as_deref().map(|j| (j, &s.visible[..]));
                let x = if mean_hand { vec![] } else { planes(p, &img, w, pts)? };
                Ok((w, x))
            })
            .collect::<Result<_>>()?;
        let vs: Vec<Vec<f32>> = if mean_hand {
            vec![p.mean_hand(); chunk.len()]
        } else {
            let flat: Vec<f32> = prepared.iter().flat_map(|(_, x)| x.iter().copied()).collect();
            p.encode(&flat, chunk.len())?
        };
        for ((s, (w, _)), v) in chunk.iter().zip(prepared).zip(vs) {
            let q = p.decode(&v).map_err(|e| Error::Invalid(format!("{}: {e}", s.id)))?;
            out.push((s.id.clone(), HandRecord::from_frame(Solved::predicted(q, p), w.mirrored, ToImage::from_window(&w))));
        }
        progress(out.len());
    }
    Ok(out)
}

/// A keypoint-input network's hand for keypoints in an image's frame (with their depth,
/// for a network that reads it): a left hand is mirrored (u to -u) in and its record mapped
/// back out.
pub fn keypoint_record(p: &Predictor, k: &wildhand_model::keypoint_file::Keypoints2d) -> Result<HandRecord> {
    let obs = k.as_right();
    let q = p.predict_keypoints_depth(&[(obs.points, obs.confidence)], &[obs.depth], false).pop().ok_or_else(|| Error::Invalid("the network gave no prediction".into()))??;
    prediction_record(q, k.is_left, p)
}

/// A prediction in an observation's frame (mirrored for a left hand) as the record in the
/// image's frame; an error when it is not finite.
pub fn prediction_record(q: wildhand_net::predict::Prediction, is_left: bool, p: &Predictor) -> Result<HandRecord> {
    let r = HandRecord::from_frame(Solved::predicted(q, p), is_left, ToImage::as_right(is_left));
    r.check_finite().map_err(Error::Invalid)?;
    Ok(r)
}

/// A benchmark's own prediction file (FreiHAND's or HO3D's `pred.json`: `[xyz_list,
/// verts_list]` in sample order) from predictions by sample id: each hand placed in its
/// image's camera frame (the sample's intrinsics), in the benchmark's frame and order. A
/// sample without a prediction or intrinsics gets zeros, as the benchmark's format wants
/// every sample listed.
pub fn benchmark_file(bench: wildhand_eval::files::Benchmark, samples: &[Sample], preds: &[(String, HandRecord)], num_vertices: usize) -> wildhand_eval::freihand::PredFile {
    let by_id: std::collections::HashMap<&str, &HandRecord> = preds.iter().map(|(id, q)| (id.as_str(), q)).collect();
    let entries = samples.iter().map(|s| {
        let (q, [fx, fy, cx, cy]) = (by_id.get(s.id.as_str())?, s.intrinsics?);
        let mut q = (*q).clone();
        q.place(wildhand_model::camera::Pinhole { focal: (fx + fy) / 2.0, principal: [cx, cy] }, crate::hand::FocalFrom::Flag);
        q.camera.map(|c| (c.joints3d, c.vertices))
    });
    bench.pred_file(entries, num_vertices)
}
