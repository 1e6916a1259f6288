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
    /// The GEMM kernel's multiply-adds per second (G) on all of the pool's threads at
    /// once, each on a product of its own that stays in its own cache: the machine's
    /// arithmetic for this thread count, with no memory traffic or forks in the way
    /// (see [`kernel_gmacs`]). Its ratio between two thread counts is the most the models
    /// could gain on this machine in the seconds measured.
    pub kernel_gmacs: f64,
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

/// Rows, inner size and outputs of the product [`kernel_gmacs`] runs on each thread: its
/// input, weights and output (36 KB) stay in one core's caches.
const CEILING_SHAPE: (usize, usize, usize) = (48, 64, 64);

/// Multiply-adds per second (G) that `pool`'s threads do together on the GEMM kernel
/// when they share nothing: each packs its own weights, all meet at a barrier, then each
/// multiplies its own cache-resident matrices `reps` times (at least once). The time is from the first
/// thread's start to the last one's end. A host that runs two virtual cores on one
/// physical core's arithmetic units (or slows one of them) shows it here as a ratio
/// under 2 between a 2- and a 1-thread pool.
pub fn kernel_gmacs(pool: &rayon::ThreadPool, reps: usize) -> f64 {
    use crate::kernels::{Epilogue, Packed, gemm, level};
    let (rows, k, n) = CEILING_SHAPE;
    let threads = pool.current_num_threads();
    let reps = reps.max(1);
    let ready = std::sync::atomic::AtomicUsize::new(0);
    let spans = pool.broadcast(|_| {
        let a: Vec<f32> = (0..rows * k).map(|i| (i % 7) as f32 * 0.1).collect();
        let w: Vec<f32> = (0..n * k).map(|i| (i % 5) as f32 * 0.1).collect();
        let p = Packed::new(&w, n, k, None, level());
        let (epi, mut c) = (Epilogue::identity(), vec![0.0f32; rows * n]);
        gemm(rows, &a, k, &p, &epi, &mut c, n);
        // A spinning barrier: a thread that slept on a lock could be woken onto its
        // waker's core, and the two would share it until the scheduler moved one.
        ready.fetch_add(1, std::sync::atomic::Ordering::AcqRel);
        while ready.load(std::sync::atomic::Ordering::Acquire) < threads {
            std::hint::spin_loop();
        }
        let t = std::time::Instant::now();
        for _ in 0..reps {
            gemm(rows, std::hint::black_box(&a), k, &p, &epi, &mut c, n);
            std::hint::black_box(&mut c);
        }
        (t, std::time::Instant::now())
    });
    let start = spans.iter().map(|s| s.0).min();
    let end = spans.iter().map(|s| s.1).max();
    let secs = match (start, end) {
        (Some(a), Some(b)) => (b - a).as_secs_f64(),
        _ => return f64::NAN,
    };
    (threads * reps * rows * k * n) as f64 / secs / 1e9
}

/// [`kernel_gmacs`] on each pool, `rounds` times, the pools in turn.
fn kernel_on(pools: &[rayon::ThreadPool], rounds: usize) -> Vec<Vec<f64>> {
    let mut g = vec![Vec::with_capacity(rounds); pools.len()];
    for _ in 0..rounds {
        for (p, v) in pools.iter().zip(&mut g) {
            v.push(kernel_gmacs(p, 1000));
        }
    }
    g
}

/// Times the models on `img` on a pool of each of `threads` threads (the landmark model
/// needs a palm in the photo's single pass), the pools' runs interleaved.
pub fn time_models(det: &Detector, img: &RgbImage, threads: &[usize], reps: usize) -> Result<Vec<ModelTimes>, crate::Error> {
    if threads.contains(&0) || threads.is_empty() || reps == 0 {
        return Err(crate::Error::TimingSettings { threads: threads.to_vec(), reps });
    }
    let pools: Vec<rayon::ThreadPool> =
        threads.iter().map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build().map_err(|err| crate::Error::Threads { threads: t, err })).collect::<Result<_, _>>()?;
    let palm_in = warp(img, &letterbox(img), 192);
    let palms = det.palms_with(img, 0)?;
    let palm = palms.first().ok_or(crate::Error::NoTimingPalm)?;
    let lm_in = warp(img, &hand_region(palm), 224);
    // The machine's ceiling before and after the models, so that it spans their seconds.
    let mut kernel = kernel_on(&pools, 5);
    let palm_ms = time_on(&pools, reps, || det.run_palm(&palm_in))?;
    let landmark_ms = time_on(&pools, reps, || det.run_landmark(&lm_in))?;
    let detect_ms = time_on(&pools, reps, || det.detect(img))?;
    for (k, after) in kernel.iter_mut().zip(kernel_on(&pools, 5)) {
        k.extend(after);
    }
    let kernel: Vec<f64> = kernel.into_iter().map(median).collect();
    Ok((0..threads.len()).map(|i| ModelTimes { threads: threads[i], reps, palm_ms: palm_ms[i], landmark_ms: landmark_ms[i], detect_ms: detect_ms[i], kernel_gmacs: kernel[i] }).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The machine's rate comes back finite and positive for any pool size, with no
    /// repetitions asked, and from a thread of the pool itself (whose share of the work it
    /// must run while it waits, or the spinning barrier would never open).
    #[test]
    fn the_kernel_rate_returns_on_every_pool_and_from_inside_one() {
        for t in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
            for reps in [0, 2] {
                let g = kernel_gmacs(&pool, reps);
                assert!(g.is_finite() && g > 0.0, "{t} threads, {reps} reps: {g}");
            }
            let inside = pool.install(|| kernel_gmacs(&pool, 1));
            assert!(inside.is_finite() && inside > 0.0, "{t} threads, from inside: {inside}");
        }
    }
}
