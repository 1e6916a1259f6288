//! # wildhand-model
//!
//! The hand model of wildhand, in the MANO formulation (Romero, Tzionas and Black 2017):
//! a template mesh, shape blend shapes, pose-corrective blend shapes driven by
//! `R(theta) - I`, a sparse joint regressor, MANO's 16-joint kinematic tree and linear blend
//! skinning, with pose given as PCA coefficients or axis-angle. Five fingertip vertices
//! complete the 21 keypoints.
//!
//! - [`builtin`]: the licence-free built-in right hand (the default everywhere);
//! - [`load`] / [`save_npz`]: MANO v1.2 `.pkl` files and `.npz` files with MANO's keys;
//! - [`HandModel`]: the batched forward function in `f32` or `f64`, and analytic Jacobians;
//! - [`mesh_io`]: OBJ, binary PLY, GLB and JSON writers.
//!
//! Units are metres. Keypoints at every external boundary are in OpenPose order
//! ([`keypoints`]).
#![deny(missing_docs)]

pub mod anatomy;
pub mod builtin;
pub mod camera;
pub mod data;
pub mod error;
pub mod info;
pub mod io;
pub mod jacobian;
pub mod keypoint_file;
pub mod keypoints;
pub mod linalg;
pub mod mesh_io;
pub mod mirror;
pub mod model;
pub mod real;
pub mod rng;
pub mod rotation;
#[doc(hidden)]
pub mod testing;

pub use data::{ManoData, Side};
pub use error::{Error, Result};
pub use io::{load, save_npz};
pub use jacobian::Jacobian;
pub use model::{HandModel, Output, Params, PoseConfig, PoseSpace};

/// The folder wildhand keeps what it makes or fetches between runs (the built-in hand, the
/// detector's models): `$XDG_CACHE_HOME/wildhand`, else `~/.cache/wildhand`.
pub fn cache_root() -> std::path::PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(std::path::PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| std::path::PathBuf::from(h).join(".cache")))
        .unwrap_or_else(|| std::path::PathBuf::from(".cache"));
    base.join("wildhand")
}
pub use real::Real;

/// Loads a model: the built-in right hand when `path` is `None`, else the file.
pub fn load_or_builtin(path: Option<&std::path::Path>) -> Result<ManoData> {
    match path {
        None => Ok(builtin::builtin_right().clone()),
        Some(p) => load(p),
    }
}
