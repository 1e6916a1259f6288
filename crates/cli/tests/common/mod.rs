//! What every command-line test file needs: running the binary, a fresh temporary folder,
//! reading JSON, the repository's root, and whether the detector's models are here.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository's root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `wildhand` with `args`: success, stdout, stderr.
pub fn wildhand(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_wildhand")).args(args).output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

/// A fresh folder for this test file and `name`.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-{}-{}-{name}", env!("CARGO_CRATE_NAME"), std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A JSON file, parsed.
pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// Whether the detector's models are where the binary looks for them (`$WILDHAND_MODELS`,
/// else the cache under `$XDG_CACHE_HOME` or `~/.cache`); their absence fails under
/// WILDHAND_REQUIRE_MODELS (as `.ci/run` sets it) and skips the test otherwise.
#[track_caller]
pub fn have_models() -> bool {
    let models = wildhand_detect::models::default_dir();
    let what = format!("detector models in {} (wildhand detector fetch)", models.display());
    wildhand_model::testing::require_or_skip(models.join("palm_detection_full.tflite").exists(), wildhand_model::testing::MODELS, &what)
}
