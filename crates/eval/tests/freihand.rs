//! FreiHAND's official definitions, checked by hand: Procrustes (rotations and
//! reflections), alignment with scale, the transform reused for a non-MANO mesh (its quirk
//! included), F-scores, the per-point measures, and a perfect prediction.

use wildhand_eval::freihand::{Errors, Trafo, align_by_trafo, align_w_scale, fscore, orthogonal_procrustes, score};
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::rodrigues;

type P3 = [f64; 3];

fn cloud(rng: &mut SplitMix64, n: usize) -> Vec<P3> {
    (0..n).map(|_| [rng.range(-0.08, 0.08), rng.range(-0.08, 0.08), rng.range(0.4, 0.6)]).collect()
}

fn apply(m: &[[f64; 3]; 3], p: &P3) -> P3 {
    [m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2], m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2], m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2]]
}

fn mat(r: &[f64; 9]) -> [[f64; 3]; 3] {
    [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]]
}

#[test]
fn procrustes_recovers_rotations_and_reflections() {
    let mut rng = SplitMix64::new(1);
    let a = cloud(&mut rng, 21);
    for reflect in [false, true] {
        let mut r0 = mat(&rodrigues(&[0.3, -1.1, 0.7]));
        if reflect {
            r0[2] = r0[2].map(|x| -x);
        }
        // b = a R0 (row vectors), so the minimiser of |a R - b| is R0 itself.
        let b: Vec<P3> = a.iter().map(|p| [0, 1, 2].map(|j| (0..3).map(|k| p[k] * r0[k][j]).sum())).collect();
        let (r, s) = orthogonal_procrustes(&a, &b);
        for i in 0..3 {
            for j in 0..3 {
                assert!((r[i][j] - r0[i][j]).abs() < 1e-9, "reflect {reflect}: R[{i}][{j}] {} against {}", r[i][j], r0[i][j]);
            }
        }
        // The singular values of a^T a R0 are those of a^T a: their sum is |a|_F^2.
        let fro2: f64 = a.iter().flatten().map(|x| x * x).sum();
        assert!((s - fro2).abs() < 1e-12, "{s} against {fro2}");
    }
}

#[test]
fn a_similar_prediction_aligns_onto_the_truth() {
    let mut rng = SplitMix64::new(2);
    let gt = cloud(&mut rng, 21);
    for reflect in [false, true] {
        let mut r0 = mat(&rodrigues(&[-0.4, 2.0, 0.1]));
        if reflect {
            r0[0] = r0[0].map(|x| -x);
        }
        let pred: Vec<P3> = gt.iter().map(|p| apply(&r0, p)).map(|q| [0.7 * q[0] + 0.1, 0.7 * q[1] - 0.2, 0.7 * q[2] + 0.05]).collect();
        let (al, t) = align_w_scale(&gt, &pred);
        for (a, g) in al.iter().zip(&gt) {
            assert!((0..3).all(|k| (a[k] - g[k]).abs() < 1e-7), "reflect {reflect}: {a:?} against {g:?}");
        }
        assert!((t.s - 1.0).abs() < 1e-6, "unit-norm sets: the scale is 1, not {}", t.s);
    }
}

#[test]
fn a_non_mano_mesh_reuses_the_keypoints_transform_as_the_official_code_does() {
    // By hand: (V - mean V) R^T s s1 + (t1 - t2) + mean V, with R = I, s = 2, s1 = 0.5, t = (1, 0, 0).
    let t = Trafo { r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], s: 2.0, s1: 0.5, t: [1.0, 0.0, 0.0] };
    let out = align_by_trafo(&[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]], &t);
    assert_eq!(out, vec![[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]]);
}

#[test]
fn fscores_by_hand() {
    let gt = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
    let pred = [[0.0, 0.0, 0.004], [5.0, 0.0, 0.0]];
    // One of two predicted points within 5 mm of the truth, one of two true points within 5
    // mm of a prediction: P = R = 0.5, F = 0.5. At 4 mm (strictly below) neither.
    assert_eq!(fscore(&gt, &pred, 0.005), (0.5, 0.5, 0.5));
    assert_eq!(fscore(&gt, &pred, 0.004).0, 0.0);
    assert_eq!(fscore(&gt, &[], 0.005), (0.0, 0.0, 0.0));
}

#[test]
fn measures_by_hand() {
    // One point, errors 1 and 3 cm: mean and median 2 cm; the PCK steps 0 -> 0.5 -> 1 at 1
    // and 3 cm, so the area over 0-5 cm is (0.5 * 2 + 1 * 2) / 5 = 0.6 (to a grid step).
    let mut e = Errors::default();
    e.feed(&[[0.0; 3]], &[[0.01, 0.0, 0.0]]);
    e.feed(&[[0.0; 3]], &[[0.0, 0.03, 0.0]]);
    let m = e.measures(0.0, 0.05, 100);
    assert!((m.mean - 0.02).abs() < 1e-15 && (m.median - 0.02).abs() < 1e-15);
    assert!((m.auc - 0.6).abs() < 0.02, "{}", m.auc);
    assert_eq!(m.thresholds.len(), 100);
    assert!((m.thresholds[99] - 0.05).abs() < 1e-15);
}

#[test]
fn a_perfect_prediction_scores_perfectly() {
    let mut rng = SplitMix64::new(3);
    let xyz = cloud(&mut rng, 21);
    let verts = cloud(&mut rng, 778);
    let s = score(&[wildhand_eval::freihand::Sample { xyz: &xyz, verts: &verts, xyz_pred: &xyz, verts_pred: &verts }]);
    // The official 1e-8 added to each norm leaves the scale 1e-7 short: nanometres.
    assert!(s.pa_mpjpe_mm < 1e-4 && s.pa_mpvpe_mm.unwrap() < 1e-4 && s.xyz_mean3d_cm == 0.0, "{} {:?} {}", s.pa_mpjpe_mm, s.pa_mpvpe_mm, s.xyz_mean3d_cm);
    assert_eq!((s.f_score_5mm, s.f_score_15mm), (1.0, 1.0));
    // (Those nanometres miss the threshold 0, so the first of 100 PCK values is 0.)
    assert!(s.xyz_al_auc3d > 0.99 && (s.xyz_auc3d - 1.0).abs() < 1e-12, "{} {}", s.xyz_al_auc3d, s.xyz_auc3d);
}

/// The official rule for "the shape is MANO": the first predicted mesh has the ground
/// truth's vertex count, whatever that count is. A data set of the built-in hand (804
/// vertices) scored with 804-vertex predictions aligns each mesh by its own transform; a
/// prediction with another count gets the official -1 (-100 in cm) for every mesh error and F-scores from the
/// keypoints' transform, as the official script gives.
#[test]
fn the_shape_is_manos_when_the_counts_match_the_ground_truths() {
    let mut rng = SplitMix64::new(5);
    let xyz = cloud(&mut rng, 21);
    let verts = cloud(&mut rng, 804);
    // The prediction: the truth turned, scaled and moved (a similarity the alignment undoes).
    let turn = |p: &[f64; 3]| [0.8 * p[2] + 0.1, 0.8 * p[0] - 0.05, 0.8 * p[1] + 0.3];
    let (xyz_p, verts_p): (Vec<_>, Vec<_>) = (xyz.iter().map(turn).collect(), verts.iter().map(turn).collect());
    let s = score(&[wildhand_eval::freihand::Sample { xyz: &xyz, verts: &verts, xyz_pred: &xyz_p, verts_pred: &verts_p }]);
    assert!(s.shape_is_mano && s.pa_mpvpe_mm.is_some_and(|v| (0.0..1e-4).contains(&v)), "{:?}", s.pa_mpvpe_mm);
    assert!(s.mesh_mean3d_cm > 0.0, "{}", s.mesh_mean3d_cm);
    assert_eq!((s.f_score_5mm, s.f_score_15mm), (1.0, 1.0));
    // 778 predicted vertices against 804 true ones: not MANO's shape.
    let cut = &verts_p[..778];
    let s = score(&[wildhand_eval::freihand::Sample { xyz: &xyz, verts: &verts, xyz_pred: &xyz_p, verts_pred: cut }]);
    // The official -1.0, times its 100 for centimetres.
    assert!(!s.shape_is_mano && s.pa_mpvpe_mm.is_none());
    assert_eq!((s.mesh_mean3d_cm, s.mesh_auc3d, s.mesh_al_mean3d_cm, s.mesh_al_auc3d), (-100.0, -1.0, -100.0, -1.0));
    let (_, trafo) = align_w_scale(&xyz, &xyz_p);
    let moved = align_by_trafo(cut, &trafo);
    assert_eq!(s.f_score_5mm, fscore(&verts, &moved, 0.005).0);
    assert!(s.pa_mpjpe_mm < 1e-4);
}
