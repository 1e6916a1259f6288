//! `wildhand data list`, `wildhand crop` and `wildhand eval`.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use wildhand_data::crop::{CropOptions, CropWindow};
use wildhand_data::{DatasetName, Root, Sample};
use wildhand_eval::plot::{Series, curve_csv, pck_plot};
use wildhand_eval::{Align, EvalOptions, Pair, evaluate, read_reference};
use wildhand_io::write_atomic;

use crate::args::{ModelArgs, OptionalSet, SetArgs};
use wildhand_data::labels::LabelLine;

/// `wildhand data ...`.
#[derive(Subcommand)]
pub enum DataCommand {
    /// Print a set's samples, one JSON object a line: {id, image, joints2d, joints3d, visible, is_left, root}.
    List(SetArgs),
}

fn root_name(r: Root) -> &'static str {
    match r {
        Root::Wrist => "wrist",
        Root::PalmCentre => "palm_centre",
        Root::None => "none",
    }
}

/// `wildhand data`.
pub fn data(c: DataCommand) -> Result<()> {
    match c {
        DataCommand::List(a) => {
            let (_, _, samples) = a.list()?;
            let mut out = String::new();
            for s in samples {
                out.push_str(
                    &serde_json::json!({"id": s.id, "image": s.image, "joints2d": s.joints2d, "joints3d": s.joints3d, "visible": s.visible, "is_left": s.is_left, "root": root_name(s.root)})
                        .to_string(),
                );
                out.push('\n');
            }
            print!("{out}");
            Ok(())
        }
    }
}

/// `wildhand crop`.
#[derive(Args)]
pub struct CropArgs {
    #[command(flatten)]
    set: SetArgs,
    /// Output folder (images/, labels.jsonl) that `train` and `fit2d` read.
    #[arg(long)]
    out: PathBuf,
    /// Box scale over the tight keypoint box (1.5 for the paper's STB experiment).
    #[arg(long, default_value_t = wildhand_data::crop::CROP_SCALE)]
    scale: f64,
    /// Output side, pixels.
    #[arg(long, default_value_t = 320)]
    size: u32,
    /// No progress bar or summary.
    #[arg(long)]
    quiet: bool,
}

/// `wildhand crop`.
pub fn crop(a: CropArgs) -> Result<()> {
    let (_, _, samples) = a.set.list()?;
    if a.scale.is_nan() || a.scale <= 0.0 || a.size < 8 {
        bail!("--scale must be positive and --size at least 8");
    }
    let opt = CropOptions { scale: a.scale, size: a.size, mirror_left: true };
    std::fs::create_dir_all(a.out.join("images")).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let (lines, failed) = crate::batch::run(
        "crop",
        &samples,
        a.quiet,
        |_, s| s.id.clone(),
        |i, s| {
            let w = CropWindow::around(s, &opt).context("fewer than two visible 2D keypoints")?;
            let img = wildhand_io::photo::load_rgb(&s.image)?;
            let name = format!("images/{i:06}.png");
            wildhand_io::photo::save_png(&w.apply(&img), &a.out.join(&name))?;
            let c = w.sample(s);
            Ok(LabelLine {
                image: name,
                source: Some(s.id.clone()),
                joints2d: c.joints2d,
                joints3d: c.joints3d,
                visible: Some(c.visible.iter().map(|&v| v as u8 as f64).collect()),
                intrinsics: c.intrinsics,
                mirrored: Some(w.mirrored),
                ..Default::default()
            })
        },
    )?;
    let kept: Vec<LabelLine> = lines.iter().flatten().cloned().collect();
    // The folder is a data set (labels.jsonl) only when every sample made it; otherwise the
    // good ones are kept aside, under a name no reader takes for a whole set.
    let labels = a.out.join(if failed == 0 { "labels.jsonl" } else { "labels.incomplete.jsonl" });
    wildhand_data::labels::write(&labels, &kept)?;
    if !a.quiet {
        println!("crop: {} of {} samples cropped to {} px into {}", lines.len() - failed, lines.len(), a.size, a.out.display());
    }
    if failed > 0 {
        bail!("{failed} samples could not be cropped (listed above); the {} others are listed in {}, not labels.jsonl", lines.len() - failed, labels.display());
    }
    Ok(())
}

/// 3D alignment choices.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AlignArg {
    /// Slot 0 (wrist, or STB's palm centre); the default except for fingertip-only sets.
    Root,
    /// The centroid of the visible keypoints (the default for fingertip-only sets).
    Centroid,
    /// None.
    None,
}

/// `wildhand eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// The data set (omit to draw only --reference curves).
    #[command(flatten)]
    set: OptionalSet,
    /// Predictions: one JSON object a line, {"id", "joints3d", "joints2d"} (either may be
    /// absent), FreiHAND's [xyz_list, verts_list] JSON, or a folder of <id>.json files (as
    /// `wildhand fit2d` writes for a labels.jsonl).
    #[arg(long, conflicts_with = "checkpoint")]
    predictions: Option<PathBuf>,
    /// Or a `wildhand train` run folder: predict first (as `wildhand predict --dataset`).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// With --checkpoint: score the mean-hand baseline instead of the network.
    #[arg(long, requires = "checkpoint")]
    mean_hand: bool,
    /// With --checkpoint: how images are cropped (default: whole for synth, else keypoints).
    #[arg(long, value_enum, requires = "checkpoint")]
    crop: Option<crate::args::CropArg>,
    #[command(flatten)]
    model: ModelArgs,
    /// The output folder: metrics.json, pck3d.csv, pck2d.csv, pck3d.svg/png.
    #[arg(long)]
    out: PathBuf,
    /// A folder of the paper's curves (`../shared/reference/pck/<set>`) to draw beside ours.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// 3D alignment.
    #[arg(long, value_enum)]
    align: Option<AlignArg>,
    /// AUC range (mm).
    #[arg(long, value_delimiter = ',', default_value = "20,50")]
    range: Vec<f64>,
    /// Largest 3D threshold (mm); 50 by default, 100 for Dexter+Object and EgoDexter.
    #[arg(long)]
    max_mm: Option<f64>,
    /// Print metrics.json.
    #[arg(long)]
    json: bool,
    /// Also write index.html: the metrics, the PCK curves and the worst cases, each in 3D on
    /// a click, in one self-contained page.
    #[arg(long)]
    html: bool,
    /// How many of the worst cases index.html shows.
    #[arg(long, default_value_t = 12, requires = "html")]
    worst: usize,
}

struct Pred {
    j3: Option<Vec<[f64; 3]>>,
    j2: Option<Vec<[f64; 2]>>,
}

/// One prediction object (`joints3d` and `joints2d` optional); `at` names it in errors.
fn parse_prediction(v: &serde_json::Value, at: &str) -> Result<Pred> {
    let j3 = v.get("joints3d").filter(|x| !x.is_null()).map(|x| serde_json::from_value::<Vec<[f64; 3]>>(x.clone())).transpose().with_context(|| format!("{at}: 'joints3d' is not 21 x [x, y, z]"))?;
    let j2 = v.get("joints2d").filter(|x| !x.is_null()).map(|x| serde_json::from_value::<Vec<[f64; 2]>>(x.clone())).transpose().with_context(|| format!("{at}: 'joints2d' is not 21 x [u, v]"))?;
    if j3.as_ref().is_some_and(|j| j.len() != 21) || j2.as_ref().is_some_and(|j| j.len() != 21) {
        bail!("{at}: keypoint lists must hold 21 points");
    }
    // Metres and pixels of a real hand: a kilometre or a million pixels is a broken file.
    if j3.iter().flatten().flatten().any(|x| !(x.is_finite() && x.abs() <= 1e3)) || j2.iter().flatten().flatten().any(|x| !(x.is_finite() && x.abs() <= 1e6)) {
        bail!("{at}: a keypoint is not finite, or beyond 1 km (3D) or a million pixels (2D)");
    }
    if j3.is_none() && j2.is_none() {
        bail!("{at}: neither 'joints3d' nor 'joints2d'");
    }
    Ok(Pred { j3, j2 })
}

fn read_predictions(path: &PathBuf, samples: &[Sample]) -> Result<HashMap<String, Pred>> {
    let mut out = HashMap::new();
    if path.is_dir() {
        // A folder of <id>.json (fit2d's batch output).
        for s in samples {
            let f = path.join(format!("{}.json", s.id));
            if let Ok(text) = std::fs::read_to_string(&f) {
                let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", f.display()))?;
                out.insert(s.id.clone(), parse_prediction(&v, &f.display().to_string())?);
            }
        }
        return Ok(out);
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    // FreiHAND style: [xyz_list, verts_list], in sample order.
    if text.trim_start().starts_with("[[") {
        let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", path.display()))?;
        let xyz: Vec<Vec<[f64; 3]>> = serde_json::from_value(v.get(0).cloned().unwrap_or_default()).with_context(|| format!("{}: the first list is not 21 x [x, y, z] per sample", path.display()))?;
        for (s, j) in samples.iter().zip(xyz) {
            out.insert(s.id.clone(), Pred { j3: Some(j), j2: None });
        }
        return Ok(out);
    }
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let at = format!("{}: line {}", path.display(), n + 1);
        let v: serde_json::Value = serde_json::from_str(line).with_context(|| format!("{at}: not valid JSON"))?;
        let id = v.get("id").and_then(|x| x.as_str().map(String::from).or_else(|| x.as_u64().map(|u| u.to_string()))).with_context(|| format!("{at}: no 'id'"))?;
        out.insert(id, parse_prediction(&v, &at)?);
    }
    Ok(out)
}

/// The official FreiHAND scores of a `pred.json` ([xyz_list, verts_list], in sample
/// order), or `None` when the file is not in that format (then only our own metrics run).
fn freihand_scores(path: &Path, set: &OptionalSet, samples: &[Sample]) -> Result<Option<wildhand_eval::freihand::Scores>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if !text.trim_start().starts_with("[[") {
        return Ok(None);
    }
    let pred: wildhand_eval::freihand::PredFile = serde_json::from_str(&text).with_context(|| format!("{}: not FreiHAND's [xyz_list, verts_list]", path.display()))?;
    let root = set.root.as_ref().context("--dataset needs --root")?;
    let verts = wildhand_data::readers::freihand_verts(root, set.split.parse()?)?;
    let n = samples.len().min(pred.0.len()).min(pred.1.len()).min(verts.len());
    if n == 0 {
        bail!("{}: no sample has both a prediction and a true mesh", path.display());
    }
    let mut rows = vec![];
    for i in 0..n {
        let xyz = samples[i].joints3d.as_deref().with_context(|| format!("sample {}: no 3D keypoints", samples[i].id))?;
        if pred.0[i].len() != 21 || pred.0[i].iter().flatten().any(|x| !x.is_finite()) || pred.1[i].iter().flatten().any(|x| !x.is_finite()) {
            bail!("{}: sample {i}: the prediction is not 21 finite keypoints and finite vertices", path.display());
        }
        rows.push((xyz, i));
    }
    if pred.0.len() != samples.len() || pred.1.len() != samples.len() {
        eprintln!("eval: {} has {} keypoint and {} mesh predictions for {} samples; scoring the first {n}", path.display(), pred.0.len(), pred.1.len(), samples.len());
    }
    let samples: Vec<wildhand_eval::freihand::Sample> =
        rows.iter().map(|(xyz, i)| wildhand_eval::freihand::Sample { xyz, verts: &verts[*i], xyz_pred: &pred.0[*i], verts_pred: &pred.1[*i] }).collect();
    Ok(Some(wildhand_eval::freihand::score(&samples)))
}

fn reference_curves(dir: &PathBuf) -> Result<Vec<(String, Vec<f64>, Vec<f64>)>> {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // The fingertip sets' files step 2 mm (51 values over 0-100 mm).
    let step = if name == "dexter+object" || name == "egodexter" { 2.0 } else { 1.0 };
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(dir).with_context(|| format!("{}: cannot list the folder", dir.display()))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    files.sort();
    let label = |f: &str| match f {
        "rgb" => "Boukhayma et al. RGB".to_string(),
        "rgb+2d" => "Boukhayma et al. RGB+2D".to_string(),
        "2d" => "Boukhayma et al. 2D".to_string(),
        "2dfit" => "Boukhayma et al. 2D fit".to_string(),
        other => other.to_string(),
    };
    files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(f).with_context(|| format!("{}: cannot read", f.display()))?;
            let (t, p) = read_reference(&text, step).map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?;
            Ok((label(&f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()), t, p))
        })
        .collect()
}

/// The `n` samples with the largest mean error (3D in mm where both sides have 3D, else
/// 2D in px), worst first, as the report shows them: the image where it reads, and the 3D
/// keypoints aligned as the metrics align them.
fn worst_cases(samples: &[Sample], preds: &std::collections::HashMap<String, Pred>, align: Align, n: usize) -> Vec<wildhand_report::Case> {
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let mut scored: Vec<(f64, &str, &Sample, &Pred)> = vec![];
    for s in samples {
        let Some(p) = preds.get(&s.id) else { continue };
        let e3 = match (&s.joints3d, &p.j3) {
            (Some(g), Some(q)) => mean(&wildhand_eval::errors3d(q, g, &s.visible, align)),
            _ => None,
        };
        let e2 = match (&s.joints2d, &p.j2) {
            (Some(g), Some(q)) => mean(&g.iter().zip(q).zip(&s.visible).filter(|(_, v)| **v).map(|((g, q), _)| ((g[0] - q[0]).powi(2) + (g[1] - q[1]).powi(2)).sqrt()).collect::<Vec<_>>()),
            _ => None,
        };
        match (e3, e2) {
            (Some(e), _) => scored.push((e, "mm", s, p)),
            (None, Some(e)) => scored.push((e, "px", s, p)),
            _ => {}
        }
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    scored
        .into_iter()
        .take(n)
        .map(|(error, unit, s, p)| {
            let (pred3d, gt3d) = match (&p.j3, &s.joints3d) {
                (Some(q), Some(g)) => {
                    let (q, g) = wildhand_eval::aligned(q, g, &s.visible, align);
                    (Some(q), Some(g))
                }
                (q, g) => (q.clone(), g.clone()),
            };
            wildhand_report::Case {
                id: s.id.clone(),
                error,
                unit: unit.into(),
                image: wildhand_io::photo::load_photo(&s.image).ok().map(|p| p.image),
                gt2d: s.joints2d.clone(),
                pred2d: p.j2.clone(),
                visible: s.visible.clone(),
                gt3d,
                pred3d,
            }
        })
        .collect()
}

/// A JSON list of `n`-point lists of [x, y, z], naming the file on any other shape.
fn point_lists(path: &Path) -> Result<Vec<Vec<[f64; 3]>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let v: Vec<Vec<[f64; 3]>> = serde_json::from_str(&text).with_context(|| format!("{}: not a list of [x, y, z] lists", path.display()))?;
    if v.iter().flatten().flatten().any(|x| !(x.is_finite() && x.abs() <= 1e3)) {
        bail!("{}: a coordinate is not finite, or beyond 1 km", path.display());
    }
    Ok(v)
}

/// `wildhand eval --dataset ho3d`: HO3D's official scores of a `pred.json` against the
/// root's `<split>_xyz.json` and `<split>_verts.json` (split `evaluation` unless given).
fn ho3d_eval(a: &EvalArgs) -> Result<()> {
    let root = a.set.root.as_ref().context("--dataset ho3d needs --root (the folder with evaluation_xyz.json and evaluation_verts.json)")?;
    let pred_path = a.predictions.as_ref().context("--dataset ho3d needs --predictions pred.json ([xyz_list, verts_list], HO3D's order, OpenGL's frame)")?;
    let split = if a.set.split == "test" { "evaluation" } else { a.set.split.as_str() };
    let (xyz, verts) = (point_lists(&root.join(format!("{split}_xyz.json")))?, point_lists(&root.join(format!("{split}_verts.json")))?);
    let text = std::fs::read_to_string(pred_path).with_context(|| format!("{}: cannot read", pred_path.display()))?;
    let pred: wildhand_eval::freihand::PredFile = serde_json::from_str(&text).with_context(|| format!("{}: not [xyz_list, verts_list]", pred_path.display()))?;
    // The official script's own checks: as many predictions of each kind as samples.
    if xyz.len() != verts.len() || pred.0.len() != xyz.len() || pred.1.len() != xyz.len() {
        bail!(
            "{}: {} keypoint and {} mesh predictions for {} samples ({} meshes in the truth); HO3D's evaluator needs one of each per sample",
            pred_path.display(),
            pred.0.len(),
            pred.1.len(),
            xyz.len(),
            verts.len()
        );
    }
    for (i, ((x, xp), (v, vp))) in xyz.iter().zip(&pred.0).zip(verts.iter().zip(&pred.1)).enumerate() {
        if x.len() != 21 || xp.len() != 21 || v.is_empty() || vp.is_empty() || xp.iter().chain(vp).flatten().any(|c| !c.is_finite()) {
            bail!("{}: sample {i}: 21 finite keypoints and a non-empty finite mesh are needed on both sides", pred_path.display());
        }
    }
    let samples: Vec<wildhand_eval::ho3d::Sample> = (0..xyz.len()).map(|i| wildhand_eval::ho3d::Sample { xyz: &xyz[i], verts: &verts[i], xyz_pred: &pred.0[i], verts_pred: &pred.1[i] }).collect();
    let scores = wildhand_eval::ho3d::score(&samples);
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    write_atomic(&a.out.join("scores.txt"), scores.scores_txt().as_bytes())?;
    wildhand_io::write_json(&a.out.join("ho3d.json"), &scores)?;
    if a.json {
        println!("{}", serde_json::json!({"ho3d": scores}));
    } else {
        println!(
            "eval: HO3D (official definitions), {} samples: PA-MPJPE {:.2} mm, PA-MPVPE {}, F@5 {:.3}, F@15 {:.3} (aligned); scale-translation aligned {:.2} cm; wrote scores.txt and ho3d.json in {}",
            scores.count,
            scores.pa_mpjpe_mm,
            scores.pa_mpvpe_mm.map_or("not scored (the mesh is not the truth's size)".to_string(), |v| format!("{v:.2} mm")),
            scores.f_al_score_5,
            scores.f_al_score_15,
            scores.xyz_scale_trans_al_mean3d,
            a.out.display()
        );
    }
    Ok(())
}

/// `wildhand eval`.
pub fn eval(a: EvalArgs) -> Result<()> {
    // Every argument and input checked before the output folder exists.
    if a.range.len() != 2 || !a.range.iter().all(|x| x.is_finite()) || a.range[0] >= a.range[1] {
        bail!("--range takes two increasing numbers, e.g. 20,50");
    }
    if let Some(m) = a.max_mm {
        crate::checks::within("--max-mm", m, 1.0, 10_000.0)?;
    }
    if a.worst > 1000 {
        bail!("--worst must be at most 1000, not {}", a.worst);
    }
    if a.set.dataset.as_deref() == Some("ho3d") {
        return ho3d_eval(&a);
    }
    let listed = a.set.list()?;
    let refs = match &a.reference {
        Some(d) => reference_curves(d)?,
        None => vec![],
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let mut series_owned: Vec<(String, Vec<f64>, Vec<f64>)> = vec![];
    let mut metrics_json = serde_json::Value::Null;
    let mut cases = vec![];
    let (mut title, mut max_mm) = ("PCK".to_string(), a.max_mm.unwrap_or(50.0));
    if let Some((name, _, samples)) = listed {
        let ds = a.set.dataset.clone().unwrap_or_default();
        let ds = &ds;
        let tips_only = matches!(name, DatasetName::DexterObject | DatasetName::EgoDexter);
        max_mm = a.max_mm.unwrap_or(if tips_only { 100.0 } else { 50.0 });
        let align = match a.align.unwrap_or(if tips_only { AlignArg::Centroid } else { AlignArg::Root }) {
            AlignArg::Root => Align::Root,
            AlignArg::Centroid => Align::Centroid,
            AlignArg::None => Align::None,
        };
        // A FreiHAND prediction file is checked whole (and scored) before anything else.
        let freihand = match (name, &a.predictions) {
            (DatasetName::FreiHand, Some(p)) => freihand_scores(p, &a.set, &samples)?,
            _ => None,
        };
        let preds = match (&a.predictions, &a.checkpoint) {
            (Some(p), _) => read_predictions(p, &samples)?,
            (None, Some(run)) => {
                let p = crate::args::open_run(run, &a.model, "cpu")?;
                let crop = a.crop.unwrap_or(if name == DatasetName::Synth { crate::args::CropArg::Whole } else { crate::args::CropArg::Keypoints });
                crate::batch::predict_samples(&p, &samples, crop.into(), a.mean_hand, a.json)?.into_iter().map(|(id, q)| (id, Pred { j3: Some(q.joints3d), j2: Some(q.joints2d) })).collect()
            }
            (None, None) => bail!("--dataset needs --predictions or --checkpoint"),
        };
        let mut missing = 0;
        let pairs: Vec<Pair> = samples
            .iter()
            .filter_map(|s| {
                let p = preds.get(&s.id);
                if p.is_none() {
                    missing += 1;
                }
                p.map(|p| Pair { gt3d: s.joints3d.clone(), pred3d: p.j3.clone(), gt2d: s.joints2d.clone(), pred2d: p.j2.clone(), visible: s.visible.clone() })
            })
            .collect();
        if pairs.is_empty() {
            bail!("no prediction matches a sample id of {ds} ({} samples, {} predictions)", samples.len(), preds.len());
        }
        if missing > 0 {
            eprintln!("eval: {missing} of {} samples have no prediction and are left out", samples.len());
        }
        if a.html {
            cases = worst_cases(&samples, &preds, align, a.worst);
        }
        let opt = EvalOptions { align, thresholds_mm: (0..=max_mm as usize).map(|x| x as f64).collect(), auc_range_mm: [a.range[0], a.range[1]], ..Default::default() };
        let m = evaluate(ds, &a.set.split, &pairs, &opt);
        if let Some(c) = &m.pck3d {
            write_atomic(&a.out.join("pck3d.csv"), curve_csv("mm", &c.thresholds_mm, &c.pck).as_bytes())?;
            series_owned.push((format!("wildhand (AUC {:.3})", m.auc3d.unwrap_or(f64::NAN)), c.thresholds_mm.clone(), c.pck.clone()));
        }
        if let Some(c) = &m.pck2d {
            write_atomic(&a.out.join("pck2d.csv"), curve_csv("px", &c.thresholds_px, &c.pck).as_bytes())?;
        }
        metrics_json = serde_json::to_value(&m)?;
        // FreiHAND with its own prediction file: the official evaluator's scores too.
        if let Some(scores) = freihand {
            metrics_json["freihand"] = serde_json::to_value(&scores)?;
            wildhand_io::write_json(&a.out.join("freihand.json"), &scores)?;
            if !a.json {
                println!(
                    "eval: FreiHAND (official definitions), {} samples: PA-MPJPE {:.2} mm, PA-MPVPE {}, F@5 {:.3}, F@15 {:.3}, aligned AUC {:.3}",
                    scores.count,
                    scores.pa_mpjpe_mm,
                    scores.pa_mpvpe_mm.map_or("not scored (the mesh is not the truth's size)".to_string(), |v| format!("{v:.2} mm")),
                    scores.f_score_5mm,
                    scores.f_score_15mm,
                    scores.xyz_al_auc3d
                );
            }
        }
        wildhand_io::write_json(&a.out.join("metrics.json"), &m)?;
        title = format!("3D PCK, {ds} {}", a.set.split);
    }
    let mut aucs = vec![];
    for (n, t, p) in &refs {
        let v = wildhand_eval::auc(t, p, a.range[0], a.range[1]);
        aucs.push(serde_json::json!({"curve": n, "auc": v}));
        series_owned.push((format!("{n} (AUC {v:.3})"), t.clone(), p.clone()));
    }
    if !refs.is_empty() && a.set.dataset.is_none() {
        title = format!("3D PCK, {}", a.reference.as_ref().and_then(|d| d.file_name()).map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        max_mm = a.max_mm.unwrap_or(refs.iter().flat_map(|r| r.1.last().copied()).fold(0.0, f64::max));
    }
    if !series_owned.is_empty() {
        let series: Vec<Series> = series_owned.iter().map(|(n, t, p)| Series { name: n, x: t, y: p }).collect();
        let lo = if a.reference.is_some() && a.set.dataset.is_none() { a.range[0] } else { 0.0 };
        if let Some(note) = pck_plot(&a.out.join("pck3d"), &title, "error threshold (mm)", (lo, max_mm), &series).map_err(|e| anyhow::anyhow!("{}: {e}", a.out.display()))? {
            eprintln!("eval: {note}");
        }
    }
    if a.html {
        let svg = std::fs::read_to_string(a.out.join("pck3d.svg")).ok();
        let refs: Vec<(String, f64)> = aucs.iter().map(|r| (r["curve"].as_str().unwrap_or_default().to_string(), r["auc"].as_f64().unwrap_or(f64::NAN))).collect();
        let page = wildhand_report::eval_page(&title, &metrics_json, &refs, svg.as_deref(), &cases)?;
        write_atomic(&a.out.join("index.html"), page.as_bytes())?;
    }
    if a.json {
        println!("{}", serde_json::json!({"metrics": metrics_json, "reference_auc": aucs}));
    } else {
        if let Some(m) = metrics_json.as_object() {
            println!(
                "eval: {} samples, EPE {:.2} mm, AUC {:.4}, PA-MPJPE {:.2} mm, 2D EPE {:.2} px; wrote {}",
                m["count"],
                m["epe3d_mm"].as_f64().unwrap_or(f64::NAN),
                m["auc3d"].as_f64().unwrap_or(f64::NAN),
                m["pa_mpjpe_mm"].as_f64().unwrap_or(f64::NAN),
                m["epe2d_px"].as_f64().unwrap_or(f64::NAN),
                a.out.display()
            );
        }
        for r in &aucs {
            println!("reference {}: AUC {}-{} mm = {:.4}", r["curve"].as_str().unwrap_or(""), a.range[0], a.range[1], r["auc"].as_f64().unwrap_or(f64::NAN));
        }
    }
    Ok(())
}
