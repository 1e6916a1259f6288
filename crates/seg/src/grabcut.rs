//! GrabCut (Rother, Kolmogorov and Blake, SIGGRAPH 2004) as OpenCV's `grabCut` implements
//! it with `GC_INIT_WITH_MASK`: two 5-component full-covariance RGB Gaussian mixtures,
//! initialised by k-means++; each iteration assigns pixels to components, re-learns the
//! mixtures and cuts an 8-connected graph (gamma = 50, beta from the mean squared colour
//! difference of neighbours, lambda = 9 gamma for fixed labels). Sure labels stay; probable
//! ones are re-decided.

use crate::maxflow::GridGraph;
use image::RgbImage;
use wildhand_model::rng::SplitMix64;

/// Pixel labels, with OpenCV's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Label {
    /// Sure background (`GC_BGD`).
    Bgd = 0,
    /// Sure foreground (`GC_FGD`).
    Fgd = 1,
    /// Probable background (`GC_PR_BGD`).
    PrBgd = 2,
    /// Probable foreground (`GC_PR_FGD`).
    PrFgd = 3,
}

/// Whether a label value is (sure or probable) foreground.
pub fn is_foreground(l: u8) -> bool {
    l == Label::Fgd as u8 || l == Label::PrFgd as u8
}

/// GrabCut settings (OpenCV's values by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrabCutOptions {
    /// Iterations (the paper's release uses 5).
    pub iterations: usize,
    /// Smoothness weight gamma.
    pub gamma: f64,
    /// k-means iterations when initialising the mixtures.
    pub kmeans_iterations: usize,
    /// Seed of the k-means++ initialisation.
    pub seed: u64,
}

impl Default for GrabCutOptions {
    fn default() -> Self {
        GrabCutOptions { iterations: 5, gamma: 50.0, kmeans_iterations: 10, seed: 0 }
    }
}

/// Errors of GrabCut.
#[derive(Debug, thiserror::Error)]
pub enum GrabCutError {
    /// The mask does not match the image.
    #[error("the mask has {0} values, the image {1} pixels")]
    Size(usize, usize),
    /// A label outside 0..=3.
    #[error("mask value {0} is not a GrabCut label (0..=3)")]
    BadLabel(u8),
    /// No background or no foreground pixel to learn from.
    #[error("the seed mask has no {0} pixels to learn a colour model from")]
    Empty(&'static str),
}

const K: usize = 5;

/// A Gaussian mixture over RGB.
#[derive(Clone, Debug, Default)]
struct Gmm {
    coef: [f64; K],
    mean: [[f64; 3]; K],
    inv: [[f64; 9]; K],
    norm: [f64; K], // 1 / sqrt(det)
    sums: [[f64; 3]; K],
    prods: [[f64; 9]; K],
    counts: [usize; K],
}

impl Gmm {
    fn begin(&mut self) {
        self.sums = [[0.0; 3]; K];
        self.prods = [[0.0; 9]; K];
        self.counts = [0; K];
    }
    fn add(&mut self, k: usize, c: &[f64; 3]) {
        for i in 0..3 {
            self.sums[k][i] += c[i];
            for j in 0..3 {
                self.prods[k][i * 3 + j] += c[i] * c[j];
            }
        }
        self.counts[k] += 1;
    }
    fn end(&mut self) {
        let total: usize = self.counts.iter().sum();
        for k in 0..K {
            let n = self.counts[k];
            if n == 0 {
                self.coef[k] = 0.0;
                continue;
            }
            self.coef[k] = n as f64 / total as f64;
            let m = [self.sums[k][0] / n as f64, self.sums[k][1] / n as f64, self.sums[k][2] / n as f64];
            self.mean[k] = m;
            let mut c = [0.0; 9];
            for i in 0..3 {
                for j in 0..3 {
                    c[i * 3 + j] = self.prods[k][i * 3 + j] / n as f64 - m[i] * m[j];
                }
            }
            let mut det = det3(&c);
            if det <= f64::EPSILON {
                // OpenCV adds white noise to a singular covariance.
                for i in 0..3 {
                    c[i * 4] += 0.01;
                }
                det = det3(&c);
            }
            self.inv[k] = inverse3(&c, det);
            self.norm[k] = 1.0 / det.sqrt();
        }
    }
    #[inline]
    fn component(&self, k: usize, c: &[f64; 3]) -> f64 {
        if self.coef[k] <= 0.0 {
            return 0.0;
        }
        let d = [c[0] - self.mean[k][0], c[1] - self.mean[k][1], c[2] - self.mean[k][2]];
        let v = &self.inv[k];
        let mult = d[0] * (d[0] * v[0] + d[1] * v[3] + d[2] * v[6]) + d[1] * (d[0] * v[1] + d[1] * v[4] + d[2] * v[7]) + d[2] * (d[0] * v[2] + d[1] * v[5] + d[2] * v[8]);
        self.norm[k] * (-0.5 * mult).exp()
    }
    fn prob(&self, c: &[f64; 3]) -> f64 {
        (0..K).map(|k| self.coef[k] * self.component(k, c)).sum()
    }
    fn which(&self, c: &[f64; 3]) -> usize {
        let mut best = (0, 0.0);
        for k in 0..K {
            let p = self.component(k, c);
            if p > best.1 {
                best = (k, p);
            }
        }
        best.0
    }
}

fn det3(c: &[f64; 9]) -> f64 {
    c[0] * (c[4] * c[8] - c[5] * c[7]) - c[1] * (c[3] * c[8] - c[5] * c[6]) + c[2] * (c[3] * c[7] - c[4] * c[6])
}

fn inverse3(c: &[f64; 9], det: f64) -> [f64; 9] {
    let d = 1.0 / det;
    [
        (c[4] * c[8] - c[5] * c[7]) * d,
        (c[2] * c[7] - c[1] * c[8]) * d,
        (c[1] * c[5] - c[2] * c[4]) * d,
        (c[5] * c[6] - c[3] * c[8]) * d,
        (c[0] * c[8] - c[2] * c[6]) * d,
        (c[2] * c[3] - c[0] * c[5]) * d,
        (c[3] * c[7] - c[4] * c[6]) * d,
        (c[1] * c[6] - c[0] * c[7]) * d,
        (c[0] * c[4] - c[1] * c[3]) * d,
    ]
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// k-means++ seeding (three candidates per centre, as OpenCV) and Lloyd iterations;
/// returns each sample's cluster.
fn kmeans(samples: &[[f64; 3]], iterations: usize, rng: &mut SplitMix64) -> Vec<usize> {
    let n = samples.len();
    let mut centres: Vec<[f64; 3]> = vec![samples[(rng.uniform() * n as f64) as usize % n]];
    let mut d2: Vec<f64> = samples.iter().map(|s| dist2(s, &centres[0])).collect();
    while centres.len() < K {
        let total: f64 = d2.iter().sum();
        let mut best: Option<(f64, usize)> = None;
        for _ in 0..3 {
            let mut r = rng.uniform() * total;
            let mut pick = n - 1;
            for (i, &d) in d2.iter().enumerate() {
                r -= d;
                if r <= 0.0 {
                    pick = i;
                    break;
                }
            }
            let pot: f64 = samples.iter().zip(&d2).map(|(s, &d)| d.min(dist2(s, &samples[pick]))).sum();
            if best.is_none_or(|(p, _)| pot < p) {
                best = Some((pot, pick));
            }
        }
        let c = samples[best.map_or(0, |b| b.1)];
        for (d, s) in d2.iter_mut().zip(samples) {
            *d = d.min(dist2(s, &c));
        }
        centres.push(c);
    }
    let mut labels = vec![0usize; n];
    for _ in 0..iterations.max(1) {
        for (l, s) in labels.iter_mut().zip(samples) {
            *l = (0..K).min_by(|&a, &b| dist2(s, &centres[a]).total_cmp(&dist2(s, &centres[b]))).unwrap_or(0);
        }
        let mut sums = [[0.0; 3]; K];
        let mut counts = [0usize; K];
        for (&l, s) in labels.iter().zip(samples) {
            for j in 0..3 {
                sums[l][j] += s[j];
            }
            counts[l] += 1;
        }
        for k in 0..K {
            if counts[k] > 0 {
                centres[k] = [sums[k][0] / counts[k] as f64, sums[k][1] / counts[k] as f64, sums[k][2] / counts[k] as f64];
            }
        }
    }
    labels
}

/// Runs GrabCut on `img` with `mask` (labels, row-major, one per pixel) as the initial
/// labelling, updating the probable labels in place.
pub fn grabcut(img: &RgbImage, mask: &mut [u8], opt: &GrabCutOptions) -> Result<(), GrabCutError> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let n = w * h;
    if mask.len() != n {
        return Err(GrabCutError::Size(mask.len(), n));
    }
    if let Some(&b) = mask.iter().find(|&&l| l > 3) {
        return Err(GrabCutError::BadLabel(b));
    }
    let colors: Vec<[f64; 3]> = img.pixels().map(|p| [p.0[0] as f64, p.0[1] as f64, p.0[2] as f64]).collect();
    // Initial mixtures from k-means on each side.
    let mut rng = SplitMix64::new(opt.seed);
    let (mut bgd, mut fgd) = (Gmm::default(), Gmm::default());
    for (gmm, fg, name) in [(&mut bgd, false, "background"), (&mut fgd, true, "foreground")] {
        let idx: Vec<usize> = (0..n).filter(|&i| is_foreground(mask[i]) == fg).collect();
        if idx.is_empty() {
            return Err(GrabCutError::Empty(name));
        }
        let samples: Vec<[f64; 3]> = idx.iter().map(|&i| colors[i]).collect();
        let labels = kmeans(&samples, opt.kmeans_iterations, &mut rng);
        gmm.begin();
        for (s, l) in samples.iter().zip(labels) {
            gmm.add(l, s);
        }
        gmm.end();
    }
    if opt.iterations == 0 {
        return Ok(());
    }
    // beta = 1 / (2 <|z_m - z_n|^2>) over the 8-neighbour pairs.
    let (mut sum, mut count) = (0.0, 0usize);
    let nbrs: [(i64, i64, f64); 4] = [(-1, 0, 1.0), (-1, -1, std::f64::consts::FRAC_1_SQRT_2), (0, -1, 1.0), (1, -1, std::f64::consts::FRAC_1_SQRT_2)];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            for &(dx, dy, _) in &nbrs {
                let (nx, ny) = (x + dx, y + dy);
                if nx >= 0 && ny >= 0 && nx < w as i64 {
                    sum += dist2(&colors[(y * w as i64 + x) as usize], &colors[(ny * w as i64 + nx) as usize]);
                    count += 1;
                }
            }
        }
    }
    let beta = if sum <= f64::EPSILON || count == 0 { 0.0 } else { 1.0 / (2.0 * sum / count as f64) };
    let lambda = 9.0 * opt.gamma;
    // Direction indices in the grid graph for (-1,0), (-1,-1), (0,-1), (1,-1) and back.
    let dir_of = |dx: i64, dy: i64| crate::maxflow::DIRS.iter().position(|&(a, b)| a as i64 == dx && b as i64 == dy).unwrap_or(0);
    let dirs: Vec<(usize, usize)> = nbrs.iter().map(|&(dx, dy, _)| (dir_of(dx, dy), dir_of(-dx, -dy))).collect();
    let mut weights = vec![[0.0f64; 4]; n];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let i = (y * w as i64 + x) as usize;
            for (k, &(dx, dy, f)) in nbrs.iter().enumerate() {
                let (nx, ny) = (x + dx, y + dy);
                if nx >= 0 && ny >= 0 && nx < w as i64 {
                    let j = (ny * w as i64 + nx) as usize;
                    weights[i][k] = opt.gamma * f * (-beta * dist2(&colors[i], &colors[j])).exp();
                }
            }
        }
    }
    let mut comp = vec![0usize; n];
    for _ in 0..opt.iterations {
        // Assign components, then learn the mixtures from them.
        bgd.begin();
        fgd.begin();
        let (b0, f0) = (bgd.clone(), fgd.clone());
        for i in 0..n {
            let (g, model) = if is_foreground(mask[i]) { (&mut fgd, &f0) } else { (&mut bgd, &b0) };
            comp[i] = model.which(&colors[i]);
            g.add(comp[i], &colors[i]);
        }
        bgd.end();
        fgd.end();
        // The graph: t-links from the mixtures (or lambda for sure labels), n-links.
        let mut g = GridGraph::new(w, h);
        for i in 0..n {
            let (from_source, to_sink) = match mask[i] {
                0 => (0.0, lambda),
                1 => (lambda, 0.0),
                _ => (-(bgd.prob(&colors[i]).max(1e-300)).ln(), -(fgd.prob(&colors[i]).max(1e-300)).ln()),
            };
            g.add_terminal(i, from_source, to_sink);
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (k, &(dx, dy, _)) in nbrs.iter().enumerate() {
                let (nx, ny) = (x + dx, y + dy);
                if nx >= 0 && ny >= 0 && nx < w as i64 {
                    let j = (ny * w as i64 + nx) as usize;
                    g.set_edge(i, dirs[k].0, weights[i][k]);
                    g.set_edge(j, dirs[k].1, weights[i][k]);
                }
            }
        }
        g.maxflow();
        for i in 0..n {
            if mask[i] >= 2 {
                mask[i] = if g.source_side(i) { Label::PrFgd as u8 } else { Label::PrBgd as u8 };
            }
        }
    }
    Ok(())
}
