//! `wildhand mask`: GrabCut hand masks from keypoints, for one image or a data set.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use image::GrayImage;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_io::write_atomic;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_seg::grabcut::is_foreground;
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

/// Seeding variants.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ModeArg {
    /// The release: bones drawn --band px wide as probable foreground.
    Release,
    /// The paper: probable foreground within --band px of the sure foreground.
    Paper,
}

/// `wildhand mask`.
#[derive(Args)]
pub struct MaskArgs {
    /// The image (with --keypoints, or alone: the hand detector finds the keypoints).
    #[arg(long)]
    image: Option<PathBuf>,
    /// Its keypoints (CMU hand_labels or OpenPose JSON).
    #[arg(long)]
    keypoints: Option<PathBuf>,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    /// A data set folder instead: CMU hand_labels (.json files beside their .jpg/.png), or a
    /// folder with a `labels.jsonl` (as `wildhand synth` writes).
    #[arg(long, conflicts_with_all = ["image", "keypoints"])]
    dataset: Option<PathBuf>,
    /// The mask PNG (one image) or the folder of masks (a data set).
    #[arg(long)]
    out: PathBuf,
    /// How the probable band is drawn.
    #[arg(long, value_enum, default_value = "release")]
    mode: ModeArg,
    /// Band width (release) or distance (paper), pixels.
    #[arg(long, default_value_t = 70.0)]
    band: f64,
    /// GrabCut iterations.
    #[arg(long, default_value_t = 5)]
    iterations: usize,
    /// Also write the seed labels (0 background, 1 foreground, 2 probable background,
    /// 3 probable foreground): a PNG for one image, `seeds/` beside the masks for a data set.
    #[arg(long)]
    seeds: Option<PathBuf>,
    #[command(flatten)]
    report: crate::args::Report,
}

struct Job {
    id: String,
    image: PathBuf,
    keypoints: Result<Keypoints2d, String>,
}

fn png_gray(path: &Path, w: u32, h: u32, data: Vec<u8>) -> Result<()> {
    let img = GrayImage::from_raw(w, h, data).context("mask size")?;
    write_atomic(path, &wildhand_io::photo::png_gray(&img))?;
    Ok(())
}

fn run_one(job: &Job, a: &MaskArgs, out: &Path, seeds: Option<&Path>) -> Result<usize> {
    let k = job.keypoints.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
    let img = wildhand_io::photo::load_rgb(&job.image)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mode = match a.mode {
        ModeArg::Release => SeedMode::Release,
        ModeArg::Paper => SeedMode::Paper,
    };
    let mut m = seed_mask(w, h, k, mode, a.band);
    if let Some(s) = seeds {
        png_gray(s, w as u32, h as u32, m.clone())?;
    }
    grabcut(&img, &mut m, &GrabCutOptions { iterations: a.iterations, ..Default::default() }).with_context(|| job.image.display().to_string())?;
    let area = m.iter().filter(|&&l| is_foreground(l)).count();
    png_gray(out, w as u32, h as u32, m.iter().map(|&l| if is_foreground(l) { 255 } else { 0 }).collect())?;
    Ok(area)
}

fn dataset_jobs(dir: &Path) -> Result<Vec<Job>> {
    let labels = dir.join("labels.jsonl");
    if labels.exists() {
        return Ok(wildhand_data::labels::read_lines(&labels)?
            .into_iter()
            .map(|(n, l)| {
                let (image, keypoints) = match l {
                    Ok(l) => (dir.join(&l.image), l.keypoints().map_err(|e| format!("{}: line {}: {e}", labels.display(), n + 1))),
                    Err(e) => (dir.to_path_buf(), Err(e.to_string())),
                };
                Job { id: format!("{n:06}"), image, keypoints }
            })
            .collect());
    }
    let files = wildhand_io::list_files(dir, &["json"])?;
    if files.is_empty() {
        bail!("{}: neither labels.jsonl nor .json keypoint files", dir.display());
    }
    Ok(files
        .into_iter()
        .map(|f| {
            let image = ["jpg", "png", "jpeg"].iter().map(|e| f.with_extension(e)).find(|p| p.exists()).unwrap_or_else(|| f.with_extension("jpg"));
            Job { id: f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(), image, keypoints: Keypoints2d::read(&f).map_err(|e| e.to_string()) }
        })
        .collect())
}

/// `wildhand mask`.
pub fn mask(a: MaskArgs) -> Result<()> {
    let start = Instant::now();
    crate::checks::count("--iterations", a.iterations, 1, 100)?;
    if let Some(dir) = &a.dataset {
        let jobs = dataset_jobs(dir)?;
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
        let seeds_dir = a.seeds.clone();
        if let Some(s) = &seeds_dir {
            std::fs::create_dir_all(s).with_context(|| format!("{}: cannot create the folder", s.display()))?;
        }
        let (results, failed) = crate::batch::run(
            "mask",
            &jobs,
            a.report.quiet || a.report.json,
            |_, j| j.id.clone(),
            |_, j| {
                let seeds = seeds_dir.as_ref().map(|s| s.join(format!("{}.png", j.id)));
                run_one(j, &a, &a.out.join(format!("{}.png", j.id)), seeds.as_deref())
            },
        )?;
        let secs = start.elapsed().as_secs_f64();
        let done = results.len() - failed;
        if a.report.json {
            println!("{}", crate::args::json_of(&SetSummary { failed, masks: done, out: &a.out, seconds: secs })?);
        } else if !a.report.quiet {
            println!("mask: {done} of {} masks in {secs:.1} s ({:.1}/s) in {}", results.len(), results.len() as f64 / secs, a.out.display());
        }
        if failed > 0 {
            bail!("{failed} of {} images could not be masked (listed above)", results.len());
        }
        return Ok(());
    }
    let Some(image) = &a.image else {
        bail!("give --image (with --keypoints, or alone to detect the hand), or --dataset");
    };
    let keypoints = match &a.keypoints {
        Some(kp) => Keypoints2d::read(kp).map_err(|e| e.to_string()),
        None => Ok(a.detector.keypoints_for(image, || ())?),
    };
    let job = Job { id: String::new(), image: image.clone(), keypoints };
    let area = run_one(&job, &a, &a.out, a.seeds.as_deref())?;
    if a.report.json {
        println!("{}", crate::args::json_of(&ImageSummary { foreground_pixels: area, out: &a.out, seconds: start.elapsed().as_secs_f64() })?);
    } else if !a.report.quiet {
        println!("mask: {area} hand pixels in {:.2} s; wrote {}", start.elapsed().as_secs_f64(), a.out.display());
    }
    Ok(())
}

/// `wildhand mask --dataset --json`. Fields in the order printed.
#[derive(Serialize)]
struct SetSummary<'a> {
    /// How many images could not be masked.
    failed: usize,
    /// How many masks were written.
    masks: usize,
    /// The masks' folder.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// `wildhand mask --image --json`. Fields in the order printed.
#[derive(Serialize)]
struct ImageSummary<'a> {
    /// How many pixels the mask holds as the hand.
    foreground_pixels: usize,
    /// The mask written.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}
