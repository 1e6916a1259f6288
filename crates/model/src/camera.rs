//! The paper's weak-perspective camera, `x = s Pi(R X) + t`, and the random cameras that
//! synthetic data and tests draw.

use crate::rng::SplitMix64;
use crate::rotation::{Mat3, mat_vec, rodrigues};

/// The crop's side over the tight box of a hand's keypoints (the paper's protocol): every
/// crop, crop default and framing of a hand in a crop uses this one value.
pub const CROP_SCALE: f64 = 2.2;

/// The side of a hand crop, pixels: the paper's network input, the crop data sets, the
/// view the 2D network's keypoints are drawn in.
pub const CROP_SIDE: u32 = 320;

/// The side of a typical hand's tight keypoint box, metres: the scale a network's output
/// starts from (a crop of `size` pixels frames `CROP_SCALE` such boxes).
pub const TYPICAL_HAND_M: f64 = 0.17;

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
/// `size / CROP_SCALE` across, times a factor in [0.85, 1.15], centred to within 10 pixels.
pub fn frame_in_crop(rotated: &[[f64; 3]], size: f64, rng: &mut SplitMix64) -> (f64, [f64; 2]) {
    let (lo, hi) = rotated.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6);
    let s = size / CROP_SCALE / side * rng.range(0.85, 1.15);
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let t = [size / 2.0 - s * centre[0] + rng.range(-10.0, 10.0), size / 2.0 - s * centre[1] + rng.range(-10.0, 10.0)];
    (s, t)
}

/// A pinhole camera in the image's pixels: `x = f (X / Z, Y / Z) + c`, on points in the
/// camera's frame (metres; x right, y down, z forward, as the image's u and v). Pixel
/// centres are at whole numbers, so the centre of a `w x h` image is `((w - 1) / 2, (h - 1) / 2)`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pinhole {
    /// Focal length (pixels; square pixels).
    pub focal: f64,
    /// Principal point (pixels).
    pub principal: [f64; 2],
}

impl Pinhole {
    /// The camera of a `w x h` image with focal length `focal` and the principal point at
    /// the image's centre.
    pub fn centred(focal: f64, w: u32, h: u32) -> Pinhole {
        Pinhole { focal, principal: [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0] }
    }

    /// The intrinsic matrix K (row-major).
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        [[self.focal, 0.0, self.principal[0]], [0.0, self.focal, self.principal[1]], [0.0, 0.0, 1.0]]
    }

    /// The ray through a pixel: the camera-frame point at depth 1 that it images.
    pub fn ray(&self, p: &[f64; 2]) -> [f64; 3] {
        [(p[0] - self.principal[0]) / self.focal, (p[1] - self.principal[1]) / self.focal, 1.0]
    }

    /// The image of a camera-frame point, or `None` at or behind the camera.
    pub fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        (p[2] > 1e-9).then(|| [self.focal * p[0] / p[2] + self.principal[0], self.focal * p[1] / p[2] + self.principal[1]])
    }
}

/// Where a hand seen through a weak-perspective camera sits in a pinhole camera's frame:
/// camera-frame points are `rotation * p + translation` for the weak camera's points
/// `p = R X`.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// The rotation taking `R X` into the camera's frame (a hand off the optical axis is
    /// seen from the side a little: weak perspective looks along z, the pinhole along the ray).
    pub rotation: Mat3<f64>,
    /// The translation (metres).
    pub translation: [f64; 3],
    /// RMS distance (pixels) between the pinhole images of the placed points and their
    /// weak-perspective images.
    pub rms_px: f64,
    /// The largest such distance (pixels).
    pub max_px: f64,
}

/// The closed-form translation: the weak-perspective scale `s` is `f / Z` at the depth of
/// the points' centroid `c` (of `rotated`, points `R X` in metres), so `T_z = f / s - c_z`,
/// and the centroid's pinhole image is its weak-perspective image, so
/// `T_xy = (t - principal) / s`.
pub fn weak_to_pinhole(weak: &WeakPerspective, rotated: &[[f64; 3]], cam: &Pinhole) -> [f64; 3] {
    let n = rotated.len().max(1) as f64;
    let cz = rotated.iter().map(|p| p[2]).sum::<f64>() / n;
    [(weak.t[0] - cam.principal[0]) / weak.s, (weak.t[1] - cam.principal[1]) / weak.s, cam.focal / weak.s - cz]
}

/// The minimal rotation taking the optical axis `(0, 0, 1)` to the direction of `ray`.
pub fn axis_to_ray(ray: &[f64; 3]) -> Mat3<f64> {
    let ray = crate::rotation::scale(ray, 1.0 / crate::rotation::norm(ray).max(1e-12));
    let axis = crate::rotation::cross(&[0.0, 0.0, 1.0], &ray);
    let sin = crate::rotation::norm(&axis);
    if sin > 1e-12 { rodrigues(&crate::rotation::scale(&axis, sin.atan2(ray[2]) / sin)) } else { crate::rotation::identity() }
}

/// A pinhole camera turned about its centre to look straight at a hand, and the
/// weak-perspective view that a hand seen that way stands for.
///
/// A network or a fit that reads keypoints as weak perspective (`s Pi(R X) + t`) misreads
/// a pinhole's image twice: off the optical axis the hand is seen obliquely, and nearer
/// joints are drawn larger than farther ones. The turn removes the first: the turned
/// camera's axis is the ray through the keypoints' mean direction, and a pinhole's
/// image maps into the turned one exactly (a homography). The second needs each joint's
/// depth `d` relative to the hand's mean depth `Z`: the pinhole draws it at
/// `c + (x - c) Z / (Z + d)` where weak perspective draws it at `x`, so
/// [`FacingView::to_weak`] scales it back by `(Z + d) / Z`. A solve on those keypoints
/// gives a weak-perspective hand whose pinhole placement in the turned camera is rigid
/// and closed-form ([`FacingView::place`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FacingView {
    /// The camera (its own focal length and principal point are the turned camera's).
    pub camera: Pinhole,
    /// The rotation taking the camera's frame into the turned camera's.
    pub turn: Mat3<f64>,
}

impl FacingView {
    /// The camera turned to face the mean direction of the rays through `points` (pixels)
    /// whose `weights` are positive; `None` when none is.
    pub fn towards(camera: &Pinhole, points: &[[f64; 2]], weights: &[f64]) -> Option<FacingView> {
        let mut sum = [0.0; 3];
        for (p, _) in points.iter().zip(weights).filter(|(_, w)| **w > 0.0) {
            let r = camera.ray(p);
            let n = crate::rotation::norm(&r);
            sum = [sum[0] + r[0] / n, sum[1] + r[1] / n, sum[2] + r[2] / n];
        }
        let n = crate::rotation::norm(&sum);
        if n.is_nan() || n <= 0.0 {
            return None;
        }
        Some(FacingView { camera: *camera, turn: crate::rotation::transpose(&axis_to_ray(&sum)) })
    }

    /// A pixel of the camera's image in the turned camera's image; `None` for a ray at or
    /// behind the turned camera's image plane.
    pub fn point(&self, p: &[f64; 2]) -> Option<[f64; 2]> {
        self.camera.project(&mat_vec(&self.turn, &self.camera.ray(p)))
    }

    /// A 3D direction or point of the camera's frame in the turned camera's.
    pub fn turned(&self, p: &[f64; 3]) -> [f64; 3] {
        mat_vec(&self.turn, p)
    }

    /// A turned-camera pixel `p` of a joint at depth `d` (metres, relative to the hand's
    /// mean depth `z`) where weak perspective at that mean depth would draw it.
    pub fn to_weak(&self, p: &[f64; 2], d: f64, z: f64) -> [f64; 2] {
        let k = (z + d) / z;
        let c = self.camera.principal;
        [c[0] + (p[0] - c[0]) * k, c[1] + (p[1] - c[1]) * k]
    }

    /// The rigid placement in the camera's frame of a hand solved on [`FacingView::to_weak`]'s
    /// keypoints: `weak` its camera in the turned view, `rotated` its points `R X`. Its
    /// points are `rotation * p + translation` in the camera's frame, and the pinhole draws
    /// each where `weak` does after `to_weak` is undone.
    pub fn place(&self, weak: &WeakPerspective, rotated: &[[f64; 3]]) -> (Mat3<f64>, [f64; 3]) {
        let back = crate::rotation::transpose(&self.turn);
        (back, mat_vec(&back, &weak_to_pinhole(weak, rotated, &self.camera)))
    }
}

/// The rigid placement (rotation and translation) of `rotated` (points `R X`, metres) whose
/// pinhole images best match their weak-perspective images `s Pi(R X) + t`, least squares
/// in pixels. It starts from [`weak_to_pinhole`] with the points turned to face along the
/// ray through their centroid, then runs damped Gauss-Newton on a rotation increment and
/// the centroid's position. The shape is kept, so the mesh is the same rigid body in both
/// cameras. What is left is what no rigid placement removes: perspective's foreshortening,
/// about `(s d)^2 / (2 f)` pixels for points `d` metres from the centroid along the line of
/// sight, and, off the optical axis, the stretch of an oblique view (a share of about
/// `1 / cos(angle off axis) - 1` of the hand's image).
pub fn place(weak: &WeakPerspective, rotated: &[[f64; 3]], cam: &Pinhole) -> Placement {
    let n = rotated.len().max(1) as f64;
    let c = rotated.iter().fold([0.0; 3], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]);
    let q: Vec<[f64; 3]> = rotated.iter().map(|p| [p[0] - c[0], p[1] - c[1], p[2] - c[2]]).collect();
    let target: Vec<[f64; 2]> = rotated.iter().map(|p| [weak.s * p[0] + weak.t[0], weak.s * p[1] + weak.t[1]]).collect();
    let t0 = weak_to_pinhole(weak, rotated, cam);
    let mut centre = [c[0] + t0[0], c[1] + t0[1], c[2] + t0[2]];
    let mut rc = axis_to_ray(&centre);
    let cost = |rc: &Mat3<f64>, centre: &[f64; 3]| placement_residuals(&q, &target, cam, rc, centre).0.iter().map(|r| r * r).sum::<f64>();
    let mut e = cost(&rc, &centre);
    let mut lambda = 1e-6;
    for _ in 0..50 {
        let (r, j) = placement_residuals(&q, &target, cam, &rc, &centre);
        let mut a = [[0.0; 6]; 6];
        let mut g = [0.0; 6];
        for (ri, ji) in r.iter().zip(&j) {
            for x in 0..6 {
                g[x] += ji[x] * ri;
                for y in 0..6 {
                    a[x][y] += ji[x] * ji[y];
                }
            }
        }
        let mut improved = false;
        while lambda < 1e12 {
            let mut ad = a;
            for (x, row) in ad.iter_mut().enumerate() {
                row[x] += lambda * (1.0 + a[x][x]);
            }
            let Some(step) = solve6(ad, g) else { break };
            let rc2 = crate::rotation::mat_mul(&rodrigues(&[-step[0], -step[1], -step[2]]), &rc);
            let c2 = [centre[0] - step[3], centre[1] - step[4], centre[2] - step[5]];
            let e2 = if q.iter().all(|p| mat_vec(&rc2, p)[2] + c2[2] > 1e-6) { cost(&rc2, &c2) } else { f64::INFINITY };
            if e2 < e {
                (rc, centre, e, improved) = (rc2, c2, e2, true);
                lambda = (lambda / 10.0).max(1e-12);
                break;
            }
            lambda *= 10.0;
        }
        if !improved || e < 1e-24 {
            break;
        }
    }
    let rcc = mat_vec(&rc, &c);
    let translation = [centre[0] - rcc[0], centre[1] - rcc[1], centre[2] - rcc[2]];
    let errs: Vec<f64> = rotated
        .iter()
        .zip(&target)
        .map(|(p, x)| {
            let v = mat_vec(&rc, p);
            cam.project(&[v[0] + translation[0], v[1] + translation[1], v[2] + translation[2]]).map_or(f64::INFINITY, |u| ((u[0] - x[0]).powi(2) + (u[1] - x[1]).powi(2)).sqrt())
        })
        .collect();
    let m = errs.len().max(1) as f64;
    Placement { rotation: rc, translation, rms_px: (errs.iter().map(|e| e * e).sum::<f64>() / m).sqrt(), max_px: errs.iter().cloned().fold(0.0, f64::max) }
}

/// The residuals of [`place`]: `pinhole(rc q + centre) - x` for points `q` about their
/// centroid (two per point, u then v), and their Jacobian (rows of 6) with respect to a
/// rotation increment `d` (`rc` becomes `rodrigues(d) rc`, at `d = 0`) and to `centre`.
pub fn placement_residuals(q: &[[f64; 3]], target: &[[f64; 2]], cam: &Pinhole, rc: &Mat3<f64>, centre: &[f64; 3]) -> (Vec<f64>, Vec<[f64; 6]>) {
    let (mut r, mut j) = (vec![], vec![]);
    for (p, x) in q.iter().zip(target) {
        let w = mat_vec(rc, p);
        let v = [w[0] + centre[0], w[1] + centre[1], w[2] + centre[2]];
        let f = cam.focal / v[2];
        r.push(f * v[0] + cam.principal[0] - x[0]);
        r.push(f * v[1] + cam.principal[1] - x[1]);
        // d pi / d v, then d v / d d = -[w]x (a left increment), d v / d centre = I.
        let du = [f, 0.0, -f * v[0] / v[2]];
        let dv = [0.0, f, -f * v[1] / v[2]];
        let row = |d: [f64; 3]| -> [f64; 6] {
            // d(v)/d(d_k) = e_k x w.
            let dk = |k: usize| -> f64 {
                let e = [(k == 0) as u8 as f64, (k == 1) as u8 as f64, (k == 2) as u8 as f64];
                let c = crate::rotation::cross(&e, &w);
                d[0] * c[0] + d[1] * c[1] + d[2] * c[2]
            };
            [dk(0), dk(1), dk(2), d[0], d[1], d[2]]
        };
        j.push(row(du));
        j.push(row(dv));
    }
    (r, j)
}

/// Solves a 6x6 system by Gaussian elimination with partial pivoting, `None` when singular.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let piv = (col..6).max_by(|&i, &k| a[i][col].abs().total_cmp(&a[k][col].abs()))?;
        if a[piv][col].abs() <= 1e-300 || a[piv][col].is_nan() {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..6 {
            let f = a[row][col] / a[col][col];
            for k in col..6 {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}
