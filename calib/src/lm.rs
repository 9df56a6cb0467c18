//! Levenberg–Marquardt for small dense least-squares problems (cold start, localization).

use crate::gp::linalg::{Cholesky, product};
use faer::Mat;

#[derive(Clone, Copy, Debug, PartialEq)]
/// Levenberg–Marquardt settings.
#[non_exhaustive]
pub struct LmConfig {
    /// Accepted steps at most.
    pub max_iterations: usize,
    /// Stop when a step lowers the cost by less than this fraction.
    pub tolerance: f64,
}

impl Default for LmConfig {
    fn default() -> Self {
        LmConfig { max_iterations: 200, tolerance: 1e-14 }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
/// How a minimisation ended.
pub struct LmSummary {
    /// Accepted steps.
    pub iterations: usize,
    /// ½ Σ r² at the end.
    pub cost: f64,
    /// Whether it stopped on the tolerance (rather than the step limit or no progress).
    pub converged: bool,
}

/// Minimise ½‖r(x)‖² from `x`. `residuals(x, jacobian)` returns r and, when asked, fills the
/// Jacobian (rows: residuals; columns: parameters). `free` masks parameters held fixed.
pub fn minimise(
    x: &mut [f64],
    free: &[bool],
    cfg: &LmConfig,
    mut residuals: impl FnMut(&[f64], Option<&mut Mat<f64>>) -> Vec<f64>,
) -> LmSummary {
    let n = x.len();
    let cost = |r: &[f64]| 0.5 * r.iter().map(|v| v * v).sum::<f64>();
    let probe = residuals(x, None);
    let m = probe.len();
    let mut jac = Mat::<f64>::zeros(m, n);
    let mut r = residuals(x, Some(&mut jac));
    let mut c0 = cost(&r);
    let mut lambda = 1e-3;
    for it in 0..cfg.max_iterations {
        for (c, &f) in free.iter().enumerate() {
            if !f {
                for k in 0..m {
                    jac[(k, c)] = 0.0;
                }
            }
        }
        let jtj = product(jac.transpose(), jac.as_ref());
        let jtr: Vec<f64> = (0..n).map(|c| (0..m).map(|k| jac[(k, c)] * r[k]).sum()).collect();
        let mut improved = false;
        for _ in 0..40 {
            // (JᵀJ + λ diag(JᵀJ) + ε I) δ = −Jᵀ r; held parameters get δ = 0.
            let a = Mat::from_fn(n, n, |i, j| if i == j { jtj[(i, i)] * (1.0 + lambda) + 1e-12 } else { jtj[(i, j)] });
            let Some(llt) = Cholesky::new(a.as_ref()) else {
                lambda *= 10.0;
                continue;
            };
            let rhs = Mat::from_fn(n, 1, |i, _| if free[i] { -jtr[i] } else { 0.0 });
            let delta = llt.solve(rhs.as_ref());
            let trial: Vec<f64> = (0..n).map(|i| x[i] + if free[i] { delta[(i, 0)] } else { 0.0 }).collect();
            let ct = cost(&residuals(&trial, None));
            if ct < c0 {
                let rel = (c0 - ct) / c0.max(f64::MIN_POSITIVE);
                x.copy_from_slice(&trial);
                r = residuals(x, Some(&mut jac));
                c0 = ct;
                lambda = (lambda / 3.0).max(1e-15);
                improved = true;
                if rel < cfg.tolerance || c0 == 0.0 {
                    return LmSummary { iterations: it + 1, cost: c0, converged: true };
                }
                break;
            }
            lambda *= 2.0;
        }
        if !improved {
            // No step lowers the cost: a minimum to machine precision.
            return LmSummary { iterations: it + 1, cost: c0, converged: true };
        }
    }
    LmSummary { iterations: cfg.max_iterations, cost: c0, converged: false }
}
