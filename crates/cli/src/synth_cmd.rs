//! `wildhand synth`, `wildhand synth-keypoints` and `wildhand synth-readings`: the synthetic
//! data sets, rendered images, keypoints alone, or the detector's readings of renders.

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_data::stream::view_sample;
use wildhand_model::HandModel;
use wildhand_render::synth::{Backgrounds, SynthOptions, write_dataset};

use crate::args::{ModelArgs, NoiseArgs};

/// `wildhand synth`.
#[derive(Args)]
pub struct SynthArgs {
    /// Output folder (images/, masks/, visible/, labels.jsonl).
    #[arg(long)]
    out: PathBuf,
    /// How many images.
    #[arg(long)]
    count: usize,
    /// Random seed (same seed, same bytes).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image side, pixels (320 by default; 384 with --photo-like).
    #[arg(long)]
    size: Option<usize>,
    /// Photo-like renders with 3D truth instead (images/, labels.jsonl): natural poses, a
    /// forearm, half of them left hands, nails and palm tone, a pinhole camera of focal
    /// length --size; each line holds joints2d, joints3d_cam (metres, OpenCV axes) and K.
    #[arg(long)]
    photo_like: bool,
    /// A folder of background photos (PNG or JPEG); procedural textures without it.
    #[arg(long)]
    backgrounds: Option<PathBuf>,
    /// The chance that an image gets occluders (writes visible masks beside the full ones).
    #[arg(long, default_value_t = 0.0)]
    occluders: f64,
    /// Supersampling per axis (1, 2, 4 or 8) for the images; masks are exact regardless.
    #[arg(long, default_value_t = 2)]
    antialias: usize,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand synth`.
pub fn synth(a: SynthArgs) -> Result<()> {
    let start = Instant::now();
    let size = a.size.unwrap_or(if a.photo_like { 384 } else { wildhand_model::camera::CROP_SIDE as usize });
    if a.count == 0 || !(16..=8192).contains(&size) {
        bail!("--count must be at least 1 and --size from 16 to 8192");
    }
    if a.photo_like && a.occluders > 0.0 {
        bail!("--occluders is not available with --photo-like");
    }
    if !(0.0..=1.0).contains(&a.occluders) {
        bail!("--occluders is a probability in [0, 1]");
    }
    if !matches!(a.antialias, 1 | 2 | 4 | 8) {
        bail!("--antialias must be 1, 2, 4 or 8");
    }
    let model = HandModel::<f64>::new(a.model.load()?)?;
    let bg = Backgrounds::from_option(a.backgrounds.as_deref())?;
    let bar = if a.report.quiet || a.report.json { ProgressBar::hidden() } else { ProgressBar::new(a.count as u64) };
    bar.set_style(ProgressStyle::with_template("synth [{bar:30}] {pos}/{len} {per_sec} eta {eta}")?.progress_chars("=> "));
    if a.photo_like {
        let opt = wildhand_render::photo::PhotoOptions { antialias: a.antialias.min(4), ..wildhand_render::photo::PhotoOptions::photo_like(size) };
        wildhand_render::photo::write_photo_dataset(&model, &bg, &opt, a.seed, &a.out, a.count, &|n| bar.set_position(n as u64))?;
    } else {
        let opt = SynthOptions { size, seed: a.seed, occluders: a.occluders, antialias: a.antialias, ..Default::default() };
        write_dataset(&model, &bg, &opt, &a.out, a.count, &|n| bar.set_position(n as u64))?;
    }
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", crate::args::json_of(&SynthSummary { count: a.count, images_per_s: a.count as f64 / secs, out: &a.out, seconds: secs })?);
    } else if !a.report.quiet {
        println!("synth: wrote {} images of {} px in {secs:.1} s ({:.0}/s) to {}", a.count, size, a.count as f64 / secs, a.out.display());
    }
    Ok(())
}

/// `wildhand synth-keypoints`.
#[derive(Args)]
pub struct SynthKeypointsArgs {
    /// The folder: labels.jsonl (keypoints only, no images), readable as `--dataset synth`.
    #[arg(long)]
    out: PathBuf,
    /// Hands.
    #[arg(long, default_value_t = 1000)]
    count: usize,
    /// Seed (the shipped network trained on the stream of seed 1; use another).
    #[arg(long, default_value_t = 1001)]
    seed: u64,
    #[command(flatten)]
    noise: NoiseArgs,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand synth-keypoints`: held-out hands drawn as the 2D network's training stream
/// draws them, with the detector's noise.
pub fn synth_keypoints(a: SynthKeypointsArgs) -> Result<()> {
    if a.count == 0 || a.count > 10_000_000 {
        bail!("--count must be 1 to 10000000, not {}", a.count);
    }
    let opt = a.noise.options()?;
    let model = wildhand_model::HandModel::<f64>::new(a.model.load()?)?;
    let lines: Vec<wildhand_data::labels::LabelLine> =
        (0..a.count as u64).into_par_iter().map(|i| view_sample(&model, &opt, 10, wildhand_net::data::stream_seed(a.seed, i)).map(Into::into)).collect::<Result<_, _>>()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let path = a.out.join("labels.jsonl");
    wildhand_data::labels::write(&path, &lines)?;
    if a.report.json {
        println!("{}", crate::args::json_of(&KeypointsSummary { count: a.count, out: &path })?);
    } else if !a.report.quiet {
        println!("synth-keypoints: {} hands (seed {}, noise gain {}); wrote {}", a.count, a.seed, a.noise.noise_gain, path.display());
    }
    Ok(())
}

/// `wildhand synth --json`. Fields in the order printed.
#[derive(Serialize)]
struct SynthSummary<'a> {
    /// How many images were written.
    count: usize,
    /// Images written per second.
    images_per_s: f64,
    /// The data set's folder.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// `wildhand synth-keypoints --json`. Fields in the order printed.
#[derive(Serialize)]
struct KeypointsSummary<'a> {
    /// How many hands were written.
    count: usize,
    /// The labels.jsonl written.
    out: &'a Path,
}

/// `wildhand synth-readings`.
#[derive(Args)]
pub struct SynthReadingsArgs {
    /// Output folder (labels.jsonl).
    #[arg(long)]
    out: PathBuf,
    /// How many photo-like renders to read (about half are found).
    #[arg(long)]
    count: usize,
    /// Random seed (same seed, same bytes).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image side, pixels (the pinhole camera's focal length too).
    #[arg(long, default_value_t = 384)]
    size: usize,
    /// A folder of background photos (PNG or JPEG); procedural textures without it.
    #[arg(long)]
    backgrounds: Option<PathBuf>,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand synth-readings --json`. Fields in the order printed.
#[derive(Serialize)]
struct ReadingsSummary<'a> {
    /// The labels file written.
    labels: &'a Path,
    /// How many hands were read.
    readings: usize,
    /// How many renders were drawn.
    renders: usize,
    /// Wall time.
    seconds: f64,
}

/// `wildhand synth-readings`: the detector's readings of photo-like renders, as the
/// network reads them when the photo path places a hand, with their truth.
pub fn synth_readings(a: SynthReadingsArgs) -> Result<()> {
    let t0 = Instant::now();
    if a.count == 0 || a.count > 1_000_000 {
        bail!("--count must be 1 to 1000000, not {}", a.count);
    }
    if !(64..=4096).contains(&a.size) {
        bail!("--size must be 64 to 4096, not {}", a.size);
    }
    let model = HandModel::<f64>::new(a.model.load()?)?;
    let (stages, det) = crate::args::stages_and_detector(&model, wildhand_pipeline::reconstruct::Solver::Net, wildhand_pipeline::reconstruct::Inputs::TwoD, &a.detector)?;
    let bg = Backgrounds::from_option(a.backgrounds.as_deref())?;
    let opt = wildhand_render::photo::PhotoOptions::photo_like(a.size);
    let bar = if a.report.quiet || a.report.json { ProgressBar::hidden() } else { ProgressBar::new(a.count as u64) };
    bar.set_style(ProgressStyle::with_template("synth-readings [{bar:30}] {pos}/{len} {per_sec} eta {eta}")?.progress_chars("=> "));
    let set = wildhand_render::photo::RenderSet { model: &model, backgrounds: &bg, options: &opt, count: a.count, seed: a.seed };
    let lines = wildhand_pipeline::readings::readings(&stages, &det, &set, a.detector.tiles, &|_| bar.inc(1))?;
    bar.finish_and_clear();
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let labels = a.out.join("labels.jsonl");
    wildhand_data::labels::write(&labels, &lines)?;
    let secs = t0.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", crate::args::json_of(&ReadingsSummary { labels: &labels, readings: lines.len(), renders: a.count, seconds: secs })?);
    } else if !a.report.quiet {
        println!("synth-readings: {} hands read of {} renders (seed {}, {} px) in {secs:.1} s; wrote {}", lines.len(), a.count, a.seed, a.size, labels.display());
    }
    Ok(())
}
