//! NumPy `.npy` arrays and `.npz` archives: a reader that checks every header against the
//! data it describes, and a writer for the dtypes MANO uses.

use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};
use std::path::Path;

/// The element types we read and write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DType {
    /// `float64`.
    F64,
    /// `float32`.
    F32,
    /// `int64`.
    I64,
    /// `int32`.
    I32,
    /// `uint64`.
    U64,
    /// `uint32`.
    U32,
    /// `uint8`.
    U8,
    /// `bool`.
    Bool,
}

impl DType {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            DType::F64 | DType::I64 | DType::U64 => 8,
            DType::F32 | DType::I32 | DType::U32 => 4,
            DType::U8 | DType::Bool => 1,
        }
    }
    fn descr(self) -> &'static str {
        match self {
            DType::F64 => "<f8",
            DType::F32 => "<f4",
            DType::I64 => "<i8",
            DType::I32 => "<i4",
            DType::U64 => "<u8",
            DType::U32 => "<u4",
            DType::U8 => "|u1",
            DType::Bool => "|b1",
        }
    }
    /// Parses a NumPy type string such as `<f8`; returns the type and whether it is big-endian.
    pub fn parse(descr: &str) -> Option<(DType, bool)> {
        if !descr.is_char_boundary(1.min(descr.len())) {
            return None;
        }
        let (order, code) = descr.split_at(descr.len().min(1));
        let big = match order {
            "<" | "|" | "=" => false,
            ">" => true,
            _ => return None,
        };
        let t = match code {
            "f8" => DType::F64,
            "f4" => DType::F32,
            "i8" => DType::I64,
            "i4" => DType::I32,
            "u8" => DType::U64,
            "u4" => DType::U32,
            "u1" => DType::U8,
            "b1" => DType::Bool,
            _ => return None,
        };
        Some((t, big))
    }
    /// Decodes packed elements (`raw`, a whole number of them), widened to f64: one loop
    /// per type and byte order, which the compiler vectorises, where a match per element
    /// does not vectorise (the built-in hand's 2.6 MB of pose correctives took 7 ms).
    pub fn decode_all(self, raw: &[u8], big: bool) -> Vec<f64> {
        macro_rules! all {
            ($t:ty, $n:expr) => {{
                let it = raw.chunks_exact($n).map(|c| <[u8; $n]>::try_from(c).unwrap_or([0; $n]));
                if big { it.map(|a| <$t>::from_be_bytes(a) as f64).collect() } else { it.map(|a| <$t>::from_le_bytes(a) as f64).collect() }
            }};
        }
        match self {
            DType::F64 => all!(f64, 8),
            DType::F32 => all!(f32, 4),
            DType::I64 => all!(i64, 8),
            DType::I32 => all!(i32, 4),
            DType::U64 => all!(u64, 8),
            DType::U32 => all!(u32, 4),
            DType::U8 | DType::Bool => raw.iter().map(|&b| b as f64).collect(),
        }
    }

    /// Decodes one element.
    pub fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big { <$t>::from_be_bytes(a) as f64 } else { <$t>::from_le_bytes(a) as f64 }
            }};
        }
        match self {
            DType::F64 => get!(f64, 8),
            DType::F32 => get!(f32, 4),
            DType::I64 => get!(i64, 8),
            DType::I32 => get!(i32, 4),
            DType::U64 => get!(u64, 8),
            DType::U32 => get!(u32, 4),
            DType::U8 | DType::Bool => b[0] as f64,
        }
    }
}

/// An n-dimensional array, values widened to `f64` in C (row-major) order.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// The shape.
    pub shape: Vec<usize>,
    /// The element type it was stored as.
    pub dtype: DType,
    /// The values, row-major.
    pub data: Vec<f64>,
}

impl Array {
    /// A new array; `data` must hold the product of `shape` values.
    pub fn new(shape: Vec<usize>, dtype: DType, data: Vec<f64>) -> Self {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        Array { shape, dtype, data }
    }

    /// Reorders Fortran-order (column-major) data into C order.
    pub fn from_fortran(shape: Vec<usize>, dtype: DType, data: Vec<f64>) -> Self {
        let n = data.len();
        let nd = shape.len();
        if nd < 2 {
            return Array { shape, dtype, data };
        }
        let mut out = vec![0.0; n];
        let mut idx = vec![0usize; nd];
        for (f, v) in data.into_iter().enumerate() {
            // f is the column-major linear index; idx its multi-index.
            let mut rem = f;
            for k in 0..nd {
                idx[k] = rem % shape[k];
                rem /= shape[k];
            }
            let c = idx.iter().zip(&shape).fold(0, |acc, (&i, &s)| acc * s + i);
            out[c] = v;
        }
        Array { shape, dtype, data: out }
    }
}

/// Parses a `.npy` byte string; `name` is used in messages.
pub fn parse_npy(bytes: &[u8], name: &str) -> std::result::Result<Array, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(format!("{name}: not a .npy array (bad magic)"));
    }
    let major = bytes[6];
    let (hlen, start): (usize, usize) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(format!("{name}: truncated .npy header"));
            }
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(format!("{name}: unsupported .npy version {v}")),
    };
    let end = start.checked_add(hlen).filter(|&e| e <= bytes.len()).ok_or_else(|| format!("{name}: truncated .npy header"))?;
    let header = std::str::from_utf8(&bytes[start..end]).map_err(|_| format!("{name}: .npy header is not text"))?;
    let descr = header_value(header, "descr").ok_or_else(|| format!("{name}: .npy header has no descr"))?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let (dtype, big) = DType::parse(descr).ok_or_else(|| format!("{name}: unsupported dtype {descr}"))?;
    let fortran = match header_value(header, "fortran_order").as_deref() {
        Some("True") => true,
        Some("False") => false,
        _ => return Err(format!("{name}: .npy header has no fortran_order")),
    };
    let shape_s = header_value(header, "shape").ok_or_else(|| format!("{name}: .npy header has no shape"))?;
    let shape = parse_shape(&shape_s).ok_or_else(|| format!("{name}: bad shape {shape_s}"))?;
    let count = shape.iter().try_fold(1usize, |a, &s| a.checked_mul(s)).ok_or_else(|| format!("{name}: shape {shape:?} is too large"))?;
    let body = &bytes[end..];
    let need = count.checked_mul(dtype.size()).ok_or_else(|| format!("{name}: shape {shape:?} is too large"))?;
    if body.len() < need {
        return Err(format!("{name}: truncated: shape {shape:?} needs {need} bytes, file has {}", body.len()));
    }
    let data = dtype.decode_all(&body[..need], big);
    Ok(if fortran { Array::from_fortran(shape, dtype, data) } else { Array::new(shape, dtype, data) })
}

/// The text of `key`'s value in a Python dict literal header (enough for NumPy's headers).
fn header_value(header: &str, key: &str) -> Option<String> {
    let pat_a = format!("'{key}':");
    let pat_b = format!("\"{key}\":");
    let i = header.find(&pat_a).map(|i| i + pat_a.len()).or_else(|| header.find(&pat_b).map(|i| i + pat_b.len()))?;
    let rest = header[i..].trim_start();
    if rest.starts_with('(') {
        let j = rest.find(')')?;
        return Some(rest[..=j].to_string());
    }
    let j = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..j].trim().to_string())
}

fn parse_shape(s: &str) -> Option<Vec<usize>> {
    let inner = s.trim().strip_prefix('(')?.strip_suffix(')')?;
    inner.split(',').map(str::trim).filter(|t| !t.is_empty()).map(|t| t.trim_end_matches('L').parse().ok()).collect()
}

/// Encodes an array as `.npy` (version 1.0, C order) in the given dtype.
pub fn to_npy(a: &Array) -> Vec<u8> {
    let shape = match a.shape.len() {
        1 => format!("({},)", a.shape[0]),
        _ => format!("({})", a.shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", a.dtype.descr(), shape);
    // Pad so that the data starts on a 64-byte boundary, ending the header with a newline.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + a.data.len() * a.dtype.size());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for &x in &a.data {
        match a.dtype {
            DType::F64 => out.extend_from_slice(&x.to_le_bytes()),
            DType::F32 => out.extend_from_slice(&(x as f32).to_le_bytes()),
            DType::I64 => out.extend_from_slice(&(x as i64).to_le_bytes()),
            DType::I32 => out.extend_from_slice(&(x as i32).to_le_bytes()),
            DType::U64 => out.extend_from_slice(&(x as u64).to_le_bytes()),
            DType::U32 => out.extend_from_slice(&(x as u32).to_le_bytes()),
            DType::U8 | DType::Bool => out.push(x as u8),
        }
    }
    out
}

/// The most bytes (uncompressed) the members read from one `.npz` may hold together: a small
/// archive can inflate to any size, and a header can lie about it.
pub const MAX_TOTAL: u64 = 1 << 30;

/// Reads every array of an `.npz` archive.
pub fn read_npz_from<R: Read + Seek>(reader: R, path: &Path) -> Result<BTreeMap<String, Array>> {
    read_npz_keys(reader, path, None)
}

/// The members of an `.npz` archive named in `wanted` (all of them for `None`), as
/// [`read_npz_from`] reads them; the others are skipped without being decompressed. The
/// members read may hold at most [`MAX_TOTAL`] bytes together, uncompressed.
pub fn read_npz_keys<R: Read + Seek>(reader: R, path: &Path, wanted: Option<&[&str]>) -> Result<BTreeMap<String, Array>> {
    let mut zip = zip::ZipArchive::new(reader).map_err(|e| Error::format(path, format!("not a readable .npz (zip) archive: {e}")))?;
    let mut out = BTreeMap::new();
    let mut read = 0u64;
    let too_much = |key: &str| Error::format(path, format!("{key}: the members read come to more than {MAX_TOTAL} bytes uncompressed"));
    for i in 0..zip.len() {
        let mut f = zip.by_index(i).map_err(|e| Error::format(path, format!("corrupt .npz member {i}: {e}")))?;
        let name = f.name().map_err(|e| Error::format(path, format!("corrupt .npz member {i}: {e}")))?.to_string();
        let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
        if wanted.is_some_and(|w| !w.contains(&key.as_str())) {
            continue;
        }
        let budget = MAX_TOTAL - read;
        if f.size() > budget {
            return Err(too_much(&key));
        }
        let mut bytes = Vec::with_capacity(f.size() as usize);
        (&mut f).take(budget + 1).read_to_end(&mut bytes).map_err(|e| Error::format(path, format!("{key}: {e}")))?;
        if bytes.len() as u64 > budget {
            return Err(too_much(&key));
        }
        read += bytes.len() as u64;
        let a = parse_npy(&bytes, &key).map_err(|m| Error::format(path, m))?;
        out.insert(key, a);
    }
    Ok(out)
}

/// Writes arrays as a compressed `.npz` archive, atomically.
pub fn write_npz(path: &Path, arrays: &[(&str, Array)]) -> Result<()> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, a) in arrays {
            zip.start_file(format!("{name}.npy"), opts).map_err(|e| Error::format(path, e.to_string()))?;
            zip.write_all(&to_npy(a)).map_err(|e| Error::io(path, e))?;
        }
        zip.finish().map_err(|e| Error::format(path, e.to_string()))?;
    }
    Ok(wildhand_io::write_atomic(path, &buf.into_inner())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trips_every_dtype() {
        for dt in [DType::F64, DType::F32, DType::I64, DType::I32, DType::U64, DType::U32, DType::U8, DType::Bool] {
            let a = Array::new(vec![2, 3], dt, vec![0.0, 1.0, 2.0, 3.0, 4.0, 1.0]);
            assert_eq!(parse_npy(&to_npy(&a), "a").unwrap(), a);
        }
        let v = Array::new(vec![4], DType::F64, vec![0.5, -1.25, 1e-300, 3.0]);
        assert_eq!(parse_npy(&to_npy(&v), "v").unwrap(), v);
        let s = Array::new(vec![], DType::U8, vec![1.0]);
        assert_eq!(parse_npy(&to_npy(&s), "s").unwrap(), s);
    }

    #[test]
    fn npy_reads_fortran_order_and_big_endian_as_numpy_writes_them() {
        // np.asfortranarray(np.arange(6, dtype='>i4').reshape(2, 3)): columns stored first.
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        let mut h = "{'descr': '>i4', 'fortran_order': True, 'shape': (2, 3), }".to_string();
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(' ');
        }
        h.push('\n');
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        for v in [0i32, 3, 1, 4, 2, 5] {
            b.extend_from_slice(&v.to_be_bytes());
        }
        let a = parse_npy(&b, "x").unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn truncated_or_bad_npy_is_refused() {
        let a = to_npy(&Array::new(vec![3, 3], DType::F64, vec![1.0; 9]));
        for cut in [0, 5, 9, 20, a.len() - 1] {
            let e = parse_npy(&a[..cut], "x").unwrap_err();
            assert!(e.starts_with("x:"), "{e}");
        }
        let mut bad = a.clone();
        let p = bad.windows(3).position(|w| w == b"<f8").unwrap();
        bad[p..p + 3].copy_from_slice(b"<c8");
        assert!(parse_npy(&bad, "x").unwrap_err().contains("unsupported dtype"));
        // A type code that starts with a multi-byte character (found by the fuzzer).
        assert!(DType::parse("\u{e9}f8").is_none());
    }
}
