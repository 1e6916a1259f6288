//! `wildhand net export`, `wildhand net plot` and `wildhand bench net2d`: the 2D network's
//! weights file, its training runs' loss curves, and its accuracy and speed.

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use wildhand_io::write_atomic;

use crate::args::{ModelArgs, NoiseArgs};
use wildhand_pipeline::net2d::{self, HeldOutScore, PhotoRow};

/// `wildhand net ...`.
#[derive(Subcommand)]
pub enum NetCommand {
    /// Write a run's weights (no optimiser state) as a weights file, and print its SHA-256.
    Export(ExportArgs),
    /// Draw a run's loss curves (log.jsonl) as PNG and SVG.
    Plot(PlotArgs),
    /// Train the side network (palm or back, from the pixels) on photo-like renders
    /// (`wildhand synth --photo-like` folders), and write its weights file.
    TrainSide(TrainSideArgs),
}

/// `wildhand net train-side`.
#[derive(Args)]
pub struct TrainSideArgs {
    /// A training folder (images/ and labels.jsonl); repeat for more.
    #[arg(long, required = true)]
    data: Vec<PathBuf>,
    /// A held-out folder to score the network on.
    #[arg(long)]
    val: Option<PathBuf>,
    /// The weights file to write.
    #[arg(long)]
    out: PathBuf,
    /// Optimisation steps.
    #[arg(long, default_value_t = 6000)]
    steps: usize,
    /// Crops per step.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Adam's learning rate at the start.
    #[arg(long, default_value_t = 2e-3)]
    lr: f64,
    /// Crops per training photo, each with its keypoints jittered anew.
    #[arg(long, default_value_t = 2)]
    crops: usize,
    /// The keypoint jitter, as a share of the keypoints' box side.
    #[arg(long, default_value_t = 0.03)]
    jitter: f64,
    /// The seed of the weights, the jitter and the batches.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// No progress lines.
    #[arg(long)]
    quiet: bool,
    /// Print the weights file's record as JSON.
    #[arg(long)]
    json: bool,
}

/// `wildhand net train-side`: crops from the folders, the training run, the weights file.
pub fn train_side(a: TrainSideArgs) -> Result<()> {
    use wildhand_net::side;
    if a.crops == 0 || a.crops > 16 || !(0.0..=0.5).contains(&a.jitter) {
        bail!("--crops must be 1 to 16 and --jitter 0 to 0.5, not {} and {}", a.crops, a.jitter);
    }
    if a.steps == 0 || !(1..=4096).contains(&a.batch) || !(a.lr.is_finite() && a.lr > 0.0 && a.lr <= 1.0) {
        bail!("--steps must be at least 1, --batch 1 to 4096 and --lr above 0 and at most 1, not {}, {} and {}", a.steps, a.batch, a.lr);
    }
    let t0 = Instant::now();
    let (mut train, mut photos) = (vec![], 0);
    for (k, d) in a.data.iter().enumerate() {
        let (e, n) = side::folder_examples(d, a.crops, a.jitter, a.seed.wrapping_add(k as u64))?;
        train.extend(e);
        photos += n;
    }
    let val = match &a.val {
        Some(v) => side::folder_examples(v, 1, 0.0, 0)?.0,
        None => vec![],
    };
    if !a.quiet {
        eprintln!("net train-side: {} crops from {photos} photos, {} held out ({:.0} s)", train.len(), val.len(), t0.elapsed().as_secs_f64());
    }
    let settings =
        side::SideTraining { steps: a.steps, batch: a.batch, lr: a.lr, seed: a.seed, crops_per_photo: a.crops, jitter: a.jitter, photos, train_accuracy: 0.0, val_accuracy: None, val_crops: 0 };
    let quiet = a.quiet;
    let (net, file) = side::train(&side::SideConfig::default(), settings, &train, &val, &|step, loss| {
        if !quiet {
            eprintln!("step {step:>6}  loss {loss:.4}  ({:.0} s)", t0.elapsed().as_secs_f64());
        }
    })?;
    let bytes = side::weights_bytes(&net)?;
    write_atomic(&a.out, &bytes)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&file)?);
    } else {
        let val = file.training.val_accuracy.map(|v| format!(", {:.1}% of {} held out", 100.0 * v, file.training.val_crops)).unwrap_or_default();
        println!(
            "net train-side: {} steps in {:.0} s; {:.1}% of the training crops read right{val}; wrote {} (SHA-256 {})",
            a.steps,
            t0.elapsed().as_secs_f64(),
            100.0 * file.training.train_accuracy,
            a.out.display(),
            wildhand_net::weights::sha256_hex(&bytes)
        );
    }
    Ok(())
}

/// `wildhand net plot`.
#[derive(Args)]
pub struct PlotArgs {
    /// The run folder.
    #[arg(long)]
    run: PathBuf,
    /// The plot's path without extension (writes .png and .svg).
    #[arg(long)]
    out: PathBuf,
    /// Steps in the moving average (0: a 200th of the run).
    #[arg(long, default_value_t = 0)]
    window: usize,
}

/// `wildhand net plot`: the weighted loss terms of every step, smoothed, on a log scale.
pub fn plot(a: PlotArgs) -> Result<()> {
    let log = a.run.join("log.jsonl");
    let text = std::fs::read_to_string(&log).with_context(|| format!("{}: cannot read", log.display()))?;
    let cfg_path = a.run.join("config.json");
    let cfg: wildhand_net::config::TrainConfig = serde_json::from_str(&std::fs::read_to_string(&cfg_path).with_context(|| format!("{}: cannot read", cfg_path.display()))?)
        .with_context(|| format!("{}: not a run configuration", cfg_path.display()))?;
    let (mut x, mut terms) = (vec![], vec![vec![]; 4]);
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v: serde_json::Value = serde_json::from_str(line).with_context(|| format!("{}: line {}: not valid JSON", log.display(), n + 1))?;
        let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        x.push(f("step"));
        let l = &cfg.loss;
        for (t, val) in terms.iter_mut().zip([f("total"), l.wparams as f64 * f("lparams"), l.w3d as f64 * f("l3d"), l.w2d as f64 * f("l2d")]) {
            t.push(val);
        }
    }
    if x.is_empty() {
        bail!("{}: no steps logged", log.display());
    }
    let w = if a.window > 0 { a.window } else { (x.len() / 200).max(1) };
    let smooth = |v: &[f64]| -> Vec<f64> {
        let mut out = Vec::with_capacity(v.len());
        let mut acc = 0.0;
        for i in 0..v.len() {
            acc += v[i];
            if i >= w {
                acc -= v[i - w];
            }
            out.push((acc / (i + 1).min(w) as f64).max(1e-12).log10());
        }
        out
    };
    let ys: Vec<Vec<f64>> = terms.iter().map(|t| smooth(t)).collect();
    let (lo, hi) = ys.iter().flatten().filter(|v| v.is_finite()).fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let names = ["total", "wparams Lparams", "w3d L3D", "w2d L2D"];
    let series: Vec<wildhand_eval::plot::Series> = names.iter().zip(&ys).map(|(n, y)| wildhand_eval::plot::Series { name: n, x: &x, y }).collect();
    let title = format!("training loss ({} steps, moving average of {w})", x.len());
    let note = wildhand_eval::plot::line_plot(&a.out, &title, "step", "log10 loss", (0.0, x[x.len() - 1].max(1.0)), (lo.floor(), hi.ceil()), &series).map_err(|e| anyhow!(e))?;
    if let Some(n) = note {
        eprintln!("note: {n}");
    }
    println!("net plot: {} steps; wrote {} and .svg", x.len(), a.out.with_extension("png").display());
    Ok(())
}

/// `wildhand net export`.
#[derive(Args)]
pub struct ExportArgs {
    /// The run folder.
    #[arg(long)]
    checkpoint: PathBuf,
    /// The weights file.
    #[arg(long)]
    out: PathBuf,
}

/// `wildhand net export`.
pub fn export(a: ExportArgs) -> Result<()> {
    let bytes = wildhand_net::weights::export(&a.checkpoint).map_err(|e| anyhow!(e))?;
    wildhand_net::weights::from_bytes(&bytes, &a.out.display().to_string(), None).map_err(|e| anyhow!(e))?;
    write_atomic(&a.out, &bytes)?;
    println!("net export: {} ({:.1} MB), sha256 {}", a.out.display(), bytes.len() as f64 / 1e6, wildhand_net::weights::sha256_hex(&bytes));
    Ok(())
}

/// `wildhand bench net2d`.
#[derive(Args)]
pub struct BenchNet2dArgs {
    /// A run folder (default: the shipped network).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Held-out hands.
    #[arg(long, default_value_t = 1000)]
    cases: usize,
    /// Their seed.
    #[arg(long, default_value_t = 1001)]
    seed: u64,
    #[command(flatten)]
    noise: NoiseArgs,
    #[command(flatten)]
    model: ModelArgs,
    /// Also annotated photos (image + keypoint JSON of the same name, e.g.
    /// ../shared/reference/wild): the detector's error against the annotation, and the
    /// network's reprojected keypoints' error, from the detector's keypoints.
    #[arg(long)]
    photos: Option<PathBuf>,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `wildhand bench net2d --json`. Fields in the order printed.
#[derive(Serialize)]
struct Net2dRow<'a> {
    #[serde(flatten)]
    held_out: &'a HeldOutScore,
    /// The detector noise's gain the hands were drawn with.
    noise_gain: f64,
    /// The annotated photos (empty without --photos).
    photos: &'a [PhotoRow],
}

/// `wildhand bench net2d`: the 2D network on held-out streamed hands: root-aligned 3D
/// error, PA-MPJPE, and the time per hand (one at a time, then in one batch).
pub fn bench_net2d(a: BenchNet2dArgs) -> Result<()> {
    let data = a.model.load()?;
    let model = wildhand_model::HandModel::<f64>::new(data.clone())?;
    let p = match &a.checkpoint {
        Some(run) => crate::args::open_run(run, &a.model, "cpu")?,
        None => wildhand_net::predict::Predictor::shipped(&data).map_err(|e| anyhow!(e))?,
    };
    if !p.keypoints_only() {
        bail!("this network reads images; bench net2d is for the keypoint-input networks");
    }
    let opt = a.noise.options()?;
    if p.reads_depth() && opt.noise.depth.is_none() {
        bail!("this network reads the landmark model's depth: give --noise a noise file with a 'depth' part (configs/detector_noise_depth.json)");
    }
    let score = net2d::held_out(&p, &model, &opt, a.cases, a.seed)?;
    let photos = match &a.photos {
        Some(d) => net2d::photo_rows(&p, &a.detector.open()?, d, a.detector.tiles)?,
        None => vec![],
    };
    if a.json {
        println!("{}", crate::args::json_of(&Net2dRow { held_out: &score, noise_gain: a.noise.noise_gain, photos: &photos })?);
    } else {
        for r in &photos {
            if r.found {
                println!(
                    "  {}: detector {:.1} px, network from its keypoints {:.1} px ({:.2}x)",
                    r.photo.display(),
                    r.detector_px.unwrap_or(f64::NAN),
                    r.network_px.unwrap_or(f64::NAN),
                    r.ratio.unwrap_or(f64::NAN)
                );
            } else {
                println!("  {}: the detector finds no hand", r.photo.display());
            }
        }
        println!(
            "bench net2d: {} held-out hands (seed {}, noise gain {}): 3D EPE {:.2} mm (root-aligned, 21 joints as eval counts them), PA-MPJPE {:.2} mm; {:.2} ms per hand alone, {:.3} ms per hand batched",
            score.cases, a.seed, a.noise.noise_gain, score.epe3d_mm, score.pa_mpjpe_mm, score.ms_per_hand_single, score.ms_per_hand_batched
        );
    }
    Ok(())
}
