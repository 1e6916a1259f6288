//! The named keypoints are the OpenPose order's slots, and the box helpers are the boxes.

use wildhand_model::keypoints::*;

#[test]
fn names_are_the_openpose_slots() {
    use Source::{Joint, Tip};
    // MANO's joints: 0 wrist, 1-3 index, 4-6 middle, 7-9 little, 10-12 ring, 13-15 thumb.
    assert_eq!(OPENPOSE_FROM_MANO[WRIST], Joint(0));
    assert_eq!(OPENPOSE_FROM_MANO[THUMB_CMC], Joint(13));
    assert_eq!(OPENPOSE_FROM_MANO[THUMB_TIP], Tip(Finger::Thumb));
    assert_eq!(OPENPOSE_FROM_MANO[INDEX_MCP], Joint(1));
    assert_eq!(OPENPOSE_FROM_MANO[MIDDLE_MCP], Joint(4));
    assert_eq!(OPENPOSE_FROM_MANO[RING_PIP], Joint(11));
    assert_eq!(OPENPOSE_FROM_MANO[LITTLE_MCP], Joint(7));
    assert_eq!(OPENPOSE_FROM_MANO[LITTLE_TIP], Tip(Finger::Little));
    assert_eq!(LITTLE_TIP + 1, NUM_KEYPOINTS);
    // Each finger's four slots run from its base to its tip.
    for (mcp, tip) in [(INDEX_MCP, INDEX_TIP), (MIDDLE_MCP, MIDDLE_TIP), (RING_MCP, RING_TIP), (LITTLE_MCP, LITTLE_TIP)] {
        assert_eq!(tip - mcp, 3);
    }
}

#[test]
fn the_tight_box_and_its_side() {
    let pts = [[3.0, -1.0], [10.0, 4.0], [-2.0, 2.5]];
    assert_eq!(tight_box(pts), [-2.0, -1.0, 10.0, 4.0]);
    assert_eq!(tight_box(pts.iter()), [-2.0, -1.0, 10.0, 4.0]);
    assert_eq!(box_side(pts), 12.0);
    // None and one point: an empty box, side 0.
    assert!(tight_box(std::iter::empty::<[f64; 2]>())[0] > tight_box(std::iter::empty::<[f64; 2]>())[2]);
    assert_eq!(box_side([[5.0, 5.0]]), 0.0);
    assert_eq!(box_side(std::iter::empty::<[f64; 2]>()), 0.0);
}
