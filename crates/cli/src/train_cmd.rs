//! `wildhand train`.

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::PathBuf;
use wildhand_net::config::{DepthName, InputName, TrainConfig};
use wildhand_net::data::{Source, TrainSet};
use wildhand_net::run::{Limits, train};

use crate::args::ModelArgs;

/// `wildhand train`.
#[derive(Args)]
pub struct TrainArgs {
    /// A folder with labels.jsonl (`wildhand synth` or `wildhand crop` output); repeat to mix
    /// several (samples are drawn from all of them). Not with a configuration that streams
    /// keypoints (`[stream]`).
    #[arg(long)]
    data: Vec<PathBuf>,
    /// The run folder: config.json, log.jsonl, checkpoint.bin, summary.json.
    #[arg(long)]
    out: PathBuf,
    /// A TOML configuration ([net], [loss], [optim], [augment]; every key optional, the
    /// paper's values by default). The flags below override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Go on from the run folder's checkpoint (exactly: weights, Adam state, step, data order),
    /// with the run's own config.json unless --config is given; the data must be the run's.
    #[arg(long)]
    resume: bool,
    /// Start afresh into a run folder that already holds a checkpoint (it is replaced).
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Stop after this many steps in this invocation (a later --resume goes on).
    #[arg(long)]
    max_steps: Option<u64>,
    /// Stop after this many minutes.
    #[arg(long)]
    max_minutes: Option<f64>,
    /// Encoder: a ResNet depth, or mlp (with --input keypoints or keypoints+depth).
    #[arg(long, value_parser = ["resnet18", "resnet34", "resnet50", "mlp"])]
    depth: Option<String>,
    /// Input: rgb, rgb+2d, 2d (heat maps), keypoints, or keypoints+depth (with the landmark
    /// model's relative depth; needs a [stream] whose noise file has a depth part).
    #[arg(long, value_parser = ["rgb", "rgb+2d", "2d", "keypoints", "keypoints+depth"])]
    input: Option<String>,
    /// Input side (pixels).
    #[arg(long)]
    size: Option<usize>,
    /// Samples per step.
    #[arg(long)]
    batch: Option<usize>,
    /// All steps (pre-training included).
    #[arg(long)]
    steps: Option<u64>,
    /// Pre-training steps.
    #[arg(long)]
    pretrain_steps: Option<u64>,
    /// Learning rate.
    #[arg(long)]
    lr: Option<f64>,
    /// Seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Where to train: cpu, or cuda / wgpu / vulkan in builds with those features.
    #[arg(long, default_value = "cpu")]
    device: String,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

fn config(a: &TrainArgs) -> Result<TrainConfig> {
    let own = a.out.join("config.json");
    let mut c = match &a.config {
        // A resume goes on with the run's own configuration.
        None if a.resume && own.exists() => {
            let text = std::fs::read_to_string(&own).with_context(|| format!("{}: cannot read", own.display()))?;
            serde_json::from_str::<TrainConfig>(&text).map_err(|e| anyhow!("{}: not a run configuration: {e}", own.display()))?
        }
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            let mut c = toml::from_str::<TrainConfig>(&text).map_err(|e| anyhow!("{}: {}", p.display(), e.to_string().trim().replace('\n', " ")))?;
            // A noise file named by the configuration is read into it, relative to the file;
            // the readings and the starting weights are named relative to it, and recorded so.
            let near = |f: &str| p.parent().unwrap_or(std::path::Path::new(".")).join(f);
            if let Some(st) = c.stream.as_mut() {
                if let Some(f) = st.noise_file.clone() {
                    st.noise = wildhand_data::noise::KeypointNoise::read(&near(&f)).with_context(|| format!("{}: stream.noise_file", p.display()))?;
                }
                st.readings_file = st.readings_file.as_deref().map(|f| near(f).display().to_string());
            }
            c.init = c.init.as_deref().map(|f| near(f).display().to_string());
            c
        }
        None => TrainConfig::default(),
    };
    if let Some(d) = &a.depth {
        c.net.depth = match d.as_str() {
            "resnet18" => DepthName::Resnet18,
            "resnet34" => DepthName::Resnet34,
            "mlp" => DepthName::Mlp,
            _ => DepthName::Resnet50,
        };
    }
    if let Some(i) = &a.input {
        c.net.input = match i.as_str() {
            "rgb" => InputName::Rgb,
            "rgb+2d" => InputName::RgbAnd2d,
            "keypoints" => InputName::Keypoints,
            "keypoints+depth" => InputName::KeypointsDepth,
            _ => InputName::Only2d,
        };
    }
    macro_rules! set {
        ($flag:expr, $field:expr) => {
            if let Some(v) = $flag {
                $field = v;
            }
        };
    }
    set!(a.size, c.net.size);
    set!(a.batch, c.optim.batch);
    set!(a.steps, c.optim.steps);
    set!(a.pretrain_steps, c.optim.pretrain_steps);
    set!(a.lr, c.optim.lr);
    set!(a.seed, c.optim.seed);
    if a.steps.is_some() && a.pretrain_steps.is_none() {
        c.optim.pretrain_steps = c.optim.pretrain_steps.min(c.optim.steps);
    }
    let from = match &a.config {
        Some(p) => format!("{} with the flags given", p.display()),
        None if a.resume && own.exists() => format!("{} with the flags given", own.display()),
        None => "the flags given".into(),
    };
    c.validate().map_err(|e| anyhow!("{from}: {e}"))?;
    Ok(c)
}

/// `wildhand train`.
pub fn run(a: TrainArgs) -> Result<()> {
    let cfg = config(&a)?;
    let model = a.model.load()?;
    let set = match (&cfg.stream, a.data.is_empty()) {
        (Some(opt), true) => {
            let readings = match &opt.readings_file {
                Some(f) => wildhand_data::stream::Reading::read_all(std::path::Path::new(f)).context("stream.readings_file")?,
                None => vec![],
            };
            Source::Stream { model: Box::new(wildhand_model::HandModel::new(model.clone())?), options: Box::new(opt.clone()), readings }
        }
        (Some(_), false) => bail!("the configuration streams keypoints ([stream]); give no --data"),
        (None, true) => {
            bail!("give --data DIR (a labels.jsonl folder), or a --config with a [stream] table")
        }
        (None, false) => Source::Folders(TrainSet::open(&a.data).map_err(|e| anyhow!(e))?),
    };
    let n = set.describe();
    if a.resume && !a.out.join("checkpoint.bin").exists() {
        bail!("{}: no checkpoint.bin to resume from", a.out.display());
    }
    if !a.resume && !a.force && a.out.join("checkpoint.bin").exists() {
        bail!("{}: already holds a run (checkpoint.bin); give --resume to go on, or --force to start afresh", a.out.display());
    }
    wildhand_net::run::Limits { max_steps: a.max_steps, max_minutes: a.max_minutes }.validate().map_err(crate::args::flagged)?;
    let device = wildhand_net::device::by_name(&a.device).map_err(|e| anyhow!(e))?.autodiff();
    let bar = if a.report.quiet || a.report.json { ProgressBar::hidden() } else { ProgressBar::new(cfg.optim.steps) };
    bar.set_style(ProgressStyle::with_template("train {bar:30} {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}").unwrap_or_else(|_| ProgressStyle::default_bar()));
    let mut smooth = f32::NAN;
    let mut on_step = |l: &wildhand_net::run::LogLine| {
        if bar.position() == 0 {
            bar.set_position(l.step);
            bar.reset_eta();
        }
        smooth = if smooth.is_nan() { l.losses.total } else { 0.95 * smooth + 0.05 * l.losses.total };
        bar.set_message(format!("{} loss {smooth:.3} (2D {:.2} px)", l.stage, l.losses.l2d));
        bar.set_position(l.step + 1);
    };
    let limits = Limits { max_steps: a.max_steps, max_minutes: a.max_minutes };
    let s = train(&model, set, &cfg, &a.out, a.resume, limits, &device, &mut on_step).map_err(|e| anyhow!(e))?;
    bar.finish_and_clear();
    if a.report.json {
        println!("{}", serde_json::to_string(&s)?);
    } else if !a.report.quiet {
        println!(
            "train: steps {}..{} of {} on {n} in {:.1} min ({:.2} s/step), loss {:.3} -> {:.3}, stopped: {}; run in {}",
            s.start_step,
            s.steps,
            s.planned_steps,
            s.seconds / 60.0,
            s.seconds / (s.steps - s.start_step).max(1) as f64,
            s.first_loss,
            s.last_loss,
            s.stopped,
            a.out.display()
        );
    }
    Ok(())
}

/// `wildhand bench net`.
#[derive(Args)]
pub struct BenchNetArgs {
    /// ResNet depth.
    #[arg(long, value_parser = ["resnet18", "resnet34", "resnet50"], default_value = "resnet50")]
    depth: String,
    /// Train-step batch.
    #[arg(long, default_value_t = 8)]
    batch: usize,
    /// Train-step input side.
    #[arg(long, default_value_t = 224)]
    size: usize,
    /// Inference batch.
    #[arg(long, default_value_t = 1)]
    infer_batch: usize,
    /// Inference input side.
    #[arg(long, default_value_t = wildhand_model::camera::CROP_SIDE as usize)]
    infer_size: usize,
    /// Unmeasured repetitions first.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Measured repetitions (inference runs twice as many).
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// cpu, or cuda / wgpu / vulkan in builds with those features.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `wildhand bench net`: the encoder's train step and inference times on this machine.
pub fn bench_net(a: BenchNetArgs) -> Result<()> {
    let mut net = wildhand_net::config::NetConfig {
        depth: match a.depth.as_str() {
            "resnet18" => DepthName::Resnet18,
            "resnet34" => DepthName::Resnet34,
            _ => DepthName::Resnet50,
        },
        size: a.size,
        ..Default::default()
    };
    let device = wildhand_net::device::by_name(&a.device).map_err(|e| anyhow!(e))?;
    let train = wildhand_net::bench::encoder_train_step(&net.encoder(), a.batch, a.warmup, a.reps, &device.clone().autodiff());
    net.size = a.infer_size;
    let infer = wildhand_net::bench::encoder_inference(&net.encoder(), a.infer_batch, a.warmup, 2 * a.reps, &device);
    if a.json {
        let record = BenchNetRecord { depth: &a.depth, device: &a.device, framework: "burn 0.22.1", inference: &infer, threads: rayon::current_num_threads(), train: &train };
        println!("{}", crate::args::json_of(&record)?);
    } else {
        println!(
            "bench net: {} train step, batch {} at {} px: {:.3} s (median of {}); inference, batch {} at {} px: {:.3} s ({} threads)",
            a.depth,
            a.batch,
            a.size,
            train.median,
            train.seconds.len(),
            a.infer_batch,
            a.infer_size,
            infer.median,
            rayon::current_num_threads()
        );
    }
    Ok(())
}

/// `wildhand bench net --json`. Fields in the order printed.
#[derive(Serialize)]
struct BenchNetRecord<'a> {
    /// The ResNet depth.
    depth: &'a str,
    /// The device it ran on.
    device: &'a str,
    /// The framework and its version.
    framework: &'static str,
    /// The inference times.
    inference: &'a wildhand_net::bench::Timing,
    /// The CPU threads.
    threads: usize,
    /// The train step's times.
    train: &'a wildhand_net::bench::Timing,
}
