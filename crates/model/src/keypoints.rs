//! Keypoint orders. This module owns the one mapping between MANO's 16 joints plus five
//! fingertip vertices and the 21-keypoint OpenPose / CMU / FreiHAND order used at every
//! external boundary.

/// The number of keypoints at every external boundary.
pub const NUM_KEYPOINTS: usize = 21;

// The 21 keypoints by name (OpenPose / CMU / FreiHAND order: the wrist, then each finger
// from its base to its tip).
/// Keypoint 0 of the 21-keypoint order.
pub const WRIST: usize = 0;
/// Keypoint 1 of the 21-keypoint order.
pub const THUMB_CMC: usize = 1;
/// Keypoint 2 of the 21-keypoint order.
pub const THUMB_MCP: usize = 2;
/// Keypoint 3 of the 21-keypoint order.
pub const THUMB_IP: usize = 3;
/// Keypoint 4 of the 21-keypoint order.
pub const THUMB_TIP: usize = 4;
/// Keypoint 5 of the 21-keypoint order.
pub const INDEX_MCP: usize = 5;
/// Keypoint 6 of the 21-keypoint order.
pub const INDEX_PIP: usize = 6;
/// Keypoint 7 of the 21-keypoint order.
pub const INDEX_DIP: usize = 7;
/// Keypoint 8 of the 21-keypoint order.
pub const INDEX_TIP: usize = 8;
/// Keypoint 9 of the 21-keypoint order.
pub const MIDDLE_MCP: usize = 9;
/// Keypoint 10 of the 21-keypoint order.
pub const MIDDLE_PIP: usize = 10;
/// Keypoint 11 of the 21-keypoint order.
pub const MIDDLE_DIP: usize = 11;
/// Keypoint 12 of the 21-keypoint order.
pub const MIDDLE_TIP: usize = 12;
/// Keypoint 13 of the 21-keypoint order.
pub const RING_MCP: usize = 13;
/// Keypoint 14 of the 21-keypoint order.
pub const RING_PIP: usize = 14;
/// Keypoint 15 of the 21-keypoint order.
pub const RING_DIP: usize = 15;
/// Keypoint 16 of the 21-keypoint order.
pub const RING_TIP: usize = 16;
/// Keypoint 17 of the 21-keypoint order.
pub const LITTLE_MCP: usize = 17;
/// Keypoint 18 of the 21-keypoint order.
pub const LITTLE_PIP: usize = 18;
/// Keypoint 19 of the 21-keypoint order.
pub const LITTLE_DIP: usize = 19;
/// Keypoint 20 of the 21-keypoint order.
pub const LITTLE_TIP: usize = 20;

/// The tight box `[u0, v0, u1, v1]` of 2D points (`[MAX, MAX, MIN, MIN]` for none).
pub fn tight_box<P: std::borrow::Borrow<[f64; 2]>>(points: impl IntoIterator<Item = P>) -> [f64; 4] {
    points.into_iter().fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, p| {
        let p = p.borrow();
        [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])]
    })
}

/// The longer side of the tight box of 2D points (pixels; 0 for none or one).
pub fn box_side<P: std::borrow::Borrow<[f64; 2]>>(points: impl IntoIterator<Item = P>) -> f64 {
    let b = tight_box(points);
    (b[2] - b[0]).max(b[3] - b[1]).max(0.0)
}

pub use crate::data::{FINGERS, Finger};

/// Where a keypoint comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// A MANO joint (0..16).
    Joint(usize),
    /// The fingertip vertex of a finger.
    Tip(Finger),
}

/// OpenPose keypoint `k` (0 wrist; 1-4 thumb, 5-8 index, 9-12 middle, 13-16 ring,
/// 17-20 little, each from base to tip) as a MANO joint or fingertip.
pub const OPENPOSE_FROM_MANO: [Source; NUM_KEYPOINTS] = {
    use Source::{Joint as J, Tip as T};
    [J(0), J(13), J(14), J(15), T(Finger::Thumb), J(1), J(2), J(3), T(Finger::Index), J(4), J(5), J(6), T(Finger::Middle), J(10), J(11), J(12), T(Finger::Ring), J(7), J(8), J(9), T(Finger::Little)]
};

/// HO3D's keypoint order (v2 and v3, its annotations and its evaluator's `pred.json`):
/// MANO's 16 joints in MANO order, then the fingertips thumb, index, middle, ring, little.
/// `HO3D_FROM_OPENPOSE[k]` is where OpenPose keypoint `k` goes.
pub const HO3D_FROM_OPENPOSE: [usize; NUM_KEYPOINTS] = {
    let mut out = [0; NUM_KEYPOINTS];
    let mut k = 0;
    while k < NUM_KEYPOINTS {
        out[k] = match OPENPOSE_FROM_MANO[k] {
            Source::Joint(j) => j,
            Source::Tip(f) => crate::data::NUM_JOINTS + f as usize,
        };
        k += 1;
    }
    out
};

/// The names of the 21 keypoints in OpenPose order.
pub const KEYPOINT_NAMES: [&str; NUM_KEYPOINTS] = [
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    "index_mcp",
    "index_pip",
    "index_dip",
    "index_tip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "middle_tip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "ring_tip",
    "little_mcp",
    "little_pip",
    "little_dip",
    "little_tip",
];

/// The names of MANO's 16 joints in MANO order.
pub const MANO_JOINT_NAMES: [&str; 16] =
    ["wrist", "index1", "index2", "index3", "middle1", "middle2", "middle3", "little1", "little2", "little3", "ring1", "ring2", "ring3", "thumb1", "thumb2", "thumb3"];

/// The 20 bones of the 21-keypoint skeleton as (parent, child) keypoint pairs in OpenPose
/// order.
pub const SKELETON: [(usize, usize); 20] =
    [(0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (0, 9), (9, 10), (10, 11), (11, 12), (0, 13), (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19), (19, 20)];

/// Gathers the 21 OpenPose-order keypoints (`out`, 63 values) from the 16 posed joints
/// (`joints`, 48 values) and the posed vertices (`vertices`, `3 V` values).
pub fn gather<T: Copy>(joints: &[T], vertices: &[T], tips: &[u32; 5], out: &mut [T]) {
    for (k, src) in OPENPOSE_FROM_MANO.iter().enumerate() {
        let p = match *src {
            Source::Joint(j) => &joints[3 * j..3 * j + 3],
            Source::Tip(f) => {
                let v = tips[f as usize] as usize;
                &vertices[3 * v..3 * v + 3]
            }
        };
        out[3 * k..3 * k + 3].copy_from_slice(p);
    }
}

/// The vertices whose centroid is the palm centre, STB's root keypoint: those moved by the
/// root joint alone (rest skinning weight on joint 0 at least 0.99, so the set moves
/// rigidly with the palm) whose projection on the wrist-to-middle-knuckle axis falls in the
/// middle 60% of it. Taking both the back and the palm side of that band puts the centroid
/// inside the hand, half-way along the metacarpals, where STB's annotators put theirs. It
/// works for any MANO-form model, the official one included.
pub fn palm_centre_vertices(data: &crate::ManoData) -> Vec<usize> {
    let j = data.rest_joints();
    let (w, m) = (j[0], j[4]);
    let axis = [m[0] - w[0], m[1] - w[1], m[2] - w[2]];
    let len2 = axis.iter().map(|a| a * a).sum::<f64>().max(1e-12);
    (0..data.num_vertices())
        .filter(|&i| data.weights[i * 16] >= 0.99)
        .filter(|&i| {
            let p = data.vertex(i);
            let t = ((p[0] - w[0]) * axis[0] + (p[1] - w[1]) * axis[1] + (p[2] - w[2]) * axis[2]) / len2;
            (0.2..=0.8).contains(&t)
        })
        .collect()
}

/// The palm centre of posed vertices (`3 V` values) as the centroid of `ids`.
pub fn palm_centre<T: crate::Real>(vertices: &[T], ids: &[usize]) -> [T; 3] {
    let n = T::of(ids.len().max(1) as f64);
    let mut c = [T::zero(); 3];
    for &i in ids {
        for d in 0..3 {
            c[d] = c[d] + vertices[3 * i + d] / n;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mano_joint_and_tip_appears_once() {
        let mut joints = [0; 16];
        let mut tips = [0; 5];
        for s in OPENPOSE_FROM_MANO {
            match s {
                Source::Joint(j) => joints[j] += 1,
                Source::Tip(f) => tips[f as usize] += 1,
            }
        }
        assert_eq!(joints, [1; 16]);
        assert_eq!(tips, [1; 5]);
    }

    #[test]
    fn skeleton_parents_follow_the_mano_tree() {
        // Each skeleton bone's child keypoint, if a joint, has as MANO parent the parent keypoint's joint.
        for (p, c) in SKELETON {
            if let (Source::Joint(pj), Source::Joint(cj)) = (OPENPOSE_FROM_MANO[p], OPENPOSE_FROM_MANO[c]) {
                assert_eq!(crate::data::MANO_PARENTS[cj], Some(pj), "bone {p}->{c}");
            }
        }
    }
}
