//! The depthwise kernel alone, on the small images where most output pixels take its
//! per-pixel path, at every instruction level this CPU runs:
//! `cargo run --release -p wildhand-detect --example depthwise`.
//!
//! For each shape and level it prints the median microseconds of a whole layer (200 runs)
//! and a hash of the outputs' bits. A level's hash stays the same across builds whose
//! kernels sum each channel's taps in the same order; levels differ from each other where
//! their epilogues round differently (a fused multiply-add in the PReLU, scalar tails).
use wildhand_detect::kernels::{DwShape, Epilogue, depthwise_row, levels};
use wildhand_detect::timing::median;

fn main() {
    // (side, channels, kernel): the landmark model's 7x7 and 14x14 layers, the palm model's
    // 12x12 ones, and two channel counts off the vector width.
    for (h, ch, k) in [(96usize, 32usize, 5usize), (112, 24, 3), (56, 144, 3), (28, 240, 3), (7, 1152, 5), (14, 672, 5), (12, 256, 5), (9, 77, 3), (6, 35, 5)] {
        let pad = k / 2;
        let s = DwShape { h, w: h, ch, kh: k, kw: k, stride: [1, 1], dil: [1, 1], pad: [pad, pad], wo: h };
        let x: Vec<f32> = (0..h * h * ch).map(|i| ((i * 7919) % 1013) as f32 * 0.00123 - 0.6).collect();
        let w: Vec<f32> = (0..k * k * ch).map(|i| ((i * 104729) % 211) as f32 * 0.0137 - 1.4).collect();
        let b: Vec<f32> = (0..ch).map(|i| i as f32 * 0.001).collect();
        let mut epi = Epilogue::clamp(-3.0, 6.0);
        epi.alpha = Some((0..ch).map(|i| 0.1 + i as f32 * 0.0003).collect());
        for level in levels() {
            let mut out = vec![0.0f32; h * ch];
            let mut hash = 0u64;
            for oy in 0..h {
                depthwise_row(&s, &x, &w, &b, &epi, oy, &mut out, level);
                for v in &out {
                    hash = hash.wrapping_mul(1099511628211).wrapping_add(v.to_bits() as u64);
                }
            }
            let us: Vec<f64> = (0..200)
                .map(|_| {
                    let t = std::time::Instant::now();
                    for oy in 0..h {
                        depthwise_row(&s, &x, &w, &b, &epi, oy, &mut out, level);
                    }
                    t.elapsed().as_secs_f64() * 1e6
                })
                .collect();
            println!("{h:3}x{h:<3} x{ch:5} channels, {k}x{k}, {:>9}: {:8.1} us  bits {hash:016x}", format!("{level:?}"), median(us));
        }
    }
}
