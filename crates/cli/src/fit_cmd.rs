//! `wildhand fit2d` and `wildhand bench fit2d`.

use anyhow::{Context, Result, bail};
use clap::Args;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_fit::synthetic::{CaseOptions, case, case_error};
use wildhand_fit::{FitOptions, FitResult, Fitter, Observation};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::mesh_io::{Mesh, write_atomic};
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, PoseConfig, PoseSpace};

use crate::model_cmd::{ModelArgs, PoseSpaceArg};

/// Settings of the fit shared by `fit2d` and `bench fit2d`.
#[derive(Args, Clone, Debug)]
pub struct FitArgs {
    /// Rotation hypotheses spread over SO(3) (1 = start from the identity only).
    #[arg(long, default_value_t = 32)]
    hypotheses: usize,
    /// How the pose is fitted: PCA coefficients or 45 axis-angle values.
    #[arg(long, value_enum, default_value = "pca")]
    pose_space: PoseSpaceArg,
    /// PCA components fitted (1 to 45).
    #[arg(long, default_value_t = 10)]
    ncomps: usize,
    /// Weight of |beta|^2.
    #[arg(long, default_value_t = 1e4)]
    shape_weight: f64,
    /// Weight of |theta|^2.
    #[arg(long, default_value_t = 1.0)]
    pose_weight: f64,
}

impl FitArgs {
    fn options(&self) -> FitOptions {
        let space = match self.pose_space {
            PoseSpaceArg::Pca => PoseSpace::Pca(self.ncomps),
            PoseSpaceArg::AxisAngle => PoseSpace::AxisAngle,
        };
        FitOptions { pose: PoseConfig { space, flat_hand_mean: false }, shape_weight: self.shape_weight, pose_weight: self.pose_weight, hypotheses: self.hypotheses, ..Default::default() }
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
    detector: crate::detect_cmd::ModelsArg,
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
    report: crate::Report,
}

/// One input of a batch.
struct Input {
    id: String,
    keypoints: Result<Keypoints2d, String>,
}

fn read_inputs(path: &Path) -> Result<Vec<Input>> {
    if path.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("{}: cannot list the folder", path.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect();
        files.sort();
        if files.is_empty() {
            bail!("{}: no .json keypoint files in the folder", path.display());
        }
        return Ok(files
            .iter()
            .map(|f| Input { id: f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(), keypoints: Keypoints2d::read(f).map_err(|e| e.to_string()) })
            .collect());
    }
    if path.extension().is_some_and(|e| e == "jsonl") {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let mut out = vec![];
        for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let parsed = serde_json::from_str::<serde_json::Value>(line)
                .map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1))
                .and_then(|v| jsonl_keypoints(&v).map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1)));
            out.push(Input { id: format!("{:06}", n), keypoints: parsed });
        }
        return Ok(out);
    }
    Ok(vec![Input { id: String::new(), keypoints: Ok(Keypoints2d::read(path)?) }])
}

/// A `labels.jsonl` line: `joints2d` (21 x [u, v]), optional `visible` and `is_left`.
fn jsonl_keypoints(v: &serde_json::Value) -> std::result::Result<Keypoints2d, String> {
    let pts = v.get("joints2d").and_then(|p| p.as_array()).ok_or("no 'joints2d' list")?;
    let vis = v.get("visible").and_then(|p| p.as_array());
    let rows: Vec<serde_json::Value> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let c = vis.and_then(|v| v.get(i)).map_or(1.0, |c| c.as_f64().or(c.as_bool().map(|b| b as u8 as f64)).unwrap_or(0.0));
            let mut row = p.as_array().cloned().unwrap_or_default();
            row.truncate(2);
            row.push(serde_json::json!(c));
            serde_json::Value::Array(row)
        })
        .collect();
    Keypoints2d::from_json(&serde_json::json!({"hand_pts": rows, "is_left": v.get("is_left").cloned().unwrap_or(serde_json::json!(0))}))
}

/// A fit as the contract's JSON; left hands are fitted mirrored and mirrored back.
fn fit_json(r: &FitResult, is_left: bool, faces: &[[u32; 3]], seconds: f64) -> (serde_json::Value, Mesh) {
    let sx = if is_left { -1.0 } else { 1.0 };
    let j2: Vec<[f64; 2]> = r.joints2d.iter().map(|p| [sx * p[0], p[1]]).collect();
    let j3: Vec<[f64; 3]> = r.joints3d.iter().map(|p| [sx * p[0], p[1], p[2]]).collect();
    let verts: Vec<[f64; 3]> = r.vertices.iter().map(|p| [sx * p[0], p[1], p[2]]).collect();
    let faces: Vec<[u32; 3]> = if is_left { faces.iter().map(|f| [f[0], f[2], f[1]]).collect() } else { faces.to_vec() };
    let v = serde_json::json!({
        "betas": r.betas, "pose": r.pose, "rot": r.camera.rot, "t": r.camera.t, "s": r.camera.s,
        "joints2d": j2, "joints3d": j3, "vertices": verts,
        "objective": r.objective, "iterations": r.iterations,
        "is_left": is_left,
        "mirrored": is_left,
        "hypothesis": r.hypothesis,
        "seconds": seconds,
    });
    (v, Mesh { vertices: verts, faces, keypoints: j3 })
}

/// `wildhand fit2d`.
pub fn fit2d(a: Fit2dArgs) -> Result<()> {
    let start = Instant::now();
    let model = HandModel::<f64>::new(a.model.load()?)?;
    let fitter = Fitter::new(&model, a.fit.options())?;
    let (inputs, source) = match (&a.keypoints, &a.image) {
        (Some(k), _) => (read_inputs(k)?, k.clone()),
        (None, Some(img)) => (vec![Input { id: String::new(), keypoints: Ok(crate::detect_cmd::keypoints_for(img, &a.detector)?) }], img.clone()),
        (None, None) => bail!("give --keypoints or --image"),
    };
    let batch = a.keypoints.as_ref().is_some_and(|k| k.is_dir() || k.extension().is_some_and(|e| e == "jsonl"));
    let run = |k: &Keypoints2d| -> Result<(serde_json::Value, Mesh)> {
        let t = Instant::now();
        let obs: Observation = if k.is_left { k.mirrored() } else { k.clone() };
        let r = fitter.fit(&obs)?;
        Ok(fit_json(&r, k.is_left, model.faces(), t.elapsed().as_secs_f64()))
    };
    if !batch {
        let k = inputs[0].keypoints.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
        let (v, mesh) = run(k).with_context(|| format!("{}", source.display()))?;
        write_atomic(&a.out, (serde_json::to_string(&v)? + "\n").as_bytes())?;
        if let Some(m) = &a.mesh {
            mesh.write(Path::new(m))?;
        }
        if a.report.json {
            println!("{}", serde_json::json!({"out": a.out, "objective": v["objective"], "seconds": start.elapsed().as_secs_f64()}));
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
    let (results, failed) = crate::batch::run(
        "fit2d",
        &inputs,
        a.report.quiet || a.report.json,
        |_, inp| inp.id.clone(),
        |_, inp| {
            let k = inp.keypoints.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
            let (v, mesh) = run(k)?;
            write_atomic(&a.out.join(format!("{}.json", inp.id)), (serde_json::to_string(&v)? + "\n").as_bytes())?;
            if let Some(e) = &ext {
                mesh.write(&a.out.join(format!("{}.{e}", inp.id)))?;
            }
            Ok(v["objective"].as_f64().unwrap_or(f64::NAN))
        },
    )?;
    let ok: Vec<f64> = results.into_iter().flatten().collect();
    let mean = ok.iter().sum::<f64>() / ok.len().max(1) as f64;
    let secs = start.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", serde_json::json!({"out": a.out, "fitted": ok.len(), "failed": failed, "mean_objective": mean, "seconds": secs}));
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
    #[command(flatten)]
    model: ModelArgs,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

/// `wildhand bench fit2d`: accuracy and speed of the fit on synthetic keypoints.
pub fn bench_fit2d(a: BenchFit2dArgs) -> Result<()> {
    let model = HandModel::<f64>::new(a.model.load()?)?;
    let cfg = PoseConfig::default();
    let opt = CaseOptions { noise_px: a.noise, drop: a.drop, ..Default::default() };
    let mut rng = SplitMix64::new(a.seed);
    let cases: Vec<_> = (0..a.cases).map(|_| case(&model, &cfg, &opt, &mut rng)).collect();
    if let Some(p) = &a.cases_out {
        let mut s = String::new();
        for c in &cases {
            let line = serde_json::json!({
                "joints2d": c.observation.points, "visible": c.observation.confidence,
                "truth2d": c.truth2d, "truth3d": c.truth3d, "rot": c.camera.rot, "t": c.camera.t, "s": c.camera.s,
                "betas": c.betas, "pose": c.pose,
            });
            s.push_str(&line.to_string());
            s.push('\n');
        }
        write_atomic(p, s.as_bytes())?;
    }
    if !a.json {
        println!("{} synthetic cases: 320 px crops, noise {} px, {:.0}% of keypoints dropped, theta ~ U[-2,2]^10, beta ~ U[-0.03,0.03]^10, R uniform", a.cases, a.noise, a.drop * 100.0);
        println!("{:>5} {:>10} {:>10} {:>10} {:>9} {:>12} {:>12}", "hyps", "2D px", "3D mm", "basin %", "obj<=true", "fits/s 1 core", "fits/s all");
    }
    for &h in &a.hypotheses {
        let fitter = Fitter::new(&model, FitOptions { hypotheses: h, ..Default::default() })?;
        // Accuracy and speed on all cores, then speed on one core over a subset.
        let t = Instant::now();
        let fits: Vec<_> = cases.par_iter().map(|c| fitter.fit(&c.observation)).collect();
        let all = cases.len() as f64 / t.elapsed().as_secs_f64();
        let n1 = cases.len().min(100);
        let t = Instant::now();
        for c in &cases[..n1] {
            let _ = fitter.fit(&c.observation);
        }
        let one = n1 as f64 / t.elapsed().as_secs_f64();
        let (mut px, mut mm, mut basin, mut below, mut n, mut obj) = (0.0, 0.0, 0, 0, 0, 0.0);
        for (c, f) in cases.iter().zip(&fits) {
            let Ok(f) = f else { continue };
            let e = case_error(c, &f.joints2d, &f.joints3d, &f.camera.rot);
            px += e.px;
            obj += f.objective;
            mm += e.mm;
            basin += (e.rotation_deg < 30.0) as usize;
            below += (f.objective <= fitter.objective_at(&c.observation, &c.camera, &c.betas, &c.pose) * 1.001) as usize;
            n += 1;
        }
        let nf = n.max(1) as f64;
        let row = serde_json::json!({
            "hypotheses": h, "cases": n, "mean_2d_px": px / nf, "mean_3d_mm": mm / nf,
            "right_basin": basin as f64 / nf, "objective_at_most_truth": below as f64 / nf,
            "fits_per_s_one_core": one, "fits_per_s_all_cores": all, "mean_objective": obj / nf,
        });
        if a.json {
            println!("{row}");
        } else {
            println!("{h:>5} {:>10.2} {:>10.1} {:>10.1} {:>9.1} {one:>12.1} {all:>12.1}", px / nf, mm / nf, 100.0 * basin as f64 / nf, 100.0 * below as f64 / nf);
        }
    }
    Ok(())
}
