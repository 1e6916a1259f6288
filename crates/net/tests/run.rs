//! Whole runs on a tiny configuration: batches are a pure function of (seed, step), the
//! augmented labels stay consistent with the augmented parameters, and a run stopped and
//! resumed logs bit-identical losses to one that ran straight through.

mod common;
use common::tiny_stream;

use burn::tensor::Device;
use std::path::{Path, PathBuf};
use wildhand_model::{HandModel, builtin};
use wildhand_net::config::{DepthName, TrainConfig};
use wildhand_net::data::{Source, TrainSet, build_batch, indices};
use wildhand_net::predict::Predictor;
use wildhand_net::run::{Limits, train};
use wildhand_render::synth::{Backgrounds, SynthOptions, write_dataset};

fn dataset(tag: &str, n: usize, size: usize) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wildhand-run-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let model = HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    write_dataset(&model, &Backgrounds::Procedural, &SynthOptions { size, seed: 11, ..Default::default() }, &dir, n, &|_| {}).unwrap();
    dir
}

fn tiny() -> TrainConfig {
    let mut c = TrainConfig::default();
    c.net.depth = DepthName::Resnet18;
    c.net.width = 4;
    c.net.size = 48;
    c.optim.batch = 4;
    c.optim.steps = 6;
    c.optim.pretrain_steps = 3;
    c.optim.checkpoint_every = 2;
    c.optim.lr = 1e-3;
    c.optim.seed = 5;
    c
}

fn totals(log: &Path) -> Vec<(u64, String)> {
    std::fs::read_to_string(log)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["step"].as_u64().unwrap(), format!("{} {} {} {} {} {}", v["total"], v["l2d"], v["l3d"], v["lmask"], v["lreg"], v["lparams"]))
        })
        .collect()
}

#[test]
fn sample_order_covers_every_sample_each_epoch() {
    let mut seen: Vec<usize> = (0..5).flat_map(|s| indices(10, 2, 3, s)).collect();
    seen.sort();
    assert_eq!(seen, (0..10).collect::<Vec<_>>());
    assert_eq!(indices(10, 4, 3, 7), indices(10, 4, 3, 7));
    assert_ne!(indices(10, 10, 3, 0), indices(10, 10, 3, 1), "epochs should be shuffled differently");
}

#[test]
fn batches_are_seeded_and_labels_follow_the_augmentation() {
    let dir = dataset("batch", 6, 64);
    let set = Source::Folders(TrainSet::open(std::slice::from_ref(&dir)).unwrap());
    let cfg = tiny();
    let a = build_batch(&set, &cfg, 2).unwrap();
    assert_eq!(a, build_batch(&set, &cfg, 2).unwrap(), "the same step must give the same bytes");
    assert_ne!(a.input, build_batch(&set, &cfg, 3).unwrap().input);
    // Every sample has v; decoding the augmented v with the CPU model must land on the
    // augmented 2D keypoints, and its R J on the augmented 3D keypoints.
    let data = builtin::builtin_right().clone();
    let p = Predictor::new(&data, cfg.clone(), None, &Device::flex()).unwrap();
    let np = 16 + cfg.net.pose_components;
    for k in 0..a.b {
        assert_eq!(a.has_params[k], 1.0);
        let hand = p.decode(&a.params[k * np..(k + 1) * np]).unwrap();
        for j in 0..21 {
            for d in 0..2 {
                let e = (hand.joints2d[j][d] - a.joints2d[(k * 21 + j) * 2 + d] as f64).abs();
                assert!(e < 0.02, "sample {k} keypoint {j}: {e} px");
            }
            for d in 0..3 {
                let e = (hand.joints3d[j][d] - a.joints3d[(k * 21 + j) * 3 + d] as f64).abs();
                assert!(e < 1e-5, "sample {k} keypoint {j}: {e} m");
            }
        }
        // The projected hand lies on its (warped, softened) mask.
        let s = a.size;
        let inside = hand.vertices.iter().filter(|v| {
            let (u, w) = (hand.s * v[0] + hand.t[0], hand.s * v[1] + hand.t[1]);
            let (x, y) = (u.round().clamp(0.0, s as f64 - 1.0) as usize, w.round().clamp(0.0, s as f64 - 1.0) as usize);
            a.masks[k * s * s + y * s + x] > 0.5
        });
        assert!(inside.count() as f64 > 0.9 * hand.vertices.len() as f64);
    }
    // A bad line is named.
    let bad = dir.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("labels.jsonl"), "{\"image\": \"x.png\", \"joints2d\": [[1, 2]]}\n").unwrap();
    let e = TrainSet::open(std::slice::from_ref(&bad)).unwrap_err().to_string();
    assert!(e.contains("labels.jsonl: line 1") && e.contains("21"), "{e}");
}

#[test]
fn a_resumed_run_logs_the_same_losses() {
    let dir = dataset("resume", 8, 56);
    let data = builtin::builtin_right().clone();
    let device = Device::flex().autodiff();
    let cfg = tiny();
    let set = || Source::Folders(TrainSet::open(std::slice::from_ref(&dir)).unwrap());
    let (a, b) = (dir.join("run-a"), dir.join("run-b"));
    let sa = train(&data, set(), &cfg, &a, false, Limits::default(), &device, &mut |_| {}).unwrap();
    assert_eq!((sa.steps, sa.stopped.as_str()), (6, "done"));
    let sb = train(&data, set(), &cfg, &b, true, Limits { max_steps: Some(4), max_minutes: None }, &device, &mut |_| {}).unwrap();
    assert_eq!((sb.steps, sb.stopped.as_str()), (4, "max-steps"));
    let sc = train(&data, set(), &cfg, &b, true, Limits::default(), &device, &mut |_| {}).unwrap();
    assert_eq!((sc.start_step, sc.steps), (4, 6));
    let (la, lb) = (totals(&a.join("log.jsonl")), totals(&b.join("log.jsonl")));
    assert_eq!(la.len(), 6);
    assert_eq!(la, lb, "resume is not exact");
    let lp = |l: &str| l.rsplit(' ').next().unwrap().parse::<f64>().unwrap();
    assert!(la[..3].iter().all(|(_, l)| lp(l) > 0.0), "pre-training logs Lparams");
    assert!(la[3..].iter().all(|(_, l)| lp(l) == 0.0), "end-to-end has no Lparams");
    // The saved configuration reads back; the predictor opens the run.
    let saved: TrainConfig = serde_json::from_str(&std::fs::read_to_string(a.join("config.json")).unwrap()).unwrap();
    assert_eq!(saved, cfg);
    let p = Predictor::open(&a, &data, &Device::flex()).unwrap();
    let v = p.encode(&vec![0.0; 3 * 48 * 48], 1).unwrap();
    assert_eq!(v[0].len(), 26);
    assert!(p.decode(&v[0]).unwrap().joints2d.iter().flatten().all(|x| x.is_finite()));
    // Resuming with another network is refused by name.
    let mut other = cfg.clone();
    other.net.width = 8;
    let e = train(&data, set(), &other, &b, true, Limits::default(), &device, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("config.json"), "{e}");
}

#[test]
fn a_streamed_keypoint_run_learns_resumes_exactly_and_its_batches_carry_the_truth() {
    let data = builtin::builtin_right().clone();
    let model = HandModel::<f64>::new(data.clone()).unwrap();
    let cfg = tiny_stream();
    let src = || Source::Stream { model: Box::new(model.clone()), options: Box::new(cfg.stream.clone().unwrap()), readings: vec![] };
    // A batch: v decodes onto its own 2D and 3D keypoints; no masks; the same step, the same bytes.
    let b = build_batch(&src(), &cfg, 5).unwrap();
    assert_eq!(b, build_batch(&src(), &cfg, 5).unwrap());
    assert!(b.masks.is_empty() && b.input.len() == 32 * 63);
    let mut axis = cfg.clone();
    axis.net.rotation = wildhand_net::config::RotationName::AxisAngle;
    let p = Predictor::new(&data, axis, None, &Device::flex()).unwrap();
    for k in 0..4 {
        let hand = p.decode(&b.params[k * 26..(k + 1) * 26]).unwrap();
        for j in 0..21 {
            for d in 0..2 {
                assert!((hand.joints2d[j][d] - b.joints2d[(k * 21 + j) * 2 + d] as f64).abs() < 1e-3);
            }
        }
    }
    let dir = std::env::temp_dir().join(format!("wildhand-stream-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (a, c) = (dir.join("a"), dir.join("c"));
    let device = Device::flex().autodiff();
    let sa = train(&data, src(), &cfg, &a, false, Limits::default(), &device, &mut |_| {}).unwrap();
    assert!(sa.last_loss < 0.6 * sa.first_loss, "the loss should fall: {} -> {}", sa.first_loss, sa.last_loss);
    train(&data, src(), &cfg, &c, false, Limits { max_steps: Some(25), max_minutes: None }, &device, &mut |_| {}).unwrap();
    train(&data, src(), &cfg, &c, true, Limits::default(), &device, &mut |_| {}).unwrap();
    assert_eq!(totals(&a.join("log.jsonl")), totals(&c.join("log.jsonl")), "a resumed streamed run is not exact");
    // The exported weights predict exactly as the run.
    let bytes = wildhand_net::weights::export(&a).unwrap();
    let w = wildhand_net::weights::from_bytes(&bytes, "w", None).unwrap();
    let (pa, pw) = (Predictor::open(&a, &data, &Device::flex()).unwrap(), Predictor::from_weights(&data, &w, &Device::flex()).unwrap());
    let pts: [[f64; 2]; 21] = std::array::from_fn(|i| [10.0 * (i % 5) as f64, 12.0 * (i / 5) as f64]);
    let (x, y) = (pa.predict_keypoints(&[(pts, [1.0; 21])]), pw.predict_keypoints(&[(pts, [1.0; 21])]));
    assert_eq!(x[0].as_ref().unwrap().joints3d, y[0].as_ref().unwrap().joints3d);
}
