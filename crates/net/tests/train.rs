//! A tiny training run (ResNet-18 of width 4 at 64 px, 8 synthetic images): the loss falls
//! over 30 steps. Asserts the drop, not times.

use burn::tensor::{Device, Tensor, TensorData};
use wildhand_model::{HandModel, builtin};
use wildhand_net::train::{Batch, Trainer};
use wildhand_net::{Depth, EncoderConfig, InputMode};
use wildhand_render::synth::{Backgrounds, Dataset, SynthOptions, write_dataset};

#[test]
fn loss_falls_over_thirty_steps() {
    let dir = std::env::temp_dir().join(format!("wildhand-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let data = builtin::builtin_right().clone();
    let model = HandModel::<f64>::new(data.clone()).unwrap();
    let size = 64usize;
    write_dataset(&model, &Backgrounds::Procedural, &SynthOptions { size, seed: 3, ..Default::default() }, &dir, 8, &|_| {}).unwrap();
    let ds = Dataset::open(&dir).unwrap();
    let device = Device::flex().autodiff();
    let b = ds.len();
    let mut img = vec![];
    let (mut j2, mut j3, mut masks) = (vec![], vec![], vec![]);
    for i in 0..b {
        let im = ds.image(i).unwrap();
        for c in 0..3 {
            img.extend(im.pixels().map(|p| p.0[c] as f32 / 255.0 - 0.5));
        }
        j2.extend(ds.labels[i].joints2d.iter().flat_map(|p| [p[0] as f32, p[1] as f32]));
        j3.extend(ds.labels[i].joints3d.iter().flat_map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]));
        masks.extend(ds.mask(i).unwrap().pixels().map(|p| p.0[0] as f32 / 255.0));
    }
    let t = |v: Vec<f32>, s: Vec<usize>| -> TensorData { TensorData::new(v, s) };
    let batch = Batch {
        input: Tensor::<4>::from_data(t(img, vec![b, 3, size, size]), &device),
        joints2d: Tensor::<3>::from_data(t(j2, vec![b, 21, 2]), &device),
        visible: Tensor::<2>::ones([b, 21], &device),
        joints3d: Tensor::<3>::from_data(t(j3, vec![b, 21, 3]), &device),
        has3d: Tensor::<1>::ones([b], &device),
        masks: Some(Tensor::<3>::from_data(t(masks, vec![b, size, size]), &device)),
        has_mask: Tensor::<1>::ones([b], &device),
        params: Tensor::<2>::zeros([b, 26], &device),
        has_params: Tensor::<1>::zeros([b], &device),
    };
    let cfg =
        EncoderConfig { depth: Depth::R18, input: InputMode::Rgb, width: 4, pose_components: 10, size, scale: size as f32 / 2.2 / 0.17, rotation: wildhand_net::encoder::RotationHead::AxisAngle };
    let mut trainer = Trainer::new(&data, &cfg, &device, 7);
    trainer.lr = 1e-3;
    let mut losses: Vec<f32> = (0..20).map(|_| trainer.step(&batch).total).collect();
    // A checkpoint at step 20; the next 10 steps, then the same 10 from the checkpoint in a
    // fresh trainer: bit-identical losses.
    let ckpt = dir.join("ckpt.bin");
    trainer.save_checkpoint(&ckpt, 20).unwrap();
    let after: Vec<f32> = (0..10).map(|_| trainer.step(&batch).total).collect();
    let mut resumed = Trainer::new(&data, &cfg, &device, 7);
    assert_eq!(resumed.load_checkpoint(&ckpt).unwrap(), 20);
    let again: Vec<f32> = (0..10).map(|_| resumed.step(&batch).total).collect();
    assert_eq!(after.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), again.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), "resume is not exact: {after:?} vs {again:?}");
    losses.extend(after);
    // The same seed gives the same run.
    let mut twin = Trainer::new(&data, &cfg, &device, 7);
    twin.lr = 1e-3;
    assert_eq!(twin.step(&batch).total.to_bits(), losses[0].to_bits(), "the seed does not fix the initial weights");
    std::fs::write(dir.join("bad.bin"), b"WHCKPT01short").unwrap();
    assert!(resumed.load_checkpoint(&dir.join("bad.bin")).unwrap_err().to_string().contains("bad.bin"));
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    let first: f32 = losses[..5].iter().sum::<f32>() / 5.0;
    let last: f32 = losses[25..].iter().sum::<f32>() / 5.0;
    eprintln!("loss: first five {first:.3}, last five {last:.3}");
    assert!(last < 0.8 * first, "loss did not fall: {losses:?}");
}
