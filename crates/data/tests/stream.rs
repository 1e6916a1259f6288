//! The detector-noise model and the streamed keypoint samples: measured parameters come
//! back from data drawn with known ones, and every streamed sample's camera in its crop
//! reproduces its keypoints, for right and left hands alike.

use wildhand_data::K;
use wildhand_data::noise::{KeypointNoise, hand_frame, measure};
use wildhand_data::stream::{StreamOptions, sample, view_sample};
use wildhand_model::keypoints::box_side;
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_vec, rodrigues};
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace, builtin};

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

fn noise() -> KeypointNoise {
    KeypointNoise {
        shift: 0.03,
        scale: 0.05,
        joint: (0..K).map(|i| 0.02 + 0.002 * i as f64).collect(),
        bias: (0..K).map(|i| [0.01 * (i % 3) as f64, -0.02 + 0.002 * i as f64]).collect(),
        outlier_rate: 0.02,
        outlier: 0.3,
        ..Default::default()
    }
}

/// A hand-like set of 21 points: a palm and five fingers fanning up, rotated by `a`.
fn hand(rng: &mut SplitMix64) -> [[f64; 2]; K] {
    let a = rng.range(-3.0, 3.0);
    let (c, s) = (a.cos(), a.sin());
    let mut p = [[0.0; 2]; K];
    for f in 0..5 {
        for j in 0..4 {
            let (x, y) = ((f as f64 - 2.0) * 12.0 * (1.0 + 0.2 * j as f64), -20.0 - 15.0 * j as f64);
            p[1 + 4 * f + j] = [x, y];
        }
    }
    let cx = rng.range(100.0, 200.0);
    p.map(|q| [cx + c * q[0] - s * q[1], 150.0 + s * q[0] + c * q[1]])
}

#[test]
fn zero_noise_is_the_truth_and_drops_follow_the_rate() {
    let mut rng = SplitMix64::new(3);
    let t = hand(&mut rng);
    let (o, c) = KeypointNoise::default().apply(&t, &mut rng);
    assert_eq!(o, t);
    assert!(c.iter().all(|&x| x == 1.0));
    let n = KeypointNoise { drop_rate: 0.25, ..KeypointNoise::default() };
    let dropped: usize = (0..2000).map(|_| n.apply(&t, &mut rng).1.iter().filter(|&&x| x == 0.0).count()).sum();
    let rate = dropped as f64 / (2000.0 * K as f64);
    assert!((rate - 0.25).abs() < 0.01, "{rate}");
}

#[test]
fn measure_recovers_the_parameters_that_drew_the_data() {
    let truth_model = noise();
    let mut rng = SplitMix64::new(11);
    let pairs: Vec<_> = (0..4000)
        .map(|_| {
            let t = hand(&mut rng);
            (t, truth_model.apply(&t, &mut rng).0)
        })
        .collect();
    let m = measure(&pairs, 0.1).unwrap();
    assert!((m.shift - 0.03).abs() < 0.004, "shift {}", m.shift);
    assert!((m.scale - 0.05).abs() < 0.006, "scale {}", m.scale);
    for i in 0..K {
        assert!((m.joint[i] - truth_model.joint[i]).abs() < 0.3 * truth_model.joint[i], "joint {i}: {} vs {}", m.joint[i], truth_model.joint[i]);
        for d in 0..2 {
            assert!((m.bias[i][d] - truth_model.bias[i][d]).abs() < 0.004, "bias {i} {d}: {} vs {}", m.bias[i][d], truth_model.bias[i][d]);
        }
    }
    assert!((m.outlier_rate - 0.02).abs() < 0.01, "outlier rate {}", m.outlier_rate);
    // The drop rate is not measured: the pairs hold only joints that were found, so the
    // caller counts the misses and passes their rate in; an assertion that it came back
    // out checked nothing. The drops' rate is checked where it acts, in
    // zero_noise_is_the_truth_and_drops_follow_the_rate.
    assert!(m.validate().is_ok());
}

#[test]
fn the_hand_frame_turns_with_the_hand() {
    // Fingers straight up the image: up is -v, across is +u (a quarter turn clockwise).
    let mut p = [[0.0; 2]; K];
    p[9] = [0.0, -10.0];
    let (across, up) = hand_frame(&p);
    assert!((up[0] - 0.0).abs() < 1e-12 && (up[1] + 1.0).abs() < 1e-12);
    assert!((across[0] - 1.0).abs() < 1e-12 && across[1].abs() < 1e-12);
    assert_eq!(box_side(p), 10.0);
}

#[test]
fn bad_noise_files_are_named() {
    let d = std::env::temp_dir().join(format!("wildhand-noise-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("n.json");
    let mut n = noise();
    n.joint.pop();
    std::fs::write(&f, serde_json::to_string(&n).unwrap()).unwrap();
    let e = KeypointNoise::read(&f).unwrap_err().to_string();
    assert!(e.contains("n.json") && e.contains("21"), "{e}");
    let mut n = noise();
    n.outlier_rate = 1.5;
    std::fs::write(&f, serde_json::to_string(&n).unwrap()).unwrap();
    assert!(KeypointNoise::read(&f).unwrap_err().to_string().contains("outlier_rate"));
    std::fs::write(&f, "{\"shift\": 0.1").unwrap();
    assert!(KeypointNoise::read(&f).is_err());
}

#[test]
fn a_streamed_sample_is_its_own_camera_in_the_crop_for_both_sides() {
    let m = model();
    let opt = StreamOptions { noise: noise(), ..Default::default() };
    let cfg = PoseConfig { space: PoseSpace::Pca(10), flat_hand_mean: false };
    let (mut left, mut right, mut natural) = (0, 0, 0);
    for seed in 0..200u64 {
        let Some(s) = sample(&m, &opt, 10, 64, seed).unwrap() else {
            continue;
        };
        // Independently: pose the model, rotate, project with the crop's camera.
        let kp = m.keypoints(&cfg, &Params { betas: &s.betas, pose: &s.pose, global_orient: &[0.0; 3] }).unwrap();
        let r = rodrigues(&s.rot);
        for i in 0..K {
            let q = mat_vec(&r, &[kp[3 * i], kp[3 * i + 1], kp[3 * i + 2]]);
            for d in 0..3 {
                assert!((q[d] - s.joints3d[i][d]).abs() < 1e-12);
            }
            for d in 0..2 {
                assert!((s.s * q[d] + s.t[d] - s.joints2d[i][d]).abs() < 1e-9, "seed {seed} joint {i}: {} vs {}", s.s * q[d] + s.t[d], s.joints2d[i][d]);
            }
        }
        // The crop is 2.2x the observed keypoints' box: they span 64 / 2.2 pixels.
        let vis: Vec<[f64; 2]> = s.observed.iter().zip(&s.confidence).filter(|(_, c)| **c > 0.0).map(|(p, _)| *p).collect();
        assert!((box_side(&vis) - 64.0 / 2.2).abs() < 1e-9);
        if s.is_left {
            left += 1
        } else {
            right += 1
        }
        natural += s.natural as usize;
    }
    assert!(left > 70 && right > 70 && natural > 70 && natural < 130, "{left} {right} {natural}");
}

#[test]
fn the_same_seed_gives_the_same_sample_and_left_hands_are_mirrors() {
    let m = model();
    let opt = StreamOptions { noise: noise(), ..Default::default() };
    let a = view_sample(&m, &opt, 10, 42).unwrap();
    let b = view_sample(&m, &opt, 10, 42).unwrap();
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    // Forced left and right of the same seed: the same hand, mirrored about the view.
    let l = view_sample(&m, &StreamOptions { left_share: 1.0, ..opt.clone() }, 10, 42).unwrap();
    let r = view_sample(&m, &StreamOptions { left_share: 0.0, ..opt }, 10, 42).unwrap();
    assert!(l.is_left && !r.is_left);
    for i in 0..K {
        assert!((l.joints2d[i][0] - (319.0 - r.joints2d[i][0])).abs() < 1e-9);
        assert!((l.observed[i][1] - r.observed[i][1]).abs() < 1e-12);
        assert!((l.joints3d[i][0] + r.joints3d[i][0]).abs() < 1e-12);
    }
}

/// A reading built from a weak-perspective hand: observed = truth2d = `s (R J)_xy + t`.
fn weak_reading(seed: u64) -> wildhand_data::stream::Reading {
    let model = HandModel::new(wildhand_model::builtin::builtin_right().clone()).unwrap();
    let v = wildhand_data::stream::view_sample(&model, &StreamOptions { left_share: 0.0, ..Default::default() }, 10, seed).unwrap();
    wildhand_data::stream::Reading { observed: v.joints2d, confidence: [1.0; 21], depth: std::array::from_fn(|i| v.s * v.joints3d[i][2]), truth2d: v.joints2d, joints3d: v.joints3d }
}

#[test]
fn a_turned_reading_keeps_its_2d_truth_the_image_of_its_3d_truth() {
    for (seed, angle) in [(3u64, 0.0), (4, 0.4), (5, -2.5), (6, 3.1)] {
        let r = weak_reading(seed);
        let s = r.sample(angle, 2.2, 64).unwrap();
        // The crop's 2D truth is `k (R' J)_xy + t'` for the turned 3D truth: one scale and
        // one shift for all 21 points (weak perspective after the turn about the camera axis).
        let (a, b) = (&s.joints3d, &s.joints2d);
        let k = (b[9][0] - b[0][0]) / (a[9][0] - a[0][0]);
        let t = [b[0][0] - k * a[0][0], b[0][1] - k * a[0][1]];
        for i in 0..21 {
            for d in 0..2 {
                assert!((k * a[i][d] + t[d] - b[i][d]).abs() < 1e-6, "seed {seed}, joint {i}: {} against {}", k * a[i][d] + t[d], b[i][d]);
            }
        }
        // The turn keeps lengths and depths; the observed points sit in the crop, and are
        // the 2D truth here; the depth scales with the crop.
        for i in 0..21 {
            assert!((s.joints3d[i][2] - r.joints3d[i][2]).abs() < 1e-12);
            let (l0, l1) = (r.joints3d[i][0].hypot(r.joints3d[i][1]), s.joints3d[i][0].hypot(s.joints3d[i][1]));
            assert!((l0 - l1).abs() < 1e-12);
            assert!(s.observed[i].iter().all(|x| (0.0..64.0).contains(x)), "{:?}", s.observed[i]);
            assert!((s.observed[i][0] - b[i][0]).abs() < 1e-9);
        }
        let dist = |p: &[f64; 2], q: &[f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
        let zoom = dist(&b[9], &b[0]) / dist(&r.truth2d[9], &r.truth2d[0]);
        for i in 0..21 {
            assert!((s.depth[i] - zoom * r.depth[i]).abs() < 1e-9 * (1.0 + r.depth[i].abs()));
        }
    }
}

#[test]
fn readings_lines_are_refused_by_what_they_lack() {
    let r = weak_reading(7);
    let line = wildhand_data::labels::LabelLine {
        joints2d: Some(r.observed.to_vec()),
        visible: Some(r.confidence.to_vec()),
        depth: Some(r.depth.to_vec()),
        truth2d: Some(r.truth2d.to_vec()),
        joints3d: Some(r.joints3d.to_vec()),
        ..Default::default()
    };
    assert_eq!(wildhand_data::stream::Reading::from_line(&line).unwrap(), r);
    let e = wildhand_data::stream::Reading::from_line(&wildhand_data::labels::LabelLine { depth: None, ..line.clone() }).unwrap_err();
    assert!(e.contains("'depth'"), "{e}");
    let e = wildhand_data::stream::Reading::from_line(&wildhand_data::labels::LabelLine { truth2d: Some(vec![[0.0; 2]; 20]), ..line.clone() }).unwrap_err();
    assert!(e.contains("'truth2d'"), "{e}");
    let mut bad = line.clone();
    bad.depth.as_mut().unwrap()[3] = f64::NAN;
    assert!(wildhand_data::stream::Reading::from_line(&bad).is_err());
    // A file names its bad line.
    let dir = std::env::temp_dir().join(format!("wildhand-readings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("labels.jsonl");
    std::fs::write(&f, format!("{}\n{}\n", serde_json::to_string(&line).unwrap(), serde_json::to_string(&bad).unwrap())).unwrap();
    let e = wildhand_data::stream::Reading::read_all(&f).unwrap_err().to_string();
    assert!(e.contains("line 2"), "{e}");
    std::fs::write(&f, "").unwrap();
    let e = wildhand_data::stream::Reading::read_all(&f).unwrap_err().to_string();
    assert!(e.contains("labels.jsonl") && e.contains("no readings"), "{e}");
}
