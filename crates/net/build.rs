//! The shipped networks as the binary holds them: `weights/net2d.whn` and
//! `weights/net_depth.whn`, each with its configuration
//! padded by spaces (JSON allows them) so that the encoder's record starts 256 bytes into
//! a 256-aligned static, and its tensors are read in place, never copied (see
//! `weights::SHIPPED`). A file that does not parse is built in unchanged; reading it then
//! gives its error.

fn aligned(b: &[u8]) -> Option<Vec<u8>> {
    if b.get(..8)? != b"WHNET001" {
        return None;
    }
    let n = usize::try_from(u64::from_le_bytes(b.get(8..16)?.try_into().ok()?)).ok()?;
    let json = b.get(16..16usize.checked_add(n)?)?;
    let rest = &b[16 + n..];
    // magic, length, configuration, padding, the record's length: then the record.
    let pad = (256 - (16 + n + 8) % 256) % 256;
    let mut out = Vec::with_capacity(b.len() + pad);
    out.extend_from_slice(&b[..8]);
    out.extend_from_slice(&((n + pad) as u64).to_le_bytes());
    out.extend_from_slice(json);
    out.extend(std::iter::repeat_n(b' ', pad));
    out.extend_from_slice(rest);
    Some(out)
}

fn main() {
    for name in ["net2d.whn", "net_depth.whn"] {
        let src = format!("weights/{name}");
        println!("cargo:rerun-if-changed={src}");
        let bytes = std::fs::read(&src).unwrap_or_else(|e| panic!("{src}: {e}"));
        let out = std::path::Path::new(&std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join(name);
        let built = aligned(&bytes).unwrap_or(bytes);
        std::fs::write(&out, built).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
    }
}
