//! Batch runs shared by the commands that work over a folder or a labels file.

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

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
