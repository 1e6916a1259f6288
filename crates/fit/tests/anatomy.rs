//! The plausible objective's terms: Jacobians against finite differences with every term
//! active, a planted hyperextension pulled back inside its range, one planted outlier
//! ignored, and the paper's objective reproduced by hand.

mod common;
use wildhand_fit::synthetic::{CaseOptions, case};
use wildhand_fit::{FitOptions, Fitter};
use wildhand_model::camera::Pinhole;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace, builtin};

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

#[test]
fn every_term_s_jacobian_matches_finite_differences() {
    // The built-in shape components keep the phalanx proportions; as in MANO, let the first
    // one lengthen the fingertips (1 cm per standard deviation) so that the proportion rows
    // come into play.
    let mut data = builtin::builtin_right().clone();
    for f in 0..5 {
        let t = data.tips[f] as usize;
        data.shapedirs[(3 * t) * data.num_betas] += 0.01;
    }
    let m = HandModel::new(data).unwrap();
    let mut rng = SplitMix64::new(5);
    let c = case(&m, &PoseConfig::default(), &CaseOptions::default(), &mut rng);
    for pose in [PoseConfig { space: PoseSpace::Pca(45), flat_hand_mean: false }, PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: false }] {
        let f = Fitter::new(&m, FitOptions { pose, ..Default::default() }).unwrap();
        let n = f.num_params();
        let mut x = f.start_point(&c.observation, [0.3, -0.5, 1.0]);
        // Large shape and pose values: joints beyond their ranges, coefficients beyond the
        // bound, fingers through each other and phalanx ratios off the template's.
        for (i, v) in x.iter_mut().enumerate().skip(6) {
            *v = if i < 16 { 3.0 * ((i * 7 % 5) as f64 - 2.0) } else { 0.4 * (((i * 11) % 7) as f64 - 3.0) / 3.0 };
        }
        // Beyond the PCA bound (the first component curls every finger), or a joint
        // hyperextended in axis-angle.
        if matches!(pose.space, PoseSpace::Pca(_)) {
            x[16] = -4.5;
            x[17] = 4.0;
        } else {
            // The index swung across the middle finger, the middle PIP bent backwards.
            x[16..19].copy_from_slice(&[0.0, 0.7, 0.0]);
            x[16 + 3 * 4 + 2] = 1.5;
        }
        x[6] = 3.0;
        let mut jac = vec![0.0; f.residuals(&c.observation, &x, None).len() * n];
        let r = f.residuals(&c.observation, &x, Some(&mut jac));
        let worst = common::worst_jacobian_error(&r, &jac, &x, &|y| f.residuals(&c.observation, y, None));
        assert!(worst < 1e-5, "{pose:?}: worst relative Jacobian error {worst}");
        // Each kind of penalty row is active: the PCA bound, the joint ranges, penetration
        // and proportions, in that order after the 2D rows and the plain priors.
        let np = pose.space.len();
        let bound = if np == 45 && matches!(pose.space, PoseSpace::Pca(_)) { np } else { 0 };
        let pairs = f.anatomy().pairs().len();
        let mut at = 42 + 10 + np;
        for (name, len) in [("bound", bound), ("limits", 45), ("penetration", pairs), ("proportions", 10)] {
            let active = r[at..at + len].iter().filter(|v| v.abs() > 0.0).count();
            assert!(len == 0 || active > 0, "{pose:?}: no {name} row active");
            at += len;
        }
        assert_eq!(at, r.len());
        // Under a pinhole camera too.
        let cam = Pinhole { focal: 500.0, principal: [160.0, 160.0] };
        let mut xp = x.clone();
        xp[3..6].copy_from_slice(&[0.01, -0.02, 0.6]);
        let mut jac = vec![0.0; f.pinhole_residuals(&c.observation, &cam, &xp, None).len() * n];
        let r = f.pinhole_residuals(&c.observation, &cam, &xp, Some(&mut jac));
        let worst = common::worst_jacobian_error(&r, &jac, &xp, &|y| f.pinhole_residuals(&c.observation, &cam, y, None));
        assert!(worst < 1e-5, "{pose:?} pinhole: worst relative Jacobian error {worst}");
    }
}

/// Keypoints of the built-in hand with one joint bent about its flexion axis by `deg`,
/// seen from the side (the bend in the image plane) at 320 px.
fn bent(m: &HandModel<f64>, joint: usize, deg: f64) -> wildhand_fit::Observation {
    let a = wildhand_model::anatomy::Anatomy::new(m).unwrap();
    let mut aa = m.data().hands_mean.clone();
    let axis = a.axes()[joint - 1][0];
    let now = a.angles(&aa)[3 * (joint - 1)];
    for d in 0..3 {
        aa[3 * (joint - 1) + d] += (deg.to_radians() - now) * axis[d];
    }
    let cfg = PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true };
    let kp = m.keypoints(&cfg, &Params { betas: &[0.0; 10], pose: &aa, global_orient: &[0.0; 3] }).unwrap();
    let mut obs = wildhand_fit::Observation { points: [[0.0; 2]; 21], confidence: [1.0; 21], depth: None, is_left: false };
    for i in 0..21 {
        obs.points[i] = [60.0 + 1000.0 * kp[3 * i], 160.0 - 1000.0 * kp[3 * i + 1]];
    }
    obs
}

#[test]
fn a_planted_hyperextension_is_pulled_back_inside_its_range() {
    let m = model();
    // The little finger's PIP (MANO joint 8) bent 70 degrees backwards: the paper's objective
    // follows the keypoints; the plausible one keeps the joint within its range (-10) up to
    // the penalty's give.
    let obs = bent(&m, 8, -70.0);
    let axis_angle = PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: false };
    let paper = Fitter::new(&m, FitOptions { pose: axis_angle, hypotheses: 8, pose_weight: 1e-4, shape_weight: 1.0, ..FitOptions::paper() }).unwrap().fit(&obs).unwrap();
    let ours = Fitter::new(&m, FitOptions { pose: axis_angle, hypotheses: 8, ..Default::default() }).unwrap().fit(&obs).unwrap();
    let (bp, bo) = (paper.plausibility.bends[4][1], ours.plausibility.bends[4][1]);
    assert!(bp < -50.0, "the paper's fit should follow the keypoints: {bp}");
    assert!(bo > -20.0, "the little PIP stays anatomical: {bo}");
    assert!(ours.plausibility.worst_joint.beyond < 5.0, "{:?}", ours.plausibility.worst_joint);
}

#[test]
fn the_robust_term_ignores_one_planted_outlier() {
    let m = model();
    let mut rng = SplitMix64::new(21);
    let opt = CaseOptions { noise_px: 0.5, drop: 0.0, ..Default::default() };
    let squared = Fitter::new(&m, FitOptions { robust: None, hypotheses: 16, ..Default::default() }).unwrap();
    let robust = Fitter::new(&m, FitOptions { hypotheses: 16, ..Default::default() }).unwrap();
    let (mut worse, mut n) = (0, 0);
    for _ in 0..4 {
        let mut c = case(&m, &PoseConfig::default(), &opt, &mut rng);
        // The index tip thrown half a hand away.
        let side = (0..21).map(|i| c.truth2d[i][1]).fold(f64::MIN, f64::max) - (0..21).map(|i| c.truth2d[i][1]).fold(f64::MAX, f64::min);
        c.observation.points[8][0] += 0.5 * side;
        let err = |f: &Fitter| {
            let r = f.fit(&c.observation).unwrap();
            (0..21).filter(|&i| i != 8).map(|i| ((r.joints2d[i][0] - c.truth2d[i][0]).powi(2) + (r.joints2d[i][1] - c.truth2d[i][1]).powi(2)).sqrt()).sum::<f64>() / 20.0
        };
        let (es, er) = (err(&squared), err(&robust));
        assert!(er < 3.0, "robust: the other keypoints are {er} px off");
        worse += (es > 1.5 * er) as usize;
        n += 1;
    }
    assert!(worse >= n - 1, "the squared loss should be pulled by the outlier in most cases");
}

#[test]
fn the_paper_objective_is_the_paper_s_sum() {
    let m = model();
    let mut rng = SplitMix64::new(8);
    let c = case(&m, &PoseConfig::default(), &CaseOptions::default(), &mut rng);
    let f = Fitter::new(&m, FitOptions::paper()).unwrap();
    let (betas, pose): (Vec<f64>, Vec<f64>) = ((0..10).map(|i| 0.01 * i as f64).collect(), (0..10).map(|i| 0.3 - 0.05 * i as f64).collect());
    let e = f.objective_at(&c.observation, &c.camera, &betas, &pose);
    // By hand: the model's keypoints, rotated, scaled and shifted.
    let kp = m.keypoints(&PoseConfig::default(), &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] }).unwrap();
    let r = wildhand_model::rotation::rodrigues(&c.camera.rot);
    let mut want = 1e4 * betas.iter().map(|b| b * b).sum::<f64>() + pose.iter().map(|p| p * p).sum::<f64>();
    for i in 0..21 {
        if c.observation.confidence[i] <= 0.0 {
            continue;
        }
        let q = wildhand_model::rotation::mat_vec(&r, &[kp[3 * i], kp[3 * i + 1], kp[3 * i + 2]]);
        let u = [c.camera.s * q[0] + c.camera.t[0], c.camera.s * q[1] + c.camera.t[1]];
        want += c.observation.confidence[i] * ((u[0] - c.observation.points[i][0]).powi(2) + (u[1] - c.observation.points[i][1]).powi(2));
    }
    assert!((e - want).abs() < 1e-9 * want, "{e} against {want}");
}
