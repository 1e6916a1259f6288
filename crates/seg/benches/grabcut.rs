//! GrabCut on a 320 x 320 crop with 5 iterations (the release's setting), seeded from the
//! reference keypoints; `scripts/grabcut_opencv.py` times OpenCV on the same input.

use criterion::{Criterion, criterion_group, criterion_main};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

fn benches(c: &mut Criterion) {
    // The figure is the reference crop's or none: a stand-in image would time something else.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild");
    let (img, k) = match (image::open(dir.join("crop_0.png")), Keypoints2d::read(&dir.join("crop_0.json"))) {
        (Ok(img), Ok(k)) => (img.to_rgb8(), k),
        (img, k) => {
            let why = img.err().map(|e| e.to_string()).or(k.err().map(|e| e.to_string())).unwrap_or_default();
            eprintln!("grabcut bench: needs the reference crop {}/crop_0.png and .json (the reference folder beside the repository): {why}", dir.display());
            std::process::exit(1);
        }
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
