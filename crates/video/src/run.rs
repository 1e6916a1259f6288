//! A clip's hands, frame by frame: tracked ([`Mode::Track`]: the landmarks of one frame give
//! the next frame's region, the 2D keypoints and the hand's parameters are smoothed with
//! One-Euro filters, and each fit starts from the frame before) or each frame treated as a
//! new photo ([`Mode::PerFrame`], the baseline).

use crate::filter::{OneEuro, OneEuroSettings};
use crate::track::{box_side, region_from_landmarks};
use crate::{Error, Result};
use image::RgbImage;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use wildhand_detect::{Detector, Hand, Region};
use wildhand_fit::{Camera, FitResult};
use wildhand_model::camera::Pinhole;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_pipeline::hand::{FocalFrom, HandRecord};
use wildhand_pipeline::reconstruct::{Found, Solver, Stages};
use wildhand_pipeline::solve::Solved;

/// How a clip's frames are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Tracked, smoothed and warm-started (the default).
    Track,
    /// Every frame as a new photo: detection, the solver and the placement, with no memory.
    PerFrame,
}

/// A run's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Tracked or per frame.
    pub mode: Mode,
    /// At most this many hands.
    pub max_hands: usize,
    /// While fewer than `max_hands` hands are tracked, the palm detector looks for new ones
    /// every this many frames (and at once when a hand is lost).
    pub redetect_every: usize,
    /// The least landmark presence (the landmark model's hand score) a tracked hand keeps.
    pub presence: f64,
    /// The filter on the 2D keypoints (speed measured in hand sizes per second).
    pub keypoints: OneEuroSettings,
    /// The filter on the hand's parameters: its rotation, shape and pose (its place and size
    /// in the image follow the smoothed keypoints).
    pub params: OneEuroSettings,
    /// Whether the filters run.
    pub smooth: bool,
    /// The most dogleg iterations of a warm-started fit.
    pub iterations: usize,
    /// How a hand seen for the first time (and every hand, per frame) is solved.
    pub solver: Solver,
    /// Tile levels the palm search tries while no hand is found (0: the whole frame only).
    pub tiles: usize,
    /// The camera's focal length (pixels); default as for photos.
    pub focal: Option<f64>,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            mode: Mode::Track,
            max_hands: 2,
            redetect_every: 10,
            presence: 0.5,
            keypoints: KEYPOINT_FILTER,
            params: PARAM_FILTER,
            smooth: true,
            iterations: 8,
            solver: Solver::NetFit,
            tiles: 0,
            focal: None,
        }
    }
}

/// The 2D keypoints' filter (see [`smooth_keypoints`]): chosen on clips made from the two
/// reference photos (`scripts/make_clip.sh`, the default path and a twice as fast one), where
/// it gave a lower keypoint error than per-frame detection on all four and 4-6x less
/// acceleration on the default path (docs/video.md).
pub const KEYPOINT_FILTER: OneEuroSettings = OneEuroSettings { min_cutoff: 1.0, beta: 10.0, d_cutoff: 1.0 };

/// The parameters' filter (the hand's turn, shape and pose), chosen on the same clips.
pub const PARAM_FILTER: OneEuroSettings = OneEuroSettings { min_cutoff: 1.0, beta: 2.0, d_cutoff: 1.0 };

impl Settings {
    /// Checks the settings; the error names the setting (the command line names its flag).
    pub fn check(&self) -> Result<()> {
        if self.max_hands == 0 || self.max_hands > 16 {
            return Err(Error::Invalid(format!("max_hands must be 1 to 16, not {}", self.max_hands)));
        }
        if self.redetect_every == 0 || self.redetect_every > 1_000_000 {
            return Err(Error::Invalid(format!("redetect_every must be at least 1, not {}", self.redetect_every)));
        }
        if !(self.presence.is_finite() && (0.0..=1.0).contains(&self.presence)) {
            return Err(Error::Invalid(format!("presence must be in [0, 1], not {}", self.presence)));
        }
        if self.iterations == 0 || self.iterations > 1000 {
            return Err(Error::Invalid(format!("iterations must be 1 to 1000, not {}", self.iterations)));
        }
        self.keypoints.check("").map_err(Error::Invalid)?;
        self.params.check("param_").map_err(Error::Invalid)?;
        if let Some(f) = self.focal
            && !(f.is_finite() && f > 0.0 && f < 1e6)
        {
            return Err(Error::Invalid(format!("focal must be a positive number of pixels below 1e6, not {f}")));
        }
        Ok(())
    }
}

/// One hand in one frame: a line of `frames.jsonl` holds a list of these.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameHand {
    /// The hand's track (from 1; the same hand keeps it while it is tracked).
    pub track: usize,
    /// Where its region came from: `detect` (the palm detector) or `track` (the frame before).
    pub source: String,
    /// The landmark model's presence score.
    pub presence: f64,
    /// The landmark model's 21 keypoints (pixels), as it gave them.
    pub landmarks: Vec<[f64; 2]>,
    /// The keypoints the hand was fitted to (pixels): the landmarks, smoothed when tracking.
    pub keypoints: Vec<[f64; 2]>,
    /// The hand: the same record as `hands.json`'s.
    pub hand: HandRecord,
}

/// One line of `frames.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// The frame's number (from 0).
    pub frame: usize,
    /// Its time (seconds).
    pub time: f64,
    /// Its hands, by track.
    pub hands: Vec<FrameHand>,
    /// Why the frame could not be read or solved (its hands are then empty).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Seconds spent in each part of the work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// The palm detector.
    pub palm: f64,
    /// The landmark model.
    pub landmarks: f64,
    /// The fits (and the network, for new hands).
    pub fit: f64,
    /// Placing the hands in the camera's frame.
    pub place: f64,
}

struct Track {
    id: usize,
    is_left: bool,
    region: Region,
    kp_filter: OneEuro,
    param_filter: OneEuro,
    /// Smooths the camera-frame hand's translation (metres; speeds in typical hand sizes).
    place_filter: OneEuro,
    /// The last frame's fit (unsmoothed), in the right-hand frame the fit works in.
    prev: Option<FitResult>,
    last_time: f64,
}

/// A clip's hands, one frame after another.
pub struct Tracker<'a> {
    stages: &'a Stages<'a>,
    det: &'a Detector,
    settings: Settings,
    camera: Pinhole,
    focal_from: FocalFrom,
    /// The placement's fit with at most `settings.iterations` iterations: a tracked hand
    /// moves little between frames, and its rigid placement starts the refit close.
    place_fitter: wildhand_fit::Fitter<'a>,
    tracks: Vec<Track>,
    next_id: usize,
    frame: usize,
    /// Time spent so far.
    pub timing: Timing,
}

impl<'a> Tracker<'a> {
    /// A tracker for `w x h` frames; the settings must pass [`Settings::check`].
    pub fn new(stages: &'a Stages<'a>, det: &'a Detector, settings: Settings, w: u32, h: u32) -> Result<Tracker<'a>> {
        settings.check()?;
        let (camera, focal_from) = wildhand_pipeline::reconstruct::camera_for(w, h, settings.focal, None, None);
        let mut opt = stages.pinhole_fitter.options().clone();
        opt.solver.max_iterations = settings.iterations;
        let place_fitter = wildhand_fit::Fitter::new(stages.model, opt)?;
        Ok(Tracker { stages, det, settings, camera, focal_from, place_fitter, tracks: vec![], next_id: 1, frame: 0, timing: Timing::default() })
    }

    /// The camera the hands are placed with.
    pub fn camera(&self) -> Pinhole {
        self.camera
    }

    /// The next frame's hands (`time` in seconds).
    pub fn step(&mut self, img: &RgbImage, time: f64) -> Result<FrameRecord> {
        let k = self.frame;
        self.frame += 1;
        let hands = match self.settings.mode {
            Mode::PerFrame => self.per_frame(img)?,
            Mode::Track => self.tracked(img, time)?,
        };
        Ok(FrameRecord { frame: k, time, hands, error: None })
    }

    /// A photo's reconstruction of the frame (its solve and placement counted as the fit).
    fn per_frame(&mut self, img: &RgbImage) -> Result<Vec<FrameHand>> {
        let t = Instant::now();
        let mut det_hands = self.det.detect_searching(img, self.settings.tiles)?;
        det_hands.truncate(self.settings.max_hands);
        self.timing.palm += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let found: Vec<Found> = det_hands.iter().map(|h| self.stages.found(h, img)).collect();
        let scene = wildhand_pipeline::reconstruct::reconstruct(self.stages, &found, self.settings.solver, self.camera, self.focal_from, String::new(), img.dimensions())?;
        self.timing.fit += t.elapsed().as_secs_f64();
        Ok(scene
            .hands
            .into_iter()
            .zip(&det_hands)
            .enumerate()
            .map(|(i, (rec, h))| FrameHand { track: i + 1, source: "detect".into(), presence: h.presence as f64, landmarks: h.keypoints.to_vec(), keypoints: h.keypoints.to_vec(), hand: rec })
            .collect())
    }

    fn tracked(&mut self, img: &RgbImage, time: f64) -> Result<Vec<FrameHand>> {
        // The tracked hands, each in the region its last landmarks gave.
        let t = Instant::now();
        let mut lost = false;
        // The landmark model on every tracked region at once (the convolutions split their
        // rows over the threads too; two hands on two cores gain from both).
        use rayon::prelude::*;
        let found: Vec<Hand> = self.tracks.par_iter().map(|tr| self.det.landmarks(img, &tr.region, 1.0)).collect::<Result<_, _>>()?;
        self.timing.landmarks += t.elapsed().as_secs_f64();
        let mut tracks: Vec<Track> = vec![];
        let mut hands: Vec<(Hand, &'static str)> = vec![];
        for (tr, h) in std::mem::take(&mut self.tracks).into_iter().zip(found) {
            if (h.presence as f64) < self.settings.presence {
                lost = true;
                continue;
            }
            // Two tracks that closed on one hand: the older keeps it.
            if hands.iter().any(|(o, _)| wildhand_detect::pipeline::same_hand(o, &h)) {
                continue;
            }
            tracks.push(tr);
            hands.push((h, "track"));
        }
        // New hands: the palm detector, while fewer than max_hands are tracked.
        let n = hands.len();
        let due = n == 0 || lost || (self.frame - 1).is_multiple_of(self.settings.redetect_every);
        if n < self.settings.max_hands && due {
            let t = Instant::now();
            let mut palms = vec![];
            for level in 0..=self.settings.tiles {
                palms = self.det.palms_with(img, level)?;
                if !palms.is_empty() || n > 0 {
                    break;
                }
            }
            self.timing.palm += t.elapsed().as_secs_f64();
            let t = Instant::now();
            for p in palms {
                if hands.len() >= self.settings.max_hands {
                    break;
                }
                // A palm inside a tracked hand's keypoint box is that hand.
                let c = [(p.bbox[0] + p.bbox[2]) / 2.0, (p.bbox[1] + p.bbox[3]) / 2.0];
                if hands.iter().any(|(h, _)| {
                    let b = wildhand_detect::pipeline::keypoint_box(h);
                    c[0] >= b[0] && c[0] <= b[2] && c[1] >= b[1] && c[1] <= b[3]
                }) {
                    continue;
                }
                let h = self.det.landmarks(img, &wildhand_detect::pipeline::hand_region(&p), p.score)?;
                if (h.presence as f64) >= self.settings.presence && !hands.iter().any(|(o, _)| wildhand_detect::pipeline::same_hand(o, &h)) {
                    hands.push((h, "detect"));
                }
            }
            self.timing.landmarks += t.elapsed().as_secs_f64();
        }
        for (h, _) in &hands[tracks.len()..] {
            let s = self.settings.keypoints;
            let p = self.settings.params;
            let is_left = self.side_of(h, img);
            tracks.push(Track { id: self.next_id, is_left, region: h.region, kp_filter: OneEuro::new(s), param_filter: OneEuro::new(p), place_filter: OneEuro::new(s), prev: None, last_time: time });
            self.next_id += 1;
        }
        let mut out = vec![];
        for (tr, (h, source)) in tracks.iter_mut().zip(&hands) {
            match self.solve_tracked(tr, h, source, time) {
                Ok(fh) => out.push(fh),
                // A hand that cannot be solved this frame starts afresh in the next.
                Err(_) => tr.prev = None,
            }
            tr.region = region_from_landmarks(&h.keypoints);
            tr.last_time = time;
        }
        self.tracks = tracks;
        out.sort_by_key(|h| h.track);
        Ok(out)
    }

    /// A new track's side: the photo's side decision on its first frame (the pixels, the
    /// handedness and the depth weighed, both readings solved when close; see
    /// `Stages::side`), kept for the track's life; the detector's when that cannot be made.
    fn side_of(&self, h: &Hand, img: &RgbImage) -> bool {
        if self.stages.side.is_none() {
            return h.is_left;
        }
        let found = self.stages.found(h, img);
        wildhand_pipeline::reconstruct::reconstruct(self.stages, &[found], self.settings.solver, self.camera, self.focal_from, String::new(), img.dimensions())
            .ok()
            .and_then(|s| s.hands.first().map(|r| r.is_left))
            .unwrap_or(h.is_left)
    }

    fn solve_tracked(&mut self, tr: &mut Track, h: &Hand, source: &str, time: f64) -> Result<FrameHand> {
        let st = self.stages;
        let dt = time - tr.last_time;
        let points = if self.settings.smooth { smooth_keypoints(&mut tr.kp_filter, &h.keypoints, dt) } else { h.keypoints };
        let k2d = Keypoints2d { points, confidence: [h.presence as f64; 21], depth: None, is_left: tr.is_left };
        let obs = k2d.as_right();
        let t = Instant::now();
        let warm = match &tr.prev {
            Some(prev) => {
                let f = st.fitter.fit_warm(&obs, &prev.camera, &prev.betas, &prev.pose, self.settings.iterations)?;
                (st.fitter.residual_in_boxes(&obs, &f) <= st.fallback_rms).then_some(f)
            }
            None => None,
        };
        let (fit, start) = match warm {
            Some(f) => (f, "warm"),
            None => {
                tr.param_filter.reset();
                // A new hand: the network then the fit, or the search alone.
                let solver = if self.settings.solver == Solver::Fit || st.net.is_none() { Solver::Fit } else { Solver::NetFit };
                let s = st.fit(&obs, solver)?;
                (s.fit, s.start)
            }
        };
        tr.prev = Some(fit.clone());
        // The parameters' filter smooths the hand's turn, shape and pose; its place and size
        // in the image are then those that best match the keypoints (smoothed already) for
        // that smoothed hand.
        let shown = if self.settings.smooth {
            let c = &fit.camera;
            let mut v = c.rot.to_vec();
            v.extend(&fit.betas);
            v.extend(&fit.pose);
            let v = tr.param_filter.filter(&v, dt, &[1.0]);
            let cam = Camera { rot: [v[0], v[1], v[2]], ..*c };
            let nb = fit.betas.len();
            let (betas, pose) = (&v[3..3 + nb], &v[3 + nb..]);
            let turned = st.fitter.evaluate(&obs, &cam, betas, pose)?;
            let cam = Camera { rot: cam.rot, ..place_weak(&turned.joints3d, &obs) };
            st.fitter.evaluate(&obs, &cam, betas, pose)?
        } else {
            fit
        };
        self.timing.fit += t.elapsed().as_secs_f64();
        let axis_angle = matches!(st.fitter.options().pose.space, wildhand_model::PoseSpace::AxisAngle);
        let mut rec = Solved { fit: shown, start, net: None }.record(tr.is_left, axis_angle);
        rec.check_finite().map_err(Error::Invalid)?;
        rec.confidence = Some(h.presence as f64);
        rec.detector = Some(h.evidence());
        let t = Instant::now();
        // The smoothed keypoints, read again as the camera facing the hand sees them; the
        // refit of the smoothed hand where that cannot be done.
        st.place_with(&k2d, &mut rec, self.camera, self.focal_from, &self.place_fitter);
        // The hand's place is read afresh each frame (its depth from its scale): smoothed as
        // the keypoints are, a rigid shift of the whole hand.
        if self.settings.smooth {
            if start != "warm" {
                tr.place_filter.reset();
            }
            if let Some(c) = rec.camera.as_mut() {
                let t = tr.place_filter.filter(&c.translation, dt, &[wildhand_model::camera::TYPICAL_HAND_M]);
                c.moved_to([t[0], t[1], t[2]], &rec.joints2d);
            }
        }
        self.timing.place += t.elapsed().as_secs_f64();
        Ok(FrameHand { track: tr.id, source: source.into(), presence: h.presence as f64, landmarks: h.keypoints.to_vec(), keypoints: points.to_vec(), hand: rec })
    }
}

/// The keypoints smoothed as a hand: its centre (the keypoints' mean, pixels), its size (the
/// log of its box side) and each keypoint's offset from the centre in box sides, each
/// filtered by `f` (speeds in box sides a second). The hand's motion through the frame and its
/// fingers' motion within it are then smoothed each at its own speed: a hand moving fast
/// keeps a steady shape.
pub fn smooth_keypoints(f: &mut OneEuro, k: &[[f64; 2]; 21], dt: f64) -> [[f64; 2]; 21] {
    let side = box_side(k);
    let c = [k.iter().map(|p| p[0]).sum::<f64>() / 21.0, k.iter().map(|p| p[1]).sum::<f64>() / 21.0];
    let mut v = vec![c[0], c[1], side.ln()];
    v.extend(k.iter().flat_map(|p| [(p[0] - c[0]) / side, (p[1] - c[1]) / side]));
    let mut scale = vec![1.0; v.len()];
    scale[..2].fill(side);
    let s = f.filter(&v, dt, &scale);
    let side = s[2].exp();
    let c = [s[0], s[1]];
    let mut out = [[0.0; 2]; 21];
    for (i, o) in out.iter_mut().enumerate() {
        *o = [c[0] + s[3 + 2 * i] * side, c[1] + s[4 + 2 * i] * side];
    }
    out
}

/// The weak-perspective scale and translation that best match `obs`'s keypoints (weighted
/// by confidence) with the turned keypoints `rj` (`R J`, metres): the least-squares solution
/// of `s (R J)_xy + t = x`, `s = sum w (q - q0).(x - x0) / sum w |q - q0|^2`, `t = x0 - s q0`
/// with `q0`, `x0` the weighted means.
pub fn place_weak(rj: &[[f64; 3]], obs: &Keypoints2d) -> Camera {
    let (mut w, mut q0, mut x0) = (0.0, [0.0; 2], [0.0; 2]);
    for (q, (x, c)) in rj.iter().zip(obs.points.iter().zip(&obs.confidence)) {
        w += c;
        for d in 0..2 {
            q0[d] += c * q[d];
            x0[d] += c * x[d];
        }
    }
    let w = w.max(1e-12);
    for d in 0..2 {
        q0[d] /= w;
        x0[d] /= w;
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (q, (x, c)) in rj.iter().zip(obs.points.iter().zip(&obs.confidence)) {
        for d in 0..2 {
            num += c * (q[d] - q0[d]) * (x[d] - x0[d]);
            den += c * (q[d] - q0[d]).powi(2);
        }
    }
    let s = (num / den.max(1e-18)).max(1e-9);
    Camera { rot: [0.0; 3], t: [x0[0] - s * q0[0], x0[1] - s * q0[1]], s }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand() -> [[f64; 2]; 21] {
        std::array::from_fn(|i| [100.0 + 7.0 * (i % 5) as f64 + (i as f64).sin(), 80.0 + 9.0 * (i / 5) as f64])
    }

    #[test]
    fn the_weak_camera_is_the_least_squares_match() {
        // Keypoints made by a known s and t from turned 3D keypoints are matched exactly.
        let rj: Vec<[f64; 3]> = (0..21).map(|i| [0.01 * (i % 5) as f64, 0.013 * (i / 5) as f64 + 0.002 * i as f64, 0.3]).collect();
        let (s, t) = (850.0, [320.5, 200.25]);
        let mut obs = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], depth: None, is_left: false };
        for (p, q) in obs.points.iter_mut().zip(&rj) {
            *p = [s * q[0] + t[0], s * q[1] + t[1]];
        }
        let c = place_weak(&rj, &obs);
        assert!((c.s - s).abs() < 1e-9 && (c.t[0] - t[0]).abs() < 1e-9 && (c.t[1] - t[1]).abs() < 1e-9);
        // With noise, no nearby s or t does better (the normal equations' minimum).
        obs.points[3][0] += 4.0;
        obs.points[11][1] -= 3.0;
        let c = place_weak(&rj, &obs);
        let cost = |s: f64, t: [f64; 2]| rj.iter().zip(&obs.points).map(|(q, x)| (s * q[0] + t[0] - x[0]).powi(2) + (s * q[1] + t[1] - x[1]).powi(2)).sum::<f64>();
        let best = cost(c.s, c.t);
        for (ds, dt) in [(1.0, [0.0, 0.0]), (-1.0, [0.0, 0.0]), (0.0, [0.1, 0.0]), (0.0, [0.0, -0.1])] {
            assert!(cost(c.s + ds, [c.t[0] + dt[0], c.t[1] + dt[1]]) > best);
        }
    }

    #[test]
    fn a_hand_moving_rigidly_keeps_its_shape_through_the_filter() {
        let mut f = OneEuro::new(KEYPOINT_FILTER);
        let k = hand();
        // Still: passes unchanged.
        for _ in 0..5 {
            let out = smooth_keypoints(&mut f, &k, 1.0 / 30.0);
            assert!(out.iter().zip(&k).all(|(a, b)| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9));
        }
        // Sliding across the frame: the output lags, but the shape (offsets from the centre)
        // stays the hand's exactly.
        for step in 1..20 {
            let moved = k.map(|p| [p[0] + 6.0 * step as f64, p[1] - 2.0 * step as f64]);
            let out = smooth_keypoints(&mut f, &moved, 1.0 / 30.0);
            let c = |q: &[[f64; 2]; 21]| [q.iter().map(|p| p[0]).sum::<f64>() / 21.0, q.iter().map(|p| p[1]).sum::<f64>() / 21.0];
            let (co, ck) = (c(&out), c(&moved));
            assert!(co[0] < ck[0], "it lags");
            for (a, b) in out.iter().zip(&moved) {
                assert!(((a[0] - co[0]) - (b[0] - ck[0])).abs() < 1e-9 && ((a[1] - co[1]) - (b[1] - ck[1])).abs() < 1e-9);
            }
        }
    }
}
