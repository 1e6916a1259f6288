//! Checks on the numbers and paths a user gives, made where they enter and before any
//! work or output, each error naming its flag.

use anyhow::{Context, Result, bail};
use std::path::Path;

/// A finite number within `[lo, hi]`.
pub fn within(flag: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        bail!("{flag} must be a number from {lo:?} to {hi:?}, not {v:?}");
    }
    Ok(v)
}

/// A count within `[lo, hi]` (the upper bound is a resource limit; the message says so).
pub fn count(flag: &str, v: usize, lo: usize, hi: usize) -> Result<usize> {
    if v < lo || v > hi {
        bail!("{flag} must be from {lo} to {hi}, not {v}");
    }
    Ok(v)
}

/// Every value finite and at most `limit` in size.
pub fn values(flag: &str, v: &[f64], limit: f64) -> Result<()> {
    if let Some(x) = v.iter().find(|x| !(x.is_finite() && x.abs() <= limit)) {
        bail!("{flag}: {x:?} is not a finite number of at most {limit:?} in size");
    }
    Ok(())
}

/// An output path with the extension `ext` (the file written is of that format).
pub fn extension(flag: &str, path: &Path, ext: &str) -> Result<()> {
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext)) {
        bail!("{flag}: {} must end in .{ext} (the file written is {})", path.display(), ext.to_ascii_uppercase());
    }
    Ok(())
}

/// Parses `"A,B,..."` into exactly `n` finite numbers, naming the flag when it cannot.
pub fn numbers(flag: &str, s: &str, n: usize) -> Result<Vec<f64>> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().with_context(|| format!("{flag}: {s:?} is not {n} comma-separated numbers"))?;
    if v.len() != n || !v.iter().all(|x| x.is_finite()) {
        bail!("{flag}: {s:?} is not {n} comma-separated finite numbers");
    }
    Ok(v)
}
