//! The depth-input network's plumbing: its features hold the 2D features and each
//! keypoint's depth in the same unit, a configuration without a depth noise is refused,
//! a depth network refuses a hand without depth while a 2D one ignores it, and the crop
//! scales the depth as it scales the points.

use burn::module::Module;
use wildhand_model::builtin;
use wildhand_net::config::{DepthName, InputName, RotationName, TrainConfig};
use wildhand_net::encoder::{Encoder, InputMode, keypoint_depth_features, keypoint_features, keypoint_unit};
use wildhand_net::predict::Predictor;
use wildhand_net::weights::{from_bytes, to_bytes};

fn tiny(input: InputName) -> TrainConfig {
    let mut c = TrainConfig::default();
    c.net.depth = DepthName::Mlp;
    c.net.input = input;
    c.net.rotation = RotationName::SixD;
    c.net.width = 8;
    c.net.blocks = 1;
    c.net.size = 64;
    c.optim.seed = 3;
    c
}

fn with_depth_stream(mut c: TrainConfig) -> TrainConfig {
    let mut s = wildhand_data::stream::StreamOptions::default();
    s.noise.depth = Some(wildhand_data::noise::DepthNoise { slope: vec![0.2, 0.4], bias: vec![0.0; 21], joint: vec![0.05; 21] });
    c.stream = Some(s);
    c
}

fn predictor(c: &TrainConfig) -> Predictor {
    let device = wildhand_net::device::inference();
    let enc = Encoder::seeded(&c.net.encoder(), &device, 5);
    let bytes = to_bytes(c, &enc.into_record().into_bytes().unwrap()).unwrap();
    Predictor::from_weights(builtin::builtin_right(), &from_bytes(&bytes, "w.whn", None).unwrap(), &device).unwrap()
}

fn points() -> [[f64; 2]; 21] {
    std::array::from_fn(|i| [100.0 + 3.0 * i as f64, 50.0 + (i % 5) as f64 * 7.0])
}

#[test]
fn depth_features_are_the_2d_features_and_the_depth_about_its_mean() {
    assert_eq!(InputMode::KeypointsDepth.channels(), 84);
    let pts: Vec<[f64; 2]> = points().to_vec();
    let mut conf = vec![1.0; 21];
    conf[7] = 0.0;
    let depth: Vec<f64> = (0..21).map(|i| 10.0 + 2.0 * i as f64).collect();
    let f = keypoint_depth_features(&pts, &conf, &depth, 64);
    let g = keypoint_features(&pts, &conf, 64);
    // The mean depth of 10 + 2i over i < 21 is 30.
    for k in 0..21 {
        assert_eq!([f[4 * k], f[4 * k + 1], f[4 * k + 3]], [g[3 * k], g[3 * k + 1], g[3 * k + 2]]);
        let z = if k == 7 { 0.0 } else { ((2.0 * k as f64 - 20.0) / keypoint_unit(64)) as f32 };
        assert!((f[4 * k + 2] - z).abs() < 1e-6, "{k}: {} vs {z}", f[4 * k + 2]);
    }
    // No usable depth: zeros where it would be, the rest as before.
    let bad = keypoint_depth_features(&pts, &conf, &[f64::NAN; 21], 64);
    assert!((0..21).all(|k| bad[4 * k + 2] == 0.0 && bad[4 * k] == f[4 * k]));
}

#[test]
fn a_depth_network_needs_a_stream_with_a_depth_noise() {
    let e = tiny(InputName::KeypointsDepth).validate().unwrap_err();
    assert!(matches!(e, wildhand_net::Error::StreamDepth), "{e}");
    assert!(e.to_string().contains("'depth' part"), "{e}");
    let mut plain = tiny(InputName::KeypointsDepth);
    plain.stream = Some(Default::default());
    assert!(matches!(plain.validate(), Err(wildhand_net::Error::StreamDepth)));
    with_depth_stream(tiny(InputName::KeypointsDepth)).validate().unwrap();
    let c: TrainConfig = serde_json::from_str(r#"{"net": {"depth": "mlp", "input": "keypoints+depth"}}"#).unwrap();
    assert_eq!(c.net.input, InputName::KeypointsDepth);
}

#[test]
fn a_depth_network_refuses_a_hand_without_depth_and_reads_depth_in_crop_pixels() {
    let p = predictor(&with_depth_stream(tiny(InputName::KeypointsDepth)));
    assert!(p.reads_depth());
    let pts = points();
    let depth: [f64; 21] = std::array::from_fn(|i| (i as f64 - 10.0) * 1.5);
    let r = p.predict_keypoints_depth(&[(pts, [1.0; 21]), (pts, [1.0; 21])], &[None, Some(depth)], false);
    assert!(matches!(r[0], Err(wildhand_net::Error::NoDepth)));
    // A depth that is not finite is none.
    let mut nan = depth;
    nan[3] = f64::NAN;
    assert!(matches!(p.predict_keypoints_depth(&[(pts, [1.0; 21])], &[Some(nan)], false)[0], Err(wildhand_net::Error::NoDepth)));
    let a = r[1].as_ref().unwrap().clone();
    // The same hand drawn three times larger, with three times the depth, is the same
    // input in its crop: the same hand, three times larger.
    let big: [[f64; 2]; 21] = pts.map(|q| [3.0 * q[0], 3.0 * q[1]]);
    let b = p.predict_keypoints_depth(&[(big, [1.0; 21])], &[Some(depth.map(|z| 3.0 * z))], false).pop().unwrap().unwrap();
    assert!((b.s / a.s - 3.0).abs() < 1e-3, "{} vs {}", b.s, a.s);
    assert!(a.pose.iter().zip(&b.pose).all(|(x, y)| (x - y).abs() < 1e-4));
    // A different depth is a different input.
    let c = p.predict_keypoints_depth(&[(pts, [1.0; 21])], &[Some(depth.map(|z| -z))], false).pop().unwrap().unwrap();
    assert!(a.pose.iter().zip(&c.pose).any(|(x, y)| (x - y).abs() > 1e-6));
    // A 2D network ignores depth.
    let q = predictor(&tiny(InputName::Keypoints));
    assert!(!q.reads_depth());
    let (x, y) = (q.predict_keypoints(&[(pts, [1.0; 21])]).pop().unwrap().unwrap(), q.predict_keypoints_depth(&[(pts, [1.0; 21])], &[Some(depth)], false).pop().unwrap().unwrap());
    assert_eq!(x.pose, y.pose);
}
