//! Weights files: a round trip keeps the configuration and the predictions, the hash
//! guards the shipped file, damaged files are refused by name, and the shipped network
//! reads keypoints and answers in their frame.

mod common;

use burn::module::Module;
use wildhand_model::builtin;
use wildhand_net::config::TrainConfig;
use wildhand_net::encoder::Encoder;
use wildhand_net::predict::Predictor;
use wildhand_net::weights::{self, from_bytes, sha256_hex, to_bytes};

fn tiny() -> TrainConfig {
    let mut c = common::tiny_mlp(8, 1);
    c.optim.seed = 3;
    c
}

#[test]
fn a_round_trip_keeps_everything_and_damage_is_refused() {
    let cfg = tiny();
    let device = wildhand_net::device::inference();
    let enc = Encoder::seeded(&cfg.net.encoder(), &device, 77);
    let record = enc.into_record().into_bytes().unwrap().to_vec();
    let bytes = to_bytes(&cfg, &record).unwrap();
    let w = from_bytes(&bytes, "w.whn", Some(&sha256_hex(&bytes))).unwrap();
    assert_eq!(w.config, cfg);
    assert_eq!(w.record, record);
    let p = Predictor::from_weights(builtin::builtin_right(), &w, &device).unwrap();
    let q = Predictor::from_weights(builtin::builtin_right(), &from_bytes(&bytes, "w.whn", None).unwrap(), &device).unwrap();
    let pts: [[f64; 2]; 21] = std::array::from_fn(|i| [100.0 + 3.0 * i as f64, 50.0 + (i % 5) as f64 * 7.0]);
    let a = p.predict_keypoints(&[(pts, [1.0; 21])]).pop().unwrap().unwrap();
    let b = q.predict_keypoints(&[(pts, [1.0; 21])]).pop().unwrap().unwrap();
    assert_eq!(a.joints2d, b.joints2d);
    // The camera it reports draws its own keypoints, in the input's frame.
    for (j2, j3) in a.joints2d.iter().zip(&a.joints3d) {
        assert!((a.s * j3[0] + a.t[0] - j2[0]).abs() < 1e-6 && (a.s * j3[1] + a.t[1] - j2[1]).abs() < 1e-6);
    }
    // A wrong hash, a truncation, a bad header and trailing bytes are each named.
    let e = from_bytes(&bytes, "w.whn", Some(&"0".repeat(64))).unwrap_err().to_string();
    assert!(e.contains("w.whn") && e.contains("SHA-256"), "{e}");
    assert!(from_bytes(&bytes[..bytes.len() - 3], "w.whn", None).unwrap_err().to_string().contains("truncated"));
    assert!(from_bytes(b"NOTAFILE", "w.whn", None).unwrap_err().to_string().contains("header"));
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(from_bytes(&extra, "w.whn", None).is_err());
    // Too few keypoints for a crop is that hand's own error.
    let mut conf = [0.0; 21];
    conf[0] = 1.0;
    let r = p.predict_keypoints(&[(pts, conf), (pts, [1.0; 21])]);
    assert!(r[0].is_err() && r[1].is_ok());
}

#[test]
fn the_shipped_weights_match_their_hash_and_read_keypoints() {
    let committed = include_bytes!("../weights/net2d.whn");
    assert_eq!(sha256_hex(committed), weights::SHIPPED_SHA256, "crates/net/weights/net2d.whn changed without its hash in weights.rs");
    assert!(weights::SHIPPED.len() < 30_000_000);
    // Built in with its record 256-byte aligned, and the same configuration and record.
    let (file, built) = (from_bytes(committed, "net2d.whn", None).unwrap(), weights::shipped().unwrap());
    assert_eq!((&file.config, &file.record), (&built.config, &built.record));
    assert!(matches!(built.record, std::borrow::Cow::Borrowed(_)) && built.record.as_ptr().align_offset(256) == 0);
    let p = Predictor::shipped(builtin::builtin_right()).unwrap();
    assert!(p.keypoints_only());
    // Read in place, it predicts what a copy of the committed file predicts.
    let q = Predictor::from_weights(builtin::builtin_right(), &file, &wildhand_net::device::inference()).unwrap();
    let pts: [[f64; 2]; 21] = std::array::from_fn(|i| [200.0 + 4.0 * (i % 7) as f64, 90.0 + 6.0 * (i / 3) as f64]);
    let (a, b) = (p.predict_keypoints(&[(pts, [1.0; 21])]), q.predict_keypoints(&[(pts, [1.0; 21])]));
    assert_eq!(a[0].as_ref().unwrap().joints2d, b[0].as_ref().unwrap().joints2d);
    // Given a model already built, it decodes with that one and predicts the same.
    let model = wildhand_model::HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let r = Predictor::shipped_for(model).unwrap();
    assert_eq!(r.model().data(), builtin::builtin_right());
    let c = r.predict_keypoints(&[(pts, [1.0; 21])]);
    assert_eq!(a[0].as_ref().unwrap().joints2d, c[0].as_ref().unwrap().joints2d);
    // The left hand is refused as by `shipped`.
    let left = wildhand_model::HandModel::<f64>::new(builtin::builtin(wildhand_model::Side::Left)).unwrap();
    let (e1, e2) = (Predictor::shipped_for(left).err().unwrap().to_string(), Predictor::shipped(&builtin::builtin(wildhand_model::Side::Left)).err().unwrap().to_string());
    assert!(e1 == e2 && e1.contains("right hand"), "{e1}");
}

#[test]
fn the_shipped_depth_weights_match_their_hash_and_read_depth() {
    let committed = include_bytes!("../weights/net_depth.whn");
    assert_eq!(sha256_hex(committed), weights::SHIPPED_DEPTH_SHA256, "crates/net/weights/net_depth.whn changed without its hash in weights.rs");
    let (file, built) = (from_bytes(committed, "net_depth.whn", None).unwrap(), weights::shipped_depth().unwrap());
    assert_eq!((&file.config, &file.record), (&built.config, &built.record));
    assert!(matches!(built.record, std::borrow::Cow::Borrowed(_)) && built.record.as_ptr().align_offset(256) == 0);
    let model = wildhand_model::HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let p = Predictor::shipped_depth_for(model).unwrap();
    assert!(p.reads_depth() && p.keypoints_only());
    let left = wildhand_model::HandModel::<f64>::new(builtin::builtin(wildhand_model::Side::Left)).unwrap();
    assert!(Predictor::shipped_depth_for(left).is_err());
}

/// Root-aligned 3D error (mm, mean over joints and hands) of `p` on held-out streamed hands
/// drawn with `noise`, each given its depth where the network reads it.
fn streamed_error(p: &Predictor, noise: &wildhand_data::noise::KeypointNoise, count: u64) -> f64 {
    let model = wildhand_model::HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let opt = wildhand_data::stream::StreamOptions { noise: noise.clone(), ..Default::default() };
    // Seeds of a run seeded 2002, which no shipped network was trained on.
    let cases: Vec<_> = (0..count).map(|i| wildhand_data::stream::view_sample(&model, &opt, 10, wildhand_net::data::stream_seed(2002, i)).unwrap()).collect();
    let hands: Vec<([[f64; 2]; 21], [f64; 21])> = cases.iter().map(|c| (if c.is_left { c.observed.map(|q| [-q[0], q[1]]) } else { c.observed }, c.confidence)).collect();
    let depths: Vec<Option<[f64; 21]>> = cases.iter().map(|c| c.depth).collect();
    let (mut sum, mut n) = (0.0, 0);
    for (c, r) in cases.iter().zip(p.predict_keypoints_depth(&hands, &depths, false)) {
        let q = r.unwrap();
        let j: Vec<[f64; 3]> = q.joints3d.iter().map(|x| if c.is_left { [-x[0], x[1], x[2]] } else { *x }).collect();
        for k in 0..21 {
            let d: f64 = (0..3).map(|a| ((j[k][a] - j[0][a]) - (c.joints3d[k][a] - c.joints3d[0][a])).powi(2)).sum();
            sum += d.sqrt();
            n += 1;
        }
    }
    1000.0 * sum / n as f64
}

#[test]
fn the_depth_network_reads_the_streamed_depth_better_than_the_2d_network_reads_without() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/detector_noise_depth.json");
    let noise = wildhand_data::noise::KeypointNoise::read(&path).unwrap();
    assert!(noise.depth.is_some());
    let model = wildhand_model::HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let depth = Predictor::shipped_depth_for(model).unwrap();
    let plain = Predictor::shipped(builtin::builtin_right()).unwrap();
    let (d, p) = (streamed_error(&depth, &noise, 500), streamed_error(&plain, &noise, 500));
    // 1,000 such hands: 17.0 mm against 18.8 mm (`wildhand synth-keypoints --noise
    // configs/detector_noise_depth.json --seed 2002`, then `predict` and `eval`).
    assert!(d < 0.95 * p, "depth network {d:.1} mm against the 2D network's {p:.1} mm");
    // Its depth is what it reads: the same hands with their depth reversed are worse.
    let mut flipped = noise.clone();
    if let Some(dn) = flipped.depth.as_mut() {
        dn.slope = dn.slope.iter().rev().map(|a| -a).collect();
    }
    let f = streamed_error(&depth, &flipped, 500);
    assert!(f > d + 1.0, "reversed depth {f:.1} mm against {d:.1} mm");
}
