//! Side and depth decided together: the landmark model's depth picks between a hand's two
//! readings (this side as seen, or the other side with its depth mirrored), and the 3D
//! benchmark's scores, checked against values derived by hand.

use wildhand_detect::pipeline::Evidence;
use wildhand_model::builtin::builtin;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::image_seed;
use wildhand_model::{HandModel, Side};
use wildhand_pipeline::photos3d::score;
use wildhand_pipeline::reconstruct::{Found, SideWeights, Solver, Stages, camera_for, depth_agreement, pinhole_fitter, reconstruct};
use wildhand_render::photo::{PhotoOptions, hand_photo};
use wildhand_render::synth::Backgrounds;

fn stages(model: &HandModel<f64>) -> Stages<'_> {
    Stages {
        model,
        fitter: wildhand_fit::Fitter::new(model, wildhand_fit::FitOptions::default()).unwrap(),
        pinhole_fitter: pinhole_fitter(model).unwrap(),
        net: Some(wildhand_net::predict::Predictor::shipped(model.data()).unwrap()),
        depth_net: None,
        fallback_rms: wildhand_pipeline::solve::FALLBACK_RMS,
        flip_margin: wildhand_pipeline::solve::FLIP_MARGIN,
        // The depth alone decides here: the mechanism, not the shipped weights.
        side: Some(SideWeights { appearance: 0.0, handedness: 0.0, depth: 4.0 }),
        side_net: None,
        facing: true,
    }
}

/// The evidence a landmark model would give for camera-frame keypoints `joints`, with its
/// depth read as `sign` times theirs (-1: the depth mirror).
fn evidence(joints: &[[f64; 3]], sign: f64, handedness: f32) -> Evidence {
    let root = joints[0];
    Evidence { handedness, depth: joints.iter().map(|p| sign * 1000.0 * (p[2] - root[2])).collect(), world: joints.iter().map(|p| [p[0] - root[0], p[1] - root[1], sign * (p[2] - root[2])]).collect() }
}

/// Every reading of a render's exact keypoints: with the landmark model's depth agreeing,
/// the detector's side stands and the other is never solved; with its depth mirrored,
/// the other side is solved, wins, and its depth now follows the evidence, while the
/// detector's reading is kept as the runner-up. The weighed odds are the depth's weight
/// times the agreement.
#[test]
fn the_depth_evidence_decides_between_the_two_readings() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let st = stages(&model);
    let opt = PhotoOptions { left_share: 0.0, ..PhotoOptions::photo_like(384) };
    let (mut kept, mut flipped) = (0, 0);
    for i in 0..6u64 {
        let p = hand_photo(&model, &Backgrounds::Procedural, &opt, image_seed(21, i)).unwrap();
        let t = p.pinhole.as_ref().unwrap();
        let (cam, from) = camera_for(384, 384, None, None, None);
        let k = Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: None, is_left: false };
        for (sign, want) in [(1.0, "detector"), (-1.0, "evidence")] {
            let found = Found { keypoints: k.clone(), confidence: Some(1.0), evidence: Some(evidence(&t.joints, sign, 0.9)), appearance: None };
            let scene = reconstruct(&st, &[found], Solver::Net, cam, from, String::new(), (384, 384)).unwrap();
            let h = &scene.hands[0];
            let side = h.side.as_ref().unwrap();
            let agree = depth_agreement(h, h.detector.as_ref().unwrap());
            assert!((agree - side.agreement).abs() < 1e-12);
            // The network's reading of exact keypoints has the truth's depth order (its
            // agreement with the true depth is high), so the evidence's sign decides.
            if side.reading != want {
                continue;
            }
            if want == "detector" {
                kept += 1;
                assert!(!h.is_left && side.other_agreement.is_none() && h.runner_up.is_none(), "photo {i}");
                assert!(side.agreement > 0.5, "photo {i}: agreement {}", side.agreement);
                assert!((side.log_odds - 4.0 * side.agreement).abs() < 1e-9, "photo {i}: {side:?}");
            } else {
                flipped += 1;
                assert!(h.is_left, "photo {i}: the other reading is the left hand");
                let other = side.other_agreement.unwrap();
                assert!(side.agreement > other, "photo {i}: {} against {other}", side.agreement);
                assert!((side.log_odds - 4.0 * (side.agreement - other) / 2.0).abs() < 1e-9, "photo {i}: {side:?}");
                let r = h.runner_up.as_ref().unwrap();
                assert!(!r.is_left);
                // Both readings explain the same keypoints.
                let d: f64 = h.joints2d.iter().zip(&r.joints2d).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).sum::<f64>() / 21.0;
                assert!(d < 0.05 * 384.0, "photo {i}: the readings' keypoints differ by {d} px");
            }
        }
    }
    // The network reads most exact hands in the right depth order; a hand it reads wrong is
    // skipped above, not counted.
    assert!(kept >= 4 && flipped >= 4, "kept {kept}, flipped {flipped} of 6");
}

/// A right hand's photo-like render (256 px, seed `seed`) and its scene, solved by the
/// network from the exact keypoints with no detector evidence.
fn solved_render(model: &HandModel<f64>, seed: u64) -> (wildhand_render::photo::Photo, wildhand_pipeline::reconstruct::Scene) {
    let st = stages(model);
    let p = hand_photo(model, &Backgrounds::Procedural, &PhotoOptions { left_share: 0.0, ..PhotoOptions::photo_like(256) }, seed).unwrap();
    let (cam, from) = camera_for(256, 256, None, None, None);
    let k = Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: None, is_left: false };
    let scene = reconstruct(&st, &[Found { keypoints: k, confidence: None, evidence: None, appearance: None }], Solver::Net, cam, from, String::new(), (256, 256)).unwrap();
    (p, scene)
}

#[test]
fn agreement_is_the_correlation_of_depths() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let (_, scene) = solved_render(&model, 4);
    let h = &scene.hands[0];
    assert!(h.side.is_none(), "no evidence, no decision");
    let z: Vec<[f64; 3]> = h.camera.as_ref().unwrap().joints3d.clone();
    // Depth read exactly (any scale and offset): 1; mirrored: -1.
    let same = Evidence { handedness: 0.5, depth: z.iter().map(|p| 3.0 * p[2] + 7.0).collect(), world: z.clone() };
    assert!((depth_agreement(h, &same) - 1.0).abs() < 1e-9);
    let mirrored = Evidence { handedness: 0.5, depth: z.iter().map(|p| -p[2]).collect(), world: z.iter().map(|p| [p[0], p[1], -p[2]]).collect() };
    assert!((depth_agreement(h, &mirrored) + 1.0).abs() < 1e-9);
    // A constant depth says nothing.
    let flat = Evidence { handedness: 0.5, depth: vec![0.0; 21], world: vec![[0.0; 3]; 21] };
    assert_eq!(depth_agreement(h, &flat), 0.0);
}

/// The benchmark's scores on hand-made cases: the truth itself, a shift, and the depth
/// mirror, which root-aligned error and depth order see and FreiHAND's alignment (which
/// allows a reflection) forgives.
#[test]
fn scores_by_hand() {
    // A planar fan of 21 points at z = 0.5 m, then given depths of their own.
    let truth: Vec<[f64; 3]> = (0..21).map(|i| [0.01 * (i % 5) as f64, 0.02 * (i / 5) as f64, 0.5 + 0.01 * ((i * 7) % 11) as f64]).collect();
    let s = score(&truth, &truth, Some(&truth), &truth);
    // The alignment adds 1e-8 m to each spread's norm, as FreiHAND's does: a relative 1e-7
    // of these points' 0.1 m spread, some nanometres.
    assert!(s.root_mm.abs() < 1e-9 && s.pa_mpjpe_mm < 1e-4 && s.pa_mpvpe_mm.unwrap() < 1e-4, "{s:?}");
    assert_eq!((s.f5, s.f15, s.depth_order), (Some(1.0), Some(1.0), 1.0));
    // A rigid shift changes nothing root-aligned.
    let shifted: Vec<[f64; 3]> = truth.iter().map(|p| [p[0] + 0.1, p[1] - 0.2, p[2] + 1.0]).collect();
    assert!(score(&shifted, &truth, None, &truth).root_mm < 1e-9);
    // The depth mirror about the wrist: each point's error is twice its depth from the
    // wrist, every ordered pair reversed, and the alignment's reflection undoes it all.
    let mirror: Vec<[f64; 3]> = truth.iter().map(|p| [p[0], p[1], 2.0 * truth[0][2] - p[2]]).collect();
    let m = score(&mirror, &truth, None, &truth);
    let want = 1000.0 * truth.iter().map(|p| 2.0 * (p[2] - truth[0][2]).abs()).sum::<f64>() / 21.0;
    assert!((m.root_mm - want).abs() < 1e-9, "{} against {want}", m.root_mm);
    // Every error of the mirror is in depth.
    assert!((m.depth_mm - want).abs() < 1e-9, "{} against {want}", m.depth_mm);
    assert!(s.depth_mm.abs() < 1e-12);
    assert_eq!(m.depth_order, 0.0);
    assert!(m.pa_mpjpe_mm < 1e-4, "FreiHAND's alignment forgives the mirror: {}", m.pa_mpjpe_mm);
    assert!(m.pa_mpvpe_mm.is_none() && m.f5.is_none());
}

/// A close call's runner-up gets its own row in the views, and a clear win does not.
#[test]
fn the_views_show_a_close_calls_runner_up() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let (p, mut scene) = solved_render(&model, 8);
    let rows = |scene: &wildhand_pipeline::reconstruct::Scene| wildhand_pipeline::reconstruct::pictures(&p.image, scene, model.faces(), 256).1.height();
    let one = rows(&scene);
    let runner = scene.hands[0].clone();
    let decision = |log_odds: f64| wildhand_pipeline::reconstruct::SideDecision {
        reading: "evidence".into(),
        detector_is_left: true,
        handedness: 0.4,
        agreement: 0.3,
        other_agreement: Some(-0.2),
        appearance: Some(-1.0),
        log_odds,
    };
    scene.hands[0].runner_up = Some(Box::new(runner));
    scene.hands[0].side = Some(decision(2.5));
    assert!(!scene.hands[0].side.as_ref().unwrap().close());
    assert_eq!(rows(&scene), one, "a clear win draws no runner-up");
    scene.hands[0].side = Some(decision(0.4));
    assert!(scene.hands[0].side.as_ref().unwrap().close());
    assert_eq!(rows(&scene), 2 * one, "a close call draws its runner-up's row");
}

/// A close call is a warning of the record's own; a clear win is not.
#[test]
fn a_close_call_is_a_warning() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let mut h = solved_render(&model, 8).1.hands.remove(0);
    let before = h.warnings().len();
    let mut other = h.clone();
    other.is_left = true;
    h.runner_up = Some(Box::new(other));
    let decision = |log_odds: f64| wildhand_pipeline::reconstruct::SideDecision {
        reading: "detector".into(),
        detector_is_left: false,
        handedness: 0.6,
        agreement: 0.3,
        other_agreement: Some(0.1),
        appearance: None,
        log_odds,
    };
    h.side = Some(decision(3.0));
    assert_eq!(h.warnings().len(), before);
    h.side = Some(decision(0.5));
    let w = h.warnings();
    assert_eq!(w.len(), before + 1);
    assert!(w.last().unwrap().contains("close call") && w.last().unwrap().contains("right hand") && w.last().unwrap().contains("left reading"), "{w:?}");
}

/// The side's log-odds by hand: each source's log-odds that the hand is left, times its
/// weight.
#[test]
fn the_sides_evidence_is_weighed_as_log_odds() {
    let w = SideWeights { appearance: 2.0, handedness: 0.5, depth: 3.0 };
    // Handedness 0.8 says right at odds 4 to 1: ln(0.2 / 0.8) = -ln 4 toward left.
    let want = 2.0 * 1.5 + 0.5 * -(4.0f64.ln()) + 3.0 * -0.25;
    assert!((w.left_log_odds(Some(1.5), 0.8, -0.25) - want).abs() < 1e-6);
    // Without the side network its term is absent; an even handedness says nothing.
    assert!((w.left_log_odds(None, 0.5, 0.5) - 1.5).abs() < 1e-9);
    // A certain score stays finite.
    assert!(w.left_log_odds(None, 1.0, 0.0).is_finite() && w.left_log_odds(None, 0.0, 0.0).is_finite());
}
