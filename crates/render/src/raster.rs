//! A z-buffer triangle rasteriser.
//!
//! Vertices are snapped to 1/256 pixel and edge functions are evaluated in exact integer
//! arithmetic, so the top-left rule decides every sample that lies on an edge: a sample
//! belongs to exactly one of two triangles sharing an edge, and no sample along it is lost.
//! Pixel centres are at whole-number coordinates. With supersampling factor `k`, each pixel
//! holds `k x k` samples on a regular grid; the silhouette mask is always taken at the pixel
//! centres, so it is exactly the set of pixels whose centre the mesh covers.

/// Sub-pixel precision: 2^8 steps per pixel.
const FIX: f64 = 256.0;

/// The mark on a sample's face index while its shading waits (see [`Target::draw`]).
const DRAWN: u32 = 1 << 31;

/// The samples `[x0, x1) x [y0, y1)` of a target (in its window) that a round of
/// triangles looked at; empty at first.
#[derive(Default)]
struct Reach {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Reach {
    fn take(&mut self, [x0, y0, x1, y1]: [usize; 4]) {
        if self.x1 <= self.x0 || self.y1 <= self.y0 {
            *self = Reach { x0, y0, x1, y1 };
        } else {
            *self = Reach { x0: self.x0.min(x0), y0: self.y0.min(y0), x1: self.x1.max(x1), y1: self.y1.max(y1) };
        }
    }
}

/// A projected vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ScreenVertex {
    /// Pixel coordinates (u right, v down).
    pub x: f64,
    /// Pixel coordinates (u right, v down).
    pub y: f64,
    /// Depth: smaller is nearer.
    pub z: f64,
    /// `1 / w` for perspective-correct interpolation (1 for orthographic projection).
    pub inv_w: f64,
    /// Linear RGB in [0, 1].
    pub color: [f32; 3],
    /// The surface normal in camera space.
    pub normal: [f32; 3],
}

/// Per-sample shading: from the interpolated colour and (unit) normal to an RGB value.
/// [`Target::draw`] calls it once for each sample a triangle of the draw shows in the end,
/// after all of them are rasterised; a frame's bands share it across threads
/// ([`crate::scene::render`]).
pub trait Shader: Sync {
    /// The shaded colour.
    fn shade(&self, color: [f32; 3], normal: [f32; 3]) -> [f32; 3];
}

/// Lambert plus ambient under one directional light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lambert {
    /// Unit direction towards the light, camera space.
    pub light: [f32; 3],
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse term.
    pub diffuse: f32,
}

impl Default for Lambert {
    /// Light from the viewer's upper left.
    fn default() -> Self {
        let l = [-0.35f32, -0.45, -0.82];
        let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        Lambert { light: [l[0] / n, l[1] / n, l[2] / n], ambient: 0.35, diffuse: 0.7 }
    }
}

impl Shader for Lambert {
    fn shade(&self, c: [f32; 3], n: [f32; 3]) -> [f32; 3] {
        let d = (n[0] * self.light[0] + n[1] * self.light[1] + n[2] * self.light[2]).max(0.0);
        let k = self.ambient + self.diffuse * d;
        [c[0] * k, c[1] * k, c[2] * k]
    }
}

/// Flat colour, no lighting (for masks and tests).
#[derive(Clone, Copy, Debug, Default)]
pub struct Unlit;

impl Shader for Unlit {
    fn shade(&self, c: [f32; 3], _n: [f32; 3]) -> [f32; 3] {
        c
    }
}

/// A render target: samples (depth, colour) and the pixel-centre mask, for the whole image
/// or for a window of it ([`Target::window`]).
#[derive(Clone, Debug)]
pub struct Target {
    /// Width in pixels (of the window).
    pub width: usize,
    /// Height in pixels (of the window).
    pub height: usize,
    /// The image pixel at the window's top left (`[0, 0]` for a whole image). Vertices stay
    /// in image coordinates; only the samples inside the window are kept.
    pub origin: [usize; 2],
    /// Samples per pixel along each axis (1 = no anti-aliasing).
    pub ss: usize,
    /// Sample depths (`+inf` where empty), `(height * ss) x (width * ss)`.
    pub depth: Vec<f32>,
    /// Sample colours.
    pub color: Vec<[f32; 3]>,
    /// Which triangle each sample shows, its index in the faces of the draw that drew it
    /// (`u32::MAX` where empty; indices are told apart up to 2^31, more triangles than a
    /// mesh that fits in memory has).
    pub face: Vec<u32>,
    /// 1 where the mesh covers the pixel centre, `height x width`.
    pub mask: Vec<u8>,
    /// Skip shading triangles that face away (clockwise on screen, for outward-oriented
    /// meshes). Only for closed meshes, where front faces hide them anyway; the mask still
    /// counts every triangle.
    pub cull_back_faces: bool,
}

/// The result of resolving samples to pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width in pixels (of the target's window).
    pub width: usize,
    /// Height in pixels (of the target's window).
    pub height: usize,
    /// The image pixel at the frame's top left (the target's [`Target::origin`]).
    pub origin: [usize; 2],
    /// Premultiplied RGB (the mean over a pixel's samples, empty samples counting as black).
    pub rgb: Vec<[f32; 3]>,
    /// Coverage in [0, 1].
    pub alpha: Vec<f32>,
    /// The pixel-centre mask (0 or 1).
    pub mask: Vec<u8>,
}

impl Target {
    /// An empty target. `ss` must be 1, 2, 4 or 8.
    pub fn new(width: usize, height: usize, ss: usize) -> Target {
        Target::window([0, 0], width, height, ss)
    }

    /// An empty target for the `width x height` pixels of an image whose top left is the
    /// image's pixel `origin`: every sample and mask pixel in it comes out as the same one
    /// of a whole-image target would (the edge functions are evaluated in the image's own
    /// integer coordinates), at the cost of the window alone.
    pub fn window(origin: [usize; 2], width: usize, height: usize, ss: usize) -> Target {
        let ss = if matches!(ss, 1 | 2 | 4 | 8) { ss } else { 1 };
        let n = width * height * ss * ss;
        Target { width, height, origin, ss, depth: vec![f32::INFINITY; n], color: vec![[0.0; 3]; n], face: vec![u32::MAX; n], mask: vec![0; width * height], cull_back_faces: false }
    }

    /// Clears the target for reuse.
    pub fn clear(&mut self) {
        self.depth.fill(f32::INFINITY);
        self.face.fill(u32::MAX);
        self.mask.fill(0);
    }

    /// Draws triangles.
    pub fn draw<S: Shader + ?Sized>(&mut self, verts: &[ScreenVertex], faces: &[[u32; 3]], shader: &S) {
        // Shading is deferred: the triangles first leave, in each sample they win, their
        // perspective-correct weights (in `color`) and their index within this call, marked
        // ([`DRAWN`]); then each marked sample is shaded once, by the triangle that won it,
        // exactly as it would have been at the time. A sample a later triangle covers is
        // not shaded for nothing: for the hands of `reconstruct`, a third to a half of
        // the samples the triangles won at some point. Indices past the mark are drawn in
        // further rounds.
        for (round, part) in faces.chunks(DRAWN as usize - 1).enumerate() {
            let base = round * (DRAWN as usize - 1);
            // Each triangle's vertices in the order its weights are in (see `triangle`).
            let mut order = vec![[0u32; 3]; part.len()];
            let mut reach = Reach::default();
            for (i, f) in part.iter().enumerate() {
                let (Some(a), Some(b), Some(c)) = (verts.get(f[0] as usize), verts.get(f[1] as usize), verts.get(f[2] as usize)) else {
                    continue;
                };
                if let Some(swapped) = self.triangle(i as u32, a, b, c, &mut reach) {
                    order[i] = if swapped { [f[0], f[2], f[1]] } else { *f };
                }
            }
            self.shade_drawn(verts, &order, base, &reach, shader);
        }
    }

    /// Shades the samples this round's triangles won (see [`Target::draw`]): the colour and
    /// normal interpolated with the weights each left, the normal made unit length.
    fn shade_drawn<S: Shader + ?Sized>(&mut self, verts: &[ScreenVertex], order: &[[u32; 3]], base: usize, reach: &Reach, shader: &S) {
        let sw = self.width * self.ss;
        for sy in reach.y0..reach.y1 {
            for idx in sy * sw + reach.x0..sy * sw + reach.x1 {
                let f = self.face[idx];
                if f == u32::MAX || f & DRAWN == 0 {
                    continue;
                }
                let local = (f & !DRAWN) as usize;
                let v = order[local].map(|k| &verts[k as usize]);
                let wt = self.color[idx];
                let mut col = [0.0f32; 3];
                let mut nrm = [0.0f32; 3];
                for j in 0..3 {
                    col[j] = wt[0] * v[0].color[j] + wt[1] * v[1].color[j] + wt[2] * v[2].color[j];
                    nrm[j] = wt[0] * v[0].normal[j] + wt[1] * v[1].normal[j] + wt[2] * v[2].normal[j];
                }
                let nl = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
                if nl > 0.0 {
                    nrm = [nrm[0] / nl, nrm[1] / nl, nrm[2] / nl];
                }
                self.color[idx] = shader.shade(col, nrm);
                self.face[idx] = (base + local) as u32;
            }
        }
    }

    /// Rasterises one triangle, leaving its weights in the samples it wins (marked with its
    /// index `fi`) and widening `reach` to the samples it looked at; `Some(true)` when its
    /// vertices were taken as (a, c, b) to face the camera, `None` when it drew nothing.
    fn triangle(&mut self, fi: u32, a: &ScreenVertex, b: &ScreenVertex, c: &ScreenVertex, reach: &mut Reach) -> Option<bool> {
        let fix = |v: &ScreenVertex| -> Option<(i64, i64)> { drawable(v).then(|| ((v.x * FIX).round() as i64, (v.y * FIX).round() as i64)) };
        let (Some(pa), Some(pb), Some(pc)) = (fix(a), fix(b), fix(c)) else { return None };
        let (mut v, mut p) = ([a, b, c], [pa, pb, pc]);
        let mut area = edge(p[0], p[1], p[2]);
        if area == 0 {
            return None;
        }
        // Outward-oriented triangles facing the camera have positive area here.
        let back = area < 0;
        if back {
            v.swap(1, 2);
            p.swap(1, 2);
            area = -area;
        }
        let bias = |s: (i64, i64), e: (i64, i64)| -> i64 {
            let (dx, dy) = (e.0 - s.0, e.1 - s.1);
            if dy > 0 || (dy == 0 && dx < 0) { 0 } else { -1 }
        };
        let biases = [bias(p[1], p[2]), bias(p[2], p[0]), bias(p[0], p[1])];
        let xmin = p.iter().map(|q| q.0).min().unwrap_or(0);
        let xmax = p.iter().map(|q| q.0).max().unwrap_or(0);
        let ymin = p.iter().map(|q| q.1).min().unwrap_or(0);
        let ymax = p.iter().map(|q| q.1).max().unwrap_or(0);
        let inv_area = 1.0 / area as f64;
        let perspective = v.iter().any(|q| q.inv_w != 1.0);
        // Samples: sample index s along an axis sits at pixel coordinate (s + 0.5) / k - 0.5,
        // i.e. at fixed-point (2 s + 1) * FIX / (2k) - FIX / 2.
        let k = self.ss as i64;
        let step = FIX as i64 / k;
        let off = FIX as i64 / (2 * k) - FIX as i64 / 2;
        let (sw, sh) = ((self.width * self.ss) as i64, (self.height * self.ss) as i64);
        // The window's first sample along each axis, in the image's sample grid.
        let (ox, oy) = (self.origin[0] as i64 * k, self.origin[1] as i64 * k);
        let first = |lo: i64| ((lo - off) as f64 / step as f64).ceil() as i64;
        let last = |hi: i64| ((hi - off) as f64 / step as f64).floor() as i64;
        let (sx0, sx1) = (first(xmin).max(ox), last(xmax).min(ox + sw - 1));
        let (sy0, sy1) = (first(ymin).max(oy), last(ymax).min(oy + sh - 1));
        let sy1 = if back && self.cull_back_faces { sy0 - 1 } else { sy1 };
        // Each edge function grows by a constant from one sample to the next along a row
        // (exact in integers), so a row evaluates them once and then adds.
        let dx = [(p[2].1 - p[1].1) * step, (p[0].1 - p[2].1) * step, (p[1].1 - p[0].1) * step];
        if sy0 <= sy1 && sx0 <= sx1 {
            reach.take([(sx0 - ox) as usize, (sy0 - oy) as usize, (sx1 - ox) as usize + 1, (sy1 - oy) as usize + 1]);
        }
        for sy in sy0..=sy1 {
            let py = sy * step + off;
            let q0 = (sx0 * step + off, py);
            let mut next = [edge(p[1], p[2], q0), edge(p[2], p[0], q0), edge(p[0], p[1], q0)];
            for sx in sx0..=sx1 {
                let w = next;
                next = [w[0] + dx[0], w[1] + dx[1], w[2] + dx[2]];
                if w[0] + biases[0] < 0 || w[1] + biases[1] < 0 || w[2] + biases[2] < 0 {
                    continue;
                }
                let l = [w[0] as f64 * inv_area, w[1] as f64 * inv_area, w[2] as f64 * inv_area];
                // Perspective-correct weights: 1/w is linear on screen; depth is its inverse
                // under a pinhole camera, and linear under weak perspective (all 1/w = 1).
                let pw = [l[0] * v[0].inv_w, l[1] * v[1].inv_w, l[2] * v[2].inv_w];
                let sum = pw[0] + pw[1] + pw[2];
                let z = if perspective && sum > 0.0 { 1.0 / sum } else { l[0] * v[0].z + l[1] * v[1].z + l[2] * v[2].z };
                let idx = ((sy - oy) * sw + (sx - ox)) as usize;
                if z as f32 >= self.depth[idx] {
                    continue;
                }
                let wt = if sum != 0.0 { [pw[0] / sum, pw[1] / sum, pw[2] / sum] } else { l };
                self.depth[idx] = z as f32;
                self.color[idx] = [wt[0] as f32, wt[1] as f32, wt[2] as f32];
                self.face[idx] = fi | DRAWN;
            }
        }
        // The mask at pixel centres (whole-number coordinates).
        let (w, h) = (self.width as i64, self.height as i64);
        let (mx, my) = (self.origin[0] as i64, self.origin[1] as i64);
        let f = FIX as i64;
        let (px0, px1) = (((xmin as f64 / FIX).ceil() as i64).max(mx), ((xmax as f64 / FIX).floor() as i64).min(mx + w - 1));
        let (py0, py1) = (((ymin as f64 / FIX).ceil() as i64).max(my), ((ymax as f64 / FIX).floor() as i64).min(my + h - 1));
        for py in py0..=py1 {
            for px in px0..=px1 {
                let q = (px * f, py * f);
                let inside = edge(p[1], p[2], q) + biases[0] >= 0 && edge(p[2], p[0], q) + biases[1] >= 0 && edge(p[0], p[1], q) + biases[2] >= 0;
                if inside {
                    self.mask[((py - my) * w + (px - mx)) as usize] = 1;
                }
            }
        }
        Some(back)
    }

    /// Averages each pixel's samples.
    pub fn resolve(&self) -> Frame {
        let (w, h, k) = (self.width, self.height, self.ss);
        let mut rgb = vec![[0.0f32; 3]; w * h];
        let mut alpha = vec![0.0f32; w * h];
        let inv = 1.0 / (k * k) as f32;
        for y in 0..h {
            for x in 0..w {
                let (mut c, mut n) = ([0.0f32; 3], 0usize);
                for sy in 0..k {
                    for sx in 0..k {
                        let i = (y * k + sy) * w * k + x * k + sx;
                        if self.face[i] != u32::MAX {
                            n += 1;
                            for j in 0..3 {
                                c[j] += self.color[i][j];
                            }
                        }
                    }
                }
                rgb[y * w + x] = [c[0] * inv, c[1] * inv, c[2] * inv];
                alpha[y * w + x] = n as f32 * inv;
            }
        }
        Frame { width: w, height: h, origin: self.origin, rgb, alpha, mask: self.mask.clone() }
    }
}

/// Whether the rasteriser draws triangles on `v`: finite, and within 1e7 pixels of the
/// origin (a triangle with any other vertex is skipped).
pub(crate) fn drawable(v: &ScreenVertex) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite() && v.x.abs() <= 1e7 && v.y.abs() <= 1e7
}

/// The pixels `[x0, y0, x1, y1)` of a `width x height` image that triangles on `sv` can
/// reach: the box of the [`drawable`] vertices, one pixel wider on each side than any
/// sample or pixel centre inside it, cut to the image; empty when none is drawable. A
/// [`Target::window`] of it keeps every sample those triangles cover.
pub fn covered(sv: &[ScreenVertex], width: usize, height: usize) -> [usize; 4] {
    let (lo, hi) = sv.iter().filter(|v| drawable(v)).fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), v| ([lo[0].min(v.x), lo[1].min(v.y)], [hi[0].max(v.x), hi[1].max(v.y)]));
    if lo[0] > hi[0] {
        return [0, 0, 0, 0];
    }
    let span = |lo: f64, hi: f64, n: usize| -> (usize, usize) {
        let a = (lo.floor() - 1.0).clamp(0.0, n as f64) as usize;
        let b = (hi.floor() + 2.0).clamp(0.0, n as f64) as usize;
        (a, b.max(a))
    };
    let ((x0, x1), (y0, y1)) = (span(lo[0], hi[0], width), span(lo[1], hi[1], height));
    [x0, y0, x1, y1]
}

/// Twice the signed area of (a, b, p); positive when p is on the inner side of a -> b for
/// triangles of positive orientation.
#[inline]
fn edge(a: (i64, i64), b: (i64, i64), p: (i64, i64)) -> i64 {
    (p.0 - a.0) * (b.1 - a.1) - (p.1 - a.1) * (b.0 - a.0)
}
