//! Milliseconds per operator kind for the palm and landmark models on a reference photo,
//! each model planned once and warmed up first:
//! `cargo run --release -p wildhand-detect --example prof [-- --by-shape] [--scaling]`
//! (`RAYON_NUM_THREADS=1` for one thread).
//!
//! With `--scaling`, each model runs in turn on a 1-thread and a 2-thread pool, 55 times
//! each after 5 warm-ups, and every operator's two medians and their ratio are printed,
//! the operators that lose most against a perfect halving first: the two are measured in
//! the same seconds, so a busy or slow stretch of the machine slows both alike.
use std::collections::BTreeMap;
use wildhand_detect::interp::{Model, Value};
use wildhand_detect::pipeline::{letterbox, warp};
use wildhand_detect::tflite::Graph;
use wildhand_detect::timing::median;

/// Per-operator milliseconds on 1 and 2 threads, interleaved run by run.
fn scaling(model: &Model, x: &Value, by_shape: bool) {
    let pools = [1, 2].map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("threads"));
    let mut ops = [BTreeMap::<String, Vec<f64>>::new(), BTreeMap::new()];
    let mut wall = [vec![], vec![]];
    for rep in 0..60 {
        for (k, pool) in pools.iter().enumerate() {
            let t = std::time::Instant::now();
            let prof = pool.install(|| model.run_profiled(std::slice::from_ref(x), by_shape).expect("run").1);
            if rep >= 5 {
                wall[k].push(t.elapsed().as_secs_f64() * 1e3);
                for (op, s) in prof {
                    ops[k].entry(op).or_default().push(s * 1e3);
                }
            }
        }
    }
    let [one, two] = wall.map(median);
    println!("  whole run: 1 thread {one:.2} ms, 2 threads {two:.2} ms, {:.2}x", one / two);
    let mut rows: Vec<(&String, f64, f64)> = ops[0].iter().map(|(k, v)| (k, median(v.clone()), median(ops[1][k].clone()))).collect();
    rows.sort_by(|a, b| (b.2 - b.1 / 2.0).total_cmp(&(a.2 - a.1 / 2.0)));
    println!("  {:>8} {:>8} {:>6} {:>8}  operator (lost: 2-thread ms over half the 1-thread ms)", "1 thread", "2", "x", "lost");
    for (k, a, b) in rows.iter().take(25) {
        println!("  {a:8.3} {b:8.3} {:6.2} {:8.3}  {k}", a / b, b - a / 2.0);
    }
}

fn main() {
    let by_shape = std::env::args().any(|a| a == "--by-shape");
    let compare = std::env::args().any(|a| a == "--scaling");
    let dir = wildhand_detect::models::default_dir();
    let photo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild/image_1.jpg");
    let img = image::open(photo).expect("reference photo").to_rgb8();
    for (file, size) in [("palm_detection_full.tflite", 192), ("hand_landmark_full.tflite", 224)] {
        let g = Graph::parse(&std::fs::read(dir.join(file)).expect("run `wildhand detector fetch`")).expect("model");
        let model = Model::new(g).expect("plan");
        let x = warp(&img, &letterbox(&img), size);
        if compare {
            println!("{file}:");
            scaling(&model, &x, by_shape);
            continue;
        }
        for _ in 0..3 {
            model.run(std::slice::from_ref(&x)).expect("run");
        }
        let mut total = BTreeMap::<String, f64>::new();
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
