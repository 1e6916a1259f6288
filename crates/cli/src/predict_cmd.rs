//! `wildhand predict`: a trained run on one photo (cropped from keypoints, a box, or the
//! whole image), or on every sample of a data set (predictions for `wildhand eval`).

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use wildhand_data::crop::{CropOptions, CropWindow};
use wildhand_data::{DatasetName, Sample};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::{Mesh, write_atomic};
use wildhand_net::data::input_planes;
use wildhand_net::predict::{Prediction, Predictor};

use crate::model_cmd::ModelArgs;

/// How a data set's images are cropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CropArg {
    /// 2.2 times the tight box of the labelled 2D keypoints (the paper's protocol).
    Keypoints,
    /// The whole image (synthetic sets and `wildhand crop` folders are crops already).
    Whole,
}

/// `wildhand predict`.
#[derive(Args)]
pub struct PredictArgs {
    /// The run folder of `wildhand train` (config.json, checkpoint.bin).
    #[arg(long)]
    checkpoint: PathBuf,
    /// One photo.
    #[arg(long)]
    image: Option<PathBuf>,
    /// Its 2D keypoints (CMU hand_labels or OpenPose JSON): the crop is 2.2x their box, the
    /// hand is mirrored if they say it is a left one, and the 2D input modes draw their heat
    /// maps from them.
    #[arg(long, conflicts_with = "bbox")]
    keypoints: Option<PathBuf>,
    /// The hand's box instead, x0,y0,x1,y1 in pixels (cropped at 2.2x, like keypoints).
    #[arg(long = "box", value_delimiter = ',', num_args = 4)]
    bbox: Option<Vec<f64>>,
    /// Take the whole image as the crop. Without --keypoints, --box or --whole, the hand
    /// detector finds the keypoints and the crop is 2.2x their box.
    #[arg(long, conflicts_with_all = ["keypoints", "bbox"])]
    whole: bool,
    #[command(flatten)]
    detector: crate::detect_cmd::ModelsArg,
    /// With --image: the output folder (prediction.json, mesh.obj, mesh.glb, overlay.png,
    /// views.png). With --dataset: the predictions file (one JSON object a line, as
    /// `wildhand eval --predictions` reads).
    #[arg(long)]
    out: PathBuf,
    /// A data set to predict on instead of --image.
    #[command(flatten)]
    set: crate::data_cmd::OptionalSet,
    /// The data set's crop: 2.2x the keypoint box, or the whole image (the default for synth).
    #[arg(long, value_enum)]
    crop: Option<CropArg>,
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
    report: crate::Report,
}

/// One prediction in the source image: 2D keypoints in its pixels, 3D in its camera frame
/// (mirrored back for left hands), and the camera that draws the mesh over it.
pub struct InImage {
    /// The network's own output, in the crop.
    pub crop: Prediction,
    /// 21 keypoints, source pixels.
    pub joints2d: Vec<[f64; 2]>,
    /// 21 keypoints `R J`, metres.
    pub joints3d: Vec<[f64; 3]>,
    /// `R V`, metres.
    pub vertices: Vec<[f64; 3]>,
    /// The weak-perspective scale in source pixels.
    pub s: f64,
    /// The translation in source pixels.
    pub t: [f64; 2],
}

fn to_image(p: Prediction, w: CropWindow) -> InImage {
    let sx = if w.mirrored { -1.0 } else { 1.0 };
    let flip = |v: &Vec<[f64; 3]>| v.iter().map(|q| [sx * q[0], q[1], q[2]]).collect::<Vec<_>>();
    let tx = if w.mirrored { w.size as f64 - 1.0 - p.t[0] } else { p.t[0] };
    InImage {
        joints2d: p.joints2d.iter().map(|q| w.unmap(*q)).collect(),
        joints3d: flip(&p.joints3d),
        vertices: flip(&p.vertices),
        s: p.s / w.k,
        t: [(tx + 0.5) / w.k + w.x0, (p.t[1] + 0.5) / w.k + w.y0],
        crop: p,
    }
}

/// Crops `img` with `w`, encodes it (heat maps from `points` for the 2D modes) and decodes.
fn predict_one(p: &Predictor, img: &image::RgbImage, w: CropWindow, points: Option<(&[[f64; 2]], &[bool])>, mean_hand: bool) -> Result<InImage> {
    let v = if mean_hand { p.mean_hand() } else { encode_one(p, img, w, points)? };
    Ok(to_image(p.decode(&v).map_err(|e| anyhow!(e))?, w))
}

fn planes(p: &Predictor, img: &image::RgbImage, w: CropWindow, points: Option<(&[[f64; 2]], &[bool])>) -> Result<Vec<f32>> {
    let n = &p.config.net;
    let mode = n.encoder().input;
    if mode != wildhand_net::InputMode::Rgb && points.is_none() {
        bail!("this run's input mode ({:?}) needs 2D keypoints (--keypoints)", mode);
    }
    let crop = w.apply(img);
    let (pts, vis): (Vec<[f64; 2]>, Vec<bool>) = match points {
        Some((pts, vis)) => (pts.iter().map(|q| w.map(*q)).collect(), vis.to_vec()),
        None => (vec![[0.0; 2]; 21], vec![false; 21]),
    };
    Ok(input_planes(Some(&crop), &pts, &vis, mode, n.size, n.heatmap_sigma))
}

fn encode_one(p: &Predictor, img: &image::RgbImage, w: CropWindow, points: Option<(&[[f64; 2]], &[bool])>) -> Result<Vec<f32>> {
    let x = planes(p, img, w, points)?;
    p.encode(&x, 1).map_err(|e| anyhow!(e))?.pop().context("no output")
}

/// Opens a run's predictor on a device (`cpu`, `cuda`, ...).
pub fn open(run: &Path, model: &ModelArgs, device: &str) -> Result<Predictor> {
    let device = wildhand_net::device::by_name(device).map_err(|e| anyhow!(e))?;
    Predictor::open(run, &model.load()?, &device).map_err(|e| anyhow!(e))
}

/// Predictions for every sample (crop per `crop`), in batches of 16, with a progress bar.
pub fn predict_samples(p: &Predictor, samples: &[Sample], crop: CropArg, mean_hand: bool, quiet: bool) -> Result<Vec<(String, InImage)>> {
    let size = p.config.net.size as u32;
    let opt = CropOptions { scale: 2.2, size, mirror_left: true };
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(samples.len() as u64) };
    bar.set_style(ProgressStyle::with_template("predict {bar:30} {pos}/{len}  {per_sec}  ETA {eta}").unwrap_or_else(|_| ProgressStyle::default_bar()));
    let mut out = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(16) {
        let prepared: Vec<(CropWindow, Vec<f32>)> = chunk
            .par_iter()
            .map(|s| -> Result<(CropWindow, Vec<f32>)> {
                let img = wildhand_render::load_rgb(&s.image)?;
                let w = match crop {
                    CropArg::Whole => CropWindow::whole(img.width(), img.height(), size),
                    CropArg::Keypoints => CropWindow::around(s, &opt).with_context(|| format!("{}: fewer than two labelled keypoints to crop around", s.id))?,
                };
                let pts = s.joints2d.as_deref().map(|j| (j, &s.visible[..]));
                let x = if mean_hand { vec![] } else { planes(p, &img, w, pts)? };
                Ok((w, x))
            })
            .collect::<Result<_>>()?;
        let vs: Vec<Vec<f32>> = if mean_hand {
            vec![p.mean_hand(); chunk.len()]
        } else {
            let flat: Vec<f32> = prepared.iter().flat_map(|(_, x)| x.iter().copied()).collect();
            p.encode(&flat, chunk.len()).map_err(|e| anyhow!(e))?
        };
        for ((s, (w, _)), v) in chunk.iter().zip(prepared).zip(vs) {
            out.push((s.id.clone(), to_image(p.decode(&v).map_err(|e| anyhow!("{}: {e}", s.id))?, w)));
        }
        bar.inc(chunk.len() as u64);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// `wildhand predict`.
pub fn run(a: PredictArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let p = open(&a.checkpoint, &a.model, &a.device)?;
    if let Some((name, _, samples)) = a.set.list()? {
        if a.image.is_some() {
            bail!("give --image or --dataset, not both");
        }
        let ds = a.set.dataset.clone().unwrap_or_default();
        let crop = a.crop.unwrap_or(if name == DatasetName::Synth { CropArg::Whole } else { CropArg::Keypoints });
        let preds = predict_samples(&p, &samples, crop, a.mean_hand, a.report.quiet || a.report.json)?;
        let body: String = preds.iter().map(|(id, q)| serde_json::json!({"id": id, "joints2d": q.joints2d, "joints3d": q.joints3d}).to_string() + "\n").collect();
        write_atomic(&a.out, body.as_bytes())?;
        let secs = t0.elapsed().as_secs_f64();
        if a.report.json {
            println!("{}", serde_json::json!({"out": a.out, "count": preds.len(), "seconds": secs}));
        } else if !a.report.quiet {
            println!("predict: {} samples of {ds} in {secs:.1} s ({:.1}/s); wrote {}", preds.len(), preds.len() as f64 / secs, a.out.display());
        }
        return Ok(());
    }
    let path = a.image.as_ref().context("give --image (one photo) or --dataset and --root")?;
    let img = wildhand_render::load_rgb(path)?;
    let size = p.config.net.size as u32;
    let opt = CropOptions { scale: 2.2, size, mirror_left: true };
    let detected = a.keypoints.is_none() && a.bbox.is_none() && !a.whole;
    let kp = match &a.keypoints {
        Some(k) => Some(Keypoints2d::read(k)?),
        None if detected => Some(crate::detect_cmd::keypoints_for(path, &a.detector)?),
        None => None,
    };
    let vis: Vec<bool> = kp.as_ref().map(|k| k.confidence.iter().map(|&c| c > 0.0).collect()).unwrap_or_default();
    let w = match (&kp, &a.bbox) {
        (Some(k), _) => CropWindow::around_points(&k.points, &vis, k.is_left, &opt)
            .with_context(|| format!("{}: fewer than two keypoints with confidence above 0", a.keypoints.as_ref().unwrap_or(path).display()))?,
        (None, Some(b)) => {
            if b.len() != 4 || !b.iter().all(|x| x.is_finite()) || b[2] <= b[0] || b[3] <= b[1] {
                bail!("--box takes x0,y0,x1,y1 with x1 > x0 and y1 > y0");
            }
            CropWindow::around_points(&[[b[0], b[1]], [b[2], b[3]]], &[true, true], false, &opt).context("bad --box")?
        }
        (None, None) => CropWindow::whole(img.width(), img.height(), size),
    };
    let pts = kp.as_ref().map(|k| (&k.points[..], &vis[..]));
    let q = predict_one(&p, &img, w, pts, a.mean_hand).with_context(|| path.display().to_string())?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let faces: Vec<[u32; 3]> = if w.mirrored { p.faces().iter().map(|f| [f[0], f[2], f[1]]).collect() } else { p.faces().to_vec() };
    let c = &q.crop;
    let json = serde_json::json!({
        "betas": c.betas, "pose": c.pose, "rot": c.rot, "t": q.t, "s": q.s,
        "joints2d": q.joints2d, "joints3d": q.joints3d, "vertices": q.vertices,
        "is_left": w.mirrored,
        "crop": {"x0": w.x0, "y0": w.y0, "side": w.side, "size": w.size, "mirrored": w.mirrored, "t": c.t, "s": c.s},
        "units": "m",
    });
    write_atomic(&a.out.join("prediction.json"), (serde_json::to_string(&json)? + "\n").as_bytes())?;
    let mesh = Mesh { vertices: q.vertices.clone(), faces: faces.clone(), keypoints: q.joints3d.clone() };
    mesh.write(&a.out.join("mesh.obj"))?;
    mesh.write(&a.out.join("mesh.glb"))?;
    if let (true, Some(k)) = (detected, &kp) {
        let pts: Vec<[f64; 3]> = k.points.iter().zip(&k.confidence).map(|(p, c)| [p[0], p[1], *c]).collect();
        write_atomic(&a.out.join("keypoints.json"), (serde_json::json!({"hand_pts": pts, "is_left": k.is_left as u8}).to_string() + "\n").as_bytes())?;
    }
    let mut over = img.clone();
    wildhand_render::overlay::mesh_over(&mut over, &q.vertices, &faces, q.s, q.t, 0.7);
    wildhand_render::overlay::skeleton(&mut over, &q.joints2d, None, 2.0);
    wildhand_render::save_png(&over, &a.out.join("overlay.png"))?;
    let views = wildhand_render::overlay::three_views(&img, &q.vertices, &faces, q.s, q.t);
    wildhand_render::save_png(&views, &a.out.join("views.png"))?;
    let secs = t0.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", serde_json::json!({"out": a.out, "seconds": secs}));
    } else if !a.report.quiet {
        println!("predict: {} in {secs:.2} s; wrote prediction.json, mesh.obj, mesh.glb, overlay.png, views.png to {}", path.display(), a.out.display());
    }
    Ok(())
}
