//! Synthetic fitting cases: random shapes, poses and cameras of a model, projected into a
//! square crop as the paper's 2.2x keypoint-box crop would frame them, with Gaussian pixel
//! noise and dropped keypoints. Used by the tests and by `wildhand bench fit2d`.

use crate::fit::{Camera, Fitter, Observation};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;
use wildhand_model::anatomy::Anatomy;
use wildhand_model::keypoints::NUM_KEYPOINTS;
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_vec, rodrigues};
use wildhand_model::{HandModel, Params, PoseConfig};

/// How cases are drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseOptions {
    /// Crop side in pixels (320 in the paper).
    pub size: f64,
    /// Standard deviation of the pixel noise.
    pub noise_px: f64,
    /// Fraction of keypoints dropped (confidence 0).
    pub drop: f64,
    /// Half-range of the uniform PCA pose coefficients (2 in the paper's pre-training).
    pub pose_range: f64,
    /// Half-range of the uniform shape coefficients (0.03 in the paper's pre-training).
    pub shape_range: f64,
}

impl Default for CaseOptions {
    fn default() -> Self {
        CaseOptions { size: wildhand_model::camera::CROP_SIDE as f64, noise_px: 2.0, drop: 0.1, pose_range: 2.0, shape_range: 0.03 }
    }
}

/// One case with its truth.
#[derive(Clone, Debug)]
pub struct Case {
    /// What the fitter sees.
    pub observation: Observation,
    /// The noise-free projected keypoints.
    pub truth2d: Vec<[f64; 2]>,
    /// The true `R J` (metres).
    pub truth3d: Vec<[f64; 3]>,
    /// The true camera.
    pub camera: Camera,
    /// The true shape.
    pub betas: Vec<f64>,
    /// The true pose.
    pub pose: Vec<f64>,
}

pub use wildhand_model::camera::uniform_rotation;

/// Draws one case with PCA pose in `cfg` (its component count sets the pose length).
pub fn case(model: &HandModel<f64>, cfg: &PoseConfig, opt: &CaseOptions, rng: &mut SplitMix64) -> Case {
    let nb = model.num_betas();
    let betas: Vec<f64> = (0..nb).map(|_| rng.range(-opt.shape_range, opt.shape_range)).collect();
    let pose: Vec<f64> = (0..cfg.space.len()).map(|_| rng.range(-opt.pose_range, opt.pose_range)).collect();
    let rot = uniform_rotation(rng);
    let out = model.forward(cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] }).unwrap_or_default();
    let rm = rodrigues(&rot);
    let truth3d: Vec<[f64; 3]> = out.keypoints.chunks_exact(3).map(|c| mat_vec(&rm, &[c[0], c[1], c[2]])).collect();
    let (s, t) = wildhand_model::camera::frame_in_crop(&truth3d, opt.size, rng);
    let camera = Camera { rot, t, s };
    let truth2d: Vec<[f64; 2]> = truth3d.iter().map(|q| [s * q[0] + t[0], s * q[1] + t[1]]).collect();
    let mut obs = Observation { points: [[0.0; 2]; NUM_KEYPOINTS], confidence: [1.0; NUM_KEYPOINTS], depth: None, is_left: false };
    for i in 0..NUM_KEYPOINTS {
        obs.points[i] = [truth2d[i][0] + opt.noise_px * rng.normal(), truth2d[i][1] + opt.noise_px * rng.normal()];
        if rng.uniform() < opt.drop {
            obs.confidence[i] = 0.0;
        }
    }
    Case { observation: obs, truth2d, truth3d, camera, betas, pose }
}

/// Errors of a fit against its synthetic truth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CaseError {
    /// Mean 2D distance (px) of the fitted keypoints from the noise-free truth.
    pub px: f64,
    /// Mean 3D distance (mm) of the fitted `R J` from the truth, both aligned at the wrist
    /// (over the 20 non-root keypoints).
    pub mm: f64,
    /// Geodesic angle (degrees) between the fitted and the true camera rotation.
    pub rotation_deg: f64,
}

/// Measures a fit against its case.
pub fn case_error(case: &Case, joints2d: &[[f64; 2]], joints3d: &[[f64; 3]], rot: &[f64; 3]) -> CaseError {
    let px = joints2d.iter().zip(&case.truth2d).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum::<f64>() / joints2d.len() as f64;
    let (ra, rb) = (joints3d[0], case.truth3d[0]);
    let mm = joints3d.iter().zip(&case.truth3d).skip(1).map(|(a, b)| (0..3).map(|k| ((a[k] - ra[k]) - (b[k] - rb[k])).powi(2)).sum::<f64>().sqrt()).sum::<f64>() / (joints3d.len() - 1) as f64 * 1000.0;
    let (ma, mb) = (rodrigues(rot), rodrigues(&case.camera.rot));
    let tr: f64 = (0..3).map(|i| (0..3).map(|k| ma[k * 3 + i] * mb[k * 3 + i]).sum::<f64>()).sum();
    CaseError { px, mm, rotation_deg: ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees() }
}

/// Draws `count` cases with `opt`. With `plausible`, only those within every joint range
/// and free of self-penetration (measured by that anatomy) are kept. `observe` may replace
/// a kept case's observation (with a detector's noise model), drawing from the same
/// generator.
pub fn draw(
    model: &HandModel<f64>,
    cfg: &PoseConfig,
    opt: &CaseOptions,
    count: usize,
    plausible: Option<&Anatomy>,
    rng: &mut SplitMix64,
    mut observe: impl FnMut(&mut Case, &mut SplitMix64),
) -> Vec<Case> {
    let mut cases = Vec::with_capacity(count);
    while cases.len() < count {
        let mut c = case(model, cfg, opt, rng);
        if let Some(anatomy) = plausible {
            let flat: Vec<f64> = c.truth3d.iter().flatten().copied().collect();
            let p = anatomy.assess(cfg, &c.betas, &c.pose, &flat, &Default::default());
            if p.worst_joint.beyond > 0.0 || p.penetration_mm > 0.0 {
                continue;
            }
        }
        observe(&mut c, rng);
        cases.push(c);
    }
    cases
}

/// A fitter's accuracy and speed on synthetic cases (`wildhand bench fit2d`, a row per
/// hypothesis count). Fields in the order printed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Score {
    /// Share of fits with a joint more than 5 degrees beyond its range.
    pub beyond_range_share: f64,
    /// How many cases were fitted.
    pub cases: usize,
    /// Fits per second on all cores.
    pub fits_per_s_all_cores: f64,
    /// Fits per second on one core.
    pub fits_per_s_one_core: f64,
    /// The hypothesis count.
    pub hypotheses: usize,
    /// Mean 2D keypoint error, pixels.
    pub mean_2d_px: f64,
    /// Mean 3D joint error, millimetres.
    pub mean_3d_mm: f64,
    /// Mean objective.
    pub mean_objective: f64,
    /// Mean self-penetration, millimetres.
    pub mean_penetration_mm: f64,
    /// Share of fits whose objective is at most the truth's (within 0.1%).
    pub objective_at_most_truth: f64,
    /// Share of fits within 30 degrees of the true rotation.
    pub right_basin: f64,
}

/// How many cases are fitted again on one core for [`Score::fits_per_s_one_core`].
const TIMED_ALONE: usize = 100;

/// Fits every case on all cores, then the first 100 again on one, and scores the fits
/// (`hypotheses` is recorded as the fitter's hypothesis count).
pub fn score(fitter: &Fitter<'_>, cases: &[Case], hypotheses: usize) -> Score {
    let t = Instant::now();
    let fits: Vec<_> = cases.par_iter().map(|c| fitter.fit(&c.observation)).collect();
    let all = cases.len() as f64 / t.elapsed().as_secs_f64();
    let n1 = cases.len().min(TIMED_ALONE);
    let t = Instant::now();
    for c in &cases[..n1] {
        let _ = fitter.fit(&c.observation);
    }
    let one = n1 as f64 / t.elapsed().as_secs_f64();
    let (mut px, mut mm, mut basin, mut below, mut n, mut obj) = (0.0, 0.0, 0, 0, 0, 0.0);
    let (mut beyond, mut pen) = (0, 0.0);
    for (c, f) in cases.iter().zip(&fits) {
        let Ok(f) = f else { continue };
        let e = case_error(c, &f.joints2d, &f.joints3d, &f.camera.rot);
        px += e.px;
        obj += f.objective;
        mm += e.mm;
        beyond += (f.plausibility.worst_joint.beyond > 5.0) as usize;
        pen += f.plausibility.penetration_mm;
        basin += (e.rotation_deg < 30.0) as usize;
        below += (f.objective <= fitter.objective_at(&c.observation, &c.camera, &c.betas, &c.pose) * 1.001) as usize;
        n += 1;
    }
    let nf = n.max(1) as f64;
    Score {
        beyond_range_share: beyond as f64 / nf,
        cases: n,
        fits_per_s_all_cores: all,
        fits_per_s_one_core: one,
        hypotheses,
        mean_2d_px: px / nf,
        mean_3d_mm: mm / nf,
        mean_objective: obj / nf,
        mean_penetration_mm: pen / nf,
        objective_at_most_truth: below as f64 / nf,
        right_basin: basin as f64 / nf,
    }
}
