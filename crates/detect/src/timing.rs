//! The detector's own speed, for `wildhand bench detector` and the side-by-side comparison
//! with Google's runtime (`scripts/bench_detect_litert.py`): median wall times of each
//! model and of a whole photo, on a thread pool of a chosen size.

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

fn time<T>(reps: usize, mut f: impl FnMut() -> Result<T, crate::Error>) -> Result<f64, crate::Error> {
    // Two unmeasured runs fill the buffer pools of the threads.
    for _ in 0..2 {
        f()?;
    }
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = std::time::Instant::now();
        std::hint::black_box(f()?);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(median(ms))
}

/// Times the models on `img` on a pool of `threads` threads (the landmark model needs a
/// palm in the photo's single pass).
pub fn time_models(det: &Detector, img: &RgbImage, threads: usize, reps: usize) -> Result<ModelTimes, crate::Error> {
    if threads == 0 || reps == 0 {
        return Err("the timing needs at least one thread and one repetition".into());
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| format!("cannot start {threads} threads: {e}"))?;
    pool.install(|| {
        let palm_in = warp(img, &letterbox(img), 192);
        let palms = det.palms_with(img, 0)?;
        let palm = palms.first().ok_or("the timing photo has no palm in the detector's single pass")?;
        let lm_in = warp(img, &hand_region(palm), 224);
        Ok(ModelTimes { threads, reps, palm_ms: time(reps, || det.run_palm(&palm_in))?, landmark_ms: time(reps, || det.run_landmark(&lm_in))?, detect_ms: time(reps, || det.detect(img))? })
    })
}
