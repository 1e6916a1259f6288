//! Metrics on cases worked out by hand.

use wildhand_eval::{Align, EvalOptions, Pair, auc, errors3d, evaluate, pck, procrustes, read_reference};

fn hand() -> Vec<[f64; 3]> {
    (0..21).map(|i| [0.01 * i as f64, 0.02 * ((i * 7) % 5) as f64, 0.5 + 0.003 * i as f64]).collect()
}

#[test]
fn identical_inputs_give_zero_error_and_full_pck() {
    let g = hand();
    let m = evaluate("stb", "test", &[Pair { gt3d: Some(g.clone()), pred3d: Some(g.clone()), visible: vec![true; 21], ..Default::default() }], &EvalOptions::default());
    assert_eq!(m.epe3d_mm, Some(0.0));
    assert!(m.pck3d.unwrap().pck.iter().all(|&p| p == 1.0));
    assert!((m.auc3d.unwrap() - 1.0).abs() < 1e-12);
    assert!(m.pa_mpjpe_mm.unwrap() < 1e-9);
}

#[test]
fn a_constant_offset_gives_that_error_and_a_step_in_the_curve() {
    let g = hand();
    // 12.5 mm along x on every keypoint but the root; root-aligned errors: 0 for the root,
    // 12.5 for the other 20.
    let p: Vec<[f64; 3]> = g.iter().enumerate().map(|(i, q)| if i == 0 { *q } else { [q[0] + 0.0125, q[1], q[2]] }).collect();
    let e = errors3d(&p, &g, &[true; 21], Align::Root);
    assert!((e[0]).abs() < 1e-12 && e[1..].iter().all(|&x| (x - 12.5).abs() < 1e-9));
    let t: Vec<f64> = (0..=50).map(f64::from).collect();
    let c = pck(&e, &t);
    assert!((c[12] - 1.0 / 21.0).abs() < 1e-12 && c[13] == 1.0);
    // AUC over 0-50: 1/21 up to 12, linear to 1 at 13, then 1: by hand.
    let want = (12.0 / 21.0 + (1.0 / 21.0 + 1.0) / 2.0 + 37.0) / 50.0;
    assert!((auc(&t, &c, 0.0, 50.0) - want).abs() < 1e-12);
    // 20-50 on the same curve: all ones.
    assert!((auc(&t, &c, 20.0, 50.0) - 1.0).abs() < 1e-12);
    // Without alignment the root's error is 0 and the rest 12 as well; with centroid
    // alignment the shared offset of 20 of 21 points mostly cancels.
    let ec = errors3d(&p, &g, &[true; 21], Align::Centroid);
    assert!((ec[1] - 12.5 / 21.0).abs() < 1e-9);
}

#[test]
fn procrustes_removes_a_similarity_transform() {
    let g = hand();
    let r = wildhand_model::rotation::rodrigues(&[0.3, -0.7, 1.1]);
    let p: Vec<[f64; 3]> = g
        .iter()
        .map(|q| {
            let m = wildhand_model::rotation::mat_vec(&r, q);
            [1.7 * m[0] + 0.1, 1.7 * m[1] - 0.2, 1.7 * m[2] + 0.3]
        })
        .collect();
    let a = procrustes(&p, &g, &[true; 21]);
    let e = errors3d(&a, &g, &[true; 21], Align::None);
    assert!(e.iter().all(|&x| x < 1e-6), "{e:?}");
}

#[test]
fn the_papers_stereo_curves_give_their_auc() {
    let Some(dir) = wildhand_model::testing::reference("pck/stereo") else { return };
    for m in ["rgb", "rgb+2d", "2d", "2dfit"] {
        let (t, p) = read_reference(&std::fs::read_to_string(dir.join(m)).unwrap(), 1.0).unwrap();
        assert_eq!(t.len(), 51);
        assert!((p[0] - 1.0 / 21.0).abs() < 1e-9, "the root counts at 0 mm");
        let a = auc(&t, &p, 20.0, 50.0);
        eprintln!("stereo {m}: AUC 20-50 mm = {a:.4}");
        // The paper's methods near 0.98-0.99 on STB, its 2D fit far lower.
        assert!(if m == "2dfit" { (0.6..0.9).contains(&a) } else { a > 0.97 && a <= 1.0 }, "{m}: {a}");
    }
}

#[test]
fn plot_curves_share_no_colour_up_to_seventeen() {
    // Stereo's reference folder holds 13 curves; with ours, 14 lines on one plot.
    let styles: Vec<_> = (0..17).map(wildhand_eval::plot::series_style).collect();
    for i in 0..17 {
        for j in 0..i {
            assert_ne!(styles[i].0, styles[j].0, "series {i} and {j}");
        }
    }
    assert_eq!(styles[0], ((0, 0, 0), 3), "ours: black and thicker");
}

#[test]
fn mean_errors_are_the_hand_computed_ones() {
    // 3-4-5 triangles: each point is 5 px (2D) or 5 mm (3D, after the root shift) off.
    let gt2 = [[0.0, 0.0], [10.0, 10.0]];
    let pred2 = [[3.0, 4.0], [13.0, 6.0]];
    assert!((wildhand_eval::mean_error2d(&pred2, &gt2) - 5.0).abs() < 1e-12);
    // The prediction is the truth shifted by 1 m, plus 3-4 mm on the non-root keypoints:
    // root alignment removes the shift, and the root (exact by construction) is not counted.
    let gt3 = [[0.0, 0.0, 0.5], [0.01, 0.0, 0.5], [0.0, 0.02, 0.5]];
    let pred3 = [[1.0, 0.0, 0.5], [1.013, 0.004, 0.5], [1.0, 0.024, 0.503]];
    assert!((wildhand_eval::mean_root_aligned_mm(&pred3, &gt3) - 5.0).abs() < 1e-9);
}
