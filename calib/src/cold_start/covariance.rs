//! The covariance of a cold-start fit: the sandwich s²·A⁺BA⁺ (`docs/cold-start.md`, "Standard
//! errors").
//!
//! The fit weighs each row by the σ of ζ alone; the error a per-node fit cannot explain also
//! holds the link's own static multipath (`link_sigma_m`). With A = JᵀJ of the weighted rows
//! and B = Jᵀ diag(v) J, where v is each row's variance over the variance the weights assume
//! ((σ_se/σ_fit)²; 1 for a prior row), the covariance is s²·A⁺BA⁺. s² is the residuals' scale
//! measured in the σ the standard errors use. When the weights carry the link term too, v = 1
//! and this is the Gauss–Newton s²·A⁺. The pseudo-inverse drops what the data cannot fix:
//! the layout's rigid motions.

use crate::gp::linalg::{product, symmetric_eigen};
use faer::{Mat, MatRef};

/// The covariance of x at a fit, in x's units squared.
pub(super) struct Covariance {
    /// A's eigenvalues and eigenvectors, those above 10⁻⁹ of the largest kept.
    vals: Vec<f64>,
    vecs: Mat<f64>,
    kept: Vec<usize>,
    s2: f64,
    /// Vᵀ B V over the kept eigenvectors; `None` when every ratio is 1, where it is Λ and
    /// the covariance is the Gauss–Newton s²·A⁺, computed as such.
    middle: Option<Mat<f64>>,
}

impl Covariance {
    /// From the weighted Jacobian `jac` (one row per residual in `r`), each row's variance
    /// ratio `v` and the degrees of freedom `dof` (> 0).
    ///
    /// Returns `None` when A's eigen-decomposition fails.
    pub fn new(jac: MatRef<f64>, r: &[f64], v: &[f64], dof: usize) -> Option<Covariance> {
        let s2 = r.iter().zip(v).map(|(r, v)| r * r / v).sum::<f64>() / dof as f64;
        let a = product(jac.transpose(), jac);
        let (vals, vecs) = symmetric_eigen(a.as_ref())?;
        let largest = vals.iter().copied().fold(0.0, f64::max);
        let kept: Vec<usize> = (0..vals.len()).filter(|&k| vals[k] > 1e-9 * largest).collect();
        let middle = v.iter().any(|v| *v != 1.0).then(|| {
            let n = jac.ncols();
            // J V over the kept eigenvectors, each row scaled by √v: (JV)ᵀ(JV) = Vᵀ B V.
            let jv = Mat::<f64>::from_fn(jac.nrows(), kept.len(), |row, a| {
                v[row].sqrt() * (0..n).map(|c| jac[(row, c)] * vecs[(c, kept[a])]).sum::<f64>()
            });
            product(jv.transpose(), jv.as_ref())
        });
        Some(Covariance { vals, vecs, kept, s2, middle })
    }

    /// A⁺'s diagonal at `column`: the variance of x[column] in the weights' own units, before
    /// s² scales it (what a prior row of weight 1/σ² alone would put at σ²).
    pub fn unscaled_var(&self, column: usize) -> f64 {
        self.kept.iter().map(|&k| self.vecs[(column, k)].powi(2) / self.vals[k]).sum()
    }

    /// Standard deviation of Σ coef·x[column] over the `(column, coef)` given.
    pub fn sd(&self, terms: &[(usize, f64)]) -> f64 {
        let w: Vec<f64> =
            self.kept.iter().map(|&k| terms.iter().map(|&(c, f)| f * self.vecs[(c, k)]).sum::<f64>()).collect();
        let var: f64 = match &self.middle {
            None => self.kept.iter().zip(&w).map(|(&k, w)| w * w / self.vals[k]).sum(),
            Some(m) => {
                let u: Vec<f64> = self.kept.iter().zip(&w).map(|(&k, w)| w / self.vals[k]).collect();
                (0..u.len()).map(|a| u[a] * (0..u.len()).map(|b| m[(a, b)] * u[b]).sum::<f64>()).sum()
            }
        };
        (self.s2 * var).max(0.0).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight line through three points, y = a + b·t, weighted by σ = 1: the textbook
    /// covariance s²(JᵀJ)⁻¹ when v = 1.
    #[test]
    fn with_unit_ratios_it_is_the_gauss_newton_covariance() {
        let t = [0.0, 1.0, 2.0];
        let jac = Mat::<f64>::from_fn(3, 2, |r, c| if c == 0 { 1.0 } else { t[r] });
        let r = [0.1, -0.2, 0.1];
        let cov = Covariance::new(jac.as_ref(), &r, &[1.0; 3], 1).unwrap();
        // JᵀJ = [[3, 3], [3, 5]], its inverse [[5, −3], [−3, 3]]/6; s² = 0.06.
        let s2 = 0.06;
        assert!((cov.sd(&[(0, 1.0)]) - (s2 * 5.0 / 6.0_f64).sqrt()).abs() < 1e-12);
        assert!((cov.sd(&[(1, 1.0)]) - (s2 * 3.0 / 6.0_f64).sqrt()).abs() < 1e-12);
        // var(a + b) = (5 − 6 + 3)/6 · s².
        assert!((cov.sd(&[(0, 1.0), (1, 1.0)]) - (s2 * 2.0 / 6.0_f64).sqrt()).abs() < 1e-12);
    }

    /// The mean of two rows weighted 1 and 1/4 (σ 1 and 2) whose true σ are both 2: the
    /// estimate (4 y₁ + y₂)/5 has variance (16·4 + 4)/25 = 2.72, which the sandwich gives with
    /// s² = 1 (residuals chosen so that Σ r²/v = dof).
    #[test]
    fn the_sandwich_gives_the_variance_of_a_misweighted_mean() {
        let jac = Mat::<f64>::from_fn(2, 1, |r, _| if r == 0 { 1.0 } else { 0.5 });
        let v = [4.0, 1.0];
        let r = [2.0, 0.0];
        let cov = Covariance::new(jac.as_ref(), &r, &v, 1).unwrap();
        assert!((cov.sd(&[(0, 1.0)]) - 2.72_f64.sqrt()).abs() < 1e-12, "{}", cov.sd(&[(0, 1.0)]));
    }

    /// A translation the data cannot fix is dropped: two unknowns seen only through their
    /// difference have a finite standard error for it.
    #[test]
    fn a_direction_the_data_cannot_fix_is_dropped() {
        let jac = Mat::<f64>::from_fn(2, 2, |_, c| if c == 0 { 1.0 } else { -1.0 });
        let cov = Covariance::new(jac.as_ref(), &[0.5, -0.5], &[1.0; 2], 1).unwrap();
        // A = [[2, −2], [−2, 2]], A⁺ = A/16; var(x₀ − x₁) = s²·(2+2+2+2)/16 = 0.5·0.5.
        assert!((cov.sd(&[(0, 1.0), (1, -1.0)]) - 0.5).abs() < 1e-12);
    }
}
