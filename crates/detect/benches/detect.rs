//! Palm detection plus landmarks per image (MediaPipe's single pass) on a reference photo,
//! each model alone, and the sampling of each model's input. Needs the models
//! (`wildhand detector fetch`).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wildhand_detect::pipeline::{hand_region, letterbox, warp};
use wildhand_detect::{Detector, models};

fn bench(c: &mut Criterion) {
    let det = match Detector::open(&models::default_dir(), false) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("detect bench: cannot run without the detector's models: {e} (`wildhand detector fetch`)");
            std::process::exit(1);
        }
    };
    let photo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild/image_1.jpg");
    let img = match image::open(&photo) {
        Ok(i) => i.to_rgb8(),
        Err(e) => {
            eprintln!("detect bench: needs the reference photo {} (the reference folder beside the repository): {e}", photo.display());
            std::process::exit(1);
        }
    };
    let palm_in = warp(&img, &letterbox(&img), 192);
    let palms = det.palms(&img).expect("palms");
    let region = hand_region(palms.first().expect("a palm in image_1"));
    let lm_in = warp(&img, &region, 224);
    let mut g = c.benchmark_group("detect");
    g.sample_size(20);
    // The sampling before each pass: the letterbox (its bars black) and a turned hand crop.
    g.bench_function("letterbox warp (192 px)", |b| b.iter(|| black_box(warp(&img, &letterbox(&img), 192))));
    g.bench_function("hand warp (224 px)", |b| b.iter(|| black_box(warp(&img, &region, 224))));
    g.bench_function("palm model (192 px)", |b| b.iter(|| black_box(det.run_palm(&palm_in).unwrap())));
    g.bench_function("landmark model full (224 px)", |b| b.iter(|| black_box(det.run_landmark(&lm_in).unwrap())));
    g.bench_function("palm + landmarks, 1920x1080 photo (warps included)", |b| b.iter(|| black_box(det.detect(&img).unwrap())));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
