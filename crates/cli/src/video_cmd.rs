//! `wildhand video` and `wildhand clip`: thin drivers over [`wildhand_video`].

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_video::clip::{ClipPath, TruthFrame};
use wildhand_video::filter::OneEuroSettings;
use wildhand_video::run::{Mode, Settings};
use wildhand_video::{Outputs, Summary};

/// `wildhand video`.
#[derive(Args)]
pub struct VideoArgs {
    /// The clip (any format ffmpeg reads: mp4, mov, webm, ...) or a folder of PNG/JPEG frames.
    #[arg(long)]
    pub input: PathBuf,
    /// The output folder: frames.jsonl, overlay.mp4, hand_K.glb (summary.json with --json).
    #[arg(long, default_value = "out/video")]
    pub out: PathBuf,
    /// Frames per second of a folder of frames (a clip's own rate otherwise).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Treat every frame as a new photo (no tracking, smoothing or warm start): the baseline.
    #[arg(long)]
    pub per_frame: bool,
    /// At most this many hands.
    #[arg(long, default_value_t = 2)]
    pub max_hands: usize,
    /// While fewer than --max-hands hands are tracked, look for new ones every this many
    /// frames (and at once when one is lost).
    #[arg(long, default_value_t = 10)]
    pub redetect_every: usize,
    /// The 2D keypoints' One-Euro filter: its cutoff at rest (Hz; lower is smoother when
    /// still).
    #[arg(long, default_value_t = wildhand_video::run::KEYPOINT_FILTER.min_cutoff)]
    pub min_cutoff: f64,
    /// The 2D keypoints' One-Euro filter: how its cutoff rises with speed (per hand size a
    /// second; higher lags less).
    #[arg(long, default_value_t = wildhand_video::run::KEYPOINT_FILTER.beta)]
    pub beta: f64,
    /// The hand parameters' One-Euro filter: its cutoff at rest (Hz).
    #[arg(long, default_value_t = wildhand_video::run::PARAM_FILTER.min_cutoff)]
    pub param_min_cutoff: f64,
    /// The hand parameters' One-Euro filter: how its cutoff rises with speed.
    #[arg(long, default_value_t = wildhand_video::run::PARAM_FILTER.beta)]
    pub param_beta: f64,
    /// No smoothing (tracking and warm starts stay).
    #[arg(long)]
    pub no_smooth: bool,
    /// The most dogleg iterations of a tracked frame's fit (warm-started from the frame before).
    #[arg(long, default_value_t = 8)]
    pub iterations: usize,
    /// How a new hand (and, with --per-frame, every hand) is solved.
    #[arg(long, value_enum, default_value = "net-fit")]
    pub solver: crate::args::SolverArg,
    /// The camera's focal length in pixels (default: a 53.13-degree field of view across the
    /// longer side).
    #[arg(long)]
    pub focal: Option<f64>,
    /// Score the answers against this truth (a clip's truth.jsonl from `wildhand clip`).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// No overlay clip.
    #[arg(long)]
    pub no_overlay: bool,
    /// No animated GLB.
    #[arg(long)]
    pub no_glb: bool,
    /// The most keys an animated GLB holds (longer tracks are sampled evenly).
    #[arg(long, default_value_t = 600)]
    pub glb_max_keys: usize,
    #[command(flatten)]
    pub detector: crate::args::ModelsArg,
    #[command(flatten)]
    pub report: crate::args::Report,
}

/// `wildhand clip`.
#[derive(Args)]
pub struct ClipArgs {
    /// The photo (PNG or JPEG).
    #[arg(long, required_unless_present = "render", conflicts_with = "render")]
    pub photo: Option<PathBuf>,
    /// Its hands' keypoints (CMU hand_labels or OpenPose JSON); repeat for several hands.
    #[arg(long, required_unless_present = "render")]
    pub keypoints: Vec<PathBuf>,
    /// Render the clip instead: the photo-like renders' hand (half the seeds a left hand)
    /// moving through a key pose, rotation and place every --segment seconds, with every
    /// frame's true keypoints in 2D and in the camera's frame (the pinhole camera whose
    /// focal length is the longer side, `video`'s default).
    #[arg(long)]
    pub render: bool,
    /// With --render: seconds from one key pose to the next (half of it is twice as fast).
    #[arg(long, default_value_t = 1.0, requires = "render")]
    pub segment: f64,
    /// With --render: background photos (default: procedural textures).
    #[arg(long, requires = "render")]
    pub backgrounds: Option<PathBuf>,
    /// The clip: .mp4 (through ffmpeg), or a folder for PNG frames.
    #[arg(long)]
    pub out: PathBuf,
    /// The truth file (default: truth.jsonl beside the clip).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Frames.
    #[arg(long, default_value_t = 90)]
    pub frames: usize,
    /// Frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// The clip's size, WxH.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// The window's base height over the hands' box side.
    #[arg(long, default_value_t = 3.0)]
    pub zoom: f64,
    /// The window centre's swing "X,Y", as shares of the window's height.
    #[arg(long, default_value = "0.2,0.12")]
    pub pan: String,
    /// The window's size swings by exp(+-this).
    #[arg(long, default_value_t = 0.2)]
    pub zoom_swing: f64,
    /// The periods of the x swing, the y swing and the zoom, "PX,PY,PZ" seconds.
    #[arg(long, default_value = "4,3,5")]
    pub periods: String,
    /// Seeds the three phases (the same seed, the same path); 0 gives phases 0, 1, 2.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub report: crate::args::Report,
}

fn settings(a: &VideoArgs) -> Settings {
    Settings {
        mode: if a.per_frame { Mode::PerFrame } else { Mode::Track },
        max_hands: a.max_hands,
        redetect_every: a.redetect_every,
        keypoints: OneEuroSettings { min_cutoff: a.min_cutoff, beta: a.beta, ..wildhand_video::run::KEYPOINT_FILTER },
        params: OneEuroSettings { min_cutoff: a.param_min_cutoff, beta: a.param_beta, ..wildhand_video::run::PARAM_FILTER },
        smooth: !a.no_smooth,
        iterations: a.iterations,
        solver: a.solver.into(),
        focal: a.focal,
        ..Settings::default()
    }
}

/// `wildhand video`.
pub fn video(a: VideoArgs) -> Result<()> {
    let st = settings(&a);
    st.check().map_err(crate::args::flagged)?;
    if let Some(f) = a.fps
        && !(f.is_finite() && f > 0.0 && f <= 1000.0)
    {
        bail!("--fps must be a positive number up to 1000, not {f}");
    }
    let truth = a.truth.as_deref().map(wildhand_video::clip::read_truth).transpose()?;
    let quiet = a.report.quiet || a.report.json;
    let det = a.detector.open_or_fetch(quiet)?;
    let frames = wildhand_video::io::Frames::open(&a.input, a.fps)?;
    let info = frames.info;
    if let (Some(t), Some(n)) = (&truth, info.frames)
        && t.len() != n
    {
        bail!("{}: {} truth frames for a clip of {n}", a.truth.as_ref().map(|p| p.display().to_string()).unwrap_or_default(), t.len());
    }
    let stages = wildhand_pipeline::reconstruct::Stages::shipped(st.solver)?;
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { info.frames.map(|n| indicatif::ProgressBar::new(n as u64)).unwrap_or_else(indicatif::ProgressBar::new_spinner) };
    bar.set_style(indicatif::ProgressStyle::with_template("video {bar:30} {pos}/{len} frames {per_sec} {eta}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
    let outputs = Outputs { overlay: !a.no_overlay, glb: !a.no_glb, glb_max_keys: a.glb_max_keys };
    let summary = wildhand_video::process(&stages, &det, frames, &st, &a.out, outputs, truth.as_deref(), &|n| bar.set_position(n as u64)).with_context(|| format!("{}", a.input.display()))?;
    bar.finish_and_clear();
    if a.report.json {
        let file = wildhand_video::SummaryFile { height: info.height, input: a.input.clone(), out: a.out.clone(), settings: st, summary, width: info.width };
        wildhand_io::write_json(&a.out.join("summary.json"), &file)?;
        println!("{}", serde_json::to_string(&file)?);
    } else if !a.report.quiet {
        print_scores(&summary);
        println!("{}", summary_line(&summary, info.width, info.height, &a.out));
    }
    Ok(())
}

fn print_scores(s: &Summary) {
    for h in s.scores.iter().flatten() {
        println!(
            "hand {}: matched {}/{} frames; keypoints {:.2} px error, acceleration {:.3} px/frame^2 (its error {:.3}); model {:.2} px, {:.3} ({:.3}); the truth's own acceleration {:.3}",
            h.hand + 1,
            h.matched,
            h.frames,
            h.keypoints.error_px,
            h.keypoints.accel_px,
            h.keypoints.accel_error_px,
            h.model.error_px,
            h.model.accel_px,
            h.model.accel_error_px,
            h.truth_accel_px
        );
        if let Some(m) = &h.model3d {
            println!(
                "hand {} in 3D ({} frames, camera frame): root-aligned {:.1} mm, PA-MPJPE {:.1} mm; acceleration {:.2} mm/frame^2 (its error {:.2}); the truth's own {:.2}",
                h.hand + 1,
                m.frames,
                m.root_aligned_mm,
                m.pa_mpjpe_mm,
                m.accel_mm,
                m.accel_error_mm,
                m.truth_accel_mm
            );
        }
    }
}

/// The one-line summary: frames, hands, speed and what bounds it, dropped frames, the files.
fn summary_line(s: &Summary, w: u32, h: u32, out: &std::path::Path) -> String {
    let ms = |x: f64| 1e3 * x / s.frames.max(1) as f64;
    format!(
        "video: {} frames ({w}x{h}), {} hand(s) tracked over {} hand-frames, {} frame(s) without a hand, {} dropped; {:.1} frames/s ({:.1} ms a frame: landmarks {:.1}, palm {:.1}, fit {:.1}, place {:.1}, waiting for the decoder {:.1}; overlay {:.1} on the writer's thread); {} in {}",
        s.frames,
        s.tracks,
        s.hand_frames,
        s.frames_without_hands,
        s.dropped,
        s.fps,
        ms(s.seconds),
        ms(s.timing.landmarks),
        ms(s.timing.palm),
        ms(s.timing.fit),
        ms(s.timing.place),
        ms(s.decode_wait),
        ms(s.overlay_seconds),
        s.files.join(", "),
        out.display()
    )
}

/// Where a clip's frames come from.
enum Source {
    /// An annotated photo seen through a moving window.
    Photo(image::RgbImage, Vec<Keypoints2d>),
    /// A rendered hand.
    Render(Box<wildhand_render::motion::Motion>, &'static wildhand_model::HandModel<f64>),
}

/// `wildhand clip`.
pub fn clip(a: ClipArgs) -> Result<()> {
    let size = crate::checks::numbers("--size", &a.size.replace('x', ","), 2)?;
    let pan = crate::checks::numbers("--pan", &a.pan, 2)?;
    let periods = crate::checks::numbers("--periods", &a.periods, 3)?;
    if size.iter().any(|v| v.fract() != 0.0 || *v < 0.0) {
        bail!("--size: whole pixels WxH, not {:?}", a.size);
    }
    let phases = if a.seed == 0 {
        [0.0, 1.0, 2.0]
    } else {
        let mut r = wildhand_model::rng::SplitMix64::new(a.seed);
        [0; 3].map(|_| r.range(0.0, 2.0 * std::f64::consts::PI))
    };
    let path = ClipPath {
        frames: a.frames,
        fps: a.fps,
        width: size[0] as u32,
        height: size[1] as u32,
        zoom: a.zoom,
        pan: [pan[0], pan[1]],
        zoom_swing: a.zoom_swing,
        periods: [periods[0], periods[1], periods[2]],
        phases,
    };
    path.check().map_err(crate::args::flagged)?;
    let source = match &a.photo {
        Some(p) => Source::Photo(wildhand_io::photo::load_rgb(p)?, a.keypoints.iter().map(|p| Keypoints2d::read(p)).collect::<Result<_, _>>()?),
        None => {
            let model = wildhand_pipeline::reconstruct::builtin_right()?;
            let bg = wildhand_render::synth::Backgrounds::from_option(a.backgrounds.as_deref())?;
            let (w, h) = (path.width as usize, path.height as usize);
            let photo = wildhand_render::photo::PhotoOptions { width: w, height: h, focal: Some(w.max(h) as f64), left_share: 0.5, appearance: true, hand_share: (0.3, 0.45), ..Default::default() };
            let m = wildhand_render::motion::MotionOptions { frames: path.frames, fps: path.fps, segment: a.segment, seed: a.seed, photo };
            Source::Render(Box::new(wildhand_render::motion::Motion::new(model, &bg, &m).map_err(crate::args::flagged)?), model)
        }
    };
    let truth_path = a.truth.clone().unwrap_or_else(|| a.out.with_file_name("truth.jsonl"));
    let to_png = a.out.extension().is_none_or(|e| !e.eq_ignore_ascii_case("mp4"));
    let mut sink = if to_png {
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
        None
    } else {
        Some(wildhand_video::io::Sink::create(&a.out, path.width, path.height, path.fps)?)
    };
    let quiet = a.report.quiet || a.report.json;
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(path.frames as u64) };
    let mut lines = String::new();
    for k in 0..path.frames {
        let (img, truth): (_, TruthFrame) = match &source {
            Source::Photo(photo, hands) => wildhand_video::clip::frame(photo, hands, &path, k)?,
            Source::Render(m, model) => wildhand_video::clip::rendered_frame(m, model, k, path.fps)?,
        };
        match sink.as_mut() {
            Some(s) => s.push(&img)?,
            None => wildhand_io::photo::save_png(&img, &a.out.join(format!("{k:06}.png")))?,
        }
        lines.push_str(&serde_json::to_string(&truth)?);
        lines.push('\n');
        bar.inc(1);
    }
    bar.finish_and_clear();
    let written = match sink {
        Some(s) => s.finish()?,
        None => a.out.clone(),
    };
    wildhand_io::write_atomic(&truth_path, lines.as_bytes())?;
    if a.report.json {
        println!("{}", crate::args::json_of(&ClipSummary { clip: &written, path: &path, truth: &truth_path })?);
    } else if !a.report.quiet {
        let from = a.photo.as_ref().map_or_else(|| format!("a rendered hand (seed {}, a key pose every {} s)", a.seed, a.segment), |p| p.display().to_string());
        println!("clip: {} frames of {}x{} at {} fps from {from} to {}, truth in {}", path.frames, path.width, path.height, path.fps, written.display(), truth_path.display());
    }
    Ok(())
}

/// `wildhand clip --json`. Fields in the order printed.
#[derive(Serialize)]
struct ClipSummary<'a> {
    /// The clip written (a video file or a folder of frames).
    clip: &'a Path,
    /// The window's path through the photo.
    path: &'a ClipPath,
    /// The truth file written.
    truth: &'a Path,
}
