//! `labels.jsonl`, the one label file of this project's folders (`wildhand synth`,
//! `wildhand crop`, `wildhand synth-keypoints`): one JSON object a line, read and written
//! here only. Keys: `image` (relative to the folder; absent for keypoints alone), `mask`,
//! `visible_mask`, `joints2d` (21 x [u, v] pixels), `visible` (21 flags or confidences),
//! `joints3d` (21 x [x, y, z] metres), the hand's parameters and weak camera (`betas`,
//! `pose`, `rot`, `t`, `s`), `is_left`, `intrinsics` ([fx, fy, cx, cy]), for photo-like renders `joints3d_cam` (21 x [x, y, z]
//! metres in the camera's frame) and `K` (3x3), and, for crops, the
//! `source` sample and whether it was `mirrored`, and, for held-out keypoint sets, the
//! noisy keypoints' relative `depth`, the noise-free `truth2d` and whether the pose is
//! `natural`. Unknown keys are ignored, so a line may carry more.

use crate::{Error, K, Result};
use serde::{Deserialize, Deserializer, Serialize};
use std::path::Path;
use wildhand_model::keypoint_file::{Keypoints2d, MAX_PIXELS};

/// One line of `labels.jsonl`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelLine {
    /// The image, relative to the folder (empty: keypoints alone).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub image: String,
    /// The hand's full silhouette (relative path).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// The visible hand pixels, when the image has occluders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visible_mask: Option<String>,
    /// 21 keypoints, image pixels, OpenPose order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints2d: Option<Vec<[f64; 2]>>,
    /// A confidence per keypoint (flags are read as 0 or 1); absent: all visible.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "confidences")]
    pub visible: Option<Vec<f64>>,
    /// 21 keypoints, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints3d: Option<Vec<[f64; 3]>>,
    /// Shape coefficients.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub betas: Option<Vec<f64>>,
    /// Pose coefficients.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<Vec<f64>>,
    /// The weak camera's rotation R (axis-angle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rot: Option<[f64; 3]>,
    /// Its translation (pixels).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<[f64; 2]>,
    /// Its scale (pixels per metre).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s: Option<f64>,
    /// A left hand.
    #[serde(default)]
    pub is_left: bool,
    /// The landmark model's relative depth of each keypoint, as a detector would report it
    /// (pixels, as `joints2d`; larger is farther; any common offset), where the line has it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<Vec<f64>>,
    /// Pinhole intrinsics `[fx, fy, cx, cy]` of the image.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<[f64; 4]>,
    /// 21 keypoints in the camera's frame (metres, OpenCV axes: x right, y down, z
    /// forward), whose pinhole projections are `joints2d`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints3d_cam: Option<Vec<[f64; 3]>>,
    /// The 3x3 intrinsic matrix of that camera (row-major).
    #[serde(default, skip_serializing_if = "Option::is_none", rename = "K")]
    pub k: Option<[[f64; 3]; 3]>,
    /// The sample a crop was cut from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// The noise-free keypoints, where `joints2d` holds noisy ones (a held-out keypoint
    /// set's line, `wildhand synth-keypoints`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth2d: Option<Vec<[f64; 2]>>,
    /// Whether the pose was drawn from the natural prior (a held-out keypoint set's line).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub natural: Option<bool>,
    /// Whether a crop was mirrored, or a photo-like render is its hand's render mirrored
    /// (its parameters and weak camera are then the unmirrored hand's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirrored: Option<bool>,
}

fn confidences<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Option<Vec<f64>>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Flag {
        Bool(bool),
        Num(f64),
    }
    let v: Option<Vec<Flag>> = Option::deserialize(d)?;
    Ok(v.map(|v| {
        v.into_iter()
            .map(|f| {
                if let Flag::Bool(b) = f {
                    b as u8 as f64
                } else if let Flag::Num(x) = f {
                    x
                } else {
                    0.0
                }
            })
            .collect()
    }))
}

impl LabelLine {
    /// Parses one line and checks it: keypoint lists of 21, finite numbers.
    pub fn parse(line: &str) -> std::result::Result<LabelLine, String> {
        let l: LabelLine = serde_json::from_str(line).map_err(|e| e.to_string())?;
        if l.truth2d.as_ref().is_some_and(|j| j.len() != K || !j.iter().flatten().all(|x| x.is_finite())) {
            return Err("'truth2d' must hold 21 finite points".into());
        }
        if l.joints2d.as_ref().is_some_and(|j| j.len() != K) || l.joints3d.as_ref().is_some_and(|j| j.len() != K) || l.visible.as_ref().is_some_and(|v| v.len() != K) {
            return Err("keypoint lists must hold 21 points".into());
        }
        let vis = l.confidences();
        let finite2 = l.joints2d.iter().flatten().zip(&vis).all(|(p, c)| *c <= 0.0 || p.iter().all(|x| x.is_finite()));
        let finite3 = l.joints3d.iter().flatten().flatten().all(|x| x.is_finite());
        if !finite2 || !finite3 || !vis.iter().all(|c| c.is_finite()) {
            return Err("a keypoint is not a finite number".into());
        }
        // Numbers of a real hand in a real image; anything else is a broken line.
        let within = |key: &str, v: &[f64], limit: f64| match v.iter().find(|x| x.abs() > limit) {
            Some(x) => Err(format!("'{key}' holds {x:?}, beyond {limit:?}")),
            None => Ok(()),
        };
        let seen: Vec<f64> = l.joints2d.iter().flatten().zip(&vis).filter(|(_, c)| **c > 0.0).flat_map(|(p, _)| *p).collect();
        within("joints2d", &seen, MAX_PIXELS)?;
        if let Some(d) = &l.depth {
            if d.len() != K || !d.iter().all(|z| z.is_finite()) {
                return Err("'depth' must hold 21 finite numbers".into());
            }
            within("depth", d, MAX_PIXELS)?;
        }
        within("joints3d", &l.joints3d.iter().flatten().flatten().copied().collect::<Vec<_>>(), 1e3)?;
        if let Some(c) = vis.iter().find(|c| !(0.0..=1.0).contains(*c)) {
            return Err(format!("'visible' holds {c:?}; confidences are from 0 to 1"));
        }
        for (key, v) in [("betas", l.betas.as_deref()), ("pose", l.pose.as_deref()), ("rot", l.rot.as_ref().map(|r| &r[..])), ("t", l.t.as_ref().map(|t| &t[..]))] {
            within(key, v.unwrap_or_default(), 1e6)?;
        }
        if let Some(s) = l.s
            && !(s > 0.0 && s <= 1e9)
        {
            return Err(format!("'s' must be a positive scale of at most 1e9 pixels per metre, not {s:?}"));
        }
        if let Some(k) = l.intrinsics
            && !(k[0] > 0.0 && k[1] > 0.0 && k.iter().all(|x| x.abs() <= 1e7))
        {
            return Err(format!("'intrinsics' [fx, fy, cx, cy] must have positive focal lengths and values of at most 1e7, not {k:?}"));
        }
        Ok(l)
    }

    /// The confidences (all 1 when absent).
    pub fn confidences(&self) -> Vec<f64> {
        self.visible.clone().unwrap_or_else(|| vec![1.0; K])
    }

    /// The visibility flags (confidence above 0).
    pub fn flags(&self) -> Vec<bool> {
        self.confidences().iter().map(|&c| c > 0.0).collect()
    }

    /// The 2D keypoints with their confidences and side, or why there are none.
    pub fn keypoints(&self) -> std::result::Result<Keypoints2d, String> {
        let j = self.joints2d.as_ref().ok_or("no 'joints2d'")?;
        let c = self.confidences();
        Ok(Keypoints2d {
            points: std::array::from_fn(|i| j[i]),
            confidence: std::array::from_fn(|i| c[i]),
            depth: self.depth.as_deref().and_then(|d| <[f64; K]>::try_from(d).ok()),
            is_left: self.is_left,
        })
    }
}

/// Every line of a `labels.jsonl` (blank lines skipped), each parsed and checked or the
/// error for that line (`path: line N: ...`), with its 0-based line number; an error only
/// when the file cannot be read.
pub fn read_lines(path: &Path) -> Result<Vec<(usize, Result<LabelLine>)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
    Ok(text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(n, line)| (n, LabelLine::parse(line).map_err(|e| Error::line(path, n + 1, e)))).collect())
}

/// Every line of a `labels.jsonl`, or the first bad line's error.
pub fn read(path: &Path) -> Result<Vec<(usize, LabelLine)>> {
    read_lines(path)?.into_iter().map(|(n, l)| l.map(|l| (n, l))).collect()
}

/// One line's JSON text (no newline).
pub fn to_line(l: &LabelLine) -> String {
    // Serialising plain numbers, strings and lists cannot fail.
    serde_json::to_string(l).unwrap_or_default()
}

/// Writes the lines atomically (a temporary file, then a rename).
pub fn write(path: &Path, lines: &[LabelLine]) -> Result<()> {
    let body: String = lines.iter().map(|l| to_line(l) + "\n").collect();
    Ok(wildhand_io::write_atomic(path, body.as_bytes())?)
}
