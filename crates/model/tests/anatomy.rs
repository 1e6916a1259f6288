//! The anatomy: joint frames, ranges, capsules and bends, checked against the built-in
//! hand's documented axes (x to the fingers, y out of the back of the hand), brute force and
//! hand-made poses.

use wildhand_model::anatomy::{Anatomy, LIMITS, Thresholds, closest_on_segments};
use wildhand_model::keypoints::MANO_JOINT_NAMES;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace, builtin};

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

const AA: PoseConfig = PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true };

/// The 21 keypoints of a flat-mean axis-angle pose.
fn keypoints(m: &HandModel<f64>, aa: &[f64]) -> Vec<f64> {
    m.keypoints(&AA, &Params { betas: &[0.0; 10], pose: aa, global_orient: &[0.0; 3] }).unwrap()
}

#[test]
fn the_rest_and_mean_hands_lie_inside_every_range() {
    let m = model();
    let a = Anatomy::new(&m).unwrap();
    for (name, aa) in [("flat", vec![0.0; 45]), ("mean", m.data().hands_mean.clone())] {
        let angles = a.angles(&aa);
        for (j, lim) in LIMITS.iter().enumerate() {
            assert_eq!(lim.joint, MANO_JOINT_NAMES[j + 1]);
            for (k, r) in lim.ranges().iter().enumerate() {
                let deg = angles[3 * j + k].to_degrees();
                assert!(r[0] <= deg && deg <= r[1], "{name}: {} angle {k} is {deg}", lim.joint);
            }
        }
    }
}

#[test]
fn a_pure_flexion_reads_as_its_angle_and_curls_towards_the_palm() {
    let m = model();
    let a = Anatomy::new(&m).unwrap();
    for (j, deg) in [(5usize, 60.0f64), (5, -25.0), (1, 80.0), (8, 45.0)] {
        // MANO joint j (middle2 = 5, index2 = 2...): rotate about its flexion axis.
        let axis = a.axes()[j - 1][0];
        let mut aa = vec![0.0; 45];
        for d in 0..3 {
            aa[3 * (j - 1) + d] = deg.to_radians() * axis[d];
        }
        let angles = a.angles(&aa);
        assert!((angles[3 * (j - 1)].to_degrees() - deg).abs() < 1e-9);
        assert!(angles[3 * (j - 1) + 1].abs() < 1e-9 && angles[3 * (j - 1) + 2].abs() < 1e-9);
        // The digit's tip moves to -y (the palm side of the built-in hand) for flexion.
        let tip = |kp: &[f64]| match j {
            1..=3 => kp[3 * 8 + 1],
            4..=6 => kp[3 * 12 + 1],
            7..=9 => kp[3 * 20 + 1],
            _ => unreachable!(),
        };
        let moved = tip(&keypoints(&m, &aa)) - tip(&keypoints(&m, &[0.0; 45]));
        assert!(moved * deg.signum() < -1e-3, "joint {j} by {deg}: tip moved {moved} in y");
        // The bend measured on the keypoints alone agrees with the parameter.
        let bends = a.bends(&keypoints(&m, &aa));
        let (digit, k) = match j {
            1..=3 => (1, j - 1),
            4..=6 => (2, j - 4),
            _ => (4, j - 7),
        };
        assert!((bends[digit][k] - deg).abs() < 6.0, "joint {j}: bend {} against {deg}", bends[digit][k]);
    }
}

#[test]
fn the_angle_map_is_the_projection_of_the_axis_angle() {
    let m = model();
    let a = Anatomy::new(&m).unwrap();
    let mut rng = SplitMix64::new(4);
    for cfg in [PoseConfig::default(), PoseConfig { space: PoseSpace::Pca(45), flat_hand_mean: false }, AA] {
        let np = cfg.space.len();
        let pose: Vec<f64> = (0..np).map(|_| rng.range(-1.0, 1.0)).collect();
        let (off, mat) = a.angle_map(&cfg);
        let direct = a.angles(&a.axis_angle(&cfg, &pose));
        for k in 0..45 {
            let v = off[k] + (0..np).map(|c| mat[k * np + c] * pose[c]).sum::<f64>();
            assert!((v - direct[k]).abs() < 1e-12);
        }
    }
}

#[test]
fn closest_points_of_segments_match_a_brute_force_search() {
    let mut rng = SplitMix64::new(9);
    for _ in 0..200 {
        let mut p = || [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        let (a0, a1, b0, b1) = (p(), p(), p(), p());
        let at = |x: &[f64; 3], y: &[f64; 3], s: f64| [x[0] + s * (y[0] - x[0]), x[1] + s * (y[1] - x[1]), x[2] + s * (y[2] - x[2])];
        let dist = |s: f64, t: f64| {
            let (u, v) = (at(&a0, &a1, s), at(&b0, &b1, t));
            ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt()
        };
        let (s, t) = closest_on_segments(&a0, &a1, &b0, &b1);
        let mut best = f64::MAX;
        for i in 0..=200 {
            for k in 0..=200 {
                best = best.min(dist(i as f64 / 200.0, k as f64 / 200.0));
            }
        }
        assert!(dist(s, t) <= best + 1e-9, "{} > {best}", dist(s, t));
    }
}

#[test]
fn crossed_fingers_overlap_and_capsules_fit_the_mesh() {
    let m = model();
    let a = Anatomy::new(&m).unwrap();
    for c in a.capsules() {
        assert!((0.004..0.025).contains(&c.radius), "{c:?}");
    }
    // Index swung 40 degrees across the middle finger (abduction towards the little side).
    let mut aa = vec![0.0; 45];
    let n = a.axes()[0][1];
    for d in 0..3 {
        aa[d] = -40f64.to_radians() * n[d];
    }
    let crossed = a.contacts(&keypoints(&m, &aa));
    let aa_out: Vec<f64> = aa.iter().map(|v| -v).collect();
    let spread = a.contacts(&keypoints(&m, &aa_out));
    assert!(crossed.len() + spread.len() > 0, "one of the two swings must hit the middle finger");
    assert!(crossed.is_empty() || spread.is_empty(), "only one side has a neighbour to hit");
    let hit = if crossed.is_empty() { &spread } else { &crossed };
    assert!(hit.iter().all(|c| c.depth > 0.0 && (c.normal.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9));
}

#[test]
fn a_hyperextended_finger_is_reported_and_warned_about() {
    let m = model();
    let a = Anatomy::new(&m).unwrap();
    // Little PIP (MANO joint 8) bent 60 degrees backwards.
    let axis = a.axes()[7][0];
    let mut aa = vec![0.0; 45];
    for d in 0..3 {
        aa[3 * 7 + d] = -60f64.to_radians() * axis[d];
    }
    let p = a.assess(&AA, &[0.0; 10], &aa, &keypoints(&m, &aa), &Thresholds::default());
    assert_eq!(p.worst_joint.joint, "little PIP");
    assert!((p.worst_joint.beyond - 50.0).abs() < 1e-6, "{:?}", p.worst_joint);
    assert!(p.bends[4][1] < -50.0, "{:?}", p.bends);
    assert!(p.warnings.iter().any(|w| w.contains("little PIP")), "{:?}", p.warnings);
    let fine = a.assess(&AA, &[0.0; 10], &[0.0; 45], &keypoints(&m, &[0.0; 45]), &Thresholds::default());
    assert!(fine.warnings.is_empty(), "{:?}", fine.warnings);
}
