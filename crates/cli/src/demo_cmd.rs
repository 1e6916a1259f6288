//! `wildhand demo`: the main job on built-in defaults, then the rest of the pipeline on
//! synthetic data ([`wildhand_pipeline::demo`]), with its progress and its summary.

use anyhow::{Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_model::HandModel;
use wildhand_pipeline::demo::{self, DemoOptions};
use wildhand_pipeline::photo::PageMaker;

use crate::args::ModelArgs;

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
    photo: &'a demo::PhotoScore,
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
    let det = a.detector.open_or_fetch(a.report.quiet || a.report.json)?;
    let bar = if a.report.quiet || a.report.json { ProgressBar::hidden() } else { ProgressBar::new(4) };
    bar.set_style(ProgressStyle::with_template("demo [{bar:20}] {pos}/{len} {msg}")?.progress_chars("=> "));
    let opt = DemoOptions { count: a.count, seed: a.seed, backgrounds: a.backgrounds.clone(), model_file: a.model.model.clone() };
    let page: Option<&PageMaker> = if a.no_html { None } else { Some(&wildhand_report::photo_page_maker) };
    let begun = std::cell::Cell::new(false);
    let step = |name: &str| {
        if begun.replace(true) {
            bar.inc(1);
        }
        bar.set_message(name.to_string());
    };
    let done = demo::run(&model, &det, &opt, &a.out, page, &step)?;
    bar.finish_and_clear();
    for w in &done.warnings {
        eprintln!("warning: {w}");
    }
    let (summary, summary_path) = (&done.summary, &done.summary_path);
    let (iou, px, mm) = (summary.synthetic.grabcut_mean_iou, summary.synthetic.fit2d_mean_error_px, summary.synthetic.fit2d_mean_root_aligned_error_mm);
    let secs = start.elapsed().as_secs_f64();
    if a.report.json {
        let line =
            DemoLine { count: a.count, fit2d_mean_error_px: px, fit2d_mean_root_aligned_error_mm: mm, grabcut_mean_iou: iou, out: &a.out, photo: &summary.photo, seconds: secs, summary: summary_path };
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
