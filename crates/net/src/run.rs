//! A training run in a folder: `config.json` (the configuration), `log.jsonl` (one line of
//! losses per step), `checkpoint.bin` (written atomically every `checkpoint_every` steps
//! and at the end) and `summary.json`. A run resumes from its checkpoint exactly: the
//! weights, Adam's state and the step are restored, and the batches are a function of
//! (seed, step).

use crate::config::TrainConfig;
use crate::data::{Loader, Source};
use crate::train::{StepLosses, Trainer};
use burn::tensor::Device;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use wildhand_model::ManoData;

/// Limits on one invocation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Limits {
    /// Stop after this many steps in this invocation.
    pub max_steps: Option<u64>,
    /// Stop after this many minutes (checked after each step).
    pub max_minutes: Option<f64>,
}

impl Limits {
    /// Positive limits only: a run stopped before its first step, or by a limit that is not
    /// a number, is a mistake. The error names the setting.
    pub fn validate(&self) -> Result<(), crate::Error> {
        if self.max_steps == Some(0) {
            return Err(crate::Error::AtLeastOne("max_steps"));
        }
        if let Some(m) = self.max_minutes
            && !(m.is_finite() && m > 0.0)
        {
            return Err(crate::Error::Setting { name: "max_minutes", expected: "a positive number of minutes", value: format!("{m:?}") });
        }
        Ok(())
    }
}

/// What a run did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// The step it started from (0, or the checkpoint's).
    pub start_step: u64,
    /// The steps done in all, counting earlier invocations.
    pub steps: u64,
    /// The configured total.
    pub planned_steps: u64,
    /// Seconds spent in this invocation.
    pub seconds: f64,
    /// The mean total loss over the first and last (up to) 20 steps of this invocation.
    pub first_loss: f32,
    /// See `first_loss`.
    pub last_loss: f32,
    /// Why it stopped: `done`, `max-steps` or `max-minutes`.
    pub stopped: String,
}

/// One step as logged.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LogLine {
    /// The step (0-based).
    pub step: u64,
    /// `pretrain` or `end-to-end`.
    pub stage: &'static str,
    /// The losses (L2D in pixels, L3D in m^2).
    #[serde(flatten)]
    pub losses: StepLosses,
    /// Seconds since this invocation began.
    pub seconds: f64,
}

/// Keeps the log lines of steps before `step` (a resumed run rewrites what follows).
fn trim_log(path: &Path, step: u64) -> Result<(), crate::Error> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let kept: String = text.lines().filter(|l| serde_json::from_str::<serde_json::Value>(l).ok().and_then(|v| v["step"].as_u64()).is_some_and(|s| s < step)).map(|l| format!("{l}\n")).collect();
    Ok(wildhand_io::write_atomic(path, kept.as_bytes())?)
}

/// Trains on `set` into `out`, resuming from `out/checkpoint.bin` when `resume` and it
/// exists; `on_step` sees every step (for progress bars).
pub fn train(model: &ManoData, set: Source, cfg: &TrainConfig, out: &Path, resume: bool, limits: Limits, device: &Device, on_step: &mut dyn FnMut(&LogLine)) -> Result<Summary, crate::Error> {
    cfg.validate()?;
    limits.validate()?;
    std::fs::create_dir_all(out).map_err(|e| crate::Error::io(out, e))?;
    let ckpt = out.join("checkpoint.bin");
    let cfg_path = out.join("config.json");
    // The data a run was made on, so a resume on another set is refused by name.
    let data_path = out.join("data.json");
    let data = serde_json::json!({"source": set.describe(), "fingerprint": set.fingerprint()});
    if resume
        && ckpt.exists()
        && let Ok(text) = std::fs::read_to_string(&data_path)
    {
        let saved: serde_json::Value = serde_json::from_str(&text).map_err(|err| crate::Error::BadJson { path: data_path.clone(), err })?;
        if saved["fingerprint"] != data["fingerprint"] {
            return Err(crate::Error::OtherData { path: data_path, run: saved, given: data });
        }
    }
    wildhand_io::write_atomic(&data_path, (data.to_string() + "\n").as_bytes())?;
    if resume && ckpt.exists() {
        let text = std::fs::read_to_string(&cfg_path).map_err(|e| crate::Error::io(&cfg_path, e))?;
        let saved: TrainConfig = serde_json::from_str(&text).map_err(|err| crate::Error::BadJson { path: cfg_path.clone(), err })?;
        if saved.net != cfg.net || saved.optim.seed != cfg.optim.seed || saved.optim.batch != cfg.optim.batch {
            return Err(crate::Error::OtherConfig { path: cfg_path });
        }
    }
    let json = serde_json::to_string_pretty(cfg).map_err(crate::Error::Json)? + "\n";
    wildhand_io::write_atomic(&cfg_path, json.as_bytes())?;
    let mut trainer = Trainer::new(model, &cfg.net.encoder(), device, cfg.optim.seed);
    trainer.set_weight_decay(cfg.optim.weight_decay);
    trainer.lr = cfg.optim.lr;
    trainer.weights = cfg.loss.weights();
    trainer.wparams = cfg.loss.wparams;
    let start = if resume && ckpt.exists() { trainer.load_checkpoint(&ckpt)? } else { 0 };
    if let (0, Some(init)) = (start, &cfg.init) {
        let path = Path::new(init);
        let w = crate::weights::read(path)?;
        if w.config.net != cfg.net {
            return Err(crate::Error::InitNet { path: path.to_path_buf() });
        }
        trainer.load_weights(&w.record, path)?;
    }
    trainer.lr = cfg.optim.lr;
    let log_path = out.join("log.jsonl");
    if start == 0 {
        let _ = std::fs::remove_file(&log_path);
    } else {
        trim_log(&log_path, start)?;
    }
    let mut log = std::fs::OpenOptions::new().create(true).append(true).open(&log_path).map_err(|e| crate::Error::io(&log_path, e))?;
    let loader = Loader::start(Arc::new(set), cfg.clone(), start);
    let t0 = Instant::now();
    let mut totals: Vec<f32> = vec![];
    let mut step = start;
    let mut stopped = "done";
    while step < cfg.optim.steps {
        if limits.max_steps.is_some_and(|m| step - start >= m) {
            stopped = "max-steps";
            break;
        }
        if limits.max_minutes.is_some_and(|m| t0.elapsed().as_secs_f64() >= m * 60.0) {
            stopped = "max-minutes";
            break;
        }
        let (s, hb) = loader.next()?;
        debug_assert_eq!(s, step);
        let pretrain = step < cfg.optim.pretrain_steps;
        trainer.lr = cfg.optim.lr_at(step);
        let l: StepLosses = trainer.step_stage(&hb.into_device(device), pretrain);
        if !l.total.is_finite() {
            return Err(crate::Error::NotFinite { step, losses: l, checkpoint: ckpt });
        }
        let line = LogLine { step, stage: if pretrain { "pretrain" } else { "end-to-end" }, losses: l, seconds: t0.elapsed().as_secs_f64() };
        writeln!(log, "{}", serde_json::to_string(&line).map_err(crate::Error::Json)?).map_err(|e| crate::Error::io(&log_path, e))?;
        totals.push(l.total);
        step += 1;
        if cfg.optim.checkpoint_every > 0 && step % cfg.optim.checkpoint_every == 0 {
            trainer.save_checkpoint(&ckpt, step)?;
        }
        on_step(&line);
    }
    trainer.save_checkpoint(&ckpt, step)?;
    let mean = |v: &[f32]| {
        if v.is_empty() { f32::NAN } else { v.iter().sum::<f32>() / v.len() as f32 }
    };
    let k = totals.len().min(20);
    let summary = Summary {
        start_step: start,
        steps: step,
        planned_steps: cfg.optim.steps,
        seconds: t0.elapsed().as_secs_f64(),
        first_loss: mean(&totals[..k]),
        last_loss: mean(&totals[totals.len() - k..]),
        stopped: stopped.into(),
    };
    let sj = serde_json::to_string_pretty(&summary).map_err(crate::Error::Json)? + "\n";
    wildhand_io::write_atomic(&out.join("summary.json"), sj.as_bytes())?;
    Ok(summary)
}
