//! Timings of the network, for `wildhand bench net` (and the PyTorch comparison script,
//! which runs the same architecture, batch and sizes).

use crate::encoder::{Encoder, EncoderConfig};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, decay::WeightDecayConfig};
use burn::tensor::{Device, Tensor, TensorData};
use std::time::Instant;
use wildhand_model::rng::SplitMix64;

/// Median seconds of each measured repetition.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Timing {
    /// What was timed.
    pub name: String,
    /// Batch size.
    pub batch: usize,
    /// Input side.
    pub size: usize,
    /// Every repetition (seconds), warm-up excluded.
    pub seconds: Vec<f64>,
    /// Their median.
    pub median: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

fn random_input(b: usize, c: usize, s: usize, device: &Device) -> Tensor<4> {
    let mut rng = SplitMix64::new(1);
    let x: Vec<f32> = (0..b * c * s * s).map(|_| rng.normal() as f32).collect();
    Tensor::<4>::from_data(TensorData::new(x, [b, c, s, s]), device)
}

/// Encoder train steps (forward, mean squared v, backward, Adam with weight decay) at
/// `batch` x `cfg.size`: `warmup` unmeasured, then `reps` measured.
pub fn encoder_train_step(cfg: &EncoderConfig, batch: usize, warmup: usize, reps: usize, device: &Device) -> Timing {
    let mut enc = Encoder::seeded(cfg, device, 1);
    let mut optim = AdamConfig::new().with_weight_decay(Some(WeightDecayConfig::new(1e-5))).init();
    let x = random_input(batch, cfg.input.channels(), cfg.size, device);
    let mut seconds = vec![];
    for i in 0..warmup + reps {
        let t = Instant::now();
        let v = enc.forward(x.clone());
        let loss = v.powf_scalar(2.0).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &enc);
        enc = optim.step(1e-4, enc, grads);
        // Make sure the work is done before the clock stops.
        let _ = enc.head.weight.val().into_data();
        if i >= warmup {
            seconds.push(t.elapsed().as_secs_f64());
        }
    }
    Timing { name: "encoder train step".into(), batch, size: cfg.size, median: median(seconds.clone()), seconds }
}

/// Inference (batch norm in inference mode, no autodiff) at `batch` x `cfg.size`.
pub fn encoder_inference(cfg: &EncoderConfig, batch: usize, warmup: usize, reps: usize, device: &Device) -> Timing {
    let enc = Encoder::seeded(cfg, device, 1).valid();
    let x = random_input(batch, cfg.input.channels(), cfg.size, device);
    let mut seconds = vec![];
    for i in 0..warmup + reps {
        let t = Instant::now();
        let _ = enc.forward(x.clone()).into_data();
        if i >= warmup {
            seconds.push(t.elapsed().as_secs_f64());
        }
    }
    Timing { name: "inference".into(), batch, size: cfg.size, median: median(seconds.clone()), seconds }
}
