//! Runs a [`Graph`] on f32 NHWC tensors. A [`Model`] plans the graph once: convolutions
//! become a GEMM on weights packed at load (an im2col first where the kernel is larger than
//! 1x1), with the bias, the activation and a following PReLU applied before the store;
//! depthwise convolutions are vectorised across channels ([`crate::kernels`]); additions
//! write into a buffer whose tensor is not read again; and buffers are reused from a
//! per-thread pool. Convolutions and additions are split over output rows on rayon's
//! threads. Each operator's arithmetic follows TFLite's reference kernels (SAME padding,
//! half-pixel bilinear resizing, PReLU's broadcast alpha).

use crate::kernels::{DwShape, Epilogue, MR, Packed, Rows, depthwise_row, gemm_panels_into, gemm_rows, level};
use crate::tflite::{Act, Graph, Halves, Node, Op, Padding, TensorInfo, widen_f16};
use rayon::prelude::*;
use std::borrow::Cow;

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

/// The epilogue of a fused activation, if it is a clamp (tanh is applied after).
fn clamp_of(a: Act) -> Epilogue {
    match a {
        Act::Relu => Epilogue::clamp(0.0, f32::INFINITY),
        Act::ReluN1To1 => Epilogue::clamp(-1.0, 1.0),
        Act::Relu6 => Epilogue::clamp(0.0, 6.0),
        Act::None | Act::Tanh => Epilogue::identity(),
    }
}

/// `f`, run on one of rayon's workers: here when this thread is one, else handed to the
/// pool (the caller waits).
pub(crate) fn on_pool<R: Send, F: FnOnce() -> R + Send>(f: F) -> R {
    if rayon::current_thread_index().is_some() { f() } else { rayon::scope(|_| f()) }
}

/// Pieces an operator is cut into for each thread of the pool (where it is large enough).
///
/// An operator ends when its last piece does, and a thread that the host (or another
/// program) slows down or stops keeps the piece it is on; the free threads take the rest
/// (see [`split_rows`]). With two pieces a thread, such a thread held a quarter of a
/// 2-thread operator; with eight, a sixteenth. Against two, the models' 2-thread runs took
/// 0.89-0.98x (palm) and 0.84-0.93x (landmarks) of the time in the host's slow stretches,
/// and the same within the noise in fast ones (`prof`, the ways in turn in one process).
const PIECES_PER_THREAD: usize = 8;

/// How many pieces to cut `total` units of work into on this pool:
/// [`PIECES_PER_THREAD`] for each thread, each at least `min` units.
fn pieces(total: usize, min: usize) -> usize {
    let t = rayon::current_num_threads();
    if t <= 1 { 1 } else { (PIECES_PER_THREAD * t).min(total.div_ceil(min.max(1))).max(1) }
}

/// Runs `f` on each `chunk`-sized piece of `out` (with the piece's index): on this thread
/// when there is one piece, else across rayon's threads, each piece a job of its own that
/// a free thread can take. Left to itself, rayon runs neighbouring pieces as one job: of 16,
/// the thread that starts the operator ran its first four in one, and a slowed thread held
/// all four.
fn split_rows<F: Fn(usize, &mut [f32]) + Sync + Send>(out: &mut [f32], chunk: usize, f: F) {
    if out.len() <= chunk {
        f(0, out);
    } else {
        out.par_chunks_mut(chunk).enumerate().with_max_len(1).for_each(|(i, o)| f(i, o));
    }
}

/// Runs `f(r, row)` on every row `r` of `out` (rows of `row_len` values), whole rows to a
/// piece: [`split_rows`] on the pieces that [`pieces`] cuts `work` units into, `min` at
/// least each.
fn split_out_rows<F: Fn(usize, &mut [f32]) + Sync + Send>(out: &mut [f32], row_len: usize, work: usize, min: usize, f: F) {
    let per = (out.len() / row_len.max(1)).div_ceil(pieces(work, min));
    split_rows(out, per * row_len, |piece, part| {
        for (r, row) in part.chunks_mut(row_len).enumerate() {
            f(piece * per + r, row);
        }
    });
}

/// A convolution's weights packed for the GEMM, with its geometry's constants.
#[derive(Clone, Debug)]
struct ConvPrep {
    packed: Packed,
    kh: usize,
    kw: usize,
    cin: usize,
}

impl ConvPrep {
    /// Packs weights of `shape`, f32 (`wide`) or else fp16 (`half`, widened a row at a time
    /// as it is packed); `None` when there are neither. Panels packed earlier (`cached`) are
    /// taken instead where they are of this matrix, for this CPU, and their first and last
    /// panels hold what packing puts there (sampled, see [`Packed::panel_holds`]); the flag
    /// says whether they were.
    fn new(shape: &[usize], wide: Option<&[f32]>, half: Option<&[half::f16]>, b: Option<View>, cached: Option<Packed>) -> Result<Option<(ConvPrep, bool)>, String> {
        let [cout, kh, kw, cin] = dims4(shape, "CONV_2D weights")?;
        if let Some(b) = b
            && b.data.len() < cout
        {
            return Err(format!("CONV_2D: {} biases for {cout} outputs", b.data.len()));
        }
        let k = kh * kw * cin;
        let bias = b.map(|b| b.data);
        #[derive(Clone, Copy)]
        enum Src<'a> {
            F32(&'a [f32]),
            F16(&'a [half::f16]),
        }
        let w = match (wide, half) {
            (Some(d), _) => Src::F32(d),
            (None, Some(h)) => Src::F16(h),
            (None, None) => return Ok(None),
        };
        let row = |o: usize, row: &mut [f32]| match w {
            Src::F32(d) => row.copy_from_slice(&d[o * k..(o + 1) * k]),
            Src::F16(h) => half::slice::HalfFloatSliceExt::convert_to_f32_slice(&h[o * k..(o + 1) * k], row),
        };
        let weight = |o: usize, i: usize| match w {
            Src::F32(d) => d[o * k + i],
            Src::F16(h) => h[o * k + i].to_f32(),
        };
        let fits = |c: &Packed| c.n == cout && c.k == k && c.level == level() && c.panel_holds(0, weight, bias) && c.panel_holds(c.panels().saturating_sub(1), weight, bias);
        let (packed, reused) = match cached.filter(fits) {
            Some(c) => (c, true),
            None => (Packed::from_rows(cout, k, row, bias, level()), false),
        };
        Ok(Some((ConvPrep { packed, kh, kw, cin }, reused)))
    }
}

/// An output that threads fill in disjoint columns (see [`gemm_panels_into`]).
struct Columns(*mut f32);

// SAFETY: only handed to the threads of one `for_each`, each writing its own columns.
unsafe impl Sync for Columns {}

/// A convolution as a GEMM read straight from the input: for a kernel larger than 1x1
/// (or strided, or padded), from a zero-padded copy of it, each output pixel's patch being
/// one run per kernel row. `residual`, when given, is the output's buffer already holding
/// what is added to every sum (the epilogue accumulates).
fn conv(x: View, p: &ConvPrep, stride: [usize; 2], dil: [usize; 2], pad: Padding, epi: &Epilogue, residual: Option<Vec<f32>>) -> Result<Value, String> {
    let [n, h, wd, cin] = dims4(x.shape, "CONV_2D")?;
    if p.cin != cin {
        return Err(format!("CONV_2D: input has {cin} channels, weights {}", p.cin));
    }
    let (kh, kw, cout) = (p.kh, p.kw, p.packed.n);
    let (ho, pt) = window(h, kh, stride[0], dil[0], pad);
    let (wo, pl) = window(wd, kw, stride[1], dil[1], pad);
    let len = n * ho * wo * cout;
    let mut out = match residual {
        Some(r) if r.len() == len => r,
        Some(r) => return Err(format!("CONV_2D: a residual of {} values for an output of {len}", r.len())),
        None => scratch(len),
    };
    let direct = kh == 1 && kw == 1 && stride == [1, 1] && pt == 0 && pl == 0;
    // The padded input: every tap of every output inside it.
    let (hp, wp) = if direct { (h, wd) } else { ((ho - 1) * stride[0] + (kh - 1) * dil[0] + 1, (wo - 1) * stride[1] + (kw - 1) * dil[1] + 1) };
    let (offsets, run): (Vec<usize>, usize) =
        if dil[1] == 1 { ((0..kh).map(|ky| ky * dil[0] * wp * cin).collect(), kw * cin) } else { ((0..kh * kw).map(|t| ((t / kw) * dil[0] * wp + (t % kw) * dil[1]) * cin).collect(), cin) };
    let rows_total = ho * wo;
    let per = rows_total.div_ceil(pieces(rows_total, 2 * MR)).next_multiple_of(MR);
    // Where each output pixel's patch starts: for a 1x1 kernel, the pixel itself; else
    // found once for all panels (a division each, which the kernel's loop over panels
    // would otherwise repeat for every row of every panel).
    let starts: Option<Vec<usize>> = (!direct).then(|| (0..rows_total).map(|r| (r / wo * stride[0] * wp + r % wo * stride[1]) * cin).collect());
    let start_of = |r: usize| match &starts {
        Some(s) => s[r],
        None => r * cin,
    };
    for img in 0..n {
        let xi = &x.data[img * h * wd * cin..(img + 1) * h * wd * cin];
        let padded = (!direct).then(|| {
            // Rows in pieces across the threads: the first convolution's copy (224 x 224
            // pixels) took a quarter of its time on one thread.
            let mut b = scratch(hp * wp * cin);
            let (x0, x1) = (pl.min(wp), (pl + wd).min(wp));
            split_out_rows(&mut b, wp * cin, hp * wp * cin, 32768, |y, row| {
                let iy = y as isize - pt as isize;
                if iy >= 0 && (iy as usize) < h && x0 < x1 {
                    let src = iy as usize * wd * cin;
                    row[..x0 * cin].fill(0.0);
                    row[x0 * cin..x1 * cin].copy_from_slice(&xi[src..src + (x1 - x0) * cin]);
                    row[x1 * cin..].fill(0.0);
                } else {
                    row.fill(0.0);
                }
            });
            b
        });
        let src: &[f32] = padded.as_deref().unwrap_or(xi);
        let oi = &mut out[img * rows_total * cout..(img + 1) * rows_total * cout];
        let panels = p.packed.panels();
        if rows_total < cout && panels > 1 && rayon::current_num_threads() > 1 {
            // Few pixels and many channels: each thread takes whole panels, so that each
            // panel of weights is read once, and writes its channels of every pixel
            // straight into the output (no strip to copy back on one thread). Each group
            // is a job of its own, as `split_rows`'s pieces are, and for the same reason.
            let groups = pieces(panels, 1);
            let per_group = panels.div_ceil(groups);
            let nr = p.packed.panel_width();
            let at = Columns(oi.as_mut_ptr());
            (0..groups).into_par_iter().with_max_len(1).for_each(|g| {
                let ps = (g * per_group).min(panels)..((g + 1) * per_group).min(panels);
                let at = &at;
                // SAFETY: `oi` holds `rows_total` rows of `cout`, and the groups' panels, so
                // their channels, are disjoint: each value is this group's alone while the
                // `oi` borrow is held by `at` until every group ends.
                unsafe { gemm_panels_into(rows_total, src, &Rows { start: start_of, offsets: &offsets, run }, &p.packed, ps.clone(), epi, at.0.add(ps.start * nr), cout) };
            });
            if let Some(b) = padded {
                give_back(b);
            }
            continue;
        }
        split_rows(oi, per * cout, |piece, o| {
            let (r0, rows) = (piece * per, o.len() / cout);
            gemm_rows(rows, src, &Rows { start: |r| start_of(r0 + r), offsets: &offsets, run }, &p.packed, epi, o, cout);
        });
        if let Some(b) = padded {
            give_back(b);
        }
    }
    Ok(Value { data: out, shape: vec![n, ho, wo, cout] })
}

fn depthwise(x: View, w: View, b: Option<View>, stride: [usize; 2], dil: [usize; 2], mult: usize, pad: Padding, epi: &Epilogue) -> Result<Value, String> {
    let [n, h, wd, cin] = dims4(x.shape, "DEPTHWISE_CONV_2D")?;
    let [_, kh, kw, cout] = dims4(w.shape, "DEPTHWISE_CONV_2D weights")?;
    if cout != cin * mult {
        return Err(format!("DEPTHWISE_CONV_2D: {cin} channels x {mult} != {cout}"));
    }
    if b.is_some_and(|b| b.data.len() < cout) {
        return Err(format!("DEPTHWISE_CONV_2D: too few biases for {cout} channels"));
    }
    let (ho, pt) = window(h, kh, stride[0], dil[0], pad);
    let (wo, pl) = window(wd, kw, stride[1], dil[1], pad);
    let zeros;
    let bias = match b {
        Some(b) => b.data,
        None => {
            zeros = vec![0.0f32; cout];
            &zeros
        }
    };
    let mut out = scratch(n * ho * wo * cout);
    let shape = DwShape { h, w: wd, ch: cin, kh, kw, stride, dil, pad: [pt, pl], wo };
    for img in 0..n {
        let xi = &x.data[img * h * wd * cin..(img + 1) * h * wd * cin];
        let oi = &mut out[img * ho * wo * cout..(img + 1) * ho * wo * cout];
        split_out_rows(oi, wo * cout, ho * wo * cout * kh * kw, 16384, |oy, row| {
            if mult == 1 {
                depthwise_row(&shape, xi, w.data, bias, epi, oy, row, level());
                return;
            }
            for ox in 0..wo {
                let acc = &mut row[ox * cout..(ox + 1) * cout];
                acc.copy_from_slice(&bias[..cout]);
                for ky in 0..kh {
                    let Some(iy) = tap(oy, ky, stride[0], dil[0], pt, h) else { continue };
                    for kx in 0..kw {
                        let Some(ix) = tap(ox, kx, stride[1], dil[1], pl, wd) else { continue };
                        let src = &xi[(iy * wd + ix) * cin..][..cin];
                        let wk = &w.data[(ky * kw + kx) * cout..][..cout];
                        for c in 0..cout {
                            acc[c] += src[c / mult] * wk[c];
                        }
                    }
                }
                for (c, v) in acc.iter_mut().enumerate() {
                    *v = epi.apply(*v, c);
                }
            }
        });
    }
    Ok(Value { data: out, shape: vec![n, ho, wo, cout] })
}

/// The epilogue on whole pixels (`row` holds pixels of `c` channels), in loops the
/// compiler vectorises.
fn epi_pixels(e: &Epilogue, row: &mut [f32], c: usize) {
    let (lo, hi) = (e.lo, e.hi);
    match &e.alpha {
        Some(a) => row.chunks_exact_mut(c).for_each(|px| {
            for (v, &s) in px.iter_mut().zip(a) {
                let x = v.max(lo).min(hi);
                *v = x.max(0.0) + s * x.min(0.0);
            }
        }),
        None if lo == f32::NEG_INFINITY && hi == f32::INFINITY => {}
        None => row.iter_mut().for_each(|v| *v = v.max(lo).min(hi)),
    }
}

/// `a + b` into `out` (same shapes, pixels of `c` channels), then the epilogue, in pieces
/// across threads.
fn add_same(a: &[f32], b: &[f32], c: usize, epi: &Epilogue, out: &mut [f32]) {
    let per = (a.len().div_ceil(pieces(a.len(), 32768))).next_multiple_of(c.max(1));
    split_rows(out, per, |piece, o| {
        let off = piece * per;
        for ((v, &x), &y) in o.iter_mut().zip(&a[off..]).zip(&b[off..]) {
            *v = x + y;
        }
        epi_pixels(epi, o, c);
    });
}

/// `x += b` elementwise in place, then the epilogue.
fn add_into(x: &mut [f32], b: &[f32], c: usize, epi: &Epilogue) {
    let per = (x.len().div_ceil(pieces(x.len(), 32768))).next_multiple_of(c.max(1));
    split_rows(x, per, |piece, o| {
        for (v, &y) in o.iter_mut().zip(&b[piece * per..]) {
            *v += y;
        }
        epi_pixels(epi, o, c);
    });
}

thread_local! {
    /// Buffers freed by earlier operators and runs on this thread, for reuse.
    static POOL: std::cell::RefCell<Vec<Vec<f32>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The most values a thread keeps in freed buffers (64 MB): enough for every tensor size
/// of the palm and landmark models at once, so that running both in turn allocates nothing.
const POOL_MAX: usize = 16 << 20;

/// A buffer of `len` values whose contents are unspecified (every user writes all of it):
/// a freed one of exactly that length, else the smallest freed one whose allocation holds
/// it, else a new one. Reusing a larger allocation matters: a new one costs a page fault
/// for every 4 KiB it is first written to (about 1 ms a megabyte here), and a model's
/// tensors come in many sizes while few are alive at once (the landmark model's first run
/// took 16 MB of new buffers by exact size, and takes 7 this way).
pub(crate) fn scratch(len: usize) -> Vec<f32> {
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        let fit = p.iter().rposition(|v| v.len() == len).or_else(|| p.iter().enumerate().filter(|(_, v)| v.capacity() >= len).min_by_key(|(_, v)| v.capacity()).map(|(i, _)| i));
        match fit {
            Some(i) => {
                let mut v = p.remove(i);
                v.resize(len, 0.0);
                v
            }
            None => vec![0.0; len],
        }
    })
}

/// A tensor's fp16 constant widened into its f32 data.
fn widen_in_place(t: &mut TensorInfo) {
    if let Some(h) = t.half.take() {
        t.data = Some(widen_f16(h.as_slice()));
    }
}

/// Returns a buffer for reuse; the oldest go first when the pool is full.
pub(crate) fn give_back(v: Vec<f32>) {
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        let mut held: usize = p.iter().map(Vec::capacity).sum::<usize>() + v.capacity();
        while held > POOL_MAX && !p.is_empty() {
            held -= p.remove(0).capacity();
        }
        if v.capacity() <= POOL_MAX {
            p.push(v);
        }
    });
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
    if ho == 0 || wo == 0 {
        return Ok(Value { data: vec![], shape: vec![n, ho, wo, c] });
    }
    let mut out = scratch(n * ho * wo * c);
    // Whole output rows on each thread (the rows of every image in the batch).
    split_out_rows(&mut out, wo * c, n * ho * wo * c * filter[0] * filter[1], 16384, |r, row| {
        let (img, oy) = (r / ho, r % ho);
        for (ox, o) in row.chunks_exact_mut(c).enumerate() {
            o.fill(f32::MIN);
            for ky in 0..filter[0] {
                let Some(iy) = tap(oy, ky, stride[0], 1, pt, h) else { continue };
                for kx in 0..filter[1] {
                    let Some(ix) = tap(ox, kx, stride[1], 1, pl, w) else { continue };
                    let s = &x.data[((img * h + iy) * w + ix) * c..][..c];
                    for (v, &y) in o.iter_mut().zip(s) {
                        *v = v.max(y);
                    }
                }
            }
        }
        activate(row, act);
    });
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
    let mut out = scratch(n * oh * ow * c);
    split_out_rows(&mut out, ow * c, n * oh * ow * c, 16384, |r, row| {
        let (img, y) = (r / oh, r % oh);
        let (y0, y1, fy) = interp(y, sy, h);
        for (xo, o) in row.chunks_exact_mut(c).enumerate() {
            let (x0, x1, fx) = interp(xo, sx, w);
            let at = |yy: usize, xx: usize| &x.data[((img * h + yy) * w + xx) * c..][..c];
            let (a, b, d, e) = (at(y0, x0), at(y0, x1), at(y1, x0), at(y1, x1));
            for k in 0..c {
                let top = a[k] * (1.0 - fx) + b[k] * fx;
                let bot = d[k] * (1.0 - fx) + e[k] * fx;
                o[k] = top * (1.0 - fy) + bot * fy;
            }
        }
    });
    Ok(Value { data: out, shape: vec![n, oh, ow, c] })
}

fn pad(x: View, p: &[i32]) -> Result<Value, String> {
    let r = x.shape.len();
    if r == 0 || p.len() != 2 * r || p.iter().any(|&v| v < 0) {
        return Err(format!("PAD: paddings {p:?} do not fit shape {:?}", x.shape));
    }
    let shape: Vec<usize> = (0..r).map(|d| x.shape[d] + p[2 * d] as usize + p[2 * d + 1] as usize).collect();
    let total: usize = shape.iter().product();
    if r == 4 && p[0] == 0 && p[1] == 0 && total > 0 {
        // NHWC (the palm model pads channels on its skip branches): whole output rows on
        // each thread, every value written.
        let [h, w, c] = [x.shape[1], x.shape[2], x.shape[3]];
        let [ho, wo, co] = [shape[1], shape[2], shape[3]];
        let (top, left, front) = (p[2] as usize, p[4] as usize, p[6] as usize);
        let mut out = scratch(total);
        split_out_rows(&mut out, wo * co, total, 32768, |r, row| {
            let (img, y) = (r / ho, r % ho);
            if y < top || y - top >= h {
                row.fill(0.0);
                return;
            }
            let src = &x.data[(img * h + y - top) * w * c..][..w * c];
            for (xo, o) in row.chunks_exact_mut(co).enumerate() {
                if xo < left || xo - left >= w {
                    o.fill(0.0);
                } else {
                    o[..front].fill(0.0);
                    o[front..front + c].copy_from_slice(&src[(xo - left) * c..][..c]);
                    o[front + c..].fill(0.0);
                }
            }
        });
        return Ok(Value { data: out, shape });
    }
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
    // The spatial mean of NHWC (global average pooling): one pass, channels innermost.
    let mut sorted: Vec<i32> = axes.iter().map(|&a| if a < 0 { a + r } else { a }).collect();
    sorted.sort_unstable();
    if r == 4 && sorted == [1, 2] && x.shape.iter().all(|&d| d > 0) {
        let [n, h, w, c] = [x.shape[0], x.shape[1], x.shape[2], x.shape[3]];
        let mut data = Vec::with_capacity(n * c);
        for img in x.data.chunks_exact(h * w * c) {
            let mut sums = vec![0.0f64; c];
            for px in img.chunks_exact(c) {
                for (s, &v) in sums.iter_mut().zip(px) {
                    *s += v as f64;
                }
            }
            data.extend(sums.iter().map(|&s| (s / (h * w) as f64) as f32));
        }
        let shape = if keep { vec![n, 1, 1, c] } else { vec![n, c] };
        return Ok(Value { data, shape });
    }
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
    // Every value is written: the pieces fill the output in order.
    let mut data = scratch(shape.iter().product());
    let mut at = 0;
    for o in 0..outer {
        for x in xs {
            let n = x.shape[a] * inner;
            data[at..at + n].copy_from_slice(&x.data[o * n..(o + 1) * n]);
            at += n;
        }
    }
    activate(&mut data, act);
    Ok(Value { data, shape })
}

/// `x . w[o]` for the rows `o` of `w` (`n` values each) in `outs`, each summed in order
/// from the first term as one running f32 sum would (so the results are those of that sum,
/// bit for bit), eight rows at a time: eight independent chains of additions rather than
/// one, each waiting on the one before.
fn dots(x: &[f32], w: &[f32], n: usize, outs: &mut [f32]) {
    let outs_len = outs.len();
    let mut blocks = outs.chunks_exact_mut(8);
    for (b, out) in (&mut blocks).enumerate() {
        let rows: [&[f32]; 8] = std::array::from_fn(|j| &w[(8 * b + j) * n..(8 * b + j + 1) * n]);
        let mut acc = [0.0f32; 8];
        for (i, &v) in x.iter().enumerate() {
            for j in 0..8 {
                acc[j] += v * rows[j][i];
            }
        }
        out.copy_from_slice(&acc);
    }
    let rest = blocks.into_remainder();
    let done = outs_len - rest.len();
    for (j, out) in rest.iter_mut().enumerate() {
        *out = x.iter().zip(&w[(done + j) * n..(done + j + 1) * n]).map(|(p, q)| p * q).sum::<f32>();
    }
}

fn fully_connected(x: View, w: View, b: Option<View>, act: Act, keep: bool) -> Result<Value, String> {
    if w.shape.len() != 2 {
        return Err(format!("FULLY_CONNECTED weights must be 2-D, got {:?}", w.shape));
    }
    let (out_n, in_n) = (w.shape[0], w.shape[1]);
    if in_n == 0 || !x.data.len().is_multiple_of(in_n) {
        return Err(format!("FULLY_CONNECTED: input {:?} does not fit weights {:?}", x.shape, w.shape));
    }
    if out_n == 0 || w.data.len() < out_n * in_n || b.is_some_and(|b| b.data.len() < out_n) {
        return Err(format!("FULLY_CONNECTED: too few weights or biases for {out_n} outputs of {in_n} inputs"));
    }
    let batch = x.data.len() / in_n;
    let mut out = vec![0.0f32; batch * out_n];
    for (xi, o) in x.data.chunks_exact(in_n).zip(out.chunks_exact_mut(out_n)) {
        dots(xi, w.data, in_n, o);
        if let Some(b) = b {
            for (v, &bias) in o.iter_mut().zip(b.data) {
                *v += bias;
            }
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

/// What a planned step runs.
#[derive(Clone, Debug)]
enum Kind {
    /// A convolution on weights packed at load.
    Conv(ConvPrep),
    /// The node's operator, as it is.
    Node,
}

/// One step of a [`Model`]: a node, the tensor it writes (a fused PReLU's output), and the
/// epilogue it applies before its store.
#[derive(Clone, Debug)]
struct Step {
    node: usize,
    out: usize,
    epi: Epilogue,
    tanh: bool,
    kind: Kind,
    /// A convolution's residual: the tensor an addition after it adds to its output.
    residual: Option<usize>,
    /// Every tensor the step reads.
    reads: Vec<usize>,
}

/// A graph made ready to run, once, at load: convolution weights packed for the GEMM, an
/// addition that only follows a convolution (a residual connection) folded into the
/// convolution's store, as is a PReLU that only follows a convolution or an addition,
/// and each tensor's last reader known, so that its buffer goes back to a per-thread pool
/// and a later tensor (or run) reuses it instead of allocating.
#[derive(Clone, Debug)]
pub struct Model {
    graph: Graph,
    steps: Vec<Step>,
    /// Per tensor, the last step that reads it (`usize::MAX` for the graph's outputs).
    last_use: Vec<usize>,
}

impl Model {
    /// Plans `graph`.
    pub fn new(graph: Graph) -> crate::Result<Model> {
        Model::with_packs(graph, vec![]).map(|(m, _)| m)
    }

    /// Plans `graph` with its convolutions' panels taken from `cached` (the `i`-th for the
    /// `i`-th packed convolution, as [`Model::packs`] lists them) wherever they are that
    /// matrix's, packed for this CPU, and their first and last panels hold what packing
    /// would put there (sampled: [`Packed::panel_holds`]); the others are packed. Also
    /// returns how many were taken.
    pub fn with_packs(graph: Graph, cached: Vec<Packed>) -> crate::Result<(Model, usize)> {
        Model::plan(graph, cached).map_err(crate::Error::Plan)
    }

    /// [`Model::with_packs`], its error the interpreter's message.
    fn plan(mut graph: Graph, cached: Vec<Packed>) -> Result<(Model, usize), String> {
        let mut cached = cached.into_iter();
        let mut reused = 0;
        let nt = graph.tensors.len();
        let mut readers = vec![0usize; nt];
        // Per tensor, how many operators read it as a convolution's weights (input 1).
        let mut as_weights = vec![0usize; nt];
        for node in &graph.nodes {
            for &i in node.inputs.iter().filter(|&&i| i >= 0) {
                *readers.get_mut(i as usize).ok_or("an operator reads a tensor the model lacks")? += 1;
            }
            if let (Op::Conv { .. }, Some(&w)) = (&node.op, node.inputs.get(1))
                && w >= 0
                && node.inputs.iter().filter(|&&i| i == w).count() == 1
            {
                as_weights[w as usize] += 1;
            }
            if node.outputs.is_empty() || node.outputs.iter().any(|&o| o >= nt) {
                return Err("an operator writes a tensor the model lacks".into());
            }
        }
        // fp16 constants that something other than a convolution's weights reads are widened
        // now; convolution weights are packed straight from their halves below.
        for (i, t) in graph.tensors.iter_mut().enumerate() {
            if as_weights[i] < readers[i] || graph.outputs.contains(&i) {
                widen_in_place(t);
            }
        }
        let constant = |i: i32| -> Option<View> { (i >= 0).then(|| &graph.tensors[i as usize]).and_then(|t| t.data.as_deref().map(|d| View { data: d, shape: &t.shape })) };
        let mut producer = vec![usize::MAX; nt];
        for (n, node) in graph.nodes.iter().enumerate() {
            producer[node.outputs[0]] = n;
        }
        // The node that alone reads tensor `t`, if `t` is not a graph output.
        let only_reader = |t: usize| -> Option<(usize, &Node)> {
            if readers[t] != 1 || graph.outputs.contains(&t) {
                return None;
            }
            graph.nodes.iter().enumerate().find(|(_, m)| m.inputs.contains(&(t as i32)))
        };
        let mut fused = vec![false; graph.nodes.len()];
        let mut steps = vec![];
        for (n, node) in graph.nodes.iter().enumerate() {
            if fused[n] {
                continue;
            }
            let mut act = match &node.op {
                Op::Conv { act, .. } | Op::Depthwise { act, .. } | Op::Add { act } => Some(*act),
                _ => None,
            };
            let mut step = Step { node: n, out: node.outputs[0], epi: Epilogue::identity(), tanh: false, kind: Kind::Node, residual: None, reads: vec![] };
            if let Op::Conv { .. } = node.op
                && let Some(&w) = node.inputs.get(1)
                && w >= 0
            {
                let b = node.inputs.get(2).copied().unwrap_or(-1);
                if (b < 0 || constant(b).is_some())
                    && let t = &graph.tensors[w as usize]
                    && let Some((prep, hit)) = ConvPrep::new(&t.shape, t.data.as_deref(), t.half.as_ref().map(Halves::as_slice), constant(b), cached.next())?
                {
                    step.kind = Kind::Conv(prep);
                    reused += hit as usize;
                }
            }
            // An addition of this convolution's output (read by nothing else) and a tensor
            // of its shape that exists already becomes the convolution's accumulation.
            if matches!(step.kind, Kind::Conv(_)) && act == Some(Act::None) {
                let t = node.outputs[0];
                if let Some((j, m)) = only_reader(t)
                    && let Op::Add { act: add_act } = m.op
                    && m.inputs.len() == 2
                    && let Some(&u) = m.inputs.iter().find(|&&i| i != t as i32)
                    && u >= 0
                    && m.inputs.iter().filter(|&&i| i == t as i32).count() == 1
                    && graph.tensors[u as usize].shape == graph.tensors[t].shape
                    && graph.tensors[m.outputs[0]].shape == graph.tensors[t].shape
                    && (producer[u as usize] == usize::MAX || producer[u as usize] < n)
                {
                    step.residual = Some(u as usize);
                    step.out = m.outputs[0];
                    act = Some(add_act);
                    fused[j] = true;
                }
            }
            step.epi = clamp_of(act.unwrap_or(Act::None));
            step.epi.accumulate = step.residual.is_some();
            step.tanh = act == Some(Act::Tanh);
            // A PReLU that alone reads this output, with one constant slope per channel,
            // becomes part of the store.
            let t = step.out;
            if act.is_some_and(|a| a != Act::Tanh)
                && let Some((j, m)) = only_reader(t)
                && m.op == Op::Prelu
                && m.inputs.first() == Some(&(t as i32))
                && let Some(alpha) = m.inputs.get(1).and_then(|&i| constant(i))
                && let Some(&ch) = graph.tensors[t].shape.last()
                && ch > 0
                && alpha.data.len() == ch
                && alpha.shape.last() == Some(&ch)
            {
                step.epi = step.epi.with_prelu(alpha.data);
                step.out = m.outputs[0];
                fused[j] = true;
            }
            step.reads = node.inputs.iter().filter(|&&i| i >= 0).map(|&i| i as usize).chain(step.residual).collect();
            steps.push(step);
        }
        let mut last_use = vec![0usize; nt];
        for (s, step) in steps.iter().enumerate() {
            for &i in &step.reads {
                last_use[i] = s;
            }
        }
        for &o in &graph.outputs {
            last_use[o] = usize::MAX;
        }
        // A convolution's weights and biases live on in its packed panels alone: the graph's
        // copy, read by nothing else, is dropped (a model's weights are held once).
        for step in &steps {
            if let Kind::Conv(_) = step.kind {
                for &i in graph.nodes[step.node].inputs.iter().skip(1).filter(|&&i| i >= 0) {
                    if readers[i as usize] == 1 && !graph.outputs.contains(&(i as usize)) {
                        let t = &mut graph.tensors[i as usize];
                        (t.data, t.half) = (None, None);
                    }
                }
            }
        }
        // What is left in fp16 (weights of a convolution that was not packed, or of several)
        // is read as f32 when the model runs.
        graph.tensors.iter_mut().for_each(widen_in_place);
        Ok((Model { graph, steps, last_use }, reused))
    }

    /// The packed weights of its convolutions, in the order it runs them.
    pub fn packs(&self) -> Vec<&Packed> {
        self.steps.iter().filter_map(|s| if let Kind::Conv(p) = &s.kind { Some(&p.packed) } else { None }).collect()
    }

    /// The operators it runs, after folding: fewer than the graph's where additions and
    /// PReLUs went into the operators before them.
    pub fn steps(&self) -> usize {
        self.steps.len()
    }

    /// The graph it runs (its structure; a packed convolution's weights are no longer in
    /// it).
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// Runs the model on its inputs; returns every graph output in order. Called from a
    /// thread outside rayon's pool, the run moves onto one of its workers (one hand-over
    /// for the run), so that each operator's split across the pool is a worker's fork, not
    /// a hand-over from outside: from outside, a fork costs 15-20 us here, waking the
    /// workers and then the caller, against about 1 us within the pool, and a model runs
    /// about a hundred of them.
    pub fn run(&self, inputs: &[Value]) -> crate::Result<Vec<Value>> {
        on_pool(|| self.run_inner(inputs.iter().map(Cow::Borrowed).collect(), None)).map_err(crate::Error::Run)
    }

    /// [`Model::run`] on inputs it keeps: each becomes its tensor's buffer (no copy), and
    /// goes back to this thread's pool after its last use.
    pub fn run_owned(&self, inputs: Vec<Value>) -> crate::Result<Vec<Value>> {
        on_pool(|| self.run_inner(inputs.into_iter().map(Cow::Owned).collect(), None)).map_err(crate::Error::Run)
    }

    /// [`Model::run`], also returning the seconds spent in each operator kind (a fused
    /// addition or PReLU counts with the operator it follows); with `by_shape`, in each
    /// operator kind and input and output shape.
    pub fn run_profiled(&self, inputs: &[Value], by_shape: bool) -> crate::Result<(Vec<Value>, std::collections::BTreeMap<String, f64>)> {
        let mut prof = std::collections::BTreeMap::new();
        let out = on_pool(|| self.run_inner(inputs.iter().map(Cow::Borrowed).collect(), Some((&mut prof, by_shape)))).map_err(crate::Error::Run)?;
        Ok((out, prof))
    }

    fn run_inner(&self, inputs: Vec<Cow<'_, Value>>, mut prof: Option<(&mut std::collections::BTreeMap<String, f64>, bool)>) -> Result<Vec<Value>, String> {
        let g = &self.graph;
        if inputs.len() != g.inputs.len() {
            return Err(format!("the model takes {} inputs, got {}", g.inputs.len(), inputs.len()));
        }
        let mut vals: Vec<Option<Value>> = vec![None; g.tensors.len()];
        for (&i, v) in g.inputs.iter().zip(inputs) {
            let want: usize = g.tensors[i].shape.iter().product();
            if v.data.len() != want || v.data.len() != v.shape.iter().product::<usize>() {
                return Err(format!("input {:?} needs shape {:?}, got {:?}", g.tensors[i].name, g.tensors[i].shape, v.shape));
            }
            let data = match v {
                Cow::Owned(v) => v.data,
                Cow::Borrowed(v) => {
                    let mut data = scratch(want);
                    data.copy_from_slice(&v.data);
                    data
                }
            };
            vals[i] = Some(Value { data, shape: g.tensors[i].shape.clone() });
        }
        for (s, step) in self.steps.iter().enumerate() {
            let node = &g.nodes[step.node];
            let t0 = std::time::Instant::now();
            // A tensor this step reads for the last time, taken to be written over.
            let owned = |vals: &mut Vec<Option<Value>>, k: usize| -> Option<Value> {
                let i = *node.inputs.get(k)?;
                let other = node.inputs.iter().enumerate().any(|(j, &o)| j != k && o == i);
                (i >= 0 && self.last_use[i as usize] == s && !other).then(|| vals[i as usize].take()).flatten()
            };
            let out = match (&node.op, &step.kind) {
                (Op::Add { .. }, _) => {
                    let (shape_a, shape_b) = (self.shape_of(&vals, node, 0)?, self.shape_of(&vals, node, 1)?);
                    if shape_a == shape_b {
                        let c = shape_a.last().copied().unwrap_or(1);
                        if let Some(mut a) = owned(&mut vals, 0) {
                            add_into(&mut a.data, self.view(&vals, node, 1)?.data, c, &step.epi);
                            a
                        } else if let Some(mut b) = owned(&mut vals, 1) {
                            add_into(&mut b.data, self.view(&vals, node, 0)?.data, c, &step.epi);
                            b
                        } else {
                            let (a, b) = (self.view(&vals, node, 0)?, self.view(&vals, node, 1)?);
                            let mut o = scratch(a.data.len());
                            add_same(a.data, b.data, c, &step.epi, &mut o);
                            Value { data: o, shape: shape_a }
                        }
                    } else {
                        let mut v = broadcast(self.view(&vals, node, 0)?, self.view(&vals, node, 1)?, |a, b| a + b)?;
                        let c = v.shape.last().copied().unwrap_or(1).max(1);
                        epi_pixels(&step.epi, &mut v.data, c);
                        v
                    }
                }
                (Op::Reshape | Op::Dequantize, _) => {
                    let shape = g.tensors[node.outputs[0]].shape.to_vec();
                    let v = match owned(&mut vals, 0) {
                        Some(v) => v,
                        None => self.view(&vals, node, 0)?.to_value(),
                    };
                    if shape.iter().product::<usize>() != v.data.len() {
                        return Err(format!("RESHAPE of {:?} to {shape:?}", v.shape));
                    }
                    Value { data: v.data, shape: if node.op == Op::Reshape { shape } else { v.shape } }
                }
                (Op::Conv { pad, stride, dilation, .. }, kind) => {
                    // The residual's buffer becomes the output: taken where nothing reads it
                    // later, else copied.
                    let residual = match step.residual {
                        Some(u) if self.last_use[u] == s && vals[u].is_some() && !node.inputs.contains(&(u as i32)) => vals[u].take().map(|v| v.data),
                        Some(u) => {
                            let v = self.slot(&vals, u).ok_or_else(|| format!("tensor {:?} is used before it is computed", g.tensors[u].name))?;
                            let mut b = scratch(v.data.len());
                            b.copy_from_slice(v.data);
                            Some(b)
                        }
                        None => None,
                    };
                    let built;
                    let prep = match kind {
                        Kind::Conv(p) => p,
                        Kind::Node => {
                            let w = self.view(&vals, node, 1)?;
                            let b = node.inputs.get(2).filter(|&&i| i >= 0).and_then(|&i| self.slot(&vals, i as usize));
                            built = ConvPrep::new(w.shape, Some(w.data), None, b, None)?.ok_or("CONV_2D: no weights")?.0;
                            &built
                        }
                    };
                    conv(self.view(&vals, node, 0)?, prep, *stride, *dilation, *pad, &step.epi, residual)?
                }
                _ => self.compute(&vals, node, step)?,
            };
            let mut out = out;
            if step.tanh {
                activate(&mut out.data, Act::Tanh);
            }
            let want: usize = g.tensors[step.out].shape.iter().product();
            if out.data.len() != want {
                return Err(format!("tensor {:?}: computed shape {:?}, the model says {:?}", g.tensors[step.out].name, out.shape, g.tensors[step.out].shape));
            }
            vals[step.out] = Some(out);
            for &i in &step.reads {
                if self.last_use[i] == s
                    && let Some(v) = vals[i].take()
                {
                    give_back(v.data);
                }
            }
            if let Some((p, by_shape)) = prof.as_mut() {
                let name = format!("{:?}", node.op);
                let key = if *by_shape {
                    format!("{} {:?} {:?}", name.split([' ', '{']).next().unwrap_or_default(), g.tensors[node.inputs[0] as usize].shape, g.tensors[step.out].shape)
                } else {
                    name.split([' ', '{']).next().unwrap_or_default().to_string()
                };
                *p.entry(key).or_default() += t0.elapsed().as_secs_f64();
            }
        }
        g.outputs
            .iter()
            .map(|&i| {
                vals[i]
                    .take()
                    .or_else(|| g.tensors[i].data.clone().map(|d| Value { data: d, shape: g.tensors[i].shape.clone() }))
                    .ok_or_else(|| format!("output {:?} was never computed", g.tensors[i].name))
            })
            .collect()
    }

    /// A computed tensor, else the graph's constant (borrowed, never copied).
    fn slot<'a>(&'a self, vals: &'a [Option<Value>], i: usize) -> Option<View<'a>> {
        vals[i].as_ref().map(View::of).or_else(|| self.graph.tensors[i].data.as_deref().map(|d| View { data: d, shape: &self.graph.tensors[i].shape }))
    }

    fn view<'a>(&'a self, vals: &'a [Option<Value>], node: &Node, k: usize) -> Result<View<'a>, String> {
        let i = *node.inputs.get(k).ok_or("an operator lacks an input")?;
        if i < 0 {
            return Err("a required input is absent".into());
        }
        self.slot(vals, i as usize).ok_or_else(|| format!("tensor {:?} is used before it is computed", self.graph.tensors[i as usize].name))
    }

    fn shape_of(&self, vals: &[Option<Value>], node: &Node, k: usize) -> Result<Vec<usize>, String> {
        Ok(self.view(vals, node, k)?.shape.to_vec())
    }

    fn compute(&self, vals: &[Option<Value>], node: &Node, step: &Step) -> Result<Value, String> {
        let g = &self.graph;
        let get = |k: usize| self.view(vals, node, k);
        let opt = |k: usize| -> Option<View> { node.inputs.get(k).filter(|&&i| i >= 0).and_then(|&i| self.slot(vals, i as usize)) };
        let ints = |k: usize| -> Result<Vec<i32>, String> {
            let i = *node.inputs.get(k).ok_or("an operator lacks an input")?;
            g.tensors.get(i as usize).and_then(|t| t.ints.clone()).ok_or_else(|| "a shape-like input is not a constant int32 tensor".to_string())
        };
        Ok(match (&node.op, &step.kind) {
            (Op::Prelu, _) => broadcast(get(0)?, get(1)?, |x, a| if x >= 0.0 { x } else { a * x })?,
            (Op::Concat { axis, act }, _) => {
                let xs: Vec<View> = (0..node.inputs.len()).map(get).collect::<Result<_, _>>()?;
                concat(&xs, *axis, *act)?
            }
            (Op::Depthwise { pad, stride, dilation, multiplier, .. }, _) => depthwise(get(0)?, get(1)?, opt(2), *stride, *dilation, *multiplier, *pad, &step.epi)?,
            (Op::FullyConnected { act, keep_dims }, _) => fully_connected(get(0)?, get(1)?, opt(2), *act, *keep_dims)?,
            (Op::Logistic, _) => {
                let x = get(0)?;
                Value { data: x.data.iter().map(|&v| 1.0 / (1.0 + (-v).exp())).collect(), shape: x.shape.to_vec() }
            }
            (Op::MaxPool { pad, stride, filter, act }, _) => max_pool(get(0)?, *stride, *filter, *pad, *act)?,
            (Op::ResizeBilinear { align_corners, half_pixel }, _) => {
                let size = ints(1)?;
                if size.len() != 2 || size.iter().any(|&s| s < 1) {
                    return Err(format!("RESIZE_BILINEAR: bad size {size:?}"));
                }
                resize_bilinear(get(0)?, size[0] as usize, size[1] as usize, *align_corners, *half_pixel)?
            }
            (Op::Pad, _) => pad(get(0)?, &ints(1)?)?,
            (Op::Mean { keep_dims }, _) => mean(get(0)?, &ints(1)?, *keep_dims)?,
            (Op::Add { .. } | Op::Conv { .. } | Op::Reshape | Op::Dequantize, _) => return Err("internal: operator routed to the wrong path".into()),
        })
    }
}

/// Runs `g` on its inputs; returns every graph output in order. (Plans the graph each
/// call: a caller that runs it again keeps a [`Model`].)
pub fn run(g: &Graph, inputs: &[Value]) -> crate::Result<Vec<Value>> {
    Model::new(g.clone())?.run(inputs)
}

/// [`run`], also returning the seconds spent in each operator kind.
pub fn run_profiled(g: &Graph, inputs: &[Value]) -> crate::Result<(Vec<Value>, std::collections::BTreeMap<String, f64>)> {
    Model::new(g.clone())?.run_profiled(inputs, false)
}

#[cfg(test)]
mod tests {
    use super::{Model, Value, dots, give_back, scratch, split_rows};
    use crate::tflite::{Act, Graph, Node, Op, Padding, TensorInfo};

    /// A thread held up inside a piece keeps no piece but that one: the others go to the
    /// threads that are free. Of two workers, the one that starts the operator (in a
    /// model, the thread that runs every operator in turn) is held inside the first piece
    /// it runs until the other worker has run all 15 other pieces of 16; so it runs one,
    /// and every piece runs once. No sleeps: the hold is a condition variable the other
    /// worker signals, so the outcome does not depend on how the host schedules them.
    /// (When rayon ran neighbouring pieces as one job, the starter ran its first four as
    /// one, the other worker could reach only 12 and the hold never ended: the wait's
    /// limit below turns that deadlock into a failure. Planted by dropping
    /// `.with_max_len(1)` from `split_rows`.)
    #[test]
    fn a_held_up_thread_keeps_no_piece_but_the_one_it_is_on() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::{Condvar, Mutex};
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let (pieces, len) = (16, 4);
        let mut out = vec![0.0f32; pieces * len];
        let (held_ran, runs) = (AtomicUsize::new(0), AtomicUsize::new(0));
        // Pieces the other worker has run, and its signal.
        let (others, signal) = (Mutex::new(0usize), Condvar::new());
        pool.install(|| {
            let starter = rayon::current_thread_index();
            split_rows(&mut out, len, |i, part| {
                runs.fetch_add(1, Ordering::Relaxed);
                if rayon::current_thread_index() == starter {
                    held_ran.fetch_add(1, Ordering::Relaxed);
                    // Not a timing: a limit on a wait that, with the pieces split right,
                    // ends as soon as the other worker is through.
                    let limit = std::time::Duration::from_secs(60);
                    let (n, timeout) = signal.wait_timeout_while(others.lock().unwrap(), limit, |n| *n < pieces - 1).unwrap();
                    assert!(!timeout.timed_out(), "the held-up worker kept pieces: the other ran only {}", *n);
                } else {
                    *others.lock().unwrap() += 1;
                    signal.notify_all();
                }
                part.fill(i as f32 + 1.0);
            });
        });
        assert_eq!(runs.into_inner(), pieces, "every piece runs once");
        for (i, part) in out.chunks(len).enumerate() {
            assert!(part.iter().all(|&v| v == i as f32 + 1.0), "piece {i} holds {part:?}");
        }
        let held = held_ran.into_inner();
        assert_eq!(held, 1, "the held-up worker ran {held} pieces");
    }

    #[test]
    fn a_model_keeps_an_input_it_is_given_and_frees_it_to_the_pool() {
        // A 1x1 convolution of 4 x 4 pixels from 2 channels to 3.
        let t = |name: &str, shape: &[usize], data: Option<Vec<f32>>| TensorInfo { name: name.into(), shape: shape.to_vec(), data, half: None, ints: None };
        let w: Vec<f32> = (0..6).map(|i| i as f32 * 0.25 - 0.5).collect();
        let tensors = vec![t("x", &[1, 4, 4, 2], None), t("w", &[3, 1, 1, 2], Some(w)), t("b", &[3], Some(vec![0.1, 0.2, 0.3])), t("y", &[1, 4, 4, 3], None)];
        let node = Node { op: Op::Conv { pad: Padding::Same, stride: [1, 1], dilation: [1, 1], act: Act::None }, inputs: vec![0, 1, 2], outputs: vec![3] };
        let m = Model::new(Graph { tensors, nodes: vec![node], inputs: vec![0], outputs: vec![3] }).unwrap();
        let x = Value { data: (0..32).map(|i| (i as f32).sin()).collect(), shape: vec![1, 4, 4, 2] };
        // A pool of its own: its one thread's buffer pool starts empty.
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        pool.install(|| {
            let copy = x.clone();
            let at = x.data.as_ptr();
            let got = m.run_owned(vec![x]).unwrap();
            // The input's own allocation went back to the pool after its last use: nothing
            // copied it.
            let b = scratch(32);
            assert_eq!(b.as_ptr(), at, "the input's buffer is the next one the pool gives");
            give_back(b);
            assert_eq!(got, m.run(std::slice::from_ref(&copy)).unwrap(), "the same outputs as from a borrowed input");
        });
    }

    #[test]
    fn eight_rows_at_a_time_sum_as_one_running_sum_does() {
        // 19 rows (two blocks of eight and three left over) of 37 values, of mixed
        // magnitudes so that the order of the additions shows in the last bits.
        let (rows, n) = (19, 37);
        let mut state = 7u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * [1.0, 1e3, 1e-3][(state >> 20) as usize % 3]
        };
        let x: Vec<f32> = (0..n).map(|_| next()).collect();
        let w: Vec<f32> = (0..rows * n).map(|_| next()).collect();
        let mut got = vec![f32::NAN; rows];
        dots(&x, &w, n, &mut got);
        for (o, g) in got.iter().enumerate() {
            let mut want = 0.0f32;
            for i in 0..n {
                want += x[i] * w[o * n + i];
            }
            assert_eq!(g.to_bits(), want.to_bits(), "row {o}");
        }
    }

    #[test]
    fn the_pool_reuses_a_larger_freed_buffer_rather_than_allocating() {
        // A thread of its own: its pool starts empty.
        std::thread::spawn(|| {
            let big = vec![1.0f32; 1000];
            let at = big.as_ptr();
            give_back(big);
            let small = scratch(300);
            assert_eq!((small.len(), small.as_ptr()), (300, at), "the smallest buffer that holds it, not a new one");
            give_back(small);
            // Grown back within its allocation: still the same memory, the right length.
            let again = scratch(900);
            assert_eq!((again.len(), again.as_ptr()), (900, at));
            // Nothing freed holds more: a new buffer.
            let other = scratch(2000);
            assert_eq!(other.len(), 2000);
            assert_ne!(other.as_ptr(), at);
        })
        .join()
        .unwrap();
    }
}
