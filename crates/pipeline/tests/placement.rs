//! The hand's place in the camera's frame: placed as the view facing it sees it, the
//! network's hand of a pinhole render's exact keypoints is nearer the truth than the
//! pinhole refit of its weak-perspective hand, and its image is the photo's.

use wildhand_model::builtin::builtin;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::image_seed;
use wildhand_model::{HandModel, Side};
use wildhand_pipeline::photos3d::score;
use wildhand_pipeline::reconstruct::{Found, Solver, Stages, camera_for, reconstruct};
use wildhand_render::photo::{PhotoOptions, hand_photo};
use wildhand_render::synth::Backgrounds;

/// Each render's exact keypoints solved by `solver` and placed facing and by the refit:
/// the root-aligned errors (mm) and the camera-frame keypoints' pinhole images' mean
/// distance from the render's keypoints (px).
fn placed(st: &mut Stages<'_>, solver: Solver, n: u64) -> Vec<[(f64, f64); 2]> {
    let opt = PhotoOptions::photo_like(384);
    let model = st.model;
    (0..n)
        .map(|i| {
            let p = hand_photo(model, &Backgrounds::Procedural, &opt, image_seed(808, i)).unwrap();
            let truth = p.pinhole.as_ref().unwrap();
            let (cam, from) = camera_for(384, 384, None, None, None);
            let k = Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: None, is_left: p.is_left };
            [true, false].map(|facing| {
                st.facing = facing;
                let scene = reconstruct(st, &[Found { keypoints: k.clone(), confidence: None, evidence: None, appearance: None }], solver, cam, from, String::new(), (384, 384)).unwrap();
                let c = scene.hands[0].camera.as_ref().unwrap();
                assert_eq!(c.method, if facing { "facing" } else { "refit" }, "render {i}");
                let image: f64 = c
                    .joints3d
                    .iter()
                    .zip(&p.joints2d)
                    .map(|(q, x)| {
                        let u = cam.project(q).unwrap();
                        (u[0] - x[0]).hypot(u[1] - x[1])
                    })
                    .sum::<f64>()
                    / 21.0;
                (score(&c.joints3d, &truth.joints, None, &truth.vertices).root_mm, image)
            })
        })
        .collect()
}

#[test]
fn facing_placement_reads_a_pinhole_image_better_than_the_refit() {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    let mut st = Stages::new(&model, Solver::Net).unwrap();
    st.side = None;
    let r = placed(&mut st, Solver::Net, 60);
    let mean = |f: &dyn Fn(&[(f64, f64); 2]) -> f64| r.iter().map(f).sum::<f64>() / r.len() as f64;
    let (facing, refit) = (mean(&|x| x[0].0), mean(&|x| x[1].0));
    // Perspective misread as weak perspective bends the hand; undone, it is nearer the
    // truth (13.8 against 16.5 mm on these 60 renders).
    assert!(facing < 0.92 * refit, "facing {facing:.1} mm against refit {refit:.1} mm");
    let better = r.iter().filter(|x| x[0].0 < x[1].0).count();
    assert!(better * 5 >= r.len() * 3, "facing is nearer on {better} of {}", r.len());
    // The facing hand's pinhole image is the network's reading of the photo's keypoints:
    // no farther from them than the refit's image of the weak hand (8.3 against 8.8 px).
    let (image, refit_image) = (mean(&|x| x[0].1), mean(&|x| x[1].1));
    assert!(image < refit_image + 0.5, "the facing hand's image is {image:.1} px from the keypoints, the refit's {refit_image:.1}");
}
