//! A bounds-checked reader for FlatBuffers (tables, vtables, vectors, strings), enough
//! for the TFLite schema. Every access checks its range and returns an error instead of
//! panicking, so a corrupt file gives a message.

/// A problem in the buffer.
pub type Result<T> = std::result::Result<T, String>;

/// The whole file.
#[derive(Clone, Copy)]
pub struct Buf<'a>(pub &'a [u8]);

/// A table at a position.
#[derive(Clone, Copy)]
pub struct Table<'a> {
    buf: Buf<'a>,
    pos: usize,
    vtable: usize,
    vt_len: usize,
}

impl<'a> Buf<'a> {
    fn bytes(&self, at: usize, n: usize) -> Result<&'a [u8]> {
        at.checked_add(n).and_then(|e| self.0.get(at..e)).ok_or_else(|| format!("offset {at}+{n} is outside the file ({} bytes)", self.0.len()))
    }
    /// A little-endian u32.
    pub fn u32(&self, at: usize) -> Result<u32> {
        Ok(u32::from_le_bytes(self.bytes(at, 4)?.try_into().map_err(|_| "short read".to_string())?))
    }
    fn u16(&self, at: usize) -> Result<u16> {
        Ok(u16::from_le_bytes(self.bytes(at, 2)?.try_into().map_err(|_| "short read".to_string())?))
    }
    /// The root table.
    pub fn root(&self) -> Result<Table<'a>> {
        let off = self.u32(0)? as usize;
        self.table(off)
    }
    fn table(&self, pos: usize) -> Result<Table<'a>> {
        let soff = self.u32(pos)? as i32 as i64;
        let vtable = pos as i64 - soff;
        if vtable < 0 {
            return Err(format!("vtable offset of the table at {pos} points before the file"));
        }
        let vtable = vtable as usize;
        let vt_len = self.u16(vtable)? as usize;
        if vt_len < 4 {
            return Err(format!("vtable at {vtable} is too short"));
        }
        self.bytes(vtable, vt_len)?;
        Ok(Table { buf: *self, pos, vtable, vt_len })
    }
}

impl<'a> Table<'a> {
    /// The absolute position of field `i`'s value, if present.
    fn field(&self, i: usize) -> Result<Option<usize>> {
        let slot = 4 + 2 * i;
        if slot + 2 > self.vt_len {
            return Ok(None);
        }
        let off = self.buf.u16(self.vtable + slot)? as usize;
        Ok((off != 0).then_some(self.pos + off))
    }
    fn scalar<const N: usize>(&self, i: usize) -> Result<Option<[u8; N]>> {
        match self.field(i)? {
            Some(p) => Ok(Some(self.buf.bytes(p, N)?.try_into().map_err(|_| "short read".to_string())?)),
            None => Ok(None),
        }
    }
    /// An i32 field (or `default`).
    pub fn i32(&self, i: usize, default: i32) -> Result<i32> {
        Ok(self.scalar::<4>(i)?.map(i32::from_le_bytes).unwrap_or(default))
    }
    /// A u32 field (or `default`).
    pub fn u32(&self, i: usize, default: u32) -> Result<u32> {
        Ok(self.scalar::<4>(i)?.map(u32::from_le_bytes).unwrap_or(default))
    }
    /// An i8 field (or `default`).
    pub fn i8(&self, i: usize, default: i8) -> Result<i8> {
        Ok(self.scalar::<1>(i)?.map(|b| b[0] as i8).unwrap_or(default))
    }
    /// A u8 / bool field (or `default`).
    pub fn u8(&self, i: usize, default: u8) -> Result<u8> {
        Ok(self.scalar::<1>(i)?.map(|b| b[0]).unwrap_or(default))
    }
    fn target(&self, i: usize) -> Result<Option<usize>> {
        match self.field(i)? {
            Some(p) => Ok(Some(p + self.buf.u32(p)? as usize)),
            None => Ok(None),
        }
    }
    /// A sub-table field.
    pub fn table(&self, i: usize) -> Result<Option<Table<'a>>> {
        self.target(i)?.map(|p| self.buf.table(p)).transpose()
    }
    /// A vector field: (start of elements, length).
    fn vector(&self, i: usize, elem: usize) -> Result<Option<(usize, usize)>> {
        match self.target(i)? {
            Some(p) => {
                let n = self.buf.u32(p)? as usize;
                let bytes = n.checked_mul(elem).ok_or("vector length overflows")?;
                self.buf.bytes(p + 4, bytes)?;
                Ok(Some((p + 4, n)))
            }
            None => Ok(None),
        }
    }
    /// A `[ubyte]` field.
    pub fn bytes(&self, i: usize) -> Result<Option<&'a [u8]>> {
        match self.vector(i, 1)? {
            Some((p, n)) => Ok(Some(self.buf.bytes(p, n)?)),
            None => Ok(None),
        }
    }
    /// A string field.
    pub fn string(&self, i: usize) -> Result<Option<String>> {
        Ok(self.bytes(i)?.map(|b| String::from_utf8_lossy(b).into_owned()))
    }
    /// An `[int]` field (empty when absent).
    pub fn i32s(&self, i: usize) -> Result<Vec<i32>> {
        match self.vector(i, 4)? {
            Some((p, n)) => (0..n).map(|k| self.buf.u32(p + 4 * k).map(|v| v as i32)).collect(),
            None => Ok(vec![]),
        }
    }
    /// A `[Table]` field (empty when absent).
    pub fn tables(&self, i: usize) -> Result<Vec<Table<'a>>> {
        match self.vector(i, 4)? {
            Some((p, n)) => (0..n)
                .map(|k| {
                    let at = p + 4 * k;
                    let t = at + self.buf.u32(at)? as usize;
                    self.buf.table(t)
                })
                .collect(),
            None => Ok(vec![]),
        }
    }
}
