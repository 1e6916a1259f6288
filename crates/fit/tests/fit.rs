//! The 2D fit: its Jacobian against finite differences, exact recovery from noise-free
//! keypoints, and agreement with an independent solver (the levenberg-marquardt crate).

mod common;
use wildhand_fit::synthetic::{CaseOptions, case};
use wildhand_fit::{FitOptions, Fitter, rotation_hypotheses};
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, PoseConfig, PoseSpace, builtin};

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

#[test]
fn objective_jacobian_matches_finite_differences() {
    let m = model();
    for pose in [PoseConfig::default(), PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: false }] {
        let f = Fitter::new(&m, FitOptions { pose, ..Default::default() }).unwrap();
        let mut rng = SplitMix64::new(3);
        let c = case(&m, &PoseConfig::default(), &CaseOptions::default(), &mut rng);
        let n = f.num_params();
        let mut x = f.start_point(&c.observation, [0.3, -0.5, 1.0]);
        for (i, v) in x.iter_mut().enumerate().skip(6) {
            *v = 0.05 * ((i * 7 % 5) as f64 - 2.0);
        }
        let mut jac = vec![0.0; f.residuals(&c.observation, &x, None).len() * n];
        let r = f.residuals(&c.observation, &x, Some(&mut jac));
        let worst = common::worst_jacobian_error(&r, &jac, &x, &|y| f.residuals(&c.observation, y, None));
        assert!(worst < 1e-5, "{pose:?}: worst relative Jacobian error {worst}");
    }
}

#[test]
fn noise_free_keypoints_come_back_within_half_a_pixel() {
    let m = model();
    // With the paper's priors (|theta|^2 up to 40 for these poses) the minimum of E trades a
    // fraction of a pixel for a smaller pose, so the truth is not quite the minimiser; with
    // light priors it is, and the fit must find it.
    let f = Fitter::new(&m, FitOptions { hypotheses: 64, pose_weight: 1e-4, shape_weight: 1.0, ..FitOptions::paper() }).unwrap();
    let mut rng = SplitMix64::new(11);
    let opt = CaseOptions { noise_px: 0.0, drop: 0.0, ..Default::default() };
    let mut worst: f64 = 0.0;
    for _ in 0..10 {
        let c = case(&m, &PoseConfig::default(), &opt, &mut rng);
        let r = f.fit(&c.observation).unwrap();
        let err = r.joints2d.iter().zip(&c.truth2d).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum::<f64>() / 21.0;
        worst = worst.max(err);
    }
    assert!(worst < 0.5, "mean 2D error {worst} px");
}

#[test]
fn dropped_keypoints_are_ignored_and_too_few_are_refused() {
    let m = model();
    let f = Fitter::new(&m, FitOptions { hypotheses: 8, ..Default::default() }).unwrap();
    let mut rng = SplitMix64::new(5);
    let mut c = case(&m, &PoseConfig::default(), &CaseOptions { noise_px: 0.0, drop: 0.0, ..Default::default() }, &mut rng);
    // Garbage in a dropped keypoint changes nothing.
    c.observation.confidence[7] = 0.0;
    let a = f.fit(&c.observation).unwrap();
    c.observation.points[7] = [1e6, -1e6];
    let b = f.fit(&c.observation).unwrap();
    assert_eq!(a.objective, b.objective);
    c.observation.confidence = [0.0; 21];
    c.observation.confidence[0] = 1.0;
    c.observation.confidence[1] = 1.0;
    assert!(f.fit(&c.observation).unwrap_err().to_string().contains("only 2 keypoints"));
}

#[test]
fn hypotheses_spread_over_so3() {
    let h = rotation_hypotheses(32);
    assert_eq!(h.len(), 32);
    assert_eq!(h[0], [0.0; 3]);
    // Every rotation of a fine random sample lies within 70 degrees of some hypothesis.
    let mut rng = SplitMix64::new(1);
    let rm: Vec<_> = h.iter().map(wildhand_model::rotation::rodrigues).collect();
    for _ in 0..500 {
        let q = wildhand_model::rotation::rodrigues(&wildhand_fit::synthetic::uniform_rotation(&mut rng));
        let best = rm
            .iter()
            .map(|r| {
                let tr: f64 = (0..3).map(|i| (0..3).map(|k| r[k * 3 + i] * q[k * 3 + i]).sum::<f64>()).sum();
                ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .fold(f64::MAX, f64::min);
        assert!(best < 70.0, "a rotation {best} degrees from every hypothesis");
    }
}

/// The same objective solved by the levenberg-marquardt crate from the same start.
mod lm {
    use super::*;
    use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
    use nalgebra::{DMatrix, DVector, Dyn, Owned};

    struct P<'a> {
        f: &'a Fitter<'a>,
        obs: &'a wildhand_fit::Observation,
        x: DVector<f64>,
    }

    impl LeastSquaresProblem<f64, Dyn, Dyn> for P<'_> {
        type ResidualStorage = Owned<f64, Dyn>;
        type JacobianStorage = Owned<f64, Dyn, Dyn>;
        type ParameterStorage = Owned<f64, Dyn>;
        fn set_params(&mut self, x: &DVector<f64>) {
            self.x.copy_from(x);
        }
        fn params(&self) -> DVector<f64> {
            self.x.clone()
        }
        fn residuals(&self) -> Option<DVector<f64>> {
            Some(DVector::from_vec(self.f.residuals(self.obs, self.x.as_slice(), None)))
        }
        fn jacobian(&self) -> Option<DMatrix<f64>> {
            let n = self.x.len();
            let m = self.f.residuals(self.obs, self.x.as_slice(), None).len();
            let mut j = vec![0.0; m * n];
            self.f.residuals(self.obs, self.x.as_slice(), Some(&mut j));
            Some(DMatrix::from_row_slice(m, n, &j))
        }
    }

    #[test]
    fn dogleg_reaches_the_objective_an_independent_solver_reaches() {
        let m = model();
        let f = Fitter::new(&m, FitOptions { hypotheses: 1, ..Default::default() }).unwrap();
        let mut rng = SplitMix64::new(42);
        let mut compared = 0;
        for _ in 0..8 {
            let c = case(&m, &PoseConfig::default(), &CaseOptions::default(), &mut rng);
            // The same start for both: the truth perturbed (rotation by about 0.1 rad, pose
            // by 0.3, shape zeroed), so that both local methods descend into one basin.
            let r = c.camera.rot;
            let mut x0 = f.start_point(&c.observation, [r[0] + 0.08, r[1] - 0.05, r[2] + 0.05]);
            for (k, p) in c.pose.iter().enumerate() {
                x0[16 + k] = p + 0.3 * rng.normal();
            }
            let ours = wildhand_fit::dogleg::solve(&ObjectiveRef(&f, &c.observation), &x0, &f.options().solver);
            let (p, report) = LevenbergMarquardt::new().with_patience(400).minimize(P { f: &f, obs: &c.observation, x: DVector::from_vec(x0.clone()) });
            if !report.termination.was_successful() {
                continue;
            }
            let theirs: f64 = f.residuals(&c.observation, p.x.as_slice(), None).iter().map(|v| v * v).sum();
            assert!((ours.cost - theirs).abs() <= 0.01 * theirs, "dogleg {} vs levenberg-marquardt {}", ours.cost, theirs);
            compared += 1;
        }
        assert!(compared >= 6, "only {compared} comparisons");
    }

    struct ObjectiveRef<'a>(&'a Fitter<'a>, &'a wildhand_fit::Observation);
    impl wildhand_fit::dogleg::Problem for ObjectiveRef<'_> {
        fn dims(&self) -> (usize, usize) {
            (self.0.residuals(self.1, &vec![0.0; self.0.num_params()], None).len(), self.0.num_params())
        }
        fn eval(&self, x: &[f64], r: &mut [f64], jac: Option<&mut [f64]>) {
            r.copy_from_slice(&self.0.residuals(self.1, x, jac));
        }
    }
}

#[test]
fn real_photos_fit_within_a_few_pixels() {
    let Some(dir) = wildhand_model::testing::reference("wild") else { return };
    let m = model();
    let f = Fitter::new(&m, FitOptions::default()).unwrap();
    for i in 0..2 {
        let k = wildhand_model::keypoint_file::Keypoints2d::read(&dir.join(format!("image_{i}.json"))).unwrap();
        let r = f.fit(&k).unwrap();
        let err = r.joints2d.iter().zip(&k.points).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum::<f64>() / 21.0;
        // Measured: 3.3 and 3.4 px on hands about 60 px across.
        assert!(err < 6.0, "image_{i}: mean 2D error {err} px");
    }
}

#[test]
fn the_depth_flip_projects_a_flat_hand_identically() {
    use wildhand_model::rotation::{mat_vec, rodrigues};
    // Points in a plane (the palm's: wrist, index base, little base and more), rotated.
    let mut rng = SplitMix64::new(8);
    let mut flipped = 0;
    for _ in 0..20 {
        let rot = [rng.normal(), rng.normal(), rng.normal()];
        let r = rodrigues(&rot);
        let flat: Vec<[f64; 3]> = (0..21).map(|i| [0.01 * (i % 5) as f64 - 0.02, 0.015 * (i / 5) as f64, 0.0]).collect();
        let mut pts = flat.clone();
        pts[5] = [0.03, 0.08, 0.0];
        pts[17] = [-0.03, 0.07, 0.0];
        let rotated: Vec<[f64; 3]> = pts.iter().map(|p| mat_vec(&r, p)).collect();
        let Some(flip) = wildhand_fit::depth_flip(&rot, &rotated) else {
            continue;
        };
        flipped += 1;
        let q = rodrigues(&flip);
        let mut moved = 0.0f64;
        for p in &pts {
            let (a, b) = (mat_vec(&r, p), mat_vec(&q, p));
            // Same image position; mirrored depth.
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12, "{a:?} {b:?}");
            assert!((a[2] + b[2]).abs() < 1e-12);
            moved = moved.max((a[2] - b[2]).abs());
        }
        assert!(moved > 1e-4, "the flip should be another rotation");
    }
    // Not vacuous: `depth_flip` answers `None` only for a palm whose normal is within 1e-3
    // rad of the optical axis (|n x z| < 1e-3), a cap of the sphere holding about
    // (1e-3)^2 / 4 = 2.5e-7 of random normals; so every one of the 20 has its flip.
    assert_eq!(flipped, 20, "only {flipped} of 20 rotations had a flip");
}

#[test]
fn a_fit_from_the_truth_stays_there_and_more_starts_never_do_worse() {
    let m = model();
    // The paper's objective: its minimum is at the truth up to a fraction of a pixel (the
    // plausible one moves a hand the bench drew outside a joint range back inside).
    let f = Fitter::new(&m, FitOptions::paper()).unwrap();
    let mut rng = SplitMix64::new(21);
    let c = case(&m, &PoseConfig::default(), &CaseOptions { noise_px: 0.0, drop: 0.0, ..Default::default() }, &mut rng);
    let far = wildhand_fit::Camera { rot: [c.camera.rot[0] + 2.0, c.camera.rot[1], c.camera.rot[2]], ..c.camera };
    let r = f.fit_from(&c.observation, &[(c.camera, c.betas.clone(), c.pose.clone())]).unwrap();
    assert_eq!(r.hypothesis, 0);
    // With a second, far start as well, the best of the two is kept: never worse.
    let both = f.fit_from(&c.observation, &[(far, vec![0.0; 10], vec![0.0; 10]), (c.camera, c.betas.clone(), c.pose.clone())]).unwrap();
    assert!(both.objective <= r.objective + 1e-12);
    assert!(r.objective <= f.objective_at(&c.observation, &c.camera, &c.betas, &c.pose) + 1e-9);
    let err = r.joints2d.iter().zip(&c.truth2d).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).fold(0.0f64, f64::max);
    assert!(err < 0.5, "{err} px");
    // The residual in tight boxes of an exact fit is near zero; of a wrong start, larger.
    assert!(f.residual_in_boxes(&c.observation, &r) < 0.01);
    // In axis-angle, PCA coefficients become the components' sum: the start's keypoints agree.
    let aa = Fitter::new(&m, FitOptions { pose: PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: false }, ..FitOptions::paper() }).unwrap();
    let ra = aa.fit_from(&c.observation, &[(c.camera, c.betas.clone(), c.pose.clone())]).unwrap();
    assert!(ra.joints2d.iter().zip(&c.truth2d).all(|(a, b)| (a[0] - b[0]).abs() < 1.0 && (a[1] - b[1]).abs() < 1.0));
}

#[test]
fn a_warm_fit_returns_from_a_nearby_start_and_evaluate_reproduces_a_fit() {
    let m = model();
    let f = Fitter::new(&m, FitOptions::paper()).unwrap();
    let mut rng = SplitMix64::new(33);
    let c = case(&m, &PoseConfig::default(), &CaseOptions { noise_px: 0.0, drop: 0.0, ..Default::default() }, &mut rng);
    // The hand at the truth's own parameters: its keypoints are the truth's, its objective
    // the objective there.
    let at = f.evaluate(&c.observation, &c.camera, &c.betas, &c.pose).unwrap();
    let worst = at.joints2d.iter().zip(&c.truth2d).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).fold(0.0f64, f64::max);
    assert!(worst < 1e-9, "{worst} px");
    assert!((at.objective - f.objective_at(&c.observation, &c.camera, &c.betas, &c.pose)).abs() < 1e-9 * (1.0 + at.objective));
    assert_eq!(at.iterations, 0);
    // A start a frame's motion away (turned 0.05 rad, moved 3 px, pose nudged) comes back
    // within a fraction of a pixel in a few iterations, below the start's objective.
    let near = wildhand_fit::Camera { rot: [c.camera.rot[0] + 0.05, c.camera.rot[1], c.camera.rot[2] - 0.03], t: [c.camera.t[0] + 3.0, c.camera.t[1] - 2.0], s: c.camera.s * 1.03 };
    let pose: Vec<f64> = c.pose.iter().map(|p| p + 0.05).collect();
    let start = f.evaluate(&c.observation, &near, &c.betas, &pose).unwrap();
    let w = f.fit_warm(&c.observation, &near, &c.betas, &pose, 8).unwrap();
    assert!(w.iterations <= 8);
    // It has converged: no higher than at the truth (the priors move the minimum off it) and
    // than a hundred iterations reach; far below the start.
    let full = f.fit_warm(&c.observation, &near, &c.betas, &pose, 100).unwrap();
    assert!(w.objective <= at.objective && w.objective < 0.1 * start.objective, "{} against the truth's {} and the start's {}", w.objective, at.objective, start.objective);
    assert!(w.objective <= full.objective * (1.0 + 1e-6), "{} against {}", w.objective, full.objective);
    let err = w.joints2d.iter().zip(&c.truth2d).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum::<f64>() / 21.0;
    assert!(err < 0.5, "{err} px");
    // Its parameters evaluated again give the same hand.
    let again = f.evaluate(&c.observation, &w.camera, &w.betas, &w.pose).unwrap();
    assert!(again.vertices.iter().zip(&w.vertices).all(|(a, b)| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)));
    // Values of the wrong length or not finite are refused.
    assert!(f.fit_warm(&c.observation, &near, &c.betas[..5], &pose, 8).is_err());
    assert!(f.evaluate(&c.observation, &near, &c.betas, &pose[..3]).is_err());
    let mut bad = pose.clone();
    bad[0] = f64::NAN;
    assert!(f.fit_warm(&c.observation, &near, &c.betas, &bad, 8).is_err());
}
