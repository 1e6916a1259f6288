//! `wildhand detector fetch` and `wildhand detect`.

use crate::args::{ModelArgs, ModelsArg};
use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use std::path::{Path, PathBuf};
use wildhand_detect::{Detector, Hand, models};
use wildhand_io::write_atomic;

/// `wildhand detector ...`.
#[derive(Subcommand)]
pub enum DetectorCommand {
    /// Download the pinned mediapipe wheel (pip, from the package registry), check its
    /// hash, and extract the palm and landmark models and their licence.
    Fetch(FetchArgs),
}

/// `wildhand detector fetch`.
#[derive(Args)]
pub struct FetchArgs {
    /// Where the models go (default: $WILDHAND_MODELS or ~/.cache/wildhand/mediapipe-0.10.14).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Use this already-downloaded wheel instead of pip.
    #[arg(long)]
    wheel: Option<PathBuf>,
}

/// `wildhand detect`.
#[derive(Args)]
pub struct DetectArgs {
    /// A photo, or a folder of them (PNG or JPEG).
    #[arg(long)]
    image: PathBuf,
    /// The keypoint JSON (one photo), or a folder (<name>.json per photo). A photo with no
    /// hand gets `{"hands": []}`.
    #[arg(long)]
    out: PathBuf,
    /// At most this many hands per photo.
    #[arg(long, default_value_t = 2)]
    max_hands: usize,
    /// Also write the models' inputs and outputs (.npy) here, for the LiteRT comparison
    /// (palms from the whole image and the level-1 tiles).
    #[arg(long)]
    dump: Option<PathBuf>,
    /// Exit with status 1 when a photo has no hand, too (its file is still written); by
    /// default only a photo that cannot be read fails the run.
    #[arg(long)]
    strict: bool,
    #[command(flatten)]
    models: ModelsArg,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand detector fetch`.
pub fn fetch(a: FetchArgs) -> Result<()> {
    let dir = a.dir.unwrap_or_else(models::default_dir);
    let files = models::fetch(&dir, a.wheel.as_deref()).map_err(|e| anyhow!(e))?;
    println!("detector fetch: {} files (MediaPipe Hands models, Apache-2.0, licence in LICENSE) in {}", files.len(), dir.display());
    Ok(())
}

/// Detects hands in one image (dumping the models' tensors when asked).
pub fn detect_image(det: &Detector, path: &Path, tiles: usize, dump: Option<&Path>) -> Result<Vec<Hand>> {
    detect_rgb(det, &wildhand_io::photo::load_rgb(path)?, tiles, dump)
}

/// [`detect_image`] on a photo already decoded: the search, or the single pass with its
/// tensors written into `dump`.
fn detect_rgb(det: &Detector, img: &image::RgbImage, tiles: usize, dump: Option<&Path>) -> Result<Vec<Hand>> {
    Ok(match dump {
        Some(d) => det.detect_dumping(img, d)?,
        None => det.detect_searching(img, tiles)?,
    })
}

/// `wildhand detect --json` on one photo. Fields in the order printed.
#[derive(Serialize)]
struct PhotoSummary<'a> {
    /// How many hands were found.
    hands: usize,
    /// The keypoint file written.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// `wildhand detect --json` on a folder of photos. Fields in the order printed.
#[derive(Serialize)]
struct FolderSummary<'a> {
    /// How many photos could not be read.
    failed: usize,
    /// How many hands were found in all.
    hands: usize,
    /// How many photos the folder holds.
    images: usize,
    /// How many photos were read and held no hand.
    no_hand: usize,
    /// The keypoint files' folder.
    out: &'a Path,
    /// Wall time of the whole command.
    seconds: f64,
}

/// How `wildhand bench detector-noise` measured a noise model: the model file's
/// "measured". Fields in the order written.
#[derive(Serialize)]
struct Measured<'a> {
    /// The command line that measured it.
    command: String,
    /// The photos' error over the renders'.
    gain: f64,
    /// The errors on the annotated photos.
    photos: &'a wildhand_pipeline::noise::SetReport,
    /// The errors on the photo-like renders.
    renders: &'a wildhand_pipeline::noise::SetReport,
    /// The relative depth on the renders.
    #[serde(skip_serializing_if = "Option::is_none")]
    depth: Option<&'a wildhand_pipeline::noise::DepthReport>,
}

/// `wildhand bench detector --json`. Fields in the order printed.
#[derive(Serialize)]
struct TimesSummary<'a> {
    /// The photo timed on.
    image: &'a Path,
    /// The GEMM kernels' level, as `{:?}` prints it.
    kernels: String,
    /// The median times, one row per thread count.
    times: &'a [wildhand_detect::timing::ModelTimes],
}

fn images_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let v = wildhand_io::list_files(dir, wildhand_io::PHOTO_EXTENSIONS)?;
    if v.is_empty() {
        bail!("{}: no PNG or JPEG images in the folder", dir.display());
    }
    Ok(v)
}

/// `wildhand detect`.
pub fn detect(a: DetectArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let max_hands = crate::checks::count("--max-hands", a.max_hands, 1, 16)?;
    if !a.image.is_dir() {
        // One photo: it is decoded while the models are read.
        let (det, img) = rayon::join(|| a.models.open(), || wildhand_io::photo::load_rgb(&a.image));
        let (mut det, img) = (det?, img?);
        det.options.max_hands = max_hands;
        let hands = detect_rgb(&det, &img, a.models.tiles, a.dump.as_deref())?;
        write_atomic(&a.out, (serde_json::to_string(&wildhand_detect::json::DetectionFile::new(&hands))? + "\n").as_bytes())?;
        if a.report.json {
            println!("{}", crate::args::json_of(&PhotoSummary { hands: hands.len(), out: &a.out, seconds: t0.elapsed().as_secs_f64() })?);
        } else if !a.report.quiet && hands.is_empty() {
            println!("detect: no hand found in {} ({:.0} ms); wrote {} (no hands)", a.image.display(), t0.elapsed().as_secs_f64() * 1e3, a.out.display());
        } else if !a.report.quiet {
            println!("detect: {} hand(s) in {} ({:.0} ms); wrote {}", hands.len(), a.image.display(), t0.elapsed().as_secs_f64() * 1e3, a.out.display());
        }
        if a.strict && hands.is_empty() {
            bail!("--strict: {}: no hand found", a.image.display());
        }
        return Ok(());
    }
    let mut det = a.models.open()?;
    det.options.max_hands = max_hands;
    let files = images_in(&a.image)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    let (results, failed) = crate::batch::run(
        "detect",
        &files,
        a.report.quiet || a.report.json,
        |_, f| f.display().to_string(),
        |_, f| {
            let hands = detect_image(&det, f, a.models.tiles, None)?;
            let stem = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            write_atomic(&a.out.join(format!("{stem}.json")), (serde_json::to_string(&wildhand_detect::json::DetectionFile::new(&hands))? + "\n").as_bytes())?;
            Ok(hands.len())
        },
    )?;
    let found: usize = results.iter().flatten().sum();
    // Images read where no hand was found: answers (an empty "hands"), not failures.
    let no_hand = results.iter().flatten().filter(|&&n| n == 0).count();
    let secs = t0.elapsed().as_secs_f64();
    if a.report.json {
        println!("{}", crate::args::json_of(&FolderSummary { failed, hands: found, images: files.len(), no_hand, out: &a.out, seconds: secs })?);
    } else if !a.report.quiet {
        let none = if no_hand > 0 { format!(" ({no_hand} with no hand)") } else { String::new() };
        println!("detect: {found} hands in {} of {} images{none} in {secs:.1} s; keypoints in {}", files.len() - failed - no_hand, files.len(), a.out.display());
    }
    if failed > 0 {
        bail!("{failed} of {} images could not be read (listed above)", files.len());
    }
    if a.strict && no_hand > 0 {
        bail!("--strict: {no_hand} of {} images have no hand", files.len());
    }
    Ok(())
}

/// `wildhand bench detector-noise`.
#[derive(Args)]
pub struct BenchNoiseArgs {
    /// Photo-like renders to measure on.
    #[arg(long, default_value_t = 300)]
    count: usize,
    /// Their seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Annotated photos (image + keypoint JSON of the same name), e.g. ../shared/reference/wild.
    #[arg(long)]
    photos: Option<PathBuf>,
    /// Background photos for the renders (default: procedural textures).
    #[arg(long)]
    backgrounds: Option<PathBuf>,
    /// The chance of a dropped keypoint written into the model (the detector never drops one).
    #[arg(long, default_value_t = 0.05)]
    drop_rate: f64,
    /// Write the noise model here (JSON, as `[stream] noise_file` reads it).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the first few renders here, with their truth and detections drawn.
    #[arg(long)]
    samples: Option<PathBuf>,
    #[command(flatten)]
    detector: ModelsArg,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    report: crate::args::Report,
}

/// `wildhand bench detector-noise`: the detector's keypoint errors on photo-like renders
/// with known keypoints and on annotated photos, and the noise model they give.
pub fn bench_noise(a: BenchNoiseArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&a.drop_rate) {
        bail!("--drop-rate must be in [0, 1], not {}", a.drop_rate);
    }
    if a.count == 0 || a.count > 100_000 {
        bail!("--count must be 1 to 100000, not {}", a.count);
    }
    let det = a.detector.open()?;
    let model = wildhand_model::HandModel::<f64>::new(a.model.load()?)?;
    let bg = wildhand_render::synth::Backgrounds::from_option(a.backgrounds.as_deref())?;
    let photos = match &a.photos {
        Some(d) => wildhand_pipeline::noise::annotated_photos(d)?,
        None => vec![],
    };
    let opt = wildhand_render::photo::PhotoOptions::default();
    if let Some(dir) = &a.samples {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        for i in 0..8u64 {
            let p = wildhand_render::photo::hand_photo(&model, &bg, &opt, wildhand_model::rng::image_seed(a.seed, i))?;
            let mut img = p.image.clone();
            wildhand_render::overlay::skeleton(&mut img, &p.joints2d, None, 1.5);
            if let Some(h) = wildhand_pipeline::noise::nearest(&det, &p.image, &p.joints2d, a.detector.tiles)? {
                for q in &h {
                    wildhand_render::draw::disc(&mut img, *q, 2.0, [255, 40, 40]);
                }
            }
            wildhand_io::photo::save_png(&img, &dir.join(format!("render_{i}.png")))?;
        }
    }
    let bar = if a.report.quiet || a.report.json { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(a.count as u64) };
    bar.set_style(indicatif::ProgressStyle::with_template("detector-noise [{bar:30}] {pos}/{len} {per_sec} eta {eta}")?.progress_chars("=> "));
    let t0 = std::time::Instant::now();
    let r = wildhand_pipeline::noise::measure_detector(&det, &model, &bg, &opt, a.count, a.seed, &photos, a.detector.tiles, a.drop_rate, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let mut m = r.model.clone();
    let command = format!(
        "wildhand bench detector-noise --count {} --seed {}{}{} --drop-rate {}",
        a.count,
        a.seed,
        a.photos.as_ref().map(|p| format!(" --photos {}", p.display())).unwrap_or_default(),
        a.backgrounds.as_ref().map(|p| format!(" --backgrounds {}", p.display())).unwrap_or_default(),
        a.drop_rate
    );
    m.measured = Some(crate::args::json_of(&Measured { command, gain: r.gain, photos: &r.photos, renders: &r.renders, depth: r.depth.as_ref() })?);
    if let Some(out) = &a.out {
        wildhand_io::write_json(out, &m)?;
    }
    if a.report.json {
        println!("{}", serde_json::to_string(&r)?);
    } else if !a.report.quiet {
        println!(
            "detector-noise: renders {}/{} found, RMS {:.4} box ({:.2} px mean); photos {}/{} found, RMS {:.4} box ({:.2} px mean); gain {:.2}{}; {:.1} s{}",
            r.renders.found,
            r.renders.images,
            r.renders.rms,
            r.renders.mean_distance_px,
            r.photos.found,
            r.photos.images,
            r.photos.rms,
            r.photos.mean_distance_px,
            r.gain,
            r.depth
                .as_ref()
                .map(|d| format!("; relative depth: slope median {:.2}, {:.0}% reversed, correlation median {:.2}", d.slope_median, 100.0 * d.reversed, d.correlation_median))
                .unwrap_or_default(),
            t0.elapsed().as_secs_f64(),
            a.out.as_ref().map(|o| format!("; wrote {}", o.display())).unwrap_or_default()
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct BenchDetectorArgs {
    /// The photo to time on (it must hold a palm the single pass finds), e.g.
    /// ../shared/reference/wild/image_1.jpg.
    #[arg(long)]
    image: PathBuf,
    /// Repetitions per median.
    #[arg(long, default_value_t = 20)]
    reps: usize,
    /// Thread counts to time, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1, 2])]
    threads: Vec<usize>,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    detector: ModelsArg,
}

/// `wildhand bench detector`: the models' median times on each thread count.
pub fn bench_detector(a: BenchDetectorArgs) -> Result<()> {
    if a.reps == 0 || a.reps > 100_000 {
        bail!("--reps must be 1 to 100000, not {}", a.reps);
    }
    if let Some(t) = a.threads.iter().find(|&&t| t == 0 || t > 256) {
        bail!("--threads must be 1 to 256 each, not {t}");
    }
    let det = a.detector.open()?;
    let img = image::open(&a.image).with_context(|| format!("{}: cannot read the image", a.image.display()))?.to_rgb8();
    let rows = wildhand_detect::timing::time_models(&det, &img, &a.threads, a.reps).map_err(|e| anyhow!("{}: {e}", a.image.display()))?;
    if a.json {
        println!("{}", crate::args::json_of(&TimesSummary { image: &a.image, kernels: format!("{:?}", wildhand_detect::kernels::level()), times: &rows })?);
        return Ok(());
    }
    println!("{:>7} {:>9} {:>12} {:>10} {:>13}   (median ms of {} runs, {:?} kernels)", "threads", "palm", "landmarks", "detect", "kernel GMAC/s", a.reps, wildhand_detect::kernels::level());
    for r in &rows {
        println!("{:>7} {:>9.2} {:>12.2} {:>10.2} {:>13.1}", r.threads, r.palm_ms, r.landmark_ms, r.detect_ms, r.kernel_gmacs);
    }
    if let (Some(one), Some(two)) = (rows.iter().find(|r| r.threads == 1), rows.iter().find(|r| r.threads == 2)) {
        println!(
            "2 threads against 1: palm {:.2}x, landmarks {:.2}x faster; the GEMM kernel alone on cache-resident data {:.2}x (this machine's ceiling meanwhile)",
            one.palm_ms / two.palm_ms,
            one.landmark_ms / two.landmark_ms,
            two.kernel_gmacs / one.kernel_gmacs
        );
    }
    Ok(())
}
