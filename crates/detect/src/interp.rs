//! Runs a [`Graph`] on f32 NHWC tensors. Convolutions are an im2col and a GEMM
//! (`matrixmultiply`), split over output rows on rayon's threads; the other operators are
//! direct loops. Each operator's arithmetic follows TFLite's reference kernels (SAME
//! padding, half-pixel bilinear resizing, PReLU's broadcast alpha).

use crate::tflite::{Act, Graph, Op, Padding};
use rayon::prelude::*;

/// A value: data and shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Value {
    /// Row-major data.
    pub data: Vec<f32>,
    /// Shape.
    pub shape: Vec<usize>,
}

/// A borrowed value: a constant of the graph or a computed tensor, read without copying.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    shape: &'a [usize],
}

impl<'a> View<'a> {
    fn of(v: &'a Value) -> View<'a> {
        View { data: &v.data, shape: &v.shape }
    }
    fn to_value(self) -> Value {
        Value { data: self.data.to_vec(), shape: self.shape.to_vec() }
    }
}

fn activate(x: &mut [f32], a: Act) {
    match a {
        Act::None => {}
        Act::Relu => x.iter_mut().for_each(|v| *v = v.max(0.0)),
        Act::ReluN1To1 => x.iter_mut().for_each(|v| *v = v.clamp(-1.0, 1.0)),
        Act::Relu6 => x.iter_mut().for_each(|v| *v = v.clamp(0.0, 6.0)),
        Act::Tanh => x.iter_mut().for_each(|v| *v = v.tanh()),
    }
}

/// Output size and leading pad of one spatial axis.
fn window(input: usize, k: usize, stride: usize, dilation: usize, pad: Padding) -> (usize, usize) {
    let ek = (k - 1) * dilation + 1;
    match pad {
        Padding::Same => {
            let out = input.div_ceil(stride);
            let total = ((out - 1) * stride + ek).saturating_sub(input);
            (out, total / 2)
        }
        Padding::Valid => ((input + 1).saturating_sub(ek).div_ceil(stride), 0),
    }
}

/// The input coordinate of output `o`'s tap `k`, if inside `0..size`.
fn tap(o: usize, k: usize, stride: usize, dilation: usize, pad: usize, size: usize) -> Option<usize> {
    let i = (o * stride + k * dilation) as isize - pad as isize;
    (i >= 0 && i < size as isize).then_some(i as usize)
}

fn dims4(s: &[usize], what: &str) -> Result<[usize; 4], String> {
    if s.len() == 4 && s.iter().all(|&d| d > 0) { Ok([s[0], s[1], s[2], s[3]]) } else { Err(format!("{what} needs a 4-D input with no empty axis, got {s:?}")) }
}

fn conv(x: View, w: View, b: Option<View>, stride: [usize; 2], dil: [usize; 2], pad: Padding, act: Act) -> Result<Value, String> {
    let [n, h, wd, cin] = dims4(x.shape, "CONV_2D")?;
    let [cout, kh, kw, wc] = dims4(w.shape, "CONV_2D weights")?;
    if wc != cin {
        return Err(format!("CONV_2D: input has {cin} channels, weights {wc}"));
    }
    let (ho, pt) = window(h, kh, stride[0], dil[0], pad);
    let (wo, pl) = window(wd, kw, stride[1], dil[1], pad);
    let cols = kh * kw * cin;
    let mut out = vec![0.0f32; n * ho * wo * cout];
    let direct = kh == 1 && kw == 1 && stride == [1, 1] && pt == 0 && pl == 0;
    // Rows of output pixels per task: enough tasks for every thread, few enough that the
    // GEMM's packing of the weights stays cheap.
    let rows_per = (ho * wo).div_ceil(2 * rayon::current_num_threads()).clamp(8, 64);
    for img in 0..n {
        let xi = &x.data[img * h * wd * cin..(img + 1) * h * wd * cin];
        let oi = &mut out[img * ho * wo * cout..(img + 1) * ho * wo * cout];
        oi.par_chunks_mut(rows_per * cout).enumerate().for_each(|(chunk, o)| {
            let r0 = chunk * rows_per;
            let rows = o.len() / cout;
            let patch: std::borrow::Cow<[f32]> = if direct {
                std::borrow::Cow::Borrowed(&xi[r0 * cin..(r0 + rows) * cin])
            } else {
                let mut a = vec![0.0f32; rows * cols];
                for r in 0..rows {
                    let (oy, ox) = ((r0 + r) / wo, (r0 + r) % wo);
                    for ky in 0..kh {
                        let Some(iy) = tap(oy, ky, stride[0], dil[0], pt, h) else { continue };
                        for kx in 0..kw {
                            let Some(ix) = tap(ox, kx, stride[1], dil[1], pl, wd) else { continue };
                            let src = (iy * wd + ix) * cin;
                            let dst = r * cols + (ky * kw + kx) * cin;
                            a[dst..dst + cin].copy_from_slice(&xi[src..src + cin]);
                        }
                    }
                }
                std::borrow::Cow::Owned(a)
            };
            if let Some(b) = b {
                for r in 0..rows {
                    o[r * cout..(r + 1) * cout].copy_from_slice(&b.data[..cout]);
                }
            }
            let beta = if b.is_some() { 1.0 } else { 0.0 };
            // SAFETY: the slices hold rows x cols, cout x cols and rows x cout values with the
            // strides given.
            unsafe {
                matrixmultiply::sgemm(rows, cols, cout, 1.0, patch.as_ptr(), cols as isize, 1, w.data.as_ptr(), 1, cols as isize, beta, o.as_mut_ptr(), cout as isize, 1);
            }
            activate(o, act);
        });
    }
    Ok(Value { data: out, shape: vec![n, ho, wo, cout] })
}

/// `acc += x * w` elementwise, with AVX2 and FMA where the CPU has them (checked once at
/// run time), so the build stays portable.
fn axpy(acc: &mut [f32], x: &[f32], w: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        static FMA: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        if *FMA.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            // SAFETY: the features were detected on this CPU.
            unsafe { axpy_fma(acc, x, w) };
            return;
        }
    }
    for ((a, &x), &w) in acc.iter_mut().zip(x).zip(w) {
        *a += x * w;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn axpy_fma(acc: &mut [f32], x: &[f32], w: &[f32]) {
    for ((a, &x), &w) in acc.iter_mut().zip(x).zip(w) {
        *a = x.mul_add(w, *a);
    }
}

fn depthwise(x: View, w: View, b: Option<View>, stride: [usize; 2], dil: [usize; 2], mult: usize, pad: Padding, act: Act) -> Result<Value, String> {
    let [n, h, wd, cin] = dims4(x.shape, "DEPTHWISE_CONV_2D")?;
    let [_, kh, kw, cout] = dims4(w.shape, "DEPTHWISE_CONV_2D weights")?;
    if cout != cin * mult {
        return Err(format!("DEPTHWISE_CONV_2D: {cin} channels x {mult} != {cout}"));
    }
    let (ho, pt) = window(h, kh, stride[0], dil[0], pad);
    let (wo, pl) = window(wd, kw, stride[1], dil[1], pad);
    let mut out = vec![0.0f32; n * ho * wo * cout];
    out.par_chunks_mut(wo * cout).enumerate().for_each(|(row, o)| {
        let (img, oy) = (row / ho, row % ho);
        let xi = &x.data[img * h * wd * cin..];
        for ox in 0..wo {
            let acc = &mut o[ox * cout..(ox + 1) * cout];
            match b {
                Some(b) => acc.copy_from_slice(&b.data[..cout]),
                None => acc.fill(0.0),
            }
            for ky in 0..kh {
                let Some(iy) = tap(oy, ky, stride[0], dil[0], pt, h) else { continue };
                for kx in 0..kw {
                    let Some(ix) = tap(ox, kx, stride[1], dil[1], pl, wd) else { continue };
                    let src = &xi[(iy * wd + ix) * cin..][..cin];
                    let wk = &w.data[(ky * kw + kx) * cout..][..cout];
                    if mult == 1 {
                        axpy(acc, src, wk);
                    } else {
                        for c in 0..cout {
                            acc[c] += src[c / mult] * wk[c];
                        }
                    }
                }
            }
        }
        activate(o, act);
    });
    Ok(Value { data: out, shape: vec![n, ho, wo, cout] })
}

/// Elementwise `f(a, b)` with numpy broadcasting.
fn broadcast(a: View, b: View, f: impl Fn(f32, f32) -> f32 + Sync) -> Result<Value, String> {
    if a.shape == b.shape {
        return Ok(Value { data: a.data.iter().zip(b.data).map(|(&x, &y)| f(x, y)).collect(), shape: a.shape.to_vec() });
    }
    // A per-channel b (PReLU's alpha, a bias): ones everywhere but the last axis.
    let c = *a.shape.last().unwrap_or(&0);
    if c > 0 && b.data.len() == c && b.shape.last() == Some(&c) && b.shape.len() <= a.shape.len() {
        let mut data = Vec::with_capacity(a.data.len());
        for row in a.data.chunks_exact(c) {
            data.extend(row.iter().zip(b.data).map(|(&x, &y)| f(x, y)));
        }
        return Ok(Value { data, shape: a.shape.to_vec() });
    }
    let r = a.shape.len().max(b.shape.len());
    let pad = |s: &[usize]| -> Vec<usize> { std::iter::repeat_n(1, r - s.len()).chain(s.iter().copied()).collect() };
    let (sa, sb) = (pad(a.shape), pad(b.shape));
    let mut shape = vec![0; r];
    for i in 0..r {
        shape[i] = match (sa[i], sb[i]) {
            (x, y) if x == y => x,
            (1, y) => y,
            (x, 1) => x,
            _ => return Err(format!("shapes {:?} and {:?} do not broadcast", a.shape, b.shape)),
        };
    }
    let strides = |s: &[usize]| -> Vec<usize> {
        let mut st = vec![0; r];
        let mut acc = 1;
        for i in (0..r).rev() {
            st[i] = if s[i] == 1 { 0 } else { acc };
            acc *= s[i];
        }
        st
    };
    let (ta, tb) = (strides(&sa), strides(&sb));
    let total: usize = shape.iter().product();
    let mut data = Vec::with_capacity(total);
    let mut idx = vec![0usize; r];
    for _ in 0..total {
        let (mut ia, mut ib) = (0, 0);
        for d in 0..r {
            ia += idx[d] * ta[d];
            ib += idx[d] * tb[d];
        }
        data.push(f(a.data[ia], b.data[ib]));
        for d in (0..r).rev() {
            idx[d] += 1;
            if idx[d] < shape[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    Ok(Value { data, shape })
}

fn max_pool(x: View, stride: [usize; 2], filter: [usize; 2], pad: Padding, act: Act) -> Result<Value, String> {
    let [n, h, w, c] = dims4(x.shape, "MAX_POOL_2D")?;
    let (ho, pt) = window(h, filter[0], stride[0], 1, pad);
    let (wo, pl) = window(w, filter[1], stride[1], 1, pad);
    let mut out = vec![f32::MIN; n * ho * wo * c];
    for img in 0..n {
        for oy in 0..ho {
            for ox in 0..wo {
                let o = &mut out[((img * ho + oy) * wo + ox) * c..][..c];
                for ky in 0..filter[0] {
                    let Some(iy) = tap(oy, ky, stride[0], 1, pt, h) else { continue };
                    for kx in 0..filter[1] {
                        let Some(ix) = tap(ox, kx, stride[1], 1, pl, w) else { continue };
                        let s = &x.data[((img * h + iy) * w + ix) * c..][..c];
                        for k in 0..c {
                            o[k] = o[k].max(s[k]);
                        }
                    }
                }
            }
        }
    }
    activate(&mut out, act);
    Ok(Value { data: out, shape: vec![n, ho, wo, c] })
}

fn resize_bilinear(x: View, oh: usize, ow: usize, align: bool, half: bool) -> Result<Value, String> {
    let [n, h, w, c] = dims4(x.shape, "RESIZE_BILINEAR")?;
    let scale = |i: usize, o: usize| if align && o > 1 { (i - 1) as f32 / (o - 1) as f32 } else { i as f32 / o as f32 };
    let (sy, sx) = (scale(h, oh), scale(w, ow));
    let interp = |v: usize, s: f32, size: usize| -> (usize, usize, f32) {
        let p = if half { (v as f32 + 0.5) * s - 0.5 } else { v as f32 * s };
        let lo = (p.floor() as isize).max(0) as usize;
        let hi = ((p.ceil() as isize).max(0) as usize).min(size - 1);
        (lo.min(size - 1), hi, p - lo as f32)
    };
    let mut out = vec![0.0f32; n * oh * ow * c];
    for img in 0..n {
        for y in 0..oh {
            let (y0, y1, fy) = interp(y, sy, h);
            for xo in 0..ow {
                let (x0, x1, fx) = interp(xo, sx, w);
                let at = |yy: usize, xx: usize, k: usize| x.data[((img * h + yy) * w + xx) * c + k];
                for k in 0..c {
                    let top = at(y0, x0, k) * (1.0 - fx) + at(y0, x1, k) * fx;
                    let bot = at(y1, x0, k) * (1.0 - fx) + at(y1, x1, k) * fx;
                    out[((img * oh + y) * ow + xo) * c + k] = top * (1.0 - fy) + bot * fy;
                }
            }
        }
    }
    Ok(Value { data: out, shape: vec![n, oh, ow, c] })
}

fn pad(x: View, p: &[i32]) -> Result<Value, String> {
    let r = x.shape.len();
    if r == 0 || p.len() != 2 * r || p.iter().any(|&v| v < 0) {
        return Err(format!("PAD: paddings {p:?} do not fit shape {:?}", x.shape));
    }
    let shape: Vec<usize> = (0..r).map(|d| x.shape[d] + p[2 * d] as usize + p[2 * d + 1] as usize).collect();
    let total: usize = shape.iter().product();
    let mut out = vec![0.0f32; total];
    let inner = *x.shape.last().unwrap_or(&1);
    let outer: usize = x.shape[..r.saturating_sub(1)].iter().product();
    let mut idx = vec![0usize; r.saturating_sub(1)];
    for o in 0..outer {
        let mut dst = 0;
        for d in 0..r - 1 {
            dst = dst * shape[d] + idx[d] + p[2 * d] as usize;
        }
        dst = dst * shape[r - 1] + p[2 * (r - 1)] as usize;
        out[dst..dst + inner].copy_from_slice(&x.data[o * inner..(o + 1) * inner]);
        for d in (0..r - 1).rev() {
            idx[d] += 1;
            if idx[d] < x.shape[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    Ok(Value { data: out, shape })
}

fn mean(x: View, axes: &[i32], keep: bool) -> Result<Value, String> {
    let r = x.shape.len() as i32;
    let mut reduce = vec![false; x.shape.len()];
    for &a in axes {
        let a = if a < 0 { a + r } else { a };
        if a < 0 || a >= r {
            return Err(format!("MEAN: axis {a} out of range for shape {:?}", x.shape));
        }
        reduce[a as usize] = true;
    }
    let out_shape_full: Vec<usize> = x.shape.iter().zip(&reduce).map(|(&s, &red)| if red { 1 } else { s }).collect();
    let total: usize = out_shape_full.iter().product();
    let mut sums = vec![0.0f64; total];
    let count: usize = x.shape.iter().zip(&reduce).filter(|(_, r)| **r).map(|(s, _)| *s).product();
    let mut idx = vec![0usize; x.shape.len()];
    for &v in x.data {
        let mut o = 0;
        for d in 0..x.shape.len() {
            o = o * out_shape_full[d] + if reduce[d] { 0 } else { idx[d] };
        }
        sums[o] += v as f64;
        for d in (0..x.shape.len()).rev() {
            idx[d] += 1;
            if idx[d] < x.shape[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    let shape = if keep { out_shape_full } else { x.shape.iter().zip(&reduce).filter(|(_, r)| !**r).map(|(s, _)| *s).collect() };
    Ok(Value { data: sums.iter().map(|&s| (s / count.max(1) as f64) as f32).collect(), shape })
}

fn concat(xs: &[View], axis: i32, act: Act) -> Result<Value, String> {
    let first = xs.first().ok_or("CONCATENATION without inputs")?;
    let r = first.shape.len() as i32;
    let axis = if axis < 0 { axis + r } else { axis };
    if axis < 0 || axis >= r {
        return Err(format!("CONCATENATION: axis {axis} out of range"));
    }
    let a = axis as usize;
    for x in xs {
        if x.shape.len() != first.shape.len() || x.shape.iter().zip(first.shape).enumerate().any(|(d, (p, q))| d != a && p != q) {
            return Err(format!("CONCATENATION: shapes {:?} and {:?} differ off axis {a}", first.shape, x.shape));
        }
    }
    let outer: usize = first.shape[..a].iter().product();
    let inner: usize = first.shape[a + 1..].iter().product();
    let mut shape = first.shape.to_vec();
    shape[a] = xs.iter().map(|x| x.shape[a]).sum();
    let mut data = Vec::with_capacity(shape.iter().product());
    for o in 0..outer {
        for x in xs {
            let n = x.shape[a] * inner;
            data.extend_from_slice(&x.data[o * n..(o + 1) * n]);
        }
    }
    activate(&mut data, act);
    Ok(Value { data, shape })
}

fn fully_connected(x: View, w: View, b: Option<View>, act: Act, keep: bool) -> Result<Value, String> {
    if w.shape.len() != 2 {
        return Err(format!("FULLY_CONNECTED weights must be 2-D, got {:?}", w.shape));
    }
    let (out_n, in_n) = (w.shape[0], w.shape[1]);
    if in_n == 0 || !x.data.len().is_multiple_of(in_n) {
        return Err(format!("FULLY_CONNECTED: input {:?} does not fit weights {:?}", x.shape, w.shape));
    }
    let batch = x.data.len() / in_n;
    let mut out = vec![0.0f32; batch * out_n];
    for bi in 0..batch {
        let xi = &x.data[bi * in_n..(bi + 1) * in_n];
        for o in 0..out_n {
            let wr = &w.data[o * in_n..(o + 1) * in_n];
            let mut acc = b.map(|b| b.data[o]).unwrap_or(0.0);
            acc += xi.iter().zip(wr).map(|(p, q)| p * q).sum::<f32>();
            out[bi * out_n + o] = acc;
        }
    }
    activate(&mut out, act);
    let shape = if keep {
        let mut s = x.shape.to_vec();
        if let Some(l) = s.last_mut() {
            *l = out_n;
        }
        s
    } else {
        vec![batch, out_n]
    };
    Ok(Value { data: out, shape })
}

/// Runs `g` on its inputs; returns every graph output in order.
pub fn run(g: &Graph, inputs: &[Value]) -> Result<Vec<Value>, String> {
    run_inner(g, inputs, None)
}

/// [`run`], also returning the seconds spent in each operator kind.
pub fn run_profiled(g: &Graph, inputs: &[Value]) -> Result<(Vec<Value>, std::collections::BTreeMap<String, f64>), String> {
    let mut prof = std::collections::BTreeMap::new();
    let out = run_inner(g, inputs, Some(&mut prof))?;
    Ok((out, prof))
}

fn run_inner(g: &Graph, inputs: &[Value], mut prof: Option<&mut std::collections::BTreeMap<String, f64>>) -> Result<Vec<Value>, String> {
    if inputs.len() != g.inputs.len() {
        return Err(format!("the model takes {} inputs, got {}", g.inputs.len(), inputs.len()));
    }
    let mut vals: Vec<Option<Value>> = vec![None; g.tensors.len()];
    for (&i, v) in g.inputs.iter().zip(inputs) {
        let want: usize = g.tensors[i].shape.iter().product();
        if v.data.len() != want {
            return Err(format!("input {:?} needs shape {:?}, got {:?}", g.tensors[i].name, g.tensors[i].shape, v.shape));
        }
        vals[i] = Some(v.clone());
    }
    for node in &g.nodes {
        let t0 = std::time::Instant::now();
        // A computed tensor, else the graph's constant (borrowed, never copied).
        let slot = |i: usize| -> Option<View> { vals[i].as_ref().map(View::of).or_else(|| g.tensors[i].data.as_deref().map(|d| View { data: d, shape: &g.tensors[i].shape })) };
        let get = |k: usize| -> Result<View, String> {
            let i = *node.inputs.get(k).ok_or("an operator lacks an input")?;
            if i < 0 {
                return Err("a required input is absent".into());
            }
            slot(i as usize).ok_or_else(|| format!("tensor {:?} is used before it is computed", g.tensors[i as usize].name))
        };
        let opt = |k: usize| -> Option<View> { node.inputs.get(k).filter(|&&i| i >= 0).and_then(|&i| slot(i as usize)) };
        let ints = |k: usize| -> Result<Vec<i32>, String> {
            let i = *node.inputs.get(k).ok_or("an operator lacks an input")?;
            g.tensors.get(i as usize).and_then(|t| t.ints.clone()).ok_or_else(|| "a shape-like input is not a constant int32 tensor".to_string())
        };
        let out = match &node.op {
            Op::Add { act } => {
                let mut v = broadcast(get(0)?, get(1)?, |a, b| a + b)?;
                activate(&mut v.data, *act);
                v
            }
            Op::Prelu => broadcast(get(0)?, get(1)?, |x, a| if x >= 0.0 { x } else { a * x })?,
            Op::Concat { axis, act } => {
                let xs: Vec<View> = (0..node.inputs.len()).map(get).collect::<Result<_, _>>()?;
                concat(&xs, *axis, *act)?
            }
            Op::Conv { pad, stride, dilation, act } => conv(get(0)?, get(1)?, opt(2), *stride, *dilation, *pad, *act)?,
            Op::Depthwise { pad, stride, dilation, multiplier, act } => depthwise(get(0)?, get(1)?, opt(2), *stride, *dilation, *multiplier, *pad, *act)?,
            Op::Dequantize => get(0)?.to_value(),
            Op::FullyConnected { act, keep_dims } => fully_connected(get(0)?, get(1)?, opt(2), *act, *keep_dims)?,
            Op::Logistic => {
                let x = get(0)?;
                Value { data: x.data.iter().map(|&v| 1.0 / (1.0 + (-v).exp())).collect(), shape: x.shape.to_vec() }
            }
            Op::MaxPool { pad, stride, filter, act } => max_pool(get(0)?, *stride, *filter, *pad, *act)?,
            Op::Reshape => {
                let x = get(0)?;
                let shape = g.tensors[node.outputs[0]].shape.to_vec();
                if shape.iter().product::<usize>() != x.data.len() {
                    return Err(format!("RESHAPE of {:?} to {shape:?}", x.shape));
                }
                Value { data: x.data.to_vec(), shape }
            }
            Op::ResizeBilinear { align_corners, half_pixel } => {
                let size = ints(1)?;
                if size.len() != 2 || size.iter().any(|&s| s < 1) {
                    return Err(format!("RESIZE_BILINEAR: bad size {size:?}"));
                }
                resize_bilinear(get(0)?, size[0] as usize, size[1] as usize, *align_corners, *half_pixel)?
            }
            Op::Pad => pad(get(0)?, &ints(1)?)?,
            Op::Mean { keep_dims } => mean(get(0)?, &ints(1)?, *keep_dims)?,
        };
        let want: usize = g.tensors[node.outputs[0]].shape.iter().product();
        if out.data.len() != want {
            return Err(format!("tensor {:?}: computed shape {:?}, the model says {:?}", g.tensors[node.outputs[0]].name, out.shape, g.tensors[node.outputs[0]].shape));
        }
        vals[node.outputs[0]] = Some(out);
        if let Some(p) = prof.as_deref_mut() {
            let name = format!("{:?}", node.op);
            let key = name.split([' ', '{']).next().unwrap_or_default().to_string();
            *p.entry(key).or_default() += t0.elapsed().as_secs_f64();
        }
    }
    g.outputs
        .iter()
        .map(|&i| {
            vals[i]
                .clone()
                .or_else(|| g.tensors[i].data.clone().map(|d| Value { data: d, shape: g.tensors[i].shape.clone() }))
                .ok_or_else(|| format!("output {:?} was never computed", g.tensors[i].name))
        })
        .collect()
}
