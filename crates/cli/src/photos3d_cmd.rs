//! `wildhand bench photos3d`: the whole photo path scored in 3D on photo-like renders.

use crate::args::{ModelArgs, ModelsArg, SolverArg};
use anyhow::{Result, bail};
use clap::Args;
use std::path::PathBuf;

/// `wildhand bench photos3d`.
#[derive(Args)]
pub struct BenchPhotos3dArgs {
    /// Photo-like renders to run on.
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// Their seed (choose one no setting was tuned on).
    #[arg(long, default_value_t = 2027)]
    seed: u64,
    /// Image side, pixels (the pinhole camera's focal length is the same, the default camera's).
    #[arg(long, default_value_t = 384)]
    size: usize,
    /// Background photos for the renders (default: procedural textures).
    #[arg(long)]
    backgrounds: Option<PathBuf>,
    /// The solvers to score, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "net,net-fit,fit")]
    solvers: Vec<SolverArg>,
    /// The fit's flip margin (see `wildhand_pipeline::solve::FLIP_MARGIN`; `inf`: never
    /// take the depth-mirrored reading).
    #[arg(long, default_value_t = wildhand_pipeline::solve::FLIP_MARGIN)]
    flip_margin: f64,
    /// Keep the detector's side for every hand (no second reading from the evidence).
    #[arg(long)]
    detector_side: bool,
    /// Weigh the side's evidence without the side network (the pixels' palm or back).
    #[arg(long)]
    no_appearance: bool,
    /// What the network reads of each hand, comma-separated: its keypoints (`2d`), or with
    /// the landmark model's relative depth of each (`depth`, the photo path's default).
    /// Every solver is scored with each.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "depth")]
    inputs: Vec<crate::args::InputsArg>,
    /// Place each hand by its pinhole refit alone, not as the view facing it sees it.
    #[arg(long)]
    refit_placement: bool,
    /// Annotated photos (image + keypoint JSON of the same name, e.g. ../shared/reference/wild):
    /// the side of each annotated hand, by the detector and by the default solver.
    #[arg(long)]
    photos: Option<PathBuf>,
    /// A training run (folder) of a keypoint network to score in place of the shipped one:
    /// the 2D network's place, or the depth network's if it reads depth.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Write the report here (JSON).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    detector: ModelsArg,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand bench photos3d`.
pub fn bench_photos3d(a: BenchPhotos3dArgs) -> Result<()> {
    if a.count == 0 || a.count > 100_000 {
        bail!("--count must be 1 to 100000, not {}", a.count);
    }
    if !(64..=4096).contains(&a.size) {
        bail!("--size must be 64 to 4096, not {}", a.size);
    }
    let model = wildhand_model::HandModel::<f64>::new(a.model.load()?)?;
    use wildhand_pipeline::reconstruct::Inputs;
    let solvers: Vec<wildhand_pipeline::reconstruct::Solver> = a.solvers.iter().map(|&s| s.into()).collect();
    let reads: Vec<Inputs> = a.inputs.iter().map(|&i| i.into()).collect();
    // The fit reads no network's output, so it is one way whatever the inputs.
    let mut ways: Vec<wildhand_pipeline::photos3d::Way> =
        reads.iter().flat_map(|&i| solvers.iter().map(move |&s| (s, i))).filter(|w| w.0 != wildhand_pipeline::reconstruct::Solver::Fit || w.1 == Inputs::TwoD).collect();
    if solvers.contains(&wildhand_pipeline::reconstruct::Solver::Fit) && !ways.iter().any(|w| w.0 == wildhand_pipeline::reconstruct::Solver::Fit) {
        ways.push((wildhand_pipeline::reconstruct::Solver::Fit, Inputs::TwoD));
    }
    // The stages load the depth network when any way reads depth.
    let inputs = if reads.contains(&Inputs::Depth) { Inputs::Depth } else { Inputs::TwoD };
    if a.flip_margin.is_nan() || a.flip_margin < 0.0 {
        bail!("--flip-margin must be 0 or more, not {}", a.flip_margin);
    }
    let (mut stages, det) = crate::args::stages_and_detector(&model, wildhand_pipeline::reconstruct::Solver::NetFit, inputs, &a.detector)?;
    stages.flip_margin = a.flip_margin;
    if a.detector_side {
        stages.side = None;
    }
    if a.no_appearance {
        stages.side_net = None;
    }
    stages.facing = !a.refit_placement;
    if let Some(run) = &a.checkpoint {
        let p = crate::args::open_run(run, &a.model, "cpu")?;
        if !p.keypoints_only() {
            bail!("--checkpoint {}: a network that reads images; photos3d scores the keypoint networks", run.display());
        }
        if p.reads_depth() {
            stages.depth_net = Some(p);
        } else {
            stages.net = Some(p);
        }
    }
    let bg = wildhand_render::synth::Backgrounds::from_option(a.backgrounds.as_deref())?;
    let opt = wildhand_render::photo::PhotoOptions::photo_like(a.size);
    let bar = if a.report.quiet || a.report.json { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(a.count as u64) };
    bar.set_style(indicatif::ProgressStyle::with_template("photos3d [{bar:30}] {pos}/{len} {per_sec} eta {eta}")?.progress_chars("=> "));
    let t0 = std::time::Instant::now();
    let annotated = match &a.photos {
        Some(d) => wildhand_pipeline::noise::annotated_photos(d)?,
        None => vec![],
    };
    let sides = wildhand_pipeline::photos3d::photo_sides(&stages, &det, &annotated, (wildhand_pipeline::reconstruct::Solver::NetFit, inputs), a.detector.tiles)?;
    let set = wildhand_render::photo::RenderSet { model: &model, backgrounds: &bg, options: &opt, count: a.count, seed: a.seed };
    let r = wildhand_pipeline::photos3d::run(&stages, &det, &set, &ways, a.detector.tiles, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let r = wildhand_pipeline::photos3d::Report { photos: sides, ..r };
    if !a.report.finish(a.out.as_deref(), &r)? {
        return Ok(());
    }
    let opt_mm = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    let opt_f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    println!(
        "{:<15} {:>5} {:>6} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>6} {:>6} {:>7} {:>7} {:>8}",
        "way", "hands", "side", "root med", "side ok", "side bad", "root avg", "PA-MPJPE", "PA-MPVPE", "F@5", "F@15", "z order", "z mm", "ms/hand"
    );
    for row in &r.rows {
        println!(
            "{:<15} {:>5} {:>6.3} {:>9.1} {:>9} {:>9} {:>9.1} {:>8.1} {:>8} {:>6} {:>6} {:>7.3} {:>7.1} {:>8.1}",
            row.name,
            row.hands,
            row.side_accuracy,
            row.root_mm_median,
            opt_mm(row.root_mm_median_side_right),
            opt_mm(row.root_mm_median_side_wrong),
            row.mean.root_mm,
            row.mean.pa_mpjpe_mm,
            opt_mm(row.mean.pa_mpvpe_mm),
            opt_f(row.mean.f5),
            opt_f(row.mean.f15),
            row.mean.depth_order,
            row.mean.depth_mm,
            row.ms_per_hand
        );
    }
    for p in &r.photos {
        let yes = |b: Option<bool>| b.map_or("-", |b| if b { "right" } else { "wrong" });
        println!(
            "{}: annotated hand {}; side {} by the detector, {} by reconstruct ({})",
            p.image,
            if p.found { "found" } else { "not found" },
            yes(p.detector_side_right),
            yes(p.side_right),
            p.reading.as_deref().unwrap_or("-")
        );
    }
    if let (Some(d), Some(b)) = (r.relative_depth_mm, r.relative_depth_best_scale_mm) {
        println!("the landmark model's relative depth: z error {d:.1} mm at the hand's scale, {b:.1} mm at each hand's best scale");
    }
    println!(
        "photos3d: found {} of {} renders ({} left); the detector's handedness right on {:.1}% (right hands {}, left {}); errors in mm, root-aligned in the camera's frame; {:.1} s",
        r.found,
        r.renders,
        r.left,
        100.0 * r.detector_side_accuracy,
        opt_f(r.detector_side_accuracy_right),
        opt_f(r.detector_side_accuracy_left),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
