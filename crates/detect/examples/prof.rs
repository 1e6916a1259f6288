//! Seconds per operator kind for the palm and landmark models on a reference photo:
//! `cargo run --release -p wildhand-detect --example prof`.
use wildhand_detect::interp::run_profiled;
use wildhand_detect::pipeline::{letterbox, warp};
use wildhand_detect::tflite::Graph;

fn main() {
    let dir = wildhand_detect::models::default_dir();
    let photo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild/image_1.jpg");
    let img = image::open(photo).expect("reference photo").to_rgb8();
    for (file, size) in [("palm_detection_full.tflite", 192), ("hand_landmark_full.tflite", 224)] {
        let g = Graph::parse(&std::fs::read(dir.join(file)).expect("run `wildhand detector fetch`")).expect("model");
        let x = warp(&img, &letterbox(&img), size);
        let mut total = std::collections::BTreeMap::<String, f64>::new();
        for _ in 0..10 {
            for (k, v) in run_profiled(&g, std::slice::from_ref(&x)).expect("run").1 {
                *total.entry(k).or_default() += v / 10.0;
            }
        }
        let all: f64 = total.values().sum();
        println!("{file}: {:.1} ms: {}", all * 1e3, total.iter().map(|(k, v)| format!("{k} {:.1}", v * 1e3)).collect::<Vec<_>>().join(", "));
    }
}
