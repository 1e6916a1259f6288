//! Any JSON as CMU hand_labels / OpenPose keypoints.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) {
        let _ = wildhand_model::keypoint_file::Keypoints2d::from_json(&v);
    }
});
