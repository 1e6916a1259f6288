//! Test clips with a known answer: a photo seen through a window that pans and zooms along
//! a known smooth path. Every frame's true keypoints are the photo's annotation carried
//! through that frame's window, so a tracker's error and jitter can be measured on a real
//! photo (`truth.jsonl`, [`TruthFrame`]).

use crate::{Error, Result};
use image::RgbImage;
use serde::{Deserialize, Serialize};
use wildhand_model::keypoint_file::Keypoints2d;

/// A window's path over a photo: its centre swings about the annotated hands' centre and its
/// size breathes about a base size, each a sine of its own period and phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClipPath {
    /// Frames.
    pub frames: usize,
    /// Frames per second.
    pub fps: f64,
    /// The clip's width (pixels).
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// The window's base height over the hands' box's longer side.
    pub zoom: f64,
    /// The centre's swing, as a share of the base window's height, in x and y.
    pub pan: [f64; 2],
    /// The window's size swings by `exp(+-zoom_swing)`.
    pub zoom_swing: f64,
    /// The periods (seconds) of the x swing, the y swing and the zoom.
    pub periods: [f64; 3],
    /// Their phases (radians).
    pub phases: [f64; 3],
}

impl Default for ClipPath {
    fn default() -> ClipPath {
        ClipPath { frames: 90, fps: 30.0, width: 640, height: 480, zoom: 3.0, pan: [0.2, 0.12], zoom_swing: 0.2, periods: [4.0, 3.0, 5.0], phases: [0.0, 1.0, 2.0] }
    }
}

/// Where a frame's window lies on the photo: its centre (photo pixels) and its scale (photo
/// pixels per clip pixel).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Window {
    /// Centre, photo pixels.
    pub centre: [f64; 2],
    /// Photo pixels per clip pixel.
    pub scale: f64,
}

impl Window {
    /// The clip point of a photo point, in a `w x h` clip.
    pub fn to_clip(&self, p: [f64; 2], w: u32, h: u32) -> [f64; 2] {
        [(p[0] - self.centre[0]) / self.scale + w as f64 / 2.0, (p[1] - self.centre[1]) / self.scale + h as f64 / 2.0]
    }

    /// The photo point of a clip point, in a `w x h` clip.
    pub fn to_photo(&self, q: [f64; 2], w: u32, h: u32) -> [f64; 2] {
        [(q[0] - w as f64 / 2.0) * self.scale + self.centre[0], (q[1] - h as f64 / 2.0) * self.scale + self.centre[1]]
    }
}

/// One annotated hand in a frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthHand {
    /// Whether it is a left hand.
    pub is_left: bool,
    /// The 21 keypoints (clip pixels, OpenPose order).
    pub points: Vec<[f64; 2]>,
    /// Whether each is annotated.
    pub visible: Vec<bool>,
    /// The 21 keypoints in the camera's frame (metres, OpenCV axes), for a rendered clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints3d: Option<Vec<[f64; 3]>>,
}

/// One line of `truth.jsonl`: a frame's window and its true keypoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    /// The frame's number (from 0).
    pub frame: usize,
    /// Its time (seconds).
    pub time: f64,
    /// Its window on the photo.
    pub window: Window,
    /// The annotated hands.
    pub hands: Vec<TruthHand>,
}

impl ClipPath {
    /// Checks the path's numbers; the error names the setting.
    pub fn check(&self) -> Result<()> {
        let bad = |what: &str, v: f64| Err(Error::Invalid(format!("{what} {v} is out of range")));
        if self.frames == 0 || self.frames > 100_000 {
            return bad("frames", self.frames as f64);
        }
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 1000.0) {
            return bad("fps", self.fps);
        }
        if !(16..=8192).contains(&self.width) || !(16..=8192).contains(&self.height) {
            return Err(Error::Invalid(format!("size {}x{}: each side must be 16 to 8192 pixels", self.width, self.height)));
        }
        if !(self.zoom.is_finite() && self.zoom > 0.5 && self.zoom < 100.0) {
            return bad("zoom", self.zoom);
        }
        if !(self.zoom_swing.is_finite() && self.zoom_swing.abs() < 2.0) {
            return bad("zoom_swing", self.zoom_swing);
        }
        for v in self.pan {
            if !(v.is_finite() && v.abs() < 2.0) {
                return bad("pan", v);
            }
        }
        for v in self.periods {
            if !(v.is_finite() && v > 0.0) {
                return bad("periods", v);
            }
        }
        if self.phases.iter().any(|v| !v.is_finite()) {
            return Err(Error::Invalid("the phases must be finite".into()));
        }
        Ok(())
    }

    /// The window of frame `k` around hands whose keypoint box has centre `centre` and
    /// longer side `side` (photo pixels).
    pub fn window(&self, k: usize, centre: [f64; 2], side: f64) -> Window {
        let t = k as f64 / self.fps;
        let wave = |i: usize| (2.0 * std::f64::consts::PI * t / self.periods[i] + self.phases[i]).sin();
        let base = side * self.zoom / self.height as f64;
        let h = base * self.height as f64;
        Window { centre: [centre[0] + self.pan[0] * h * wave(0), centre[1] + self.pan[1] * h * wave(1)], scale: base * (self.zoom_swing * wave(2)).exp() }
    }
}

/// The centre and longer side of the box of every annotated keypoint of `hands`.
pub fn hands_box(hands: &[Keypoints2d]) -> Result<([f64; 2], f64)> {
    let b = wildhand_model::keypoints::tight_box(hands.iter().flat_map(|h| h.points.iter().zip(&h.confidence).filter(|(_, c)| **c > 0.0).map(|(p, _)| *p)));
    if b[0] > b[2] {
        return Err(Error::Invalid("the annotation has no visible keypoint".into()));
    }
    Ok(([(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0], (b[2] - b[0]).max(b[3] - b[1]).max(8.0)))
}

/// Frame `k` of the clip: the photo seen through the window (bilinear, averaged over
/// `ceil(scale)^2` samples a pixel when the window shrinks the photo; black beyond its
/// edge), and its truth.
pub fn frame(photo: &RgbImage, hands: &[Keypoints2d], path: &ClipPath, k: usize) -> Result<(RgbImage, TruthFrame)> {
    let (centre, side) = hands_box(hands)?;
    let win = path.window(k, centre, side);
    let (w, h) = (path.width, path.height);
    let ss = win.scale.ceil().max(1.0) as u32;
    let mut img = RgbImage::new(w, h);
    let (pw, ph) = (photo.width() as i64, photo.height() as i64);
    let px = |x: i64, y: i64| -> [f64; 3] {
        if x < 0 || y < 0 || x >= pw || y >= ph {
            return [0.0; 3];
        }
        let p = photo.get_pixel(x as u32, y as u32).0;
        [p[0] as f64, p[1] as f64, p[2] as f64]
    };
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0; 3];
            for sy in 0..ss {
                for sx in 0..ss {
                    let q = [x as f64 + (sx as f64 + 0.5) / ss as f64, y as f64 + (sy as f64 + 0.5) / ss as f64];
                    // Pixel (i, j) covers [i, i + 1): its centre is at i + 0.5.
                    let p = win.to_photo(q, w, h);
                    let (u, v) = (p[0] - 0.5, p[1] - 0.5);
                    let (u0, v0) = (u.floor(), v.floor());
                    let (fu, fv) = (u - u0, v - v0);
                    let (i, j) = (u0 as i64, v0 as i64);
                    let (a, b, c, d) = (px(i, j), px(i + 1, j), px(i, j + 1), px(i + 1, j + 1));
                    for ch in 0..3 {
                        acc[ch] += (1.0 - fv) * ((1.0 - fu) * a[ch] + fu * b[ch]) + fv * ((1.0 - fu) * c[ch] + fu * d[ch]);
                    }
                }
            }
            let n = (ss * ss) as f64;
            img.put_pixel(x, y, image::Rgb(acc.map(|a| (a / n).round().clamp(0.0, 255.0) as u8)));
        }
    }
    let hands = hands
        .iter()
        .map(|hk| TruthHand { is_left: hk.is_left, points: hk.points.iter().map(|p| win.to_clip(*p, w, h)).collect(), visible: hk.confidence.iter().map(|c| *c > 0.0).collect(), joints3d: None })
        .collect();
    Ok((img, TruthFrame { frame: k, time: k as f64 / path.fps, window: win, hands }))
}

/// Frame `k` of a rendered clip ([`wildhand_render::motion::Motion`]) and its truth: the
/// true keypoints in the frame (a keypoint outside it is not visible) and in the camera's
/// frame. Its window is the whole frame.
pub fn rendered_frame(motion: &wildhand_render::motion::Motion, model: &wildhand_model::HandModel<f64>, k: usize, fps: f64) -> Result<(RgbImage, TruthFrame)> {
    let p = motion.frame(model, k).map_err(|e| Error::Invalid(format!("frame {k}: {e}")))?;
    let (w, h) = (p.image.width() as f64, p.image.height() as f64);
    let visible = p.joints2d.iter().map(|q| q[0] >= 0.0 && q[1] >= 0.0 && q[0] < w && q[1] < h).collect();
    let joints3d = p.pinhole.as_ref().map(|t| t.joints.to_vec());
    let hand = TruthHand { is_left: p.is_left, points: p.joints2d.to_vec(), visible, joints3d };
    Ok((p.image, TruthFrame { frame: k, time: k as f64 / fps, window: Window { centre: [w / 2.0, h / 2.0], scale: 1.0 }, hands: vec![hand] }))
}

/// Reads `truth.jsonl`: one [`TruthFrame`] a line; the error names the file and line.
pub fn read_truth(path: &std::path::Path) -> Result<Vec<TruthFrame>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
    let mut out = vec![];
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: TruthFrame = serde_json::from_str(line).map_err(|e| Error::Invalid(format!("{}:{}: {e}", path.display(), i + 1)))?;
        if f.hands.iter().any(|h| h.points.len() != 21 || h.visible.len() != 21 || h.points.iter().flatten().any(|v| !v.is_finite())) {
            return Err(Error::Invalid(format!("{}:{}: a hand needs 21 finite points and 21 visibility flags", path.display(), i + 1)));
        }
        out.push(f);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_maps_photo_points_and_back() {
        let w = Window { centre: [812.5, 301.0], scale: 0.37 };
        let p = [790.0, 333.3];
        let q = w.to_clip(p, 640, 480);
        let back = w.to_photo(q, 640, 480);
        assert!((back[0] - p[0]).abs() < 1e-9 && (back[1] - p[1]).abs() < 1e-9);
        // The window's centre is the clip's centre.
        assert_eq!(w.to_clip(w.centre, 640, 480), [320.0, 240.0]);
    }

    #[test]
    fn a_frame_shows_the_photo_where_the_truth_says() {
        // A black photo with one white pixel at (60, 40): its centre is (60.5, 40.5).
        let mut photo = RgbImage::new(120, 80);
        photo.put_pixel(60, 40, image::Rgb([255, 255, 255]));
        let mut k = Keypoints2d { points: [[60.5, 40.5]; 21], confidence: [1.0; 21], depth: None, is_left: false };
        k.points[1] = [50.5, 30.5];
        k.points[2] = [70.5, 50.5];
        // The box's side is 20 px; at zoom 0.8 the window is 16 photo px tall in a 32 px
        // clip: two clip pixels a photo pixel.
        let path = ClipPath { frames: 3, width: 64, height: 32, zoom: 0.8, pan: [0.1, 0.05], zoom_swing: 0.0, ..Default::default() };
        for f in 0..3 {
            let (img, truth) = frame(&photo, std::slice::from_ref(&k), &path, f).unwrap();
            let p = truth.hands[0].points[0];
            // The brightest clip pixel is the one under the carried point.
            let (mut best, mut at) = (0u8, (0, 0));
            for (x, y, px) in img.enumerate_pixels() {
                if px.0[0] > best {
                    best = px.0[0];
                    at = (x, y);
                }
            }
            assert!((at.0 as f64 + 0.5 - p[0]).abs() <= 1.0 && (at.1 as f64 + 0.5 - p[1]).abs() <= 1.0, "frame {f}: brightest {at:?}, truth {p:?}");
            assert!(best > 100);
        }
    }
}
