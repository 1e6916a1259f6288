//! Batch runs shared by the commands that work over a folder or a labels file.

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::Path;
use wildhand_model::keypoint_file::Keypoints2d;

/// Runs `f` over `items` in parallel with a progress bar (unless `hidden`), names each
/// failure on stderr as `label: id: error`, and returns the results in input order (`None`
/// for a failure) with the number of failures.
pub fn run<I: Sync, T: Send>(
    label: &str,
    items: &[I],
    hidden: bool,
    id: impl Fn(usize, &I) -> String + Sync,
    f: impl Fn(usize, &I) -> anyhow::Result<T> + Sync,
) -> anyhow::Result<(Vec<Option<T>>, usize)> {
    let bar = if hidden { ProgressBar::hidden() } else { ProgressBar::new(items.len() as u64) };
    bar.set_style(ProgressStyle::with_template(&format!("{label} [{{bar:30}}] {{pos}}/{{len}} {{per_sec}} eta {{eta}}"))?.progress_chars("=> "));
    let results: Vec<Result<T, String>> = items
        .par_iter()
        .enumerate()
        .map(|(i, item)| {
            let r = f(i, item).map_err(|e| format!("{}: {e:#}", id(i, item)));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut failed = 0;
    let out = results
        .into_iter()
        .map(|r| {
            r.map_err(|e| {
                eprintln!("{label}: {e}");
                failed += 1;
            })
            .ok()
        })
        .collect();
    Ok((out, failed))
}

/// One input of a batch.
pub struct Input {
    /// The id: a file stem, a labels.jsonl line number (`%06d`), or empty for one file.
    pub id: String,
    /// The keypoints, or why they could not be read.
    pub keypoints: Result<Keypoints2d, String>,
}

/// Keypoint inputs: a keypoint JSON file, a folder of them, or a labels.jsonl.
pub fn read_inputs(path: &Path) -> Result<Vec<Input>> {
    if path.is_dir() {
        let files = wildhand_io::list_files(path, &["json"])?;
        if files.is_empty() {
            bail!("{}: no .json keypoint files in the folder", path.display());
        }
        return Ok(files
            .iter()
            .map(|f| Input { id: f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(), keypoints: Keypoints2d::read(f).map_err(|e| e.to_string()) })
            .collect());
    }
    if path.extension().is_some_and(|e| e == "jsonl") {
        let lines = wildhand_data::labels::read_lines(path)?;
        return Ok(lines
            .into_iter()
            .map(|(n, l)| Input { id: format!("{n:06}"), keypoints: l.map_err(|e| e.to_string()).and_then(|l| l.keypoints().map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1))) })
            .collect());
    }
    Ok(vec![Input { id: String::new(), keypoints: Ok(Keypoints2d::read(path)?) }])
}

/// Whether a keypoint input path is a batch (a folder or a labels.jsonl).
pub fn is_batch(path: &Path) -> bool {
    path.is_dir() || path.extension().is_some_and(|e| e == "jsonl")
}

/// [`wildhand_pipeline::predict::predict_samples`] with a progress bar (unless `quiet`).
pub fn predict_samples(
    p: &wildhand_net::predict::Predictor,
    samples: &[wildhand_data::Sample],
    crop: wildhand_pipeline::predict::Crop,
    mean_hand: bool,
    quiet: bool,
) -> Result<Vec<(String, wildhand_pipeline::hand::HandRecord)>> {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(samples.len() as u64) };
    bar.set_style(ProgressStyle::with_template("predict {bar:30} {pos}/{len}  {per_sec}  ETA {eta}").unwrap_or_else(|_| ProgressStyle::default_bar()));
    let out = wildhand_pipeline::predict::predict_samples(p, samples, crop, mean_hand, &|n| bar.set_position(n as u64))?;
    bar.finish_and_clear();
    Ok(out)
}
