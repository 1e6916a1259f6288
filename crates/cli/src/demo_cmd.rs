//! `wildhand demo`: the main job on built-in defaults. It renders a photo of a hand (with a
//! forearm, in a natural pose, on a background), runs `reconstruct` on it (the detector,
//! the shipped network, the fit, the camera), scores the result against the truth the
//! renderer knows, and draws it. Then the rest of the pipeline on synthetic data: hands
//! posed from the prior (meshes), the synthetic training images, GrabCut masks from their
//! keypoints and the 2D fit, scored against the exact answers.

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_fit::{FitOptions, Fitter};
use wildhand_io::write_atomic;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::Mesh;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, Params, PoseConfig};
use wildhand_render::synth::{Backgrounds, Dataset, SynthOptions, write_dataset};
use wildhand_seg::grabcut::is_foreground;
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

use crate::args::ModelArgs;
use wildhand_model::linalg::distance as dist;

/// `wildhand demo`.
#[derive(Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// How many hands to pose, render, mask and fit.
    #[arg(long, default_value_t = 8)]
    count: usize,
    /// Random seed (same seed, same files).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Background photos for the synthetic images (procedural textures without).
    #[arg(long)]
    backgrounds: Option<PathBuf>,
    /// Leave out index.html (the photo with its hand in 3D, to turn in a browser).
    #[arg(long)]
    no_html: bool,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// The demo's summary.json: what it made and how well it did. Fields (here and in the
/// records within) in the order written.
#[derive(Serialize)]
struct Summary {
    /// How many hands were posed, rendered, masked and fitted.
    count: usize,
    /// The files written, by what they are.
    files: Files,
    /// The hands posed from the prior.
    hands: Vec<PosedHand>,
    /// The hand model: its file, or "built-in".
    model: String,
    /// The main job on the rendered photo.
    photo: PhotoScore,
    /// The fit's pose space, in words.
    pose_space: String,
    /// The random seed.
    seed: u64,
    /// The scores on the synthetic images.
    synthetic: Synthetic,
    /// The model's vertex count.
    vertices: usize,
}

/// summary.json's "files": each of the demo's outputs, relative to its folder.
#[derive(Serialize)]
struct Files {
    /// The synthetic images' exact masks.
    #[serde(rename = "exact masks")]
    exact_masks: &'static str,
    /// The first fit's views.
    fit_views: &'static str,
    /// The 2D fits.
    fits: &'static str,
    /// The GrabCut masks.
    #[serde(rename = "grabcut masks")]
    grabcut_masks: &'static str,
    /// The rendered photo's hands.
    hands: &'static str,
    /// The synthetic images.
    images: &'static str,
    /// The posed hands' meshes.
    meshes: &'static str,
    /// The hand drawn over the photo.
    overlay: &'static str,
    /// The page with the hand in 3D (null with --no-html).
    page: Option<&'static str>,
    /// The rendered photo.
    photo: &'static str,
    /// The hand from the front, behind and the side.
    views: &'static str,
}

impl Files {
    /// The demo's files, index.html among them unless `no_html`.
    fn new(no_html: bool) -> Self {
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
#[derive(Serialize)]
struct PosedHand {
    /// Its shape coefficients.
    betas: Vec<f64>,
    /// Its mesh, relative to the demo's folder.
    mesh: String,
    /// Its pose coefficients.
    pose: Vec<f64>,
    /// Its length from the wrist to the middle finger's tip, metres.
    wrist_to_middle_tip_m: f64,
}

/// summary.json's "synthetic": the masks' and the fits' scores on the synthetic images.
#[derive(Serialize)]
struct Synthetic {
    /// The 2D fits' mean keypoint error, pixels.
    fit2d_mean_error_px: f64,
    /// The 2D fits' mean root-aligned 3D error, millimetres.
    fit2d_mean_root_aligned_error_mm: f64,
    /// The images' folder, relative to the demo's.
    folder: &'static str,
    /// The GrabCut masks' mean IoU against the exact masks.
    grabcut_mean_iou: f64,
}

/// The main job on the rendered photo, scored against the render's truth (summary.json's
/// "photo").
#[derive(Serialize)]
struct PhotoScore {
    /// The camera the hand was placed with.
    camera: PhotoCamera,
    /// The detector's mean keypoint error, pixels.
    detector_error_px: f64,
    /// The reconstruction's mean keypoint error, pixels.
    error_px: f64,
    /// The photo, relative to the demo's folder.
    image: &'static str,
    /// Which of the seed's renders it is (from 0).
    render: u64,
    /// The reconstruction's mean root-aligned 3D error, millimetres.
    root_aligned_error_mm: f64,
    /// The random seed.
    seed: u64,
    /// The photo's width and height, pixels.
    size: [u32; 2],
    /// How the hand was solved.
    solver: wildhand_pipeline::reconstruct::Solver,
}

/// The rendered photo's camera and the hand's place in it.
#[derive(Serialize)]
struct PhotoCamera {
    /// The hand's distance from the camera, metres (null if it was not placed).
    distance_m: Option<f64>,
    /// The focal length, pixels.
    focal: f64,
    /// Where the focal length came from.
    focal_from: wildhand_pipeline::hand::FocalFrom,
    /// The placed hand's reprojection error, RMS pixels (null if it was not placed).
    reprojection_rms_px: Option<f64>,
}

/// `wildhand demo --json`. Fields in the order printed.
#[derive(Serialize)]
struct DemoLine<'a> {
    /// How many hands were posed, rendered, masked and fitted.
    count: usize,
    /// The 2D fits' mean keypoint error on the synthetic images, pixels.
    fit2d_mean_error_px: f64,
    /// The 2D fits' mean root-aligned 3D error on them, millimetres.
    fit2d_mean_root_aligned_error_mm: f64,
    /// The GrabCut masks' mean IoU on them.
    grabcut_mean_iou: f64,
    /// The demo's folder.
    out: &'a Path,
    /// The main job on the rendered photo.
    photo: &'a PhotoScore,
    /// Wall time of the whole command.
    seconds: f64,
    /// summary.json.
    summary: &'a Path,
}

/// `wildhand demo`.
pub fn demo(a: DemoArgs) -> Result<()> {
    let start = Instant::now();
    if a.count == 0 {
        bail!("--count must be at least 1");
    }
    let model = HandModel::<f64>::new(a.model.load()?)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let main = main_job(&a, &model)?;
    std::fs::create_dir_all(a.out.join("meshes")).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let bar = if a.report.quiet || a.report.json { ProgressBar::hidden() } else { ProgressBar::new(4) };
    bar.set_style(ProgressStyle::with_template("demo [{bar:20}] {pos}/{len} {msg}")?.progress_chars("=> "));
    // 1. Hands from the pose prior: coefficients ~ N(0, 1) within [-2, 2], as meshes.
    bar.set_message("posing hands");
    let cfg = PoseConfig::default();
    let nb = model.num_betas();
    let mut rng = SplitMix64::new(a.seed);
    let draw = |rng: &mut SplitMix64, n: usize| -> Vec<f64> { (0..n).map(|_| rng.normal().clamp(-2.0, 2.0)).collect() };
    let mut hands = vec![];
    for i in 0..a.count {
        let (pose, betas) = (draw(&mut rng, 10), draw(&mut rng, nb));
        let out = model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
        let mesh = Mesh::from_flat(&out.vertices, model.faces(), &out.keypoints);
        for ext in ["obj", "glb"] {
            mesh.write(&a.out.join(format!("meshes/hand_{i:02}.{ext}")))?;
        }
        hands.push(PosedHand { betas, mesh: format!("meshes/hand_{i:02}.obj"), pose, wrist_to_middle_tip_m: dist(&out.keypoints[0..3], &out.keypoints[36..39]) });
    }
    bar.inc(1);
    // 2. Synthetic photos with exact labels and masks.
    bar.set_message("rendering synthetic images");
    let bg = Backgrounds::from_option(a.backgrounds.as_deref())?;
    let synth_dir = a.out.join("synth");
    write_dataset(&model, &bg, &SynthOptions { seed: a.seed, ..Default::default() }, &synth_dir, a.count, &|_| {})?;
    let ds = Dataset::open(&synth_dir)?;
    bar.inc(1);
    // 3 and 4. GrabCut masks from the keypoints, and the 2D fit, for every image.
    bar.set_message("masking and fitting");
    let fitter = Fitter::new(&model, FitOptions::default())?;
    std::fs::create_dir_all(a.out.join("masks")).context("cannot create masks/")?;
    std::fs::create_dir_all(a.out.join("fits")).context("cannot create fits/")?;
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
            let gray = image::GrayImage::from_raw(w as u32, h as u32, ours.iter().map(|&x| if x { 255 } else { 0 }).collect()).context("mask size")?;
            write_atomic(&a.out.join(format!("masks/{i:06}.png")), &wildhand_io::photo::png_gray(&gray))?;
            let fit = fitter.fit(&kp)?;
            let (objective, iterations, hypothesis) = (fit.objective, fit.iterations, fit.hypothesis);
            let mut rec = wildhand_pipeline::hand::HandRecord::from_frame(fit.into(), false, wildhand_pipeline::hand::ToImage::IDENTITY);
            rec.fit = Some(wildhand_pipeline::hand::FitInfo { objective, iterations, hypothesis, start: Some("search".into()) });
            let fit = rec;
            let px = wildhand_eval::mean_error2d(&fit.joints2d, &l.joints2d);
            let mm = wildhand_eval::mean_root_aligned_mm(&fit.joints3d, &l.joints3d);
            write_atomic(&a.out.join(format!("fits/{i:06}.json")), (serde_json::to_string(&fit)? + "\n").as_bytes())?;
            if i == 0 {
                let panel = wildhand_render::overlay::three_views(&img, &fit.vertices, model.faces(), fit.s, fit.t);
                wildhand_io::photo::save_png(&panel, &a.out.join("fit_views_000000.png"))?;
            }
            Ok((inter / union, px, mm))
        })
        .collect();
    let scores: Vec<(f64, f64, f64)> = results.into_iter().collect::<Result<_>>()?;
    bar.inc(1);
    let n = scores.len() as f64;
    let (iou, px, mm) = scores.iter().fold((0.0, 0.0, 0.0), |s, x| (s.0 + x.0 / n, s.1 + x.1 / n, s.2 + x.2 / n));
    let summary = Summary {
        count: a.count,
        files: Files::new(a.no_html),
        hands,
        model: a.model.model.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
        photo: main,
        pose_space: format!("{:?}, hands_mean added, fitted with the plausible objective", fitter.options().pose.space),
        seed: a.seed,
        synthetic: Synthetic { fit2d_mean_error_px: px, fit2d_mean_root_aligned_error_mm: mm, folder: "synth", grabcut_mean_iou: iou },
        vertices: model.num_vertices(),
    };
    let summary_path = a.out.join("summary.json");
    wildhand_io::write_json(&summary_path, &crate::args::json_of(&summary)?)?;
    bar.inc(1);
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    if a.report.json {
        let line = DemoLine {
            count: a.count,
            fit2d_mean_error_px: px,
            fit2d_mean_root_aligned_error_mm: mm,
            grabcut_mean_iou: iou,
            out: &a.out,
            photo: &summary.photo,
            seconds: secs,
            summary: &summary_path,
        };
        println!("{}", crate::args::json_of(&line)?);
    } else if !a.report.quiet {
        let m = &summary.photo;
        println!(
            "demo: reconstructed the hand in a rendered photo (2D error {:.1} px, 3D {:.1} mm root-aligned, {:.2} m from the camera), then posed {} hands, masked (GrabCut IoU {iou:.3}) and fitted them (2D {px:.2} px, 3D {mm:.1} mm) in {secs:.1} s",
            m.error_px,
            m.root_aligned_error_mm,
            m.camera.distance_m.unwrap_or(f64::NAN),
            a.count
        );
        if a.no_html {
            println!(
                "demo: open {} and {} (the hand over the photo, and from the front, behind and the side); all files in {}",
                a.out.join("overlay.png").display(),
                a.out.join("views.png").display(),
                summary_path.display()
            );
        } else {
            println!(
                "demo: open {} in a browser (the photo with the hand in 3D over it: drag it to turn it), or {} and {}; all files in {}",
                a.out.join("index.html").display(),
                a.out.join("overlay.png").display(),
                a.out.join("views.png").display(),
                summary_path.display()
            );
        }
    }
    Ok(())
}

/// The main job on a photo the demo renders itself: the first of the seed's photos in
/// which the detector finds the hand well (its side right, its keypoints within 6% of the
/// hand's size: the detector's typical error), reconstructed into `a.out` (photo.png, hands.json,
/// hand_K.obj/.glb, overlay.png, views.png) and scored against the render's truth.
fn main_job(a: &DemoArgs, model: &HandModel<f64>) -> Result<PhotoScore> {
    use wildhand_pipeline::reconstruct::{camera_for, reconstruct};
    let det = a.detector.open_or_fetch(a.report.quiet || a.report.json)?;
    let bg = Backgrounds::from_option(a.backgrounds.as_deref())?;
    let opt = wildhand_render::photo::PhotoOptions { width: 960, height: 640, hand_share: (0.3, 0.42), ..Default::default() };
    let near = |h: &wildhand_detect::Hand, truth: &[[f64; 2]; 21]| {
        let side = wildhand_model::keypoints::tight_box(truth.iter());
        let err = wildhand_eval::mean_error2d(&h.keypoints, truth);
        err < 0.06 * (side[2] - side[0]).max(side[3] - side[1]) && h.is_left == (model.data().side == wildhand_model::Side::Left)
    };
    let mut chosen = None;
    for k in 0..64u64 {
        let seed = wildhand_model::rng::image_seed(a.seed, k);
        let photo = wildhand_render::photo::hand_photo(model, &bg, &opt, seed)?;
        let hands = det.detect_searching(&photo.image, 1).map_err(|e| anyhow::anyhow!("detector: {e}"))?;
        if let Some(h) = hands.iter().find(|h| near(h, &photo.joints2d)) {
            chosen = Some((k, photo, h.clone()));
            break;
        }
    }
    let (tries, photo, hand) = chosen.context("the detector found the hand in none of 64 rendered photos")?;
    let photo_path = a.out.join("photo.png");
    wildhand_io::photo::save_png(&photo.image, &photo_path)?;
    let builtin_right = a.model.model.is_none() && model.data().side == wildhand_model::Side::Right;
    let solver = wildhand_pipeline::solve::default_solver(builtin_right);
    let stages = wildhand_pipeline::reconstruct::Stages::new(model, solver)?;
    let (w, h) = (photo.image.width(), photo.image.height());
    let (cam, from) = camera_for(w, h, None, None, None);
    let scene = reconstruct(&stages, &[stages.found(&hand, &photo.image)], solver, cam, from, "photo.png".into(), (w, h))?;
    let out = wildhand_pipeline::photo::PhotoOutput { image: photo.image.clone(), scene: scene.clone(), faces: model.faces() };
    let page: Option<&wildhand_pipeline::photo::PageMaker> = if a.no_html { None } else { Some(&wildhand_report::photo_page_maker) };
    out.write(&a.out, wildhand_pipeline::photo::PhotoOptions::default().size, page)?;
    for (k, h) in scene.hands.iter().enumerate() {
        crate::args::warn_hand(&format!("{} hand {}", scene.image, k + 1), h);
    }
    let r = scene.hands.first().context("no hand reconstructed")?;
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
        seed: a.seed,
        size: [w, h],
        solver,
    })
}
