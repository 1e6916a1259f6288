//! A TFLite model as a graph of the operators this crate runs: tensors (shapes, constant
//! data: f32 and int32 read at load, fp16 kept as stored until the model is planned),
//! operators with their options, inputs and outputs. Any operator or data type outside that set is refused by name.

use crate::fbs::{Buf, Table};

/// The operators supported (TFLite builtin codes in comments). Fields: `act` the fused
/// activation, `pad` the padding, `stride` / `dilation` / `filter` as [height, width].
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub enum Op {
    /// ADD (0).
    Add { act: Act },
    /// CONCATENATION (2).
    Concat { axis: i32, act: Act },
    /// CONV_2D (3).
    Conv { pad: Padding, stride: [usize; 2], dilation: [usize; 2], act: Act },
    /// DEPTHWISE_CONV_2D (4).
    Depthwise { pad: Padding, stride: [usize; 2], dilation: [usize; 2], multiplier: usize, act: Act },
    /// DEQUANTIZE (6), fp16 to f32.
    Dequantize,
    /// FULLY_CONNECTED (9).
    FullyConnected { act: Act, keep_dims: bool },
    /// LOGISTIC (14).
    Logistic,
    /// MAX_POOL_2D (17).
    MaxPool { pad: Padding, stride: [usize; 2], filter: [usize; 2], act: Act },
    /// RESHAPE (22).
    Reshape,
    /// RESIZE_BILINEAR (23).
    ResizeBilinear { align_corners: bool, half_pixel: bool },
    /// PAD (34).
    Pad,
    /// MEAN (40).
    Mean { keep_dims: bool },
    /// PRELU (54).
    Prelu,
}

/// Padding schemes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Padding {
    /// TensorFlow's SAME.
    Same,
    /// No padding.
    Valid,
}

/// Fused activations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    /// None.
    None,
    /// max(x, 0).
    Relu,
    /// clamp(x, -1, 1).
    ReluN1To1,
    /// clamp(x, 0, 6).
    Relu6,
    /// tanh.
    Tanh,
}

/// One tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorInfo {
    /// Its name.
    pub name: String,
    /// NHWC shape.
    pub shape: Vec<usize>,
    /// Constant data (f32, or i32 values as f32 for shape-like inputs), if any.
    pub data: Option<Vec<f32>>,
    /// Constant fp16 data as the file stores it, until a [`crate::interp::Model`] plans the
    /// graph: a convolution's weights are packed straight from it, any other constant is
    /// widened into `data` then.
    pub half: Option<Halves>,
    /// Constant integer data (int32 tensors).
    pub ints: Option<Vec<i32>>,
}

/// fp16 constant data: a view into the model file's bytes when those are shared with the
/// graph ([`Graph::parse_shared`]), or its own copy. Equal when the values are.
pub type Halves = crate::flat::Flat<half::f16>;

/// The halves of a file's little-endian bytes: a view into `shared` (which holds `raw`)
/// where this machine's halves have the file's layout, else a copy.
fn halves_from_le(raw: &[u8], shared: Option<&bytes::Bytes>) -> Halves {
    if let Some(h) = shared.and_then(|b| Halves::view(b.slice_ref(raw))) {
        return h;
    }
    raw.chunks_exact(2).map(|c| half::f16::from_le_bytes([c[0], c[1]])).collect::<Vec<_>>().into()
}

/// One operator application.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// The operator.
    pub op: Op,
    /// Input tensor indices (-1: absent optional input).
    pub inputs: Vec<i32>,
    /// Output tensor indices.
    pub outputs: Vec<usize>,
}

/// A parsed model.
#[derive(Clone, Debug, PartialEq)]
pub struct Graph {
    /// All tensors.
    pub tensors: Vec<TensorInfo>,
    /// Operators in execution order.
    pub nodes: Vec<Node>,
    /// Graph inputs.
    pub inputs: Vec<usize>,
    /// Graph outputs.
    pub outputs: Vec<usize>,
}

fn act(code: i8) -> Result<Act, String> {
    Ok(match code {
        0 => Act::None,
        1 => Act::Relu,
        2 => Act::ReluN1To1,
        3 => Act::Relu6,
        4 => Act::Tanh,
        c => return Err(format!("fused activation {c} is not supported")),
    })
}

fn padding(code: i8) -> Result<Padding, String> {
    match code {
        0 => Ok(Padding::Same),
        1 => Ok(Padding::Valid),
        c => Err(format!("padding {c} is not supported")),
    }
}

fn usize_pos(v: i32, what: &str) -> Result<usize, String> {
    if v >= 1 { Ok(v as usize) } else { Err(format!("{what} must be positive, not {v}")) }
}

fn options(code: i32, o: Option<Table>) -> Result<Op, String> {
    let need = |name: &str| o.ok_or_else(|| format!("{name} has no options"));
    Ok(match code {
        0 => Op::Add { act: act(o.map(|t| t.i8(0, 0)).transpose()?.unwrap_or(0))? },
        2 => {
            let t = need("CONCATENATION")?;
            Op::Concat { axis: t.i32(0, 0)?, act: act(t.i8(1, 0)?)? }
        }
        3 => {
            let t = need("CONV_2D")?;
            Op::Conv {
                pad: padding(t.i8(0, 0)?)?,
                stride: [usize_pos(t.i32(2, 1)?, "stride_h")?, usize_pos(t.i32(1, 1)?, "stride_w")?],
                act: act(t.i8(3, 0)?)?,
                dilation: [usize_pos(t.i32(5, 1)?, "dilation_h")?, usize_pos(t.i32(4, 1)?, "dilation_w")?],
            }
        }
        4 => {
            let t = need("DEPTHWISE_CONV_2D")?;
            Op::Depthwise {
                pad: padding(t.i8(0, 0)?)?,
                stride: [usize_pos(t.i32(2, 1)?, "stride_h")?, usize_pos(t.i32(1, 1)?, "stride_w")?],
                multiplier: usize_pos(t.i32(3, 1)?, "depth_multiplier")?,
                act: act(t.i8(4, 0)?)?,
                dilation: [usize_pos(t.i32(6, 1)?, "dilation_h")?, usize_pos(t.i32(5, 1)?, "dilation_w")?],
            }
        }
        6 => Op::Dequantize,
        9 => {
            let (a, keep) = match o {
                Some(t) => (t.i8(0, 0)?, t.u8(2, 0)? != 0),
                None => (0, false),
            };
            Op::FullyConnected { act: act(a)?, keep_dims: keep }
        }
        14 => Op::Logistic,
        17 => {
            let t = need("MAX_POOL_2D")?;
            Op::MaxPool {
                pad: padding(t.i8(0, 0)?)?,
                stride: [usize_pos(t.i32(2, 1)?, "stride_h")?, usize_pos(t.i32(1, 1)?, "stride_w")?],
                filter: [usize_pos(t.i32(4, 1)?, "filter_height")?, usize_pos(t.i32(3, 1)?, "filter_width")?],
                act: act(t.i8(5, 0)?)?,
            }
        }
        22 => Op::Reshape,
        23 => {
            let (a, h) = match o {
                Some(t) => (t.u8(2, 0)? != 0, t.u8(3, 0)? != 0),
                None => (false, false),
            };
            Op::ResizeBilinear { align_corners: a, half_pixel: h }
        }
        34 => Op::Pad,
        40 => Op::Mean { keep_dims: o.map(|t| t.u8(0, 0)).transpose()?.unwrap_or(0) != 0 },
        54 => Op::Prelu,
        c => return Err(format!("operator {} (builtin code {c}) is not supported", builtin_name(c))),
    })
}

/// A builtin operator's name, for messages.
pub fn builtin_name(code: i32) -> &'static str {
    match code {
        0 => "ADD",
        1 => "AVERAGE_POOL_2D",
        2 => "CONCATENATION",
        3 => "CONV_2D",
        4 => "DEPTHWISE_CONV_2D",
        6 => "DEQUANTIZE",
        9 => "FULLY_CONNECTED",
        14 => "LOGISTIC",
        17 => "MAX_POOL_2D",
        18 => "MUL",
        19 => "RELU",
        22 => "RESHAPE",
        23 => "RESIZE_BILINEAR",
        25 => "SOFTMAX",
        32 => "CUSTOM",
        34 => "PAD",
        40 => "MEAN",
        54 => "PRELU",
        _ => "an unknown operator",
    }
}

/// fp16 values widened to f32 (the slice conversion uses the CPU's F16C instructions where
/// it has them).
pub fn widen_f16(h: &[half::f16]) -> Vec<f32> {
    let mut wide = vec![0.0f32; h.len()];
    half::slice::HalfFloatSliceExt::convert_to_f32_slice(h, &mut wide);
    wide
}

impl Graph {
    /// Parses a `.tflite` file's bytes; constants are copied out of them.
    pub fn parse(bytes: &[u8]) -> crate::Result<Graph> {
        Graph::parse_from(bytes, None).map_err(crate::Error::Parse)
    }

    /// As [`Graph::parse`], with the fp16 constants (nearly all of a MediaPipe model) left
    /// in `bytes` as views, not copied: the graph holds the bytes until a
    /// [`crate::interp::Model`] has planned it.
    pub fn parse_shared(bytes: bytes::Bytes) -> crate::Result<Graph> {
        Graph::parse_from(&bytes, Some(&bytes)).map_err(crate::Error::Parse)
    }

    fn parse_from(bytes: &[u8], shared: Option<&bytes::Bytes>) -> Result<Graph, String> {
        if bytes.len() < 8 || &bytes[4..8] != b"TFL3" {
            return Err("not a TFLite model (no TFL3 identifier)".into());
        }
        let buf = Buf(bytes);
        let model = buf.root()?;
        let codes: Vec<i32> = model.tables(1)?.iter().map(|c| Ok::<i32, String>(c.i8(0, 0)? as i32).and_then(|d| Ok(d.max(c.i32(3, 0)?)))).collect::<Result<_, _>>()?;
        let subgraphs = model.tables(2)?;
        let sg = subgraphs.first().ok_or("the model has no subgraph")?;
        let buffers = model.tables(4)?;
        let mut tensors = vec![];
        for t in sg.tables(0)? {
            let name = t.string(3)?.unwrap_or_default();
            let shape: Vec<usize> = t.i32s(0)?.iter().map(|&d| if d >= 0 { Ok(d as usize) } else { Err(format!("tensor {name:?} has a dynamic dimension")) }).collect::<Result<_, _>>()?;
            let ty = t.i8(1, 0)?;
            let bi = t.u32(2, 0)? as usize;
            let raw = match buffers.get(bi) {
                Some(b) => b.bytes(0)?.filter(|d| !d.is_empty()),
                None if bi == 0 => None,
                None => return Err(format!("tensor {name:?} names buffer {bi}, which does not exist")),
            };
            let n: usize = shape.iter().product();
            let (mut data, mut half, mut ints) = (None, None, None);
            if let Some(raw) = raw {
                let need = |size: usize| if raw.len() == n * size { Ok(()) } else { Err(format!("tensor {name:?} holds {} bytes, its shape {shape:?} needs {}", raw.len(), n * size)) };
                match ty {
                    0 => {
                        need(4)?;
                        data = Some(raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect());
                    }
                    1 => {
                        need(2)?;
                        half = Some(halves_from_le(raw, shared));
                    }
                    2 => {
                        need(4)?;
                        ints = Some(raw.chunks_exact(4).map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect::<Vec<_>>());
                    }
                    other => return Err(format!("tensor {name:?} has data type {other}, which is not supported")),
                }
            } else if ty != 0 && ty != 1 && ty != 2 {
                return Err(format!("tensor {name:?} has data type {ty}, which is not supported"));
            }
            tensors.push(TensorInfo { name, shape, data, half, ints });
        }
        let nt = tensors.len();
        let check = |i: i32, optional: bool| -> Result<i32, String> {
            if (i == -1 && optional) || (i >= 0 && (i as usize) < nt) { Ok(i) } else { Err(format!("tensor index {i} is out of range ({nt} tensors)")) }
        };
        let mut nodes = vec![];
        for o in sg.tables(3)? {
            let oi = o.u32(0, 0)? as usize;
            let code = *codes.get(oi).ok_or_else(|| format!("operator code {oi} does not exist"))?;
            let op = options(code, o.table(4)?)?;
            let inputs = o.i32s(1)?.into_iter().map(|i| check(i, true)).collect::<Result<Vec<_>, _>>()?;
            let outputs = o.i32s(2)?.into_iter().map(|i| check(i, false).map(|i| i as usize)).collect::<Result<Vec<_>, _>>()?;
            if outputs.is_empty() || inputs.is_empty() {
                return Err(format!("a {} operator has no inputs or outputs", builtin_name(code)));
            }
            nodes.push(Node { op, inputs, outputs });
        }
        let inputs = sg.i32s(1)?.into_iter().map(|i| check(i, false).map(|i| i as usize)).collect::<Result<Vec<_>, _>>()?;
        let outputs = sg.i32s(2)?.into_iter().map(|i| check(i, false).map(|i| i as usize)).collect::<Result<Vec<_>, _>>()?;
        let mut g = Graph { tensors, nodes, inputs, outputs };
        g.fold_dequantize();
        Ok(g)
    }

    /// DEQUANTIZE of a constant becomes the constant itself (its fp16 values, widened when
    /// the model is planned). The values move to the output where nothing else reads the
    /// fp16 tensor (the usual case), so a model's weights are held once.
    fn fold_dequantize(&mut self) {
        let mut readers = vec![0usize; self.tensors.len()];
        for n in &self.nodes {
            for &i in n.inputs.iter().filter(|&&i| i >= 0) {
                readers[i as usize] += 1;
            }
        }
        let mut keep = vec![];
        for n in std::mem::take(&mut self.nodes) {
            if n.op == Op::Dequantize && n.inputs[0] >= 0 {
                let src = n.inputs[0] as usize;
                let alone = readers[src] == 1 && !self.outputs.contains(&src);
                let t = &mut self.tensors[src];
                let (data, half) = if alone { (t.data.take(), t.half.take()) } else { (t.data.clone(), t.half.clone()) };
                if data.is_some() || half.is_some() {
                    let out = &mut self.tensors[n.outputs[0]];
                    (out.data, out.half) = (data, half);
                    continue;
                }
            }
            keep.push(n);
        }
        self.nodes = keep;
    }

    /// The tensor index of a graph output by name.
    pub fn output_named(&self, name: &str) -> Option<usize> {
        self.outputs.iter().copied().find(|&i| self.tensors[i].name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::halves_from_le;

    #[test]
    fn halves_are_viewed_in_place_where_aligned_and_copied_where_not() {
        let values: Vec<half::f16> = [0.5f32, -2.0, 65504.0, 1e-7, f32::INFINITY].iter().map(|&x| half::f16::from_f32(x)).collect();
        // The little-endian bytes at an even and at an odd offset of one buffer.
        let mut raw = vec![0u8; 1];
        raw.extend(values.iter().flat_map(|h| h.to_le_bytes()));
        raw.push(0);
        raw.extend(values.iter().flat_map(|h| h.to_le_bytes()));
        let bytes = bytes::Bytes::from(raw);
        let n = 2 * values.len();
        let (odd, even) = (&bytes[1..1 + n], &bytes[2 + n..2 + 2 * n]);
        let (odd, even) = if (bytes.as_ptr() as usize).is_multiple_of(2) { (odd, even) } else { (even, odd) };
        let viewed = halves_from_le(even, Some(&bytes));
        assert!(viewed.is_shared() && viewed.as_slice() == values, "{viewed:?}");
        let copied = halves_from_le(odd, Some(&bytes));
        assert!(!copied.is_shared() && copied.as_slice() == values, "{copied:?}");
        assert!(!halves_from_le(even, None).is_shared());
        assert_eq!(viewed, copied);
    }

    #[test]
    fn fp16_is_widened_exactly() {
        // Every 16-bit pattern (infinities, NaNs and subnormals among them) against the
        // bit-level definition via f64.
        let bits: Vec<u16> = (0..=u16::MAX).collect();
        let halves: Vec<half::f16> = bits.iter().map(|&b| half::f16::from_bits(b)).collect();
        let wide = super::widen_f16(&halves);
        assert_eq!(wide.len(), bits.len());
        for (&b, &w) in bits.iter().zip(&wide) {
            let (sign, exp, man) = ((b >> 15) as i32, ((b >> 10) & 0x1f) as i32, (b & 0x3ff) as f64);
            let mag = match exp {
                0 => man * 2f64.powi(-24),
                31 if man == 0.0 => f64::INFINITY,
                31 => f64::NAN,
                e => (1.0 + man / 1024.0) * 2f64.powi(e - 15),
            };
            let want = if sign == 1 { -mag } else { mag };
            assert!(want.is_nan() && w.is_nan() || want as f32 == w, "{b:#06x}: {w} against {want}");
        }
    }
}
