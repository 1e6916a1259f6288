//! `wildhand eval`: predictions scored against a data set (metrics.json, curves, PCK
//! plots, the benchmark's official scores), or the paper's curves redrawn.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::path::PathBuf;
use wildhand_data::DatasetName;
use wildhand_eval::files::Prediction;
use wildhand_eval::plot::{Series, curve_csv, pck_plot};
use wildhand_eval::{Align, EvalOptions, Pair, evaluate};
use wildhand_io::write_atomic;

use crate::args::{ModelArgs, OptionalSet};

/// `wildhand eval --dataset ho3d --json`.
#[derive(Serialize)]
struct Ho3dLine<'a> {
    /// HO3D's official scores (ho3d.json).
    ho3d: &'a wildhand_eval::ho3d::Scores,
}

/// A reference curve's AUC over `--range`. Fields in the order printed.
#[derive(Serialize)]
struct ReferenceAuc {
    /// Its AUC.
    auc: f64,
    /// The curve's name.
    curve: String,
}

/// `wildhand eval --json`. Fields in the order printed.
#[derive(Serialize)]
struct EvalLine<'a> {
    /// metrics.json's record (with "freihand", FreiHAND's official scores, when scored);
    /// null without a data set.
    metrics: &'a serde_json::Value,
    /// The reference curves' AUCs.
    reference_auc: &'a [ReferenceAuc],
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

/// `wildhand eval --dataset ho3d`: HO3D's official scores of a `pred.json` against the
/// root's `<split>_xyz.json` and `<split>_verts.json` (split `evaluation` unless given).
fn ho3d_eval(a: &EvalArgs) -> Result<()> {
    let root = a.set.root.as_ref().context("--dataset ho3d needs --root (the folder with evaluation_xyz.json and evaluation_verts.json)")?;
    let pred_path = a.predictions.as_ref().context("--dataset ho3d needs --predictions pred.json ([xyz_list, verts_list], HO3D's order, OpenGL's frame)")?;
    let split = if a.set.split == "test" { "evaluation" } else { a.set.split.as_str() };
    let scores = wildhand_eval::files::ho3d_scores(pred_path, root, split)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    write_atomic(&a.out.join("scores.txt"), scores.scores_txt().as_bytes())?;
    wildhand_io::write_json(&a.out.join("ho3d.json"), &scores)?;
    if a.json {
        println!("{}", crate::args::json_of(&Ho3dLine { ho3d: &scores })?);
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
        Some(d) => wildhand_eval::files::reference_curves(d)?,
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
            (DatasetName::FreiHand, Some(p)) => {
                let root = a.set.root.as_ref().context("--dataset needs --root")?;
                let scored = wildhand_eval::files::freihand_scores(p, root, a.set.split.parse()?, &samples)?;
                if let Some((_, Some((k, m)))) = &scored {
                    eprintln!("eval: {} has {k} keypoint and {m} mesh predictions for {} samples; scoring the first {}", p.display(), samples.len(), samples.len().min(*k).min(*m));
                }
                scored.map(|(s, _)| s)
            }
            _ => None,
        };
        let preds = match (&a.predictions, &a.checkpoint) {
            (Some(p), _) => wildhand_eval::files::read_predictions(p, &samples)?,
            (None, Some(run)) => {
                let p = crate::args::open_run(run, &a.model, "cpu")?;
                let crop = a.crop.unwrap_or(if name == DatasetName::Synth { crate::args::CropArg::Whole } else { crate::args::CropArg::Keypoints });
                crate::batch::predict_samples(&p, &samples, crop.into(), a.mean_hand, a.json)?
                    .into_iter()
                    .map(|(id, q)| (id, Prediction { joints3d: Some(q.joints3d), joints2d: Some(q.joints2d) }))
                    .collect()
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
                p.map(|p| Pair { gt3d: s.joints3d.clone(), pred3d: p.joints3d.clone(), gt2d: s.joints2d.clone(), pred2d: p.joints2d.clone(), visible: s.visible.clone() })
            })
            .collect();
        if pairs.is_empty() {
            bail!("no prediction matches a sample id of {ds} ({} samples, {} predictions)", samples.len(), preds.len());
        }
        if missing > 0 {
            eprintln!("eval: {missing} of {} samples have no prediction and are left out", samples.len());
        }
        if a.html {
            cases = wildhand_eval::files::worst_cases(&samples, &preds, align, a.worst)
                .into_iter()
                .map(|w| wildhand_report::Case {
                    id: w.sample.id.clone(),
                    error: w.error,
                    unit: w.unit.into(),
                    image: wildhand_io::photo::load_photo(&w.sample.image).ok().map(|p| p.image),
                    gt2d: w.sample.joints2d.clone(),
                    pred2d: w.prediction.joints2d.clone(),
                    visible: w.sample.visible.clone(),
                    gt3d: w.gt3d,
                    pred3d: w.pred3d,
                })
                .collect();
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
    for r in &refs {
        let v = wildhand_eval::auc(&r.thresholds, &r.pck, a.range[0], a.range[1]);
        aucs.push(ReferenceAuc { auc: v, curve: r.name.clone() });
        series_owned.push((format!("{} (AUC {v:.3})", r.name), r.thresholds.clone(), r.pck.clone()));
    }
    if !refs.is_empty() && a.set.dataset.is_none() {
        title = format!("3D PCK, {}", a.reference.as_ref().and_then(|d| d.file_name()).map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        max_mm = a.max_mm.unwrap_or(refs.iter().flat_map(|r| r.thresholds.last().copied()).fold(0.0, f64::max));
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
        let refs: Vec<(String, f64)> = aucs.iter().map(|r| (r.curve.clone(), r.auc)).collect();
        let page = wildhand_report::eval_page(&title, &metrics_json, &refs, svg.as_deref(), &cases)?;
        write_atomic(&a.out.join("index.html"), page.as_bytes())?;
    }
    if a.json {
        println!("{}", crate::args::json_of(&EvalLine { metrics: &metrics_json, reference_auc: &aucs })?);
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
            println!("reference {}: AUC {}-{} mm = {:.4}", r.curve, a.range[0], a.range[1], r.auc);
        }
    }
    Ok(())
}
