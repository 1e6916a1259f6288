//! Axis-angle rotations (Rodrigues' formula), their derivatives and small 3-vector and
//! 3x3-matrix helpers. Matrices are row-major `[T; 9]`.

use crate::real::Real;

/// A 3-vector.
pub type Vec3<T> = [T; 3];
/// A row-major 3x3 matrix.
pub type Mat3<T> = [T; 9];

/// The identity matrix.
#[inline]
pub fn identity<T: Real>() -> Mat3<T> {
    let (o, z) = (T::one(), T::zero());
    [o, z, z, z, o, z, z, z, o]
}

/// `a * b`.
#[inline]
pub fn mat_mul<T: Real>(a: &Mat3<T>, b: &Mat3<T>) -> Mat3<T> {
    let mut c = [T::zero(); 9];
    for r in 0..3 {
        for col in 0..3 {
            c[r * 3 + col] = a[r * 3] * b[col] + a[r * 3 + 1] * b[3 + col] + a[r * 3 + 2] * b[6 + col];
        }
    }
    c
}

/// `a * v`.
#[inline]
pub fn mat_vec<T: Real>(a: &Mat3<T>, v: &Vec3<T>) -> Vec3<T> {
    [a[0] * v[0] + a[1] * v[1] + a[2] * v[2], a[3] * v[0] + a[4] * v[1] + a[5] * v[2], a[6] * v[0] + a[7] * v[1] + a[8] * v[2]]
}

/// `a^T`.
#[inline]
pub fn transpose<T: Real>(a: &Mat3<T>) -> Mat3<T> {
    [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]
}

/// `a x b`.
#[inline]
pub fn cross<T: Real>(a: &Vec3<T>, b: &Vec3<T>) -> Vec3<T> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `a . b`.
#[inline]
pub fn dot<T: Real>(a: &Vec3<T>, b: &Vec3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a + b`.
#[inline]
pub fn add<T: Real>(a: &Vec3<T>, b: &Vec3<T>) -> Vec3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
#[inline]
pub fn sub<T: Real>(a: &Vec3<T>, b: &Vec3<T>) -> Vec3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `s * a`.
#[inline]
pub fn scale<T: Real>(a: &Vec3<T>, s: T) -> Vec3<T> {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Euclidean norm.
#[inline]
pub fn norm<T: Real>(a: &Vec3<T>) -> T {
    dot(a, a).sqrt()
}

/// The cross-product matrix `[v]x`, with `[v]x w = v x w`.
#[inline]
pub fn skew<T: Real>(v: &Vec3<T>) -> Mat3<T> {
    let z = T::zero();
    [z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z]
}

/// The coefficients `(sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3)` of an angle `t`,
/// with Taylor series near zero so that they stay exact there.
#[inline]
fn coefficients<T: Real>(theta2: T) -> (T, T, T) {
    if theta2 < T::of(1e-8) {
        let t2 = theta2;
        (T::one() - t2 / T::of(6.0) + t2 * t2 / T::of(120.0), T::of(0.5) - t2 / T::of(24.0) + t2 * t2 / T::of(720.0), T::of(1.0 / 6.0) - t2 / T::of(120.0) + t2 * t2 / T::of(5040.0))
    } else {
        let t = theta2.sqrt();
        let (s, c) = t.sin_cos();
        (s / t, (T::one() - c) / theta2, (t - s) / (theta2 * t))
    }
}

/// Rodrigues' formula: the rotation matrix `exp([r]x)` of the axis-angle vector `r`
/// (axis `r / |r|`, angle `|r|` in radians).
#[inline]
pub fn rodrigues<T: Real>(r: &Vec3<T>) -> Mat3<T> {
    let (a, b, _) = coefficients(dot(r, r));
    let k = skew(r);
    let k2 = mat_mul(&k, &k);
    let mut m = identity();
    for i in 0..9 {
        m[i] = m[i] + a * k[i] + b * k2[i];
    }
    m
}

/// The left Jacobian of SO(3) at `r`: `d exp([r + d]x) = [J_l(r) d]x exp([r]x)` to first order.
#[inline]
pub fn left_jacobian<T: Real>(r: &Vec3<T>) -> Mat3<T> {
    let (_, b, c) = coefficients(dot(r, r));
    let k = skew(r);
    let k2 = mat_mul(&k, &k);
    let mut m = identity();
    for i in 0..9 {
        m[i] = m[i] + b * k[i] + c * k2[i];
    }
    m
}

/// The rotation matrix of `r` and its three partial derivatives `d R / d r_a`.
#[inline]
pub fn rodrigues_with_derivatives<T: Real>(r: &Vec3<T>) -> (Mat3<T>, [Mat3<T>; 3]) {
    let rot = rodrigues(r);
    let jl = left_jacobian(r);
    let mut d = [[T::zero(); 9]; 3];
    for (a, da) in d.iter_mut().enumerate() {
        let w = [jl[a], jl[3 + a], jl[6 + a]];
        *da = mat_mul(&skew(&w), &rot);
    }
    (rot, d)
}

/// The axis-angle vector of a rotation matrix (the inverse of [`rodrigues`] for angles in
/// `[0, pi]`).
pub fn log_map(m: &Mat3<f64>) -> Vec3<f64> {
    let tr = m[0] + m[4] + m[8];
    let cos = ((tr - 1.0) / 2.0).clamp(-1.0, 1.0);
    let theta = cos.acos();
    let w = [m[7] - m[5], m[2] - m[6], m[3] - m[1]];
    if theta < 1e-6 {
        return scale(&w, 0.5);
    }
    if std::f64::consts::PI - theta < 1e-4 {
        // Near pi: the axis is the column of (R + I) / 2 with the largest diagonal.
        let b = [(m[0] + 1.0) / 2.0, (m[4] + 1.0) / 2.0, (m[8] + 1.0) / 2.0];
        let i = if b[0] >= b[1] && b[0] >= b[2] {
            0
        } else if b[1] >= b[2] {
            1
        } else {
            2
        };
        let mut axis = [(m[i] + m[3 * i]) / 2.0, (m[3 + i] + m[3 * i + 1]) / 2.0, (m[6 + i] + m[3 * i + 2]) / 2.0];
        axis[i] = b[i];
        let n = norm(&axis);
        let mut axis = scale(&axis, 1.0 / n);
        if dot(&axis, &w) < 0.0 {
            axis = scale(&axis, -1.0);
        }
        return scale(&axis, theta);
    }
    scale(&w, theta / (2.0 * theta.sin()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn rodrigues_matches_the_quarter_turn_about_z() {
        let r = rodrigues(&[0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        // x goes to y, y goes to -x.
        assert!(close(&mat_vec(&r, &[1.0, 0.0, 0.0]), &[0.0, 1.0, 0.0], 1e-15));
        assert!(close(&mat_vec(&r, &[0.0, 1.0, 0.0]), &[-1.0, 0.0, 0.0], 1e-15));
    }

    #[test]
    fn rodrigues_is_orthonormal_and_log_inverts_it() {
        for r in [[0.3, -0.2, 0.9], [1e-9, 2e-9, -1e-9], [0.0, 3.1, 0.0], [2.0, 1.0, -0.5]] {
            let m = rodrigues(&r);
            let mtm = mat_mul(&transpose(&m), &m);
            assert!(close(&mtm, &identity(), 1e-14));
            assert!(close(&log_map(&m), &r, 1e-7), "{r:?} -> {:?}", log_map(&m));
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        for r in [[0.3, -0.2, 0.9], [1e-7, 0.0, 0.0], [0.0, 0.0, 0.0], [2.5, -1.0, 0.4]] {
            let (_, d) = rodrigues_with_derivatives(&r);
            for a in 0..3 {
                let h = 1e-6;
                let mut rp = r;
                let mut rm = r;
                rp[a] += h;
                rm[a] -= h;
                let (p, m) = (rodrigues(&rp), rodrigues(&rm));
                let fd: Vec<f64> = (0..9).map(|i| (p[i] - m[i]) / (2.0 * h)).collect();
                assert!(close(&d[a], &fd, 1e-8), "r {r:?} axis {a}: {:?} vs {fd:?}", d[a]);
            }
        }
    }
}
