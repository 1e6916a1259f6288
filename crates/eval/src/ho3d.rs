//! HO3D's evaluation (v2 and v3), exactly as the official `eval.py` of shreyashampali/ho3d
//! scores a `pred.json` against `evaluation_xyz.json` and `evaluation_verts.json` (its
//! definitions re-implemented, not its code):
//!
//! - **The files.** `pred.json` is `[xyz_list, verts_list]` as FreiHAND's
//!   ([`crate::freihand::PredFile`]), in metres, in HO3D's keypoint order
//!   ([`wildhand_model::keypoints::HO3D_FROM_OPENPOSE`]: MANO's 16 joints, then the tips
//!   thumb to little) and in OpenGL's camera frame (x right, y up, z towards the viewer, so
//!   a hand in front of the camera has z < 0): [`to_submission`] maps our keypoints and
//!   meshes (OpenPose order, OpenCV's frame) there.
//! - **Keypoints**: the error without alignment; after **scale and translation**
//!   (`align_sc_tr`: the prediction scaled so its wrist-to-middle-MCP bone, HO3D keypoints 0
//!   and 4, has the truth's length, then moved so the wrists coincide); and after the
//!   **Procrustes alignment with scale** that FreiHAND's evaluator uses
//!   ([`crate::freihand::align_w_scale`]).
//! - **The mesh** is scored only when the first sample's predicted mesh has as many vertices
//!   as the truth's (`shape_is_mano`, decided once): without alignment, and aligned with
//!   scale on its own; the scores are -1 otherwise, and the official file then writes the
//!   mean error as -100 (-1 times 100): [`Scores::scores_txt`] keeps that.
//! - **F-scores** at 5 and 15 mm, per sample then averaged, of the unaligned and of the
//!   aligned mesh (a mesh of another size aligned by the keypoints' transform).
//! - **Curves**: `get_measures(0, 0.05, 100)`, as FreiHAND's ([`crate::freihand::Errors`]).

use crate::freihand::{Errors, align_by_trafo, align_w_scale, fscore};
use serde::Serialize;
use wildhand_model::keypoints::HO3D_FROM_OPENPOSE;

type P3 = [f64; 3];

/// HO3D's prediction (or ground-truth) keypoints and mesh from ours: keypoints reordered
/// from OpenPose's order into HO3D's, and both taken from OpenCV's camera frame (y down,
/// z forward) into OpenGL's (y and z negated).
pub fn to_submission(keypoints: &[P3], vertices: &[P3]) -> (Vec<P3>, Vec<P3>) {
    let gl = |p: &P3| [p[0], -p[1], -p[2]];
    let mut xyz = vec![[0.0; 3]; keypoints.len()];
    for (k, p) in keypoints.iter().enumerate() {
        xyz[HO3D_FROM_OPENPOSE[k]] = gl(p);
    }
    (xyz, vertices.iter().map(gl).collect())
}

/// `align_sc_tr(gt, pred)`: the prediction scaled so its keypoints 0 to 4 (HO3D's wrist to
/// middle MCP) are as far apart as the truth's (unscaled when that bone has length 0), then
/// translated so its keypoint 0 is the truth's.
pub fn align_sc_tr(gt: &[P3], pred: &[P3]) -> Vec<P3> {
    let len = |v: &[P3]| ((v[4][0] - v[0][0]).powi(2) + (v[4][1] - v[0][1]).powi(2) + (v[4][2] - v[0][2]).powi(2)).sqrt();
    let s = len(pred);
    let k = if s > 0.0 { len(gt) / s } else { len(gt) };
    let root = [pred[0][0] * k, pred[0][1] * k, pred[0][2] * k];
    pred.iter().map(|p| [p[0] * k - root[0] + gt[0][0], p[1] * k - root[1] + gt[0][1], p[2] * k - root[2] + gt[0][2]]).collect()
}

/// One sample, as FreiHAND's: true and predicted keypoints and vertices, here in the
/// submission's order and frame (metres).
pub use crate::freihand::Sample;

/// The official scores, under the names of its `scores.txt` (errors in cm), with the mm
/// figures papers quote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scores {
    /// Samples scored.
    pub count: usize,
    /// Whether the mesh was scored (the first predicted mesh has the truth's vertex count).
    pub shape_is_mano: bool,
    /// Mean keypoint error without alignment, cm.
    pub xyz_mean3d: f64,
    /// Its AUC (0 to 5 cm).
    pub xyz_auc3d: f64,
    /// Mean keypoint error after Procrustes alignment with scale, cm.
    pub xyz_procrustes_al_mean3d: f64,
    /// Its AUC.
    pub xyz_procrustes_al_auc3d: f64,
    /// Mean keypoint error after scale and translation alignment, cm.
    pub xyz_scale_trans_al_mean3d: f64,
    /// Its AUC.
    pub xyz_scale_trans_al_auc3d: f64,
    /// Mean vertex error without alignment, cm (-1 when the mesh is not scored).
    pub mesh_mean3d: f64,
    /// Its AUC (-1 when the mesh is not scored).
    pub mesh_auc3d: f64,
    /// Mean vertex error after alignment, cm (-1 when not scored).
    pub mesh_al_mean3d: f64,
    /// Its AUC (-1 when not scored).
    pub mesh_al_auc3d: f64,
    /// F-score at 5 mm of the unaligned mesh.
    pub f_score_5: f64,
    /// F-score at 5 mm of the aligned mesh.
    pub f_al_score_5: f64,
    /// F-score at 15 mm of the unaligned mesh.
    pub f_score_15: f64,
    /// F-score at 15 mm of the aligned mesh.
    pub f_al_score_15: f64,
    /// `xyz_procrustes_al_mean3d` in mm: PA-MPJPE.
    pub pa_mpjpe_mm: f64,
    /// `mesh_al_mean3d` in mm: PA-MPVPE (none when the mesh is not scored).
    pub pa_mpvpe_mm: Option<f64>,
}

impl Scores {
    /// The official `scores.txt`: `key: value` lines in its order, with its `%f` format
    /// (six decimals) and its -100 for an unscored mesh's mean errors.
    pub fn scores_txt(&self) -> String {
        let m = |v: f64| if self.shape_is_mano { v } else { -100.0 };
        let lines = [
            ("xyz_mean3d", self.xyz_mean3d),
            ("xyz_auc3d", self.xyz_auc3d),
            ("xyz_procrustes_al_mean3d", self.xyz_procrustes_al_mean3d),
            ("xyz_procrustes_al_auc3d", self.xyz_procrustes_al_auc3d),
            ("xyz_scale_trans_al_mean3d", self.xyz_scale_trans_al_mean3d),
            ("xyz_scale_trans_al_auc3d", self.xyz_scale_trans_al_auc3d),
            ("mesh_mean3d", m(self.mesh_mean3d)),
            ("mesh_auc3d", self.mesh_auc3d),
            ("mesh_al_mean3d", m(self.mesh_al_mean3d)),
            ("mesh_al_auc3d", self.mesh_al_auc3d),
            ("f_score_5", self.f_score_5),
            ("f_al_score_5", self.f_al_score_5),
            ("f_score_15", self.f_score_15),
            ("f_al_score_15", self.f_al_score_15),
        ];
        lines.iter().map(|(k, v)| format!("{k}: {v:.6}\n")).collect()
    }
}

/// Scores samples as the official evaluator does.
pub fn score(samples: &[Sample<'_>]) -> Scores {
    let (mut xyz, mut xyz_pa, mut xyz_st, mut mesh, mut mesh_al) = (Errors::default(), Errors::default(), Errors::default(), Errors::default(), Errors::default());
    let shape_is_mano = samples.first().is_some_and(|s| s.verts_pred.len() == s.verts.len());
    let (mut f5, mut fa5, mut f15, mut fa15) = (vec![], vec![], vec![], vec![]);
    for s in samples {
        xyz.feed(s.xyz, s.xyz_pred);
        if shape_is_mano {
            mesh.feed(s.verts, s.verts_pred);
        }
        xyz_st.feed(s.xyz, &align_sc_tr(s.xyz, s.xyz_pred));
        let (xyz_aligned, trafo) = align_w_scale(s.xyz, s.xyz_pred);
        let verts_aligned = if shape_is_mano { align_w_scale(s.verts, s.verts_pred).0 } else { align_by_trafo(s.verts_pred, &trafo) };
        xyz_pa.feed(s.xyz, &xyz_aligned);
        if shape_is_mano {
            mesh_al.feed(s.verts, &verts_aligned);
        }
        f5.push(fscore(s.verts, s.verts_pred, 0.005).0);
        fa5.push(fscore(s.verts, &verts_aligned, 0.005).0);
        f15.push(fscore(s.verts, s.verts_pred, 0.015).0);
        fa15.push(fscore(s.verts, &verts_aligned, 0.015).0);
    }
    let g = |e: &Errors| e.measures(0.0, 0.05, 100);
    let (a, b, c) = (g(&xyz), g(&xyz_pa), g(&xyz_st));
    let (mesh, mesh_al) = if shape_is_mano { (g(&mesh), g(&mesh_al)) } else { (unscored(), unscored()) };
    let avg = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    Scores {
        count: samples.len(),
        shape_is_mano,
        xyz_mean3d: a.mean * 100.0,
        xyz_auc3d: a.auc,
        xyz_procrustes_al_mean3d: b.mean * 100.0,
        xyz_procrustes_al_auc3d: b.auc,
        xyz_scale_trans_al_mean3d: c.mean * 100.0,
        xyz_scale_trans_al_auc3d: c.auc,
        mesh_mean3d: if shape_is_mano { mesh.mean * 100.0 } else { -1.0 },
        mesh_auc3d: mesh.auc,
        mesh_al_mean3d: if shape_is_mano { mesh_al.mean * 100.0 } else { -1.0 },
        mesh_al_auc3d: mesh_al.auc,
        f_score_5: avg(&f5),
        f_al_score_5: avg(&fa5),
        f_score_15: avg(&f15),
        f_al_score_15: avg(&fa15),
        pa_mpjpe_mm: b.mean * 1000.0,
        pa_mpvpe_mm: shape_is_mano.then_some(mesh_al.mean * 1000.0),
    }
}

/// The measures of an unscored mesh: -1, as the official script sets them.
fn unscored() -> crate::freihand::Measures {
    crate::freihand::Measures { mean: -1.0, median: -1.0, auc: -1.0, curve: vec![], thresholds: vec![] }
}
