//! A photo to its hands: every hand the detector finds (or the one asked for), each solved
//! from its keypoints by the network, the fit, or the network then the fit, mapped into
//! the photo's frame ([`crate::hand::HandRecord`]) and placed in the camera's frame; the
//! scene's file ([`Scene`], `hands.json`) and its pictures.

use crate::hand::{FocalFrom, HandRecord, Solved, ToImage, focal_length};
use crate::solve::Init;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use wildhand_fit::Fitter;
use wildhand_model::HandModel;
use wildhand_model::camera::{FacingView, Pinhole};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_net::predict::Predictor;

/// How each hand is solved from its keypoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Solver {
    /// The shipped 2D-input network alone (0.4 ms a hand).
    Net,
    /// The fit's multi-start search alone.
    Fit,
    /// The fit started from the network (the most accurate; the default).
    NetFit,
}

/// The inputs a photo's hands are read with unless told: with the landmark model's relative
/// depth, which both networks' training on the detector's own readings made the better 3D
/// on photo-like renders (a hand without depth, from a keypoint file, is read in 2D).
pub const DEFAULT_INPUTS: Inputs = Inputs::Depth;

/// The stages a reconstruction runs: the model, the fit (for `fit` and `net-fit`) and the
/// network (for `net` and `net-fit`).
pub struct Stages<'m> {
    /// The hand model everything decodes into.
    pub model: &'m HandModel<f64>,
    /// The fit.
    pub fitter: Fitter<'m>,
    /// The fit that places each hand in the camera's frame ([`pinhole_fitter`]).
    pub pinhole_fitter: Fitter<'m>,
    /// The 2D-input network.
    pub net: Option<Predictor>,
    /// The depth-input network ([`Inputs::Depth`]): it reads the hands that carry the
    /// landmark model's relative depth; `net` reads the rest.
    pub depth_net: Option<Predictor>,
    /// The fit's fallback threshold (see [`crate::solve::FALLBACK_RMS`]).
    pub fallback_rms: f64,
    /// The fit's flip margin (see [`crate::solve::FLIP_MARGIN`]).
    pub flip_margin: f64,
    /// How the evidence for each hand's side is weighed ([`SIDE_WEIGHTS`]); `None`: the
    /// detector's side always stands.
    pub side: Option<SideWeights>,
    /// The side network, which reads palm or back from the photo's pixels (the shipped one
    /// by default; `None`: the side is weighed without it).
    pub side_net: Option<&'static wildhand_net::side::SideNet>,
    /// Whether each hand is placed in the camera's frame as the view facing it sees it
    /// ([`Stages::place`], the default), else by its pinhole refit alone.
    pub facing: bool,
}

impl<'m> Stages<'m> {
    /// The shipped stages for `model`: the default fit, the placement fit, and the shipped
    /// networks for [`DEFAULT_INPUTS`] unless `solver` is [`Solver::Fit`]; the fit's and
    /// the side decision's thresholds at their defaults.
    pub fn new(model: &'m HandModel<f64>, solver: Solver) -> Result<Stages<'m>> {
        Stages::with_inputs(model, solver, DEFAULT_INPUTS)
    }

    /// [`Stages::new`], the network reading `inputs`.
    pub fn with_inputs(model: &'m HandModel<f64>, solver: Solver, inputs: Inputs) -> Result<Stages<'m>> {
        let (net, depth_net) = match (solver, inputs) {
            (Solver::Fit, _) => (None, None),
            (_, Inputs::TwoD) => (Some(Predictor::shipped(model.data())?), None),
            (_, Inputs::Depth) => (Some(Predictor::shipped(model.data())?), Some(Predictor::shipped_depth(model.data())?)),
        };
        Ok(Stages {
            model,
            fitter: Fitter::new(model, wildhand_fit::FitOptions::default())?,
            pinhole_fitter: pinhole_fitter(model)?,
            net,
            depth_net,
            fallback_rms: crate::solve::FALLBACK_RMS,
            flip_margin: crate::solve::FLIP_MARGIN,
            side: Some(SIDE_WEIGHTS),
            side_net: Some(shipped_side_net()?),
            facing: true,
        })
    }

    /// The hand the detector found in `img`, with the side network's reading of its pixels
    /// when these stages have one.
    pub fn found(&self, h: &wildhand_detect::Hand, img: &image::RgbImage) -> Found {
        let mut f = Found::from(h);
        f.appearance = self.side_net.and_then(|n| n.left_logit(img, &h.keypoints));
        f
    }
}

/// The shipped side network, read once per process and shared by every caller.
pub fn shipped_side_net() -> Result<&'static wildhand_net::side::SideNet> {
    static NET: std::sync::OnceLock<std::result::Result<wildhand_net::side::SideNet, String>> = std::sync::OnceLock::new();
    NET.get_or_init(|| wildhand_net::side::SideNet::shipped().map_err(|e| e.to_string())).as_ref().map_err(|e| Error::Invalid(e.clone()))
}

impl Stages<'static> {
    /// [`Stages::new`] for the built-in right hand ([`builtin_right`]), the hand every
    /// photo is solved as.
    pub fn shipped(solver: Solver) -> Result<Stages<'static>> {
        Stages::new(builtin_right()?, solver)
    }
}

/// The built-in right hand, built once per process and shared by every caller.
pub fn builtin_right() -> Result<&'static HandModel<f64>> {
    static MODEL: std::sync::OnceLock<std::result::Result<HandModel<f64>, String>> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| HandModel::new(wildhand_model::builtin::builtin(wildhand_model::Side::Right)).map_err(|e| e.to_string()))
        .as_ref()
        .map_err(|e| Error::Invalid(format!("the built-in hand: {e}")))
}

/// How the evidence for a hand's side is weighed. A right hand seen from the back and a left
/// hand seen from the palm cast the same keypoints (each is the other's depth mirror), so
/// the side is read from three other sources, each a log-odds that the hand is left, and
/// summed with these weights:
/// - the side network's reading of the pixels ([`wildhand_net::side`]);
/// - the detector's handedness score;
/// - the landmark model's depth: how well the reading agrees with it
///   ([`depth_agreement`]; the other reading agrees about as much, negated).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideWeights {
    /// Per unit of the side network's log-odds.
    pub appearance: f64,
    /// Per unit of the detector's handedness log-odds.
    pub handedness: f64,
    /// Per unit of depth agreement.
    pub depth: f64,
}

impl SideWeights {
    /// The log-odds that a hand is left: `appearance` is the side network's log-odds (if it
    /// read the hand), `handedness` the detector's score (above 0.5: right), and
    /// `depth_left` the depth agreement of the left reading.
    pub fn left_log_odds(&self, appearance: Option<f64>, handedness: f32, depth_left: f64) -> f64 {
        let h = (handedness as f64).clamp(1e-4, 1.0 - 1e-4);
        let h = ((1.0 - h) / h).ln();
        self.appearance * appearance.unwrap_or(0.0) + self.handedness * h + self.depth * depth_left
    }
}

/// The weights of the side's evidence, chosen on photo-like renders of both sides that no
/// benchmark figure uses (`wildhand bench photos3d --seed 777` and `--seed 4242 --backgrounds
/// ../shared/reference/backgrounds`, 300 renders each; `scripts/fit_side_weights.py` on their
/// per-hand evidence; see docs/evaluation.md): 95.6% of their 320 found hands on the right
/// side, and every hand of the reference photos too (by odds of 2.9 to 1 or more; measured
/// with the depths of the pinhole refit's placement, before the facing one). The
/// renders give the detector's handedness no weight of its own (its errors there come with
/// the landmark model's depth, which shares its belief); it keeps a tenth, which costs the
/// renders nothing, so that a confident score still breaks a near tie.
pub const SIDE_WEIGHTS: SideWeights = SideWeights { appearance: 0.5, handedness: 0.1, depth: 1.5 };

pub use crate::hand::{Inputs, SIDE_CLOSE_MARGIN, SideDecision};

/// Pearson's correlation of two series (0 when either is constant).
pub(crate) fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return 0.0;
    }
    let (ma, mb) = (a[..n].iter().sum::<f64>() / n as f64, b[..n].iter().sum::<f64>() / n as f64);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (x, y) = (a[i] - ma, b[i] - mb);
        sab += x * y;
        saa += x * x;
        sbb += y * y;
    }
    if saa <= 0.0 || sbb <= 0.0 { 0.0 } else { sab / (saa * sbb).sqrt() }
}

/// How well a solved hand's keypoint depths (the camera frame's z, else `R J`'s) follow
/// the landmark model's: the mean of their correlations with its relative depth and with
/// its world landmarks' z, in [-1, 1]. A hand read as its depth mirror scores about the
/// negative of the true reading.
pub fn depth_agreement(rec: &HandRecord, ev: &wildhand_detect::pipeline::Evidence) -> f64 {
    let z: Vec<f64> = rec.camera.as_ref().map_or(&rec.joints3d, |c| &c.joints3d).iter().map(|p| p[2]).collect();
    let wz: Vec<f64> = ev.world.iter().map(|p| p[2]).collect();
    (correlation(&ev.depth, &z) + correlation(&wz, &z)) / 2.0
}

/// The fit that refits a hand under the pinhole camera to its own weak-perspective
/// keypoints (see [`HandRecord::place_refit`]): the paper's objective with light priors
/// (|theta|^2 weighted 1e-4, |beta|^2 weighted 1), since its targets are the model's own
/// projection, not a detector's noisy keypoints; the pose space is the default fit's.
pub fn pinhole_fitter(model: &HandModel<f64>) -> Result<Fitter<'_>> {
    Ok(Fitter::new(model, wildhand_fit::FitOptions { pose_weight: 1e-4, shape_weight: 1.0, ..Default::default() })?)
}

/// A hand to solve: its keypoints in the photo and how sure the detector is of it.
#[derive(Clone, Debug)]
pub struct Found {
    /// The 21 keypoints (photo pixels) and the side.
    pub keypoints: Keypoints2d,
    /// The detector's confidence (its hand presence score), if a detector found it.
    pub confidence: Option<f64>,
    /// The landmark model's evidence beyond the keypoints, if it found the hand.
    pub evidence: Option<wildhand_detect::pipeline::Evidence>,
    /// The side network's log-odds that the hand is left, read from the photo's pixels (see
    /// [`Stages::found`]).
    pub appearance: Option<f64>,
}

impl Found {
    /// The hand as `inputs` reads it: without its depth for [`Inputs::TwoD`], so that it is
    /// read by the 2D network whatever networks the stages hold.
    pub fn read_with(mut self, inputs: Inputs) -> Found {
        if inputs == Inputs::TwoD {
            self.keypoints.depth = None;
        }
        self
    }
}

impl From<&wildhand_detect::Hand> for Found {
    fn from(h: &wildhand_detect::Hand) -> Found {
        Found {
            keypoints: Keypoints2d { points: h.keypoints, confidence: [h.presence as f64; 21], depth: h.depth.iter().all(|z| z.is_finite()).then_some(h.depth), is_left: h.is_left },
            confidence: Some(h.presence as f64),
            evidence: Some(h.evidence()),
            appearance: None,
        }
    }
}

/// Which of the found hands to keep.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pick {
    /// Every one.
    All,
    /// The k-th (1-based, in the detector's order: most confident palm first).
    Hand(usize),
    /// The one whose keypoint box overlaps this box (`[u0, v0, u1, v1]`) the most.
    Box([f64; 4]),
}

/// Keeps the hands `pick` names; an error when it names none.
pub fn pick(found: Vec<Found>, pick: Pick) -> Result<Vec<Found>> {
    match pick {
        Pick::All => Ok(found),
        Pick::Hand(k) => {
            let n = found.len();
            found.into_iter().nth(k.wrapping_sub(1)).map(|f| vec![f]).ok_or_else(|| Error::Setting(format!("hand {k}: the photo has {n} hand(s) (numbered from 1)")))
        }
        Pick::Box(b) => {
            let overlap = |f: &Found| {
                let kb = keypoint_box(&f.keypoints);
                let iw = (kb[2].min(b[2]) - kb[0].max(b[0])).max(0.0);
                let ih = (kb[3].min(b[3]) - kb[1].max(b[1])).max(0.0);
                iw * ih
            };
            let best = found.iter().enumerate().map(|(i, f)| (i, overlap(f))).filter(|(_, a)| *a > 0.0).max_by(|a, b| a.1.total_cmp(&b.1)).map(|(i, _)| i);
            match best {
                Some(i) => Ok(vec![found[i].clone()]),
                None => Err(Error::Setting(format!("box {},{},{},{}: no detected hand overlaps it", b[0], b[1], b[2], b[3]))),
            }
        }
    }
}

/// The tight box `[u0, v0, u1, v1]` of the confident keypoints.
pub fn keypoint_box(k: &Keypoints2d) -> [f64; 4] {
    wildhand_model::keypoints::tight_box(k.points.iter().zip(&k.confidence).filter(|(_, c)| **c > 0.0).map(|(p, _)| p))
}

impl Stages<'_> {
    /// Solves one hand with `solver` and maps it into the photo's frame.
    pub fn solve(&self, k: &Keypoints2d, solver: Solver) -> Result<HandRecord> {
        let t0 = std::time::Instant::now();
        if k.visible() < 2 {
            return Err(Error::Invalid("fewer than two confident keypoints".into()));
        }
        let obs = k.as_right();
        let mut rec = match (solver, &self.net) {
            (Solver::Net, Some(net)) => HandRecord::from_frame(Solved::predicted(self.predict(&obs)?, net), k.is_left, ToImage::as_right(k.is_left)),
            _ => {
                let axis_angle = matches!(self.fitter.options().pose.space, wildhand_model::PoseSpace::AxisAngle);
                self.fit(&obs, solver)?.record(k.is_left, axis_angle)
            }
        };
        if solver != Solver::Fit && self.net.is_some() {
            rec.inputs = Some(self.inputs_for(&obs));
        }
        rec.check_finite().map_err(Error::Invalid)?;
        rec.seconds = Some(t0.elapsed().as_secs_f64());
        Ok(rec)
    }
}

impl Stages<'_> {
    /// Places `rec`, solved from keypoints `k`, in `camera`'s frame. Each keypoint is taken
    /// into the camera turned to face the hand, at the depth `rec` gives it, to where weak
    /// perspective would draw it ([`FacingView`]); the hand solved again on those by the
    /// network is placed exactly ([`HandRecord::place_facing`]). Where that cannot be done
    /// (no network loaded, as for [`Solver::Fit`]), the hand is placed by its pinhole
    /// refit ([`HandRecord::place_refit`]).
    pub fn place(&self, k: &Keypoints2d, rec: &mut HandRecord, camera: Pinhole, focal_from: FocalFrom) {
        self.place_with(k, rec, camera, focal_from, &self.pinhole_fitter);
    }

    /// [`Stages::place`], with `refit` as the fallback's pinhole fitter (a video's tracker
    /// caps its iterations).
    pub fn place_with(&self, k: &Keypoints2d, rec: &mut HandRecord, camera: Pinhole, focal_from: FocalFrom, refit: &Fitter<'_>) {
        match self.facing.then(|| self.solve_facing(k, rec, &camera)).flatten() {
            Some((solved, view)) => rec.place_facing(&solved, &view, focal_from),
            None => rec.place_refit(refit, camera, focal_from),
        }
    }

    /// The hand of `k` solved again by the network in the view facing it, with `rec`'s
    /// depths (see [`Stages::place`]), and the view; `None` when the network is not
    /// loaded, or the view or the solve fails.
    fn solve_facing(&self, k: &Keypoints2d, rec: &HandRecord, camera: &Pinhole) -> Option<(HandRecord, FacingView)> {
        self.net.as_ref()?;
        let (facing, view) = facing_keypoints(k, rec, camera)?;
        let solved = self.solve(&facing, Solver::Net).ok()?;
        // Its place must be in front of the camera.
        let (rc, t) = view.place(&solved.weak(), &solved.joints3d);
        let ahead = solved.joints3d.iter().all(|p| wildhand_model::rotation::mat_vec(&rc, p)[2] + t[2] > 0.0);
        (solved.s.is_finite() && solved.s > 0.0 && ahead).then_some((solved, view))
    }

    /// What the network reads of `obs`: its depth where the depth network is loaded and the
    /// hand has depth, else its keypoints alone.
    fn inputs_for(&self, obs: &Keypoints2d) -> Inputs {
        if obs.depth.is_some() && self.depth_net.is_some() { Inputs::Depth } else { Inputs::TwoD }
    }

    /// The network's prediction for a right hand's keypoints (the depth network's where it
    /// is loaded and the hand has depth); an error when none is loaded.
    pub fn predict(&self, obs: &Keypoints2d) -> Result<wildhand_net::predict::Prediction> {
        let net = match (self.inputs_for(obs), &self.depth_net) {
            (Inputs::Depth, Some(d)) => d,
            _ => self.net.as_ref().ok_or_else(|| Error::Invalid("the network is not loaded (solver net or net-fit)".into()))?,
        };
        crate::solve::predict(net, std::slice::from_ref(obs)).pop().ok_or_else(|| Error::Invalid("the network gave no prediction".into()))?
    }

    /// Fits a right hand's keypoints `obs` as `solver` starts it: by the fit's search
    /// ([`Solver::Fit`]), else from the network's prediction (and the search as the
    /// fallback); the fit in the fitter's right-hand frame, which a video's next frame
    /// starts from.
    pub fn fit(&self, obs: &Keypoints2d, solver: Solver) -> Result<crate::solve::Solved> {
        let (init, pred) = if solver == Solver::Fit { (Init::Search, None) } else { (Init::Net, Some(self.predict(obs)?)) };
        crate::solve::fit(&self.fitter, obs, init, pred, self.fallback_rms, self.flip_margin)
    }
}

/// Two hands' placement relative to each other in the camera's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Relative {
    /// The first hand (0-based index into `hands`).
    pub from: usize,
    /// The second.
    pub to: usize,
    /// The second's root keypoint (the wrist) minus the first's, metres, camera frame.
    pub wrist_offset: [f64; 3],
    /// Its length, metres.
    pub distance: f64,
}

/// A photo's hands: `hands.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The photo.
    pub image: String,
    /// Its width (pixels, upright).
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// The pinhole camera the hands are placed with.
    pub camera: Pinhole,
    /// Where its focal length came from.
    pub focal_from: FocalFrom,
    /// How the hands were solved.
    pub solver: Solver,
    /// The hands, in the detector's order (most confident palm first).
    pub hands: Vec<HandRecord>,
    /// Every pair of hands' relative placement.
    pub relative: Vec<Relative>,
}

/// The camera of a `w x h` photo: `focal` (pixels) or the EXIF's or the default, the
/// principal point `principal` or the image's centre.
pub fn camera_for(w: u32, h: u32, focal: Option<f64>, principal: Option<[f64; 2]>, exif_35mm: Option<f64>) -> (Pinhole, FocalFrom) {
    let (f, from) = focal_length(w, h, focal, exif_35mm);
    let mut cam = Pinhole::centred(f, w, h);
    if let Some(p) = principal {
        cam.principal = p;
    }
    (cam, from)
}

/// Solves every found hand with `solver`, places each in `camera`'s frame, and relates
/// every pair. A hand that cannot be solved is an error naming it.
pub fn reconstruct(stages: &Stages<'_>, found: &[Found], solver: Solver, camera: Pinhole, focal_from: FocalFrom, image: String, size: (u32, u32)) -> Result<Scene> {
    use rayon::prelude::*;
    let placed = |k: &Keypoints2d, i: usize| -> Result<HandRecord> {
        let mut r = stages.solve(k, solver).map_err(|e| Error::Invalid(format!("hand {}: {e}", i + 1)))?;
        // The scene's file is the same bytes for the same photo: no timings in it.
        r.seconds = None;
        stages.place(k, &mut r, camera, focal_from);
        Ok(r)
    };
    let hands: Vec<HandRecord> = found
        .par_iter()
        .enumerate()
        .map(|(i, f)| {
            // The side is weighed on the 2D network's readings: a network that read the
            // landmark model's depth would agree with it by construction. The reading that
            // wins is then read again with its depth, where the depth network is loaded.
            let weigh = f.evidence.is_some() && stages.side.is_some();
            let redo = weigh && f.keypoints.depth.is_some() && stages.depth_net.is_some();
            let k = if redo { Keypoints2d { depth: None, ..f.keypoints.clone() } } else { f.keypoints.clone() };
            let mut r = placed(&k, i)?;
            if let (Some(ev), Some(w)) = (&f.evidence, stages.side) {
                let a = depth_agreement(&r, ev);
                // The detector's side as a sign: the left reading's agreement is `a` for a
                // left hand and about `-a` for a right one. The odds are the detector's
                // reading's over the other, given the detector's reading's agreement.
                let d = if f.keypoints.is_left { 1.0 } else { -1.0 };
                let odds_for = |agreement: f64| w.left_log_odds(f.appearance, ev.handedness, d * agreement) * d;
                let odds = odds_for(a);
                let mut side = SideDecision {
                    reading: "detector".into(),
                    detector_is_left: f.keypoints.is_left,
                    handedness: ev.handedness,
                    agreement: a,
                    other_agreement: None,
                    appearance: f.appearance,
                    log_odds: odds,
                };
                // The other reading is solved when it wins or comes close; if it cannot be
                // solved, the detector's reading stands.
                if let Some(other) = (odds < SIDE_CLOSE_MARGIN).then(|| placed(&k.other_reading(), i).ok()).flatten() {
                    let b = depth_agreement(&other, ev);
                    // Both agreements known: the detector's reading's is taken as half their
                    // difference.
                    let odds = odds_for((a - b) / 2.0);
                    side.other_agreement = Some(b);
                    side.log_odds = odds.abs();
                    let loser = if odds < 0.0 {
                        side.reading = "evidence".into();
                        (side.agreement, side.other_agreement) = (b, Some(a));
                        std::mem::replace(&mut r, other)
                    } else {
                        other
                    };
                    r.runner_up = Some(Box::new(loser));
                }
                r.side = Some(side);
            }
            if redo {
                let k = if r.is_left == f.keypoints.is_left { f.keypoints.clone() } else { f.keypoints.other_reading() };
                // Should the depth's reading fail, the 2D one stands.
                if let Ok(mut d) = placed(&k, i) {
                    (d.side, d.runner_up) = (r.side.take(), r.runner_up.take());
                    r = d;
                }
            }
            r.confidence = f.confidence;
            r.detector = f.evidence.clone();
            Ok(r)
        })
        .collect::<Result<_>>()?;
    let mut relative = vec![];
    for a in 0..hands.len() {
        for b in a + 1..hands.len() {
            let (ca, cb) = (hands[a].camera.as_ref(), hands[b].camera.as_ref());
            if let (Some(ca), Some(cb)) = (ca, cb) {
                let d = [cb.joints3d[0][0] - ca.joints3d[0][0], cb.joints3d[0][1] - ca.joints3d[0][1], cb.joints3d[0][2] - ca.joints3d[0][2]];
                relative.push(Relative { from: a, to: b, wrist_offset: d, distance: (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() });
            }
        }
    }
    Ok(Scene { image, width: size.0, height: size.1, camera, focal_from, solver, hands, relative })
}

/// A hand's label in the pictures: its number (from 1) and side.
pub fn label(k: usize, r: &HandRecord) -> String {
    format!("{} {}", k + 1, if r.is_left { "left" } else { "right" })
}

/// The scene's pictures: `overlay.png` (the meshes over the photo, cropped around the hands
/// and scaled to `size` pixels on the longer side) and `views.png` (each hand over the photo,
/// from the front, behind and the side, in `size / 2`-pixel panels).
pub fn pictures(img: &image::RgbImage, scene: &Scene, model_faces: &[[u32; 3]], size: u32) -> (image::RgbImage, image::RgbImage) {
    use wildhand_render::overlay::{Drawn, hands_overlay, hands_views};
    let faces: Vec<Vec<[u32; 3]>> = scene.hands.iter().map(|h| h.faces(model_faces)).collect();
    let drawn: Vec<Drawn> =
        scene.hands.iter().zip(&faces).enumerate().map(|(k, (h, f))| Drawn { vertices: &h.vertices, faces: f, s: h.s, t: h.t, joints2d: &h.joints2d, label: label(k, h) }).collect();
    // A close call's runner-up gets a row of its own in the views, under its winner's.
    let runners: Vec<(usize, &HandRecord, Vec<[u32; 3]>)> =
        scene.hands.iter().enumerate().filter(|(_, h)| h.side.as_ref().is_some_and(SideDecision::close)).filter_map(|(k, h)| h.runner_up.as_deref().map(|r| (k, r, r.faces(model_faces)))).collect();
    let mut rows: Vec<Drawn> = vec![];
    for (k, d) in drawn.iter().enumerate() {
        rows.push(Drawn { label: d.label.clone(), ..*d });
        for (_, r, f) in runners.iter().filter(|(j, _, _)| *j == k) {
            rows.push(Drawn { vertices: &r.vertices, faces: f, s: r.s, t: r.t, joints2d: &r.joints2d, label: format!("{} runner-up", label(k, r)) });
        }
    }
    rayon::join(|| hands_overlay(img, &drawn, 0.3, size), || hands_views(img, &rows, (size / 2).max(64)))
}

/// The keypoints `k` as the camera turned to face the hand sees them, where weak
/// perspective would draw them at the depths that `rec` (solved from `k`) gives them
/// ([`FacingView::to_weak`]), with the relative depth scaled as the turn scales the
/// keypoints' spread; and the view. These are what the network reads to place a hand
/// ([`Stages::place`]). `None` when the view cannot be made, or a joint would lie nearer
/// than a tenth of the hand's depth (no hand a camera sees whole).
pub fn facing_keypoints(k: &Keypoints2d, rec: &HandRecord, camera: &Pinhole) -> Option<(Keypoints2d, FacingView)> {
    let view = FacingView::towards(camera, &k.points, &k.confidence)?;
    // A weak-perspective solve reads an off-axis hand as the facing camera sees it, so
    // `rec`'s depths are already the facing view's; its scale is the image's, which the
    // turn magnifies or shrinks by the ratio of the keypoints' spreads.
    let z: Vec<f64> = rec.joints3d.iter().map(|p| p[2]).collect();
    let mean = z.iter().sum::<f64>() / z.len().max(1) as f64;
    let turned: Vec<[f64; 2]> = k.points.iter().map(|p| view.point(p)).collect::<Option<_>>()?;
    let spread = |q: &[[f64; 2]]| {
        let w: Vec<(&[f64; 2], &f64)> = q.iter().zip(&k.confidence).filter(|(_, c)| **c > 0.0).collect();
        let n = w.len().max(1) as f64;
        let c = w.iter().fold([0.0; 2], |a, (p, _)| [a[0] + p[0] / n, a[1] + p[1] / n]);
        (w.iter().map(|(p, _)| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sum::<f64>() / n).sqrt()
    };
    let ratio = spread(&turned) / spread(&k.points);
    let depth = camera.focal / (rec.s * ratio);
    if !(depth.is_finite() && depth > 0.0) || z.len() != k.points.len() || z.iter().any(|d| depth + d - mean < 0.1 * depth) {
        return None;
    }
    let mut points = k.points;
    for ((p, q), d) in points.iter_mut().zip(&turned).zip(&z) {
        *p = view.to_weak(q, d - mean, depth);
    }
    // The relative depth is in the image's pixels, which the turn scales as it scales the
    // spread.
    let depth_px = k.depth.map(|d| d.map(|z| z * ratio));
    Some((Keypoints2d { points, depth: depth_px, ..k.clone() }, view))
}
