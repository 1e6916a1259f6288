//! The demo: the main job on built-in defaults, and the rest of the pipeline on synthetic
//! data (`wildhand demo`). It renders a photo of a hand (with a forearm, in a natural pose,
//! on a background), reconstructs it (the detector, the shipped network, the fit, the
//! camera), scores the result against the truth the renderer knows, and draws it. Then it
//! poses hands from the prior (meshes), renders synthetic training images, makes GrabCut
//! masks from their keypoints and fits them in 2D, scored against the exact answers.

use crate::Result;
use crate::photo::{PageMaker, PhotoOptions, PhotoOutput};
use crate::reconstruct::{Stages, camera_for, reconstruct};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use wildhand_detect::Detector;
use wildhand_fit::{FitOptions, Fitter};
use wildhand_io::write_atomic;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::linalg::distance as dist;
use wildhand_model::mesh_io::Mesh;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, Params, PoseConfig};
use wildhand_render::synth::{Backgrounds, Dataset, SynthOptions, write_dataset};
use wildhand_seg::grabcut::is_foreground;
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

/// What the demo makes, and from what.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// How many hands to pose, render, mask and fit (at least 1).
    pub count: usize,
    /// The random seed (same seed, same files).
    pub seed: u64,
    /// Background photos (procedural textures without).
    pub backgrounds: Option<PathBuf>,
    /// The hand model's file, or `None` for the built-in one.
    pub model_file: Option<PathBuf>,
}

/// The demo's outcome: its summary (written as `summary.json`) and the reconstructed
/// hands' warnings.
#[derive(Clone, Debug)]
pub struct Demo {
    /// summary.json.
    pub summary: Summary,
    /// Where it was written.
    pub summary_path: PathBuf,
    /// The rendered photo's hands' warnings, each naming its hand.
    pub warnings: Vec<String>,
}

/// The demo's summary.json: what it made and how well it did. Fields (here and in the
/// records within) in the order written.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// How many hands were posed, rendered, masked and fitted.
    pub count: usize,
    /// The files written, by what they are.
    pub files: Files,
    /// The hands posed from the prior.
    pub hands: Vec<PosedHand>,
    /// The hand model: its file, or "built-in".
    pub model: String,
    /// The main job on the rendered photo.
    pub photo: PhotoScore,
    /// The fit's pose space, in words.
    pub pose_space: String,
    /// The random seed.
    pub seed: u64,
    /// The scores on the synthetic images.
    pub synthetic: Synthetic,
    /// The model's vertex count.
    pub vertices: usize,
}

/// summary.json's "files": each of the demo's outputs, relative to its folder.
#[derive(Clone, Debug, Serialize)]
pub struct Files {
    /// The synthetic images' exact masks.
    #[serde(rename = "exact masks")]
    pub exact_masks: &'static str,
    /// The first fit's views.
    pub fit_views: &'static str,
    /// The 2D fits.
    pub fits: &'static str,
    /// The GrabCut masks.
    #[serde(rename = "grabcut masks")]
    pub grabcut_masks: &'static str,
    /// The rendered photo's hands.
    pub hands: &'static str,
    /// The synthetic images.
    pub images: &'static str,
    /// The posed hands' meshes.
    pub meshes: &'static str,
    /// The hand drawn over the photo.
    pub overlay: &'static str,
    /// The page with the hand in 3D (null with --no-html).
    pub page: Option<&'static str>,
    /// The rendered photo.
    pub photo: &'static str,
    /// The hand from the front, behind and the side.
    pub views: &'static str,
}

impl Files {
    /// The demo's files, index.html among them unless `no_html`.
    pub fn new(no_html: bool) -> Self {
        Files {
            exact_masks: "synth/masks/",
            fit_views: "fit_views_000000.png",
            fits: "fits/",
            grabcut_masks: "masks/",
            hands: "hands.json",
            images: "synth/images/",
            meshes: "meshes/",
            overlay: "overlay.png",
            page: if no_html { None } else { Some("index.html") },
            photo: "photo.png",
            views: "views.png",
        }
    }
}

/// One hand posed from the prior, in summary.json's "hands".
#[derive(Clone, Debug, Serialize)]
pub struct PosedHand {
    /// Its shape coefficients.
    pub betas: Vec<f64>,
    /// Its mesh, relative to the demo's folder.
    pub mesh: String,
    /// Its pose coefficients.
    pub pose: Vec<f64>,
    /// Its length from the wrist to the middle finger's tip, metres.
    pub wrist_to_middle_tip_m: f64,
}

/// summary.json's "synthetic": the masks' and the fits' scores on the synthetic images.
#[derive(Clone, Debug, Serialize)]
pub struct Synthetic {
    /// The 2D fits' mean keypoint error, pixels.
    pub fit2d_mean_error_px: f64,
    /// The 2D fits' mean root-aligned 3D error, millimetres.
    pub fit2d_mean_root_aligned_error_mm: f64,
    /// The images' folder, relative to the demo's.
    pub folder: &'static str,
    /// The GrabCut masks' mean IoU against the exact masks.
    pub grabcut_mean_iou: f64,
}

/// The main job on the rendered photo, scored against the render's truth (summary.json's
/// "photo").
#[derive(Clone, Debug, Serialize)]
pub struct PhotoScore {
    /// The camera the hand was placed with.
    pub camera: PhotoCamera,
    /// The detector's mean keypoint error, pixels.
    pub detector_error_px: f64,
    /// The reconstruction's mean keypoint error, pixels.
    pub error_px: f64,
    /// The photo, relative to the demo's folder.
    pub image: &'static str,
    /// Which of the seed's renders it is (from 0).
    pub render: u64,
    /// The reconstruction's mean root-aligned 3D error, millimetres.
    pub root_aligned_error_mm: f64,
    /// The random seed.
    pub seed: u64,
    /// The photo's width and height, pixels.
    pub size: [u32; 2],
    /// How the hand was solved.
    pub solver: crate::reconstruct::Solver,
}

/// The rendered photo's camera and the hand's place in it.
#[derive(Clone, Debug, Serialize)]
pub struct PhotoCamera {
    /// The hand's distance from the camera, metres (null if it was not placed).
    pub distance_m: Option<f64>,
    /// The focal length, pixels.
    pub focal: f64,
    /// Where the focal length came from.
    pub focal_from: crate::hand::FocalFrom,
    /// The placed hand's reprojection error, RMS pixels (null if it was not placed).
    pub reprojection_rms_px: Option<f64>,
}

/// Runs the demo into `out` (made if missing): the main job on a rendered photo, then the
/// rest of the pipeline on `opt.count` synthetic hands. `step` is told each stage's name as
/// it starts; `page`, where given, draws the photo's page (index.html).
pub fn run(model: &HandModel<f64>, det: &Detector, opt: &DemoOptions, out: &Path, page: Option<&PageMaker>, step: &dyn Fn(&str)) -> Result<Demo> {
    if opt.count == 0 {
        return Err(crate::Error::Setting("count must be at least 1".into()));
    }
    std::fs::create_dir_all(out).map_err(|e| crate::Error::Invalid(format!("{}: cannot create the folder: {e}", out.display())))?;
    let mut warnings = vec![];
    let main = main_job(opt, model, det, out, page, &mut warnings)?;
    // 1. Hands from the pose prior: coefficients ~ N(0, 1) within [-2, 2], as meshes.
    step("posing hands");
    let cfg = PoseConfig::default();
    let nb = model.num_betas();
    let mut rng = SplitMix64::new(opt.seed);
    let draw = |rng: &mut SplitMix64, n: usize| -> Vec<f64> { (0..n).map(|_| rng.normal().clamp(-2.0, 2.0)).collect() };
    let mut hands = vec![];
    for i in 0..opt.count {
        let (pose, betas) = (draw(&mut rng, 10), draw(&mut rng, nb));
        let posed = model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
        let mesh = Mesh::from_flat(&posed.vertices, model.faces(), &posed.keypoints);
        for ext in ["obj", "glb"] {
            mesh.write(&out.join(format!("meshes/hand_{i:02}.{ext}")))?;
        }
        hands.push(PosedHand { betas, mesh: format!("meshes/hand_{i:02}.obj"), pose, wrist_to_middle_tip_m: dist(&posed.keypoints[0..3], &posed.keypoints[36..39]) });
    }
    // 2. Synthetic photos with exact labels and masks.
    step("rendering synthetic images");
    let bg = Backgrounds::from_option(opt.backgrounds.as_deref())?;
    let synth_dir = out.join("synth");
    write_dataset(model, &bg, &SynthOptions { seed: opt.seed, ..Default::default() }, &synth_dir, opt.count, &|_| {})?;
    let ds = Dataset::open(&synth_dir)?;
    // 3 and 4. GrabCut masks from the keypoints, and the 2D fit, for every image.
    step("masking and fitting");
    let fitter = Fitter::new(model, FitOptions::default())?;
    let results: Vec<Result<(f64, f64, f64)>> = (0..ds.len())
        .into_par_iter()
        .map(|i| {
            let l = &ds.labels[i];
            let img = ds.image(i)?;
            let truth: Vec<bool> = ds.mask(i)?.pixels().map(|p| p.0[0] > 127).collect();
            let mut kp = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], depth: None, is_left: false };
            kp.points.copy_from_slice(&l.joints2d);
            let (w, h) = (img.width() as usize, img.height() as usize);
            let mut m = seed_mask(w, h, &kp, SeedMode::Release, 70.0);
            grabcut(&img, &mut m, &GrabCutOptions::default())?;
            let ours: Vec<bool> = m.iter().map(|&x| is_foreground(x)).collect();
            let inter = ours.iter().zip(&truth).filter(|(a, b)| **a && **b).count() as f64;
            let union = ours.iter().zip(&truth).filter(|(a, b)| **a || **b).count().max(1) as f64;
            let gray = image::GrayImage::from_raw(w as u32, h as u32, ours.iter().map(|&x| if x { 255 } else { 0 }).collect()).ok_or_else(|| crate::Error::Invalid("mask size".into()))?;
            write_atomic(&out.join(format!("masks/{i:06}.png")), &wildhand_io::photo::png_gray(&gray))?;
            let fit = fitter.fit(&kp)?;
            let (objective, iterations, hypothesis) = (fit.objective, fit.iterations, fit.hypothesis);
            let mut rec = crate::hand::HandRecord::from_frame(fit.into(), false, crate::hand::ToImage::IDENTITY);
            rec.fit = Some(crate::hand::FitInfo { objective, iterations, hypothesis, start: Some("search".into()) });
            let fit = rec;
            let px = wildhand_eval::mean_error2d(&fit.joints2d, &l.joints2d);
            let mm = wildhand_eval::mean_root_aligned_mm(&fit.joints3d, &l.joints3d);
            write_atomic(&out.join(format!("fits/{i:06}.json")), (serde_json::to_string(&fit).map_err(|e| crate::Error::Invalid(e.to_string()))? + "\n").as_bytes())?;
            if i == 0 {
                let panel = wildhand_render::overlay::three_views(&img, &fit.vertices, model.faces(), fit.s, fit.t);
                wildhand_io::photo::save_png(&panel, &out.join("fit_views_000000.png"))?;
            }
            Ok((inter / union, px, mm))
        })
        .collect();
    let scores: Vec<(f64, f64, f64)> = results.into_iter().collect::<Result<_>>()?;
    let n = scores.len() as f64;
    let (iou, px, mm) = scores.iter().fold((0.0, 0.0, 0.0), |s, x| (s.0 + x.0 / n, s.1 + x.1 / n, s.2 + x.2 / n));
    let summary = Summary {
        count: opt.count,
        files: Files::new(page.is_none()),
        hands,
        model: opt.model_file.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
        photo: main,
        pose_space: format!("{:?}, hands_mean added, fitted with the plausible objective", fitter.options().pose.space),
        seed: opt.seed,
        synthetic: Synthetic { fit2d_mean_error_px: px, fit2d_mean_root_aligned_error_mm: mm, folder: "synth", grabcut_mean_iou: iou },
        vertices: model.num_vertices(),
    };
    let summary_path = out.join("summary.json");
    wildhand_io::write_json(&summary_path, &serde_json::to_value(&summary).map_err(|e| crate::Error::Invalid(e.to_string()))?)?;
    step("done");
    Ok(Demo { summary, summary_path, warnings })
}

/// The main job on a photo the demo renders itself: the first of the seed's photos in
/// which the detector finds the hand well (its side right, its keypoints within 6% of the
/// hand's size: the detector's typical error), reconstructed into `out` (photo.png, hands.json,
/// hand_K.obj/.glb, overlay.png, views.png) and scored against the render's truth.
fn main_job(opt: &DemoOptions, model: &HandModel<f64>, det: &Detector, out: &Path, page: Option<&PageMaker>, warnings: &mut Vec<String>) -> Result<PhotoScore> {
    let bg = Backgrounds::from_option(opt.backgrounds.as_deref())?;
    let look = wildhand_render::photo::PhotoOptions { width: 960, height: 640, hand_share: (0.3, 0.42), ..Default::default() };
    let near = |h: &wildhand_detect::Hand, truth: &[[f64; 2]; 21]| {
        let err = wildhand_eval::mean_error2d(&h.keypoints, truth);
        err < 0.06 * wildhand_model::keypoints::box_side(truth) && h.is_left == (model.data().side == wildhand_model::Side::Left)
    };
    let mut chosen = None;
    for k in 0..64u64 {
        let seed = wildhand_model::rng::image_seed(opt.seed, k);
        let photo = wildhand_render::photo::hand_photo(model, &bg, &look, seed)?;
        let hands = det.detect_searching(&photo.image, 1)?;
        if let Some(h) = hands.iter().find(|h| near(h, &photo.joints2d)) {
            chosen = Some((k, photo, h.clone()));
            break;
        }
    }
    let (tries, photo, hand) = chosen.ok_or_else(|| crate::Error::Invalid("the detector found the hand in none of 64 rendered photos".into()))?;
    let photo_path = out.join("photo.png");
    wildhand_io::photo::save_png(&photo.image, &photo_path)?;
    let builtin_right = opt.model_file.is_none() && model.data().side == wildhand_model::Side::Right;
    let solver = crate::solve::default_solver(builtin_right);
    let stages = Stages::new(model, solver)?;
    let (w, h) = (photo.image.width(), photo.image.height());
    let (cam, from) = camera_for(w, h, None, None, None);
    let scene = reconstruct(&stages, &[stages.found(&hand, &photo.image)], solver, cam, from, "photo.png".into(), (w, h))?;
    PhotoOutput { image: photo.image.clone(), scene: scene.clone(), faces: model.faces() }.write(out, PhotoOptions::default().size, page)?;
    for (k, h) in scene.hands.iter().enumerate() {
        warnings.extend(h.warnings().into_iter().map(|w| format!("{} hand {}: {w}", scene.image, k + 1)));
    }
    let r = scene.hands.first().ok_or_else(|| crate::Error::Invalid("no hand reconstructed".into()))?;
    let px = wildhand_eval::mean_error2d(&r.joints2d, &photo.joints2d);
    let mm = wildhand_eval::mean_root_aligned_mm(&r.joints3d, &photo.joints3d);
    let detected = wildhand_eval::mean_error2d(&hand.keypoints, &photo.joints2d);
    Ok(PhotoScore {
        camera: PhotoCamera { distance_m: r.camera.as_ref().map(|c| c.translation[2]), focal: cam.focal, focal_from: from, reprojection_rms_px: r.camera.as_ref().map(|c| c.reprojection_rms_px) },
        detector_error_px: detected,
        error_px: px,
        image: "photo.png",
        render: tries,
        root_aligned_error_mm: mm,
        seed: opt.seed,
        size: [w, h],
        solver,
    })
}
