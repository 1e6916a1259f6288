//! Network weights for inference, in a file that holds data only: the magic `WHNET001`,
//! then the run's configuration as JSON and the encoder's record, each after its length
//! (u64, little-endian). No optimiser state (a tenth of a checkpoint). The file that ships
//! with wildhand (`crates/net/weights/net2d.whn`, the 2D-input network) is built into the
//! binary, its record aligned so that it is read in place (see [`SHIPPED`]); a test holds
//! the committed file to [`SHIPPED_SHA256`].

use crate::config::TrainConfig;
use sha2::{Digest, Sha256};
use std::path::Path;

/// The magic bytes.
pub const MAGIC: &[u8; 8] = b"WHNET001";

/// A 256-byte-aligned home for bytes built into the binary.
#[repr(C, align(256))]
struct Aligned<T: ?Sized>(T);

static SHIPPED_ALIGNED: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/net2d.whn")));

/// The shipped network's bytes as built into the binary: `crates/net/weights/net2d.whn`
/// with its configuration padded by spaces so that the encoder's record starts on a 256-byte
/// boundary (the build script's doing), so its tensors are read in place rather than copied
/// at every start.
pub static SHIPPED: &[u8] = &SHIPPED_ALIGNED.0;

static SHIPPED_DEPTH_ALIGNED: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/net_depth.whn")));

/// The shipped depth-input network's bytes as built into the binary
/// (`crates/net/weights/net_depth.whn`, aligned as [`SHIPPED`] is): the keypoints and the
/// landmark model's relative depth in.
pub static SHIPPED_DEPTH: &[u8] = &SHIPPED_DEPTH_ALIGNED.0;

/// The SHA-256 of `crates/net/weights/net_depth.whn` as committed.
pub const SHIPPED_DEPTH_SHA256: &str = "14088265be42514464e0083ba32a67b6f9b481d7da769da6f23c27670eebc9b4";

/// The SHA-256 of `crates/net/weights/net2d.whn` as committed.
pub const SHIPPED_SHA256: &str = "fb64cb36a765f90dbf5fbda09fb040a9617f7d98fabfc6446aab9a249f4f7089";

/// A weights file, read.
#[derive(Clone, Debug)]
pub struct WeightsFile {
    /// Where it came from (for messages).
    pub name: String,
    /// The run's configuration.
    pub config: TrainConfig,
    /// The encoder's record bytes (borrowed from the binary for the shipped network).
    pub record: std::borrow::Cow<'static, [u8]>,
}

/// The lowercase hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The file's bytes for a configuration and an encoder record.
pub fn to_bytes(config: &TrainConfig, record: &[u8]) -> Result<Vec<u8>, crate::Error> {
    let json = serde_json::to_vec(config).map_err(crate::Error::Json)?;
    let mut out = MAGIC.to_vec();
    for part in [&json[..], record] {
        out.extend_from_slice(&(part.len() as u64).to_le_bytes());
        out.extend_from_slice(part);
    }
    Ok(out)
}

/// Reads a weights file's bytes; `expected` is the SHA-256 they must have.
pub fn from_bytes(bytes: &[u8], name: &str, expected: Option<&str>) -> Result<WeightsFile, crate::Error> {
    let (config, record) = parse(bytes, name, expected)?;
    Ok(WeightsFile { name: name.to_string(), config, record: record.to_vec().into() })
}

/// A weights file's configuration and record.
fn parse<'a>(bytes: &'a [u8], name: &str, expected: Option<&str>) -> Result<(TrainConfig, &'a [u8]), crate::Error> {
    if let Some(h) = expected {
        let got = sha256_hex(bytes);
        if got != h {
            return Err(crate::Error::WeightsHash { name: name.to_string(), got, expected: h.to_string() });
        }
    }
    let bad = |why: &str| crate::Error::NotWeights { name: name.to_string(), why: why.to_string() };
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(bad("bad header"));
    }
    let mut o = 8usize;
    let mut parts: Vec<&[u8]> = vec![];
    for _ in 0..2 {
        let n = bytes.get(o..o + 8).and_then(|s| s.try_into().ok()).map(u64::from_le_bytes).ok_or_else(|| bad("truncated"))?;
        let end = usize::try_from(n).ok().and_then(|n| (o + 8).checked_add(n)).filter(|&e| e <= bytes.len()).ok_or_else(|| bad("truncated"))?;
        parts.push(&bytes[o + 8..end]);
        o = end;
    }
    if o != bytes.len() {
        return Err(bad("bytes after the record"));
    }
    let config: TrainConfig = serde_json::from_slice(parts[0]).map_err(|e| bad(&format!("configuration: {e}")))?;
    config.validate().map_err(|e| bad(&e.to_string()))?;
    Ok((config, parts[1]))
}

/// Reads a weights file from disk (its hash unchecked: a user's own file).
pub fn read(path: &Path) -> Result<WeightsFile, crate::Error> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    from_bytes(&bytes, &path.display().to_string(), None)
}

/// The shipped weights. They are compiled into the binary, so their hash is held by a test
/// (`crates/net/tests/weights.rs`) rather than checked in every process: hashing them cost
/// a photo's whole-process run more than its detection did.
pub fn shipped() -> Result<WeightsFile, crate::Error> {
    let name = "the built-in 2D network (crates/net/weights/net2d.whn)";
    let (config, record) = parse(SHIPPED, name, None)?;
    Ok(WeightsFile { name: name.to_string(), config, record: record.into() })
}

/// The shipped depth-input network's weights (see [`shipped`]).
pub fn shipped_depth() -> Result<WeightsFile, crate::Error> {
    let name = "the built-in depth network (crates/net/weights/net_depth.whn)";
    let (config, record) = parse(SHIPPED_DEPTH, name, None)?;
    Ok(WeightsFile { name: name.to_string(), config, record: record.into() })
}

/// The weights of a run folder's checkpoint with its configuration, as a weights file's bytes.
pub fn export(run: &Path) -> Result<Vec<u8>, crate::Error> {
    let cpath = run.join("config.json");
    let text = std::fs::read_to_string(&cpath).map_err(|err| crate::Error::NotARun { run: run.to_path_buf(), config: cpath.clone(), err })?;
    let config: TrainConfig = serde_json::from_str(&text).map_err(|err| crate::Error::BadJson { path: cpath.clone(), err })?;
    let parts = crate::checkpoint::read_checkpoint(&run.join("checkpoint.bin"))?;
    to_bytes(&config, &parts.weights)
}
