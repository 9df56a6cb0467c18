//! A penalised cubic regression spline (P-spline, Eilers & Marx 1996): cubic B-splines on
//! equally spaced knots, a second-difference penalty, the smoothing chosen by generalised
//! cross-validation. Evaluation outside the fitted range holds the end values.

use crate::gp::linalg::Cholesky;
use faer::Mat;

#[derive(Clone, Debug, PartialEq)]
/// A uniform cubic B-spline y(x) fitted by penalised least squares (GCV).
pub struct Spline {
    lo: f64,
    hi: f64,
    segments: usize,
    coef: Vec<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why a spline cannot be fitted.
pub enum SplineError {
    #[error("a spline needs at least 4 points with distinct x, got {0}")]
    /// Too few distinct points.
    TooFew(usize),
    #[error("the penalised normal equations are singular")]
    /// The system is singular for every penalty tried.
    Singular,
}

/// The four non-zero uniform cubic B-spline values at local coordinate t ∈ [0, 1).
#[inline]
fn basis(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [(1.0 - t).powi(3) / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0, (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0]
}

impl Spline {
    fn locate(&self, x: f64) -> (usize, f64) {
        let u = ((x.clamp(self.lo, self.hi) - self.lo) / (self.hi - self.lo)) * self.segments as f64;
        let seg = (u as usize).min(self.segments - 1);
        (seg, u - seg as f64)
    }

    /// y(x), held constant beyond the knots.
    pub fn eval(&self, x: f64) -> f64 {
        let (seg, t) = self.locate(x);
        basis(t).iter().enumerate().map(|(k, b)| b * self.coef[seg + k]).sum()
    }

    /// Fit y(x) with weights (1 for none), `segments` knot intervals, smoothing by GCV.
    pub fn fit(x: &[f64], y: &[f64], segments: usize) -> Result<Spline, SplineError> {
        let n = x.len().min(y.len());
        let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if n < 4 || !(hi > lo) {
            return Err(SplineError::TooFew(n));
        }
        let segments = segments.clamp(1, (n / 2).max(1));
        let p = segments + 3;
        let mut s = Spline { lo, hi, segments, coef: vec![0.0; p] };
        // BᵀB and Bᵀy.
        let mut btb = Mat::<f64>::zeros(p, p);
        let mut bty = vec![0.0; p];
        for k in 0..n {
            let (seg, t) = s.locate(x[k]);
            let b = basis(t);
            for a in 0..4 {
                bty[seg + a] += b[a] * y[k];
                for c in 0..4 {
                    btb[(seg + a, seg + c)] += b[a] * b[c];
                }
            }
        }
        // DᵀD for second differences.
        let mut dtd = Mat::<f64>::zeros(p, p);
        for r in 0..p.saturating_sub(2) {
            let d = [1.0, -2.0, 1.0];
            for a in 0..3 {
                for c in 0..3 {
                    dtd[(r + a, r + c)] += d[a] * d[c];
                }
            }
        }
        let solve = |lambda: f64| -> Option<(Vec<f64>, f64)> {
            let a = Mat::from_fn(p, p, |i, j| btb[(i, j)] + lambda * dtd[(i, j)] + if i == j { 1e-10 } else { 0.0 });
            let llt = Cholesky::new(a.as_ref())?;
            let rhs = Mat::from_fn(p, 1, |i, _| bty[i]);
            let c = llt.solve(rhs.as_ref());
            // Effective degrees of freedom tr((BᵀB + λDᵀD)⁻¹ BᵀB).
            let h = llt.solve(btb.as_ref());
            Some(((0..p).map(|i| c[(i, 0)]).collect(), (0..p).map(|i| h[(i, i)]).sum()))
        };
        let mut best: Option<(f64, Vec<f64>)> = None;
        for e in -6..=8 {
            let lambda = 10f64.powi(e);
            let Some((coef, edf)) = solve(lambda) else { continue };
            s.coef = coef.clone();
            let rss: f64 = (0..n).map(|k| (y[k] - s.eval(x[k])).powi(2)).sum();
            let denom = (1.0 - edf / n as f64).powi(2);
            let gcv = if denom > 0.0 { rss / n as f64 / denom } else { f64::INFINITY };
            if best.as_ref().is_none_or(|(g, _)| gcv < *g) {
                best = Some((gcv, coef));
            }
        }
        let (_, coef) = best.ok_or(SplineError::Singular)?;
        s.coef = coef;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_smooth_curve_under_noise() {
        let x: Vec<f64> = (0..400).map(|k| k as f64 / 399.0 * 2.0).collect();
        let f = |x: f64| 0.1 * (2.0 * x).sin() - 0.05 * x;
        // Deterministic "noise": a fast oscillation the spline must smooth away.
        let y: Vec<f64> = x.iter().map(|&x| f(x) + 0.02 * (97.0 * x).sin()).collect();
        let s = Spline::fit(&x, &y, 20).unwrap();
        let worst = x.iter().map(|&x| (s.eval(x) - f(x)).abs()).fold(0.0, f64::max);
        assert!(worst < 0.006, "{worst}");
        // Outside the range the end values hold.
        assert!((s.eval(5.0) - s.eval(2.0)).abs() < 1e-15);
    }

    #[test]
    fn too_few_points_is_an_error() {
        assert_eq!(Spline::fit(&[1.0, 2.0], &[0.0, 1.0], 5), Err(SplineError::TooFew(2)));
    }
}
