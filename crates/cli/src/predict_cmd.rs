//! `wildhand predict`: a trained run on one photo (cropped from keypoints, a box, or the
//! whole image), or on every sample of a data set (predictions for `wildhand eval`).

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use wildhand_data::DatasetName;
use wildhand_data::crop::{CropOptions, CropWindow};
use wildhand_io::write_atomic;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::Mesh;
use wildhand_net::predict::{Prediction, Predictor};
use wildhand_pipeline::hand::HandRecord;

use crate::args::ModelArgs;

/// `wildhand predict`.
#[derive(Args)]
pub struct PredictArgs {
    /// The run folder of `wildhand train` (config.json, checkpoint.bin). Without it, the
    /// shipped 2D-input network, which reads keypoints alone.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// One photo.
    #[arg(long)]
    image: Option<PathBuf>,
    /// 2D keypoints (CMU hand_labels or OpenPose JSON): the crop is 2.2x their box, the
    /// hand is mirrored if they say it is a left one, and the 2D input modes draw their heat
    /// maps from them. Without --image, a 2D-input network runs on the keypoints alone, and
    /// this may be a folder of keypoint JSON files or a labels.jsonl (then --out is a
    /// folder of <id>.json, or a .jsonl file, as `wildhand eval --predictions` reads).
    #[arg(long, conflicts_with = "bbox")]
    keypoints: Option<PathBuf>,
    /// The hand's box instead, x0,y0,x1,y1 in pixels (cropped at 2.2x, like keypoints).
    #[arg(long = "box", allow_hyphen_values = true)]
    bbox: Option<String>,
    /// Take the whole image as the crop. Without --keypoints, --box or --whole, the hand
    /// detector finds the keypoints and the crop is 2.2x their box.
    #[arg(long, conflicts_with_all = ["keypoints", "bbox"])]
    whole: bool,
    /// With --image and the detector: the K-th hand it finds (from 1, most confident palm
    /// first, as `wildhand reconstruct --hand` numbers them with the same --max-hands).
    /// Default: the first; the summary says how many were found.
    #[arg(long, conflicts_with_all = ["keypoints", "bbox", "whole"])]
    hand: Option<usize>,
    /// With --image and the detector: at most this many hands are looked for (and numbered).
    #[arg(long, default_value_t = 2, conflicts_with_all = ["keypoints", "bbox", "whole"])]
    max_hands: usize,
    #[command(flatten)]
    detector: crate::args::ModelsArg,
    /// With --image: the output folder (prediction.json, mesh.obj, mesh.glb, overlay.png,
    /// views.png). With --dataset: the predictions file, one JSON object a line (.jsonl), or
    /// FreiHAND's [xyz_list, verts_list] (.json), both as `wildhand eval --predictions` reads.
    #[arg(long)]
    out: PathBuf,
    /// A data set to predict on instead of --image.
    #[command(flatten)]
    set: crate::args::OptionalSet,
    /// The data set's crop: 2.2x the keypoint box, or the whole image (the default for synth).
    #[arg(long, value_enum)]
    crop: Option<crate::args::CropArg>,
    /// cpu, or cuda / wgpu / vulkan in builds with those features.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Ignore the weights: always predict the mean hand, centred at the typical scale (the
    /// baseline the network starts from).
    #[arg(long)]
    mean_hand: bool,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand predict --json` on one photo or one keypoint file: where it wrote, and which
/// of the detector's hands it took when the detector chose. Fields in the order printed.
#[derive(Serialize)]
struct PhotoSummary<'a> {
    /// The hand taken, from 1 (only when the detector chose).
    #[serde(skip_serializing_if = "Option::is_none")]
    hand: Option<usize>,
    /// How many hands the detector found (only when it chose).
    #[serde(skip_serializing_if = "Option::is_none")]
    hands_found: Option<usize>,
    /// The taken hand's side as the detector read it (only when it chose).
    #[serde(skip_serializing_if = "Option::is_none")]
    is_left: Option<bool>,
    /// The output folder.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

impl<'a> PhotoSummary<'a> {
    /// The summary of a prediction written to `out` in `seconds`, with the detector's
    /// choice when it made one.
    fn new(out: &'a Path, seconds: f64, taken: Option<Taken>) -> Self {
        PhotoSummary { hand: taken.map(|h| h.k), hands_found: taken.map(|h| h.found), is_left: taken.map(|h| h.is_left), out, seconds }
    }
}

/// `wildhand predict --json` on many inputs (a keypoint folder or file, or a data set).
/// Fields in the order printed.
#[derive(Serialize)]
struct BatchSummary<'a> {
    /// How many hands were predicted.
    count: usize,
    /// How many inputs could not be predicted (keypoint batches only).
    #[serde(skip_serializing_if = "Option::is_none")]
    failed: Option<usize>,
    /// The predictions' folder or file.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// The crop a photo's prediction was made in, as prediction.json's "crop" holds it.
/// Fields in the order written.
#[derive(Serialize)]
struct CropRecord {
    /// Whether the crop was mirrored (a left hand).
    mirrored: bool,
    /// The crop's side in the photo's pixels.
    side: f64,
    /// The network's input side in pixels (image networks only).
    #[serde(skip_serializing_if = "Option::is_none")]
    size: Option<u32>,
    /// The crop's left edge in the photo's pixels.
    x0: f64,
    /// The crop's top edge in the photo's pixels.
    y0: f64,
}

impl CropRecord {
    /// The record of `w`, with its input size when `with_size`.
    fn of(w: &CropWindow, with_size: bool) -> Self {
        CropRecord { mirrored: w.mirrored, side: w.side, size: with_size.then_some(w.size), x0: w.x0, y0: w.y0 }
    }
}

/// Which of the detector's hands a photo's prediction took.
#[derive(Clone, Copy)]
struct Taken {
    /// Its number, from 1.
    k: usize,
    /// How many the detector found.
    found: usize,
    /// Its side, as the detector read it.
    is_left: bool,
}

impl Taken {
    /// The summary line's words: which hand, of how many, and how to choose another.
    fn words(&self) -> String {
        let side = if self.is_left { "left" } else { "right" };
        if self.found > 1 { format!("hand {} of {} found ({side}; --hand K, 1 to {}, takes another)", self.k, self.found, self.found) } else { format!("the one hand found ({side})") }
    }
}

/// A prediction in an observation's frame as the record that predict writes, its mesh,
/// and the record itself (for its warnings).
fn record_of(q: Prediction, is_left: bool, p: &Predictor) -> Result<(serde_json::Value, Mesh, HandRecord)> {
    let r = wildhand_pipeline::predict::prediction_record(q, is_left, p)?;
    Ok((serde_json::to_value(&r)?, r.mesh(p.faces()), r))
}

/// `wildhand predict --keypoints` with no image: the 2D network on keypoints alone.
fn run_keypoints(a: &PredictArgs, p: &Predictor, path: &Path, t0: std::time::Instant) -> Result<()> {
    if !p.keypoints_only() {
        bail!("this network reads images: give --image too (or no --checkpoint, for the shipped 2D network)");
    }
    let inputs = crate::batch::read_inputs(path)?;
    let ok: Vec<(usize, Keypoints2d)> = inputs.iter().enumerate().filter_map(|(i, inp)| inp.keypoints.as_ref().ok().map(|k| (i, k.clone()))).collect();
    let hands: Vec<([[f64; 2]; 21], [f64; 21])> = ok.iter().map(|(_, k)| k.as_right()).map(|k| (k.points, k.confidence)).collect();
    let depths: Vec<Option<[f64; 21]>> = ok.iter().map(|(_, k)| k.depth).collect();
    let mut preds = p.predict_keypoints_depth(&hands, &depths, a.mean_hand).into_iter();
    let mut results: Vec<Result<(serde_json::Value, Mesh, HandRecord), String>> = inputs.iter().map(|i| Err(i.keypoints.as_ref().err().cloned().unwrap_or_default())).collect();
    for (i, k) in &ok {
        results[*i] = preds.next().map(|r| r.map_err(|e| e.to_string())).unwrap_or_else(|| Err("no prediction".into())).and_then(|q| record_of(q, k.is_left, p).map_err(|e| format!("{e:#}")));
    }
    let secs = t0.elapsed().as_secs_f64();
    if !crate::batch::is_batch(path) {
        let (v, mesh, rec) = results.pop().context("no input")?.map_err(|e| anyhow!("{}: {e}", path.display()))?;
        crate::args::warn_hand("prediction", &rec);
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
        write_atomic(&a.out.join("prediction.json"), (serde_json::to_string(&v)? + "\n").as_bytes())?;
        mesh.write(&a.out.join("mesh.obj"))?;
        mesh.write(&a.out.join("mesh.glb"))?;
        // No photo: draw on a blank 320-px canvas framing the keypoints as the crop does.
        let k = ok.first().map(|(_, k)| k.clone()).context("no input")?;
        let w = wildhand_data::stream::crop_of(&k.points, &k.confidence, false, wildhand_data::crop::CROP_SCALE, wildhand_model::camera::CROP_SIDE).context("fewer than two confident keypoints")?;
        let rec: HandRecord = serde_json::from_value(v.clone())?;
        // The record's camera in the blank canvas's pixels (w's own map, never mirrored).
        let (s, t) = (rec.s * w.k, w.map(rec.t));
        let mut canvas = image::RgbImage::from_pixel(wildhand_model::camera::CROP_SIDE, wildhand_model::camera::CROP_SIDE, image::Rgb([255, 255, 255]));
        let observed: Vec<[f64; 2]> = k.points.iter().map(|q| w.map(*q)).collect();
        wildhand_render::overlay::mesh_over(&mut canvas, &mesh.vertices, &mesh.faces, s, t, 0.7);
        wildhand_render::overlay::skeleton(&mut canvas, &observed, Some(&k.confidence.map(|c| c > 0.0)), 2.0);
        wildhand_io::photo::save_png(&canvas, &a.out.join("overlay.png"))?;
        let blank = image::RgbImage::from_pixel(wildhand_model::camera::CROP_SIDE, wildhand_model::camera::CROP_SIDE, image::Rgb([255, 255, 255]));
        let views = wildhand_render::overlay::three_views(&blank, &mesh.vertices, &mesh.faces, s, t);
        wildhand_io::photo::save_png(&views, &a.out.join("views.png"))?;
        if a.report.json {
            println!("{}", crate::args::json_of(&PhotoSummary::new(&a.out, secs, None))?);
        } else if !a.report.quiet {
            println!("predict: {} in {secs:.3} s; wrote prediction.json, mesh.obj, mesh.glb, overlay.png (the input keypoints and the hand), views.png to {}", path.display(), a.out.display());
        }
        return Ok(());
    }
    let jsonl = a.out.extension().is_some_and(|e| e == "jsonl");
    let mut failed = 0;
    let mut body = String::new();
    if !jsonl {
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    }
    for (inp, r) in inputs.iter().zip(&results) {
        match r {
            Err(e) => {
                eprintln!("predict: {}: {e}", inp.id);
                failed += 1;
            }
            Ok((v, _, _)) if jsonl => {
                let mut v = v.clone();
                if let Some(o) = v.as_object_mut() {
                    o.remove("vertices");
                    o.insert("id".into(), serde_json::Value::String(inp.id.clone()));
                }
                body.push_str(&(serde_json::to_string(&v)? + "\n"));
            }
            Ok((v, _, _)) => write_atomic(&a.out.join(format!("{}.json", inp.id)), (serde_json::to_string(v)? + "\n").as_bytes())?,
        }
    }
    if jsonl {
        write_atomic(&a.out, body.as_bytes())?;
    }
    let n = inputs.len() - failed;
    // A batch's warnings are counted, not listed: each record keeps its own.
    let warned = results.iter().flatten().filter(|(_, _, r)| !r.warnings().is_empty()).count();
    if warned > 0 {
        eprintln!("warning: predict: {warned} of {n} hands carry plausibility warnings (each record's plausibility.warnings)");
    }
    if a.report.json {
        println!("{}", crate::args::json_of(&BatchSummary { count: n, failed: Some(failed), out: &a.out, seconds: secs })?);
    } else if !a.report.quiet {
        println!("predict: {n} of {} hands in {secs:.2} s ({:.3} ms per hand); wrote {}", inputs.len(), 1000.0 * secs / inputs.len().max(1) as f64, a.out.display());
    }
    if failed > 0 {
        bail!("{failed} of {} inputs could not be predicted (listed above)", inputs.len());
    }
    Ok(())
}

/// `wildhand predict`.
pub fn run(a: PredictArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let p = match &a.checkpoint {
        Some(run) => crate::args::open_run(run, &a.model, &a.device)?,
        None => {
            if a.model.model.is_some() {
                bail!("the shipped network was trained on the built-in hand model; with --model give --checkpoint of a run trained on that model");
            }
            Predictor::shipped(&a.model.load()?).map_err(|e| anyhow!(e))?
        }
    };
    if let (None, Some(k), None) = (&a.image, &a.keypoints, &a.set.dataset) {
        return run_keypoints(&a, &p, k, t0);
    }
    if let Some((name, _, samples)) = a.set.list()? {
        if a.image.is_some() {
            bail!("give --image or --dataset, not both");
        }
        let ds = a.set.dataset.clone().unwrap_or_default();
        let crop = a.crop.unwrap_or(if name == DatasetName::Synth { crate::args::CropArg::Whole } else { crate::args::CropArg::Keypoints });
        let preds = crate::batch::predict_samples(&p, &samples, crop.into(), a.mean_hand, a.report.quiet || a.report.json)?;
        if a.out.extension().is_some_and(|e| e == "json") {
            let bench = match name {
                DatasetName::FreiHand => wildhand_eval::files::Benchmark::FreiHand,
                DatasetName::Ho3d => wildhand_eval::files::Benchmark::Ho3d,
                _ => bail!("--out {}: pred.json is FreiHAND's and HO3D's format; for {ds} write a .jsonl", a.out.display()),
            };
            let file = wildhand_pipeline::predict::benchmark_file(bench, &samples, &preds, p.model().num_vertices());
            write_atomic(&a.out, serde_json::to_string(&file)?.as_bytes())?;
        } else {
            let body: String = preds
                .iter()
                .map(|(id, q)| {
                    serde_json::to_string(&wildhand_eval::files::PredictionLine { id: id.clone(), joints2d: Some(q.joints2d.clone()), joints3d: Some(q.joints3d.clone()) }).unwrap_or_default() + "\n"
                })
                .collect();
            write_atomic(&a.out, body.as_bytes())?;
        }
        let secs = t0.elapsed().as_secs_f64();
        if a.report.json {
            println!("{}", crate::args::json_of(&BatchSummary { count: preds.len(), failed: None, out: &a.out, seconds: secs })?);
        } else if !a.report.quiet {
            println!("predict: {} samples of {ds} in {secs:.1} s ({:.1}/s); wrote {}", preds.len(), preds.len() as f64 / secs, a.out.display());
        }
        return Ok(());
    }
    let path = a.image.as_ref().context("give --image (one photo) or --dataset and --root")?;
    let img = wildhand_io::photo::load_rgb(path)?;
    let size = p.config.net.size as u32;
    let opt = CropOptions { size, ..CropOptions::default() };
    let detected = a.keypoints.is_none() && a.bbox.is_none() && !a.whole;
    let mut taken = None;
    let kp = match &a.keypoints {
        Some(k) => Some(Keypoints2d::read(k)?),
        None if detected => {
            let max_hands = crate::checks::count("--max-hands", a.max_hands, 1, 16)?;
            let k = match a.hand {
                Some(0) => bail!("--hand counts from 1"),
                Some(k) if k > max_hands => bail!("--hand {k}: at most --max-hands {max_hands} hands are looked for"),
                Some(k) => k,
                None => 1,
            };
            // Every hand reconstruct would find with the same --max-hands, so that the
            // summary can say how many there are and --hand K is reconstruct's K-th.
            let mut hands = a.detector.hands_for(path, max_hands, || ())?;
            if hands.is_empty() {
                bail!("{}: no hand found", path.display());
            }
            let found = hands.len();
            if k > found {
                bail!("--hand {k}: {} has {found} hand(s) (numbered from 1)", path.display());
            }
            let h = hands.swap_remove(k - 1);
            taken = Some(Taken { k, found, is_left: h.is_left });
            Some(h)
        }
        None => None,
    };
    let vis: Vec<bool> = kp.as_ref().map(|k| k.confidence.iter().map(|&c| c > 0.0).collect()).unwrap_or_default();
    let w = match (&kp, &a.bbox) {
        (Some(k), _) => CropWindow::around_points(&k.points, &vis, k.is_left, &opt)
            .with_context(|| format!("{}: fewer than two keypoints with confidence above 0", a.keypoints.as_ref().unwrap_or(path).display()))?,
        (None, Some(b)) => {
            let b = crate::checks::numbers("--box", b, 4)?;
            if b[2] <= b[0] || b[3] <= b[1] {
                bail!("--box takes x0,y0,x1,y1 with x1 > x0 and y1 > y0");
            }
            if b[2] <= 0.0 || b[3] <= 0.0 || b[0] >= img.width() as f64 || b[1] >= img.height() as f64 {
                bail!("--box {},{},{},{} lies outside the {}x{} image", b[0], b[1], b[2], b[3], img.width(), img.height());
            }
            CropWindow::around_points(&[[b[0], b[1]], [b[2], b[3]]], &[true, true], false, &opt).context("bad --box")?
        }
        (None, None) => CropWindow::whole(img.width(), img.height(), size),
    };
    if p.keypoints_only() && !a.mean_hand {
        let k = kp.as_ref().context("the 2D network needs keypoints: give --keypoints, or neither --box nor --whole so that the detector finds them")?;
        let rec = wildhand_pipeline::predict::keypoint_record(&p, k).with_context(|| path.display().to_string())?;
        crate::args::warn_hand("prediction", &rec);
        let (mut v, mesh) = (serde_json::to_value(&rec)?, rec.mesh(p.faces()));
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
        if let Some(o) = v.as_object_mut() {
            o.insert("crop".into(), crate::args::json_of(&CropRecord::of(&w, false))?);
        }
        write_atomic(&a.out.join("prediction.json"), (serde_json::to_string(&v)? + "\n").as_bytes())?;
        mesh.write(&a.out.join("mesh.obj"))?;
        mesh.write(&a.out.join("mesh.glb"))?;
        if detected {
            k.write(&a.out.join("keypoints.json"))?;
        }
        let rec: HandRecord = serde_json::from_value(v)?;
        return pictures(&a, &img, &mesh.vertices, &mesh.faces, &rec.joints2d, rec.s, rec.t, path, taken, t0);
    }
    let pts = kp.as_ref().map(|k| (&k.points[..], &vis[..]));
    let q = wildhand_pipeline::predict::predict_crop(&p, &img, w, pts, a.mean_hand).with_context(|| path.display().to_string())?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let faces = q.faces(p.faces());
    let mut json = serde_json::to_value(&q)?;
    if let Some(o) = json.as_object_mut() {
        o.insert("crop".into(), crate::args::json_of(&CropRecord::of(&w, true))?);
    }
    write_atomic(&a.out.join("prediction.json"), (serde_json::to_string(&json)? + "\n").as_bytes())?;
    let mesh = q.mesh(p.faces());
    mesh.write(&a.out.join("mesh.obj"))?;
    mesh.write(&a.out.join("mesh.glb"))?;
    if let (true, Some(k)) = (detected, &kp) {
        k.write(&a.out.join("keypoints.json"))?;
    }
    pictures(&a, &img, &q.vertices, &faces, &q.joints2d, q.s, q.t, path, taken, t0)
}

/// Writes overlay.png and views.png of one photo's hand and prints the summary line (with
/// which of the detector's hands was `taken`, when it chose).
#[allow(clippy::too_many_arguments)]
fn pictures(
    a: &PredictArgs,
    img: &image::RgbImage,
    verts: &[[f64; 3]],
    faces: &[[u32; 3]],
    j2: &[[f64; 2]],
    s: f64,
    t: [f64; 2],
    path: &Path,
    taken: Option<Taken>,
    t0: std::time::Instant,
) -> Result<()> {
    let mut over = img.clone();
    wildhand_render::overlay::mesh_over(&mut over, verts, faces, s, t, 0.7);
    wildhand_render::overlay::skeleton(&mut over, j2, None, 2.0);
    wildhand_io::photo::save_png(&over, &a.out.join("overlay.png"))?;
    let views = wildhand_render::overlay::three_views(img, verts, faces, s, t);
    wildhand_io::photo::save_png(&views, &a.out.join("views.png"))?;
    let secs = t0.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", crate::args::json_of(&PhotoSummary::new(&a.out, secs, taken))?);
    } else if !a.report.quiet {
        let which = taken.map(|h| format!(": {}", h.words())).unwrap_or_default();
        println!("predict: {}{which} in {secs:.2} s; wrote prediction.json, mesh.obj, mesh.glb, overlay.png, views.png to {}", path.display(), a.out.display());
    }
    Ok(())
}
