//! What the network reads: a hand that carries the landmark model's relative depth is read
//! by the depth network when the stages hold it, and says so; a hand without depth is read
//! by the 2D network; and the side is weighed on the 2D network's readings, so the depth
//! cannot vote for the reading it was fed (the decision is the same with or without it).

use wildhand_detect::pipeline::Evidence;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::image_seed;
use wildhand_model::{HandModel, Side, builtin::builtin};
use wildhand_pipeline::reconstruct::{Found, Inputs, Solver, Stages, camera_for, reconstruct};
use wildhand_render::photo::{PhotoOptions, hand_photo};
use wildhand_render::synth::Backgrounds;

#[test]
fn the_depth_network_reads_hands_with_depth_and_the_side_is_weighed_without_it() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let st = Stages::with_inputs(&model, Solver::Net, Inputs::Depth).unwrap();
    assert!(st.depth_net.is_some());
    let opt = PhotoOptions { left_share: 0.0, ..PhotoOptions::photo_like(384) };
    let (cam, from) = camera_for(384, 384, None, None, None);
    let mut differ = 0;
    for i in 0..4u64 {
        let p = hand_photo(&model, &Backgrounds::Procedural, &opt, image_seed(33, i)).unwrap();
        let t = p.pinhole.as_ref().unwrap();
        // A landmark model's depth: the true depth at its measured scale (about a fifth),
        // in the image's pixels.
        let depth: [f64; 21] = std::array::from_fn(|j| 0.2 * cam.focal * (t.joints[j][2] - t.joints[0][2]) / t.joints[0][2]);
        let k = Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: Some(depth), is_left: false };
        let solve = |k: &Keypoints2d, evidence: Option<Evidence>| {
            let f = Found { keypoints: k.clone(), confidence: Some(1.0), evidence, appearance: None };
            reconstruct(&st, &[f], Solver::Net, cam, from, String::new(), (384, 384)).unwrap().hands.remove(0)
        };
        let with = solve(&k, None);
        let without = solve(&Keypoints2d { depth: None, ..k.clone() }, None);
        assert_eq!((with.inputs, without.inputs), (Some(Inputs::Depth), Some(Inputs::TwoD)), "photo {i}");
        differ += (with.joints3d != without.joints3d) as usize;
        // With the evidence, the side's decision and its agreement are the 2D network's,
        // whether or not the hand carries depth; the hand that wins is read with it.
        let root = t.joints[0];
        let ev = Evidence { handedness: 0.9, depth: depth.to_vec(), world: t.joints.iter().map(|q| [q[0] - root[0], q[1] - root[1], q[2] - root[2]]).collect() };
        let (a, b) = (solve(&k, Some(ev.clone())), solve(&Keypoints2d { depth: None, ..k.clone() }, Some(ev)));
        let (sa, sb) = (a.side.as_ref().unwrap(), b.side.as_ref().unwrap());
        assert_eq!((sa.reading.as_str(), sa.agreement, a.is_left), (sb.reading.as_str(), sb.agreement, b.is_left), "photo {i}");
        assert_eq!((a.inputs, b.inputs), (Some(Inputs::Depth), Some(Inputs::TwoD)), "photo {i}");
        assert!(a.camera.is_some(), "photo {i}: the depth's reading is placed");
    }
    assert_eq!(differ, 4, "the depth changes what the network reads");
    // Stages without the depth network read a hand's depth with the 2D network.
    let plain = Stages::with_inputs(&model, Solver::Net, Inputs::TwoD).unwrap();
    let p = hand_photo(&model, &Backgrounds::Procedural, &opt, image_seed(33, 0)).unwrap();
    let k = Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: Some([0.0; 21]), is_left: false };
    let f = Found { keypoints: k, confidence: Some(1.0), evidence: None, appearance: None };
    let h = reconstruct(&plain, &[f], Solver::Net, cam, from, String::new(), (384, 384)).unwrap().hands.remove(0);
    assert_eq!(h.inputs, Some(Inputs::TwoD));
}
