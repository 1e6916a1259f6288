//! FreiHAND's evaluation, exactly as the official `eval.py` of lmb-freiburg/freihand scores
//! a submission (its definitions re-implemented, not its code):
//!
//! - **Alignment with scale** (`align_w_scale`): both point sets are centred on their
//!   centroids (not the root) and divided by their Frobenius norms plus 1e-8; the orthogonal
//!   Procrustes problem is solved with reflections allowed (as
//!   `scipy.linalg.orthogonal_procrustes`: `R = U V^T` of `svd(A^T B)`, scale the sum of the
//!   singular values); the prediction is rotated by `R^T`, scaled and mapped back into the
//!   ground truth's units and place. Keypoints and mesh are aligned separately when the
//!   shape "is MANO": as the official script decides it, once, from the first sample, when
//!   the predicted mesh has the ground truth's vertex count (778 for MANO, 804 for a
//!   data set of the built-in hand). Otherwise the mesh errors are reported as the official
//!   -1.0, written -100 in cm (its `*= 100`), and the
//!   F-scores use the mesh moved by the keypoints' transform, as the official
//!   `align_by_trafo` does (which centres the mesh on its own mean and does not divide by
//!   the keypoints' norm: that quirk is kept, since it is what the published numbers used).
//! - **Errors and curves** (`EvalUtil.get_measures(0, 0.05, 100)`): per keypoint (or
//!   vertex) the mean and median distance over samples and the PCK curve over 100
//!   thresholds from 0 to 5 cm, its area by the trapezoid rule normalised by the range;
//!   then each averaged over keypoints.
//! - **F-scores** at 5 and 15 mm, per sample, then averaged: precision and recall from
//!   nearest-neighbour distances between the aligned predicted and true vertices as point
//!   clouds (strictly below the threshold), `F = 2 P R / (P + R)`.

use serde::{Deserialize, Serialize};
use wildhand_model::linalg::symmetric_eigen;

type P3 = [f64; 3];

/// The official prediction file, `pred.json`: `[xyz_list, verts_list]`, per sample 21
/// keypoints and the mesh's vertices, metres, in the camera's frame, FreiHAND's keypoint
/// order (which is ours: OpenPose's).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PredFile(pub Vec<Vec<P3>>, pub Vec<Vec<P3>>);

/// The transform of `align_w_scale(gt, pred, return_trafo=True)`: `R`, `s`, `s1` (the
/// ground truth's norm) and `t1 - t2` (the centroids' difference).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trafo {
    /// The orthogonal matrix R (row-major; a reflection is allowed).
    pub r: [[f64; 3]; 3],
    /// The Procrustes scale (the sum of singular values).
    pub s: f64,
    /// The ground truth's Frobenius norm about its centroid, plus 1e-8.
    pub s1: f64,
    /// The ground truth's centroid minus the prediction's.
    pub t: P3,
}

fn mean(v: &[P3]) -> P3 {
    let n = v.len().max(1) as f64;
    v.iter().fold([0.0; 3], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n])
}

fn frob(v: &[P3]) -> f64 {
    v.iter().map(|p| p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sum::<f64>().sqrt()
}

fn mul_t(p: &P3, r: &[[f64; 3]; 3]) -> P3 {
    // p R^T: row vector times the transpose.
    [r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2], r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2], r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2]]
}

/// `scipy.linalg.orthogonal_procrustes(a, b)`: the orthogonal R minimising `|a R - b|_F`
/// (reflections allowed) and the sum of the singular values of `a^T b`.
pub fn orthogonal_procrustes(a: &[P3], b: &[P3]) -> ([[f64; 3]; 3], f64) {
    // M = a^T b; R = U V^T from M = U S V^T, computed as M V S^-1 V^T with V and S from the
    // eigen-decomposition of M^T M.
    let mut m = [[0.0; 3]; 3];
    for (p, q) in a.iter().zip(b) {
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += p[i] * q[j];
            }
        }
    }
    let mut mtm = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            mtm[3 * i + j] = (0..3).map(|k| m[k][i] * m[k][j]).sum();
        }
    }
    let (vals, vecs) = symmetric_eigen(3, &mtm);
    let sing: Vec<f64> = vals.iter().map(|&l| l.max(0.0).sqrt()).collect();
    let v = |k: usize| [vecs[3 * k], vecs[3 * k + 1], vecs[3 * k + 2]];
    // U's columns u_k = M v_k / s_k; a missing one (rank 2) completes the basis.
    let mv = |x: P3| [m[0][0] * x[0] + m[0][1] * x[1] + m[0][2] * x[2], m[1][0] * x[0] + m[1][1] * x[1] + m[1][2] * x[2], m[2][0] * x[0] + m[2][1] * x[1] + m[2][2] * x[2]];
    let scale = sing[0].max(1e-300);
    let mut u: Vec<P3> = vec![];
    for k in 0..3 {
        if sing[k] > 1e-12 * scale {
            let w = mv(v(k));
            u.push([w[0] / sing[k], w[1] / sing[k], w[2] / sing[k]]);
        } else if u.len() == 2 {
            let (x, y) = (u[0], u[1]);
            // The completion's sign is free (its singular value is zero); take det(U V^T) = +1.
            let c = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]];
            let (v0, v1, v2) = (v(0), v(1), v(2));
            let det_v = v0[0] * (v1[1] * v2[2] - v1[2] * v2[1]) - v0[1] * (v1[0] * v2[2] - v1[2] * v2[0]) + v0[2] * (v1[0] * v2[1] - v1[1] * v2[0]);
            u.push(if det_v < 0.0 { [-c[0], -c[1], -c[2]] } else { c });
        } else {
            u.push([(k == 0) as u8 as f64, (k == 1) as u8 as f64, (k == 2) as u8 as f64]);
        }
    }
    let mut r = [[0.0; 3]; 3];
    for (k, uk) in u.iter().enumerate() {
        let vk = v(k);
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] += uk[i] * vk[j];
            }
        }
    }
    (r, sing.iter().sum())
}

/// `align_w_scale(gt, pred)`: the prediction aligned to the ground truth, and the transform.
pub fn align_w_scale(gt: &[P3], pred: &[P3]) -> (Vec<P3>, Trafo) {
    let (t1, t2) = (mean(gt), mean(pred));
    let a: Vec<P3> = gt.iter().map(|p| [p[0] - t1[0], p[1] - t1[1], p[2] - t1[2]]).collect();
    let b: Vec<P3> = pred.iter().map(|p| [p[0] - t2[0], p[1] - t2[1], p[2] - t2[2]]).collect();
    let s1 = frob(&a) + 1e-8;
    let s2 = frob(&b) + 1e-8;
    let a: Vec<P3> = a.iter().map(|p| [p[0] / s1, p[1] / s1, p[2] / s1]).collect();
    let b: Vec<P3> = b.iter().map(|p| [p[0] / s2, p[1] / s2, p[2] / s2]).collect();
    let (r, s) = orthogonal_procrustes(&a, &b);
    let out = b
        .iter()
        .map(|p| {
            let q = mul_t(p, &r);
            [q[0] * s * s1 + t1[0], q[1] * s * s1 + t1[1], q[2] * s * s1 + t1[2]]
        })
        .collect();
    (out, Trafo { r, s, s1, t: [t1[0] - t2[0], t1[1] - t2[1], t1[2] - t2[2]] })
}

/// `align_by_trafo(mesh, trafo)`: `(mesh - mean(mesh)) R^T s s1 + (t1 - t2) + mean(mesh)`.
pub fn align_by_trafo(mesh: &[P3], t: &Trafo) -> Vec<P3> {
    let c = mean(mesh);
    mesh.iter()
        .map(|p| {
            let q = mul_t(&[p[0] - c[0], p[1] - c[1], p[2] - c[2]], &t.r);
            [q[0] * t.s * t.s1 + t.t[0] + c[0], q[1] * t.s * t.s1 + t.t[1] + c[1], q[2] * t.s * t.s1 + t.t[2] + c[2]]
        })
        .collect()
}

/// MANO's vertex count (FreiHAND's ground-truth meshes have it; whether a prediction's
/// shape is MANO's is decided against the ground truth's count, see [`shape_is_mano`]).
pub const MANO_VERTICES: usize = 778;

/// Per point, distances over samples: `EvalUtil`'s store.
#[derive(Clone, Debug, Default)]
pub struct Errors {
    per_point: Vec<Vec<f64>>,
}

impl Errors {
    /// Adds one sample's point-wise distances.
    pub fn feed(&mut self, gt: &[P3], pred: &[P3]) {
        if self.per_point.len() < gt.len() {
            self.per_point.resize(gt.len(), vec![]);
        }
        for (i, (g, p)) in gt.iter().zip(pred).enumerate() {
            self.per_point[i].push(((g[0] - p[0]).powi(2) + (g[1] - p[1]).powi(2) + (g[2] - p[2]).powi(2)).sqrt());
        }
    }

    /// `get_measures(lo, hi, steps)`: mean and median error (metres, averaged over points),
    /// the normalised AUC, the mean PCK curve and its thresholds (`linspace(lo, hi, steps)`).
    pub fn measures(&self, lo: f64, hi: f64, steps: usize) -> Measures {
        let th: Vec<f64> = (0..steps).map(|i| if steps > 1 { lo + (hi - lo) * i as f64 / (steps - 1) as f64 } else { lo }).collect();
        let trapz = |y: &[f64]| th.windows(2).zip(y.windows(2)).map(|(x, y)| (x[1] - x[0]) * (y[0] + y[1]) / 2.0).sum::<f64>();
        let norm = trapz(&vec![1.0; th.len()]);
        let (mut means, mut medians, mut aucs, mut curves) = (vec![], vec![], vec![], vec![]);
        for d in self.per_point.iter().filter(|d| !d.is_empty()) {
            let n = d.len() as f64;
            means.push(d.iter().sum::<f64>() / n);
            let mut s = d.clone();
            s.sort_by(f64::total_cmp);
            medians.push(if s.len() % 2 == 1 { s[s.len() / 2] } else { (s[s.len() / 2 - 1] + s[s.len() / 2]) / 2.0 });
            let curve: Vec<f64> = th.iter().map(|&t| d.iter().filter(|&&e| e <= t).count() as f64 / n).collect();
            aucs.push(if norm > 0.0 { trapz(&curve) / norm } else { 0.0 });
            curves.push(curve);
        }
        let avg = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let curve = (0..th.len()).map(|i| avg(&curves.iter().map(|c| c[i]).collect::<Vec<_>>())).collect();
        Measures { mean: avg(&means), median: avg(&medians), auc: avg(&aucs), curve, thresholds: th }
    }
}

/// What `get_measures` returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Measures {
    /// The mean error (metres), averaged over points.
    pub mean: f64,
    /// The median error (metres), averaged over points.
    pub median: f64,
    /// The normalised area under the PCK curve.
    pub auc: f64,
    /// The PCK curve, averaged over points.
    pub curve: Vec<f64>,
    /// Its thresholds (metres).
    pub thresholds: Vec<f64>,
}

/// `calculate_fscore(gt, pred, th)`: F-score, precision and recall of two point clouds.
pub fn fscore(gt: &[P3], pred: &[P3], th: f64) -> (f64, f64, f64) {
    if gt.is_empty() || pred.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let nearest = |p: &P3, cloud: &[P3]| cloud.iter().map(|q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).fold(f64::INFINITY, f64::min).sqrt();
    // As the official code names them: recall over the predicted points, precision over the true.
    let recall = pred.iter().filter(|p| nearest(p, gt) < th).count() as f64 / pred.len() as f64;
    let precision = gt.iter().filter(|p| nearest(p, pred) < th).count() as f64 / gt.len() as f64;
    let f = if recall + precision > 0.0 { 2.0 * recall * precision / (recall + precision) } else { 0.0 };
    (f, precision, recall)
}

/// One sample: true keypoints and vertices, predicted keypoints and vertices (metres).
pub struct Sample<'a> {
    /// True keypoints.
    pub xyz: &'a [P3],
    /// True vertices.
    pub verts: &'a [P3],
    /// Predicted keypoints.
    pub xyz_pred: &'a [P3],
    /// Predicted vertices.
    pub verts_pred: &'a [P3],
}

/// The official scores, with the keys the papers report (cm as the official script prints,
/// mm as papers quote PA-MPJPE and PA-MPVPE).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scores {
    /// Samples scored.
    pub count: usize,
    /// Mean keypoint error without alignment, cm.
    pub xyz_mean3d_cm: f64,
    /// Keypoint AUC without alignment (0 to 5 cm).
    pub xyz_auc3d: f64,
    /// Mean keypoint error after alignment with scale, cm.
    pub xyz_al_mean3d_cm: f64,
    /// Keypoint AUC after alignment.
    pub xyz_al_auc3d: f64,
    /// Mean vertex error without alignment, cm.
    pub mesh_mean3d_cm: f64,
    /// Vertex AUC without alignment.
    pub mesh_auc3d: f64,
    /// Mean vertex error after alignment, cm.
    pub mesh_al_mean3d_cm: f64,
    /// Vertex AUC after alignment.
    pub mesh_al_auc3d: f64,
    /// F-score at 5 mm (aligned meshes), averaged over samples.
    pub f_score_5mm: f64,
    /// F-score at 15 mm.
    pub f_score_15mm: f64,
    /// `xyz_al_mean3d` in mm: PA-MPJPE as papers report it.
    pub pa_mpjpe_mm: f64,
    /// `mesh_al_mean3d` in mm: PA-MPVPE (none when the mesh is not scored).
    pub pa_mpvpe_mm: Option<f64>,
    /// Whether the mesh was scored: the shape is MANO's by the official rule
    /// ([`shape_is_mano`]); otherwise the mesh's mean errors are the official -100 and its
    /// AUCs -1.
    pub shape_is_mano: bool,
    /// The aligned keypoints' PCK curve (0 to 5 cm, 100 thresholds).
    pub pck_al_curve: Vec<f64>,
    /// Its thresholds, metres.
    pub thresholds_m: Vec<f64>,
}

/// Whether the official evaluator treats the predicted shape as MANO's: the first
/// sample's predicted mesh has the ground truth's vertex count.
pub fn shape_is_mano(samples: &[Sample<'_>]) -> bool {
    samples.first().is_some_and(|s| !s.verts.is_empty() && s.verts_pred.len() == s.verts.len())
}

/// Scores samples as the official evaluator does.
pub fn score(samples: &[Sample<'_>]) -> Scores {
    let (mut xyz, mut xyz_al, mut mesh, mut mesh_al) = (Errors::default(), Errors::default(), Errors::default(), Errors::default());
    let (mut f5, mut f15) = (vec![], vec![]);
    let mano = shape_is_mano(samples);
    for s in samples {
        xyz.feed(s.xyz, s.xyz_pred);
        let (xyz_aligned, trafo) = align_w_scale(s.xyz, s.xyz_pred);
        let verts_aligned = if mano { align_w_scale(s.verts, s.verts_pred).0 } else { align_by_trafo(s.verts_pred, &trafo) };
        xyz_al.feed(s.xyz, &xyz_aligned);
        if mano {
            mesh.feed(s.verts, s.verts_pred);
            mesh_al.feed(s.verts, &verts_aligned);
        }
        f5.push(fscore(s.verts, &verts_aligned, 0.005).0);
        f15.push(fscore(s.verts, &verts_aligned, 0.015).0);
    }
    let (a, b) = (xyz.measures(0.0, 0.05, 100), xyz_al.measures(0.0, 0.05, 100));
    // The official script's -1.0 for the mesh's errors when the shape is not MANO, which
    // its `*= 100` writes as -100 (cm).
    let unscored = Measures { mean: -1.0, median: -1.0, auc: -1.0, curve: vec![], thresholds: vec![] };
    let (c, d) = if mano { (mesh.measures(0.0, 0.05, 100), mesh_al.measures(0.0, 0.05, 100)) } else { (unscored.clone(), unscored) };
    let avg = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    Scores {
        count: samples.len(),
        xyz_mean3d_cm: a.mean * 100.0,
        xyz_auc3d: a.auc,
        xyz_al_mean3d_cm: b.mean * 100.0,
        xyz_al_auc3d: b.auc,
        mesh_mean3d_cm: c.mean * 100.0,
        mesh_auc3d: c.auc,
        mesh_al_mean3d_cm: d.mean * 100.0,
        mesh_al_auc3d: d.auc,
        f_score_5mm: avg(&f5),
        f_score_15mm: avg(&f15),
        pa_mpjpe_mm: b.mean * 1000.0,
        pa_mpvpe_mm: mano.then_some(d.mean * 1000.0),
        shape_is_mano: mano,
        pck_al_curve: b.curve,
        thresholds_m: b.thresholds,
    }
}
