//! One hand in an image's frame: the record that `predict`, `fit2d` and `reconstruct` all
//! write ([`HandRecord`]), the one map from a solver's frame into the image's ([`ToImage`]:
//! a crop, or the mirrored frame a left hand is solved in), and the hand's place in a
//! pinhole camera's frame ([`CameraFrame`]).
//!
//! The record's contract, for right and left hands alike: `joints2d = s Pi(R joints3d') + t`
//! where `R = rodrigues(rot)` and `joints3d'` are the model's joints of `betas` and `pose`
//! (the left model's, the mirror of the right one, for a mirrored hand), and
//! `joints3d = R joints3d'`, so also `joints2d = s joints3d.xy + t`. `vertices` are `R V`
//! likewise. In the camera's frame the hand is `R_cam X + T` ([`CameraFrame`]).

use serde::{Deserialize, Serialize};
use wildhand_data::crop::CropWindow;
use wildhand_fit::{Fitter, PinholeStart};
use wildhand_model::PoseConfig;
use wildhand_model::anatomy::{Anatomy, Plausibility, Thresholds};
use wildhand_model::camera::{FacingView, Pinhole, WeakPerspective, place};
use wildhand_model::data::mirror_axis_angle;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::Mesh;
use wildhand_model::mirror::Mirror;
use wildhand_model::rotation::{log_map, mat_mul, mat_vec, rodrigues};

/// A similarity of the plane that takes a solver's frame into the image's:
/// `u = scale * (+-u') + offset_u`, `v = scale * v' + offset_v`, minus when `mirrored`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToImage {
    /// Image pixels per frame pixel.
    pub scale: f64,
    /// Whether the frame is the image mirrored (a left hand solved as a right one).
    pub mirrored: bool,
    /// Where the frame's origin lands (image pixels).
    pub offset: [f64; 2],
}

impl ToImage {
    /// The image's own frame.
    pub const IDENTITY: ToImage = ToImage { scale: 1.0, mirrored: false, offset: [0.0, 0.0] };

    /// The frame [`wildhand_model::keypoint_file::Keypoints2d::as_right`] puts a hand in:
    /// mirrored about `u = 0` for a left hand, the image itself for a right one.
    pub fn as_right(is_left: bool) -> ToImage {
        ToImage { mirrored: is_left, ..ToImage::IDENTITY }
    }

    /// The inverse of [`CropWindow::map`]: crop pixels to source pixels.
    pub fn from_window(w: &CropWindow) -> ToImage {
        let ou = if w.mirrored { (w.size as f64 - 0.5) / w.k + w.x0 } else { 0.5 / w.k + w.x0 };
        ToImage { scale: 1.0 / w.k, mirrored: w.mirrored, offset: [ou, 0.5 / w.k + w.y0] }
    }

    /// A frame point in image pixels.
    pub fn point(&self, q: [f64; 2]) -> [f64; 2] {
        let [u, v] = Mirror(self.mirrored).point2(q);
        [self.scale * u + self.offset[0], self.scale * v + self.offset[1]]
    }

    /// A 3D point (`R X`, metres) as the image's hand has it: x negated when mirrored.
    pub fn point3(&self, p: [f64; 3]) -> [f64; 3] {
        Mirror(self.mirrored).point3(p)
    }
}

/// A hand solved in some frame (the network's crop, the fit's observation): its model
/// parameters, its weak-perspective camera in that frame, and what they give.
#[derive(Clone, Debug)]
pub struct Solved {
    /// Shape coefficients.
    pub betas: Vec<f64>,
    /// Pose (PCA coefficients or axis-angle values).
    pub pose: Vec<f64>,
    /// The camera, in the frame's pixels.
    pub camera: WeakPerspective,
    /// `s Pi(R J) + t`, the frame's pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
    /// `R V`, metres.
    pub vertices: Vec<[f64; 3]>,
    /// Whether `pose` holds axis-angle values (mirrored like `rot`) rather than PCA
    /// coefficients (which carry over to the mirrored model as they are).
    pub axis_angle: bool,
    /// How plausible the hand is (a fit always says; see [`Solved::assess`] for the rest).
    pub plausibility: Option<Plausibility>,
}

impl Solved {
    /// Fills in the plausibility report, where there is none yet, measured by `anatomy`
    /// with the hand's pose in `cfg`'s space (nothing when the pose's length differs).
    pub fn assess(&mut self, anatomy: &Anatomy, cfg: &PoseConfig) {
        if self.plausibility.is_none() && self.pose.len() == cfg.space.len() {
            let flat: Vec<f64> = self.joints3d.iter().flatten().copied().collect();
            self.plausibility = Some(anatomy.assess(cfg, &self.betas, &self.pose, &flat, &Thresholds::default()));
        }
    }
}

impl Solved {
    /// A network's prediction with its plausibility report (measured on `net`'s model).
    pub fn predicted(p: wildhand_net::predict::Prediction, net: &wildhand_net::predict::Predictor) -> Solved {
        let mut s = Solved::from(p);
        s.assess(net.anatomy(), &PoseConfig { space: wildhand_model::PoseSpace::Pca(s.pose.len()), flat_hand_mean: false });
        s
    }
}

impl From<wildhand_net::predict::Prediction> for Solved {
    fn from(p: wildhand_net::predict::Prediction) -> Solved {
        Solved {
            betas: p.betas,
            pose: p.pose,
            camera: WeakPerspective { rot: p.rot, t: p.t, s: p.s },
            joints2d: p.joints2d,
            joints3d: p.joints3d,
            vertices: p.vertices,
            axis_angle: false,
            plausibility: None,
        }
    }
}

impl From<wildhand_fit::FitResult> for Solved {
    fn from(f: wildhand_fit::FitResult) -> Solved {
        Solved {
            betas: f.betas,
            pose: f.pose,
            camera: WeakPerspective { rot: f.camera.rot, t: f.camera.t, s: f.camera.s },
            joints2d: f.joints2d,
            joints3d: f.joints3d,
            vertices: f.vertices,
            axis_angle: false,
            plausibility: Some(f.plausibility),
        }
    }
}

/// What a fit reports of itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitInfo {
    /// The final objective E.
    pub objective: f64,
    /// Dogleg iterations of the final solve.
    pub iterations: usize,
    /// Which start won.
    pub hypothesis: usize,
    /// Where the fit started: `net`, `net-flip`, `search` or `search-fallback`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

/// Where the focal length came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FocalFrom {
    /// Given by the user (`--focal`).
    Flag,
    /// The photo's EXIF FocalLengthIn35mmFilm.
    Exif,
    /// [`DEFAULT_FOV_DEG`] across the image's longer side.
    Default,
}

/// The field of view taken across a photo's longer side when neither the user nor the
/// EXIF gives a focal length: 53.13 degrees, so the focal length equals the longer side
/// in pixels (a 36 mm lens on a 35 mm frame, between a phone's main camera and a portrait lens).
pub const DEFAULT_FOV_DEG: f64 = 53.130_102_354_155_98;

/// The diagonal of a 35 mm film frame (36 x 24 mm), in millimetres.
pub const FILM_DIAGONAL_MM: f64 = 43.266_615_305_567_87;

/// The focal length in pixels of a `w x h` photo: `flag` if given, else the EXIF 35 mm
/// equivalent (`f35 * diagonal_px / 43.27 mm`, the diagonal convention), else
/// [`DEFAULT_FOV_DEG`] across the longer side.
pub fn focal_length(w: u32, h: u32, flag: Option<f64>, exif_35mm: Option<f64>) -> (f64, FocalFrom) {
    if let Some(f) = flag {
        return (f, FocalFrom::Flag);
    }
    if let Some(f35) = exif_35mm.filter(|f| f.is_finite() && *f > 0.0) {
        let diag = ((w as f64).powi(2) + (h as f64).powi(2)).sqrt();
        return (f35 * diag / FILM_DIAGONAL_MM, FocalFrom::Exif);
    }
    let long = w.max(h) as f64;
    (long / 2.0 / (DEFAULT_FOV_DEG.to_radians() / 2.0).tan(), FocalFrom::Default)
}

/// A hand in a pinhole camera's frame (metres; x right, y down, z forward).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    /// The camera: focal length and principal point (pixels).
    pub intrinsics: Pinhole,
    /// Where the focal length came from.
    pub focal_from: FocalFrom,
    /// How the hand was placed: `facing` (solved again on its keypoints as a camera turned
    /// to face the hand sees them, with perspective's depth scaling taken out, and placed
    /// exactly; see [`FacingView`]), `rigid` (the weak-perspective hand moved as a rigid
    /// body) or `refit` (then refitted under the pinhole camera to the weak-perspective
    /// keypoints, so that its image is the overlay's). Under `facing` and `refit` its shape
    /// and pose are its own, below.
    pub method: String,
    /// The model's rotation into the camera's frame (axis-angle): camera-frame points are
    /// `R_cam X + translation` for the model's points X of `betas` and `pose` below. It is
    /// R turned towards the ray through the hand (weak perspective looks along z, a pinhole
    /// along the ray).
    pub rot: [f64; 3],
    /// The translation (metres).
    pub translation: [f64; 3],
    /// Shape coefficients of the camera-frame hand.
    pub betas: Vec<f64>,
    /// Pose of the camera-frame hand (as the record's `pose`).
    pub pose: Vec<f64>,
    /// The 21 keypoints in the camera's frame.
    pub joints3d: Vec<[f64; 3]>,
    /// The mesh's vertices in the camera's frame.
    pub vertices: Vec<[f64; 3]>,
    /// RMS distance (pixels) between the pinhole images of the camera-frame keypoints and
    /// `joints2d`.
    pub reprojection_rms_px: f64,
    /// The largest such distance (pixels).
    pub reprojection_max_px: f64,
}

impl CameraFrame {
    /// The hand moved to `translation` as a rigid body (every point shifted alike), its
    /// reprojection measured again against `joints2d`.
    pub fn moved_to(&mut self, translation: [f64; 3], joints2d: &[[f64; 2]]) {
        let d = [translation[0] - self.translation[0], translation[1] - self.translation[1], translation[2] - self.translation[2]];
        for p in self.joints3d.iter_mut().chain(self.vertices.iter_mut()) {
            *p = [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
        }
        self.translation = translation;
        (self.reprojection_rms_px, self.reprojection_max_px) = reprojection(&self.intrinsics, &self.joints3d, joints2d);
    }
}

/// RMS and largest distance (pixels) between the pinhole images of `points` and `target`.
fn reprojection(cam: &Pinhole, points: &[[f64; 3]], target: &[[f64; 2]]) -> (f64, f64) {
    let errs: Vec<f64> = points.iter().zip(target).map(|(q, x)| cam.project(q).map_or(f64::INFINITY, |p| ((p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2)).sqrt())).collect();
    let n = errs.len().max(1) as f64;
    ((errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt(), errs.iter().cloned().fold(0.0, f64::max))
}

/// Which of a detected hand's evidence the network reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Inputs {
    /// The 21 keypoints alone (the 2D network).
    #[serde(rename = "2d")]
    TwoD,
    /// The keypoints and the landmark model's relative depth of each (the depth network),
    /// where the hand has it; a hand without it (from a keypoint file) is read by the 2D
    /// network.
    #[serde(rename = "depth")]
    Depth,
}

impl Inputs {
    /// The name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Inputs::TwoD => "2d",
            Inputs::Depth => "depth",
        }
    }
}

/// One hand in an image's frame; see the module's contract.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandRecord {
    /// Whether it is a left hand.
    pub is_left: bool,
    /// Whether it was solved mirrored, as a right hand: its 3D points are the right
    /// model's with x negated, its faces are turned, and `rot` and `pose` are the left
    /// model's (the right ones through [`mirror_axis_angle`]; PCA coefficients carry over).
    pub mirrored: bool,
    /// The detector's confidence in the hand, when a detector found it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
    /// Shape coefficients.
    pub betas: Vec<f64>,
    /// Pose (PCA coefficients or axis-angle values).
    pub pose: Vec<f64>,
    /// The rotation R (axis-angle).
    pub rot: [f64; 3],
    /// The translation t (image pixels).
    pub t: [f64; 2],
    /// The scale s (image pixels per metre).
    pub s: f64,
    /// `s Pi(R J) + t`, image pixels, OpenPose order.
    pub joints2d: Vec<[f64; 2]>,
    /// `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
    /// `R V`, metres.
    pub vertices: Vec<[f64; 3]>,
    /// Units of the 3D points.
    pub units: String,
    /// The hand in a pinhole camera's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraFrame>,
    /// What the hand detector's landmark model said beyond the keypoints: handedness,
    /// relative depth and world landmarks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector: Option<wildhand_detect::pipeline::Evidence>,
    /// How the side and the depth reading were decided (see
    /// [`SideDecision`]), when the detector's evidence was there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<SideDecision>,
    /// The reading that lost, when both were solved: the other side, its depth mirrored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runner_up: Option<Box<HandRecord>>,
    /// The fit's own report, when a fit made the hand.
    #[serde(default, skip_serializing_if = "Option::is_none", flatten)]
    pub fit: Option<FitInfo>,
    /// What the network that read it took in, when a network read it: the keypoints
    /// (`2d`), or with the landmark model's relative depth (`depth`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<Inputs>,
    /// Seconds the solve took.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// How far the hand lies outside what a real hand does, with any warnings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plausibility: Option<Plausibility>,
}

impl HandRecord {
    /// The hand's warnings: its plausibility report's, then a close call on its side.
    pub fn warnings(&self) -> Vec<String> {
        let mut out: Vec<String> = self.plausibility.iter().flat_map(|p| p.warnings.iter().cloned()).collect();
        if let (Some(side), Some(other)) = (self.side.as_ref().filter(|s| s.close()), self.runner_up.as_deref()) {
            let name = |left: bool| if left { "left" } else { "right" };
            out.push(format!(
                "its side was a close call: read as a {} hand, at odds of {:.1} to 1 over the {} reading (depth agreement {:.2} against {:.2}); both are in hands.json (runner_up) and views.png",
                name(self.is_left),
                side.log_odds.exp(),
                name(other.is_left),
                side.agreement,
                side.other_agreement.unwrap_or(f64::NAN)
            ));
        }
        out
    }

    /// A hand solved in a frame, taken into the image by `map`: `s` scaled, `t` and
    /// `joints2d` mapped as points, 3D points mirrored and `rot` through the model's
    /// mirror when the frame is mirrored.
    pub fn from_frame(h: Solved, is_left: bool, map: ToImage) -> HandRecord {
        let (mut rot, mut pose) = (h.camera.rot.to_vec(), h.pose);
        if map.mirrored {
            mirror_axis_angle(&mut rot);
            if h.axis_angle {
                mirror_axis_angle(&mut pose);
            }
        }
        HandRecord {
            is_left,
            mirrored: map.mirrored,
            confidence: None,
            detector: None,
            side: None,
            runner_up: None,
            betas: h.betas,
            pose,
            rot: [rot[0], rot[1], rot[2]],
            t: map.point(h.camera.t),
            s: h.camera.s * map.scale,
            joints2d: h.joints2d.iter().map(|q| map.point(*q)).collect(),
            joints3d: h.joints3d.iter().map(|p| map.point3(*p)).collect(),
            vertices: h.vertices.iter().map(|p| map.point3(*p)).collect(),
            units: "m".into(),
            camera: None,
            fit: None,
            inputs: None,
            seconds: None,
            plausibility: h.plausibility,
        }
    }

    /// The weak-perspective camera in the image.
    pub fn weak(&self) -> WeakPerspective {
        WeakPerspective { rot: self.rot, t: self.t, s: self.s }
    }

    /// The model's faces as this hand's mesh has them (turned when mirrored).
    pub fn faces(&self, model_faces: &[[u32; 3]]) -> Vec<[u32; 3]> {
        if self.mirrored { model_faces.iter().map(|f| [f[0], f[2], f[1]]).collect() } else { model_faces.to_vec() }
    }

    /// The mesh `R V` with its keypoints `R J`.
    pub fn mesh(&self, model_faces: &[[u32; 3]]) -> Mesh {
        Mesh { vertices: self.vertices.clone(), faces: self.faces(model_faces), keypoints: self.joints3d.clone() }
    }

    /// The mesh in the camera's frame (see [`HandRecord::place`]), if placed.
    pub fn camera_mesh(&self, model_faces: &[[u32; 3]]) -> Option<Mesh> {
        self.camera.as_ref().map(|c| Mesh { vertices: c.vertices.clone(), faces: self.faces(model_faces), keypoints: c.joints3d.clone() })
    }

    /// Places the hand in the camera `cam`'s frame as a rigid body: the rotation and
    /// translation whose pinhole images of the keypoints best match `joints2d` (see
    /// [`wildhand_model::camera::place`]). Hands far from the camera (small in the image,
    /// near its centre) land within a pixel; see [`HandRecord::place_refit`] for the rest.
    pub fn place(&mut self, cam: Pinhole, focal_from: FocalFrom) {
        let p = place(&self.weak(), &self.joints3d, &cam);
        self.camera = Some(self.moved(p.rotation, p.translation, cam, focal_from, "rigid", &self.joints2d));
    }

    /// This hand moved rigidly into a camera's frame, `rotation * p + translation` for its
    /// points `p = R X`; its reprojection measured against `target`.
    fn moved(&self, rc: wildhand_model::rotation::Mat3<f64>, t: [f64; 3], cam: Pinhole, focal_from: FocalFrom, method: &str, target: &[[f64; 2]]) -> CameraFrame {
        let shift = |v: &Vec<[f64; 3]>| -> Vec<[f64; 3]> {
            v.iter()
                .map(|q| {
                    let w = mat_vec(&rc, q);
                    [w[0] + t[0], w[1] + t[1], w[2] + t[2]]
                })
                .collect()
        };
        let joints3d = shift(&self.joints3d);
        let (rms, max) = reprojection(&cam, &joints3d, target);
        CameraFrame {
            intrinsics: cam,
            focal_from,
            method: method.into(),
            rot: log_map(&mat_mul(&rc, &rodrigues(&self.rot))),
            translation: t,
            betas: self.betas.clone(),
            pose: self.pose.clone(),
            vertices: shift(&self.vertices),
            joints3d,
            reprojection_rms_px: rms,
            reprojection_max_px: max,
        }
    }

    /// Places the hand in the camera's frame as `solved` lies there: `solved` is the same
    /// hand solved again on its keypoints taken into `view` ([`FacingView::to_weak`]), so
    /// that a weak-perspective solve reads them as the pinhole drew them. Its placement is
    /// rigid and exact ([`FacingView::place`]); the camera-frame hand takes `solved`'s shape
    /// and pose, and its reprojection is measured against this record's `joints2d`.
    pub fn place_facing(&mut self, solved: &HandRecord, view: &FacingView, focal_from: FocalFrom) {
        let (rc, t) = view.place(&solved.weak(), &solved.joints3d);
        self.camera = Some(solved.moved(rc, t, view.camera, focal_from, "facing", &self.joints2d));
    }

    /// Places the hand rigidly ([`HandRecord::place`]), then refits it under the pinhole
    /// camera to its own `joints2d` with `fitter` (whose pose space is the record's), so
    /// the camera-frame hand's image is the weak-perspective overlay's even where
    /// perspective is strong (a hand near the camera or the image's edge). The rigid
    /// placement stays when the refit does not reproject better.
    pub fn place_refit(&mut self, fitter: &Fitter<'_>, cam: Pinhole, focal_from: FocalFrom) {
        self.place(cam, focal_from);
        let Some(rigid) = self.camera.clone() else { return };
        let axis_angle = matches!(fitter.options().pose.space, wildhand_model::PoseSpace::AxisAngle);
        // The fit works in the right model's frame: mirror a mirrored hand in, and back out.
        let m = self.mirrored;
        let flip = |v: &[f64; 3]| Mirror(m).axis_angle(*v);
        let flip_pose = |p: &[f64]| {
            let mut p = p.to_vec();
            if m && axis_angle {
                mirror_axis_angle(&mut p);
            }
            p
        };
        let mut obs = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], depth: None, is_left: false };
        for (o, p) in obs.points.iter_mut().zip(&self.joints2d) {
            *o = [if m { -p[0] } else { p[0] }, p[1]];
        }
        let cam_r = Pinhole { principal: [if m { -cam.principal[0] } else { cam.principal[0] }, cam.principal[1]], ..cam };
        let t = rigid.translation;
        let start = PinholeStart { rot: flip(&rigid.rot), translation: [if m { -t[0] } else { t[0] }, t[1], t[2]], betas: self.betas.clone(), pose: flip_pose(&self.pose) };
        let Ok(f) = fitter.fit_pinhole(&obs, &cam_r, &start) else { return };
        let back = |v: &Vec<[f64; 3]>| v.iter().map(|p| [if m { -p[0] } else { p[0] }, p[1], p[2]]).collect::<Vec<_>>();
        let joints3d = back(&f.joints3d);
        let (rms, max) = reprojection(&cam, &joints3d, &self.joints2d);
        if rms.is_nan() || rms >= rigid.reprojection_rms_px || !f.vertices.iter().flatten().all(|x| x.is_finite()) {
            return;
        }
        self.camera = Some(CameraFrame {
            intrinsics: cam,
            focal_from,
            method: "refit".into(),
            rot: flip(&f.rot),
            translation: [if m { -f.translation[0] } else { f.translation[0] }, f.translation[1], f.translation[2]],
            betas: f.betas,
            pose: flip_pose(&f.pose),
            vertices: back(&f.vertices),
            joints3d,
            reprojection_rms_px: rms,
            reprojection_max_px: max,
        });
    }

    /// Every number must be finite to be written: the first that is not, named.
    pub fn check_finite(&self) -> Result<(), String> {
        let fields: [(&str, Vec<f64>); 7] = [
            ("s", vec![self.s]),
            ("t", self.t.to_vec()),
            ("rot", self.rot.to_vec()),
            ("betas", self.betas.clone()),
            ("pose", self.pose.clone()),
            ("joints2d", self.joints2d.iter().flatten().copied().collect()),
            ("vertices", self.vertices.iter().flatten().copied().collect()),
        ];
        match fields.iter().find(|(_, v)| !v.iter().all(|x| x.is_finite())) {
            Some((name, _)) => Err(format!("the solved hand's {name} is not finite")),
            None => Ok(()),
        }
    }

    /// The tight box of `joints2d`: `[u0, v0, u1, v1]`.
    pub fn box2d(&self) -> [f64; 4] {
        wildhand_model::keypoints::tight_box(self.joints2d.iter())
    }
}

/// How a hand's side, and with it its depth reading, was decided (see
/// [`crate::reconstruct::SideWeights`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideDecision {
    /// Which reading won: `detector` (the detector's side) or `evidence` (the other side,
    /// its depth mirrored, which the weighed evidence favoured).
    pub reading: String,
    /// The side the detector's handedness gave.
    pub detector_is_left: bool,
    /// The detector's handedness score (above 0.5: a right hand).
    pub handedness: f32,
    /// The chosen reading's agreement with the landmark model's depth ([`crate::reconstruct::depth_agreement`]).
    pub agreement: f64,
    /// The other reading's, when it was solved (it won or came within
    /// [`SIDE_CLOSE_MARGIN`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub other_agreement: Option<f64>,
    /// The side network's log-odds that the hand is left, when it read the hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub appearance: Option<f64>,
    /// The weighed evidence's log-odds of the chosen reading over the other.
    #[serde(default)]
    pub log_odds: f64,
}

/// Under this margin (log-odds) between the two readings the decision is a close call: the
/// other reading is solved too, the views draw it beside the winner, and the page says so.
pub const SIDE_CLOSE_MARGIN: f64 = 1.0;

impl SideDecision {
    /// The winner's log-odds over the runner-up's, when both readings were solved.
    pub fn margin(&self) -> Option<f64> {
        self.other_agreement.map(|_| self.log_odds)
    }

    /// Whether both readings were solved and the margin is under [`SIDE_CLOSE_MARGIN`].
    pub fn close(&self) -> bool {
        self.margin().is_some_and(|m| m < SIDE_CLOSE_MARGIN)
    }
}
