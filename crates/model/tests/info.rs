//! A model's information: the built-in hand's counts and a hand's proportions, and the same
//! figures for its exported file as for the hand itself.

use wildhand_model::info::ModelInfo;
use wildhand_model::{Side, builtin};

#[test]
fn the_built_in_hands_information_and_its_files_agree() {
    let data = builtin::builtin(Side::Right);
    let i = ModelInfo::of(&data, "built-in".into(), Some(&builtin::SHAPE_NAMES[..])).unwrap();
    assert_eq!((i.vertices, i.joints, i.keypoints, i.num_betas, i.side), (data.num_vertices(), 16, 21, 10, Side::Right));
    assert_eq!(i.keypoint_order[0], "wrist");
    assert_eq!(i.shape_components.as_ref().map(|v| v.len()), Some(10));
    // An adult hand: wrist to middle fingertip about 15-22 cm, the knuckles' span a third.
    assert!((0.15..0.22).contains(&i.wrist_to_middle_tip_m), "{}", i.wrist_to_middle_tip_m);
    assert!((0.03..0.09).contains(&i.index_to_little_knuckles_m), "{}", i.index_to_little_knuckles_m);
    // The exported file reads back to the same figures.
    let p = std::env::temp_dir().join(format!("wildhand-info-{}.npz", std::process::id()));
    wildhand_model::save_npz(&data, &p).unwrap();
    let back = ModelInfo::of(&wildhand_model::load(&p).unwrap(), "file".into(), None).unwrap();
    let _ = std::fs::remove_file(&p);
    assert_eq!(ModelInfo { source: "file".into(), shape_components: None, ..i }, back);
    // A left hand is its own side.
    let l = ModelInfo::of(&builtin::builtin(Side::Left), "built-in".into(), None).unwrap();
    assert_eq!(l.side, Side::Left);
}
