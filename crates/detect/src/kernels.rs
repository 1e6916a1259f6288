//! The interpreter's heavy kernels, arranged as XNNPACK arranges its f32 ones: a GEMM on
//! weights packed once at load (panels of output channels, biases in front), a depthwise
//! convolution vectorised across channels and blocked across output pixels, and both with
//! the bias, the clamp of a fused activation and a following PReLU applied in registers
//! before the one store.
//!
//! Each kernel has an AVX-512 body, an AVX2+FMA body and a portable one; [`level`] picks
//! the best this CPU runs, once, so the build stays portable. A row of output is computed
//! the same way whichever thread and block it falls in, so the result does not depend on
//! the thread count.

use crate::flat::Flat;

/// Output rows per GEMM micro-kernel call.
pub const MR: usize = 6;

/// The instruction sets a kernel body is written for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Plain Rust, any CPU.
    Portable,
    /// x86-64 AVX2 with FMA.
    Avx2,
    /// x86-64 AVX-512F.
    Avx512,
}

impl Level {
    /// Output channels per packed panel: two vector registers.
    pub fn panel(self) -> usize {
        match self {
            Level::Avx512 => 32,
            _ => 16,
        }
    }
}

/// The best level this CPU runs (checked once).
pub fn level() -> Level {
    static LEVEL: std::sync::OnceLock<Level> = std::sync::OnceLock::new();
    *LEVEL.get_or_init(|| *levels().last().unwrap_or(&Level::Portable))
}

/// Every level this CPU runs, slowest first.
pub fn levels() -> Vec<Level> {
    let mut out = vec![Level::Portable];
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            out.push(Level::Avx2);
            if is_x86_feature_detected!("avx512f") {
                out.push(Level::Avx512);
            }
        }
    }
    out
}

/// The widest panel of any level: a PReLU's slopes are padded to it.
pub const MAX_PANEL: usize = 32;

/// What happens to an output after its sums: with `accumulate` the value already in the
/// output is added (a residual connection), then `clamp(x, lo, hi)`, then
/// `x >= 0 ? x : a x` with one `a` per channel where `alpha` is set.
#[derive(Clone, Debug, PartialEq)]
pub struct Epilogue {
    /// Add the output's present value to the sums (GEMM only).
    pub accumulate: bool,
    /// Lower clamp.
    pub lo: f32,
    /// Upper clamp.
    pub hi: f32,
    /// PReLU's slope per output channel, padded with zeros to whole [`MAX_PANEL`]s.
    pub alpha: Option<Vec<f32>>,
}

impl Epilogue {
    /// No clamp and no PReLU.
    pub fn identity() -> Epilogue {
        Epilogue { accumulate: false, lo: f32::NEG_INFINITY, hi: f32::INFINITY, alpha: None }
    }

    /// The clamp of a fused activation (`lo`, `hi`).
    pub fn clamp(lo: f32, hi: f32) -> Epilogue {
        Epilogue { accumulate: false, lo, hi, alpha: None }
    }

    /// Adds a PReLU with slopes `alpha` (one per channel).
    pub fn with_prelu(mut self, alpha: &[f32]) -> Epilogue {
        let mut a = alpha.to_vec();
        a.resize(alpha.len().div_ceil(MAX_PANEL) * MAX_PANEL, 0.0);
        self.alpha = Some(a);
        self
    }

    /// The epilogue of one value of channel `ch`.
    #[inline(always)]
    pub fn apply(&self, x: f32, ch: usize) -> f32 {
        let v = x.max(self.lo).min(self.hi);
        match &self.alpha {
            Some(a) => v.max(0.0) + a[ch] * v.min(0.0),
            None => v,
        }
    }
}

/// A weight matrix `n x k` (row `o` holds output channel `o`'s `k` weights, TFLite's OHWI
/// layout) packed for one [`Level`] into panels of [`Level::panel`] channels: for each
/// panel its biases, then for each of the `k` inputs its weights, zero past `n`. The panels
/// are its own, or read in place from a file (the detector's pack cache).
#[derive(Clone, Debug, PartialEq)]
pub struct Packed {
    /// Inputs per output.
    pub k: usize,
    /// Outputs.
    pub n: usize,
    /// The level it is packed for.
    pub level: Level,
    data: Flat<f32>,
}

impl Packed {
    /// Packs `w` (`n x k`, row-major) and its bias for `level` (or for [`level()`] where
    /// this CPU does not run `level`).
    pub fn new(w: &[f32], n: usize, k: usize, bias: Option<&[f32]>, level: Level) -> Packed {
        Packed::from_rows(n, k, |o, row| row.copy_from_slice(&w[o * k..(o + 1) * k]), bias, level)
    }

    /// [`Packed::new`] with output channel `o`'s `k` weights written into a row by
    /// `row(o, row)`: packed straight from a layout other than f32 (TFLite's fp16), with no
    /// widened copy of the whole matrix.
    pub fn from_rows(n: usize, k: usize, row: impl Fn(usize, &mut [f32]), bias: Option<&[f32]>, level: Level) -> Packed {
        let level = level.min(self::level());
        let mut wide = vec![0.0f32; k];
        let nr = level.panel();
        let mut data = vec![0.0f32; Packed::size(n, k, level)];
        for (p, panel) in data.chunks_exact_mut((k + 1) * nr).enumerate() {
            fill_panel(p, n, &row, bias, panel, &mut wide);
        }
        Packed { k, n, level, data: data.into() }
    }

    /// Panels packed earlier for `level`, read in place from `bytes` (`f32`s as this
    /// machine stores them); `None` where this CPU does not run `level`, or `bytes` is not
    /// [`Packed::size`] aligned values.
    pub fn from_shared(n: usize, k: usize, level: Level, bytes: bytes::Bytes) -> Option<Packed> {
        let fits = level <= self::level() && n > 0 && Some(bytes.len()) == Packed::bytes_for(n, k, level);
        let data = Flat::view(bytes).filter(|_| fits)?;
        Some(Packed { k, n, level, data })
    }

    /// How many values the panels of an `n x k` matrix take at `level`.
    pub fn size(n: usize, k: usize, level: Level) -> usize {
        n.div_ceil(level.panel()) * (k + 1) * level.panel()
    }

    /// How many bytes the panels of an `n x k` matrix take at `level`, `None` past
    /// `usize` (sizes read from a file are checked with it).
    pub fn bytes_for(n: usize, k: usize, level: Level) -> Option<usize> {
        n.div_ceil(level.panel()).checked_mul(k.checked_add(1)?)?.checked_mul(level.panel() * 4)
    }

    /// Every panel's values, in order (what [`Packed::from_shared`] reads back).
    pub fn values(&self) -> &[f32] {
        self.data.as_slice()
    }

    /// Whether its panels are read in place from shared bytes.
    pub fn is_shared(&self) -> bool {
        self.data.is_shared()
    }

    /// Whether panel `p` holds, bit for bit, what packing puts there from `weight(o, i)`
    /// (output `o`'s `i`-th weight) and `bias`: every bias, and every output's first, middle
    /// and last weights (zero past `n`). A check that panels made elsewhere are of this
    /// matrix and layout, at a cost of a few values per output.
    pub fn panel_holds(&self, p: usize, weight: impl Fn(usize, usize) -> f32, bias: Option<&[f32]>) -> bool {
        let nr = self.level.panel();
        if p >= self.panels() || self.k == 0 {
            return p < self.panels();
        }
        let panel = self.panel(p);
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits();
        (0..nr).all(|j| {
            let o = p * nr + j;
            let real = o < self.n;
            same(panel[j], if real { bias.map_or(0.0, |b| b[o]) } else { 0.0 }) && [0, self.k / 2, self.k - 1].iter().all(|&i| same(panel[nr + i * nr + j], if real { weight(o, i) } else { 0.0 }))
        })
    }

    /// Its number of panels.
    pub fn panels(&self) -> usize {
        self.n.div_ceil(self.level.panel())
    }

    /// Output channels per panel.
    pub fn panel_width(&self) -> usize {
        self.level.panel()
    }

    fn panel(&self, p: usize) -> &[f32] {
        let nr = self.level.panel();
        &self.data.as_slice()[p * (self.k + 1) * nr..(p + 1) * (self.k + 1) * nr]
    }
}

/// Writes panel `p` of an `n`-output matrix into `panel` (`(k + 1) x nr` values, zero
/// where it was given zeros and no channel falls): its biases, then its weights transposed.
fn fill_panel(p: usize, n: usize, row: &impl Fn(usize, &mut [f32]), bias: Option<&[f32]>, panel: &mut [f32], wide: &mut [f32]) {
    let nr = panel.len() / (wide.len() + 1);
    let cols = nr.min(n.saturating_sub(p * nr));
    for j in 0..cols {
        panel[j] = bias.map_or(0.0, |b| b[p * nr + j]);
    }
    let weights = &mut panel[nr..];
    for j in 0..cols {
        row(p * nr + j, wide);
        for (d, &v) in weights[j..].iter_mut().step_by(nr).zip(wide.iter()) {
            *d = v;
        }
    }
}

/// Where a GEMM finds row `r` of its left matrix: at `start(r)`, as runs of `run`
/// values beginning `offsets` further on (one run for a plain matrix; one per kernel row
/// for a convolution read straight from its padded input, with no im2col copy).
pub struct Rows<'a, F: Fn(usize) -> usize> {
    /// Row `r`'s first value.
    pub start: F,
    /// Each run's offset from the row's start.
    pub offsets: &'a [usize],
    /// Values per run.
    pub run: usize,
}

/// `c[r][..n] = epi(bias + a[r] . w)` for `rows` rows: `a` holds rows of `k` values `lda`
/// apart, `c` rows of `n` values `ldc` apart. One thread; callers split rows across
/// threads.
pub fn gemm(rows: usize, a: &[f32], lda: usize, w: &Packed, epi: &Epilogue, c: &mut [f32], ldc: usize) {
    gemm_rows(rows, a, &Rows { start: |r| r * lda, offsets: &[0], run: w.k }, w, epi, c, ldc)
}

/// [`gemm`] with rows laid out as `rows_of` says.
pub fn gemm_rows<F: Fn(usize) -> usize>(rows: usize, a: &[f32], rows_of: &Rows<F>, w: &Packed, epi: &Epilogue, c: &mut [f32], ldc: usize) {
    gemm_panels(rows, a, rows_of, w, 0..w.panels(), epi, c, ldc)
}

/// [`gemm_rows`] for the output channels of the panels `panels` only: `c`'s column 0 is
/// the first channel of the first of them.
pub fn gemm_panels<F: Fn(usize) -> usize>(rows: usize, a: &[f32], rows_of: &Rows<F>, w: &Packed, panels: std::ops::Range<usize>, epi: &Epilogue, c: &mut [f32], ldc: usize) {
    let width = w.n.min(panels.end * w.level.panel()).saturating_sub(panels.start * w.level.panel());
    assert!(rows == 0 || panels.is_empty() || (ldc >= width && c.len() >= (rows - 1) * ldc + width), "gemm: shapes disagree");
    // SAFETY: `c` is borrowed whole, and holds every value written (just checked).
    unsafe { gemm_panels_into(rows, a, rows_of, w, panels, epi, c.as_mut_ptr(), ldc) }
}

/// [`gemm_panels`] into `c` through a pointer, so that threads may fill disjoint columns of
/// one output side by side: `c` is column 0 of row 0, rows `ldc` apart.
///
/// # Safety
/// `c` must be valid for reads and writes of the `rows` rows (`ldc` apart) of the panels'
/// channels, and nothing else may read or write those values while this runs.
pub(crate) unsafe fn gemm_panels_into<F: Fn(usize) -> usize>(rows: usize, a: &[f32], rows_of: &Rows<F>, w: &Packed, panels: std::ops::Range<usize>, epi: &Epilogue, c: *mut f32, ldc: usize) {
    let nr = w.level.panel();
    if rows == 0 || panels.is_empty() {
        return;
    }
    assert!(panels.end <= w.panels(), "gemm: no such panel");
    let width = w.n.min(panels.end * nr) - panels.start * nr;
    let span = rows_of.offsets.iter().max().copied().unwrap_or(0) + rows_of.run;
    assert!(rows_of.offsets.len() * rows_of.run == w.k && ldc >= width, "gemm: shapes disagree");
    if let Some(al) = &epi.alpha {
        assert!(al.len() >= w.n.div_ceil(MAX_PANEL) * MAX_PANEL, "gemm: too few PReLU slopes");
    }
    let mut ptrs = [std::ptr::null::<f32>(); MR];
    // The rows `r..r + m`' pointers, each checked to have its runs inside `a`.
    let mut gather = |r: usize, m: usize| {
        for (i, q) in ptrs.iter_mut().enumerate().take(m) {
            let start = (rows_of.start)(r + i);
            assert!(start + span <= a.len(), "gemm: a row runs past its matrix");
            // In bounds: just checked.
            *q = a[start..].as_ptr();
        }
        ptrs
    };
    let call = |rows: &[*const f32], r: usize, p: usize| {
        let cols = nr.min(w.n - p * nr);
        // SAFETY: inside the caller's rows and columns (this function's contract).
        let cr = unsafe { c.add(r * ldc + (p - panels.start) * nr) };
        let k = Kernel { rows, offsets: rows_of.offsets, run: rows_of.run, panel: w.panel(p), epi, ch0: p * nr, cols, ldc };
        match w.level {
            // SAFETY: `w` was packed for a level this CPU runs (`Packed::new` clamps it),
            // every row pointer has `span` values behind it (checked by `gather`) and `c` has
            // `rows.len()` rows of `cols` values `ldc` apart behind `cr` (the contract).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { x86::gemm512(&k, cr) },
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { x86::gemm256(&k, cr) },
            // SAFETY: as above.
            _ => unsafe { gemm_portable(&k, cr) },
        }
    };
    if (w.k + 1) * nr * panels.len() * 4 <= ROWS_OUTER_WEIGHTS {
        // Few weights (few channels in and out, as on large images): every panel for one
        // block of rows before the next block, so the rows are read once and each row's
        // channels are written together, while the weights stay in the first-level cache.
        let mut r = 0;
        while r < rows {
            let m = MR.min(rows - r);
            let ptrs = gather(r, m);
            for p in panels.clone() {
                call(&ptrs[..m], r, p);
            }
            r += m;
        }
    } else {
        // Many weights: one panel against every row, so each panel is read once.
        for p in panels.clone() {
            let mut r = 0;
            while r < rows {
                let m = MR.min(rows - r);
                let ptrs = gather(r, m);
                call(&ptrs[..m], r, p);
                r += m;
            }
        }
    }
}

/// The most bytes of packed weights a GEMM runs with its rows outermost (every panel
/// against one block of rows, then the next block): a share of a first-level data cache.
const ROWS_OUTER_WEIGHTS: usize = 20 * 1024;

/// One micro-kernel call: up to [`MR`] rows against one panel.
struct Kernel<'a> {
    rows: &'a [*const f32],
    offsets: &'a [usize],
    run: usize,
    panel: &'a [f32],
    epi: &'a Epilogue,
    ch0: usize,
    cols: usize,
    ldc: usize,
}

/// # Safety
/// `c` holds `k.rows.len()` rows of `k.cols` values, `k.ldc` apart, that no one else
/// touches meanwhile; each row pointer has its runs behind it.
unsafe fn gemm_portable(k: &Kernel, c: *mut f32) {
    const NR: usize = 16;
    let m = k.rows.len();
    let mut acc = [[0.0f32; NR]; MR];
    for (r, row) in acc.iter_mut().enumerate().take(m) {
        row.copy_from_slice(&k.panel[..NR]);
        if k.epi.accumulate {
            for j in 0..k.cols {
                // SAFETY: inside the rows and columns of the contract.
                row[j] += unsafe { *c.add(r * k.ldc + j) };
            }
        }
    }
    let mut wi = NR;
    for &off in k.offsets {
        for i in 0..k.run {
            let wv = &k.panel[wi..wi + NR];
            for (r, row) in acc.iter_mut().enumerate().take(m) {
                // SAFETY: `gemm_rows` checked that each row has its runs behind it.
                let av = unsafe { *k.rows[r].add(off + i) };
                for j in 0..NR {
                    row[j] += av * wv[j];
                }
            }
            wi += NR;
        }
    }
    for (r, row) in acc.iter().enumerate().take(m) {
        for j in 0..k.cols {
            // SAFETY: as above.
            unsafe { *c.add(r * k.ldc + j) = k.epi.apply(row[j], k.ch0 + j) };
        }
    }
}

/// Depthwise convolution geometry (one image, channel multiplier 1).
#[derive(Clone, Copy, Debug)]
pub struct DwShape {
    /// Input height.
    pub h: usize,
    /// Input width.
    pub w: usize,
    /// Channels.
    pub ch: usize,
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Strides (y, x).
    pub stride: [usize; 2],
    /// Dilations (y, x).
    pub dil: [usize; 2],
    /// Leading pads (top, left).
    pub pad: [usize; 2],
    /// Output width.
    pub wo: usize,
}

/// The taps `k` of one output coordinate `o` that land inside `0..size`: `lo..hi`.
#[inline(always)]
pub fn tap_range(o: usize, k: usize, stride: usize, dil: usize, pad: usize, size: usize) -> (usize, usize) {
    let base = (o * stride) as isize - pad as isize;
    let d = dil as isize;
    let lo = if base >= 0 { 0 } else { ((-base + d - 1) / d) as usize };
    let hi = if base >= size as isize { 0 } else { (((size as isize - base) + d - 1) / d).min(k as isize) as usize };
    (lo.min(hi), hi)
}

/// One output row `oy` of a depthwise convolution: `out` holds `wo x ch` values; `x` the
/// image, `wts` `kh x kw x ch` weights, `bias` `ch` values.
pub fn depthwise_row(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, oy: usize, out: &mut [f32], level: Level) {
    assert!(x.len() >= s.h * s.w * s.ch && wts.len() >= s.kh * s.kw * s.ch && bias.len() >= s.ch && out.len() >= s.wo * s.ch, "depthwise: buffers too small");
    if let Some(al) = &epi.alpha {
        assert!(al.len() >= s.ch, "depthwise: too few PReLU slopes");
    }
    let level = level.min(self::level());
    let ky = tap_range(oy, s.kh, s.stride[0], s.dil[0], s.pad[0], s.h);
    let iy0 = (oy * s.stride[0]) as isize - s.pad[0] as isize;
    match level {
        // SAFETY: the level was found on this CPU by `levels()`; the asserts bound the
        // buffers and every tap is kept inside the image by `tap_range`.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe { x86::dw_row512(s, x, wts, bias, epi, ky, iy0, out) },
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe { x86::dw_row256(s, x, wts, bias, epi, ky, iy0, out) },
        _ => {
            for ox in 0..s.wo {
                let kx = tap_range(ox, s.kw, s.stride[1], s.dil[1], s.pad[1], s.w);
                let ix0 = (ox * s.stride[1]) as isize - s.pad[1] as isize;
                let acc = &mut out[ox * s.ch..(ox + 1) * s.ch];
                acc.copy_from_slice(&bias[..s.ch]);
                for ky in ky.0..ky.1 {
                    let iy = (iy0 + (ky * s.dil[0]) as isize) as usize;
                    for kx in kx.0..kx.1 {
                        let ix = (ix0 + (kx * s.dil[1]) as isize) as usize;
                        let src = &x[(iy * s.w + ix) * s.ch..][..s.ch];
                        let wk = &wts[(ky * s.kw + kx) * s.ch..][..s.ch];
                        for c in 0..s.ch {
                            acc[c] += src[c] * wk[c];
                        }
                    }
                }
                for (c, v) in acc.iter_mut().enumerate() {
                    *v = epi.apply(*v, c);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{DwShape, Epilogue, Kernel, MR, tap_range};
    use std::arch::x86_64::*;

    #[inline(always)]
    unsafe fn finish256(v: __m256, lo: __m256, hi: __m256, alpha: Option<*const f32>) -> __m256 {
        unsafe {
            let v = _mm256_min_ps(_mm256_max_ps(v, lo), hi);
            match alpha {
                Some(a) => {
                    let z = _mm256_setzero_ps();
                    _mm256_fmadd_ps(_mm256_loadu_ps(a), _mm256_min_ps(v, z), _mm256_max_ps(v, z))
                }
                None => v,
            }
        }
    }

    #[inline(always)]
    unsafe fn finish512(v: __m512, lo: __m512, hi: __m512, alpha: Option<__m512>) -> __m512 {
        unsafe {
            let v = _mm512_min_ps(_mm512_max_ps(v, lo), hi);
            match alpha {
                Some(a) => {
                    let z = _mm512_setzero_ps();
                    _mm512_fmadd_ps(a, _mm512_min_ps(v, z), _mm512_max_ps(v, z))
                }
                None => v,
            }
        }
    }

    /// The outputs `first..last` of a depthwise row whose taps all lie inside it, for a
    /// `k`-wide undilated kernel at stride `stride`: `ox * stride - pad >= 0` and
    /// `ox * stride - pad + k - 1 < w`.
    fn interior(s: &DwShape, k: usize, stride: usize) -> (usize, usize) {
        let first = s.pad[1].div_ceil(stride).min(s.wo);
        let last = if s.w + s.pad[1] >= k { ((s.w + s.pad[1] - k) / stride + 1).min(s.wo) } else { 0 };
        (first, last)
    }

    /// A depthwise row's blocked body `$f::<K, S>` for the 3x3 and 5x5 kernels at strides 1
    /// and 2 (undilated), else `$other`.
    macro_rules! by_kernel {
        ($s:expr, $f:ident, $other:expr, $($arg:expr),*) => {
            match ($s.kw, $s.stride[1], $s.dil[1]) {
                (3, 1, 1) => $f::<3, 1>($($arg),*),
                (3, 2, 1) => $f::<3, 2>($($arg),*),
                (5, 1, 1) => $f::<5, 1>($($arg),*),
                (5, 2, 1) => $f::<5, 2>($($arg),*),
                _ => $other,
            }
        };
    }

    macro_rules! by_rows {
        ($m:expr, $f:ident, $($arg:expr),*) => {
            match $m {
                6 => $f::<6>($($arg),*),
                5 => $f::<5>($($arg),*),
                4 => $f::<4>($($arg),*),
                3 => $f::<3>($($arg),*),
                2 => $f::<2>($($arg),*),
                _ => $f::<1>($($arg),*),
            }
        };
    }

    /// Up to [`MR`] rows of one 16-channel panel (AVX2).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn gemm256(k: &Kernel, c: *mut f32) {
        const _: () = assert!(MR == 6);
        unsafe { by_rows!(k.rows.len(), block256, k, c) }
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn block256<const M: usize>(k: &Kernel, c: *mut f32) {
        unsafe {
            let wp = k.panel.as_ptr();
            let rp: [*const f32; M] = std::array::from_fn(|r| k.rows[r]);
            let mut c0 = [_mm256_loadu_ps(wp); M];
            let mut c1 = [_mm256_loadu_ps(wp.add(8)); M];
            if k.epi.accumulate {
                for r in 0..M {
                    let src = c.add(r * k.ldc) as *const f32;
                    let (a0, a1) = if k.cols == 16 {
                        (_mm256_loadu_ps(src), _mm256_loadu_ps(src.add(8)))
                    } else {
                        // A part panel: only its channels are the caller's to read.
                        let mut tmp = [0.0f32; 16];
                        std::ptr::copy_nonoverlapping(src, tmp.as_mut_ptr(), k.cols);
                        (_mm256_loadu_ps(tmp.as_ptr()), _mm256_loadu_ps(tmp.as_ptr().add(8)))
                    };
                    c0[r] = _mm256_add_ps(c0[r], a0);
                    c1[r] = _mm256_add_ps(c1[r], a1);
                }
            }
            let mut w = wp.add(16);
            for &off in k.offsets {
                for i in off..off + k.run {
                    let (w0, w1) = (_mm256_loadu_ps(w), _mm256_loadu_ps(w.add(8)));
                    for r in 0..M {
                        let av = _mm256_broadcast_ss(&*rp[r].add(i));
                        c0[r] = _mm256_fmadd_ps(av, w0, c0[r]);
                        c1[r] = _mm256_fmadd_ps(av, w1, c1[r]);
                    }
                    w = w.add(16);
                }
            }
            let (lo, hi) = (_mm256_set1_ps(k.epi.lo), _mm256_set1_ps(k.epi.hi));
            let alpha = k.epi.alpha.as_ref().map(|v| v.as_ptr().add(k.ch0));
            for r in 0..M {
                let v0 = finish256(c0[r], lo, hi, alpha);
                let v1 = finish256(c1[r], lo, hi, alpha.map(|p| p.add(8)));
                let dst = c.add(r * k.ldc);
                if k.cols == 16 {
                    _mm256_storeu_ps(dst, v0);
                    _mm256_storeu_ps(dst.add(8), v1);
                } else {
                    let mut tmp = [0.0f32; 16];
                    _mm256_storeu_ps(tmp.as_mut_ptr(), v0);
                    _mm256_storeu_ps(tmp.as_mut_ptr().add(8), v1);
                    std::ptr::copy_nonoverlapping(tmp.as_ptr(), dst, k.cols);
                }
            }
        }
    }

    /// Up to [`MR`] rows of one 32-channel panel (AVX-512).
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm512(k: &Kernel, c: *mut f32) {
        unsafe { by_rows!(k.rows.len(), block512, k, c) }
    }

    /// The lanes of the first `n` (at most 16) values.
    #[inline(always)]
    fn mask(n: usize) -> __mmask16 {
        if n >= 16 { 0xffff } else { ((1u32 << n) - 1) as __mmask16 }
    }

    #[target_feature(enable = "avx512f")]
    unsafe fn block512<const M: usize>(k: &Kernel, c: *mut f32) {
        unsafe {
            let wp = k.panel.as_ptr();
            let rp: [*const f32; M] = std::array::from_fn(|r| k.rows[r]);
            let (m0, m1) = (mask(k.cols), mask(k.cols.saturating_sub(16)));
            let mut c0 = [_mm512_loadu_ps(wp); M];
            let mut c1 = [_mm512_loadu_ps(wp.add(16)); M];
            if k.epi.accumulate {
                for r in 0..M {
                    let src = c.add(r * k.ldc) as *const f32;
                    c0[r] = _mm512_add_ps(c0[r], _mm512_maskz_loadu_ps(m0, src));
                    c1[r] = _mm512_add_ps(c1[r], _mm512_maskz_loadu_ps(m1, src.add(16)));
                }
            }
            let mut w = wp.add(32);
            for &off in k.offsets {
                for i in off..off + k.run {
                    let (w0, w1) = (_mm512_loadu_ps(w), _mm512_loadu_ps(w.add(16)));
                    for r in 0..M {
                        let av = _mm512_set1_ps(*rp[r].add(i));
                        c0[r] = _mm512_fmadd_ps(av, w0, c0[r]);
                        c1[r] = _mm512_fmadd_ps(av, w1, c1[r]);
                    }
                    w = w.add(32);
                }
            }
            let (lo, hi) = (_mm512_set1_ps(k.epi.lo), _mm512_set1_ps(k.epi.hi));
            let alpha = k.epi.alpha.as_ref().map(|v| v.as_ptr().add(k.ch0));
            for r in 0..M {
                let dst = c.add(r * k.ldc);
                _mm512_mask_storeu_ps(dst, m0, finish512(c0[r], lo, hi, alpha.map(|p| _mm512_loadu_ps(p))));
                if m1 != 0 {
                    _mm512_mask_storeu_ps(dst.add(16), m1, finish512(c1[r], lo, hi, alpha.map(|p| _mm512_loadu_ps(p.add(16)))));
                }
            }
        }
    }

    /// One depthwise row (AVX2). Where `P` neighbouring outputs have every tap inside the
    /// row, each block of 8 channels is computed for them together: one loaded weight
    /// serves all `P`, and their `P` chains of additions run at once. The other outputs
    /// take the per-pixel path. Every channel sums its taps in the same order on both.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn dw_row256(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, out: &mut [f32]) {
        unsafe { by_kernel!(s, dw256, dw256_pixels(s, x, wts, bias, epi, ky, iy0, 0..s.wo, out), s, x, wts, bias, epi, ky, iy0, out) }
    }

    /// The blocked depthwise row of a `K`-wide kernel at stride `S` (AVX2): groups of 8
    /// outputs, then of 4, where every tap lies inside the row; the per-pixel path for the
    /// rest.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dw256<const K: usize, const S: usize>(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, out: &mut [f32]) {
        unsafe {
            let (first, last) = interior(s, K, S);
            if last < first + 4 {
                return dw256_pixels(s, x, wts, bias, epi, ky, iy0, 0..s.wo, out);
            }
            dw256_pixels(s, x, wts, bias, epi, ky, iy0, 0..first, out);
            let mut ox = first;
            while ox + 8 <= last {
                dw256_group::<K, S, 8>(s, x, wts, bias, epi, ky, iy0, ox, out);
                ox += 8;
            }
            if ox + 4 <= last {
                dw256_group::<K, S, 4>(s, x, wts, bias, epi, ky, iy0, ox, out);
                ox += 4;
            }
            dw256_pixels(s, x, wts, bias, epi, ky, iy0, ox..s.wo, out);
        }
    }

    /// `P` neighbouring outputs from `ox`, every tap inside the row (AVX2): each block of 8
    /// channels as `P` chains, each summing its taps in the per-pixel path's order; the
    /// channels past the last whole block one by one.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn dw256_group<const K: usize, const S: usize, const P: usize>(
        s: &DwShape,
        x: &[f32],
        wts: &[f32],
        bias: &[f32],
        epi: &Epilogue,
        ky: (usize, usize),
        iy0: isize,
        ox: usize,
        out: &mut [f32],
    ) {
        unsafe {
            let ch = s.ch;
            let (lo, hi) = (_mm256_set1_ps(epi.lo), _mm256_set1_ps(epi.hi));
            let (xp, wp, bp) = (x.as_ptr(), wts.as_ptr(), bias.as_ptr());
            let ix0 = ox * S - s.pad[1];
            let op = out.as_mut_ptr().add(ox * ch);
            let mut c = 0;
            while c + 8 <= ch {
                let mut acc = [_mm256_loadu_ps(bp.add(c)); P];
                for ky in ky.0..ky.1 {
                    let row = xp.add((((iy0 + (ky * s.dil[0]) as isize) as usize) * s.w + ix0) * ch + c);
                    let wrow = wp.add(ky * K * ch + c);
                    for kx in 0..K {
                        let wv = _mm256_loadu_ps(wrow.add(kx * ch));
                        for (p, a) in acc.iter_mut().enumerate() {
                            *a = _mm256_fmadd_ps(_mm256_loadu_ps(row.add((p * S + kx) * ch)), wv, *a);
                        }
                    }
                }
                let alpha = epi.alpha.as_ref().map(|v| v.as_ptr().add(c));
                for (p, a) in acc.iter().enumerate() {
                    _mm256_storeu_ps(op.add(p * ch + c), finish256(*a, lo, hi, alpha));
                }
                c += 8;
            }
            if c < ch {
                for p in 0..P {
                    dw_pixel_channels(s, x, wts, bias, epi, ky, iy0, ox + p, c, out);
                }
            }
        }
    }

    /// Channels `c0..` of output `ox` one by one, any kernel.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn dw_pixel_channels(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, ox: usize, c0: usize, out: &mut [f32]) {
        let ch = s.ch;
        let kx = tap_range(ox, s.kw, s.stride[1], s.dil[1], s.pad[1], s.w);
        let ix0 = (ox * s.stride[1]) as isize - s.pad[1] as isize;
        for c in c0..ch {
            let mut v = bias[c];
            for ky in ky.0..ky.1 {
                let iy = (iy0 + (ky * s.dil[0]) as isize) as usize;
                for kx in kx.0..kx.1 {
                    let ix = (ix0 + (kx * s.dil[1]) as isize) as usize;
                    v += x[(iy * s.w + ix) * ch + c] * wts[(ky * s.kw + kx) * ch + c];
                }
            }
            out[ox * ch + c] = epi.apply(v, c);
        }
    }

    /// The outputs `range` of one depthwise row, one pixel at a time (AVX2): four blocks of
    /// 8 channels at a time, then the blocks left together, then the channels left one by one.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn dw256_pixels(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, range: std::ops::Range<usize>, out: &mut [f32]) {
        unsafe {
            let ch = s.ch;
            let (lo, hi) = (_mm256_set1_ps(epi.lo), _mm256_set1_ps(epi.hi));
            let (xp, wp) = (x.as_ptr(), wts.as_ptr());
            for ox in range {
                let kx = tap_range(ox, s.kw, s.stride[1], s.dil[1], s.pad[1], s.w);
                let ix0 = (ox * s.stride[1]) as isize - s.pad[1] as isize;
                let op = out.as_mut_ptr().add(ox * ch);
                // Four blocks of 8 channels at a time (four chains of additions at once, each
                // summing its taps in the same order as alone), then single blocks.
                let block = |c: usize, n: usize| {
                    let mut acc = [_mm256_setzero_ps(); 4];
                    for (j, a) in acc.iter_mut().enumerate().take(n) {
                        *a = _mm256_loadu_ps(bias.as_ptr().add(c + 8 * j));
                    }
                    for ky in ky.0..ky.1 {
                        let row = xp.add(((iy0 + (ky * s.dil[0]) as isize) as usize * s.w) * ch + c);
                        let wrow = wp.add(ky * s.kw * ch + c);
                        for kx in kx.0..kx.1 {
                            let (xi, wk) = (row.add((ix0 + (kx * s.dil[1]) as isize) as usize * ch), wrow.add(kx * ch));
                            for (j, a) in acc.iter_mut().enumerate().take(n) {
                                *a = _mm256_fmadd_ps(_mm256_loadu_ps(xi.add(8 * j)), _mm256_loadu_ps(wk.add(8 * j)), *a);
                            }
                        }
                    }
                    for (j, a) in acc.iter().enumerate().take(n) {
                        let alpha = epi.alpha.as_ref().map(|v| v.as_ptr().add(c + 8 * j));
                        _mm256_storeu_ps(op.add(c + 8 * j), finish256(*a, lo, hi, alpha));
                    }
                };
                let mut c = 0;
                while c + 32 <= ch {
                    block(c, 4);
                    c += 32;
                }
                if c + 8 <= ch {
                    let n = (ch - c) / 8;
                    block(c, n);
                    c += 8 * n;
                }
                dw_pixel_channels(s, x, wts, bias, epi, ky, iy0, ox, c, out);
            }
        }
    }

    /// One depthwise row (AVX-512): 16 channels at a time (the last group masked). Where
    /// `P` neighbouring outputs have every tap inside the row, they are computed together,
    /// each loaded input and weight serving several of them.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn dw_row512(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, out: &mut [f32]) {
        unsafe {
            by_kernel!(
                s,
                dw512,
                for ox in 0..s.wo {
                    dw512_pixel(s, x, wts, bias, epi, ky, iy0, ox, out);
                },
                s,
                x,
                wts,
                bias,
                epi,
                ky,
                iy0,
                out
            )
        }
    }

    /// One output pixel, any kernel (AVX-512): four blocks of 16 channels at a time, so
    /// that four chains of additions run at once (each block sums its taps in the same
    /// order as alone), the last group as many blocks as are left, the last one masked.
    #[target_feature(enable = "avx512f")]
    unsafe fn dw512_pixel(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, ox: usize, out: &mut [f32]) {
        unsafe {
            let ch = s.ch;
            let kx = tap_range(ox, s.kw, s.stride[1], s.dil[1], s.pad[1], s.w);
            let ix0 = (ox * s.stride[1]) as isize - s.pad[1] as isize;
            let px = Pixel { s, x: x.as_ptr(), w: wts.as_ptr(), b: bias.as_ptr(), epi, lo: _mm512_set1_ps(epi.lo), hi: _mm512_set1_ps(epi.hi), ky, iy0, kx, ix0, out: out.as_mut_ptr().add(ox * ch) };
            let mut c = 0;
            while c + 64 <= ch {
                px.blocks::<4>(c);
                c += 64;
            }
            match (ch - c).div_ceil(16) {
                0 => {}
                1 => px.blocks::<1>(c),
                2 => px.blocks::<2>(c),
                3 => px.blocks::<3>(c),
                _ => px.blocks::<4>(c),
            }
        }
    }

    /// What one depthwise output pixel reads and writes (AVX-512).
    struct Pixel<'a> {
        s: &'a DwShape,
        x: *const f32,
        w: *const f32,
        b: *const f32,
        epi: &'a Epilogue,
        lo: __m512,
        hi: __m512,
        ky: (usize, usize),
        iy0: isize,
        kx: (usize, usize),
        ix0: isize,
        out: *mut f32,
    }

    impl Pixel<'_> {
        /// `B` blocks of 16 channels from channel `c`, each starting inside the channels
        /// (the caller's count), the last masked to them.
        #[target_feature(enable = "avx512f")]
        unsafe fn blocks<const B: usize>(&self, c: usize) {
            unsafe {
                let (s, ch) = (self.s, self.s.ch);
                let m: [__mmask16; B] = std::array::from_fn(|j| mask(ch - c - 16 * j));
                let mut acc: [__m512; B] = std::array::from_fn(|j| _mm512_maskz_loadu_ps(m[j], self.b.add(c + 16 * j)));
                for ky in self.ky.0..self.ky.1 {
                    let row = self.x.add(((self.iy0 + (ky * s.dil[0]) as isize) as usize * s.w) * ch + c);
                    let wrow = self.w.add(ky * s.kw * ch + c);
                    for kx in self.kx.0..self.kx.1 {
                        let (xi, wk) = (row.add((self.ix0 + (kx * s.dil[1]) as isize) as usize * ch), wrow.add(kx * ch));
                        for j in 0..B {
                            acc[j] = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m[j], xi.add(16 * j)), _mm512_maskz_loadu_ps(m[j], wk.add(16 * j)), acc[j]);
                        }
                    }
                }
                for j in 0..B {
                    let alpha = self.epi.alpha.as_ref().map(|v| _mm512_maskz_loadu_ps(m[j], v.as_ptr().add(c + 16 * j)));
                    _mm512_mask_storeu_ps(self.out.add(c + 16 * j), m[j], finish512(acc[j], self.lo, self.hi, alpha));
                }
            }
        }
    }

    /// Outputs per block of the blocked depthwise path.
    const P: usize = 4;

    #[target_feature(enable = "avx512f")]
    unsafe fn dw512<const K: usize, const S: usize>(s: &DwShape, x: &[f32], wts: &[f32], bias: &[f32], epi: &Epilogue, ky: (usize, usize), iy0: isize, out: &mut [f32]) {
        unsafe {
            let ch = s.ch;
            let (lo, hi) = (_mm512_set1_ps(epi.lo), _mm512_set1_ps(epi.hi));
            let (xp, wp, bp) = (x.as_ptr(), wts.as_ptr(), bias.as_ptr());
            let (first, last) = interior(s, K, S);
            let mut ox = 0;
            while ox < s.wo {
                if ox < first || ox + P > last {
                    dw512_pixel(s, x, wts, bias, epi, ky, iy0, ox, out);
                    ox += 1;
                    continue;
                }
                let ix0 = ox * S - s.pad[1];
                let op = out.as_mut_ptr().add(ox * ch);
                let mut c = 0;
                while c < ch {
                    let m = mask(ch - c);
                    let b = _mm512_maskz_loadu_ps(m, bp.add(c));
                    let mut acc = [b; P];
                    for ky in ky.0..ky.1 {
                        let row = xp.add((((iy0 + (ky * s.dil[0]) as isize) as usize) * s.w + ix0) * ch + c);
                        let wrow = wp.add(ky * K * ch + c);
                        for kx in 0..K {
                            let wv = _mm512_maskz_loadu_ps(m, wrow.add(kx * ch));
                            for p in 0..P {
                                acc[p] = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m, row.add((p * S + kx) * ch)), wv, acc[p]);
                            }
                        }
                    }
                    let alpha = epi.alpha.as_ref().map(|v| _mm512_maskz_loadu_ps(m, v.as_ptr().add(c)));
                    for p in 0..P {
                        _mm512_mask_storeu_ps(op.add(p * ch + c), m, finish512(acc[p], lo, hi, alpha));
                    }
                    c += 16;
                }
                ox += P;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rand(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            })
            .collect()
    }

    /// How far an f32 sum of `k` products of values in [-1, 1] may stray from the f64 one:
    /// 1e-5 up to 64 terms, in proportion beyond.
    fn tolerance(k: usize) -> f64 {
        1e-5 * (k as f64 / 64.0).max(1.0)
    }

    fn epilogues(n: usize) -> Vec<(Epilogue, Vec<f32>)> {
        let alpha = rand(n, 4);
        vec![
            (Epilogue::identity(), alpha.clone()),
            (Epilogue::clamp(0.0, 6.0), alpha.clone()),
            (Epilogue::clamp(-0.5, 0.5), alpha.clone()),
            (Epilogue::identity().with_prelu(&alpha), alpha.clone()),
            (Epilogue::clamp(-1.0, 1.0).with_prelu(&alpha), alpha),
        ]
    }

    /// The epilogue in f64, written out from its definition.
    fn finish(s: f64, epi: &Epilogue, alpha: &[f32], ch: usize) -> f64 {
        let v = s.clamp(epi.lo as f64, epi.hi as f64);
        if epi.alpha.is_some() && v < 0.0 { v * alpha[ch] as f64 } else { v }
    }

    /// The GEMM against a triple loop in f64, for every row count up to two blocks, panel
    /// remainders, strided rows, each epilogue, at every level this CPU runs.
    #[test]
    fn gemm_matches_a_triple_loop_at_every_level() {
        // The last two have more packed weights than the rows-outermost order takes.
        for (rows, k, n) in [(1, 1, 1), (7, 3, 16), (13, 27, 24), (12, 64, 33), (6, 5, 47), (20, 9, 70), (13, 200, 40), (9, 350, 17)] {
            let (lda, ldc) = (k + 3, n + 2);
            let a = rand(rows * lda, 1);
            let w = rand(n * k, 2);
            let b = rand(n, 3);
            for (epi, alpha) in epilogues(n) {
                for level in levels() {
                    let packed = Packed::new(&w, n, k, Some(&b), level);
                    let mut c = vec![f32::NAN; rows * ldc];
                    gemm(rows, &a, lda, &packed, &epi, &mut c, ldc);
                    for r in 0..rows {
                        for o in 0..n {
                            let s = b[o] as f64 + (0..k).map(|i| a[r * lda + i] as f64 * w[o * k + i] as f64).sum::<f64>();
                            let v = finish(s, &epi, &alpha, o);
                            assert!((c[r * ldc + o] as f64 - v).abs() < tolerance(k), "{level:?} rows {rows} k {k} n {n} ({r},{o}): {} vs {v}", c[r * ldc + o]);
                        }
                        // The gaps between rows are never written.
                        assert!(c[r * ldc + n..(r + 1) * ldc].iter().all(|v| v.is_nan()), "{level:?} wrote past a row");
                    }
                }
            }
        }
    }

    /// Rows read as runs from a padded image (a 3x3 convolution's patches), a residual
    /// accumulated, and a range of panels alone, against the definition in f64: with few
    /// input channels (the weights small enough for the rows-outermost order) and many.
    #[test]
    fn runs_residuals_and_panel_ranges_match_the_definition() {
        for cin in [3, 40] {
            runs_residuals_and_panel_ranges(cin);
        }
    }

    fn runs_residuals_and_panel_ranges(cin: usize) {
        let (wp, kh, kw, cols_out, rows) = (9, 3, 3, 7, 21);
        let img = rand(5 * wp * cin, 8);
        let (k, n) = (kh * kw * cin, 45);
        let w = rand(n * k, 9);
        let b = rand(n, 10);
        let residual = rand(rows * n, 11);
        let offsets: Vec<usize> = (0..kh).map(|ky| ky * wp * cin).collect();
        let start = |r: usize| ((r / cols_out) * wp + r % cols_out) * cin;
        let want = |r: usize, o: usize, with_residual: bool| -> f64 {
            let mut s = b[o] as f64 + if with_residual { residual[r * n + o] as f64 } else { 0.0 };
            for ky in 0..kh {
                for i in 0..kw * cin {
                    s += img[start(r) + offsets[ky] + i] as f64 * w[o * k + ky * kw * cin + i] as f64;
                }
            }
            s.max(0.0)
        };
        for level in levels() {
            let packed = Packed::new(&w, n, k, Some(&b), level);
            let rows_of = Rows { start, offsets: &offsets, run: kw * cin };
            let mut epi = Epilogue::clamp(0.0, f32::INFINITY);
            let mut c = vec![0.0f32; rows * n];
            gemm_rows(rows, &img, &rows_of, &packed, &epi, &mut c, n);
            epi.accumulate = true;
            let mut acc = residual.clone();
            gemm_rows(rows, &img, &rows_of, &packed, &epi, &mut acc, n);
            let nr = packed.panel_width();
            let mut strip = vec![f32::NAN; rows * nr];
            epi.accumulate = false;
            gemm_panels(rows, &img, &rows_of, &packed, 1..2, &epi, &mut strip, nr);
            for r in 0..rows {
                for o in 0..n {
                    assert!((c[r * n + o] as f64 - want(r, o, false)).abs() < tolerance(k), "{level:?} cin {cin} ({r},{o})");
                    assert!((acc[r * n + o] as f64 - want(r, o, true)).abs() < tolerance(k), "{level:?} cin {cin} residual ({r},{o})");
                }
                for j in 0..nr.min(n - nr) {
                    assert_eq!(strip[r * nr + j], c[r * n + nr + j], "{level:?} panel 1 ({r},{j})");
                }
            }
        }
    }

    /// Depthwise rows against the definition, for 3x3 and 5x5 kernels (the blocked paths),
    /// a 2x3 one and a dilated one (the per-pixel path), strides 1 and 2, SAME-like and no
    /// padding, channel counts off the vector width, each epilogue, at every level.
    #[test]
    fn depthwise_matches_its_definition_at_every_level() {
        for (kh, kw, stride, dil, pad, ch, (h, w)) in [
            (3, 3, 1, 1, 1, 35, (6, 13)),
            (5, 5, 1, 1, 2, 16, (7, 11)),
            (5, 5, 2, 1, 1, 40, (9, 17)),
            (3, 3, 2, 1, 0, 7, (5, 12)),
            (2, 3, 1, 1, 1, 19, (4, 9)),
            (3, 3, 1, 2, 2, 24, (6, 10)),
            // Many channels on small images, where most pixels take the per-pixel path: four
            // blocks of 16 and a partial group (72 = 64 + 8, 136 = 2 x 64 + 8), and 64 exactly.
            (5, 5, 1, 1, 2, 72, (7, 7)),
            (3, 3, 1, 1, 1, 136, (4, 5)),
            (5, 5, 2, 1, 2, 64, (7, 7)),
            // Rows wide enough for the AVX2 path's groups of 8 and then 4 outputs, at both
            // strides, with a channel tail (19) and without.
            (3, 3, 1, 1, 1, 16, (3, 14)),
            (5, 5, 1, 1, 2, 19, (5, 26)),
            (3, 3, 2, 1, 1, 24, (3, 27)),
            (5, 5, 2, 1, 2, 19, (5, 37)),
        ] {
            let wo = (w + 2 * pad - (dil * (kw - 1) + 1)) / stride + 1;
            let ho = (h + 2 * pad - (dil * (kh - 1) + 1)) / stride + 1;
            let s = DwShape { h, w, ch, kh, kw, stride: [stride, stride], dil: [dil, dil], pad: [pad, pad], wo };
            let x = rand(h * w * ch, 5);
            let wts = rand(kh * kw * ch, 6);
            let bias = rand(ch, 7);
            for (epi, alpha) in epilogues(ch) {
                for level in levels() {
                    for oy in 0..ho {
                        let mut out = vec![f32::NAN; wo * ch];
                        depthwise_row(&s, &x, &wts, &bias, &epi, oy, &mut out, level);
                        for ox in 0..wo {
                            for c in 0..ch {
                                let mut acc = bias[c] as f64;
                                for ky in 0..kh {
                                    for kx in 0..kw {
                                        let (iy, ix) = ((oy * stride + ky * dil) as isize - pad as isize, (ox * stride + kx * dil) as isize - pad as isize);
                                        if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w {
                                            acc += x[(iy as usize * w + ix as usize) * ch + c] as f64 * wts[(ky * kw + kx) * ch + c] as f64;
                                        }
                                    }
                                }
                                let v = finish(acc, &epi, &alpha, c);
                                let got = out[ox * ch + c] as f64;
                                assert!((got - v).abs() < 1e-5, "{level:?} k {kh}x{kw} s {stride} d {dil} ch {ch} ({oy},{ox},{c}): {got} vs {v}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn tap_ranges_keep_exactly_the_taps_inside() {
        for (o, k, stride, dil, pad, size) in [(0, 3, 1, 1, 1, 5), (4, 3, 1, 1, 1, 5), (2, 5, 2, 1, 2, 5), (0, 3, 1, 2, 2, 4), (3, 3, 2, 2, 1, 6), (9, 3, 1, 1, 0, 4)] {
            let (lo, hi) = tap_range(o, k, stride, dil, pad, size);
            let inside: Vec<usize> = (0..k).filter(|&t| (0..size as isize).contains(&((o * stride + t * dil) as isize - pad as isize))).collect();
            assert_eq!((lo..hi).collect::<Vec<_>>(), inside, "o {o} k {k} stride {stride} dil {dil} pad {pad} size {size}");
        }
    }
}
