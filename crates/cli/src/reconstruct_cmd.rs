//! `wildhand reconstruct`: the main job. A photo (or a folder of them) to every hand in
//! it, with its mesh, its place in the camera's frame and pictures; a thin driver over
//! [`wildhand_pipeline::reconstruct`].

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wildhand_eval::files::Benchmark;
use wildhand_io::write_atomic;
use wildhand_pipeline::photo::{PageMaker, PhotoJob, PhotoOptions, folder_for, photo_inputs};
use wildhand_pipeline::reconstruct::{Pick, Scene};

/// `wildhand reconstruct`.
#[derive(Args)]
pub struct ReconstructArgs {
    /// A photo (PNG or JPEG), or a folder of them; with --dataset, the data set's folder.
    pub input: PathBuf,
    /// The input is this benchmark's folder (freihand or ho3d): every sample's hand is
    /// reconstructed with the sample's own intrinsics, and `--out` gets the `pred.json` the
    /// benchmark's official evaluator takes (`wildhand eval` scores it).
    #[arg(long)]
    pub dataset: Option<String>,
    /// With --dataset: train or test (FreiHAND's and HO3D's evaluation set).
    #[arg(long, default_value = "test", requires = "dataset")]
    pub split: String,
    /// The output folder: hands.json, hand_K.obj, hand_K.glb, overlay.png, views.png (one
    /// sub-folder per photo for a folder). A photo with no hand gets hands.json with no
    /// hands and overlay.png (the photo, nothing drawn).
    #[arg(long, default_value = "out/reconstruct")]
    pub out: PathBuf,
    /// At most this many hands per photo.
    #[arg(long, default_value_t = PhotoOptions::default().max_hands)]
    pub max_hands: usize,
    /// Only the K-th hand found (from 1, most confident palm first).
    #[arg(long, conflicts_with = "bbox")]
    pub hand: Option<usize>,
    /// Only the hand whose keypoints overlap this box most: "X0,Y0,X1,Y1" in pixels.
    #[arg(long = "box", allow_hyphen_values = true)]
    pub bbox: Option<String>,
    /// How each hand is solved from its keypoints.
    #[arg(long, value_enum, default_value_t = PhotoOptions::default().solver.into())]
    pub solver: crate::args::SolverArg,
    /// What the network reads of each detected hand: its keypoints (`2d`), or with the
    /// landmark model's relative depth of each (`depth`).
    #[arg(long, value_enum, default_value_t = PhotoOptions::default().inputs.into())]
    pub inputs: crate::args::InputsArg,
    /// The camera's focal length in pixels (else the photo's EXIF 35 mm equivalent, else a
    /// 53.13-degree field of view across the longer side: the focal length is that side).
    #[arg(long, allow_hyphen_values = true)]
    pub focal: Option<f64>,
    /// The principal point "CX,CY" in pixels (default: the image's centre).
    #[arg(long, allow_hyphen_values = true)]
    pub principal: Option<String>,
    /// The longer side of overlay.png (views.png panels are half this).
    #[arg(long, default_value_t = PhotoOptions::default().size)]
    pub size: u32,
    /// Also write index.html: one self-contained page with the photo and its hands in 3D
    /// over it, to turn and zoom in a browser, and each hand's record (for a folder, one per
    /// photo and an index.html linking them).
    #[arg(long)]
    pub html: bool,
    /// Exit with status 1 when a photo has no hand, too (its files are still written); by
    /// default only a photo that cannot be read or solved fails the run.
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub detector: crate::args::ModelsArg,
    #[command(flatten)]
    pub report: crate::args::Report,
}

/// One photo's outputs, written into its folder.
struct Written {
    /// The scene.
    scene: Scene,
    /// The files, relative to the folder.
    files: Vec<String>,
}

/// `wildhand reconstruct --json` on photos. Fields in the order printed.
#[derive(Serialize)]
struct PhotosSummary<'a> {
    /// How many photos could not be read or reconstructed.
    failed: usize,
    /// How many hands were reconstructed in all.
    hands: usize,
    /// How many photos were read and held no hand.
    no_hand: usize,
    /// The output folder.
    out: &'a Path,
    /// How many photos were given.
    photos: usize,
    /// Each photo done, in order.
    results: Vec<PhotoResult<'a>>,
    /// Wall time of the whole command.
    seconds: f64,
}

/// One photo done, in [`PhotosSummary`]'s "results". Fields in the order printed.
#[derive(Serialize)]
struct PhotoResult<'a> {
    /// The files written, relative to its folder.
    files: &'a [String],
    /// How many hands it holds.
    hands: usize,
    /// The photo, as its scene names it.
    image: &'a str,
}

/// `wildhand reconstruct --dataset --json`. Fields in the order printed.
#[derive(Serialize)]
struct DatasetSummary<'a> {
    /// How many samples had no hand (written as zeros).
    missing: usize,
    /// The prediction file written.
    out: &'a Path,
    /// How many samples the split holds.
    samples: usize,
    /// Wall time of the whole command.
    seconds: f64,
}

/// The job's options from the flags; errors name the flag.
fn options(a: &ReconstructArgs) -> Result<PhotoOptions> {
    let pick = match (a.hand, &a.bbox) {
        (Some(k), _) => Pick::Hand(k),
        (None, Some(b)) => {
            let v = crate::checks::numbers("--box", b, 4)?;
            Pick::Box([v[0], v[1], v[2], v[3]])
        }
        (None, None) => Pick::All,
    };
    let principal = a.principal.as_deref().map(|p| crate::checks::numbers("--principal", p, 2)).transpose()?.map(|v| [v[0], v[1]]);
    let o = PhotoOptions { max_hands: a.max_hands, pick, solver: a.solver.into(), inputs: a.inputs.into(), focal: a.focal, principal, tiles: a.detector.tiles, size: a.size };
    o.check().map_err(crate::args::flag_setting)?;
    Ok(o)
}

/// Reconstructs one photo into `dir`, printing its hands' warnings.
fn one(job: &PhotoJob, path: &Path, dir: &Path, html: bool) -> Result<Written> {
    let page: Option<&PageMaker> = if html { Some(&wildhand_report::photo_page_maker) } else { None };
    let (scene, files) = job.reconstruct_into(path, dir, page).map_err(crate::args::flag_setting)?;
    for (k, h) in scene.hands.iter().enumerate() {
        crate::args::warn_hand(&format!("{} hand {}", scene.image, k + 1), h);
    }
    Ok(Written { scene, files })
}

/// `wildhand reconstruct --dataset freihand|ho3d`: every sample's hand, by the sample's
/// intrinsics, into the benchmark's `pred.json` (one entry per sample, in the set's order; a
/// sample whose hand is not found gets zeros, as the evaluator needs an entry for each).
fn on_dataset(a: &ReconstructArgs, st: &PhotoOptions, name: &str, t0: Instant) -> Result<()> {
    use wildhand_data::DatasetName;
    let set: DatasetName = name.parse()?;
    if !matches!(set, DatasetName::FreiHand | DatasetName::Ho3d) {
        bail!("--dataset: reconstruct writes pred.json for freihand and ho3d, not {name}");
    }
    let samples = wildhand_data::list(set, &a.input, a.split.parse()?)?;
    if samples.is_empty() {
        bail!("{}: no samples in the {name} {} split", a.input.display(), a.split);
    }
    let (stages, mut det) = crate::args::stages_and_detector(wildhand_pipeline::reconstruct::builtin_right()?, st.solver, st.inputs, &a.detector)?;
    det.options.max_hands = 1;
    let model = stages.model;
    let (results, failed) = crate::batch::run(
        "reconstruct",
        &samples,
        a.report.quiet || a.report.json,
        |_, s| s.id.clone(),
        |_, s| {
            let [fx, fy, cx, cy] = s.intrinsics.with_context(|| format!("{}: no intrinsics", s.id))?;
            let img = wildhand_io::photo::load_photo(&s.image)?.image;
            let hands = det.detect_searching(&img, a.detector.tiles).map_err(|e| anyhow::anyhow!("{}: detector: {e}", s.image.display()))?;
            let mut found = wildhand_pipeline::reconstruct::Found::from(hands.first().with_context(|| format!("{}: the detector found no hand", s.image.display()))?);
            // The data set knows the hand's side; neither the detector's guess nor the side
            // decision (which needs the evidence) overrules it.
            found.keypoints.is_left = s.is_left;
            found.evidence = None;
            let cam = wildhand_model::camera::Pinhole { focal: (fx + fy) / 2.0, principal: [cx, cy] };
            let scene = wildhand_pipeline::reconstruct::reconstruct(&stages, &[found], st.solver, cam, wildhand_pipeline::hand::FocalFrom::Flag, s.id.clone(), (img.width(), img.height()))?;
            let c = scene.hands.first().and_then(|h| h.camera.clone()).with_context(|| format!("{}: the hand could not be placed", s.id))?;
            Ok((c.joints3d, c.vertices))
        },
    )?;
    let bench = if set == DatasetName::Ho3d { Benchmark::Ho3d } else { Benchmark::FreiHand };
    let pred = bench.pred_file(results, model.num_vertices());
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let path = a.out.join("pred.json");
    write_atomic(&path, serde_json::to_string(&pred)?.as_bytes())?;
    let secs = t0.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", crate::args::json_of(&DatasetSummary { missing: failed, out: &path, samples: samples.len(), seconds: secs })?);
    } else if !a.report.quiet {
        println!("reconstruct: {} of {} {name} samples in {secs:.1} s ({failed} without a hand, written as zeros); wrote {}", samples.len() - failed, samples.len(), path.display());
    }
    Ok(())
}

/// `wildhand reconstruct`.
pub fn run(a: ReconstructArgs) -> Result<()> {
    let t0 = Instant::now();
    let st = options(&a)?;
    if let Some(name) = &a.dataset {
        return on_dataset(&a, &st, name, t0);
    }
    let (photos, folder) = photo_inputs(&a.input)?;
    let (stages, det) = crate::args::stages_and_detector(wildhand_pipeline::reconstruct::builtin_right()?, st.solver, st.inputs, &a.detector)?;
    let job = PhotoJob::with(stages, det, st);
    let results: Vec<Option<Written>>;
    let mut failed = 0;
    if folder {
        (results, failed) = crate::batch::run("reconstruct", &photos, a.report.quiet || a.report.json, |_, p| p.display().to_string(), |_, p| one(&job, p, &folder_for(&a.out, p), a.html))?;
        if a.html {
            let entries: Vec<(String, String, Option<usize>)> = photos
                .iter()
                .zip(&results)
                .map(|(p, w)| {
                    let stem = p.file_stem().unwrap_or_default().to_string_lossy().into_owned();
                    (p.file_name().unwrap_or_default().to_string_lossy().into_owned(), format!("{stem}/index.html"), w.as_ref().map(|w| w.scene.hands.len()))
                })
                .collect();
            let page = wildhand_report::index_page(&format!("wildhand: {}", a.input.display()), &entries);
            write_atomic(&a.out.join("index.html"), page.as_bytes())?;
        }
    } else {
        results = vec![Some(one(&job, &photos[0], &a.out, a.html)?)];
    }
    let done: Vec<&Written> = results.iter().flatten().collect();
    let hands: usize = done.iter().map(|w| w.scene.hands.len()).sum();
    // Photos read and looked at, where the detector found no hand: answers, not failures.
    let no_hand = done.iter().filter(|w| w.scene.hands.is_empty()).count();
    let secs = t0.elapsed().as_secs_f64();
    if a.report.json {
        let per = done.iter().map(|w| PhotoResult { files: &w.files, hands: w.scene.hands.len(), image: &w.scene.image }).collect();
        println!("{}", crate::args::json_of(&PhotosSummary { failed, hands, no_hand, out: &a.out, photos: photos.len(), results: per, seconds: secs })?);
    } else if !a.report.quiet {
        if let (false, Some(w)) = (folder, done.first().filter(|w| w.scene.hands.is_empty())) {
            println!("reconstruct: no hand found in {}; {secs:.2} s; wrote {} (no hands) in {}", a.input.display(), w.files.join(", "), a.out.display());
        } else if let (false, Some(w)) = (folder, done.first()) {
            let sides: Vec<String> = w
                .scene
                .hands
                .iter()
                .enumerate()
                .map(|(k, h)| format!("{} ({:.2} m away)", wildhand_pipeline::reconstruct::label(k, h), h.camera.as_ref().map_or(f64::NAN, |c| c.translation[2])))
                .collect();
            println!("reconstruct: {} hand(s) in {}: {}; {secs:.2} s; wrote {} in {}", w.scene.hands.len(), a.input.display(), sides.join(", "), w.files.join(", "), a.out.display());
        } else {
            for w in done.iter().filter(|w| w.scene.hands.is_empty()) {
                eprintln!("reconstruct: {}: no hand found", w.scene.image);
            }
            let none = if no_hand > 0 { format!(" ({no_hand} with no hand)") } else { String::new() };
            println!("reconstruct: {hands} hand(s) in {} of {} photos{none} in {secs:.1} s; one folder per photo in {}", done.len() - no_hand, photos.len(), a.out.display());
        }
    }
    if failed > 0 {
        bail!("{failed} of {} photos could not be reconstructed (listed above)", photos.len());
    }
    if a.strict && no_hand > 0 {
        if folder {
            bail!("--strict: {no_hand} of {} photos have no hand", photos.len());
        }
        bail!("--strict: {}: the detector found no hand", a.input.display());
    }
    Ok(())
}
