//! 2D keypoint files: the CMU `hand_labels` JSON (`{"hand_pts": [[u, v, c] x 21],
//! "is_left": 0}`) and OpenPose's output JSON (`people[0].hand_right_keypoints_2d`, flat
//! `x, y, c` triples; the left hand when no right hand is there).

use crate::error::{Error, Result};
use crate::keypoints::NUM_KEYPOINTS;
use std::path::Path;

/// The largest keypoint coordinate a file may hold (pixels).
pub const MAX_PIXELS: f64 = 1e6;

/// 21 image keypoints in OpenPose order with a confidence each (0 = missing).
#[derive(Clone, Debug, PartialEq)]
pub struct Keypoints2d {
    /// `(u, v)` in pixels, u right, v down.
    pub points: [[f64; 2]; NUM_KEYPOINTS],
    /// Confidence or visibility in `[0, 1]`; 0 marks a missing keypoint.
    pub confidence: [f64; NUM_KEYPOINTS],
    /// Whether the hand is a left hand.
    pub is_left: bool,
    /// Each keypoint's relative depth where a detector gave one (the landmark model's z:
    /// pixels, as the points, larger is farther, any common offset). A mirror in `u` leaves
    /// it as it is. No keypoint file holds it.
    pub depth: Option<[f64; NUM_KEYPOINTS]>,
}

impl Keypoints2d {
    /// The other side's reading of the same keypoints: a hand of the other side, seen
    /// from its other face, casts them, and its depths are these depths mirrored.
    pub fn other_reading(&self) -> Keypoints2d {
        Keypoints2d { is_left: !self.is_left, depth: self.depth.map(|d| d.map(|z| -z)), ..self.clone() }
    }

    /// The same keypoints mirrored about the vertical line `u = 0` (`u` becomes `-u`), as a
    /// right-hand model sees a left hand.
    pub fn mirrored(&self) -> Keypoints2d {
        Keypoints2d { points: self.points.map(|p| crate::mirror::Mirror(true).point2(p)), is_left: !self.is_left, ..self.clone() }
    }

    /// The keypoints as the right-hand model sees them: mirrored (see
    /// [`Keypoints2d::mirrored`]) when they are a left hand's, as they are otherwise.
    pub fn as_right(&self) -> Keypoints2d {
        if self.is_left { self.mirrored() } else { self.clone() }
    }

    /// The number of keypoints with a positive confidence.
    pub fn visible(&self) -> usize {
        self.confidence.iter().filter(|&&c| c > 0.0).count()
    }

    /// Reads either format from a file.
    pub fn read(path: &Path) -> Result<Keypoints2d> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::format(path, format!("not valid JSON (line {}, column {}): {e}", e.line(), e.column())))?;
        Self::from_json(&v).map_err(|m| Error::format(path, m))
    }

    /// The CMU hand_labels JSON of these keypoints (`hand_pts` as `[u, v, confidence]`,
    /// `is_left` as 0 or 1): what [`Keypoints2d::from_json`] reads back.
    pub fn to_json(&self) -> serde_json::Value {
        let pts: Vec<[f64; 3]> = self.points.iter().zip(&self.confidence).map(|(p, c)| [p[0], p[1], *c]).collect();
        serde_json::json!({"hand_pts": pts, "is_left": self.is_left as u8})
    }

    /// Writes [`Keypoints2d::to_json`] to a file, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        Ok(wildhand_io::write_atomic(path, (self.to_json().to_string() + "\n").as_bytes())?)
    }

    /// Reads either format from parsed JSON.
    pub fn from_json(v: &serde_json::Value) -> std::result::Result<Keypoints2d, String> {
        if let Some(pts) = v.get("hand_pts") {
            let rows = pts.as_array().ok_or("'hand_pts' is not a list")?;
            if rows.len() != NUM_KEYPOINTS {
                return Err(format!("'hand_pts' has {} keypoints, expected 21", rows.len()));
            }
            let mut k = Keypoints2d { points: [[0.0; 2]; NUM_KEYPOINTS], confidence: [0.0; NUM_KEYPOINTS], depth: None, is_left: false };
            for (i, r) in rows.iter().enumerate() {
                let r = r.as_array().filter(|r| r.len() >= 2).ok_or(format!("'hand_pts'[{i}] is not [u, v, c]"))?;
                let num = |j: usize| r.get(j).and_then(|x| x.as_f64());
                let (u, vv) = (num(0).ok_or(format!("'hand_pts'[{i}][0] is not a number"))?, num(1).ok_or(format!("'hand_pts'[{i}][1] is not a number"))?);
                let c = if r.len() > 2 { num(2).ok_or(format!("'hand_pts'[{i}][2] is not a number"))? } else { 1.0 };
                k.set(i, u, vv, c)?;
            }
            k.is_left = match v.get("is_left") {
                None | Some(serde_json::Value::Null) => false,
                Some(x) => x.as_bool().or_else(|| x.as_f64().map(|f| f != 0.0)).ok_or("'is_left' is not 0/1")?,
            };
            return Ok(k);
        }
        if let Some(people) = v.get("people") {
            let first = people.as_array().and_then(|p| p.first()).ok_or("'people' is empty: no hand detected")?;
            let nonempty = |key: &str| first.get(key).and_then(|a| a.as_array()).filter(|a| a.iter().any(|x| x.as_f64().is_some_and(|f| f != 0.0)));
            let (arr, is_left) = match (nonempty("hand_right_keypoints_2d"), nonempty("hand_left_keypoints_2d")) {
                (Some(a), _) => (a, false),
                (None, Some(a)) => (a, true),
                _ => return Err("people[0] has no hand_right_keypoints_2d or hand_left_keypoints_2d".into()),
            };
            if arr.len() != 3 * NUM_KEYPOINTS {
                return Err(format!("hand keypoints hold {} numbers, expected 63 (21 x, y, c triples)", arr.len()));
            }
            let mut k = Keypoints2d { points: [[0.0; 2]; NUM_KEYPOINTS], confidence: [0.0; NUM_KEYPOINTS], depth: None, is_left };
            for i in 0..NUM_KEYPOINTS {
                let n = |j: usize| arr[3 * i + j].as_f64().ok_or(format!("keypoint {i} is not numeric"));
                k.set(i, n(0)?, n(1)?, n(2)?)?;
            }
            return Ok(k);
        }
        Err("neither CMU hand_labels ('hand_pts') nor OpenPose ('people') keypoints".into())
    }

    fn set(&mut self, i: usize, u: f64, v: f64, c: f64) -> std::result::Result<(), String> {
        if !(u.is_finite() && v.is_finite() && c.is_finite()) {
            return Err(format!("keypoint {i} is not finite"));
        }
        // No photo is a million pixels across: such a coordinate is a broken file, and it
        // would make every later stage's numbers meaningless.
        if u.abs() > MAX_PIXELS || v.abs() > MAX_PIXELS {
            return Err(format!("keypoint {i} is at ({u:?}, {v:?}), beyond {MAX_PIXELS:?} pixels"));
        }
        self.points[i] = [u, v];
        self.confidence[i] = c.clamp(0.0, 1.0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_both_formats() {
        let pts: Vec<[f64; 3]> = (0..21).map(|i| [i as f64, 2.0 * i as f64, if i == 3 { 0.0 } else { 1.0 }]).collect();
        let cmu = serde_json::json!({"hand_pts": pts, "is_left": 1, "head_size": 40.0});
        let k = Keypoints2d::from_json(&cmu).unwrap();
        assert!(k.is_left);
        assert_eq!(k.points[5], [5.0, 10.0]);
        assert_eq!(k.visible(), 20);
        let flat: Vec<f64> = pts.iter().flatten().copied().collect();
        let op = serde_json::json!({"version": 1.3, "people": [{"hand_left_keypoints_2d": vec![0.0; 63], "hand_right_keypoints_2d": flat}]});
        let k2 = Keypoints2d::from_json(&op).unwrap();
        assert!(!k2.is_left);
        assert_eq!(k2.points, k.points);
        assert_eq!(k2.mirrored().points[5], [-5.0, 10.0]);
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let e = Keypoints2d::from_json(&serde_json::json!({"hand_pts": [[1, 2, 1]]})).unwrap_err();
        assert!(e.contains("1 keypoints, expected 21"), "{e}");
        let e = Keypoints2d::from_json(&serde_json::json!({"people": []})).unwrap_err();
        assert!(e.contains("no hand detected"), "{e}");
        let e = Keypoints2d::from_json(&serde_json::json!({"x": 1})).unwrap_err();
        assert!(e.contains("neither"), "{e}");
    }
}
