//! The checkpoint file a training run writes (`checkpoint.bin`: magic, step, learning
//! rate, the encoder's record and the optimiser's record) and loading an encoder's record:
//! shared by training (resume), inference and weights export, owned here so that training
//! does not import the inference module.

use crate::encoder::Encoder;
use burn::module::Module;
use std::path::Path;

/// The parts of a checkpoint file.
pub struct CheckpointParts {
    /// Steps done.
    pub step: u64,
    /// The learning rate.
    pub lr: f64,
    /// The encoder's record.
    pub weights: Vec<u8>,
    /// The optimiser's record.
    pub optim: Vec<u8>,
}

/// The magic bytes of a checkpoint.
pub const CHECKPOINT_MAGIC: &[u8; 8] = b"WHCKPT01";

/// Reads a checkpoint written by [`crate::train::Trainer::save_checkpoint`].
pub fn read_checkpoint(path: &Path) -> Result<CheckpointParts, crate::Error> {
    let b = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    let bad = |why: &'static str| crate::Error::NotACheckpoint { path: path.to_path_buf(), why };
    if b.len() < 24 || &b[..8] != CHECKPOINT_MAGIC {
        return Err(bad("bad header"));
    }
    let u64_at = |o: usize| -> Result<u64, crate::Error> { b.get(o..o + 8).and_then(|s| s.try_into().ok()).map(u64::from_le_bytes).ok_or_else(|| bad("truncated")) };
    let step = u64_at(8)?;
    let lr = f64::from_bits(u64_at(16)?);
    let mut o = 24usize;
    let mut parts = vec![];
    for _ in 0..2 {
        let n = u64_at(o)? as usize;
        let part = o.checked_add(8).and_then(|s| s.checked_add(n).map(|e| (s, e))).and_then(|(s, e)| b.get(s..e)).ok_or_else(|| bad("truncated"))?;
        parts.push(part.to_vec());
        o += 8 + n;
    }
    let optim = parts.pop().unwrap_or_default();
    let weights = parts.pop().unwrap_or_default();
    Ok(CheckpointParts { step, lr, weights, optim })
}

/// Loads an encoder record into `enc`. The record's bytes are copied once, into a buffer
/// at the alignment burn's tensors need (a `Vec<u8>` handed over would be copied again).
pub fn load_weights(enc: Encoder, bytes: &[u8], path: &Path) -> Result<Encoder, crate::Error> {
    let mut aligned = burn::tensor::Bytes::from_elems(Vec::<u128>::with_capacity(bytes.len().div_ceil(16)));
    aligned.extend_from_byte_slice_aligned(bytes, std::mem::align_of::<u128>());
    load_record(enc, aligned, path)
}

/// [`load_weights`] on bytes that live as long as the process (the network built into the
/// binary): where they start 16-byte aligned, the tensors are views into them and nothing
/// is copied (8.6 MB of fresh pages and a copy, a sixth of `fit2d --keypoints`' time);
/// else they are copied as [`load_weights`] does.
pub fn load_weights_static(enc: Encoder, bytes: &'static [u8], path: &Path) -> Result<Encoder, crate::Error> {
    if !bytes.as_ptr().cast::<u128>().is_aligned() {
        return load_weights(enc, bytes, path);
    }
    load_record(enc, burn::tensor::Bytes::from_shared(bytes::Bytes::from_static(bytes), burn::tensor::AllocationProperty::Other), path)
}

fn load_record(enc: Encoder, bytes: burn::tensor::Bytes, path: &Path) -> Result<Encoder, crate::Error> {
    let record = burn::store::ModuleRecord::from_bytes(bytes).map_err(|err| crate::Error::Record { path: path.to_path_buf(), err })?;
    enc.try_load_record(record).map_err(|err| crate::Error::WeightsMismatch { path: path.to_path_buf(), err })
}
