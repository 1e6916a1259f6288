//! The floating-point types the model computes in.

use num_traits::{Float, FromPrimitive};
use std::fmt::Debug;

/// A floating-point type the model can compute in: `f32` or `f64`.
pub trait Real: Float + FromPrimitive + Debug + Default + Send + Sync + 'static {
    /// Converts from `f64` (model data is stored in `f64`).
    fn of(x: f64) -> Self;
    /// Converts to `f64`.
    fn to64(self) -> f64;
    /// `c = alpha * a * b + beta * c` on row-major matrices: `a` is `m x k`, `b` is `k x n`.
    #[allow(clippy::too_many_arguments)]
    fn gemm(m: usize, k: usize, n: usize, a: &[Self], b: &[Self], beta: Self, c: &mut [Self]);
}

macro_rules! impl_real {
    ($t:ty, $f:path) => {
        impl Real for $t {
            #[inline(always)]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to64(self) -> f64 {
                self as f64
            }
            fn gemm(m: usize, k: usize, n: usize, a: &[Self], b: &[Self], beta: Self, c: &mut [Self]) {
                assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "gemm: slice too short");
                if m == 0 || n == 0 {
                    return;
                }
                if m <= 4 {
                    // A few rows: packing the right-hand matrix (as the blocked kernel does)
                    // costs more than the product, so accumulate rows directly.
                    for r in 0..m {
                        let row = &mut c[r * n..(r + 1) * n];
                        if beta == 0.0 {
                            row.fill(0.0);
                        } else if beta != 1.0 {
                            row.iter_mut().for_each(|x| *x *= beta);
                        }
                        for (kk, &x) in a[r * k..(r + 1) * k].iter().enumerate() {
                            if x != 0.0 {
                                for (cv, &bv) in row.iter_mut().zip(&b[kk * n..(kk + 1) * n]) {
                                    *cv += x * bv;
                                }
                            }
                        }
                    }
                    return;
                }
                // SAFETY: the slices are at least as long as the row-major matrices they hold
                // (checked above), the strides describe exactly those layouts, and `c` does not
                // alias `a` or `b` (it is borrowed mutably).
                unsafe {
                    $f(m, k, n, 1.0, a.as_ptr(), k as isize, 1, b.as_ptr(), n as isize, 1, beta, c.as_mut_ptr(), n as isize, 1);
                }
            }
        }
    };
}

impl_real!(f32, matrixmultiply::sgemm);
impl_real!(f64, matrixmultiply::dgemm);
