//! Readings mixed into a streamed run: the batch's first share comes from them (2D and 3D
//! truth, no parameters) and leaves the streamed rest as it was; a run can start from a
//! weights file of the same network, and refuses one of another.

mod common;

use burn::tensor::Device;
use wildhand_data::stream::{Reading, StreamOptions, view_sample};
use wildhand_model::{HandModel, builtin};
use wildhand_net::config::TrainConfig;
use wildhand_net::data::{Source, build_batch, readings_in_batch};
use wildhand_net::predict::Predictor;
use wildhand_net::run::{Limits, train};

/// The streamed tiny run, shorter: 6 steps of 16, seed 4.
fn tiny() -> TrainConfig {
    let mut c = common::tiny_stream();
    c.optim.batch = 16;
    c.optim.steps = 6;
    c.optim.pretrain_steps = 6;
    c.optim.lr_end = None;
    c.optim.checkpoint_every = 3;
    c.optim.seed = 4;
    c
}

/// Readings made from held-out streamed hands (the right model's frame).
fn readings(model: &HandModel<f64>, n: u64) -> Vec<Reading> {
    let opt = StreamOptions { left_share: 0.0, ..Default::default() };
    (0..n)
        .map(|i| {
            let v = view_sample(model, &opt, 10, 1000 + i).unwrap();
            Reading { observed: v.observed, confidence: [1.0; 21], depth: std::array::from_fn(|j| v.s * v.joints3d[j][2]), truth2d: v.joints2d, joints3d: v.joints3d }
        })
        .collect()
}

#[test]
fn readings_fill_the_batch_share_and_leave_the_stream_as_it_was() {
    let data = builtin::builtin_right().clone();
    let model = HandModel::<f64>::new(data).unwrap();
    let rs = readings(&model, 10);
    let plain = tiny();
    let mut mixed = tiny();
    let st = mixed.stream.as_mut().unwrap();
    st.readings_share = 0.25;
    st.readings_file = Some("readings.jsonl".into());
    mixed.validate().unwrap();
    let src = |c: &TrainConfig, r: Vec<Reading>| Source::Stream { model: Box::new(model.clone()), options: Box::new(c.stream.clone().unwrap()), readings: r };
    let nr = readings_in_batch(16, 0.25, rs.len());
    assert_eq!((nr, readings_in_batch(16, 0.25, 0), readings_in_batch(16, 1.0, 3)), (4, 0, 16));
    for step in [0, 3] {
        let (a, b) = (build_batch(&src(&plain, vec![]), &plain, step).unwrap(), build_batch(&src(&mixed, rs.clone()), &mixed, step).unwrap());
        // The streamed part is the same samples, in the same places.
        let per = |v: &[f32], k: usize| v.len() / 16 * k;
        for (name, x, y) in [("input", &a.input, &b.input), ("joints2d", &a.joints2d, &b.joints2d), ("joints3d", &a.joints3d, &b.joints3d), ("params", &a.params, &b.params)] {
            assert_eq!(x[per(x, nr)..], y[per(y, nr)..], "{name}, step {step}");
        }
        // The readings' part: 3D truth that is one of the readings' (unturned here), no v.
        assert_eq!(&b.has_params[..nr], &[0.0; 4]);
        assert!(b.has_params[nr..].iter().all(|&h| h == 1.0) && b.has3d.iter().all(|&h| h == 1.0));
        for k in 0..nr {
            let j3 = &b.joints3d[k * 63..(k + 1) * 63];
            assert!(rs.iter().any(|r| r.joints3d.iter().flatten().zip(j3).all(|(p, q)| (*p as f32 - q).abs() < 1e-6)), "sample {k} of step {step}");
        }
    }
    // The fingerprint sees the readings, so a resume on other readings is refused.
    assert_ne!(src(&mixed, rs.clone()).fingerprint(), src(&mixed, rs[1..].to_vec()).fingerprint());
    let mut no_file = tiny();
    no_file.stream.as_mut().unwrap().readings_share = 0.5;
    assert!(matches!(no_file.validate(), Err(wildhand_net::Error::NoReadings)));
}

#[test]
fn a_run_starts_from_a_weights_file_of_its_own_network_only() {
    let data = builtin::builtin_right().clone();
    let model = HandModel::<f64>::new(data.clone()).unwrap();
    let dir = std::env::temp_dir().join(format!("wildhand-init-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let device = Device::flex().autodiff();
    let src = |c: &TrainConfig| Source::Stream { model: Box::new(model.clone()), options: Box::new(c.stream.clone().unwrap()), readings: vec![] };
    let base = tiny();
    train(&data, src(&base), &base, &dir.join("a"), false, Limits::default(), &device, &mut |_| {}).unwrap();
    let file = dir.join("a.whn");
    std::fs::write(&file, wildhand_net::weights::export(&dir.join("a")).unwrap()).unwrap();
    // Another seed, started from a's weights, at a learning rate too small to move them.
    let mut cfg = tiny();
    cfg.optim.seed = 99;
    cfg.optim.steps = 1;
    cfg.optim.pretrain_steps = 1;
    cfg.optim.lr = 1e-12;
    cfg.init = Some(file.display().to_string());
    train(&data, src(&cfg), &cfg, &dir.join("b"), false, Limits::default(), &device, &mut |_| {}).unwrap();
    let mut fresh = cfg.clone();
    fresh.init = None;
    train(&data, src(&fresh), &fresh, &dir.join("c"), false, Limits::default(), &device, &mut |_| {}).unwrap();
    let pts: [[f64; 2]; 21] = std::array::from_fn(|i| [10.0 * (i % 5) as f64, 12.0 * (i / 5) as f64]);
    let j3 = |run: &str| Predictor::open(&dir.join(run), &data, &Device::flex()).unwrap().predict_keypoints(&[(pts, [1.0; 21])]).remove(0).unwrap().joints3d;
    let (a, b, c) = (j3("a"), j3("b"), j3("c"));
    let gap = |x: &[[f64; 3]], y: &[[f64; 3]]| x.iter().flatten().zip(y.iter().flatten()).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    assert!(gap(&a, &b) < 1e-6, "started from a's weights: {}", gap(&a, &b));
    assert!(gap(&a, &c) > 1e-3, "a fresh seed is another network: {}", gap(&a, &c));
    // A weights file of another network is refused by name.
    let mut other = cfg.clone();
    other.net.width = 16;
    let e = train(&data, src(&other), &other, &dir.join("d"), false, Limits::default(), &device, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("a.whn") && e.contains("[net]"), "{e}");
}
