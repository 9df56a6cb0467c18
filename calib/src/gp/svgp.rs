//! One whitened sparse variational GP: u = L v, L = chol(K_mm + jitter I), q(v) = N(m, S Sᵀ).
//!
//! Marginals at inputs X: A = L⁻¹ K_mx, mean = Aᵀ m + μ0,
//! var = σ² − Σ_i A_in² + Σ_j (Sᵀ A)_jn², KL = ½(‖S‖² + ‖m‖² − M − 2 Σ log|S_ii|)
//! (the oracle's docstring). `backward` turns ∂F/∂mean and ∂F/∂var into the gradient of every
//! parameter by reverse-mode algebra, written out by hand.

use super::kernel::{ArdRbf, KernelGrad};
use super::{GpError, PAR};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{solve_lower_triangular_in_place, solve_upper_triangular_in_place};
use faer::{Accum, Col, Mat, MatRef, Side};
use serde::{Deserialize, Serialize};

/// Jitter added to K_mm, and how often it may grow tenfold when the factorisation fails.
pub const JITTER: f64 = 1e-6;
pub const JITTER_RETRIES: usize = 5;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Svgp {
    pub kernel: ArdRbf,
    /// Inducing inputs, M × D.
    #[serde(with = "super::serde_mat")]
    pub z: Mat<f64>,
    /// Variational mean of the whitened inducing values.
    pub m: Vec<f64>,
    /// Lower-triangular square root of the variational covariance, M × M.
    #[serde(with = "super::serde_mat")]
    pub s: Mat<f64>,
    /// Constant prior mean (μ0 of g; 0 for b).
    pub mean0: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SvgpGrad {
    pub kernel: KernelGrad,
    pub z: Mat<f64>,
    pub m: Vec<f64>,
    /// Lower triangle only.
    pub s: Mat<f64>,
    pub mean0: f64,
}

impl SvgpGrad {
    pub fn zeros(m: usize, dim: usize) -> Self {
        SvgpGrad {
            kernel: KernelGrad::zeros(dim),
            z: Mat::zeros(m, dim),
            m: vec![0.0; m],
            s: Mat::zeros(m, m),
            mean0: 0.0,
        }
    }
}

/// Marginals at a set of inputs and what `backward` needs from the forward pass.
pub struct Marginals {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub kl: f64,
    l: Mat<f64>,
    kmm: Mat<f64>,
    kmx: Mat<f64>,
    a: Mat<f64>,
    sta: Mat<f64>,
}

impl Svgp {
    pub fn inducing(&self) -> usize {
        self.z.nrows()
    }

    pub fn dim(&self) -> usize {
        self.z.ncols()
    }

    /// L = chol(K_mm + jitter I), retrying with 10× the jitter up to `JITTER_RETRIES` times.
    pub fn cholesky(&self) -> Result<(Mat<f64>, Mat<f64>), GpError> {
        let kmm = self.kernel.cross(self.z.as_ref(), self.z.as_ref());
        let m = kmm.nrows();
        let mut jitter = JITTER;
        for _ in 0..=JITTER_RETRIES {
            let shifted = Mat::from_fn(m, m, |i, j| kmm[(i, j)] + if i == j { jitter } else { 0.0 });
            if let Ok(llt) = shifted.llt(Side::Lower) {
                return Ok((llt.L().to_owned(), kmm));
            }
            jitter *= 10.0;
        }
        Err(GpError::Cholesky { inducing: m, jitter: jitter / 10.0 })
    }

    /// The KL term KL(q(v) ‖ N(0, I)).
    pub fn kl(&self) -> f64 {
        let m = self.inducing();
        let mut sum = 0.0;
        for j in 0..m {
            for i in j..m {
                sum += self.s[(i, j)].powi(2);
            }
        }
        let logdet: f64 = (0..m).map(|i| self.s[(i, i)].abs().ln()).sum();
        0.5 * (sum + self.m.iter().map(|x| x * x).sum::<f64>() - m as f64 - 2.0 * logdet)
    }

    /// Marginal means and variances at the rows of `x`.
    pub fn marginals(&self, x: MatRef<'_, f64>) -> Result<Marginals, GpError> {
        let (l, kmm) = self.cholesky()?;
        let kmx = self.kernel.cross(self.z.as_ref(), x);
        let mut a = kmx.clone();
        solve_lower_triangular_in_place(l.as_ref(), a.as_mut(), PAR);
        let s = lower(self.s.as_ref());
        let mut sta = Mat::<f64>::zeros(a.nrows(), a.ncols());
        matmul(sta.as_mut(), Accum::Replace, s.transpose(), a.as_ref(), 1.0, PAR);
        let n = x.nrows();
        let mcol = Col::from_fn(self.m.len(), |i| self.m[i]);
        let mut mean = vec![0.0; n];
        let mut var = vec![0.0; n];
        for j in 0..n {
            let ac = a.col(j);
            let sc = sta.col(j);
            mean[j] = ac.iter().zip(mcol.iter()).map(|(x, y)| x * y).sum::<f64>() + self.mean0;
            var[j] =
                self.kernel.variance - ac.iter().map(|x| x * x).sum::<f64>() + sc.iter().map(|x| x * x).sum::<f64>();
        }
        Ok(Marginals { mean, var, kl: self.kl(), l, kmm, kmx, a, sta })
    }

    /// Add to `grad` the gradient of F = Σ_n (dmean_n · mean_n + dvar_n · var_n) + dkl · KL,
    /// i.e. back-propagate upstream derivatives through `marginals(x)`.
    pub fn backward(
        &self,
        x: MatRef<'_, f64>,
        fwd: &Marginals,
        dmean: &[f64],
        dvar: &[f64],
        dkl: f64,
        grad: &mut SvgpGrad,
    ) {
        let (mm, n) = (fwd.a.nrows(), fwd.a.ncols());
        let s = lower(self.s.as_ref());
        // Direct terms.
        grad.mean0 += dmean.iter().sum::<f64>();
        grad.kernel.variance += dvar.iter().sum::<f64>();
        // ∂F/∂m = A dmean;  ∂F/∂S = 2 A diag(dvar) (SᵀA)ᵀ.
        let mut a_dv = fwd.a.clone();
        for j in 0..n {
            let scale = dvar[j];
            a_dv.col_mut(j).iter_mut().for_each(|v| *v *= scale);
        }
        for i in 0..mm {
            grad.m[i] += fwd.a.row(i).iter().zip(dmean).map(|(a, d)| a * d).sum::<f64>();
        }
        let mut ds = Mat::<f64>::zeros(mm, mm);
        matmul(ds.as_mut(), Accum::Replace, a_dv.as_ref(), fwd.sta.as_ref().transpose(), 2.0, PAR);
        // ∂F/∂A = m dmeanᵀ + 2 (S Sᵀ − I) A diag(dvar) = m dmeanᵀ + 2 S (Sᵀ A dv) − 2 A dv.
        let mut sta_dv = fwd.sta.clone();
        for j in 0..n {
            let scale = dvar[j];
            sta_dv.col_mut(j).iter_mut().for_each(|v| *v *= scale);
        }
        let mut abar = Mat::<f64>::from_fn(mm, n, |i, j| self.m[i] * dmean[j] - 2.0 * a_dv[(i, j)]);
        matmul(abar.as_mut(), Accum::Add, s.as_ref(), sta_dv.as_ref(), 2.0, PAR);
        // A = L⁻¹ K_mx:  ∂F/∂K_mx = L⁻ᵀ Ā,  ∂F/∂L = −(L⁻ᵀ Ā) Aᵀ (lower part).
        let mut kbar_x = abar;
        solve_upper_triangular_in_place(fwd.l.as_ref().transpose(), kbar_x.as_mut(), PAR);
        let mut lbar = Mat::<f64>::zeros(mm, mm);
        matmul(lbar.as_mut(), Accum::Replace, kbar_x.as_ref(), fwd.a.as_ref().transpose(), -1.0, PAR);
        // Cholesky back-propagation (Murray 2016): P = Φ(Lᵀ L̄), K̄ = L⁻ᵀ P L⁻¹, symmetrised;
        // Φ keeps the lower triangle and halves the diagonal.
        let mut p = Mat::<f64>::zeros(mm, mm);
        matmul(p.as_mut(), Accum::Replace, fwd.l.as_ref().transpose(), lower(lbar.as_ref()).as_ref(), 1.0, PAR);
        for j in 0..mm {
            for i in 0..mm {
                if i < j {
                    p[(i, j)] = 0.0;
                } else if i == j {
                    p[(i, j)] *= 0.5;
                }
            }
        }
        // K̄ = L⁻ᵀ P L⁻¹: solve Lᵀ Y = P, then K̄ᵀ = L⁻ᵀ Yᵀ.
        solve_upper_triangular_in_place(fwd.l.as_ref().transpose(), p.as_mut(), PAR);
        let mut yt = p.transpose().to_owned();
        solve_upper_triangular_in_place(fwd.l.as_ref().transpose(), yt.as_mut(), PAR);
        // yt = (L⁻ᵀ P L⁻¹)ᵀ; symmetrise.
        let kbar_mm = Mat::from_fn(mm, mm, |i, j| 0.5 * (yt[(i, j)] + yt[(j, i)]));
        // Kernel parameters and Z through K_mx (x fixed) and K_mm (Z on both sides).
        let wx = Mat::from_fn(mm, n, |i, j| kbar_x[(i, j)] * fwd.kmx[(i, j)]);
        self.kernel.backward(self.z.as_ref(), x, wx.as_ref(), false, &mut grad.kernel, &mut grad.z);
        let wm = Mat::from_fn(mm, mm, |i, j| kbar_mm[(i, j)] * fwd.kmm[(i, j)]);
        self.kernel.backward(self.z.as_ref(), self.z.as_ref(), wm.as_ref(), true, &mut grad.kernel, &mut grad.z);
        // KL: ∂/∂m = m, ∂/∂S_ij = S_ij − δ_ij / S_ii (lower triangle).
        for i in 0..mm {
            grad.m[i] += dkl * self.m[i];
            for j in 0..=i {
                let kl = s[(i, j)] - if i == j { 1.0 / s[(i, i)] } else { 0.0 };
                grad.s[(i, j)] += ds[(i, j)] + dkl * kl;
            }
        }
    }
}

/// The lower triangle of `x` (the upper part of S is not a parameter).
pub fn lower(x: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(x.nrows(), x.ncols(), |i, j| if i >= j { x[(i, j)] } else { 0.0 })
}
