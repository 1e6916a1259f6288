//! The argument groups that several commands share, in one place: where the hand model
//! comes from, where the detector's models are, which data set, how a command reports.
//! Commands import these; no command imports another command's arguments.

use anyhow::{Context, Result, anyhow};
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use wildhand_data::{DatasetName, Sample, Split};
use wildhand_detect::{Detector, models};
use wildhand_model::{ManoData, Side, builtin};
use wildhand_pipeline::reconstruct::{Inputs, Solver, Stages};

/// Which hand to use when no model file is given.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SideArg {
    /// The right hand (canonical).
    Right,
    /// The left hand (the right one mirrored).
    Left,
}

/// Where the model comes from.
#[derive(Args, Clone, Debug)]
pub struct ModelArgs {
    /// A model file: MANO_RIGHT.pkl / MANO_LEFT.pkl, or an .npz with MANO's keys. Without it,
    /// the licence-free built-in hand.
    #[arg(long)]
    pub(crate) model: Option<PathBuf>,
    /// The side of the built-in hand (ignored with --model).
    #[arg(long, value_enum, default_value = "right")]
    side: SideArg,
}

impl ModelArgs {
    /// Loads the chosen model.
    pub fn load(&self) -> Result<ManoData> {
        match &self.model {
            Some(p) => Ok(wildhand_model::load(p)?),
            None => Ok(builtin::builtin(match self.side {
                SideArg::Right => Side::Right,
                SideArg::Left => Side::Left,
            })),
        }
    }
}

/// Pose parametrisations.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
pub enum PoseSpaceArg {
    /// PCA coefficients.
    Pca,
    /// 45 axis-angle values.
    AxisAngle,
}

/// Where the models are.
#[derive(Args, Clone, Debug)]
pub struct ModelsArg {
    /// The detector's model folder (default: $WILDHAND_MODELS or ~/.cache/wildhand/mediapipe-0.10.14).
    #[arg(long = "models")]
    pub dir: Option<PathBuf>,
    /// Use the lite landmark model.
    #[arg(long)]
    pub lite: bool,
    /// When MediaPipe's single pass over the whole image finds fewer hands than wanted, look
    /// again, zoomed in, at its near-misses (small hands score low there, in the right
    /// place); when that finds none either, search overlapping tiles up to this level (1:
    /// squares of the short side; 2: and of half that). 0: the single pass only.
    #[arg(long, default_value_t = wildhand_pipeline::photo::PhotoOptions::default().tiles)]
    pub tiles: usize,
}

impl ModelsArg {
    /// Opens the detector.
    pub fn open(&self) -> Result<Detector> {
        Detector::open(&self.dir.clone().unwrap_or_else(models::default_dir), self.lite).map_err(|e| anyhow!(e))
    }
}

impl ModelsArg {
    /// The 21 keypoints of the most confident hand the detector finds in a photo.
    /// `opened` is called once the detector's models are open (or have failed to open), while
    /// the photo may still be decoding: a caller with other loading to do starts it then, so
    /// that the decode, the first step the detection waits on, keeps a core to itself.
    pub fn keypoints_for(&self, image: &std::path::Path, opened: impl FnOnce() + Send) -> Result<wildhand_model::keypoint_file::Keypoints2d> {
        let mut hands = self.hands_for(image, 1, opened)?;
        if hands.is_empty() {
            return Err(anyhow!("{}: no hand found", image.display()));
        }
        Ok(hands.swap_remove(0))
    }

    /// The keypoints of at most `max_hands` hands the detector finds in a photo, most
    /// confident palm first (as `wildhand reconstruct` numbers them); `opened` as in
    /// [`ModelsArg::keypoints_for`].
    pub fn hands_for(&self, image: &std::path::Path, max_hands: usize, opened: impl FnOnce() + Send) -> Result<Vec<wildhand_model::keypoint_file::Keypoints2d>> {
        // The photo is decoded while the models are read.
        let (det, img) = rayon::join(
            || {
                let det = self.open();
                opened();
                det
            },
            || wildhand_io::photo::load_rgb(image),
        );
        let (mut det, img) = (det?, img?);
        // With one hand wanted the search stops at the first it finds (it returns hands in
        // the order found, so this is the one a search for more would have put first too).
        det.options.max_hands = max_hands;
        let hands = det.detect_searching(&img, self.tiles).map_err(|e| anyhow!("{}: detector: {e}", image.display()));
        // Freeing the models' panels and the photo takes about 2 ms, which the caller's next
        // step (the fit) need not wait for.
        std::thread::spawn(move || drop((det, img)));
        Ok(hands?.iter().map(|h| wildhand_pipeline::reconstruct::Found::from(h).keypoints).collect())
    }

    /// Opens the detector; when its models are missing from the default folder (no
    /// --models given), fetches them first, with a spinner unless `quiet`.
    pub fn open_or_fetch(&self, quiet: bool) -> Result<Detector> {
        let dir = self.dir.clone().unwrap_or_else(models::default_dir);
        if self.dir.is_none() && models::model_paths(&dir, self.lite).is_err() {
            let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new_spinner() };
            bar.set_message(format!("fetching the hand detector's models (the mediapipe wheel, about 36 MB, once) into {}", dir.display()));
            bar.enable_steady_tick(std::time::Duration::from_millis(120));
            let r = models::fetch(&dir, None).map_err(|e| anyhow!(e));
            bar.finish_and_clear();
            r.context("the hand detector's models are missing and could not be fetched")?;
        }
        self.open()
    }
}

/// Which data set, where.
#[derive(Args, Clone)]
pub struct SetArgs {
    /// stb, dexter-object, egodexter, mpii-nzsl, panoptic, freihand or synth.
    #[arg(long)]
    pub dataset: String,
    /// The data set's folder.
    #[arg(long)]
    pub root: PathBuf,
    /// train or test.
    #[arg(long, default_value = "test")]
    pub split: String,
}

impl SetArgs {
    pub fn list(&self) -> Result<(DatasetName, Split, Vec<Sample>)> {
        let name: DatasetName = self.dataset.parse()?;
        let split: Split = self.split.parse()?;
        Ok((name, split, wildhand_data::list(name, &self.root, split)?))
    }
}

/// A data set that a command may or may not be given.
#[derive(Args)]
pub struct OptionalSet {
    /// The data set: stb, dexter-object, egodexter, mpii-nzsl, panoptic, freihand or synth.
    #[arg(long)]
    pub dataset: Option<String>,
    /// The data set's folder.
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// train or test.
    #[arg(long, default_value = "test")]
    pub split: String,
}

impl OptionalSet {
    /// The set's name, split and samples, if one was given.
    pub fn list(&self) -> Result<Option<(DatasetName, Split, Vec<Sample>)>> {
        let Some(ds) = &self.dataset else { return Ok(None) };
        let root = self.root.as_ref().context("--dataset needs --root")?;
        SetArgs { dataset: ds.clone(), root: root.clone(), split: self.split.clone() }.list().map(Some)
    }
}

/// How a long command reports: a progress bar and a summary line, nothing, or JSON.
#[derive(Args, Clone, Copy, Debug)]
pub struct Report {
    /// No progress bar or summary line.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl Report {
    /// A report's end: written to `out` (JSON) when given, printed as JSON with `--json`;
    /// `true` when the caller is to print its own summary (neither `--json` nor `--quiet`).
    pub fn finish(&self, out: Option<&std::path::Path>, report: &impl serde::Serialize) -> Result<bool> {
        if let Some(out) = out {
            wildhand_io::write_json(out, report)?;
        }
        if self.json {
            println!("{}", serde_json::to_string(report)?);
        }
        Ok(!self.json && !self.quiet)
    }
}

/// Prints a hand's warnings (plausibility, a close call on its side) on stderr, each naming
/// where the hand came from.
pub fn warn_hand(what: &str, rec: &wildhand_pipeline::hand::HandRecord) {
    for w in rec.warnings() {
        eprintln!("warning: {what}: {w}");
    }
}

/// A typed record as the CLI prints and writes its JSON: through a `serde_json::Value`, so
/// that every object's keys come out sorted (serde_json is built without `preserve_order`),
/// those of the library records nested in it too, and `f32` numbers widen to `f64` as they
/// always have. The records declare their fields in that order as well.
pub fn json_of<T: serde::Serialize>(record: &T) -> Result<serde_json::Value> {
    Ok(serde_json::to_value(record)?)
}

/// What the network reads of each detected hand (`--inputs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InputsArg {
    /// The 21 keypoints alone.
    #[value(name = "2d")]
    TwoD,
    /// The keypoints and the landmark model's relative depth of each.
    Depth,
}

impl From<Inputs> for InputsArg {
    fn from(i: Inputs) -> Self {
        match i {
            Inputs::TwoD => InputsArg::TwoD,
            Inputs::Depth => InputsArg::Depth,
        }
    }
}

impl From<InputsArg> for Inputs {
    fn from(i: InputsArg) -> Self {
        match i {
            InputsArg::TwoD => Inputs::TwoD,
            InputsArg::Depth => Inputs::Depth,
        }
    }
}

/// How each hand is solved (`--solver`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SolverArg {
    /// The shipped 2D network alone (fastest).
    Net,
    /// The fit's multi-start search alone.
    Fit,
    /// The fit started from the network (most accurate).
    NetFit,
}

impl From<Solver> for SolverArg {
    fn from(s: Solver) -> Self {
        match s {
            Solver::Net => SolverArg::Net,
            Solver::Fit => SolverArg::Fit,
            Solver::NetFit => SolverArg::NetFit,
        }
    }
}

impl From<SolverArg> for Solver {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Net => Solver::Net,
            SolverArg::Fit => Solver::Fit,
            SolverArg::NetFit => Solver::NetFit,
        }
    }
}

/// The shipped stages for `model` and the opened detector, its models read
/// on a thread of their own while the network loads.
pub fn stages_and_detector<'m>(model: &'m wildhand_model::HandModel<f64>, solver: Solver, inputs: Inputs, detector: &ModelsArg) -> Result<(Stages<'m>, Detector)> {
    let dir = detector.dir.clone().unwrap_or_else(models::default_dir);
    Ok(wildhand_pipeline::photo::open_stages(model, solver, inputs, &dir, detector.lite)?)
}

/// A library's message about a setting (a `Setting` error, or any error of a function that
/// only checks settings), with the setting's name at its start (`max_hands`) given as this
/// command line's flag (`--max-hands`) when the command line has that flag.
pub fn flagged(e: impl std::fmt::Display) -> anyhow::Error {
    let m = e.to_string();
    let end = m.find(|c: char| !(c.is_ascii_lowercase() || c == '_')).unwrap_or(m.len());
    let flag = format!("--{}", m[..end].replace('_', "-"));
    if end > 0 && m[end..].starts_with([' ', ':']) && flags().contains(&flag) {
        return anyhow!("{flag}{}", &m[end..]);
    }
    anyhow!(m)
}

/// [`flagged`] for a pipeline error when it is about a setting; any other as it is.
pub fn flag_setting(e: wildhand_pipeline::Error) -> anyhow::Error {
    match e {
        wildhand_pipeline::Error::Setting(m) => flagged(m),
        other => other.into(),
    }
}

/// Every long flag of every subcommand (`--max-hands`, ...).
fn flags() -> &'static std::collections::HashSet<String> {
    static FLAGS: std::sync::OnceLock<std::collections::HashSet<String>> = std::sync::OnceLock::new();
    FLAGS.get_or_init(|| {
        fn walk(c: &clap::Command, out: &mut std::collections::HashSet<String>) {
            out.extend(c.get_arguments().filter_map(|a| a.get_long()).map(|l| format!("--{l}")));
            for s in c.get_subcommands() {
                walk(s, out);
            }
        }
        let mut out = std::collections::HashSet::new();
        walk(&<crate::Cli as clap::CommandFactory>::command(), &mut out);
        out
    })
}

/// How a data set's images are cropped (`--crop`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CropArg {
    /// 2.2 times the tight box of the labelled 2D keypoints (the paper's protocol).
    Keypoints,
    /// The whole image (synthetic sets and `wildhand crop` folders are crops already).
    Whole,
}

impl From<CropArg> for wildhand_pipeline::predict::Crop {
    fn from(c: CropArg) -> Self {
        match c {
            CropArg::Keypoints => wildhand_pipeline::predict::Crop::Keypoints,
            CropArg::Whole => wildhand_pipeline::predict::Crop::Whole,
        }
    }
}

/// A `wildhand train` run's network (`--checkpoint`), decoding into `model`, on `device`.
pub fn open_run(run: &std::path::Path, model: &ModelArgs, device: &str) -> Result<wildhand_net::predict::Predictor> {
    let device = wildhand_net::device::by_name(device).map_err(|e| anyhow!(e))?;
    wildhand_net::predict::Predictor::open(run, &model.load()?, &device).map_err(|e| anyhow!(e))
}

/// Where the noise of synthetic keypoints comes from.
#[derive(Args, Clone, Debug)]
pub struct NoiseArgs {
    /// The detector's noise model (default: configs/detector_noise.json as shipped in the
    /// repository, built into the binary).
    #[arg(long)]
    noise: Option<PathBuf>,
    /// Multiplies every size in the noise model (0: exact keypoints).
    #[arg(long, default_value_t = 1.0)]
    pub noise_gain: f64,
}

/// The measured noise model that ships in `configs/`.
pub static SHIPPED_NOISE: &str = include_str!("../../../configs/detector_noise.json");

impl NoiseArgs {
    /// The stream options these give.
    pub fn options(&self) -> Result<wildhand_data::stream::StreamOptions> {
        let noise = match &self.noise {
            Some(p) => wildhand_data::noise::KeypointNoise::read(p)?,
            None => serde_json::from_str(SHIPPED_NOISE).context("the built-in noise model")?,
        };
        let opt = wildhand_data::stream::StreamOptions { noise, noise_gain: self.noise_gain, ..Default::default() };
        opt.validate().map_err(|e| anyhow!("--noise-gain: {e}"))?;
        Ok(opt)
    }
}
