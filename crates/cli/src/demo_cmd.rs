//! `wildhand demo`: the whole pipeline on built-in defaults. It poses hands from the pose
//! prior (meshes), renders synthetic photos of hands, masks them with GrabCut from their
//! keypoints, fits the hand model to those keypoints with the 2D fit, scores masks and fits
//! against the exact answers the renderer knows, and draws the fit over the image with the
//! views from behind and from the side.

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;
use wildhand_fit::{FitOptions, Fitter};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::{Mesh, write_atomic};
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, Params, PoseConfig};
use wildhand_render::synth::{Backgrounds, Dataset, SynthOptions, write_dataset};
use wildhand_seg::grabcut::is_foreground;
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

use crate::model_cmd::{ModelArgs, dist};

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
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::Report,
}

/// `wildhand demo`.
pub fn demo(a: DemoArgs) -> Result<()> {
    let start = Instant::now();
    if a.count == 0 {
        bail!("--count must be at least 1");
    }
    let model = HandModel::<f64>::new(a.model.load()?)?;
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
        hands.push(serde_json::json!({"mesh": format!("meshes/hand_{i:02}.obj"), "betas": betas, "pose": pose, "wrist_to_middle_tip_m": dist(&out.keypoints[0..3], &out.keypoints[36..39])}));
    }
    bar.inc(1);
    // 2. Synthetic photos with exact labels and masks.
    bar.set_message("rendering synthetic images");
    let bg = match &a.backgrounds {
        Some(d) => Backgrounds::from_dir(d)?,
        None => Backgrounds::Procedural,
    };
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
            let mut kp = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], is_left: false };
            kp.points.copy_from_slice(&l.joints2d);
            let (w, h) = (img.width() as usize, img.height() as usize);
            let mut m = seed_mask(w, h, &kp, SeedMode::Release, 70.0);
            grabcut(&img, &mut m, &GrabCutOptions::default())?;
            let ours: Vec<bool> = m.iter().map(|&x| is_foreground(x)).collect();
            let inter = ours.iter().zip(&truth).filter(|(a, b)| **a && **b).count() as f64;
            let union = ours.iter().zip(&truth).filter(|(a, b)| **a || **b).count().max(1) as f64;
            let gray = image::GrayImage::from_raw(w as u32, h as u32, ours.iter().map(|&x| if x { 255 } else { 0 }).collect()).context("mask size")?;
            write_atomic(&a.out.join(format!("masks/{i:06}.png")), &wildhand_render::png_gray(&gray))?;
            let fit = fitter.fit(&kp)?;
            let px = fit.joints2d.iter().zip(&l.joints2d).map(|(p, q)| dist(p, q)).sum::<f64>() / 21.0;
            let (r, q) = (fit.joints3d[0], l.joints3d[0]);
            let mm = fit.joints3d.iter().zip(&l.joints3d).skip(1).map(|(p, t)| dist(&[p[0] - r[0], p[1] - r[1], p[2] - r[2]], &[t[0] - q[0], t[1] - q[1], t[2] - q[2]])).sum::<f64>() / 20.0 * 1000.0;
            let fit_json = serde_json::json!({"betas": fit.betas, "pose": fit.pose, "rot": fit.camera.rot, "t": fit.camera.t, "s": fit.camera.s, "joints2d": fit.joints2d, "joints3d": fit.joints3d, "vertices": fit.vertices, "objective": fit.objective, "iterations": fit.iterations});
            write_atomic(&a.out.join(format!("fits/{i:06}.json")), (fit_json.to_string() + "\n").as_bytes())?;
            if i == 0 {
                let panel = wildhand_render::overlay::three_views(&img, &fit.vertices, model.faces(), fit.camera.s, fit.camera.t);
                wildhand_render::save_png(&panel, &a.out.join("fit_views_000000.png"))?;
            }
            Ok((inter / union, px, mm))
        })
        .collect();
    let scores: Vec<(f64, f64, f64)> = results.into_iter().collect::<Result<_>>()?;
    bar.inc(1);
    let n = scores.len() as f64;
    let (iou, px, mm) = scores.iter().fold((0.0, 0.0, 0.0), |s, x| (s.0 + x.0 / n, s.1 + x.1 / n, s.2 + x.2 / n));
    let summary = serde_json::json!({
        "model": a.model.model.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
        "count": a.count,
        "seed": a.seed,
        "vertices": model.num_vertices(),
        "pose_space": "pca10, hands_mean added",
        "hands": hands,
        "synthetic": {"folder": "synth", "grabcut_mean_iou": iou, "fit2d_mean_error_px": px, "fit2d_mean_root_aligned_error_mm": mm},
        "files": {"meshes": "meshes/", "images": "synth/images/", "exact masks": "synth/masks/", "grabcut masks": "masks/", "fits": "fits/", "views": "fit_views_000000.png"},
    });
    let summary_path = a.out.join("summary.json");
    write_atomic(&summary_path, serde_json::to_string_pretty(&summary)?.as_bytes())?;
    bar.inc(1);
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", serde_json::json!({"out": a.out, "count": a.count, "seconds": secs, "grabcut_mean_iou": iou, "fit2d_mean_error_px": px, "fit2d_mean_error_mm": mm, "summary": summary_path}));
    } else if !a.report.quiet {
        println!(
            "demo: posed {} hands ({} vertices each), rendered, masked (GrabCut IoU {iou:.3}) and fitted them (2D error {px:.2} px, 3D {mm:.1} mm) in {secs:.1} s; see {}",
            a.count,
            model.num_vertices(),
            summary_path.display()
        );
    }
    Ok(())
}
