//! A reader for the numeric arrays of MATLAB level-5 `.mat` files (the format STB's labels
//! use), written from MathWorks' "MAT-File Format" description: the 128-byte header, data
//! element tags (including the small-element form), `miCOMPRESSED` zlib streams and
//! `miMATRIX` arrays of every numeric class, in either byte order. Everything is bounded by
//! the bytes present; nothing is trusted. (The matfile crate panicked on fuzzed input.)

use std::io::Read;

/// The largest decompressed element read.
const MAX_ELEMENT: u64 = 1 << 30;

/// A numeric array: its dimensions and values (real part, column-major) widened to f64.
#[derive(Clone, Debug, PartialEq)]
pub struct MatArray {
    /// The array's name.
    pub name: String,
    /// Dimensions.
    pub dims: Vec<usize>,
    /// Values, column-major.
    pub data: Vec<f64>,
}

struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
    big: bool,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| format!("truncated at byte {}", self.pos))?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        let s = self.take(4)?;
        let a = [s[0], s[1], s[2], s[3]];
        Ok(if self.big { u32::from_be_bytes(a) } else { u32::from_le_bytes(a) })
    }
    /// A data element's tag: (type, size, data).
    fn element(&mut self) -> Result<(u32, &'a [u8]), String> {
        let first = self.u32()?;
        let (ty, n, small) = if first >> 16 != 0 { (first & 0xFFFF, (first >> 16) as usize, true) } else { (first, self.u32()? as usize, false) };
        if small {
            let d = self.take(4)?;
            return d.get(..n.min(4)).map(|d| (ty, d)).ok_or_else(|| "bad small element".to_string());
        }
        let d = self.take(n)?;
        if ty != 15 {
            let pad = (8 - n % 8) % 8;
            let _ = self.take(pad.min(self.b.len() - self.pos));
        }
        Ok((ty, d))
    }
}

fn decode(ty: u32, d: &[u8], big: bool) -> Result<Vec<f64>, String> {
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            d.chunks_exact($n)
                .map(|c| {
                    let mut a = [0u8; $n];
                    a.copy_from_slice(c);
                    (if big { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }) as f64
                })
                .collect()
        };
    }
    Ok(match ty {
        1 => conv!(i8, 1),
        2 => conv!(u8, 1),
        3 => conv!(i16, 2),
        4 => conv!(u16, 2),
        5 => conv!(i32, 4),
        6 => conv!(u32, 4),
        7 => conv!(f32, 4),
        9 => conv!(f64, 8),
        12 => conv!(i64, 8),
        13 => conv!(u64, 8),
        t => return Err(format!("unsupported numeric data type {t}")),
    })
}

fn matrix(d: &[u8], big: bool) -> Result<Option<MatArray>, String> {
    let mut c = Cursor { b: d, pos: 0, big };
    let (_, flags) = c.element()?;
    if flags.len() < 4 {
        return Err("array flags too short".into());
    }
    let f0 = if big { u32::from_be_bytes([flags[0], flags[1], flags[2], flags[3]]) } else { u32::from_le_bytes([flags[0], flags[1], flags[2], flags[3]]) };
    let class = f0 & 0xFF;
    if !(6..=15).contains(&class) {
        return Ok(None); // cells, structs, chars, sparse: not numeric arrays
    }
    let (_, dims_b) = c.element()?;
    let dims: Vec<usize> = decode(5, dims_b, big)?.into_iter().map(|x| if x >= 0.0 { x as usize } else { usize::MAX }).collect();
    let count = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or("dimensions overflow")?;
    let (_, name_b) = c.element()?;
    let name = String::from_utf8_lossy(name_b).into_owned();
    let (ty, real) = c.element()?;
    let data = decode(ty, real, big)?;
    if data.len() != count {
        return Err(format!("'{name}': dimensions {dims:?} need {count} values, the file holds {}", data.len()));
    }
    Ok(Some(MatArray { name, dims, data }))
}

/// All numeric arrays of a level-5 MAT file.
pub fn read(bytes: &[u8]) -> Result<Vec<MatArray>, String> {
    if bytes.len() < 128 {
        return Err(format!("truncated: {} bytes, the MAT-file header alone is 128", bytes.len()));
    }
    let big = match &bytes[126..128] {
        b"IM" => false,
        b"MI" => true,
        _ => return Err("not a MATLAB level-5 file (no endian indicator)".into()),
    };
    let mut c = Cursor { b: &bytes[128..], pos: 0, big };
    let mut out = vec![];
    while c.pos + 8 <= c.b.len() {
        let (ty, d) = c.element()?;
        match ty {
            14 => out.extend(matrix(d, big)?),
            15 => {
                let mut z = flate2::read::ZlibDecoder::new(d).take(MAX_ELEMENT);
                let mut inner = vec![];
                z.read_to_end(&mut inner).map_err(|e| format!("bad compressed element: {e}"))?;
                let mut ic = Cursor { b: &inner, pos: 0, big };
                let (ity, idata) = ic.element()?;
                if ity == 14 {
                    out.extend(matrix(idata, big)?);
                }
            }
            _ => {}
        }
    }
    Ok(out)
}
