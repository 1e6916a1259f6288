//! The project's one mirror: the plane `x = 0` of a camera (`u = 0` of an image frame, or
//! an image's vertical centre line), which takes a left hand into the right-hand model's
//! view and back. A hand's 3D points, its image points and pixels, and its axis-angle
//! rotations each have their form here, so that every mirror agrees with
//! [`crate::data::ManoData::mirrored`].

use crate::data::mirror_axis_angle;

/// A mirror that is applied or not: `Mirror(is_left)` takes a left hand into the right
/// model's view, and, being its own inverse, back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mirror(pub bool);

impl Mirror {
    /// A 3D point (camera axes): x negated.
    pub fn point3(self, p: [f64; 3]) -> [f64; 3] {
        if self.0 { [-p[0], p[1], p[2]] } else { p }
    }

    /// A point of an image frame whose mirror line is `u = 0`: u negated.
    pub fn point2(self, p: [f64; 2]) -> [f64; 2] {
        if self.0 { [-p[0], p[1]] } else { p }
    }

    /// A pixel position of an image `width` pixels wide, mirrored about its centre line
    /// (pixel centres at integers): `u` becomes `width - 1 - u`, as flipping the image does.
    pub fn pixel(self, p: [f64; 2], width: f64) -> [f64; 2] {
        if self.0 { [width - 1.0 - p[0], p[1]] } else { p }
    }

    /// An axis-angle rotation, as the model's pose is mirrored: `(x, y, z)` becomes
    /// `(x, -y, -z)`.
    pub fn axis_angle(self, v: [f64; 3]) -> [f64; 3] {
        let mut v = v;
        if self.0 {
            mirror_axis_angle(&mut v);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::{mat_vec, rodrigues};

    /// The mirrored rotation turns the mirrored point where the rotation turns the point,
    /// mirrored: `M R M = R'` for `M = diag(-1, 1, 1)`.
    #[test]
    fn mirrored_rotation_commutes_with_the_mirrored_point() {
        let m = Mirror(true);
        let r = [0.3, -0.7, 1.1];
        let p = [0.02, -0.05, 0.4];
        let lhs = mat_vec(&rodrigues(&m.axis_angle(r)), &m.point3(p));
        let rhs = m.point3(mat_vec(&rodrigues(&r), &p));
        for i in 0..3 {
            assert!((lhs[i] - rhs[i]).abs() < 1e-12, "{lhs:?} {rhs:?}");
        }
        assert_eq!(Mirror(false).point3(p), p);
        assert_eq!(m.pixel(m.pixel([3.25, 7.0], 640.0), 640.0), [3.25, 7.0]);
        assert_eq!(m.pixel([0.0, 1.0], 640.0), [639.0, 1.0]);
    }
}
