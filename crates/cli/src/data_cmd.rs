//! `wildhand data list` and `wildhand crop`.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use std::path::{Path, PathBuf};
use wildhand_data::Root;
use wildhand_data::crop::{CropOptions, CropWindow};

use crate::args::SetArgs;
use wildhand_data::labels::LabelLine;

/// `wildhand data ...`.
#[derive(Subcommand)]
pub enum DataCommand {
    /// Print a set's samples, one JSON object a line: {id, image, joints2d, joints3d, visible, is_left, root}.
    List(SetArgs),
}

fn root_name(r: Root) -> &'static str {
    match r {
        Root::Wrist => "wrist",
        Root::PalmCentre => "palm_centre",
        Root::None => "none",
    }
}

/// One line of `wildhand data list`: a sample as the reader gives it. Fields in the order
/// printed.
#[derive(Serialize)]
struct ListLine<'a> {
    /// The sample's id.
    id: &'a str,
    /// Its image.
    image: &'a Path,
    /// Whether it is a left hand.
    is_left: bool,
    /// Its 2D keypoints, pixels (null if the set has none).
    joints2d: Option<&'a [[f64; 2]]>,
    /// Its 3D joints (null if the set has none).
    joints3d: Option<&'a [[f64; 3]]>,
    /// Its root joint's name.
    root: &'static str,
    /// Which keypoints are labelled visible.
    visible: &'a [bool],
}

/// `wildhand data`.
pub fn data(c: DataCommand) -> Result<()> {
    match c {
        DataCommand::List(a) => {
            let (_, _, samples) = a.list()?;
            let mut out = String::new();
            for s in samples {
                let line = ListLine { id: &s.id, image: &s.image, is_left: s.is_left, joints2d: s.joints2d.as_deref(), joints3d: s.joints3d.as_deref(), root: root_name(s.root), visible: &s.visible };
                out.push_str(&crate::args::json_of(&line)?.to_string());
                out.push('\n');
            }
            print!("{out}");
            Ok(())
        }
    }
}

/// `wildhand crop`.
#[derive(Args)]
pub struct CropArgs {
    #[command(flatten)]
    set: SetArgs,
    /// Output folder (images/, labels.jsonl) that `train` and `fit2d` read.
    #[arg(long)]
    out: PathBuf,
    /// Box scale over the tight keypoint box (1.5 for the paper's STB experiment).
    #[arg(long, default_value_t = wildhand_data::crop::CROP_SCALE)]
    scale: f64,
    /// Output side, pixels.
    #[arg(long, default_value_t = wildhand_model::camera::CROP_SIDE)]
    size: u32,
    /// No progress bar or summary.
    #[arg(long)]
    quiet: bool,
}

/// `wildhand crop`.
pub fn crop(a: CropArgs) -> Result<()> {
    let (_, _, samples) = a.set.list()?;
    if a.scale.is_nan() || a.scale <= 0.0 || a.size < 8 {
        bail!("--scale must be positive and --size at least 8");
    }
    let opt = CropOptions { scale: a.scale, size: a.size, mirror_left: true };
    std::fs::create_dir_all(a.out.join("images")).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let (lines, failed) = crate::batch::run(
        "crop",
        &samples,
        a.quiet,
        |_, s| s.id.clone(),
        |i, s| {
            let w = CropWindow::around(s, &opt).context("fewer than two visible 2D keypoints")?;
            let img = wildhand_io::photo::load_rgb(&s.image)?;
            let name = format!("images/{i:06}.png");
            wildhand_io::photo::save_png(&w.apply(&img), &a.out.join(&name))?;
            let c = w.sample(s);
            Ok(LabelLine {
                image: name,
                source: Some(s.id.clone()),
                joints2d: c.joints2d,
                joints3d: c.joints3d,
                visible: Some(c.visible.iter().map(|&v| v as u8 as f64).collect()),
                intrinsics: c.intrinsics,
                mirrored: Some(w.mirrored),
                ..Default::default()
            })
        },
    )?;
    let kept: Vec<LabelLine> = lines.iter().flatten().cloned().collect();
    // The folder is a data set (labels.jsonl) only when every sample made it; otherwise the
    // good ones are kept aside, under a name no reader takes for a whole set.
    let labels = a.out.join(if failed == 0 { "labels.jsonl" } else { "labels.incomplete.jsonl" });
    wildhand_data::labels::write(&labels, &kept)?;
    if !a.quiet {
        println!("crop: {} of {} samples cropped to {} px into {}", lines.len() - failed, lines.len(), a.size, a.out.display());
    }
    if failed > 0 {
        bail!("{failed} samples could not be cropped (listed above); the {} others are listed in {}, not labels.jsonl", lines.len() - failed, labels.display());
    }
    Ok(())
}
