//! Milliseconds per operator kind for the palm and landmark models on a reference photo,
//! each model planned once and warmed up first:
//! `cargo run --release -p wildhand-detect --example prof [-- --by-shape]`
//! (`RAYON_NUM_THREADS=1` for one thread).
use wildhand_detect::interp::Model;
use wildhand_detect::pipeline::{letterbox, warp};
use wildhand_detect::tflite::Graph;

fn main() {
    let by_shape = std::env::args().any(|a| a == "--by-shape");
    let dir = wildhand_detect::models::default_dir();
    let photo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild/image_1.jpg");
    let img = image::open(photo).expect("reference photo").to_rgb8();
    for (file, size) in [("palm_detection_full.tflite", 192), ("hand_landmark_full.tflite", 224)] {
        let g = Graph::parse(&std::fs::read(dir.join(file)).expect("run `wildhand detector fetch`")).expect("model");
        let model = Model::new(g).expect("plan");
        let x = warp(&img, &letterbox(&img), size);
        for _ in 0..3 {
            model.run(std::slice::from_ref(&x)).expect("run");
        }
        let mut total = std::collections::BTreeMap::<String, f64>::new();
        let reps = 20;
        for _ in 0..reps {
            for (k, v) in model.run_profiled(std::slice::from_ref(&x), by_shape).expect("run").1 {
                *total.entry(k).or_default() += v / reps as f64;
            }
        }
        let all: f64 = total.values().sum();
        println!("{file}: {:.1} ms, {} operators run as {} steps", all * 1e3, model.graph().nodes.len(), model.steps());
        let mut rows: Vec<_> = total.iter().collect();
        rows.sort_by(|a, b| b.1.total_cmp(a.1));
        for (k, t) in rows.iter().take(30) {
            println!("  {:6.3} ms  {k}", *t * 1e3);
        }
    }
}
