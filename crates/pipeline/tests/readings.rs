//! A reading of a render, as the network trains on it: the 3D truth is the render's hand,
//! turned rigidly into the facing view and, for a left hand, mirrored into the right
//! model's frame; the keypoints read are where the truth's 2D is drawn; and a reading on
//! the wrong side is the right side's with its depth negated.

use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::image_seed;
use wildhand_model::{HandModel, Params, PoseConfig, Side, builtin::builtin};
use wildhand_pipeline::readings::reading_of;
use wildhand_pipeline::reconstruct::{Solver, Stages};
use wildhand_render::photo::{PhotoOptions, hand_photo};
use wildhand_render::synth::Backgrounds;

fn handedness(j: &[[f64; 3]]) -> f64 {
    let d = |i: usize| [j[i][0] - j[0][0], j[i][1] - j[0][1], j[i][2] - j[0][2]];
    let (a, b, c) = (d(5), d(17), d(9));
    let x = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    (x[0] * c[0] + x[1] * c[1] + x[2] * c[2]).signum()
}

#[test]
fn a_reading_is_the_renders_hand_in_the_facing_view_on_the_right_models_side() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let st = Stages::new(&model, Solver::Net).unwrap();
    let rest = model.keypoints(&PoseConfig::default(), &Params { betas: &[0.0; 10], pose: &[0.0; 10], global_orient: &[0.0; 3] }).unwrap();
    let rest: Vec<[f64; 3]> = rest.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let right_hand = handedness(&rest);
    let opt = PhotoOptions::photo_like(384);
    let (mut sides, mut worst) = ([0; 2], 0.0f64);
    for i in 0..8u64 {
        let p = hand_photo(&model, &Backgrounds::Procedural, &opt, image_seed(51, i)).unwrap();
        sides[p.is_left as usize] += 1;
        let t = p.pinhole.as_ref().unwrap();
        let depth: [f64; 21] = std::array::from_fn(|j| 0.2 * 384.0 * (t.joints[j][2] - t.joints[0][2]) / t.joints[0][2]);
        let found = Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: Some(depth), is_left: p.is_left };
        let r = reading_of(&st, &found, &p).unwrap().unwrap();
        assert_eq!((r.is_left, r.mirrored, r.source.as_deref()), (false, Some(p.is_left), Some("detector-reading")));
        let j3 = r.joints3d.as_ref().unwrap();
        // A rigid turn (and a mirror) of the camera-frame hand: every distance kept.
        for a in 0..21 {
            for b in 0..a {
                let dist = |v: &[[f64; 3]]| ((v[a][0] - v[b][0]).powi(2) + (v[a][1] - v[b][1]).powi(2) + (v[a][2] - v[b][2]).powi(2)).sqrt();
                assert!((dist(j3) - dist(&t.joints)).abs() < 1e-12, "photo {i}");
            }
        }
        // ...on the right model's side, whichever side the photo shows.
        assert_eq!(handedness(j3), right_hand, "photo {i} (left: {})", p.is_left);
        assert_eq!(handedness(&t.joints), if p.is_left { -right_hand } else { right_hand });
        // Exact keypoints are read where the 2D truth is drawn (up to the first solve's
        // depths, which the facing keypoints are drawn at).
        let (o, g) = (r.joints2d.as_ref().unwrap(), r.truth2d.as_ref().unwrap());
        let side = wildhand_model::keypoints::box_side(p.joints2d);
        let mean = o.iter().zip(g).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).sum::<f64>() / 21.0 / side;
        worst = worst.max(mean);
        // A reading on the wrong side is the right side's with the depth negated.
        let wrong = Keypoints2d { is_left: !p.is_left, depth: Some(depth.map(|z| -z)), ..found };
        assert_eq!(reading_of(&st, &wrong, &p).unwrap().unwrap(), r, "photo {i}");
    }
    assert!(sides[0] > 0 && sides[1] > 0, "both sides drawn: {sides:?}");
    assert!(worst < 0.03, "exact keypoints read {worst:.3} box sides from their truth (0.014 measured)");
}
