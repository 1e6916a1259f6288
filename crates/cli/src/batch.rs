//! Batch runs shared by the commands that work over a folder or a labels file.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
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
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("{}: cannot list the folder", path.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect();
        files.sort();
        if files.is_empty() {
            bail!("{}: no .json keypoint files in the folder", path.display());
        }
        return Ok(files
            .iter()
            .map(|f| Input { id: f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(), keypoints: Keypoints2d::read(f).map_err(|e| e.to_string()) })
            .collect());
    }
    if path.extension().is_some_and(|e| e == "jsonl") {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let mut out = vec![];
        for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let parsed = serde_json::from_str::<serde_json::Value>(line)
                .map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1))
                .and_then(|v| jsonl_keypoints(&v).map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1)));
            out.push(Input { id: format!("{:06}", n), keypoints: parsed });
        }
        return Ok(out);
    }
    Ok(vec![Input { id: String::new(), keypoints: Ok(Keypoints2d::read(path)?) }])
}

/// A `labels.jsonl` line: `joints2d` (21 x [u, v]), optional `visible` and `is_left`.
pub fn jsonl_keypoints(v: &serde_json::Value) -> std::result::Result<Keypoints2d, String> {
    let pts = v.get("joints2d").and_then(|p| p.as_array()).ok_or("no 'joints2d' list")?;
    let vis = v.get("visible").and_then(|p| p.as_array());
    let rows: Vec<serde_json::Value> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let c = vis.and_then(|v| v.get(i)).map_or(1.0, |c| c.as_f64().or(c.as_bool().map(|b| b as u8 as f64)).unwrap_or(0.0));
            let mut row = p.as_array().cloned().unwrap_or_default();
            row.truncate(2);
            row.push(serde_json::json!(c));
            serde_json::Value::Array(row)
        })
        .collect();
    Keypoints2d::from_json(&serde_json::json!({"hand_pts": rows, "is_left": v.get("is_left").cloned().unwrap_or(serde_json::json!(0))}))
}

/// Whether a keypoint input path is a batch (a folder or a labels.jsonl).
pub fn is_batch(path: &Path) -> bool {
    path.is_dir() || path.extension().is_some_and(|e| e == "jsonl")
}
