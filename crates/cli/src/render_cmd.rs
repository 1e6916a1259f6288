//! `wildhand render`: a mesh drawn over an image or a plain background.

use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::PathBuf;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rotation::{mat_vec, rodrigues};
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace};
use wildhand_render::overlay::{mesh_over, skeleton, three_views};

use crate::args::{ModelArgs, PoseSpaceArg};

/// `wildhand render`.
#[derive(Args)]
pub struct RenderArgs {
    /// A `fit2d` or `predict` output, or a `mesh` JSON, to draw (else the model posed from
    /// --betas, --pose and --rot, framed to fill the image).
    #[arg(long)]
    input: Option<PathBuf>,
    /// The image to draw over (else a plain background of --size).
    #[arg(long)]
    image: Option<PathBuf>,
    /// Side of the plain background, pixels.
    #[arg(long, default_value_t = 320)]
    size: u32,
    /// Keypoints to draw as a skeleton (CMU or OpenPose JSON); a fit's own joints2d are
    /// drawn when none are given.
    #[arg(long)]
    keypoints: Option<PathBuf>,
    /// Add the hand from behind and from the side (the paper's Figure 8 columns).
    #[arg(long)]
    views: bool,
    /// Shape coefficients (without --input).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    betas: Vec<f64>,
    /// Pose (without --input): PCA coefficients or 45 axis-angle values.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pose: Vec<f64>,
    /// How --pose is given.
    #[arg(long, value_enum, default_value = "pca")]
    pose_space: PoseSpaceArg,
    /// The camera rotation R (axis-angle; without --input).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    rot: Vec<f64>,
    #[command(flatten)]
    model: ModelArgs,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

fn points3(v: &serde_json::Value, key: &str) -> Option<Vec<[f64; 3]>> {
    v.get(key)?
        .as_array()?
        .iter()
        .map(|p| {
            let a = p.as_array()?;
            Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?, a.get(2)?.as_f64()?])
        })
        .collect()
}

/// `wildhand render`.
pub fn render(a: RenderArgs) -> Result<()> {
    crate::checks::count("--size", a.size as usize, 16, 8192)?;
    crate::checks::extension("--out", &a.out, "png")?;
    crate::checks::values("--betas", &a.betas, 100.0)?;
    crate::checks::values("--pose", &a.pose, 100.0)?;
    crate::checks::values("--rot", &a.rot, 100.0)?;
    let model = HandModel::<f64>::new(a.model.load()?)?;
    let mut img = match &a.image {
        Some(p) => wildhand_io::photo::load_rgb(p)?,
        None => image::RgbImage::from_pixel(a.size, a.size, image::Rgb([235, 235, 235])),
    };
    let (w, h) = (img.width() as f64, img.height() as f64);
    let mut faces = model.faces().to_vec();
    let mut fit_joints2d: Option<Vec<[f64; 2]>> = None;
    // Vertices in camera space and the weak-perspective s, t that place them.
    let (verts, s, t) = match &a.input {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", p.display()))?;
            let verts = points3(&v, "vertices").with_context(|| format!("{}: no 'vertices' list of [x, y, z]", p.display()))?;
            if let Some(f) = v.get("faces").and_then(|f| serde_json::from_value::<Vec<[u32; 3]>>(f.clone()).ok()) {
                faces = f;
            } else if v.get("mirrored").or(v.get("is_left")).and_then(|x| x.as_bool()) == Some(true) {
                // A hand solved mirrored (the record says so; older records said is_left).
                faces.iter_mut().for_each(|f| f.swap(1, 2));
            }
            if verts.len() != model.num_vertices() && v.get("faces").is_none() {
                bail!("{}: {} vertices, but the model has {}", p.display(), verts.len(), model.num_vertices());
            }
            fit_joints2d = v.get("joints2d").and_then(|j| serde_json::from_value(j.clone()).ok());
            match (v.get("s").and_then(|x| x.as_f64()), v.get("t").and_then(|x| serde_json::from_value::<[f64; 2]>(x.clone()).ok())) {
                (Some(s), Some(t)) => (verts, s, t),
                _ => fit_to_image(verts, w, h),
            }
        }
        None => {
            let space = match a.pose_space {
                PoseSpaceArg::Pca => PoseSpace::Pca(a.pose.len().clamp(1, 45)),
                PoseSpaceArg::AxisAngle => PoseSpace::AxisAngle,
            };
            let mut pose = a.pose.clone();
            pose.resize(space.len(), 0.0);
            let mut betas = a.betas.clone();
            if betas.len() > model.num_betas() {
                bail!("--betas has {} values; the model has {}", betas.len(), model.num_betas());
            }
            betas.resize(model.num_betas(), 0.0);
            let rot: [f64; 3] = match a.rot.len() {
                0 => [0.0; 3],
                3 => [a.rot[0], a.rot[1], a.rot[2]],
                n => bail!("--rot has {n} values; it needs 3"),
            };
            let out = model.forward(&PoseConfig { space, flat_hand_mean: false }, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
            let rm = rodrigues(&rot);
            fit_to_image(out.vertices.chunks_exact(3).map(|c| mat_vec(&rm, &[c[0], c[1], c[2]])).collect(), w, h)
        }
    };
    let result = if a.views {
        three_views(&img, &verts, &faces, s, t)
    } else {
        mesh_over(&mut img, &verts, &faces, s, t, 0.7);
        img
    };
    let mut result = result;
    let kp = match &a.keypoints {
        Some(p) => {
            let k = Keypoints2d::read(p)?;
            Some((k.points.to_vec(), k.confidence.iter().map(|&c| c > 0.0).collect::<Vec<_>>()))
        }
        None => fit_joints2d.map(|j| (j, vec![true; 21])),
    };
    if let Some((pts, vis)) = kp {
        // Draw on the first panel only (the image itself).
        let mut first = image::imageops::crop_imm(&result, 0, 0, w as u32, h as u32).to_image();
        // Line width from the hand's size in the image, not the image's.
        let (lo, hi) = pts.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
        let hand = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        skeleton(&mut first, &pts, Some(&vis), (hand / 60.0).clamp(1.0, 6.0));
        image::imageops::replace(&mut result, &first, 0, 0);
    }
    wildhand_io::photo::save_png(&result, &a.out)?;
    println!("wrote {}", a.out.display());
    Ok(())
}

/// Frames camera-space vertices to fill 80% of a `w x h` image.
fn fit_to_image(verts: Vec<[f64; 3]>, w: f64, h: f64) -> (Vec<[f64; 3]>, f64, [f64; 2]) {
    let (lo, hi) = verts.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let s = 0.8 * (w / (hi[0] - lo[0]).max(1e-9)).min(h / (hi[1] - lo[1]).max(1e-9));
    let t = [w / 2.0 - s * (lo[0] + hi[0]) / 2.0, h / 2.0 - s * (lo[1] + hi[1]) / 2.0];
    (verts, s, t)
}
