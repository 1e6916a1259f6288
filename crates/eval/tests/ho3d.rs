//! HO3D's scores on cases worked out by hand: a perfect prediction, a constant offset (which
//! the alignments remove and the F-scores see), a scaled and shifted prediction that
//! scale-translation alignment undoes exactly, a mesh of another size (not scored, written
//! as the official file writes it), and the submission's order and frame.

use wildhand_eval::ho3d::{Sample, align_sc_tr, score, to_submission};
use wildhand_model::keypoints::HO3D_FROM_OPENPOSE;

type P3 = [f64; 3];

/// Points on a grid 2 cm apart: every point's nearest other point is 2 cm away.
fn grid(n: usize, z: f64) -> Vec<P3> {
    (0..n).map(|i| [0.02 * (i % 5) as f64, 0.02 * ((i / 5) % 5) as f64, z + 0.02 * (i / 25) as f64]).collect()
}

#[test]
fn the_order_is_ho3ds_and_the_frame_opengls() {
    // The mapping HO3D users apply (joints_openpose = joints_ho3d[idx]), as published with
    // the data set's tools and reused by HaMeR's and WiLoR's evaluations.
    assert_eq!(HO3D_FROM_OPENPOSE, [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]);
    let ours: Vec<P3> = (0..21).map(|k| [k as f64, 1.0, 0.5]).collect();
    let (xyz, verts) = to_submission(&ours, &[[0.1, 0.2, 0.6]]);
    for (k, p) in ours.iter().enumerate() {
        assert_eq!(xyz[HO3D_FROM_OPENPOSE[k]], [p[0], -1.0, -0.5]);
    }
    assert_eq!(verts, vec![[0.1, -0.2, -0.6]], "in front of an OpenGL camera, z < 0");
}

#[test]
fn a_perfect_prediction_scores_zero_error_and_full_marks() {
    let xyz = grid(21, -0.5);
    let verts = grid(100, -0.5);
    let s = score(&[Sample { xyz: &xyz, verts: &verts, xyz_pred: &xyz, verts_pred: &verts }]);
    assert!(s.shape_is_mano);
    for v in [s.xyz_mean3d, s.xyz_scale_trans_al_mean3d, s.mesh_mean3d] {
        assert!(v.abs() < 1e-12, "{s:?}");
    }
    // The official alignment adds 1e-8 to both norms, so even a perfect prediction comes
    // back scaled by about 1 - 1e-8: errors of a few nanometres.
    for v in [s.xyz_procrustes_al_mean3d, s.mesh_al_mean3d] {
        assert!(v.abs() < 1e-6, "{s:?}");
    }
    for v in [s.xyz_auc3d, s.f_score_5, s.f_al_score_5, s.f_score_15, s.f_al_score_15] {
        assert!((v - 1.0).abs() < 1e-12, "{s:?}");
    }
}

#[test]
fn a_constant_offset_is_an_error_until_aligned() {
    // Everything 5.5 mm along x: the unaligned errors are 0.55 cm; both alignments remove
    // a translation; no point is within 5 mm of the truth (each one's nearest true point is
    // its own, 5.5 mm off: the grid's others are 1.45 cm or more), all within 15 mm.
    let xyz = grid(21, -0.5);
    let verts = grid(100, -0.5);
    let shift = |v: &[P3]| v.iter().map(|p| [p[0] + 0.0055, p[1], p[2]]).collect::<Vec<_>>();
    let (xp, vp) = (shift(&xyz), shift(&verts));
    let s = score(&[Sample { xyz: &xyz, verts: &verts, xyz_pred: &xp, verts_pred: &vp }]);
    assert!((s.xyz_mean3d - 0.55).abs() < 1e-9 && (s.mesh_mean3d - 0.55).abs() < 1e-9, "{s:?}");
    assert!(s.xyz_procrustes_al_mean3d < 1e-6 && s.xyz_scale_trans_al_mean3d < 1e-9 && s.mesh_al_mean3d < 1e-6, "{s:?}");
    assert_eq!((s.f_score_5, s.f_score_15), (0.0, 1.0));
    assert!((s.f_al_score_5 - 1.0).abs() < 1e-12);
    // The 100 thresholds i * 5 cm / 99: an error of 5.5 mm counts from i = 11 (10.89 up);
    // by the trapezoid the curve's area is 88.5 of the 99 intervals.
    assert!((s.xyz_auc3d - 88.5 / 99.0).abs() < 1e-9, "{}", s.xyz_auc3d);
}

#[test]
fn scale_and_translation_alignment_undoes_a_scaled_shifted_hand() {
    let gt = grid(21, -0.5);
    let pred: Vec<P3> = gt.iter().map(|p| [2.0 * p[0] + 0.1, 2.0 * p[1] - 0.3, 2.0 * p[2] + 0.05]).collect();
    for (a, b) in align_sc_tr(&gt, &pred).iter().zip(&gt) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-12);
        }
    }
    // A rotation it does not undo: only Procrustes does.
    let turned: Vec<P3> = gt.iter().map(|p| [-p[1], p[0], p[2]]).collect();
    let s = score(&[Sample { xyz: &gt, verts: &gt, xyz_pred: &turned, verts_pred: &turned }]);
    assert!(s.xyz_scale_trans_al_mean3d > 0.5 && s.xyz_procrustes_al_mean3d < 1e-6, "{s:?}");
}

#[test]
fn a_mesh_of_another_size_is_not_scored_and_written_as_the_official_file_writes_it() {
    let xyz = grid(21, -0.5);
    let verts = grid(100, -0.5);
    let fewer = grid(60, -0.5);
    let s = score(&[Sample { xyz: &xyz, verts: &verts, xyz_pred: &xyz, verts_pred: &fewer }]);
    assert!(!s.shape_is_mano);
    assert_eq!((s.mesh_mean3d, s.mesh_auc3d, s.mesh_al_mean3d, s.mesh_al_auc3d, s.pa_mpvpe_mm), (-1.0, -1.0, -1.0, -1.0, None));
    // Every predicted point is on the truth: recall 1; 60 of 100 true points matched.
    assert!((s.f_score_5 - 2.0 * 0.6 / 1.6).abs() < 1e-12, "{}", s.f_score_5);
    let txt = s.scores_txt();
    assert!(txt.contains("mesh_mean3d: -100.000000\nmesh_auc3d: -1.000000\nmesh_al_mean3d: -100.000000\n"), "{txt}");
    assert_eq!(txt.lines().count(), 14);
    assert!(txt.starts_with("xyz_mean3d: 0.000000\nxyz_auc3d: 1.000000\n"), "{txt}");
}
