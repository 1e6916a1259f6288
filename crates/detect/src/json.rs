//! The detector's file: `wildhand detect`'s JSON and the records `wildhand.detect` (Python)
//! gives, one typed shape. It is a CMU `hand_labels` file (`hand_pts`, `is_left`) of the
//! most confident hand, which every keypoint reader takes, with every hand in `hands` and
//! what the landmark model said of each.

use crate::pipeline::Hand;
use serde::{Deserialize, Serialize};

/// The region the landmark model looked at.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionRecord {
    /// Centre x, pixels.
    pub cx: f64,
    /// Centre y, pixels.
    pub cy: f64,
    /// Rotation, radians.
    pub rotation: f64,
    /// Side, pixels.
    pub size: f64,
}

/// One detected hand. The fields are in name order, so the file reads as before.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandRecord {
    /// The landmark model's relative depth of each keypoint (its units).
    pub depth: Vec<f64>,
    /// The 21 keypoints as `[u, v, confidence]` (pixels; the confidence is the presence).
    pub hand_pts: Vec<[f64; 3]>,
    /// The handedness score (above 0.5: a right hand; the model's f32, widened).
    pub handedness: f64,
    /// 1 for a left hand, 0 for a right one (CMU's convention).
    pub is_left: u8,
    /// The palm detector's score.
    pub palm_score: f64,
    /// The landmark model's hand presence.
    pub presence: f64,
    /// The region it looked at.
    pub region: RegionRecord,
    /// The world landmarks (metres, the image's axes).
    pub world: Vec<[f64; 3]>,
}

impl From<&Hand> for HandRecord {
    fn from(h: &Hand) -> HandRecord {
        HandRecord {
            depth: h.depth.to_vec(),
            hand_pts: h.keypoints.iter().map(|p| [p[0], p[1], h.presence as f64]).collect(),
            handedness: h.handedness as f64,
            is_left: h.is_left as u8,
            palm_score: h.palm_score as f64,
            presence: h.presence as f64,
            region: RegionRecord { cx: h.region.cx, cy: h.region.cy, rotation: h.region.rotation, size: h.region.w },
            world: h.world.to_vec(),
        }
    }
}

/// A photo's detection file: the first hand's record at the top (a CMU file of it; absent
/// when none was found) and every hand in `hands`, most confident palm first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectionFile {
    /// The most confident hand.
    #[serde(flatten)]
    pub first: Option<HandRecord>,
    /// Every hand.
    pub hands: Vec<HandRecord>,
}

impl DetectionFile {
    /// The file of `hands`.
    pub fn new(hands: &[Hand]) -> DetectionFile {
        let hands: Vec<HandRecord> = hands.iter().map(HandRecord::from).collect();
        DetectionFile { first: hands.first().cloned(), hands }
    }
}
