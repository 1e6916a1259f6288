//! The encoder: output shape for each depth and input mode, and a first prediction that is
//! the mean hand, centred at the typical scale.

use burn::tensor::{Device, Tensor};
use wildhand_net::encoder::heatmaps;
use wildhand_net::{Depth, Encoder, EncoderConfig, InputMode};

#[test]
fn shapes_and_the_mean_hand_first() {
    let device = Device::flex();
    for (depth, input) in [(Depth::R18, InputMode::Rgb), (Depth::R34, InputMode::RgbAnd2d), (Depth::R50, InputMode::Only2d)] {
        let cfg = EncoderConfig { depth, input, width: 4, pose_components: 6, size: 64, scale: 64.0 / 2.2 / 0.17 };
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
