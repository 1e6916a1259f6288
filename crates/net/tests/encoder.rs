//! The encoder: output shape for each depth and input mode, and a first prediction that is
//! the mean hand, centred at the typical scale.

use burn::tensor::{Device, Tensor};
use wildhand_net::encoder::{RotationHead, VLayout, heatmaps, keypoint_features};
use wildhand_net::{Depth, Encoder, EncoderConfig, InputMode};

#[test]
fn shapes_and_the_mean_hand_first() {
    let device = Device::flex();
    for (depth, input) in [(Depth::R18, InputMode::Rgb), (Depth::R34, InputMode::RgbAnd2d), (Depth::R50, InputMode::Only2d)] {
        let cfg = EncoderConfig { depth, input, width: 4, pose_components: 6, size: 64, scale: 64.0 / 2.2 / 0.17, rotation: RotationHead::AxisAngle };
        let e = Encoder::new(&cfg, &device);
        let x = Tensor::<4>::ones([2, input.channels(), 64, 64], &device);
        let v = e.forward(x);
        assert_eq!(v.dims(), [2, 6 + 10 + 6]);
        let vals = v.into_data().try_to_vec::<f32>().unwrap();
        // Centred, typical scale, near-zero rotation, shape and pose.
        assert!((vals[3] - 32.0).abs() < 0.5 && (vals[4] - 32.0).abs() < 0.5, "t = {:?}", &vals[3..5]);
        assert!((vals[5] - cfg.scale).abs() < 0.5);
        assert!(vals[..3].iter().chain(&vals[6..22]).all(|x| x.abs() < 0.1));
    }
}

#[test]
fn heat_maps_peak_at_their_keypoints() {
    let mut pts = vec![[0.0; 2]; 21];
    pts[3] = [10.0, 20.0];
    let mut vis = vec![false; 21];
    vis[3] = true;
    let h = heatmaps(&pts, &vis, 32, 2.0);
    let m = &h[3 * 32 * 32..4 * 32 * 32];
    let (i, _) = m.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap();
    assert_eq!((i % 32, i / 32), (10, 20));
    assert_eq!(m[20 * 32 + 10], 1.0);
    assert!(h[..3 * 32 * 32].iter().all(|&x| x == 0.0));
}

#[test]
fn six_d_rotations_are_rotations_and_agree_with_the_cpu() {
    let device = Device::flex();
    let l = VLayout::new(RotationHead::SixD, 10);
    assert_eq!((l.len(), l.t(), l.s(), l.betas(), l.pose_at()), (29, 6, 8, 9, 19));
    let mut rng = wildhand_model::rng::SplitMix64::new(4);
    let b = 5;
    let v: Vec<f32> = (0..b * l.len()).map(|_| rng.normal() as f32).collect();
    let r = l.rotation(Tensor::<2>::from_data(burn::tensor::TensorData::new(v.clone(), [b, l.len()]), &device));
    let r = r.into_data().try_to_vec::<f32>().unwrap();
    for k in 0..b {
        let m: Vec<f64> = r[9 * k..9 * k + 9].iter().map(|&x| x as f64).collect();
        // Orthonormal with determinant +1 (R^T R = I).
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|a| m[3 * a + i] * m[3 * a + j]).sum();
                assert!((dot - (i == j) as u8 as f64).abs() < 1e-5);
            }
        }
        let det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
        assert!((det - 1.0).abs() < 1e-5);
        // The first column is the first 3-vector, normalised.
        let vk: Vec<f64> = v[k * l.len()..k * l.len() + 6].iter().map(|&x| x as f64).collect();
        let n = (vk[0] * vk[0] + vk[1] * vk[1] + vk[2] * vk[2]).sqrt();
        for a in 0..3 {
            assert!((m[3 * a] - vk[a] / n).abs() < 1e-5);
        }
        let cpu = l.rotation_cpu(&vk);
        assert!(cpu.iter().zip(&m).all(|(a, b)| (a - b).abs() < 1e-5));
    }
    // The mean hand starts at the identity.
    let cfg = EncoderConfig { depth: Depth::Mlp(2), input: InputMode::Keypoints, width: 16, pose_components: 10, size: 64, scale: 171.0, rotation: RotationHead::SixD };
    let mv: Vec<f64> = cfg.mean_v().iter().map(|&x| x as f64).collect();
    let id = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    assert!(l.rotation_cpu(&mv).iter().zip(&id).all(|(a, b)| (a - b).abs() < 1e-9));
}

#[test]
fn the_keypoint_mlp_starts_at_the_mean_hand() {
    let device = Device::flex();
    let cfg = EncoderConfig { depth: Depth::Mlp(2), input: InputMode::Keypoints, width: 16, pose_components: 10, size: 64, scale: 171.0, rotation: RotationHead::SixD };
    assert_eq!(cfg.input_shape(), [63, 1, 1]);
    let e = Encoder::new(&cfg, &device);
    let pts: Vec<[f64; 2]> = (0..21).map(|i| [20.0 + i as f64, 40.0 - i as f64]).collect();
    let mut conf = vec![1.0; 21];
    conf[4] = 0.0;
    let f = keypoint_features(&pts, &conf, 64);
    // Crop centre 32, unit 64 / 4.4; a missing keypoint is all zero.
    assert!((f[0] - ((20.0 - 32.0) / (64.0 / 4.4)) as f32).abs() < 1e-6 && f[2] == 1.0);
    assert_eq!(&f[12..15], &[0.0, 0.0, 0.0]);
    let x = Tensor::<4>::from_data(burn::tensor::TensorData::new([f.clone(), f].concat(), [2, 63, 1, 1]), &device);
    let v = e.forward(x).into_data().try_to_vec::<f32>().unwrap();
    assert_eq!(v.len(), 2 * 29);
    let mean = cfg.mean_v();
    assert!(v[..29].iter().zip(&mean).all(|(a, b)| (a - b).abs() < 0.2), "{:?}", &v[..29]);
}
