//! The fit under a pinhole camera: its Jacobian against finite differences, and a hand
//! rendered through a pinhole camera recovered from its own keypoints.

mod common;
use wildhand_fit::synthetic::{CaseOptions, case};
use wildhand_fit::{FitOptions, Fitter, PinholeStart};
use wildhand_model::camera::Pinhole;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_vec, rodrigues};
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace, builtin};

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

#[test]
fn pinhole_jacobian_matches_finite_differences() {
    let m = model();
    let cam = Pinhole { focal: 1400.0, principal: [640.0, 360.0] };
    for pose in [PoseConfig::default(), PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: false }] {
        let f = Fitter::new(&m, FitOptions { pose, ..Default::default() }).unwrap();
        let mut rng = SplitMix64::new(5);
        let c = case(&m, &PoseConfig::default(), &CaseOptions::default(), &mut rng);
        let n = f.num_params();
        let mut x = vec![0.4, -0.2, 0.9, 0.15, -0.1, 0.8];
        x.extend((6..n).map(|i| 0.05 * ((i * 7 % 5) as f64 - 2.0)));
        let mut jac = vec![0.0; f.pinhole_residuals(&c.observation, &cam, &x, None).len() * n];
        let r = f.pinhole_residuals(&c.observation, &cam, &x, Some(&mut jac));
        let worst = common::worst_jacobian_error(&r, &jac, &x, &|y| f.pinhole_residuals(&c.observation, &cam, y, None));
        assert!(worst < 1e-5, "{pose:?}: worst relative Jacobian error {worst}");
    }
}

#[test]
fn a_hand_seen_through_a_pinhole_is_recovered_from_a_nearby_start() {
    // A hand 0.6 m in front of a wide camera, off the axis (strong perspective); its exact
    // pinhole keypoints; the fit from a start 5 cm and 0.2 rad off, light priors.
    let m = model();
    let f = Fitter::new(&m, FitOptions { pose_weight: 1e-6, shape_weight: 1e-2, ..FitOptions::paper() }).unwrap();
    let cam = Pinhole { focal: 900.0, principal: [640.0, 360.0] };
    let mut rng = SplitMix64::new(9);
    let betas: Vec<f64> = (0..10).map(|_| rng.range(-0.02, 0.02)).collect();
    let pose: Vec<f64> = (0..10).map(|_| rng.range(-1.0, 1.0)).collect();
    let (rot, t) = ([0.3, 2.5, -0.4], [0.15, 0.05, 0.6]);
    let out = m.forward(&PoseConfig::default(), &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] }).unwrap();
    let rm = rodrigues(&rot);
    let mut obs = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], depth: None, is_left: false };
    for i in 0..21 {
        let q = mat_vec(&rm, &[out.keypoints[3 * i], out.keypoints[3 * i + 1], out.keypoints[3 * i + 2]]);
        obs.points[i] = cam.project(&[q[0] + t[0], q[1] + t[1], q[2] + t[2]]).unwrap();
    }
    let start = PinholeStart { rot: [0.4, 2.35, -0.3], translation: [0.12, 0.08, 0.65], betas: vec![0.0; 10], pose: pose.iter().map(|p| p * 0.7).collect() };
    let r = f.fit_pinhole(&obs, &cam, &start).unwrap();
    let worst = r.joints2d.iter().zip(&obs.points).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).fold(0.0, f64::max);
    assert!(worst < 0.5, "worst keypoint {worst} px");
    for k in 0..3 {
        assert!((r.translation[k] - t[k]).abs() < 0.01, "T {:?} against {t:?}", r.translation);
    }
    // Bad starts are refused by name.
    let behind = PinholeStart { translation: [0.0, 0.0, -1.0], ..start.clone() };
    assert!(f.fit_pinhole(&obs, &cam, &behind).unwrap_err().to_string().contains("in front of the camera"));
}
