//! The GEMM kernel's throughput at each level this CPU runs (multiply-adds per second),
//! on shapes the two models use, the fastest of 15 rounds: `cargo run --release -p wildhand-detect --example gemmbench`.
use wildhand_detect::kernels::{Epilogue, Packed, gemm, levels};
fn main() {
    for (rows, k, n) in [(9216, 32, 32), (144, 256, 256), (2304, 128, 128), (49, 192, 1152), (3136, 24, 144), (12544, 16, 64), (2304, 64, 64), (196, 112, 672)] {
        let a: Vec<f32> = (0..rows * k).map(|i| (i % 7) as f32 * 0.1).collect();
        let w: Vec<f32> = (0..n * k).map(|i| (i % 5) as f32 * 0.1).collect();
        let mut c = vec![0.0f32; rows * n];
        for level in levels() {
            let p = Packed::new(&w, n, k, None, level);
            let epi = Epilogue::identity();
            let reps = (20_000_000 / (rows * k * n)).max(3);
            gemm(rows, &a, k, &p, &epi, &mut c, n);
            // The fastest of 15 rounds: the machine's other load only ever slows a round.
            let s = (0..15)
                .map(|_| {
                    let t = std::time::Instant::now();
                    for _ in 0..reps {
                        gemm(rows, &a, k, &p, &epi, &mut c, n);
                    }
                    t.elapsed().as_secs_f64() / reps as f64
                })
                .fold(f64::INFINITY, f64::min);
            println!("{rows}x{k}x{n} {level:?}: {:.3} ms, {:.1} GMAC/s", s * 1e3, (rows * k * n) as f64 / s / 1e9);
        }
    }
}
