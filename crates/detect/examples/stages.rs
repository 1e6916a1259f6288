//! Where a photo's detection spends its time (opening the models, decoding the photo, the
//! single pass, the search) and what the search looks at: the single pass's palms (with the
//! landmark model's presence score in each one's hand region), its near-misses and the
//! zoomed tiles chosen from them.
//! `cargo run --release -p wildhand-detect --example stages -- PHOTO`.
fn main() {
    let photo = std::env::args().nth(1).expect("a photo");
    let t = std::time::Instant::now();
    let det = wildhand_detect::Detector::open(&wildhand_detect::models::default_dir(), false).expect("models");
    let open = t.elapsed();
    let t = std::time::Instant::now();
    let img = image::open(&photo).expect("photo").to_rgb8();
    let decode = t.elapsed();
    let t = std::time::Instant::now();
    let (found, near) = det.first_pass(&img).expect("pass");
    let first = t.elapsed();
    let t = std::time::Instant::now();
    let hands = det.detect_searching(&img, 1).expect("detect");
    let search = t.elapsed();
    let looked: Vec<_> = found.iter().map(wildhand_detect::pipeline::hand_region).collect();
    for r in wildhand_detect::pipeline::zoom_regions(&near, &looked, det.options.zoom, det.options.zoom_tiles) {
        println!("  zoom tile at ({:.0}, {:.0}) side {:.0}", r.cx, r.cy, r.w);
    }
    for (k, f) in found.iter().enumerate() {
        let h = det.landmarks(&img, &wildhand_detect::pipeline::hand_region(f), f.score).expect("landmarks");
        println!(
            "  palm {k}: score {:.3} at ({:.0}, {:.0}) side {:.0}, presence there {:.3}",
            f.score,
            (f.bbox[0] + f.bbox[2]) / 2.0,
            (f.bbox[1] + f.bbox[3]) / 2.0,
            f.bbox[2] - f.bbox[0],
            h.presence
        );
    }
    for (k, n) in near.iter().enumerate().take(12) {
        println!("  near-miss {k}: score {:.3} at ({:.0}, {:.0}) side {:.0}", n.score, (n.bbox[0] + n.bbox[2]) / 2.0, (n.bbox[1] + n.bbox[3]) / 2.0, n.bbox[2] - n.bbox[0]);
    }
    for h in &hands {
        println!("  hand at ({:.0}, {:.0}) presence {:.2}", h.keypoints[9][0], h.keypoints[9][1], h.presence);
    }
    for f in ["palm_detection_full.tflite", "hand_landmark_full.tflite"] {
        let t = std::time::Instant::now();
        let bytes = std::fs::read(wildhand_detect::models::default_dir().join(f)).unwrap();
        let read = t.elapsed();
        let t = std::time::Instant::now();
        let g = wildhand_detect::tflite::Graph::parse(&bytes).unwrap();
        let parse = t.elapsed();
        let t = std::time::Instant::now();
        let _m = wildhand_detect::interp::Model::new(g).unwrap();
        println!("{f}: {} bytes, read {read:?}, parse {parse:?}, plan {:?}", bytes.len(), t.elapsed());
    }
    println!("open {open:?}, decode {decode:?}, first pass {first:?} ({} palms, {} near-misses), detect_searching {search:?} ({} hands)", found.len(), near.len(), hands.len());
}
