//! The fit objective, initialisation and the multi-hypothesis search.

use crate::dogleg::{self, Problem};
use rayon::prelude::*;
use wildhand_model::anatomy::{Anatomy, LIMITS, PHALANGES, Plausibility, Thresholds};
use wildhand_model::camera::Pinhole;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::keypoints::NUM_KEYPOINTS;
use wildhand_model::keypoints::{INDEX_MCP, LITTLE_MCP, WRIST};
use wildhand_model::rotation::dot;
use wildhand_model::rotation::{Mat3, mat_vec, rodrigues, rodrigues_with_derivatives};
use wildhand_model::{HandModel, Params, PoseConfig};

/// 2D keypoints to fit: 21 points in OpenPose order with a weight each (the detector's
/// confidence; 0 or a non-finite point means missing).
pub type Observation = Keypoints2d;

/// The weak-perspective camera `x = s Pi(R X) + t`.
pub type Camera = wildhand_model::camera::WeakPerspective;

/// How the 2D residuals are measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Units {
    /// Pixels of the input (the paper's objective), so the priors' strength depends on the
    /// image's resolution.
    Pixels,
    /// Percent of the side of the observed keypoints' tight box: the same hand costs the
    /// same at any resolution, and the priors' weights mean the same everywhere.
    BoxPercent,
}

/// Fit settings. The defaults are the plausible objective: the paper's terms with the 2D
/// residuals in units of the hand's size and robust to outliers, a prior on shape in the
/// model's own units, anatomical joint ranges, a self-penetration term and phalanx
/// proportions (see [`wildhand_model::anatomy`]). [`FitOptions::paper`] is the paper's
/// objective exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Pose parametrisation (PCA with 10 components by default, hands_mean added).
    pub pose: PoseConfig,
    /// Weight of `|beta|^2` (1e4 in the paper; the model's shape coefficients are in standard
    /// deviations, so this is a Mahalanobis prior).
    pub shape_weight: f64,
    /// Weight of `|theta|^2` (1 in the paper).
    pub pose_weight: f64,
    /// The 2D residuals' units.
    pub units: Units,
    /// Geman-McClure scale of the 2D term, in the residuals' units (`None`: squared, as the
    /// paper): a keypoint off by `e` costs `e^2 sigma^2 / (sigma^2 + e^2)`.
    pub robust: Option<f64>,
    /// Weight of the squared excess of each joint angle beyond its range, per degree^2.
    pub limit_weight: f64,
    /// Weight of the squared overlap of the finger and palm capsules, per mm^2.
    pub penetration_weight: f64,
    /// Weight of the squared excess of a phalanx-length ratio beyond 15% of the template's,
    /// per percent^2.
    pub proportion_weight: f64,
    /// PCA pose only: how many prior standard deviations a coefficient may reach freely, and
    /// the weight of its squared excess beyond (`None`: no bound).
    pub pose_bound: Option<(f64, f64)>,
    /// Where the search runs when it differs from `pose`: the starts are searched and
    /// probed in this smaller PCA space, and the best is carried into `pose` (coefficients
    /// padded with zeros, or turned into axis-angle) and solved there to convergence.
    pub search_pose: Option<PoseConfig>,
    /// Number of rotation hypotheses (1 = the identity only).
    pub hypotheses: usize,
    /// Dogleg iterations every hypothesis gets before the best quarter is kept (which then
    /// gets twice as many, and so on down to two, which are solved to convergence).
    pub probe_iterations: usize,
    /// Settings of the final solve.
    pub solver: dogleg::Options,
}

/// The fit's convergence: it stops when a full Gauss-Newton step lowers the objective by
/// less than this fraction. The objective's tail is linear (its residuals do not vanish),
/// and from here on the iterations move the keypoints by thousandths of a pixel: on
/// image_1's detected hand, 1e-6 against 1e-10 takes 22 iterations instead of 40 and moves
/// the 2D keypoints by at most 0.0034 px and the 3D ones by 0.03 mm, and the 300 cases of
/// `wildhand bench fit2d` keep their mean errors to four digits (1.929 px, 13.137 mm).
pub const RELATIVE_TOL: f64 = 1e-6;

/// The share of a template's phalanx ratio a fitted one may depart by freely.
pub const PROPORTION_BAND: f64 = 0.15;

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            pose: PoseConfig { space: wildhand_model::PoseSpace::Pca(45), flat_hand_mean: false },
            search_pose: Some(PoseConfig::default()),
            shape_weight: PLAUSIBLE.shape_weight,
            pose_weight: PLAUSIBLE.pose_weight,
            units: Units::BoxPercent,
            robust: Some(PLAUSIBLE.robust),
            limit_weight: PLAUSIBLE.limit_weight,
            penetration_weight: PLAUSIBLE.penetration_weight,
            proportion_weight: PLAUSIBLE.proportion_weight,
            pose_bound: PLAUSIBLE.pose_bound,
            hypotheses: 32,
            probe_iterations: 8,
            solver: dogleg::Options { max_iterations: 200, relative_tol: RELATIVE_TOL, ..Default::default() },
        }
    }
}

/// The plausible objective's weights, chosen on held-out synthetic keypoints
/// (`wildhand bench fit2d --poses plausible`, with the detector's measured noise and with
/// 2.5 px noise).
pub struct PlausibleWeights {
    /// Shape.
    pub shape_weight: f64,
    /// Pose.
    pub pose_weight: f64,
    /// Geman-McClure scale, percent of the keypoint box.
    pub robust: f64,
    /// Joint ranges.
    pub limit_weight: f64,
    /// Penetration.
    pub penetration_weight: f64,
    /// Proportions.
    pub proportion_weight: f64,
    /// The PCA coefficients' bound and its weight.
    pub pose_bound: Option<(f64, f64)>,
}

/// The defaults of the plausible objective.
pub const PLAUSIBLE: PlausibleWeights =
    PlausibleWeights { shape_weight: 100.0, pose_weight: 3.0, robust: 30.0, limit_weight: 1.0, penetration_weight: 10.0, proportion_weight: 1.0, pose_bound: Some((3.5, 1000.0)) };

impl FitOptions {
    /// The paper's objective exactly: `sum_i p_i |s Pi(R J_i) + t - x_i|^2 + 1e4 |beta|^2 +
    /// |theta|^2`, residuals in pixels, no other term.
    pub fn paper() -> Self {
        FitOptions {
            shape_weight: 1e4,
            pose_weight: 1.0,
            units: Units::Pixels,
            robust: None,
            limit_weight: 0.0,
            penetration_weight: 0.0,
            proportion_weight: 0.0,
            pose_bound: None,
            pose: PoseConfig::default(),
            search_pose: None,
            ..Default::default()
        }
    }
}

/// A finished fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    /// Shape coefficients.
    pub betas: Vec<f64>,
    /// Pose values (PCA coefficients or axis-angle).
    pub pose: Vec<f64>,
    /// The camera.
    pub camera: Camera,
    /// `R J` in metres (21 keypoints, OpenPose order).
    pub joints3d: Vec<[f64; 3]>,
    /// `s Pi(R J) + t` in the input's pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// `R V` in metres: the posed, rotated mesh.
    pub vertices: Vec<[f64; 3]>,
    /// The final objective E.
    pub objective: f64,
    /// Dogleg iterations of the final solve.
    pub iterations: usize,
    /// Which rotation hypothesis won.
    pub hypothesis: usize,
    /// How far the hand lies outside what a real hand does.
    pub plausibility: Plausibility,
}

/// Where a pinhole fit starts (see [`Fitter::fit_pinhole`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PinholeStart {
    /// The rotation R (axis-angle) into the camera's frame.
    pub rot: [f64; 3],
    /// The translation T (metres): camera-frame points are `R X + T`.
    pub translation: [f64; 3],
    /// Shape coefficients.
    pub betas: Vec<f64>,
    /// Pose values in the fitter's pose space.
    pub pose: Vec<f64>,
}

/// The result of a fit under a pinhole camera.
#[derive(Clone, Debug, PartialEq)]
pub struct PinholeFit {
    /// The rotation R (axis-angle).
    pub rot: [f64; 3],
    /// The translation T (metres).
    pub translation: [f64; 3],
    /// Shape coefficients.
    pub betas: Vec<f64>,
    /// Pose values.
    pub pose: Vec<f64>,
    /// `R J + T`, metres, camera frame.
    pub joints3d: Vec<[f64; 3]>,
    /// Their pinhole images, pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// `R V + T`, metres, camera frame.
    pub vertices: Vec<[f64; 3]>,
    /// The final objective.
    pub objective: f64,
    /// Dogleg iterations.
    pub iterations: usize,
}

/// A fitter bound to a model.
pub struct Fitter<'m> {
    model: &'m HandModel<f64>,
    options: FitOptions,
    /// The mean hand's 21 keypoints (zero shape and pose), where every start begins.
    mean: Vec<f64>,
    anatomy: Anatomy,
    /// Joint angles as an affine map of the pose: offset (45) and matrix (45 x np).
    angle_map: (Vec<f64>, Vec<f64>),
    /// The fitter of the search space, when it differs.
    search: Option<Box<Fitter<'m>>>,
}

/// Most dogleg iterations of the refinement in the full pose space after a search in a
/// smaller one (it starts at the search's optimum).
const REFINE_ITERATIONS: usize = 30;

/// Parameter layout: rot (3), t (2), log s (1), betas (nb), pose (np).
const CAM: usize = 6;

struct Objective<'a> {
    model: &'a HandModel<f64>,
    opt: &'a FitOptions,
    obs: &'a Observation,
    sqrt_w: [f64; NUM_KEYPOINTS],
    /// Pixels to the residuals' units.
    unit: f64,
    anatomy: &'a Anatomy,
    angle_map: &'a (Vec<f64>, Vec<f64>),
    /// Under a pinhole camera the camera block is rot (3), T (3) instead of rot, t, log s.
    pinhole: Option<Pinhole>,
}

impl Objective<'_> {
    /// The residual rows of each term after the 2D ones: (priors and the PCA bound, limits,
    /// penetration, proportions).
    fn rows(&self) -> (usize, usize, usize, usize) {
        let (nb, np) = (self.model.num_betas(), self.opt.pose.space.len());
        let on = |w: f64, n: usize| if w > 0.0 { n } else { 0 };
        let bound = if self.bound().is_some() { np } else { 0 };
        (nb + np + bound, on(self.opt.limit_weight, 45), on(self.opt.penetration_weight, self.anatomy.pairs().len()), on(self.opt.proportion_weight, 10))
    }

    /// The PCA bound, when it applies.
    fn bound(&self) -> Option<(f64, f64)> {
        self.opt.pose_bound.filter(|&(_, w)| w > 0.0 && matches!(self.opt.pose.space, wildhand_model::PoseSpace::Pca(_)))
    }
}

impl Problem for Objective<'_> {
    fn dims(&self) -> (usize, usize) {
        let (nb, np) = (self.model.num_betas(), self.opt.pose.space.len());
        let (a, b, c, d) = self.rows();
        (2 * NUM_KEYPOINTS + a + b + c + d, CAM + nb + np)
    }

    fn eval(&self, x: &[f64], r: &mut [f64], jac: Option<&mut [f64]>) {
        let (nb, np) = (self.model.num_betas(), self.opt.pose.space.len());
        let n = CAM + nb + np;
        let rot = [x[0], x[1], x[2]];
        let s = x[5].exp();
        let betas = &x[CAM..CAM + nb];
        let pose = &x[CAM + nb..];
        let params = Params { betas, pose, global_orient: &[0.0; 3] };
        let (rm, drm) = rodrigues_with_derivatives(&rot);
        let want_jac = jac.is_some();
        let (kp, kj, kcols) = if want_jac {
            match self.model.keypoint_jacobian(&self.opt.pose, &params) {
                Ok(j) => (j.values.clone(), j.jacobian, j.cols),
                Err(_) => (vec![f64::NAN; 63], vec![0.0; 63], 1),
            }
        } else {
            match self.model.keypoints(&self.opt.pose, &params) {
                Ok(k) => (k, vec![], 0),
                Err(_) => (vec![f64::NAN; 63], vec![], 0),
            }
        };
        let mut jac = jac;
        if let Some(j) = jac.as_deref_mut() {
            j.fill(0.0);
        }
        // dX_k/dparam for keypoint i, model frame.
        let dk = |i: usize, c: usize| [kj[(3 * i) * kcols + c], kj[(3 * i + 1) * kcols + c], kj[(3 * i + 2) * kcols + c]];
        let mut de = vec![0.0; 2 * n];
        for i in 0..NUM_KEYPOINTS {
            let w = self.sqrt_w[i];
            if w == 0.0 {
                r[2 * i] = 0.0;
                r[2 * i + 1] = 0.0;
                continue;
            }
            let p = [kp[3 * i], kp[3 * i + 1], kp[3 * i + 2]];
            let q = mat_vec(&rm, &p);
            // The error e (pixels) and, when asked, de/dx (two rows of n).
            let mut e = [0.0; 2];
            if let Some(cam) = &self.pinhole {
                // P = R p + T, u = f P_x / P_z + c_x, v likewise.
                let pc = [q[0] + x[3], q[1] + x[4], q[2] + x[5]];
                let z = if pc[2] > 1e-6 { pc[2] } else { f64::NAN };
                let f = cam.focal / z;
                for d in 0..2 {
                    e[d] = f * pc[d] + cam.principal[d] - self.obs.points[i][d];
                }
                if want_jac {
                    for d in 0..2 {
                        // d u_d / d P = f / z (e_d - P_d / z e_z).
                        let g = |v: [f64; 3]| f * (v[d] - pc[d] / z * v[2]);
                        let row = &mut de[d * n..(d + 1) * n];
                        for a in 0..3 {
                            row[a] = g(mat_vec(&drm[a], &p));
                            let mut ea = [0.0; 3];
                            ea[a] = 1.0;
                            row[3 + a] = g(ea);
                        }
                        for c in 0..nb + np {
                            row[CAM + c] = g(mat_vec(&rm, &dk(i, c)));
                        }
                    }
                }
            } else {
                for d in 0..2 {
                    e[d] = s * q[d] + x[3 + d] - self.obs.points[i][d];
                }
                if want_jac {
                    for d in 0..2 {
                        let row = &mut de[d * n..(d + 1) * n];
                        for a in 0..3 {
                            row[a] = s * mat_vec(&drm[a], &p)[d];
                        }
                        row[3] = if d == 0 { 1.0 } else { 0.0 };
                        row[4] = if d == 1 { 1.0 } else { 0.0 };
                        row[5] = s * q[d];
                        // Model parameters: s Pi(R dX/dparam).
                        for c in 0..nb + np {
                            let dx = dk(i, c);
                            row[CAM + c] = s * (rm[3 * d] * dx[0] + rm[3 * d + 1] * dx[1] + rm[3 * d + 2] * dx[2]);
                        }
                    }
                }
            }
            // In the residuals' units, then robustified: r = w g(|e|^2) e with
            // g(q) = sigma / sqrt(sigma^2 + q), so |r|^2 = w^2 rho(|e|) (Geman-McClure).
            let e = [e[0] * self.unit, e[1] * self.unit];
            let q2 = e[0] * e[0] + e[1] * e[1];
            let (g, dg) = match self.opt.robust {
                Some(sigma) => {
                    let t = sigma * sigma + q2;
                    (sigma / t.sqrt(), -0.5 * sigma / (t * t.sqrt()))
                }
                None => (1.0, 0.0),
            };
            r[2 * i] = w * g * e[0];
            r[2 * i + 1] = w * g * e[1];
            let Some(j) = jac.as_deref_mut() else { continue };
            for c in 0..n {
                let (d0, d1) = (de[c] * self.unit, de[n + c] * self.unit);
                let de_q = 2.0 * (e[0] * d0 + e[1] * d1);
                j[(2 * i) * n + c] = w * (g * d0 + dg * de_q * e[0]);
                j[(2 * i + 1) * n + c] = w * (g * d1 + dg * de_q * e[1]);
            }
        }
        // Priors.
        let (sb, sp) = (self.opt.shape_weight.sqrt(), self.opt.pose_weight.sqrt());
        let m0 = 2 * NUM_KEYPOINTS;
        for b in 0..nb {
            r[m0 + b] = sb * betas[b];
        }
        for k in 0..np {
            r[m0 + nb + k] = sp * pose[k];
        }
        if let Some(j) = jac.as_deref_mut() {
            for b in 0..nb {
                j[(m0 + b) * n + CAM + b] = sb;
            }
            for k in 0..np {
                j[(m0 + nb + k) * n + CAM + nb + k] = sp;
            }
        }
        // The PCA bound: a coefficient's excess beyond `b` standard deviations.
        if let Some((b, w)) = self.bound() {
            let (sw, m1) = (w.sqrt(), m0 + nb + np);
            for k in 0..np {
                let excess = pose[k].abs() - b;
                r[m1 + k] = sw * excess.max(0.0);
                if let (Some(j), true) = (jac.as_deref_mut(), excess > 0.0) {
                    j[(m1 + k) * n + CAM + nb + k] = sw * pose[k].signum();
                }
            }
        }
        let (priors, limits, pens, props) = self.rows();
        let mut m = m0 + priors;
        // Joint ranges: the excess of each angle (degrees) beyond its range.
        if limits > 0 {
            let sl = self.opt.limit_weight.sqrt();
            let (offset, matrix) = self.angle_map;
            for (k, lim) in LIMITS.iter().flat_map(|l| l.ranges()).enumerate() {
                let deg = (offset[k] + (0..np).map(|c| matrix[k * np + c] * pose[c]).sum::<f64>()).to_degrees();
                let sign = if deg < lim[0] {
                    -1.0
                } else if deg > lim[1] {
                    1.0
                } else {
                    0.0
                };
                r[m + k] = sl * ((lim[0] - deg).max(0.0) + (deg - lim[1]).max(0.0));
                if let (Some(j), true) = (jac.as_deref_mut(), sign != 0.0) {
                    for c in 0..np {
                        j[(m + k) * n + CAM + nb + c] = sl * sign * matrix[k * np + c].to_degrees();
                    }
                }
            }
            m += limits;
        }
        // Self-penetration: the overlap (mm) of each capsule pair.
        if pens > 0 {
            let sq = self.opt.penetration_weight.sqrt();
            r[m..m + pens].fill(0.0);
            for c in self.anatomy.contacts(&kp) {
                let k = c.index;
                r[m + k] = sq * 1000.0 * c.depth;
                let Some(j) = jac.as_deref_mut() else { continue };
                let caps = self.anatomy.capsules();
                let (a, b) = (&caps[c.pair.0], &caps[c.pair.1]);
                // d depth = -d distance = -u . (dP - dQ), P = A0 + s (A1 - A0), Q likewise.
                let ends = [(a.ends[0], -(1.0 - c.at.0)), (a.ends[1], -c.at.0), (b.ends[0], 1.0 - c.at.1), (b.ends[1], c.at.1)];
                for col in 0..nb + np {
                    let mut v = 0.0;
                    for &(kpi, f) in &ends {
                        v += f * dot(&c.normal, &dk(kpi, col));
                    }
                    j[(m + k) * n + CAM + col] = sq * 1000.0 * v;
                }
            }
            m += pens;
        }
        // Proportions: each phalanx ratio's departure from the template's beyond the band.
        if props > 0 {
            let sq = self.opt.proportion_weight.sqrt();
            let tmpl = self.anatomy.template_ratios();
            for (digit, bones) in PHALANGES.iter().enumerate() {
                let bone = |k: usize| {
                    let (a, b) = bones[k];
                    let v = [kp[3 * b] - kp[3 * a], kp[3 * b + 1] - kp[3 * a + 1], kp[3 * b + 2] - kp[3 * a + 2]];
                    let l = dot(&v, &v).sqrt().max(1e-12);
                    (l, [v[0] / l, v[1] / l, v[2] / l])
                };
                for k in 0..2 {
                    let ((l1, u1), (l2, u2)) = (bone(k), bone(k + 1));
                    let ratio = l2 / l1;
                    let dep = ratio / tmpl[digit][k] - 1.0;
                    let excess = dep.abs() - PROPORTION_BAND;
                    let row = m + 2 * digit + k;
                    r[row] = sq * 100.0 * excess.max(0.0);
                    if let (Some(j), true) = (jac.as_deref_mut(), excess > 0.0) {
                        let (a1, b1) = bones[k];
                        let (a2, b2) = bones[k + 1];
                        for col in 0..nb + np {
                            let dl1 = dot(&u1, &wildhand_model::rotation::sub(&dk(b1, col), &dk(a1, col)));
                            let dl2 = dot(&u2, &wildhand_model::rotation::sub(&dk(b2, col), &dk(a2, col)));
                            let dratio = ratio * (dl2 / l2 - dl1 / l1);
                            j[row * n + CAM + col] = sq * 100.0 * dep.signum() * dratio / tmpl[digit][k];
                        }
                    }
                }
            }
        }
    }
}

/// The side of the tight box of the usable keypoints (at least 1e-9).
fn box_side(obs: &Observation) -> f64 {
    let seen = (0..NUM_KEYPOINTS).filter(|&i| obs.confidence[i] > 0.0 && obs.points[i].iter().all(|v| v.is_finite())).map(|i| obs.points[i]);
    wildhand_model::keypoints::box_side(seen).max(1e-9)
}

/// `count` rotations spread evenly over SO(3) (a super-Fibonacci spiral of unit
/// quaternions, Alexa 2022), as axis-angle vectors. The first is the identity.
pub fn rotation_hypotheses(count: usize) -> Vec<[f64; 3]> {
    let mut out = vec![[0.0; 3]];
    let n = count.saturating_sub(1);
    let phi = 2f64.sqrt();
    let psi = 1.533_751_168_755_204_3;
    for i in 0..n {
        let s = i as f64 + 0.5;
        let (r, big_r) = ((s / n as f64).sqrt(), (1.0 - s / n as f64).sqrt());
        let (a, b) = (2.0 * std::f64::consts::PI * s / phi, 2.0 * std::f64::consts::PI * s / psi);
        let q = [r * a.sin(), r * a.cos(), big_r * b.sin(), big_r * b.cos()]; // (x, y, z, w)
        let (v, w) = ([q[0], q[1], q[2]], q[3]);
        let vn = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let angle = 2.0 * vn.atan2(w);
        out.push(if vn < 1e-12 { [0.0; 3] } else { [v[0] / vn * angle, v[1] / vn * angle, v[2] / vn * angle] });
    }
    out.truncate(count.max(1));
    out
}

/// Errors of a fit.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// Too few usable keypoints.
    #[error("only {0} keypoints have a positive confidence; the fit needs at least 3")]
    TooFewKeypoints(usize),
    /// Bad options.
    #[error("invalid fit options: {0}")]
    Options(String),
    /// A setting out of range (see [`crate::settings::Settings::check`]), naming the setting (the command line names its flag).
    #[error("{0}")]
    Setting(String),
    /// From the hand model (kept as the cause).
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
}

impl<'m> Fitter<'m> {
    /// A fitter for `model`.
    pub fn new(model: &'m HandModel<f64>, options: FitOptions) -> Result<Self, FitError> {
        Fitter::with_anatomy(model, options, Anatomy::new(model)?)
    }

    /// As [`Fitter::new`], with the model's anatomy already built (the search fitter shares
    /// its parent's).
    fn with_anatomy(model: &'m HandModel<f64>, options: FitOptions, anatomy: Anatomy) -> Result<Self, FitError> {
        options.pose.validate().map_err(|e| FitError::Options(e.to_string()))?;
        if !(options.shape_weight >= 0.0 && options.pose_weight >= 0.0 && options.shape_weight.is_finite() && options.pose_weight.is_finite()) {
            return Err(FitError::Options("regularisation weights must be finite and non-negative".into()));
        }
        for (name, w) in [("limit", options.limit_weight), ("penetration", options.penetration_weight), ("proportion", options.proportion_weight)] {
            if !(w >= 0.0 && w.is_finite()) {
                return Err(FitError::Options(format!("the {name} weight must be finite and non-negative, not {w}")));
            }
        }
        if let Some((b, w)) = options.pose_bound
            && !(b > 0.0 && b.is_finite() && w >= 0.0 && w.is_finite())
        {
            return Err(FitError::Options(format!("the pose bound must be a positive number of standard deviations with a finite, non-negative weight, not {b} and {w}")));
        }
        if let Some(sigma) = options.robust
            && !(sigma > 0.0 && sigma.is_finite())
        {
            return Err(FitError::Options(format!("the robust scale must be a positive number, not {sigma}")));
        }
        let (nb, np) = (model.num_betas(), options.pose.space.len());
        let mean = model.keypoints(&options.pose, &Params { betas: &vec![0.0; nb], pose: &vec![0.0; np], global_orient: &[0.0; 3] })?;
        let angle_map = anatomy.angle_map(&options.pose);
        let search = match options.search_pose {
            Some(sp) if sp != options.pose => {
                if !matches!(sp.space, wildhand_model::PoseSpace::Pca(_)) || sp.flat_hand_mean != options.pose.flat_hand_mean {
                    return Err(FitError::Options("the search pose space must be PCA, with the fit's mean pose".into()));
                }
                Some(Box::new(Fitter::with_anatomy(model, FitOptions { pose: sp, search_pose: None, ..options.clone() }, anatomy.clone())?))
            }
            _ => None,
        };
        Ok(Fitter { model, options, mean, anatomy, angle_map, search })
    }

    /// The options.
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// The model's anatomy (joint ranges and frames, capsules, proportions).
    pub fn anatomy(&self) -> &Anatomy {
        &self.anatomy
    }

    /// The plausibility of a hand in this fitter's pose space, from its shape, pose and 21
    /// keypoints (any rigid frame), with the default warning thresholds.
    pub fn plausibility(&self, betas: &[f64], pose: &[f64], keypoints: &[[f64; 3]]) -> Plausibility {
        let flat: Vec<f64> = keypoints.iter().flatten().copied().collect();
        self.anatomy.assess(&self.options.pose, betas, pose, &flat, &Thresholds::default())
    }

    fn objective<'a>(&'a self, obs: &'a Observation) -> Objective<'a> {
        let mut sqrt_w = [0.0; NUM_KEYPOINTS];
        for i in 0..NUM_KEYPOINTS {
            let ok = obs.points[i].iter().all(|v| v.is_finite());
            sqrt_w[i] = if ok && obs.confidence[i] > 0.0 { obs.confidence[i].sqrt() } else { 0.0 };
        }
        let unit = match self.options.units {
            Units::Pixels => 1.0,
            Units::BoxPercent => 100.0 / box_side(obs),
        };
        Objective { model: self.model, opt: &self.options, obs, sqrt_w, unit, anatomy: &self.anatomy, angle_map: &self.angle_map, pinhole: None }
    }

    /// The starting point for a rotation: the mean hand, s and t matching the keypoints'
    /// weighted spread and centre.
    fn start(&self, obj: &Objective<'_>, rot: [f64; 3]) -> Vec<f64> {
        let mean_kp = &self.mean;
        let (nb, np) = (self.model.num_betas(), self.options.pose.space.len());
        let rm: Mat3<f64> = rodrigues(&rot);
        let (mut wsum, mut cx, mut cp) = (0.0, [0.0; 2], [0.0; 2]);
        let proj: Vec<[f64; 3]> = (0..NUM_KEYPOINTS).map(|i| mat_vec(&rm, &[mean_kp[3 * i], mean_kp[3 * i + 1], mean_kp[3 * i + 2]])).collect();
        for i in 0..NUM_KEYPOINTS {
            let w = obj.sqrt_w[i].powi(2);
            wsum += w;
            for d in 0..2 {
                cx[d] += w * obj.obs.points[i][d];
                cp[d] += w * proj[i][d];
            }
        }
        for d in 0..2 {
            cx[d] /= wsum;
            cp[d] /= wsum;
        }
        let (mut sx, mut sp) = (0.0, 0.0);
        for i in 0..NUM_KEYPOINTS {
            let w = obj.sqrt_w[i].powi(2);
            for d in 0..2 {
                sx += w * (obj.obs.points[i][d] - cx[d]).powi(2);
                sp += w * (proj[i][d] - cp[d]).powi(2);
            }
        }
        let s = (sx / sp.max(1e-12)).sqrt().max(1e-6);
        let mut x = vec![0.0; CAM + nb + np];
        x[..3].copy_from_slice(&rot);
        x[3] = cx[0] - s * cp[0];
        x[4] = cx[1] - s * cp[1];
        x[5] = s.ln();
        x
    }

    /// Fits the model to `obs`.
    pub fn fit(&self, obs: &Observation) -> Result<FitResult, FitError> {
        if let Some(search) = &self.search {
            return self.refine(obs, search.fit(obs)?);
        }
        let obj = self.objective(obs);
        let visible = obj.sqrt_w.iter().filter(|&&w| w > 0.0).count();
        if visible < 3 {
            return Err(FitError::TooFewKeypoints(visible));
        }
        let hyps = rotation_hypotheses(self.options.hypotheses.max(1));
        // Successive halving: every hypothesis gets a few iterations, the best quarter gets
        // twice as many more, and the best two are carried to convergence.
        let mut alive: Vec<(usize, dogleg::Report)> = hyps
            .iter()
            .enumerate()
            .map(|(k, rot)| {
                let x0 = self.start(&obj, *rot);
                let cost = {
                    let (m, _) = obj.dims();
                    let mut r = vec![0.0; m];
                    obj.eval(&x0, &mut r, None);
                    r.iter().map(|v| v * v).sum()
                };
                (k, dogleg::Report { x: x0, cost, iterations: 0, evaluations: 1, stop: dogleg::Stop::MaxIterations })
            })
            .collect();
        let mut budget = self.options.probe_iterations;
        while alive.len() > 2 {
            for (_, rep) in alive.iter_mut() {
                *rep = dogleg::solve(&obj, &rep.x, &dogleg::Options { max_iterations: budget, ..self.options.solver });
            }
            alive.sort_by(|a, b| a.1.cost.total_cmp(&b.1.cost));
            alive.truncate(alive.len().div_ceil(4).max(2));
            budget *= 2;
        }
        let mut best: Option<(usize, dogleg::Report)> = None;
        for (k, rep) in alive {
            let rep = dogleg::solve(&obj, &rep.x, &self.options.solver);
            if best.as_ref().is_none_or(|(_, b)| rep.cost < b.cost) {
                best = Some((k, rep));
            }
        }
        let (hypothesis, rep) = best.ok_or(FitError::TooFewKeypoints(0))?;
        Ok(self.result(&rep, hypothesis)?)
    }

    /// Carries a fit of the search space into this fitter's pose space and solves it there.
    fn refine(&self, obs: &Observation, coarse: FitResult) -> Result<FitResult, FitError> {
        let obj = self.objective(obs);
        let x0 = self.start_vector(&coarse.camera, &coarse.betas, &coarse.pose);
        let rep = dogleg::solve(&obj, &x0, &dogleg::Options { max_iterations: REFINE_ITERATIONS.min(self.options.solver.max_iterations), ..self.options.solver });
        let rep = dogleg::Report { iterations: rep.iterations + coarse.iterations, ..rep };
        Ok(self.result(&rep, coarse.hypothesis)?)
    }

    fn result(&self, rep: &dogleg::Report, hypothesis: usize) -> Result<FitResult, wildhand_model::Error> {
        let (nb, np) = (self.model.num_betas(), self.options.pose.space.len());
        let x = &rep.x;
        let camera = Camera { rot: [x[0], x[1], x[2]], t: [x[3], x[4]], s: x[5].exp() };
        let betas = x[CAM..CAM + nb].to_vec();
        let pose = x[CAM + nb..CAM + nb + np].to_vec();
        let out = self.model.forward(&self.options.pose, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
        let rm = rodrigues(&camera.rot);
        let rot3 = |s: &[f64]| s.chunks_exact(3).map(|c| mat_vec(&rm, &[c[0], c[1], c[2]])).collect::<Vec<_>>();
        let joints3d = rot3(&out.keypoints);
        let joints2d = joints3d.iter().map(|q| [camera.s * q[0] + camera.t[0], camera.s * q[1] + camera.t[1]]).collect();
        let plausibility = self.plausibility(&betas, &pose, &joints3d);
        Ok(FitResult { betas, pose, camera, joints3d, joints2d, vertices: rot3(&out.vertices), objective: rep.cost, iterations: rep.iterations, hypothesis, plausibility })
    }

    /// Fits the model to `obs` from given starts (a camera, shape and pose each, as a
    /// network predicts them: PCA coefficients of the model's components, hands_mean
    /// added), each solved to convergence; the best wins (`hypothesis` is its index). Shape
    /// and pose are converted to this fitter's pose space: PCA coefficients are cut or
    /// padded with zeros, and for axis-angle the coefficients become `sum c_k component_k`.
    pub fn fit_from(&self, obs: &Observation, starts: &[(Camera, Vec<f64>, Vec<f64>)]) -> Result<FitResult, FitError> {
        if let Some(search) = &self.search {
            return self.refine(obs, search.fit_from(obs, starts)?);
        }
        let obj = self.objective(obs);
        let visible = obj.sqrt_w.iter().filter(|&&w| w > 0.0).count();
        if visible < 3 {
            return Err(FitError::TooFewKeypoints(visible));
        }
        let mut best: Option<(usize, dogleg::Report)> = None;
        for (k, (cam, betas, coeffs)) in starts.iter().enumerate() {
            let x0 = self.start_vector(cam, betas, coeffs);
            if x0.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let rep = dogleg::solve(&obj, &x0, &self.options.solver);
            if best.as_ref().is_none_or(|(_, b)| rep.cost < b.cost) {
                best = Some((k, rep));
            }
        }
        let (hypothesis, rep) = best.ok_or_else(|| FitError::Options("no start with finite values".into()))?;
        Ok(self.result(&rep, hypothesis)?)
    }

    /// As [`Fitter::fit_from`], cheaper and leaning on the first start: every start gets
    /// `probe_iterations` iterations, and a later one replaces the first only if its cost is
    /// below `(1 - margin)` times the first's; the chosen one is then solved to convergence.
    /// With a network's prediction first, `margin` says how much better another reading must
    /// explain the keypoints before the network's own reading is given up.
    pub fn fit_from_first(&self, obs: &Observation, starts: &[(Camera, Vec<f64>, Vec<f64>)], margin: f64) -> Result<FitResult, FitError> {
        if let Some(search) = &self.search {
            return self.refine(obs, search.fit_from_first(obs, starts, margin)?);
        }
        let obj = self.objective(obs);
        let visible = obj.sqrt_w.iter().filter(|&&w| w > 0.0).count();
        if visible < 3 {
            return Err(FitError::TooFewKeypoints(visible));
        }
        let probe = dogleg::Options { max_iterations: self.options.probe_iterations, ..self.options.solver };
        // The probes are independent (a start and its flip): side by side on rayon's
        // threads, in the starts' order.
        let probed: Vec<(usize, dogleg::Report)> = starts
            .par_iter()
            .enumerate()
            .filter_map(|(k, (cam, betas, coeffs))| {
                let x0 = self.start_vector(cam, betas, coeffs);
                x0.iter().all(|v| v.is_finite()).then(|| (k, dogleg::solve(&obj, &x0, &probe)))
            })
            .collect();
        let (first, rest) = probed.split_first().ok_or_else(|| FitError::Options("no start with finite values".into()))?;
        let mut pick = first;
        for p in rest {
            if p.1.cost < (1.0 - margin) * first.1.cost && p.1.cost < pick.1.cost {
                pick = p;
            }
        }
        let rep = dogleg::solve(&obj, &pick.1.x, &self.options.solver);
        let (k, rep) = (pick.0, dogleg::Report { iterations: rep.iterations + pick.1.iterations, ..rep });
        Ok(self.result(&rep, k)?)
    }

    /// Fits `obs` from a previous solution in this fitter's own space (`camera`, `betas`,
    /// and `pose` as this fitter's pose values, as a [`FitResult`] of it holds them), with
    /// at most `iterations` dogleg iterations: a video frame's fit, warm-started from the
    /// frame before it. No search and no refinement.
    pub fn fit_warm(&self, obs: &Observation, camera: &Camera, betas: &[f64], pose: &[f64], iterations: usize) -> Result<FitResult, FitError> {
        let obj = self.objective(obs);
        let visible = obj.sqrt_w.iter().filter(|&&w| w > 0.0).count();
        if visible < 3 {
            return Err(FitError::TooFewKeypoints(visible));
        }
        let x0 = self.own_vector(camera, betas, pose)?;
        let rep = dogleg::solve(&obj, &x0, &dogleg::Options { max_iterations: iterations, ..self.options.solver });
        Ok(self.result(&rep, 0)?)
    }

    /// The hand at given parameters in this fitter's own space (see [`Fitter::fit_warm`]),
    /// as a result whose objective is that of `obs` there and whose iterations are 0: a
    /// smoothed solution's mesh and keypoints.
    pub fn evaluate(&self, obs: &Observation, camera: &Camera, betas: &[f64], pose: &[f64]) -> Result<FitResult, FitError> {
        let obj = self.objective(obs);
        let x = self.own_vector(camera, betas, pose)?;
        let (m, _) = obj.dims();
        let mut r = vec![0.0; m];
        obj.eval(&x, &mut r, None);
        let cost = r.iter().map(|v| v * v).sum();
        Ok(self.result(&dogleg::Report { x, cost, iterations: 0, evaluations: 1, stop: dogleg::Stop::MaxIterations }, 0)?)
    }

    /// `[rot, t, log s, betas, pose]` from values already in this fitter's space.
    fn own_vector(&self, camera: &Camera, betas: &[f64], pose: &[f64]) -> Result<Vec<f64>, FitError> {
        let (nb, np) = (self.model.num_betas(), self.options.pose.space.len());
        if betas.len() != nb || pose.len() != np {
            return Err(FitError::Options(format!("a start with {} shape and {} pose values; the fit has {nb} and {np}", betas.len(), pose.len())));
        }
        let mut x = vec![camera.rot[0], camera.rot[1], camera.rot[2], camera.t[0], camera.t[1], camera.s.max(1e-9).ln()];
        x.extend(betas);
        x.extend(pose);
        if x.iter().any(|v| !v.is_finite()) {
            return Err(FitError::Options("a start with values that are not finite".into()));
        }
        Ok(x)
    }

    /// Refits the hand under a pinhole camera `cam` (image pixels): the same objective
    /// with `s Pi(R J) + t` replaced by the pinhole image of `R J + T`, from `start`
    /// (rotation, translation in metres, shape, and pose in this fitter's pose space or as
    /// fewer PCA coefficients, carried over as [`Fitter::fit_from`] carries them), with
    /// the same priors. Used to place a hand that a weak-perspective solve found in the
    /// camera's frame so that its pinhole image is where the weak camera drew it.
    pub fn fit_pinhole(&self, obs: &Observation, cam: &Pinhole, start: &PinholeStart) -> Result<PinholeFit, FitError> {
        let (nb, np) = (self.model.num_betas(), self.options.pose.space.len());
        if start.betas.len() != nb || start.pose.len() > np.max(45) {
            return Err(FitError::Options(format!("the start has {} shape and {} pose values; the fit has {nb} and {np}", start.betas.len(), start.pose.len())));
        }
        if !(cam.focal.is_finite() && cam.focal > 0.0 && start.translation[2] > 0.0) {
            return Err(FitError::Options("a pinhole fit needs a positive focal length and the hand in front of the camera".into()));
        }
        let mut obj = self.objective(obs);
        obj.pinhole = Some(*cam);
        let visible = obj.sqrt_w.iter().filter(|&&w| w > 0.0).count();
        if visible < 3 {
            return Err(FitError::TooFewKeypoints(visible));
        }
        let mut x0 = start.rot.to_vec();
        x0.extend(start.translation);
        x0.extend(&start.betas);
        // A start in this space as it is; a shorter PCA one (a network's) carried over.
        if start.pose.len() == np {
            x0.extend(&start.pose);
        } else {
            x0.extend(self.pose_in_space(&start.pose));
        }
        let rep = dogleg::solve(&obj, &x0, &self.options.solver);
        let x = &rep.x;
        let (rot, translation) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
        let (betas, pose) = (x[CAM..CAM + nb].to_vec(), x[CAM + nb..].to_vec());
        let out = self.model.forward(&self.options.pose, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
        let rm = rodrigues(&rot);
        let place = |s: &[f64]| {
            s.chunks_exact(3)
                .map(|c| {
                    let q = mat_vec(&rm, &[c[0], c[1], c[2]]);
                    [q[0] + translation[0], q[1] + translation[1], q[2] + translation[2]]
                })
                .collect::<Vec<_>>()
        };
        let joints3d = place(&out.keypoints);
        let joints2d = joints3d.iter().map(|p| cam.project(p).unwrap_or([f64::NAN; 2])).collect();
        Ok(PinholeFit { rot, translation, betas, pose, joints2d, vertices: place(&out.vertices), joints3d, objective: rep.cost, iterations: rep.iterations })
    }

    /// The parameter vector of a start (see [`Fitter::fit_from`]).
    fn start_vector(&self, cam: &Camera, betas: &[f64], coeffs: &[f64]) -> Vec<f64> {
        let nb = self.model.num_betas();
        let mut x = vec![cam.rot[0], cam.rot[1], cam.rot[2], cam.t[0], cam.t[1], cam.s.max(1e-9).ln()];
        x.extend((0..nb).map(|i| betas.get(i).copied().unwrap_or(0.0)));
        x.extend(self.pose_in_space(coeffs));
        x
    }

    /// PCA coefficients in this fitter's pose space: cut or padded with zeros, or for
    /// axis-angle `sum c_k component_k` (the mean pose is added by both alike).
    fn pose_in_space(&self, coeffs: &[f64]) -> Vec<f64> {
        let np = self.options.pose.space.len();
        match self.options.pose.space {
            wildhand_model::PoseSpace::Pca(_) => (0..np).map(|i| coeffs.get(i).copied().unwrap_or(0.0)).collect(),
            wildhand_model::PoseSpace::AxisAngle => {
                let comps = &self.model.data().hands_components;
                let mut aa = vec![0.0; np];
                for (k, c) in coeffs.iter().enumerate().take(comps.len() / np.max(1)) {
                    for (i, a) in aa.iter_mut().enumerate() {
                        *a += c * comps[k * np + i];
                    }
                }
                aa
            }
        }
    }

    /// The RMS distance of the fitted keypoints from the observed ones (weighted by
    /// confidence), over the observation's tight box side: how well a fit explains the
    /// keypoints, whatever the image's size.
    pub fn residual_in_boxes(&self, obs: &Observation, fit: &FitResult) -> f64 {
        let (mut sq, mut w) = (0.0, 0.0);
        for i in 0..NUM_KEYPOINTS {
            let c = obs.confidence[i];
            let p = obs.points[i];
            if c.is_nan() || c <= 0.0 || !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            sq += c * ((fit.joints2d[i][0] - p[0]).powi(2) + (fit.joints2d[i][1] - p[1]).powi(2));
            w += c;
        }
        (sq / w.max(1e-12)).sqrt() / box_side(obs)
    }

    /// The objective E at given parameters (for checks and comparisons); the pose is
    /// carried into this fitter's space as [`Fitter::fit_from`] carries a start's.
    pub fn objective_at(&self, obs: &Observation, camera: &Camera, betas: &[f64], pose: &[f64]) -> f64 {
        let obj = self.objective(obs);
        let (m, _) = obj.dims();
        let x = self.start_vector(camera, betas, pose);
        let mut r = vec![0.0; m];
        obj.eval(&x, &mut r, None);
        r.iter().map(|v| v * v).sum()
    }

    /// Residuals and Jacobian of the objective at a parameter vector `[rot, t, log s,
    /// betas, pose]`, for cross-checks with other solvers.
    pub fn residuals(&self, obs: &Observation, x: &[f64], jac: Option<&mut [f64]>) -> Vec<f64> {
        let obj = self.objective(obs);
        let (m, _) = obj.dims();
        let mut r = vec![0.0; m];
        obj.eval(x, &mut r, jac);
        r
    }

    /// Residuals and Jacobian of the pinhole objective of [`Fitter::fit_pinhole`] at
    /// `[rot, T, betas, pose]`, for checks.
    pub fn pinhole_residuals(&self, obs: &Observation, cam: &Pinhole, x: &[f64], jac: Option<&mut [f64]>) -> Vec<f64> {
        let mut obj = self.objective(obs);
        obj.pinhole = Some(*cam);
        let (m, _) = obj.dims();
        let mut r = vec![0.0; m];
        obj.eval(x, &mut r, jac);
        r
    }

    /// The starting parameter vector for rotation hypothesis `rot`.
    pub fn start_point(&self, obs: &Observation, rot: [f64; 3]) -> Vec<f64> {
        self.start(&self.objective(obs), rot)
    }

    /// The number of parameters.
    pub fn num_params(&self) -> usize {
        CAM + self.model.num_betas() + self.options.pose.space.len()
    }
}

/// The other reading of a nearly flat hand under weak perspective: mirroring depth
/// (z to -z) maps a plane's points onto the same plane turned about the line where it meets
/// a plane parallel to the image, so the projection is the same. Given the camera rotation
/// and the rotated 3D keypoints `R J`, returns the rotation `Q R` (axis-angle) with `Q` that
/// turn: about the palm's in-image axis `a = n x z`, by the angle taking `b = n x a` to
/// its depth mirror. The palm's normal `n` comes from the wrist and the index and little
/// finger bases. `None` when the palm faces the camera squarely (no distinct reading).
pub fn depth_flip(rot: &[f64; 3], joints3d: &[[f64; 3]]) -> Option<[f64; 3]> {
    use wildhand_model::rotation::{cross, dot, log_map, mat_mul, norm, rodrigues, scale, sub};
    if joints3d.len() < 18 {
        return None;
    }
    let n = cross(&sub(&joints3d[INDEX_MCP], &joints3d[WRIST]), &sub(&joints3d[LITTLE_MCP], &joints3d[WRIST]));
    let n = scale(&n, 1.0 / norm(&n).max(1e-12));
    let a = cross(&n, &[0.0, 0.0, 1.0]);
    if norm(&a) < 1e-3 {
        return None;
    }
    let a = scale(&a, 1.0 / norm(&a));
    let b = cross(&n, &a);
    let mb = [b[0], b[1], -b[2]];
    let angle = dot(&cross(&b, &mb), &a).atan2(dot(&b, &mb));
    let q = rodrigues(&scale(&a, angle));
    Some(log_map(&mat_mul(&q, &rodrigues(rot))))
}
