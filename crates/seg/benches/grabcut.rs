//! GrabCut on a 320 x 320 crop with 5 iterations (the release's setting), seeded from the
//! reference keypoints; `scripts/grabcut_opencv.py` times OpenCV on the same input.

use criterion::{Criterion, criterion_group, criterion_main};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

fn benches(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild");
    let (img, k) = if dir.exists() {
        (image::open(dir.join("crop_0.png")).unwrap().to_rgb8(), Keypoints2d::read(&dir.join("crop_0.json")).unwrap())
    } else {
        // A stand-in: a noisy two-colour image with keypoints on a vertical line.
        let img = image::RgbImage::from_fn(320, 320, |x, y| image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x * y) % 256) as u8]));
        let mut k = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], is_left: false };
        for (i, p) in k.points.iter_mut().enumerate() {
            *p = [100.0 + 5.0 * i as f64, 200.0 - 5.0 * i as f64];
        }
        (img, k)
    };
    let seeds = seed_mask(320, 320, &k, SeedMode::Release, 70.0);
    c.bench_function("grabcut_320px_5iter", |b| {
        b.iter(|| {
            let mut m = seeds.clone();
            grabcut(&img, &mut m, &GrabCutOptions::default()).unwrap();
            m
        })
    });
}

criterion_group!(name = group; config = Criterion::default().sample_size(20); targets = benches);
criterion_main!(group);
