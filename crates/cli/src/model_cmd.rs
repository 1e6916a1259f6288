//! `wildhand demo`, `wildhand model info|export` and `wildhand mesh`.

use crate::args::{ModelArgs, PoseSpaceArg};
use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use std::path::PathBuf;
use wildhand_model::mesh_io::Mesh;
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace, builtin};

/// `wildhand model ...`.
#[derive(Subcommand)]
pub enum ModelCommand {
    /// Print a model's sizes, proportions and components.
    Info {
        #[command(flatten)]
        model: ModelArgs,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the anatomy the fit holds a hand to: each finger joint's range (degrees) and
    /// rest axes, the capsules and the template's phalanx ratios.
    Anatomy {
        #[command(flatten)]
        model: ModelArgs,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write a model as .npz with MANO's keys and dtypes (readable by smplx and numpy).
    Export {
        #[command(flatten)]
        model: ModelArgs,
        /// The .npz file to write.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `wildhand mesh`.
#[derive(Args)]
pub struct MeshArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Shape coefficients, comma-separated (missing ones are zero).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    betas: Vec<f64>,
    /// Pose: PCA coefficients (up to --ncomps; missing ones are zero) or 45 axis-angle values.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pose: Vec<f64>,
    /// How --pose is given.
    #[arg(long, value_enum, default_value = "pca")]
    pose_space: PoseSpaceArg,
    /// The number of PCA components (1 to 45).
    #[arg(long, default_value_t = 10)]
    ncomps: usize,
    /// Do not add the mean pose (hands_mean): zero pose is the flat hand.
    #[arg(long)]
    flat_hand_mean: bool,
    /// MANO's global_orient: the root's axis-angle rotation about the rest-pose wrist.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    rot: Vec<f64>,
    /// The mesh file: .json, .obj, .ply or .glb.
    #[arg(long)]
    out: PathBuf,
}

/// Dispatches `wildhand model`.
pub fn model(c: ModelCommand) -> Result<()> {
    match c {
        ModelCommand::Info { model, json } => info(&model, json),
        ModelCommand::Anatomy { model, json } => anatomy(&model, json),
        ModelCommand::Export { model, out } => {
            let data = model.load()?;
            wildhand_model::save_npz(&data, &out)?;
            println!("wrote {} ({} vertices, {:?} hand)", out.display(), data.num_vertices(), data.side);
            Ok(())
        }
    }
}

/// `wildhand model anatomy --json`. Fields (here and in the records within) in the order
/// printed.
#[derive(Serialize)]
struct AnatomyRecord<'a> {
    /// The capsules checked for self-penetration.
    capsules: &'a [wildhand_model::anatomy::Capsule],
    /// Each finger joint's range and rest axes.
    joints: Vec<JointRecord>,
    /// The capsule pairs checked for overlap.
    pairs: &'a [(usize, usize)],
    /// The fit's band on the phalanx proportions.
    proportion_band: f64,
    /// The template's phalanx ratios (middle/proximal, distal/middle), thumb to little.
    template_ratios: &'a [[f64; 2]; 5],
}

/// One joint in [`AnatomyRecord`]'s "joints".
#[derive(Serialize)]
struct JointRecord {
    /// Its rest axes.
    axes: JointAxes,
    /// Its range.
    limit: wildhand_model::anatomy::JointLimit,
}

/// A joint's rest axes, in the model's frame.
#[derive(Serialize)]
struct JointAxes {
    /// The abduction axis.
    abduction: [f64; 3],
    /// The flexion axis.
    flexion: [f64; 3],
    /// The twist axis.
    twist: [f64; 3],
}

/// `wildhand model anatomy`.
fn anatomy(args: &ModelArgs, json: bool) -> Result<()> {
    use wildhand_model::anatomy::{AXES, Anatomy, LIMITS};
    let model = HandModel::<f64>::new(args.load()?)?;
    let a = Anatomy::new(&model)?;
    if json {
        let joints = LIMITS.iter().zip(a.axes()).map(|(l, ax)| JointRecord { axes: JointAxes { abduction: ax[1], flexion: ax[0], twist: ax[2] }, limit: *l }).collect();
        let record = AnatomyRecord { capsules: a.capsules(), joints, pairs: a.pairs(), proportion_band: wildhand_fit::PROPORTION_BAND, template_ratios: a.template_ratios() };
        println!("{}", crate::args::json_of(&record)?);
        return Ok(());
    }
    println!("joint ranges, degrees (sources: wildhand_model::anatomy)");
    println!("{:<12} {:>14} {:>14} {:>14}", "joint", AXES[0], AXES[1], AXES[2]);
    for l in &LIMITS {
        let r = l.ranges().map(|r| format!("{:.0}..{:.0}", r[0], r[1]));
        println!("{:<12} {:>14} {:>14} {:>14}", l.anatomical, r[0], r[1], r[2]);
    }
    let caps = a.capsules();
    println!("{} capsules (radius mm: {}), {} pairs checked for overlap", caps.len(), caps.iter().map(|c| format!("{:.1}", c.radius * 1000.0)).collect::<Vec<_>>().join(" "), a.pairs().len());
    println!("template phalanx ratios (middle/proximal, distal/middle), thumb to little: {}", a.template_ratios().iter().map(|r| format!("{:.2}/{:.2}", r[0], r[1])).collect::<Vec<_>>().join(" "));
    Ok(())
}

fn info(args: &ModelArgs, json: bool) -> Result<()> {
    let data = args.load()?;
    let source = args.model.as_ref().map_or("built-in (licence-free)".to_string(), |p| p.display().to_string());
    let v = wildhand_model::info::ModelInfo::of(&data, source.clone(), args.model.is_none().then_some(&builtin::SHAPE_NAMES[..]))?;
    let (length, breadth, correctives) = (v.wrist_to_middle_tip_m, v.index_to_little_knuckles_m, v.nonzero_pose_correctives);
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("model:       {source}");
        println!("side:        {:?}", data.side);
        println!("mesh:        {} vertices, {} faces", data.num_vertices(), data.faces.len());
        println!("joints:      16 (MANO order) + 5 fingertips = 21 keypoints (OpenPose order)");
        println!("fingertips:  {:?} (thumb, index, middle, ring, little)", data.tips);
        println!("shape:       {} components", data.num_betas);
        println!("pose:        45 PCA components over 45 axis-angle values; correctives: {correctives} non-zero");
        println!("size:        wrist to middle fingertip {:.1} mm; index to little knuckle centres {:.1} mm", length * 1e3, breadth * 1e3);
        if args.model.is_none() {
            for (i, n) in builtin::SHAPE_NAMES.iter().enumerate() {
                println!("  beta[{i}]: {n}");
            }
        }
    }
    Ok(())
}

/// Pads `values` with zeros to `n`, refusing more than `n`.
fn padded(name: &str, values: &[f64], n: usize) -> Result<Vec<f64>> {
    if values.len() > n {
        bail!("--{name} has {} values; at most {n} are allowed", values.len());
    }
    if let Some(x) = values.iter().find(|x| !x.is_finite()) {
        bail!("--{name} holds {x}, which is not a finite number");
    }
    let mut v = values.to_vec();
    v.resize(n, 0.0);
    Ok(v)
}

/// `wildhand mesh`.
pub fn mesh(a: MeshArgs) -> Result<()> {
    // Shape coefficients are in the model's standard deviations; poses in radians.
    crate::checks::values("--betas", &a.betas, 100.0)?;
    crate::checks::values("--pose", &a.pose, 100.0)?;
    crate::checks::values("--rot", &a.rot, 100.0)?;
    wildhand_model::mesh_io::Mesh::check_format(&a.out)?;
    let data = a.model.load()?;
    let model = HandModel::<f64>::new(data)?;
    let space = match a.pose_space {
        PoseSpaceArg::Pca => PoseSpace::Pca(a.ncomps),
        PoseSpaceArg::AxisAngle => PoseSpace::AxisAngle,
    };
    let cfg = PoseConfig { space, flat_hand_mean: a.flat_hand_mean };
    cfg.validate()?;
    if a.pose_space == PoseSpaceArg::AxisAngle && !a.pose.is_empty() && a.pose.len() != 45 {
        bail!("--pose has {} values; axis-angle pose needs 45 (15 joints x 3)", a.pose.len());
    }
    if !a.rot.is_empty() && a.rot.len() != 3 {
        bail!("--rot has {} values; it needs 3 (an axis-angle vector)", a.rot.len());
    }
    let betas = padded("betas", &a.betas, model.num_betas())?;
    let pose = padded("pose", &a.pose, space.len())?;
    let rot = padded("rot", &a.rot, 3)?;
    let out = model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &rot })?;
    Mesh::from_flat(&out.vertices, model.faces(), &out.keypoints).write(&a.out)?;
    println!("wrote {} ({} vertices)", a.out.display(), model.num_vertices());
    Ok(())
}
