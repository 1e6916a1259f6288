//! What the fit's tests share.

/// The worst relative difference between a Jacobian (`r.len() x n`, row-major, at `x`) and
/// central finite differences of `eval` (step 1e-6).
pub fn worst_jacobian_error(r: &[f64], jac: &[f64], x: &[f64], eval: &dyn Fn(&[f64]) -> Vec<f64>) -> f64 {
    let n = x.len();
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let h = 1e-6;
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[k] += h;
        xm[k] -= h;
        let (rp, rm) = (eval(&xp), eval(&xm));
        for i in 0..r.len() {
            let fd = (rp[i] - rm[i]) / (2.0 * h);
            worst = worst.max((fd - jac[i * n + k]).abs() / (1.0 + fd.abs()));
        }
    }
    worst
}
