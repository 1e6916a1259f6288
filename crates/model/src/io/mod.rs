//! Model files: MANO's Python 2 pickles and `.npz` archives with MANO's keys.

pub mod npy;
pub mod pickle;

use crate::data::ManoData;
use crate::error::Result;
use std::path::Path;

/// Loads a model file: a MANO v1.2 `.pkl` (Python 2 pickle) or an `.npz` with MANO's keys,
/// told apart by their first bytes.
pub fn load(path: &Path) -> Result<ManoData> {
    let _ = path;
    todo!()
}

/// Writes a model as `.npz`.
pub fn save_npz(data: &ManoData, path: &Path) -> Result<()> {
    let _ = (data, path);
    todo!()
}
