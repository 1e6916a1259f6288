//! Tracking as MediaPipe's hand tracker does it: the landmarks of one frame give the region
//! the landmark model looks at in the next, so the palm detector runs only to find new
//! hands; each hand keeps its number while it is tracked.

use wildhand_detect::Region;

/// The landmarks (MediaPipe and OpenPose order) a tracked region is cut around: the wrist,
/// the thumb's first three and every finger's first two joints (the palm and the fingers'
/// bases, which move less than the tips).
pub const REGION_LANDMARKS: [usize; 12] = [0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18];

/// How much larger than the landmarks' rotated box the next region is (MediaPipe's 2.0).
pub const REGION_SCALE: f64 = 2.0;

/// How far the next region's centre moves along the hand's axis, in box heights (MediaPipe's
/// -0.1: towards the fingers).
pub const REGION_SHIFT: f64 = -0.1;

/// The region the landmark model looks at next, from a hand's 21 keypoints (pixels): turned
/// so the wrist is below the middle of the index, middle and ring fingers' bases, around the
/// box of [`REGION_LANDMARKS`] in that turned frame, squared on its long side, scaled by
/// [`REGION_SCALE`] and shifted by [`REGION_SHIFT`].
pub fn region_from_landmarks(k: &[[f64; 2]; 21]) -> Region {
    let (x0, y0) = (k[0][0], k[0][1]);
    let mid = |d: usize| ((k[5][d] + k[13][d]) / 2.0 + k[9][d]) / 2.0;
    let (x1, y1) = (mid(0), mid(1));
    let r = std::f64::consts::FRAC_PI_2 - (-(y1 - y0)).atan2(x1 - x0);
    let rotation = r - 2.0 * std::f64::consts::PI * ((r + std::f64::consts::PI) / (2.0 * std::f64::consts::PI)).floor();
    let (c, s) = (rotation.cos(), rotation.sin());
    let pts: Vec<[f64; 2]> = REGION_LANDMARKS.iter().map(|&i| k[i]).collect();
    let aabb = wildhand_model::keypoints::tight_box(pts.iter());
    let c0 = [(aabb[0] + aabb[2]) / 2.0, (aabb[1] + aabb[3]) / 2.0];
    // The points in the region's frame: x along (cos r, sin r), y along (-sin r, cos r).
    let local = pts.iter().map(|p| {
        let (dx, dy) = (p[0] - c0[0], p[1] - c0[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    });
    let lb = wildhand_model::keypoints::tight_box(local);
    let (lx, ly) = ((lb[0] + lb[2]) / 2.0, (lb[1] + lb[3]) / 2.0);
    let (w, h) = (lb[2] - lb[0], lb[3] - lb[1]);
    let ly = ly + h * REGION_SHIFT;
    let (cx, cy) = (c0[0] + c * lx - s * ly, c0[1] + s * lx + c * ly);
    let side = w.max(h) * REGION_SCALE;
    Region { cx, cy, w: side, h: side, rotation }
}

/// The side of the tight box of 21 keypoints (its longer side, pixels): the scale a hand's
/// speed is measured in.
pub fn box_side(k: &[[f64; 2]]) -> f64 {
    wildhand_model::keypoints::box_side(k).max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An upright right hand: wrist at the bottom, fingers up (v down).
    fn upright() -> [[f64; 2]; 21] {
        let mut k = [[0.0; 2]; 21];
        k[0] = [100.0, 200.0];
        for f in 0..5 {
            for j in 0..4 {
                let x = 70.0 + 15.0 * f as f64;
                k[1 + 4 * f + j] = [x, 170.0 - 20.0 * j as f64 - if f == 0 { -30.0 } else { 0.0 }];
            }
        }
        k
    }

    #[test]
    fn an_upright_hand_gives_an_unturned_region_around_its_palm() {
        let k = upright();
        let r = region_from_landmarks(&k);
        // The middle finger's base is straight above the wrist: no turn.
        assert!(r.rotation.abs() < 1e-12, "{}", r.rotation);
        // Every keypoint of the region's set lies inside the region.
        for &i in &REGION_LANDMARKS {
            let (dx, dy) = (k[i][0] - r.cx, k[i][1] - r.cy);
            assert!(dx.abs() < r.w / 2.0 && dy.abs() < r.h / 2.0, "landmark {i}");
        }
        assert_eq!(r.w, r.h);
    }

    #[test]
    fn turning_the_hand_turns_the_region_with_it() {
        let k = upright();
        let r0 = region_from_landmarks(&k);
        let a: f64 = 0.7;
        let (c, s) = (a.cos(), a.sin());
        let o = [130.0, 160.0];
        let turn = |p: [f64; 2]| [o[0] + c * (p[0] - o[0]) - s * (p[1] - o[1]), o[1] + s * (p[0] - o[0]) + c * (p[1] - o[1])];
        let r1 = region_from_landmarks(&k.map(turn));
        assert!((r1.rotation - r0.rotation - a).abs() < 1e-9, "{} {}", r1.rotation, r0.rotation);
        let want = turn([r0.cx, r0.cy]);
        assert!((r1.cx - want[0]).abs() < 1e-9 && (r1.cy - want[1]).abs() < 1e-9);
        assert!((r1.w - r0.w).abs() < 1e-9);
    }
}
