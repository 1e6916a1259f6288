//! The detector's packed weights, kept on disk between processes. Packing a model's fp16
//! weights into the GEMM's f32 panels takes a photo's process more CPU than any operator of
//! the palm model; a later process maps the panels from this file instead, reading them in
//! place from the page cache.
//!
//! A file holds one model's panels for one [`Level`], keyed by a 128-bit hash (xxh3) of the
//! model file's bytes; [`crate::interp::Model::with_packs`] still checks each matrix's shape
//! and samples its first and last panels against the model's weights, bit for bit, so a
//! file from another model or another packing layout is not read as this one. Anything that
//! does not check out (a missing, truncated or foreign file) is packed afresh and the file
//! written again, atomically.
//!
//! Layout, little-endian: the magic `WHPACK` and a version (2 bytes), the model's hash (16),
//! the level (4), the number of matrices (4), an xxh3-64 of everything after these 40 bytes
//! (8), then per matrix its `n`, `k` and the byte offset of its panels (8 each), then the
//! panels, each 64-byte aligned. A file whose table and panels do not hash to its header's
//! value (a damaged file) is not read.

use crate::kernels::{Level, Packed};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"WHPACK\x00\x03";
const HEAD: usize = 40;
const ENTRY: usize = 24;
const ALIGN: usize = 64;

/// Where a model's panels are cached and what they must match.
#[derive(Clone, Debug, PartialEq)]
pub struct PackCache {
    /// The cache file.
    pub path: PathBuf,
    /// The model file's hash ([`model_hash`]).
    pub hash: u128,
}

/// The hash a cache file is keyed by: xxh3-128 of the model file's bytes.
pub fn model_hash(bytes: &[u8]) -> u128 {
    xxhash_rust::xxh3::xxh3_128(bytes)
}

/// The folder the detector's panels are cached in: `$WILDHAND_DETECTOR_CACHE` (`off`: none),
/// else `detector/` in [`wildhand_model::cache_root`].
pub fn cache_dir() -> Option<PathBuf> {
    match std::env::var_os("WILDHAND_DETECTOR_CACHE") {
        Some(v) if v == "off" => None,
        Some(v) => Some(v.into()),
        None => Some(wildhand_model::cache_root().join("detector")),
    }
}

fn level_code(l: Level) -> u32 {
    match l {
        Level::Portable => 0,
        Level::Avx2 => 1,
        Level::Avx512 => 2,
    }
}

fn level_of(code: u32) -> Option<Level> {
    [Level::Portable, Level::Avx2, Level::Avx512].into_iter().find(|&l| level_code(l) == code)
}

impl PackCache {
    /// The cache of the model file `model` (whose bytes hash to `hash`) in `dir`, for
    /// panels packed at `level`: one file per model file name and level, so that a new
    /// model or build writes over the file of the old one rather than beside it.
    pub fn new(dir: &Path, model: &Path, hash: u128, level: Level) -> PackCache {
        let stem = model.file_stem().map_or_else(|| "model".into(), |s| s.to_string_lossy().into_owned());
        PackCache { path: dir.join(format!("{stem}.{}.packed", ["portable", "avx2", "avx512"][level_code(level) as usize])), hash }
    }

    /// The panels in the file, in order: empty when it is missing or is not a whole cache
    /// of this model's hash (the caller then packs and [`PackCache::write`]s).
    pub fn read(&self) -> Vec<Packed> {
        let Ok(f) = std::fs::File::open(&self.path) else { return vec![] };
        // SAFETY: the map is only read. The file is only ever replaced by a rename (see
        // `write`), which leaves this mapping on the old file; truncating it in place while a
        // process runs would fault, as with any mapped file.
        let Ok(map) = (unsafe { memmap2::Mmap::map(&f) }) else { return vec![] };
        self.parse(bytes::Bytes::from_owner(map)).unwrap_or_default()
    }

    fn parse(&self, b: bytes::Bytes) -> Option<Vec<Packed>> {
        let u32_at = |o: usize| Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?));
        let u64_at = |o: usize| usize::try_from(u64::from_le_bytes(b.get(o..o + 8)?.try_into().ok()?)).ok();
        if b.get(..8)? != MAGIC || u128::from_le_bytes(b.get(8..24)?.try_into().ok()?) != self.hash {
            return None;
        }
        if xxhash_rust::xxh3::xxh3_64(b.get(HEAD..)?) != u64::from_le_bytes(b.get(32..40)?.try_into().ok()?) {
            return None;
        }
        let level = level_of(u32_at(24)?)?;
        (0..u32_at(28)? as usize)
            .map(|i| {
                let e = HEAD + i * ENTRY;
                let (n, k, at) = (u64_at(e)?, u64_at(e + 8)?, u64_at(e + 16)?);
                let end = at.checked_add(Packed::bytes_for(n, k, level)?).filter(|&end| end <= b.len())?;
                Packed::from_shared(n, k, level, b.slice(at..end))
            })
            .collect()
    }

    /// Writes `packs` (all packed at one level) as this model's cache, atomically.
    pub fn write(&self, packs: &[&Packed]) -> crate::Result<()> {
        let level = packs.first().map_or(crate::kernels::level(), |p| p.level);
        if packs.iter().any(|p| p.level != level) {
            return Err(crate::Error::PackLevels);
        }
        let mut head = Vec::with_capacity(HEAD + ENTRY * packs.len());
        head.extend_from_slice(MAGIC);
        head.extend_from_slice(&self.hash.to_le_bytes());
        head.extend_from_slice(&level_code(level).to_le_bytes());
        head.extend_from_slice(&u32::try_from(packs.len()).map_err(|_| crate::Error::PackCount)?.to_le_bytes());
        head.extend_from_slice(&[0; 8]);
        let mut at = (HEAD + ENTRY * packs.len()).next_multiple_of(ALIGN);
        let mut offsets = vec![];
        for p in packs {
            for v in [p.n, p.k, at] {
                head.extend_from_slice(&(v as u64).to_le_bytes());
            }
            offsets.push(at);
            at = (at + 4 * p.values().len()).next_multiple_of(ALIGN);
        }
        let mut out = head;
        for (p, &o) in packs.iter().zip(&offsets) {
            out.resize(o, 0);
            if cfg!(target_endian = "little") {
                out.extend_from_slice(bytemuck::cast_slice(p.values()));
            } else {
                out.extend(p.values().iter().flat_map(|v| v.to_le_bytes()));
            }
        }
        let sum = xxhash_rust::xxh3::xxh3_64(&out[HEAD..]);
        out[32..40].copy_from_slice(&sum.to_le_bytes());
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, e))?;
        }
        Ok(wildhand_io::write_atomic(&self.path, &out)?)
    }
}
