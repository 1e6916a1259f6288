//! Powell's dogleg trust-region method for nonlinear least squares, as in Madsen, Nielsen and
//! Tingleff, *Methods for Non-Linear Least Squares Problems* (2004), section 3.3, with
//! Moré's diagonal scaling of the variables.
//!
//! Minimises `F(x) = |r(x)|^2` given the residuals `r` and their Jacobian `J`.

/// A least-squares problem: `m` residuals of `n` variables.
pub trait Problem {
    /// `(m, n)`.
    fn dims(&self) -> (usize, usize);
    /// Writes `r(x)` (`m` values) and, when asked, `J(x)` (`m x n`, row-major).
    fn eval(&self, x: &[f64], r: &mut [f64], jac: Option<&mut [f64]>);
}

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Most iterations (accepted or not).
    pub max_iterations: usize,
    /// Stop when `|J^T r|_inf` is below this.
    pub gradient_tol: f64,
    /// Stop when a step is below `step_tol (|x| + step_tol)` in the scaled variables.
    pub step_tol: f64,
    /// Stop when an accepted Gauss-Newton step (one the trust region did not cut short)
    /// lowers `F` by less than this fraction.
    pub relative_tol: f64,
    /// The initial trust radius (scaled variables).
    pub initial_radius: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options { max_iterations: 100, gradient_tol: 1e-10, step_tol: 1e-10, relative_tol: 1e-10, initial_radius: 1.0 }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The gradient vanished.
    Gradient,
    /// The step became negligible.
    Step,
    /// The objective stopped decreasing.
    RelativeDecrease,
    /// The iteration limit.
    MaxIterations,
}

/// The result of a solve.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The solution.
    pub x: Vec<f64>,
    /// `F(x) = |r(x)|^2`.
    pub cost: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Residual evaluations.
    pub evaluations: usize,
    /// Why it stopped.
    pub stop: Stop,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

/// Solves `(A + lambda I) x = b` for symmetric positive semi-definite `A` (`n x n`) by
/// Cholesky, raising `lambda` from zero until the factorisation succeeds.
fn solve_spd(n: usize, a: &[f64], b: &[f64], x: &mut [f64], l: &mut [f64]) {
    let scale = (0..n).map(|i| a[i * n + i]).fold(0.0f64, f64::max).max(1e-300);
    let mut lambda = 0.0;
    loop {
        l.copy_from_slice(&a[..n * n]);
        for i in 0..n {
            l[i * n + i] += lambda;
        }
        let mut ok = true;
        'f: for j in 0..n {
            let (row_j, rest) = l[j * n..].split_at_mut(n);
            let d = row_j[..j].iter().fold(row_j[j], |d, &x| d - x * x);
            if d <= 1e-14 * scale {
                ok = false;
                break 'f;
            }
            let d = d.sqrt();
            row_j[j] = d;
            let row_j = &row_j[..j];
            for row_i in rest.chunks_exact_mut(n) {
                let s = row_i[..j].iter().zip(row_j).fold(row_i[j], |s, (&a, &b)| s - a * b);
                row_i[j] = s / d;
            }
        }
        if ok {
            break;
        }
        lambda = if lambda == 0.0 { 1e-12 * scale } else { lambda * 10.0 };
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * x[k];
        }
        x[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= l[k * n + i] * x[k];
        }
        x[i] = s / l[i * n + i];
    }
}

/// Minimises `|r(x)|^2` from `x0`.
pub fn solve(p: &dyn Problem, x0: &[f64], opt: &Options) -> Report {
    let (m, n) = p.dims();
    let mut x = x0.to_vec();
    let mut r = vec![0.0; m];
    let mut jac = vec![0.0; m * n];
    p.eval(&x, &mut r, Some(&mut jac));
    let mut evaluations = 1;
    let mut cost = r.iter().map(|v| v * v).sum::<f64>();
    let mut d = vec![0.0; n]; // Moré's scaling, never decreasing
    let (mut g, mut jtj, mut chol) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n * n]);
    let (mut hgn, mut hsd, mut h, mut jg) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; m]);
    // A vector of the scaled variables taken back to the unscaled ones (v / D): the gradient
    // for the steepest-descent step, then each step tried.
    let (mut xn, mut rn, mut unscaled) = (vec![0.0; n], vec![0.0; m], vec![0.0; n]);
    let mut radius = opt.initial_radius;
    // Normal equations in scaled variables z = D x: J~ = J D^-1.
    // Row by row over each row's non-zero span: regularisation rows hold one entry and rows
    // of missing observations none, so this costs about the sum of squared row fill-ins.
    // The rows with any non-zero entry (inactive penalty rows have none).
    let mut active: Vec<usize> = Vec::with_capacity(m);
    let normal = |jac: &[f64], r: &[f64], d: &mut [f64], g: &mut [f64], jtj: &mut [f64], active: &mut Vec<usize>| {
        jtj.fill(0.0);
        active.clear();
        let mut jtr = vec![0.0; n];
        for i in 0..m {
            let row = &jac[i * n..(i + 1) * n];
            // The row's non-zero span: penalty rows fill a few columns or none.
            let Some(lo) = row.iter().position(|v| *v != 0.0) else { continue };
            let hi = n - row.iter().rev().position(|v| *v != 0.0).unwrap_or(0);
            active.push(i);
            let ri = r[i];
            // Zeros inside the span add nothing (and skipping them costs more in branches
            // than it saves).
            for a in lo..hi {
                let va = row[a];
                jtr[a] += va * ri;
                for (t, &vb) in jtj[a * n + a..a * n + hi].iter_mut().zip(&row[a..hi]) {
                    *t += va * vb;
                }
            }
        }
        for j in 0..n {
            d[j] = d[j].max(jtj[j * n + j].sqrt()).max(1e-12);
        }
        for a in 0..n {
            g[a] = jtr[a] / d[a];
            for b in a..n {
                let v = jtj[a * n + b] / (d[a] * d[b]);
                jtj[a * n + b] = v;
                jtj[b * n + a] = v;
            }
        }
    };
    normal(&jac, &r, &mut d, &mut g, &mut jtj, &mut active);
    let inf = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let mut iterations = 0;
    let mut stop = if inf(&g) <= opt.gradient_tol { Stop::Gradient } else { Stop::MaxIterations };
    // The steepest-descent and Gauss-Newton steps depend on the normal equations alone: a
    // rejected step leaves them as they were, so they are recomputed only after a move.
    let mut fresh = true;
    let (mut gg, mut ngn, mut nsd) = (0.0, 0.0, 0.0);
    while stop == Stop::MaxIterations && iterations < opt.max_iterations {
        iterations += 1;
        if fresh {
            // Steepest descent: the minimiser of the linear model along -g.
            jg.fill(0.0);
            for j in 0..n {
                unscaled[j] = g[j] / d[j];
            }
            for &i in &active {
                jg[i] = dot(&jac[i * n..(i + 1) * n], &unscaled);
            }
            gg = dot(&g, &g);
            let alpha = gg / jg.iter().map(|v| v * v).sum::<f64>().max(1e-300);
            for j in 0..n {
                hsd[j] = -alpha * g[j];
            }
            let neg_g: Vec<f64> = g.iter().map(|v| -v).collect();
            solve_spd(n, &jtj, &neg_g, &mut hgn, &mut chol);
            (ngn, nsd) = (norm(&hgn), norm(&hsd));
            fresh = false;
        }
        let newton = ngn <= radius;
        if newton {
            h.copy_from_slice(&hgn);
        } else if nsd >= radius {
            let k = radius / gg.sqrt();
            for j in 0..n {
                h[j] = -k * g[j];
            }
        } else {
            // The point where the dogleg path leaves the trust region.
            let (mut ab, mut bb) = (0.0, 0.0);
            for j in 0..n {
                let diff = hgn[j] - hsd[j];
                ab += hsd[j] * diff;
                bb += diff * diff;
            }
            let c = nsd * nsd - radius * radius;
            let beta = if ab <= 0.0 { (-ab + (ab * ab - bb * c).sqrt()) / bb } else { -c / (ab + (ab * ab - bb * c).sqrt()) };
            for j in 0..n {
                h[j] = hsd[j] + beta * (hgn[j] - hsd[j]);
            }
        }
        let xs_norm: f64 = x.iter().zip(&d).map(|(a, b)| (a * b) * (a * b)).sum::<f64>().sqrt();
        if norm(&h) <= opt.step_tol * (xs_norm + opt.step_tol) {
            stop = Stop::Step;
            break;
        }
        for j in 0..n {
            unscaled[j] = h[j] / d[j];
            xn[j] = x[j] + unscaled[j];
        }
        p.eval(&xn, &mut rn, None);
        evaluations += 1;
        let new_cost: f64 = rn.iter().map(|v| v * v).sum();
        // Predicted decrease of the linear model: F - |r + J h|^2 = -2 g.h - |J h|^2.
        let mut jh2 = 0.0;
        for &i in &active {
            let v = dot(&jac[i * n..(i + 1) * n], &unscaled);
            jh2 += v * v;
        }
        let gh = dot(&g, &h);
        let predicted = -2.0 * gh - jh2;
        let rho = if predicted > 0.0 { (cost - new_cost) / predicted } else { -1.0 };
        if rho > 0.0 && new_cost.is_finite() {
            let decrease = cost - new_cost;
            x.copy_from_slice(&xn);
            p.eval(&x, &mut r, Some(&mut jac));
            evaluations += 1;
            cost = r.iter().map(|v| v * v).sum();
            normal(&jac, &r, &mut d, &mut g, &mut jtj, &mut active);
            fresh = true;
            if inf(&g) <= opt.gradient_tol {
                stop = Stop::Gradient;
            } else if newton && decrease <= opt.relative_tol * cost.max(1e-300) {
                // Only a full Gauss-Newton step that barely helps means convergence; a
                // short step inside a small trust region may just be cautious.
                stop = Stop::RelativeDecrease;
            }
        }
        if rho > 0.75 {
            radius = radius.max(3.0 * norm(&h));
        } else if rho < 0.25 {
            radius /= 2.0;
            let xs_norm: f64 = x.iter().zip(&d).map(|(a, b)| (a * b) * (a * b)).sum::<f64>().sqrt();
            if radius <= opt.step_tol * (xs_norm + opt.step_tol) {
                stop = Stop::Step;
            }
        }
    }
    Report { x, cost, iterations, evaluations, stop }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock's function as least squares: r = (10 (y - x^2), 1 - x).
    struct Rosenbrock;
    impl Problem for Rosenbrock {
        fn dims(&self) -> (usize, usize) {
            (2, 2)
        }
        fn eval(&self, x: &[f64], r: &mut [f64], jac: Option<&mut [f64]>) {
            r[0] = 10.0 * (x[1] - x[0] * x[0]);
            r[1] = 1.0 - x[0];
            if let Some(j) = jac {
                j.copy_from_slice(&[-20.0 * x[0], 10.0, -1.0, 0.0]);
            }
        }
    }

    #[test]
    fn finds_the_rosenbrock_minimum() {
        let rep = solve(&Rosenbrock, &[-1.2, 1.0], &Options::default());
        assert!((rep.x[0] - 1.0).abs() < 1e-8 && (rep.x[1] - 1.0).abs() < 1e-8, "{rep:?}");
        assert!(rep.cost < 1e-16);
    }

    /// A linear problem: the first Gauss-Newton step inside the region is exact.
    struct Linear;
    impl Problem for Linear {
        fn dims(&self) -> (usize, usize) {
            (3, 2)
        }
        fn eval(&self, x: &[f64], r: &mut [f64], jac: Option<&mut [f64]>) {
            r[0] = x[0] + 2.0 * x[1] - 3.0;
            r[1] = 3.0 * x[0] - x[1] - 1.0;
            r[2] = x[0] + x[1] - 2.5;
            if let Some(j) = jac {
                j.copy_from_slice(&[1.0, 2.0, 3.0, -1.0, 1.0, 1.0]);
            }
        }
    }

    #[test]
    fn solves_linear_least_squares_exactly() {
        let rep = solve(&Linear, &[0.0, 0.0], &Options { initial_radius: 1e3, ..Default::default() });
        // Normal equations by hand: J^T J = [[11, 0], [0, 6]], J^T b = [8.5, 7.5].
        let (x0, x1) = (8.5 / 11.0, 7.5 / 6.0);
        assert!((rep.x[0] - x0).abs() < 1e-12 && (rep.x[1] - x1).abs() < 1e-12, "{rep:?}");
    }
}
