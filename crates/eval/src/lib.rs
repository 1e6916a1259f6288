//! # wildhand-eval
//!
//! The benchmarks' metrics: 3D errors after root alignment (the wrist, or STB's palm
//! centre, in slot 0), after centroid alignment (for fingertip-only sets) or after a
//! similarity Procrustes fit (PA-MPJPE, as FreiHAND reports it); PCK curves and their
//! area (normalised trapezoid over a range: Zimmermann's STB protocol is 20-50 mm); 2D
//! errors and PCK; curve files and PCK plots (SVG always, PNG when a TrueType font is
//! found).
#![deny(missing_docs)]

pub mod files;
pub mod freihand;
pub mod ho3d;
pub mod plot;

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A reference curve file that is not two or three columns of numbers.
    #[error("line {line}: {message}")]
    Curve {
        /// The 1-based line.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A predictions, truth or curve file that cannot be read or is malformed.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A plot could not be drawn.
    #[error("cannot draw the plot: {0}")]
    Plot(String),
    /// From the model crate (writing files).
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

use serde::Serialize;
use wildhand_model::linalg::symmetric_eigen;

/// How predictions and ground truth are aligned before 3D errors are taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    /// Subtract slot 0 (the root) from both.
    Root,
    /// Subtract the centroid of the visible keypoints from both.
    Centroid,
    /// No alignment.
    None,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Per-keypoint 3D errors in millimetres (metres in), over the visible keypoints, after
/// alignment. With [`Align::Root`] the root itself counts, with error 0, as in the paper's
/// curves.
pub fn errors3d(pred: &[[f64; 3]], gt: &[[f64; 3]], visible: &[bool], align: Align) -> Vec<f64> {
    let (idx, op, og) = origins(pred, gt, visible, align);
    idx.iter().map(|&i| 1000.0 * norm(sub(sub(pred[i], op), sub(gt[i], og)))).collect()
}

/// The mean 2D keypoint error, pixels: the mean distance between matching points.
pub fn mean_error2d(pred: &[[f64; 2]], gt: &[[f64; 2]]) -> f64 {
    let n = pred.len().min(gt.len());
    pred.iter().zip(gt).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).sum::<f64>() / n.max(1) as f64
}

/// The mean root-aligned 3D error in millimetres (metres in) over every keypoint but the
/// root, which alignment makes exact.
pub fn mean_root_aligned_mm(pred: &[[f64; 3]], gt: &[[f64; 3]]) -> f64 {
    let e = errors3d(pred, gt, &vec![true; pred.len().min(gt.len())], Align::Root);
    e.iter().skip(1).sum::<f64>() / e.len().saturating_sub(1).max(1) as f64
}

/// `pred` and `gt` as [`errors3d`] compares them: each less its alignment origin (metres).
pub fn aligned(pred: &[[f64; 3]], gt: &[[f64; 3]], visible: &[bool], align: Align) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (_, op, og) = origins(pred, gt, visible, align);
    (pred.iter().map(|&p| sub(p, op)).collect(), gt.iter().map(|&g| sub(g, og)).collect())
}

/// The visible slots, and the points `align` takes from the prediction and the truth.
fn origins(pred: &[[f64; 3]], gt: &[[f64; 3]], visible: &[bool], align: Align) -> (Vec<usize>, [f64; 3], [f64; 3]) {
    let idx: Vec<usize> = (0..gt.len().min(pred.len())).filter(|&i| visible.get(i).copied().unwrap_or(false)).collect();
    let (op, og) = match align {
        Align::Root => (pred[0], gt[0]),
        Align::Centroid => {
            let n = idx.len().max(1) as f64;
            let c = |v: &[[f64; 3]]| idx.iter().fold([0.0; 3], |a, &i| [a[0] + v[i][0] / n, a[1] + v[i][1] / n, a[2] + v[i][2] / n]);
            (c(pred), c(gt))
        }
        Align::None => ([0.0; 3], [0.0; 3]),
    };
    (idx, op, og)
}

/// `pred` after the similarity transform (scale, rotation, translation) that best fits it to
/// `gt` in least squares (Horn's quaternion method), over the visible keypoints.
pub fn procrustes(pred: &[[f64; 3]], gt: &[[f64; 3]], visible: &[bool]) -> Vec<[f64; 3]> {
    let idx: Vec<usize> = (0..gt.len().min(pred.len())).filter(|&i| visible.get(i).copied().unwrap_or(false)).collect();
    if idx.len() < 3 {
        return pred.to_vec();
    }
    let n = idx.len() as f64;
    let c = |v: &[[f64; 3]]| idx.iter().fold([0.0; 3], |a, &i| [a[0] + v[i][0] / n, a[1] + v[i][1] / n, a[2] + v[i][2] / n]);
    let (cp, cg) = (c(pred), c(gt));
    let mut s = [[0.0; 3]; 3];
    let mut pp = 0.0;
    for &i in &idx {
        let (a, b) = (sub(pred[i], cp), sub(gt[i], cg));
        pp += a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        for r in 0..3 {
            for q in 0..3 {
                s[r][q] += a[r] * b[q];
            }
        }
    }
    let (sxx, sxy, sxz, syx, syy, syz, szx, szy, szz) = (s[0][0], s[0][1], s[0][2], s[1][0], s[1][1], s[1][2], s[2][0], s[2][1], s[2][2]);
    let nmat = [
        sxx + syy + szz,
        syz - szy,
        szx - sxz,
        sxy - syx,
        syz - szy,
        sxx - syy - szz,
        sxy + syx,
        szx + sxz,
        szx - sxz,
        sxy + syx,
        -sxx + syy - szz,
        syz + szy,
        sxy - syx,
        szx + sxz,
        syz + szy,
        -sxx - syy + szz,
    ];
    let (_, vecs) = symmetric_eigen(4, &nmat);
    let (w, x, y, z) = (vecs[0], vecs[1], vecs[2], vecs[3]);
    let r = [
        [w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ];
    let rot = |a: [f64; 3]| [r[0][0] * a[0] + r[0][1] * a[1] + r[0][2] * a[2], r[1][0] * a[0] + r[1][1] * a[1] + r[1][2] * a[2], r[2][0] * a[0] + r[2][1] * a[1] + r[2][2] * a[2]];
    let dot: f64 = idx
        .iter()
        .map(|&i| {
            let (a, b) = (rot(sub(pred[i], cp)), sub(gt[i], cg));
            a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        })
        .sum();
    let scale = if pp > 0.0 { dot / pp } else { 1.0 };
    pred.iter()
        .map(|&p| {
            let q = rot(sub(p, cp));
            [cg[0] + scale * q[0], cg[1] + scale * q[1], cg[2] + scale * q[2]]
        })
        .collect()
}

/// The fraction of errors at or below each threshold.
pub fn pck(errors: &[f64], thresholds: &[f64]) -> Vec<f64> {
    let n = errors.len().max(1) as f64;
    thresholds.iter().map(|&t| errors.iter().filter(|&&e| e <= t).count() as f64 / n).collect()
}

/// The area under a PCK curve over `[lo, hi]`, normalised by the range: the trapezoid rule
/// on the curve's own points, linearly interpolated at the range's ends.
pub fn auc(thresholds: &[f64], pck: &[f64], lo: f64, hi: f64) -> f64 {
    if thresholds.len() < 2 || hi <= lo {
        return f64::NAN;
    }
    let at = |x: f64| -> f64 {
        let i = thresholds.partition_point(|&t| t < x).clamp(1, thresholds.len() - 1);
        let (t0, t1, p0, p1) = (thresholds[i - 1], thresholds[i], pck[i - 1], pck[i]);
        if t1 == t0 { p1 } else { p0 + (p1 - p0) * ((x - t0) / (t1 - t0)).clamp(0.0, 1.0) }
    };
    let mut xs = vec![lo];
    xs.extend(thresholds.iter().copied().filter(|&t| t > lo && t < hi));
    xs.push(hi);
    xs.windows(2).map(|w| (w[1] - w[0]) * (at(w[0]) + at(w[1])) / 2.0).sum::<f64>() / (hi - lo)
}

/// A PCK curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Curve3d {
    /// Thresholds, mm.
    pub thresholds_mm: Vec<f64>,
    /// PCK at each.
    pub pck: Vec<f64>,
}

/// A 2D PCK curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Curve2d {
    /// Thresholds, px.
    pub thresholds_px: Vec<f64>,
    /// PCK at each.
    pub pck: Vec<f64>,
}

/// `metrics.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// The data set name.
    pub dataset: String,
    /// The split.
    pub split: String,
    /// Samples evaluated.
    pub count: usize,
    /// Mean 3D end-point error (mm) after alignment.
    pub epe3d_mm: Option<f64>,
    /// Area under the 3D PCK curve over `auc3d_range_mm`.
    pub auc3d: Option<f64>,
    /// The AUC's range.
    pub auc3d_range_mm: [f64; 2],
    /// The 3D PCK curve.
    pub pck3d: Option<Curve3d>,
    /// Mean error after a similarity Procrustes fit (mm).
    pub pa_mpjpe_mm: Option<f64>,
    /// Mean 2D end-point error (px).
    pub epe2d_px: Option<f64>,
    /// The 2D PCK curve.
    pub pck2d: Option<Curve2d>,
}

/// One sample to score: ground truth and prediction in the same slots and units.
#[derive(Clone, Debug, Default)]
pub struct Pair {
    /// Ground-truth 3D (metres).
    pub gt3d: Option<Vec<[f64; 3]>>,
    /// Predicted 3D (metres).
    pub pred3d: Option<Vec<[f64; 3]>>,
    /// Ground-truth 2D (px).
    pub gt2d: Option<Vec<[f64; 2]>>,
    /// Predicted 2D (px).
    pub pred2d: Option<Vec<[f64; 2]>>,
    /// Valid slots.
    pub visible: Vec<bool>,
}

/// Settings of an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalOptions {
    /// 3D alignment.
    pub align: Align,
    /// 3D thresholds (mm).
    pub thresholds_mm: Vec<f64>,
    /// AUC range (mm).
    pub auc_range_mm: [f64; 2],
    /// 2D thresholds (px).
    pub thresholds_px: Vec<f64>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { align: Align::Root, thresholds_mm: (0..=50).map(f64::from).collect(), auc_range_mm: [20.0, 50.0], thresholds_px: (0..=30).map(f64::from).collect() }
    }
}

/// Scores predictions.
pub fn evaluate(dataset: &str, split: &str, pairs: &[Pair], opt: &EvalOptions) -> Metrics {
    let (mut e3, mut pa, mut e2) = (vec![], vec![], vec![]);
    for p in pairs {
        if let (Some(g), Some(q)) = (&p.gt3d, &p.pred3d) {
            e3.extend(errors3d(q, g, &p.visible, opt.align));
            let aligned = procrustes(q, g, &p.visible);
            pa.extend(errors3d(&aligned, g, &p.visible, Align::None));
        }
        if let (Some(g), Some(q)) = (&p.gt2d, &p.pred2d) {
            for i in 0..g.len().min(q.len()) {
                if p.visible.get(i).copied().unwrap_or(false) {
                    e2.push(((g[i][0] - q[i][0]).powi(2) + (g[i][1] - q[i][1]).powi(2)).sqrt());
                }
            }
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let p3 = (!e3.is_empty()).then(|| Curve3d { thresholds_mm: opt.thresholds_mm.clone(), pck: pck(&e3, &opt.thresholds_mm) });
    Metrics {
        dataset: dataset.into(),
        split: split.into(),
        count: pairs.len(),
        epe3d_mm: mean(&e3),
        auc3d: p3.as_ref().map(|c| auc(&c.thresholds_mm, &c.pck, opt.auc_range_mm[0], opt.auc_range_mm[1])),
        auc3d_range_mm: opt.auc_range_mm,
        pck3d: p3,
        pa_mpjpe_mm: mean(&pa),
        epe2d_px: mean(&e2),
        pck2d: (!e2.is_empty()).then(|| Curve2d { thresholds_px: opt.thresholds_px.clone(), pck: pck(&e2, &opt.thresholds_px) }),
    }
}

/// A curve from the paper's reference files: one value per line (PCK at threshold
/// `k * step`), or two or three columns (threshold, PCK[, PCK]: the last is used), separated
/// by spaces or commas.
pub fn read_reference(text: &str, step: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut t, mut p) = (vec![], vec![]);
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v: Vec<f64> =
            line.split([' ', ',', '\t', ';']).filter(|s| !s.is_empty()).map(|s| s.parse::<f64>()).collect::<Result<_, _>>().map_err(|_| Error::Curve { line: n + 1, message: "not numbers".into() })?;
        match v.len() {
            1 => {
                t.push(t.len() as f64 * step);
                p.push(v[0]);
            }
            2 | 3 => {
                t.push(v[0]);
                p.push(v[v.len() - 1]);
            }
            k => return Err(Error::Curve { line: n + 1, message: format!("{k} columns (one, two or three)") }),
        }
    }
    Ok((t, p))
}
