//! `wildhand fit2d` and `wildhand bench fit2d`.

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_fit::settings::{Objective, Settings};
use wildhand_fit::synthetic::{CaseOptions, draw, score};
use wildhand_fit::{FitOptions, Fitter, Observation};
use wildhand_io::write_atomic;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::Mesh;
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, PoseConfig, PoseSpace};

use crate::args::{ModelArgs, PoseSpaceArg};
use crate::batch::{Input, is_batch, read_inputs};
use wildhand_net::predict::Predictor;
use wildhand_pipeline::solve::Init;

/// How `fit2d` starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InitArg {
    /// From the 2D network's prediction and its depth-mirrored reading; the search runs
    /// too only when that fit explains the keypoints poorly (see --fallback-rms).
    Net,
    /// From rotations spread over SO(3) (--hypotheses).
    Search,
}

/// Settings of the fit shared by `fit2d` and `bench fit2d`.
#[derive(Args, Clone, Debug)]
pub struct FitArgs {
    /// Where the fit starts: net (the default with the built-in right hand or --checkpoint)
    /// or search (the default with --model, whose pose space the shipped network does not
    /// know, and with --side left).
    #[arg(long, value_enum)]
    init: Option<InitArg>,
    /// With --init net: the 2D-input network run to start from (default: the shipped one).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// With --init net: run the search too when the fit's RMS keypoint residual exceeds this
    /// many tight keypoint boxes.
    #[arg(long, default_value_t = wildhand_pipeline::solve::FALLBACK_RMS)]
    fallback_rms: f64,
    /// With --init net: how much lower (a share of the cost) the depth-mirrored reading's
    /// cost must be after a short probe to replace the network's own reading.
    #[arg(long, default_value_t = wildhand_pipeline::solve::FLIP_MARGIN)]
    flip_margin: f64,
    /// Rotation hypotheses spread over SO(3) (1 = start from the identity only).
    #[arg(long, default_value_t = wildhand_fit::settings::Settings::default().hypotheses)]
    hypotheses: usize,
    /// How the pose is fitted: PCA coefficients or 45 axis-angle values.
    #[arg(long, value_enum, default_value = "pca")]
    pose_space: PoseSpaceArg,
    /// PCA components fitted (1 to 45; default 45 for the plausible objective, searched in
    /// the first 10 and then refined in all, and 10 for the paper's).
    #[arg(long)]
    ncomps: Option<usize>,
    #[command(flatten)]
    objective: ObjectiveArgs,
}

/// Which objective the fit minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ObjectiveArg {
    /// The paper's: squared pixel residuals, 1e4 |beta|^2 + |theta|^2, nothing else.
    Paper,
    /// Residuals in percent of the hand's keypoint box with a Geman-McClure loss, a
    /// Mahalanobis shape prior, anatomical joint ranges, self-penetration and phalanx
    /// proportions (`wildhand model anatomy` prints the ranges).
    Plausible,
}

/// The objective and its weights (each defaults to the chosen objective's own value).
#[derive(Args, Clone, Debug)]
pub struct ObjectiveArgs {
    /// The objective.
    #[arg(long, value_enum, default_value = "plausible")]
    objective: ObjectiveArg,
    /// Weight of |beta|^2 (paper: 1e4).
    #[arg(long)]
    shape_weight: Option<f64>,
    /// Weight of |theta|^2 (paper: 1).
    #[arg(long)]
    pose_weight: Option<f64>,
    /// Geman-McClure scale of the 2D term, percent of the keypoint box (0: squared).
    #[arg(long)]
    robust: Option<f64>,
    /// Weight of a joint angle's excess beyond its range, per degree^2.
    #[arg(long)]
    limit_weight: Option<f64>,
    /// Weight of the capsules' overlap, per mm^2.
    #[arg(long)]
    penetration_weight: Option<f64>,
    /// Weight of a phalanx ratio's excess beyond 15% of the template's, per percent^2.
    #[arg(long)]
    proportion_weight: Option<f64>,
    /// PCA pose: the prior standard deviations a coefficient reaches freely (0: no bound).
    #[arg(long)]
    pose_bound: Option<f64>,
    /// PCA pose: the weight of a coefficient's squared excess beyond --pose-bound.
    #[arg(long)]
    pose_bound_weight: Option<f64>,
    /// The fit stops when a full Gauss-Newton step lowers the objective by less than this
    /// fraction (smaller: closer convergence, more iterations).
    #[arg(long, default_value_t = wildhand_fit::RELATIVE_TOL)]
    tolerance: f64,
}

impl ObjectiveArgs {
    /// The settings these flags give, with `hypotheses` rotation hypotheses.
    pub fn settings(&self, hypotheses: usize) -> Settings {
        Settings {
            objective: match self.objective {
                ObjectiveArg::Paper => Objective::Paper,
                ObjectiveArg::Plausible => Objective::Plausible,
            },
            hypotheses,
            shape_weight: self.shape_weight,
            pose_weight: self.pose_weight,
            robust: self.robust,
            limit_weight: self.limit_weight,
            penetration_weight: self.penetration_weight,
            proportion_weight: self.proportion_weight,
            pose_bound: self.pose_bound,
            pose_bound_weight: self.pose_bound_weight,
            tolerance: Some(self.tolerance),
            ..Default::default()
        }
    }
}

impl FitArgs {
    /// The checked fit options (the library's [`Settings`] of these flags).
    fn options(&self) -> Result<FitOptions> {
        let s = Settings { axis_angle: self.pose_space == PoseSpaceArg::AxisAngle, ncomps: self.ncomps, ..self.objective.settings(self.hypotheses) };
        s.options().map_err(crate::args::flagged)
    }
}

/// `wildhand fit2d`.
#[derive(Args)]
pub struct Fit2dArgs {
    /// Keypoints: a CMU hand_labels or OpenPose JSON file, a folder of them, or a
    /// labels.jsonl (as `wildhand synth` writes).
    #[arg(long, required_unless_present = "image", conflicts_with = "image")]
    keypoints: Option<PathBuf>,
    /// A photo instead: the hand detector finds its keypoints first.
    #[arg(long)]
    image: Option<PathBuf>,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    /// The fit's JSON (one input), or a folder (a folder or labels.jsonl in).
    #[arg(long)]
    out: PathBuf,
    /// Also write the mesh: a file (.obj, .ply, .glb) for one input; for several, a format
    /// (obj, ply or glb) written beside each fit.
    #[arg(long)]
    mesh: Option<String>,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    fit: FitArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// A fit as the record of the hand in the input's frame (a left hand is fitted mirrored
/// and mapped back by [`ToImage::as_right`]), its mesh, and its warnings.
fn fit_record(solved: wildhand_pipeline::solve::Solved, is_left: bool, axis_angle: bool, faces: &[[u32; 3]], seconds: f64) -> Result<(serde_json::Value, Mesh, Vec<String>)> {
    let mut rec = solved.record(is_left, axis_angle);
    rec.seconds = Some(seconds);
    rec.check_finite().map_err(|e| anyhow::anyhow!(e))?;
    let mesh = rec.mesh(faces);
    Ok((serde_json::to_value(&rec)?, mesh, rec.warnings()))
}

/// `wildhand fit2d --json` on one keypoint file. Fields in the order printed.
#[derive(Serialize)]
struct FitSummary<'a> {
    /// The fit's objective (null when the record has none).
    objective: Option<f64>,
    /// The fit file written.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// `wildhand fit2d --json` on many keypoint files. Fields in the order printed.
#[derive(Serialize)]
struct BatchSummary<'a> {
    /// How many inputs could not be fitted.
    failed: usize,
    /// How many were fitted.
    fitted: usize,
    /// Their mean objective.
    mean_objective: f64,
    /// The fits' folder.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// One line of `wildhand bench fit2d --cases-out`: a synthetic case's keypoints and truth.
/// Fields in the order written.
#[derive(Serialize)]
struct CaseLine<'a> {
    /// The true shape coefficients.
    betas: &'a [f64],
    /// The observed (noisy) keypoints, pixels.
    joints2d: &'a [[f64; 2]],
    /// The true pose coefficients.
    pose: &'a [f64],
    /// The true camera's axis-angle rotation.
    rot: [f64; 3],
    /// The true camera's scale (pixels per metre).
    s: f64,
    /// The true camera's image translation (pixels).
    t: [f64; 2],
    /// The true keypoints, pixels.
    truth2d: &'a [[f64; 2]],
    /// The true joints in 3D, metres.
    truth3d: &'a [[f64; 3]],
    /// The observed keypoints' confidences (0 where dropped).
    visible: &'a [f64],
}

/// The hand model a fit runs on, with the network that starts it.
pub enum Decoder {
    /// The shipped network, which decodes into this very model: its copy is the fit's too.
    Shared(Predictor),
    /// A model of the fit's own, and the network (a checkpoint's, decoding into its own
    /// model) or none.
    Own(Box<HandModel<f64>>, Option<Predictor>),
}

impl Decoder {
    /// The model the fit runs on.
    pub fn model(&self) -> &HandModel<f64> {
        match self {
            Decoder::Shared(p) => p.model(),
            Decoder::Own(m, _) => m,
        }
    }

    /// The network, if the fit starts from one.
    pub fn net(&self) -> Option<&Predictor> {
        match self {
            Decoder::Shared(p) => Some(p),
            Decoder::Own(_, p) => p.as_ref(),
        }
    }
}

impl FitArgs {
    /// The starting strategy, and the hand model `model` (built from the `--model` choice)
    /// with the network that starts the fit.
    pub fn init(&self, args: &ModelArgs, model: HandModel<f64>) -> Result<(Init, Decoder)> {
        let builtin_right = args.model.is_none() && model.data().side == wildhand_model::Side::Right;
        let init = self.init.unwrap_or(match Init::default_for(builtin_right, self.checkpoint.is_some()) {
            Init::Net => InitArg::Net,
            Init::Search => InitArg::Search,
        });
        wildhand_pipeline::solve::check_thresholds(self.fallback_rms, self.flip_margin).map_err(crate::args::flag_setting)?;
        Ok(match (init, &self.checkpoint) {
            (InitArg::Search, _) => (Init::Search, Decoder::Own(Box::new(model), None)),
            (InitArg::Net, Some(run)) => {
                let p = crate::args::open_run(run, args, "cpu")?;
                if !p.keypoints_only() {
                    bail!("--checkpoint: --init net needs a network that reads keypoints alone (input keypoints or 2d), not images");
                }
                (Init::Net, Decoder::Own(Box::new(model), Some(p)))
            }
            // The shipped network reads keypoints alone.
            (InitArg::Net, None) => (Init::Net, Decoder::Shared(Predictor::shipped_for(model).map_err(|e| anyhow::anyhow!(e))?)),
        })
    }
}

/// `wildhand fit2d`.
pub fn fit2d(a: Fit2dArgs) -> Result<()> {
    let start = Instant::now();
    let options = a.fit.options()?;
    if let (Some(m), false) = (&a.mesh, a.keypoints.as_ref().is_some_and(|k| is_batch(k))) {
        Mesh::check_format(Path::new(m))?;
    }
    // A photo's detection runs on its own thread while the hand model and the network load.
    // They load once the detector's models are open: until then the photo's decode and the
    // models' opening have the two cores, and the decode, which the detection waits on
    // longest, is not slowed by a third thread (the whole process 0.95-0.98x). A dropped
    // sender (the detection's thread ended early) lets them load at once.
    let ((init, decoder), found) = std::thread::scope(|s| -> Result<_> {
        let (opened, wait) = std::sync::mpsc::channel::<()>();
        let found = match (&a.keypoints, &a.image) {
            (None, Some(img)) => Some(s.spawn(move || {
                a.detector.keypoints_for(img, move || {
                    let _ = opened.send(());
                })
            })),
            _ => {
                drop(opened);
                None
            }
        };
        let _ = wait.recv();
        let model = HandModel::<f64>::new(a.model.load()?)?;
        let init = a.fit.init(&a.model, model)?;
        let found = found.map(|h| h.join().map_err(|_| anyhow::anyhow!("the detector's thread stopped"))?).transpose()?;
        Ok((init, found))
    })?;
    let (model, net) = (decoder.model(), decoder.net());
    let fitter = Fitter::new(model, options)?;
    let (inputs, source) = match (&a.keypoints, &a.image, found) {
        (Some(k), _, _) => (read_inputs(k)?, k.clone()),
        (None, Some(img), Some(k)) => (vec![Input { id: String::new(), keypoints: Ok(k) }], img.clone()),
        _ => bail!("give --keypoints or --image"),
    };
    let batch = a.keypoints.as_ref().is_some_and(|k| is_batch(k));
    // Right-hand observations, and the network's predictions for them in one batch.
    let t_net = Instant::now();
    let obs: Vec<Option<Observation>> = inputs.iter().map(|i| i.keypoints.as_ref().ok().map(Keypoints2d::as_right)).collect();
    let preds: Vec<Option<wildhand_net::predict::Prediction>> = match &net {
        Some(p) => {
            let ok: Vec<Observation> = obs.iter().flatten().cloned().collect();
            let mut it = wildhand_pipeline::solve::predict(p, &ok).into_iter();
            obs.iter().map(|o| o.as_ref().and_then(|_| it.next()).and_then(|r| r.ok())).collect()
        }
        None => vec![None; obs.len()],
    };
    let net_share = t_net.elapsed().as_secs_f64() / inputs.len().max(1) as f64;
    let (fallback, margin) = (a.fit.fallback_rms, a.fit.flip_margin);
    let run = |i: usize, k: &Keypoints2d| -> Result<(serde_json::Value, Mesh, Vec<String>)> {
        let t = Instant::now();
        let o = obs[i].as_ref().context("unreadable keypoints")?;
        let solved = wildhand_pipeline::solve::fit(&fitter, o, init, preds[i].clone(), fallback, margin)?;
        let axis_angle = matches!(fitter.options().pose.space, PoseSpace::AxisAngle);
        fit_record(solved, k.is_left, axis_angle, model.faces(), t.elapsed().as_secs_f64() + if init == Init::Net { net_share } else { 0.0 })
    };
    if !batch {
        let k = inputs[0].keypoints.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
        let (v, mesh, warnings) = run(0, k).with_context(|| format!("{}", source.display()))?;
        for w in warnings {
            eprintln!("warning: {}: {w}", source.display());
        }
        write_atomic(&a.out, (serde_json::to_string(&v)? + "\n").as_bytes())?;
        if let Some(m) = &a.mesh {
            mesh.write(Path::new(m))?;
        }
        if a.report.json {
            println!("{}", crate::args::json_of(&FitSummary { objective: v["objective"].as_f64(), out: &a.out, seconds: start.elapsed().as_secs_f64() })?);
        } else if !a.report.quiet {
            println!("fit2d: objective {:.3}, {} iterations, {:.3} s; wrote {}", v["objective"].as_f64().unwrap_or(f64::NAN), v["iterations"], start.elapsed().as_secs_f64(), a.out.display());
        }
        return Ok(());
    }
    let ext = match a.mesh.as_deref() {
        None => None,
        Some(e @ ("obj" | "ply" | "glb")) => Some(e.to_string()),
        Some(e) => bail!("--mesh for a batch is a format (obj, ply or glb), not {e:?}"),
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    // A batch's warnings are counted, not listed: each record keeps its own.
    let warned = std::sync::atomic::AtomicUsize::new(0);
    let (results, failed) = crate::batch::run(
        "fit2d",
        &inputs,
        a.report.quiet || a.report.json,
        |_, inp| inp.id.clone(),
        |i, inp| {
            let k = inp.keypoints.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
            let (v, mesh, warnings) = run(i, k)?;
            if !warnings.is_empty() {
                warned.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            write_atomic(&a.out.join(format!("{}.json", inp.id)), (serde_json::to_string(&v)? + "\n").as_bytes())?;
            if let Some(e) = &ext {
                mesh.write(&a.out.join(format!("{}.{e}", inp.id)))?;
            }
            Ok(v["objective"].as_f64().unwrap_or(f64::NAN))
        },
    )?;
    let ok: Vec<f64> = results.into_iter().flatten().collect();
    let warned = warned.into_inner();
    if warned > 0 {
        eprintln!("warning: fit2d: {warned} of {} fits carry warnings (each record's plausibility.warnings)", ok.len());
    }
    let mean = ok.iter().sum::<f64>() / ok.len().max(1) as f64;
    let secs = start.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", crate::args::json_of(&BatchSummary { failed, fitted: ok.len(), mean_objective: mean, out: &a.out, seconds: secs })?);
    } else if !a.report.quiet {
        println!("fit2d: fitted {} of {} in {secs:.1} s ({:.1}/s), mean objective {mean:.2}; fits in {}", ok.len(), inputs.len(), inputs.len() as f64 / secs, a.out.display());
    }
    if failed > 0 {
        bail!("{failed} of {} inputs could not be fitted (listed above)", inputs.len());
    }
    Ok(())
}

/// `wildhand bench fit2d`.
#[derive(Args)]
pub struct BenchFit2dArgs {
    /// Synthetic cases per setting.
    #[arg(long, default_value_t = 500)]
    cases: usize,
    /// Hypothesis counts to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,8,16,32,64")]
    hypotheses: Vec<usize>,
    /// Pixel noise (standard deviation).
    #[arg(long, default_value_t = 2.0)]
    noise: f64,
    /// Fraction of keypoints dropped.
    #[arg(long, default_value_t = 0.1)]
    drop: f64,
    /// Random seed of the cases.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write the cases' keypoints and truth here (JSONL), for outside comparisons.
    #[arg(long)]
    cases_out: Option<PathBuf>,
    /// Corrupt the keypoints with this detector noise model (for example
    /// configs/detector_noise.json) instead of --noise and --drop.
    #[arg(long)]
    noise_model: Option<PathBuf>,
    /// Which poses: paper (theta ~ U[-2,2]^10, as the paper pre-trains) or plausible (those
    /// of them within every joint range and free of self-penetration, as real hands are).
    #[arg(long, value_enum, default_value = "paper")]
    poses: PosesArg,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    objective: ObjectiveArgs,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

/// Which synthetic poses `bench fit2d` draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PosesArg {
    /// The paper's uniform PCA coefficients.
    Paper,
    /// Those of them that a real hand can take.
    Plausible,
}

/// `wildhand bench fit2d`: accuracy and speed of the fit on synthetic keypoints.
pub fn bench_fit2d(a: BenchFit2dArgs) -> Result<()> {
    let model = HandModel::<f64>::new(a.model.load()?)?;
    let cfg = PoseConfig::default();
    let opt = CaseOptions { noise_px: a.noise, drop: a.drop, ..Default::default() };
    a.objective.settings(1).check()?;
    let mut rng = SplitMix64::new(a.seed);
    let noise = a.noise_model.as_deref().map(wildhand_data::noise::KeypointNoise::read).transpose()?;
    let anatomy = wildhand_model::anatomy::Anatomy::new(&model)?;
    let plausible = (a.poses == PosesArg::Plausible).then_some(&anatomy);
    let cases = draw(&model, &cfg, &opt, a.cases, plausible, &mut rng, |c, rng| {
        if let Some(n) = &noise {
            let truth: [[f64; 2]; 21] = std::array::from_fn(|i| c.truth2d[i]);
            (c.observation.points, c.observation.confidence) = n.apply(&truth, rng);
        }
    });
    if let Some(p) = &a.cases_out {
        let mut s = String::new();
        for c in &cases {
            let line = CaseLine {
                betas: &c.betas,
                joints2d: &c.observation.points,
                pose: &c.pose,
                rot: c.camera.rot,
                s: c.camera.s,
                t: c.camera.t,
                truth2d: &c.truth2d,
                truth3d: &c.truth3d,
                visible: &c.observation.confidence,
            };
            s.push_str(&crate::args::json_of(&line)?.to_string());
            s.push('\n');
        }
        write_atomic(p, s.as_bytes())?;
    }
    if !a.json {
        let noise = match &a.noise_model {
            Some(p) => format!("detector noise from {}", p.display()),
            None => format!("noise {} px, {:.0}% of keypoints dropped", a.noise, a.drop * 100.0),
        };
        let poses = if a.poses == PosesArg::Plausible { " (only plausible hands)" } else { "" };
        println!("{} synthetic cases: 320 px crops, {noise}, theta ~ U[-2,2]^10{poses}, beta ~ U[-0.03,0.03]^10, R uniform", a.cases);
        println!("{:>5} {:>10} {:>10} {:>10} {:>9} {:>12} {:>12} {:>10} {:>8}", "hyps", "2D px", "3D mm", "basin %", "obj<=true", "fits/s 1 core", "fits/s all", "beyond %", "pen mm");
    }
    for &h in &a.hypotheses {
        let fitter = Fitter::new(&model, a.objective.settings(h).options().map_err(crate::args::flagged)?)?;
        let row = score(&fitter, &cases, h);
        if a.json {
            println!("{}", crate::args::json_of(&row)?);
        } else {
            println!(
                "{h:>5} {:>10.2} {:>10.2} {:>10.1} {:>9.1} {:>12.1} {:>12.1} {:>10.1} {:>8.2}",
                row.mean_2d_px,
                row.mean_3d_mm,
                100.0 * row.right_basin,
                100.0 * row.objective_at_most_truth,
                row.fits_per_s_one_core,
                row.fits_per_s_all_cores,
                100.0 * row.beyond_range_share,
                row.mean_penetration_mm
            );
        }
    }
    Ok(())
}
