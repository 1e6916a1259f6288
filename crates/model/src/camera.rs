//! The paper's weak-perspective camera, `x = s Pi(R X) + t`, and the random cameras that
//! synthetic data and tests draw.

use crate::rng::SplitMix64;
use crate::rotation::{Mat3, mat_vec, rodrigues};

/// A weak-perspective camera. R rotates the hand (posed with zero global_orient) about the
/// origin; Pi keeps x and y; image u points right and v down, pixel centres at whole numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeakPerspective {
    /// Axis-angle rotation R.
    pub rot: [f64; 3],
    /// Image translation t (pixels).
    pub t: [f64; 2],
    /// Scale s (pixels per metre).
    pub s: f64,
}

impl WeakPerspective {
    /// R as a matrix.
    pub fn matrix(&self) -> Mat3<f64> {
        rodrigues(&self.rot)
    }
    /// `R X`.
    pub fn rotate(&self, p: &[f64; 3]) -> [f64; 3] {
        mat_vec(&self.matrix(), p)
    }
    /// `s Pi(R X) + t`.
    pub fn project(&self, p: &[f64; 3]) -> [f64; 2] {
        let q = self.rotate(p);
        [self.s * q[0] + self.t[0], self.s * q[1] + self.t[1]]
    }
}

/// A rotation drawn uniformly over SO(3) (a normalised Gaussian quaternion), as axis-angle.
pub fn uniform_rotation(rng: &mut SplitMix64) -> [f64; 3] {
    let q: [f64; 4] = std::array::from_fn(|_| rng.normal());
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (w, v) = (q[3] / n, [q[0] / n, q[1] / n, q[2] / n]);
    let (w, v) = if w < 0.0 { (-w, v.map(|x| -x)) } else { (w, v) };
    let vn = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if vn < 1e-12 {
        return [0.0; 3];
    }
    let angle = 2.0 * vn.atan2(w);
    v.map(|x| x / vn * angle)
}

/// Scale and translation that frame points already rotated by R (`rotated`, metres) in a
/// `size`-pixel square crop as the paper's crop does: the keypoints' tight square box is
/// `size / 2.2` across, times a factor in [0.85, 1.15], centred to within 10 pixels.
pub fn frame_in_crop(rotated: &[[f64; 3]], size: f64, rng: &mut SplitMix64) -> (f64, [f64; 2]) {
    let (lo, hi) = rotated.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6);
    let s = size / 2.2 / side * rng.range(0.85, 1.15);
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let t = [size / 2.0 - s * centre[0] + rng.range(-10.0, 10.0), size / 2.0 - s * centre[1] + rng.range(-10.0, 10.0)];
    (s, t)
}
