//! A pickle reader for MANO model files: a small interpreter for the opcodes and classes that
//! those files use (protocols 0 to 4, Python 2 and 3), which builds plain values and never
//! runs code. Any global outside a short list of data classes is refused by name as soon as
//! the pickle names it.
//!
//! Understood classes: NumPy arrays (`numpy.core.multiarray._reconstruct`, `numpy.ndarray`,
//! `numpy.dtype`, NumPy scalars), `_codecs.encode` (how Python 3 pickles bytes at protocol 2),
//! SciPy's `csc_matrix`, chumpy's `Ch` and `Select`, and Python 2's `copy_reg._reconstructor`
//! over `object`. They are recognised by name and interpreted here; nothing is imported.

use super::npy::{Array, DType};
use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

/// The globals a MANO file may name.
const ALLOWED: [&str; 16] = [
    "numpy.core.multiarray._reconstruct",
    "numpy._core.multiarray._reconstruct",
    "numpy.ndarray",
    "numpy.dtype",
    "numpy.core.multiarray.scalar",
    "numpy._core.multiarray.scalar",
    "_codecs.encode",
    "scipy.sparse.csc.csc_matrix",
    "scipy.sparse._csc.csc_matrix",
    "scipy.sparse.csc_matrix",
    "chumpy.ch.Ch",
    "chumpy.reordering.Select",
    "copy_reg._reconstructor",
    "copyreg._reconstructor",
    "__builtin__.object",
    "builtins.object",
];

/// A value the interpreter builds.
#[derive(Clone, Debug)]
pub enum Value {
    /// `None`.
    None,
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// Text.
    Str(Rc<str>),
    /// Bytes (Python 2 `str`, Python 3 `bytes`).
    Bytes(Rc<[u8]>),
    /// A tuple.
    Tuple(Rc<[Value]>),
    /// A list.
    List(Rc<RefCell<Vec<Value>>>),
    /// A dict, in insertion order.
    Dict(Rc<RefCell<Vec<(Value, Value)>>>),
    /// A named global (one of the allowed classes or functions).
    Global(Rc<str>),
    /// An object of an allowed class with its state.
    Object(Rc<RefCell<Object>>),
    /// A finished NumPy array.
    Array(Rc<Array>),
}

/// An object under construction: its class, constructor arguments and `BUILD` state.
#[derive(Debug)]
pub struct Object {
    /// The class (or the function that made it).
    pub class: Rc<str>,
    /// The arguments it was made with.
    pub args: Vec<Value>,
    /// Its state, once `BUILD` has run.
    pub state: Value,
}

impl Value {
    /// The text of a `Str`, or of `Bytes` read as Latin-1 (Python 2 strings).
    pub fn as_text(&self) -> Option<String> {
        match self {
            Value::Str(s) => Some(s.to_string()),
            Value::Bytes(b) => Some(b.iter().map(|&c| c as char).collect()),
            _ => None,
        }
    }
    /// The entries of a dict.
    pub fn dict_entries(&self) -> Option<Vec<(Value, Value)>> {
        match self {
            Value::Dict(d) => Some(d.borrow().clone()),
            _ => None,
        }
    }
    /// Looks up a text key of a dict.
    pub fn get(&self, key: &str) -> Option<Value> {
        self.dict_entries()?.into_iter().find(|(k, _)| k.as_text().as_deref() == Some(key)).map(|(_, v)| v)
    }
    fn describe(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "bool",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "str",
            Value::Bytes(_) => "bytes",
            Value::Tuple(_) => "tuple",
            Value::List(_) => "list",
            Value::Dict(_) => "dict",
            Value::Global(_) => "global",
            Value::Object(_) => "object",
            Value::Array(_) => "array",
        }
    }
}

/// Interprets a pickle and returns the value it builds. Errors are one line.
///
/// The result is a tree: a pickle whose containers refer to themselves (which a model file
/// never does) is refused, and every container the interpreter made is emptied before it
/// returns, so no reference cycle outlives it.
pub fn parse(bytes: &[u8]) -> Result<Value, String> {
    let mut m = Machine { b: bytes, pos: 0, stack: vec![], marks: vec![], memo: HashMap::new(), made: vec![] };
    let v = m.run()?;
    detach(&v, 0)
}

/// The deepest nesting a model file needs is a handful of levels.
const MAX_DEPTH: usize = 32;

/// A copy of `v` with fresh containers, refusing cycles and deep nesting.
fn detach(v: &Value, depth: usize) -> Result<Value, String> {
    if depth > MAX_DEPTH {
        return Err("the pickle nests containers too deeply (or refers to itself)".into());
    }
    Ok(match v {
        Value::Tuple(t) => Value::Tuple(t.iter().map(|x| detach(x, depth + 1)).collect::<Result<Vec<_>, _>>()?.into()),
        Value::List(l) => {
            let items = l.borrow().iter().map(|x| detach(x, depth + 1)).collect::<Result<Vec<_>, _>>()?;
            Value::List(Rc::new(RefCell::new(items)))
        }
        Value::Dict(d) => {
            let items = d.borrow().iter().map(|(k, x)| Ok((detach(k, depth + 1)?, detach(x, depth + 1)?))).collect::<Result<Vec<_>, String>>()?;
            Value::Dict(Rc::new(RefCell::new(items)))
        }
        Value::Object(o) => {
            let o = o.borrow();
            Value::Object(Rc::new(RefCell::new(Object { class: o.class.clone(), args: o.args.iter().map(|x| detach(x, depth + 1)).collect::<Result<_, _>>()?, state: detach(&o.state, depth + 1)? })))
        }
        other => other.clone(),
    })
}

struct Machine<'a> {
    b: &'a [u8],
    pos: usize,
    stack: Vec<Value>,
    marks: Vec<usize>,
    memo: HashMap<u64, Value>,
    /// Every mutable container made, emptied on drop to break any reference cycle.
    made: Vec<Value>,
}

impl Drop for Machine<'_> {
    fn drop(&mut self) {
        for v in &self.made {
            match v {
                Value::List(l) => l.borrow_mut().clear(),
                Value::Dict(d) => d.borrow_mut().clear(),
                Value::Object(o) => {
                    let mut o = o.borrow_mut();
                    o.args.clear();
                    o.state = Value::None;
                }
                _ => {}
            }
        }
    }
}

impl<'a> Machine<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| format!("truncated pickle at byte {}", self.pos))?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn le(&mut self, n: usize) -> Result<u64, String> {
        let s = self.take(n)?;
        Ok(s.iter().rev().fold(0u64, |a, &x| (a << 8) | x as u64))
    }
    fn line(&mut self) -> Result<&'a str, String> {
        let rest = &self.b[self.pos.min(self.b.len())..];
        let n = rest.iter().position(|&c| c == b'\n').ok_or_else(|| format!("truncated pickle at byte {}", self.pos))?;
        let s = std::str::from_utf8(&rest[..n]).map_err(|_| format!("bad text at byte {}", self.pos))?;
        self.pos += n + 1;
        Ok(s.trim_end_matches('\r'))
    }
    fn pop(&mut self) -> Result<Value, String> {
        let floor = self.marks.last().copied().unwrap_or(0);
        if self.stack.len() <= floor {
            return Err(format!("stack underflow at byte {}", self.pos));
        }
        self.stack.pop().ok_or_else(|| "stack underflow".to_string())
    }
    fn top(&self) -> Result<&Value, String> {
        self.stack.last().ok_or_else(|| format!("empty stack at byte {}", self.pos))
    }
    fn pop_mark(&mut self) -> Result<Vec<Value>, String> {
        let m = self.marks.pop().ok_or_else(|| format!("no MARK before byte {}", self.pos))?;
        if m > self.stack.len() {
            return Err("corrupt MARK".into());
        }
        Ok(self.stack.split_off(m))
    }
    fn push(&mut self, v: Value) {
        if matches!(v, Value::List(_) | Value::Dict(_) | Value::Object(_)) {
            self.made.push(v.clone());
        }
        self.stack.push(v);
    }
    fn global(&mut self, module: &str, name: &str) -> Result<(), String> {
        let full = format!("{module}.{name}");
        if !ALLOWED.contains(&full.as_str()) {
            return Err(format!("refused: the pickle names the global '{full}', which a model file never needs (nothing was run)"));
        }
        self.push(Value::Global(full.into()));
        Ok(())
    }
    fn memo_put(&mut self, k: u64) -> Result<(), String> {
        let v = self.top()?.clone();
        if self.memo.len() > 1_000_000 {
            return Err("memo too large".into());
        }
        self.memo.insert(k, v);
        Ok(())
    }
    fn memo_get(&mut self, k: u64) -> Result<(), String> {
        let v = self.memo.get(&k).cloned().ok_or_else(|| format!("memo key {k} missing at byte {}", self.pos))?;
        self.push(v);
        Ok(())
    }

    fn run(&mut self) -> Result<Value, String> {
        loop {
            let at = self.pos;
            let op = self.u8()?;
            match op {
                0x80 => {
                    let p = self.u8()?;
                    if p > 5 {
                        return Err(format!("unsupported pickle protocol {p}"));
                    }
                }
                0x95 => {
                    self.take(8)?;
                } // FRAME
                b'.' => return self.pop(),
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    self.pop()?;
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let v = self.top()?.clone();
                    self.push(v);
                }
                b'N' => self.push(Value::None),
                0x88 => self.push(Value::Bool(true)),
                0x89 => self.push(Value::Bool(false)),
                b'I' => {
                    let l = self.line()?;
                    let v = match l {
                        "00" => Value::Bool(false),
                        "01" => Value::Bool(true),
                        _ => Value::Int(l.parse().map_err(|_| format!("bad INT {l:?}"))?),
                    };
                    self.push(v);
                }
                b'L' => {
                    let l = self.line()?.trim_end_matches('L');
                    self.push(Value::Int(l.parse().map_err(|_| format!("bad LONG {l:?}"))?));
                }
                b'J' => {
                    let v = self.le(4)? as u32 as i32;
                    self.push(Value::Int(v as i64));
                }
                b'K' => {
                    let v = self.u8()?;
                    self.push(Value::Int(v as i64));
                }
                b'M' => {
                    let v = self.le(2)?;
                    self.push(Value::Int(v as i64));
                }
                0x8a => {
                    let n = self.u8()? as usize;
                    let s = self.take(n)?;
                    if n > 8 {
                        return Err("integer too large".into());
                    }
                    let mut v: i64 = 0;
                    for (i, &c) in s.iter().enumerate() {
                        v |= (c as i64) << (8 * i);
                    }
                    if n > 0 && n < 8 && s[n - 1] & 0x80 != 0 {
                        v -= 1i64 << (8 * n);
                    }
                    self.push(Value::Int(v));
                }
                b'F' => {
                    let l = self.line()?;
                    self.push(Value::Float(l.parse().map_err(|_| format!("bad FLOAT {l:?}"))?));
                }
                b'G' => {
                    let s = self.take(8)?;
                    let mut a = [0u8; 8];
                    a.copy_from_slice(s);
                    self.push(Value::Float(f64::from_be_bytes(a)));
                }
                b'S' => {
                    let l = self.line()?;
                    let inner = l.get(1..l.len().saturating_sub(1)).unwrap_or("");
                    self.push(Value::Bytes(unescape(inner).into()));
                }
                b'V' => {
                    let l = self.line()?.to_string();
                    self.push(Value::Str(l.into()));
                }
                b'T' | b'U' | b'B' | b'C' | 0x8e => {
                    let n = match op {
                        b'U' | b'C' => self.u8()? as usize,
                        0x8e => self.le(8)? as usize,
                        _ => self.le(4)? as usize,
                    };
                    let s = self.take(n)?;
                    self.push(Value::Bytes(s.into()));
                }
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        0x8c => self.u8()? as usize,
                        0x8d => self.le(8)? as usize,
                        _ => self.le(4)? as usize,
                    };
                    let s = std::str::from_utf8(self.take(n)?).map_err(|_| format!("bad UTF-8 at byte {at}"))?;
                    self.push(Value::Str(s.into()));
                }
                b')' => self.push(Value::Tuple(Rc::from(vec![]))),
                b't' => {
                    let items = self.pop_mark()?;
                    self.push(Value::Tuple(items.into()));
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    let mut items = vec![];
                    for _ in 0..n {
                        items.push(self.pop()?);
                    }
                    items.reverse();
                    self.push(Value::Tuple(items.into()));
                }
                b']' => self.push(Value::List(Rc::new(RefCell::new(vec![])))),
                b'l' => {
                    let items = self.pop_mark()?;
                    self.push(Value::List(Rc::new(RefCell::new(items))));
                }
                b'}' => self.push(Value::Dict(Rc::new(RefCell::new(vec![])))),
                b'd' => {
                    let items = self.pop_mark()?;
                    let d = pairs(items)?;
                    self.push(Value::Dict(Rc::new(RefCell::new(d))));
                }
                b'a' => {
                    let v = self.pop()?;
                    list_extend(self.top()?, vec![v])?;
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    list_extend(self.top()?, items)?;
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    dict_insert(self.top()?, vec![(k, v)])?;
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    let p = pairs(items)?;
                    dict_insert(self.top()?, p)?;
                }
                b'p' => {
                    let l = self.line()?;
                    let k = l.parse().map_err(|_| format!("bad PUT {l:?}"))?;
                    self.memo_put(k)?;
                }
                b'q' => {
                    let k = self.u8()? as u64;
                    self.memo_put(k)?;
                }
                b'r' => {
                    let k = self.le(4)?;
                    self.memo_put(k)?;
                }
                0x94 => {
                    let k = self.memo.len() as u64;
                    self.memo_put(k)?;
                }
                b'g' => {
                    let l = self.line()?;
                    let k = l.parse().map_err(|_| format!("bad GET {l:?}"))?;
                    self.memo_get(k)?;
                }
                b'h' => {
                    let k = self.u8()? as u64;
                    self.memo_get(k)?;
                }
                b'j' => {
                    let k = self.le(4)?;
                    self.memo_get(k)?;
                }
                b'c' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    self.global(&module, &name)?;
                }
                0x93 => {
                    let name = self.pop()?.as_text().ok_or("STACK_GLOBAL needs text")?;
                    let module = self.pop()?.as_text().ok_or("STACK_GLOBAL needs text")?;
                    self.global(&module, &name)?;
                }
                b'R' => {
                    let args = self.pop()?;
                    let f = self.pop()?;
                    let v = call(&f, args)?;
                    self.push(v);
                }
                0x81 => {
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    let v = call(&cls, args)?;
                    self.push(v);
                }
                0x92 => {
                    let _kwargs = self.pop()?;
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    let v = call(&cls, args)?;
                    self.push(v);
                }
                b'b' => {
                    let state = self.pop()?;
                    let obj = self.pop()?;
                    let v = build(obj, state)?;
                    self.push(v);
                }
                other => return Err(format!("unsupported pickle opcode 0x{other:02x} at byte {at}")),
            }
        }
    }
}

fn pairs(items: Vec<Value>) -> Result<Vec<(Value, Value)>, String> {
    if !items.len().is_multiple_of(2) {
        return Err("odd number of dict items".into());
    }
    let mut it = items.into_iter();
    let mut out = vec![];
    while let (Some(k), Some(v)) = (it.next(), it.next()) {
        out.push((k, v));
    }
    Ok(out)
}

fn list_extend(target: &Value, items: Vec<Value>) -> Result<(), String> {
    match target {
        Value::List(l) => {
            l.borrow_mut().extend(items);
            Ok(())
        }
        v => Err(format!("APPEND to a {}", v.describe())),
    }
}

fn dict_insert(target: &Value, items: Vec<(Value, Value)>) -> Result<(), String> {
    match target {
        Value::Dict(d) => {
            let mut d = d.borrow_mut();
            for (k, v) in items {
                let key = k.as_text();
                if let Some(slot) = d.iter_mut().find(|(old, _)| key.is_some() && old.as_text() == key) {
                    slot.1 = v;
                } else {
                    d.push((k, v));
                }
            }
            Ok(())
        }
        v => Err(format!("SETITEM on a {}", v.describe())),
    }
}

fn tuple(v: &Value) -> Result<Rc<[Value]>, String> {
    match v {
        Value::Tuple(t) => Ok(t.clone()),
        v => Err(format!("expected a tuple, found a {}", v.describe())),
    }
}

/// "Calls" an allowed global: builds the value it would return, without running anything.
fn call(f: &Value, args: Value) -> Result<Value, String> {
    let name = match f {
        Value::Global(g) => g.clone(),
        v => return Err(format!("cannot call a {}", v.describe())),
    };
    let args = tuple(&args)?;
    match &*name {
        "_codecs.encode" => {
            let s = args.first().and_then(|v| v.as_text()).ok_or("_codecs.encode needs a string")?;
            let enc = args.get(1).and_then(|v| v.as_text()).unwrap_or_else(|| "utf-8".into());
            let bytes: Vec<u8> = match enc.to_ascii_lowercase().as_str() {
                "latin1" | "latin-1" | "iso-8859-1" => s.chars().map(|c| c as u32).map(|c| u8::try_from(c).map_err(|_| "bad latin-1 text")).collect::<Result<_, _>>()?,
                "utf-8" | "utf8" => s.into_bytes(),
                e => return Err(format!("_codecs.encode with encoding {e}")),
            };
            Ok(Value::Bytes(bytes.into()))
        }
        "numpy.core.multiarray.scalar" | "numpy._core.multiarray.scalar" => {
            let dt = args.first().ok_or("scalar needs a dtype")?;
            let (dtype, big) = dtype_of(dt)?;
            let raw = match args.get(1) {
                Some(Value::Bytes(b)) => b.clone(),
                _ => return Err("scalar needs bytes".into()),
            };
            if raw.len() < dtype.size() {
                return Err("truncated scalar".into());
            }
            let x = dtype.decode(&raw, big);
            Ok(match dtype {
                DType::F32 | DType::F64 => Value::Float(x),
                _ => Value::Int(x as i64),
            })
        }
        _ => Ok(Value::Object(Rc::new(RefCell::new(Object { class: name, args: args.to_vec(), state: Value::None })))),
    }
}

/// The element type of a `numpy.dtype` object.
fn dtype_of(v: &Value) -> Result<(DType, bool), String> {
    let Value::Object(o) = v else { return Err(format!("expected a dtype, found a {}", v.describe())) };
    let o = o.borrow();
    if &*o.class != "numpy.dtype" {
        return Err(format!("expected a dtype, found {}", o.class));
    }
    let code = o.args.first().and_then(|v| v.as_text()).ok_or("dtype without a type code")?;
    let order = match &o.state {
        Value::Tuple(t) => t.get(1).and_then(|v| v.as_text()).unwrap_or_else(|| "<".into()),
        _ => "<".into(),
    };
    let order = if order == "|" || order == "=" { "<".to_string() } else { order };
    DType::parse(&format!("{order}{code}")).ok_or_else(|| format!("unsupported dtype {code}"))
}

/// `BUILD`: gives an object its state; a NumPy array becomes an [`Array`] here.
fn build(obj: Value, state: Value) -> Result<Value, String> {
    let Value::Object(o) = &obj else { return Err(format!("BUILD on a {}", obj.describe())) };
    let class = o.borrow().class.clone();
    if class.ends_with("_reconstruct") || &*class == "numpy.ndarray" {
        // state = (version, shape, dtype, is_fortran, raw data)
        let t = tuple(&state)?;
        let (shape_v, dt, fortran, raw) = match t.len() {
            5 => (&t[1], &t[2], &t[3], &t[4]),
            4 => (&t[0], &t[1], &t[2], &t[3]),
            n => return Err(format!("array state of length {n}")),
        };
        let shape: Vec<usize> = tuple(shape_v)?
            .iter()
            .map(|v| match v {
                Value::Int(i) if *i >= 0 => Ok(*i as usize),
                _ => Err("bad array shape".to_string()),
            })
            .collect::<Result<_, _>>()?;
        let (dtype, big) = dtype_of(dt)?;
        let fortran = matches!(fortran, Value::Bool(true) | Value::Int(1));
        let raw = match raw {
            Value::Bytes(b) => b.clone(),
            Value::Str(s) => s.chars().map(|c| c as u32 as u8).collect::<Vec<u8>>().into(),
            v => return Err(format!("array data is a {}, not bytes (object arrays are not supported)", v.describe())),
        };
        let count = shape.iter().try_fold(1usize, |a, &s| a.checked_mul(s)).ok_or("array too large")?;
        let need = count.checked_mul(dtype.size()).ok_or("array too large")?;
        if raw.len() != need {
            return Err(format!("array of shape {shape:?} needs {need} bytes of data, has {}", raw.len()));
        }
        let data = dtype.decode_all(&raw, big);
        let a = if fortran { Array::from_fortran(shape, dtype, data) } else { Array::new(shape, dtype, data) };
        return Ok(Value::Array(Rc::new(a)));
    }
    o.borrow_mut().state = state;
    Ok(obj)
}

/// Python 2 `repr` string escapes, for protocol-0 `STRING`.
fn unescape(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'\\' && i + 1 < b.len() {
            i += 1;
            match b[i] {
                b'n' => out.push(b'\n'),
                b't' => out.push(b'\t'),
                b'r' => out.push(b'\r'),
                b'\\' => out.push(b'\\'),
                b'\'' => out.push(b'\''),
                b'"' => out.push(b'"'),
                b'x' if i + 2 < b.len() => {
                    let h = std::str::from_utf8(&b[i + 1..i + 3]).ok().and_then(|h| u8::from_str_radix(h, 16).ok());
                    out.push(h.unwrap_or(b'?'));
                    i += 2;
                }
                c => {
                    out.push(b'\\');
                    out.push(c);
                }
            }
        } else {
            out.push(b[i]);
        }
        i += 1;
    }
    out
}

/// Turns a value that holds numbers into an [`Array`]: a NumPy array, a chumpy `Ch`
/// (its `x`), a chumpy `Select` (`a.ravel()[idxs].reshape(preferred_shape)`), or a SciPy
/// CSC matrix (densified).
pub fn to_array(v: &Value) -> Result<Array, String> {
    match v {
        Value::Array(a) => Ok((**a).clone()),
        Value::Object(o) => {
            let o = o.borrow();
            match &*o.class {
                "chumpy.ch.Ch" => {
                    let x = o.state.get("x").ok_or("chumpy Ch without 'x'")?;
                    to_array(&x)
                }
                "chumpy.reordering.Select" => {
                    let a = to_array(&o.state.get("a").ok_or("chumpy Select without 'a'")?)?;
                    let idxs = to_array(&o.state.get("idxs").ok_or("chumpy Select without 'idxs'")?)?;
                    let data: Vec<f64> = idxs.data.iter().map(|&i| a.data.get(i as usize).copied().ok_or_else(|| format!("Select index {i} out of range"))).collect::<Result<_, _>>()?;
                    let shape = match o.state.get("preferred_shape") {
                        Some(Value::Tuple(t)) => t
                            .iter()
                            .map(|v| match v {
                                Value::Int(i) if *i >= 0 => Ok(*i as usize),
                                _ => Err("bad preferred_shape".to_string()),
                            })
                            .collect::<Result<Vec<_>, _>>()?,
                        _ => vec![data.len()],
                    };
                    if shape.iter().product::<usize>() != data.len() {
                        return Err(format!("Select of {} values cannot take shape {shape:?}", data.len()));
                    }
                    Ok(Array::new(shape, a.dtype, data))
                }
                c if c.ends_with("csc_matrix") => csc_to_dense(&o.state),
                c => Err(format!("a {c} object is not an array")),
            }
        }
        v => Err(format!("a {} is not an array", v.describe())),
    }
}

fn csc_to_dense(state: &Value) -> Result<Array, String> {
    let get = |k: &str| state.get(k).ok_or_else(|| format!("csc_matrix without '{k}'"));
    let data = to_array(&get("data")?)?;
    let indices = to_array(&get("indices")?)?;
    let indptr = to_array(&get("indptr")?)?;
    let shape_v = state.get("_shape").or_else(|| state.get("shape")).ok_or("csc_matrix without a shape")?;
    let shape = tuple(&shape_v)?;
    let (rows, cols) = match &shape[..] {
        [Value::Int(r), Value::Int(c)] if *r >= 0 && *c >= 0 => (*r as usize, *c as usize),
        _ => return Err("csc_matrix shape is not two integers".into()),
    };
    if indptr.data.len() != cols + 1 || indices.data.len() != data.data.len() {
        return Err(format!("csc_matrix of shape ({rows}, {cols}) has inconsistent index arrays"));
    }
    let total = rows.checked_mul(cols).filter(|&n| n <= 1 << 28).ok_or("csc_matrix too large")?;
    let mut dense = vec![0.0; total];
    for c in 0..cols {
        let (a, b) = (indptr.data[c] as usize, indptr.data[c + 1] as usize);
        if a > b || b > data.data.len() {
            return Err("csc_matrix indptr out of range".into());
        }
        for k in a..b {
            let r = indices.data[k] as usize;
            if r >= rows {
                return Err(format!("csc_matrix row index {r} out of range"));
            }
            dense[r * cols + c] += data.data[k];
        }
    }
    Ok(Array::new(vec![rows, cols], DType::F64, dense))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn self_referential_containers_are_refused_without_leaking() {
        // ] q0 h0 a . : a list appended to itself (found by the fuzzer as a leak).
        let e = parse(b"\x80\x02]q\x00h\x00a.").unwrap_err();
        assert!(e.contains("refers to itself"), "{e}");
        // A dict whose value is itself.
        assert!(parse(b"}q\x00U\x01kh\x00s.").is_err());
    }

    #[test]
    fn plain_values_parse() {
        let v = parse(b"\x80\x02}q\x00(U\x01aK\x05U\x01bG?\xf8\x00\x00\x00\x00\x00\x00U\x01c]q\x01(\x88\x89NeU\x01d\x8a\x02\x00\x80u.").unwrap();
        assert!(matches!(v.get("a"), Some(Value::Int(5))));
        assert!(matches!(v.get("b"), Some(Value::Float(x)) if x == 1.5));
        assert!(matches!(v.get("c"), Some(Value::List(_))));
        assert!(matches!(v.get("d"), Some(Value::Int(-32768))));
    }
}
