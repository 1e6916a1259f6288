//! # wildhand-data
//!
//! Readers for the hand data sets the paper trains and tests on, all producing one
//! [`Sample`] type in our 21-keypoint order (OpenPose), metres and pixels; and the crop
//! protocol ([`crop`]). Every reader names the file (and line) of anything malformed and
//! never panics on its input.
#![deny(missing_docs)]

pub mod augment;
pub mod crop;
pub mod labels;
pub mod mat5;
pub mod noise;
pub mod readers;
pub mod stream;

use serde::Serialize;
use std::path::{Path, PathBuf};

/// The 21 keypoints.
pub const K: usize = 21;

/// What slot 0 holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Root {
    /// The wrist (our convention).
    Wrist,
    /// The palm centre (STB's).
    PalmCentre,
    /// No root keypoint (fingertip-only sets).
    None,
}

/// One annotated image.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// A stable id the reader defines (STB: "<sequence>/<camera>_<frame>").
    pub id: String,
    /// The image file.
    pub image: PathBuf,
    /// 2D keypoints (pixels), our order; `None` where the set has none.
    pub joints2d: Option<Vec<[f64; 2]>>,
    /// 3D keypoints in the image's camera frame (metres), our order.
    pub joints3d: Option<Vec<[f64; 3]>>,
    /// Which slots hold a valid keypoint.
    pub visible: Vec<bool>,
    /// Camera intrinsics `[fx, fy, cx, cy]` of the image, where known.
    pub intrinsics: Option<[f64; 4]>,
    /// Whether the hand is a left hand.
    pub is_left: bool,
    /// What slot 0 is.
    pub root: Root,
}

/// Errors of the readers.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file is missing, unreadable or malformed.
    #[error("{path}{}: {message}", line.map(|l| format!(": line {l}")).unwrap_or_default())]
    File {
        /// The file.
        path: PathBuf,
        /// The 1-based line, for text formats.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A bad argument (an unknown data set name or split).
    #[error("{0}")]
    Invalid(String),
    /// A setting, or a part of a noise model, outside its range.
    #[error("{name} must be {expected}, not {value}")]
    Range {
        /// The setting (`stream.pose_range`) or part (`'bias' values`).
        name: String,
        /// What it must be (`in [0, 10]`).
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// A part of a noise model with the wrong number of values.
    #[error("'{name}' holds {count} values, expected {expected}")]
    Count {
        /// The part.
        name: &'static str,
        /// How many it holds.
        count: usize,
        /// How many it must hold.
        expected: &'static str,
    },
    /// Quantiles that do not ascend.
    #[error("'{0}' quantiles must ascend")]
    Unordered(&'static str),
    /// An error inside a part of a setting or noise model, which names the part.
    #[error("{part}: {source}")]
    In {
        /// The part (`stream.noise`, `'depth'`).
        part: &'static str,
        /// What is wrong inside it.
        source: Box<Error>,
    },
    /// From the hand model (writing files).
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

impl Error {
    /// `self`, inside `part`.
    pub fn within(self, part: &'static str) -> Self {
        Error::In { part, source: Box::new(self) }
    }
    /// An error about a file.
    pub fn file(path: &Path, message: impl std::fmt::Display) -> Self {
        Error::File { path: path.to_path_buf(), line: None, message: message.to_string() }
    }
    /// An error about a line of a file.
    pub fn line(path: &Path, line: usize, message: impl std::fmt::Display) -> Self {
        Error::File { path: path.to_path_buf(), line: Some(line), message: message.to_string() }
    }
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The data sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatasetName {
    /// Stereo Hand Pose Tracking Benchmark.
    Stb,
    /// Dexter+Object.
    DexterObject,
    /// EgoDexter.
    EgoDexter,
    /// CMU hand_labels (MPII+NZSL).
    MpiiNzsl,
    /// CMU Panoptic hand143_panopticdb.
    Panoptic,
    /// FreiHAND.
    FreiHand,
    /// HO3D (v2 and v3).
    Ho3d,
    /// A `wildhand synth` or `wildhand crop` folder.
    Synth,
}

impl std::str::FromStr for DatasetName {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            "stb" => DatasetName::Stb,
            "dexter-object" => DatasetName::DexterObject,
            "egodexter" => DatasetName::EgoDexter,
            "mpii-nzsl" => DatasetName::MpiiNzsl,
            "panoptic" => DatasetName::Panoptic,
            "freihand" => DatasetName::FreiHand,
            "ho3d" => DatasetName::Ho3d,
            "synth" => DatasetName::Synth,
            _ => {
                return Err(Error::Invalid(format!("unknown data set {s:?}: use stb, dexter-object, egodexter, mpii-nzsl, panoptic, freihand, ho3d or synth")));
            }
        })
    }
}

/// Train or test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// The training split.
    Train,
    /// The test split.
    Test,
}

impl std::str::FromStr for Split {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "train" => Ok(Split::Train),
            "test" => Ok(Split::Test),
            _ => Err(Error::Invalid(format!("unknown split {s:?}: use train or test"))),
        }
    }
}

/// Lists a data set's samples (opening no image).
pub fn list(name: DatasetName, root: &Path, split: Split) -> Result<Vec<Sample>> {
    match name {
        DatasetName::MpiiNzsl => readers::hand_labels(root, split),
        DatasetName::Panoptic => readers::panoptic(root),
        DatasetName::Stb => readers::stb(root, split),
        DatasetName::DexterObject => readers::dexter_object(root),
        DatasetName::EgoDexter => readers::egodexter(root),
        DatasetName::FreiHand => readers::freihand(root, split),
        DatasetName::Ho3d => readers::ho3d(root, split),
        DatasetName::Synth => readers::synth(root),
    }
}
