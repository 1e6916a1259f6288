//! The detector's own speed, for `wildhand bench detector` and the side-by-side comparison
//! with Google's runtime (`scripts/bench_detect_litert.py`): median wall times of each
//! model and of a whole photo, on thread pools of chosen sizes, their runs interleaved.

use crate::pipeline::{Detector, hand_region, letterbox, warp};
use image::RgbImage;
use serde::Serialize;

/// Median milliseconds over the repetitions, on `threads` threads.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelTimes {
    /// Threads of the pool the models ran on.
    pub threads: usize,
    /// Repetitions each median is taken over.
    pub reps: usize,
    /// The palm model on the letterboxed photo (192 px).
    pub palm_ms: f64,
    /// The landmark model on the first palm's region (224 px).
    pub landmark_ms: f64,
    /// `Detector::detect` on the whole photo, warps and decoding included.
    pub detect_ms: f64,
}

/// The median of measurements (the mean of the middle two for an even count; NaN for
/// none).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Median milliseconds of `f` on each pool: two unmeasured runs on each (they fill its
/// threads' buffer pools), then the measured runs, one on each pool in turn, so that the
/// machine's drift over the seconds this takes falls on every thread count alike.
fn time_on<T: Send>(pools: &[rayon::ThreadPool], reps: usize, f: impl Fn() -> Result<T, crate::Error> + Sync) -> Result<Vec<f64>, crate::Error> {
    for p in pools {
        for _ in 0..2 {
            p.install(&f)?;
        }
    }
    let mut ms = vec![Vec::with_capacity(reps); pools.len()];
    for _ in 0..reps {
        for (p, m) in pools.iter().zip(&mut ms) {
            let t = std::time::Instant::now();
            std::hint::black_box(p.install(&f)?);
            m.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(ms.into_iter().map(median).collect())
}

/// Times the models on `img` on a pool of each of `threads` threads (the landmark model
/// needs a palm in the photo's single pass), the pools' runs interleaved.
pub fn time_models(det: &Detector, img: &RgbImage, threads: &[usize], reps: usize) -> Result<Vec<ModelTimes>, crate::Error> {
    if threads.contains(&0) || threads.is_empty() || reps == 0 {
        return Err("the timing needs at least one thread and one repetition".into());
    }
    let pools: Vec<rayon::ThreadPool> =
        threads.iter().map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build().map_err(|e| format!("cannot start {t} threads: {e}"))).collect::<Result<_, _>>()?;
    let palm_in = warp(img, &letterbox(img), 192);
    let palms = det.palms_with(img, 0)?;
    let palm = palms.first().ok_or("the timing photo has no palm in the detector's single pass")?;
    let lm_in = warp(img, &hand_region(palm), 224);
    let palm_ms = time_on(&pools, reps, || det.run_palm(&palm_in))?;
    let landmark_ms = time_on(&pools, reps, || det.run_landmark(&lm_in))?;
    let detect_ms = time_on(&pools, reps, || det.detect(img))?;
    Ok((0..threads.len()).map(|i| ModelTimes { threads: threads[i], reps, palm_ms: palm_ms[i], landmark_ms: landmark_ms[i], detect_ms: detect_ms[i] }).collect())
}
