//! Hashes this crate's sources into `WILDHAND_MODEL_SOURCE_KEY`: the built-in hand's disk
//! cache is keyed by it, so a changed generator never reads a file an older one wrote.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    println!("cargo:rerun-if-changed=src");
    let mut all = vec![];
    files(Path::new("src"), &mut all);
    all.sort();
    // FNV-1a, 64 bits, over each file's path and bytes.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in &all {
        for b in p.to_string_lossy().bytes().chain(std::fs::read(p).unwrap_or_default()) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    println!("cargo:rustc-env=WILDHAND_MODEL_SOURCE_KEY={h:016x}");
}
