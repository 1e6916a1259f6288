//! The detection file: a CMU keypoint file of the first hand that every keypoint reader
//! takes, every hand in `hands`, and a round trip through its text.

use wildhand_detect::json::DetectionFile;
use wildhand_detect::pipeline::{Hand, Region};

fn hand(k: f64, left: bool) -> Hand {
    Hand {
        keypoints: std::array::from_fn(|i| [k + i as f64, 2.0 * i as f64]),
        depth: std::array::from_fn(|i| -(i as f64)),
        world: std::array::from_fn(|i| [0.001 * i as f64, 0.0, 0.01]),
        presence: 0.9,
        palm_score: 0.7,
        is_left: left,
        handedness: if left { 0.1 } else { 0.95 },
        region: Region { cx: 10.0, cy: 20.0, w: 30.0, h: 30.0, rotation: 0.5 },
    }
}

#[test]
fn the_file_is_the_first_hands_cmu_file_with_every_hand() {
    let f = DetectionFile::new(&[hand(100.0, true), hand(300.0, false)]);
    let text = serde_json::to_string(&f).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // A keypoint reader takes it as the first hand's CMU file.
    let k = wildhand_model::keypoint_file::Keypoints2d::from_json(&v).unwrap();
    assert_eq!((k.points[3], k.is_left), ([103.0, 6.0], true));
    assert!((k.confidence[0] - 0.9).abs() < 1e-6);
    assert_eq!(v["hands"].as_array().unwrap().len(), 2);
    assert_eq!(v["hands"][1]["is_left"], 0);
    assert_eq!(v["region"]["size"], 30.0);
    // The scores are the model's f32, widened exactly.
    assert_eq!(v["presence"].as_f64().unwrap(), 0.9f32 as f64);
    let back: DetectionFile = serde_json::from_str(&text).unwrap();
    assert_eq!((back.hands.len(), back.first.as_ref().map(|h| h.is_left)), (2, Some(1)));
    let most = back.hands.iter().zip(&f.hands).flat_map(|(a, b)| a.world.iter().flatten().zip(b.world.iter().flatten())).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(most < 1e-15, "{most}");
    // No hand: only `hands`, empty.
    assert_eq!(serde_json::to_string(&DetectionFile::new(&[])).unwrap(), r#"{"hands":[]}"#);
}
