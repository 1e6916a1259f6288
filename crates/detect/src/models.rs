//! Getting MediaPipe's model files: the pinned `mediapipe` wheel from the package registry
//! (through pip), its hash checked, the three `.tflite` files and the licence extracted into
//! a cache folder. The files are never committed.

use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The pinned wheel.
pub const WHEEL: &str = "mediapipe-0.10.14-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl";
/// Its SHA-256.
pub const WHEEL_SHA256: &str = "a807328339e7356fda0bb14df12fedbf1d33bdf81649c5f8666b0026b1cc30b4";
/// Files taken from the wheel: (path inside, name in the cache).
pub const FILES: [(&str, &str); 4] = [
    ("mediapipe/modules/palm_detection/palm_detection_full.tflite", "palm_detection_full.tflite"),
    ("mediapipe/modules/hand_landmark/hand_landmark_full.tflite", "hand_landmark_full.tflite"),
    ("mediapipe/modules/hand_landmark/hand_landmark_lite.tflite", "hand_landmark_lite.tflite"),
    ("mediapipe-0.10.14.dist-info/LICENSE", "LICENSE"),
];

/// The cache folder: `$WILDHAND_MODELS`, else `$XDG_CACHE_HOME/wildhand/mediapipe-0.10.14`,
/// else `~/.cache/wildhand/mediapipe-0.10.14`.
pub fn default_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("WILDHAND_MODELS") {
        return PathBuf::from(d);
    }
    wildhand_model::cache_root().join("mediapipe-0.10.14")
}

/// The hex SHA-256 of a file.
pub fn sha256(path: &Path) -> Result<String, crate::Error> {
    let mut f = std::fs::File::open(path).map_err(|e| crate::Error::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).map_err(|e| crate::Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Extracts [`FILES`] from a wheel into `dir` (each through a temporary file and a rename),
/// after checking the wheel's hash when `expected` is given.
pub fn extract_wheel(wheel: &Path, dir: &Path, expected: Option<&str>) -> Result<Vec<PathBuf>, crate::Error> {
    if let Some(want) = expected {
        let got = sha256(wheel)?;
        if got != want {
            return Err(crate::Error::WheelHash { wheel: wheel.to_path_buf(), got, expected: want.to_string() });
        }
    }
    let f = std::fs::File::open(wheel).map_err(|e| crate::Error::io(wheel, e))?;
    let mut z = zip::ZipArchive::new(f).map_err(|err| crate::Error::NotAWheel { wheel: wheel.to_path_buf(), err })?;
    std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, e))?;
    let mut out = vec![];
    for (inside, name) in FILES {
        let mut e = z.by_name(inside).map_err(|_| crate::Error::WheelLacks { wheel: wheel.to_path_buf(), file: inside })?;
        let mut bytes = vec![];
        e.read_to_end(&mut bytes).map_err(|err| crate::Error::WheelRead { wheel: wheel.to_path_buf(), file: inside, err })?;
        let path = dir.join(name);
        wildhand_io::write_atomic(&path, &bytes)?;
        out.push(path);
    }
    Ok(out)
}

/// Downloads the pinned wheel with pip (`python3 -m pip download`, from the package
/// registry pip is configured for) into `tmp`; returns its path.
pub fn download_wheel(tmp: &Path) -> Result<PathBuf, crate::Error> {
    std::fs::create_dir_all(tmp).map_err(|e| crate::Error::io(tmp, e))?;
    let py = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let status = std::process::Command::new(&py)
        .args(["-m", "pip", "download", "mediapipe==0.10.14", "--no-deps", "--only-binary", ":all:", "--platform", "manylinux_2_17_x86_64", "--python-version", "311", "--quiet", "-d"])
        .arg(tmp)
        .status()
        .map_err(|err| crate::Error::Pip { python: py.clone(), err })?;
    if !status.success() {
        return Err(crate::Error::Fetch { status });
    }
    let path = tmp.join(WHEEL);
    if !path.exists() {
        return Err(crate::Error::PipNoWheel { path });
    }
    Ok(path)
}

/// The model files in `dir`, or a message that says how to fetch them.
pub fn model_paths(dir: &Path, lite: bool) -> Result<(PathBuf, PathBuf), crate::Error> {
    let palm = dir.join(FILES[0].1);
    let lm = dir.join(if lite { FILES[2].1 } else { FILES[1].1 });
    for p in [&palm, &lm] {
        if !p.exists() {
            return Err(crate::Error::ModelMissing { path: p.clone() });
        }
    }
    Ok((palm, lm))
}

/// Downloads the pinned wheel (unless `wheel` is given), checks its hash and extracts the
/// models into `dir`; returns the files written.
pub fn fetch(dir: &Path, wheel: Option<&Path>) -> Result<Vec<PathBuf>, crate::Error> {
    let tmp = std::env::temp_dir().join(format!("wildhand-fetch-{}", std::process::id()));
    let wheel = match wheel {
        Some(w) => w.to_path_buf(),
        None => download_wheel(&tmp)?,
    };
    let files = extract_wheel(&wheel, dir, Some(WHEEL_SHA256));
    let _ = std::fs::remove_dir_all(&tmp);
    files
}
