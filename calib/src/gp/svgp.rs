//! One whitened sparse variational GP: u = L v, L = chol(K_mm + jitter I), q(v) = N(m, S Sᵀ).
//!
//! Marginals at inputs X: with A = L⁻¹ K_mx, mean = Aᵀ m + μ0,
//! var = σ² − Σ_i A_in² + Σ_j (Sᵀ A)_jn², KL = ½(‖S‖² + ‖m‖² − M − 2 Σ log|S_ii|)
//! (the oracle's docstring). They are computed without A: with α = L⁻ᵀ m and
//! B = L⁻ᵀ (S Sᵀ − I) L⁻¹ (M × M, once per call), mean = K_mxᵀ α + μ0 and
//! var = σ² + diag(K_mxᵀ B K_mx). The M × N work is then one product B K_mx forward and one
//! K_mx diag(∂var) K_mxᵀ backward (3 M² N flops, against 6 M² N through A's triangular
//! solves), and ∂F/∂K_mx = α ∂meanᵀ + 2 B K_mx diag(∂var) reuses the forward product.
//! `backward` turns ∂F/∂mean and ∂F/∂var into the gradient of every parameter by
//! reverse-mode algebra, written out by hand.

use super::GpError;
use super::kernel::{ArdRbf, KernelGrad};
use super::linalg::{
    BlockStructure, Cholesky, add_assign, matmul, matmul_tri, solve_lower_triangular_in_place,
    solve_upper_triangular_in_place,
};
use BlockStructure::{Rectangular as Rect, TriangularLower as Lower};
use faer::{Accum, Mat, MatRef, Par};
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Jitter added to K_mm, and how often it may grow tenfold when the factorisation fails.
pub const JITTER: f64 = 1e-6;
/// How often the jitter may grow tenfold before `GpError::Cholesky`.
pub const JITTER_RETRIES: usize = 5;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// A whitened sparse variational GP: u = L v, q(v) = N(m, S Sᵀ).
pub struct Svgp {
    /// Its kernel.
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
/// Gradients with respect to an SVGP's parameters.
pub struct SvgpGrad {
    /// Kernel parameters.
    pub kernel: KernelGrad,
    /// Inducing inputs.
    pub z: Mat<f64>,
    /// Variational mean.
    pub m: Vec<f64>,
    /// Lower triangle only.
    pub s: Mat<f64>,
    /// Prior mean.
    pub mean0: f64,
}

impl SvgpGrad {
    /// Zero gradients for `m` inducing points in `dim` dimensions.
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

/// Rows of X are processed in chunks of this many, in parallel; every chunk is computed
/// sequentially and the chunk sums are added in chunk order, so results do not depend on
/// the number of threads.
pub const CHUNK: usize = 512;

/// Per-chunk buffers, M × chunk each, and the chunk's share of the gradient, kept between
/// calls (no allocation in a training loop).
pub(crate) struct Chunk {
    kmx: Mat<f64>,
    /// B K_mx.
    bk: Mat<f64>,
    tmp: Mat<f64>,
    grad: ChunkGrad,
}

/// Reusable buffers for `marginals` and `backward`.
#[derive(Default)]
pub struct Workspace {
    chunks: Vec<Chunk>,
    /// The marginals' vectors, lent to `Marginals` and given back by `into_workspace`.
    mean: Vec<f64>,
    var: Vec<f64>,
}

impl Workspace {
    /// The buffers of `chunks` chunks, and the chunks themselves for a sweep over the data.
    pub(crate) fn chunks(&mut self, chunks: usize) -> &mut [Chunk] {
        self.chunks.resize_with(chunks, Chunk::default);
        &mut self.chunks
    }
}

impl Default for Chunk {
    fn default() -> Self {
        Chunk {
            kmx: Mat::zeros(0, 0),
            bk: Mat::zeros(0, 0),
            tmp: Mat::zeros(0, 0),
            grad: ChunkGrad {
                kernel: KernelGrad::zeros(0),
                z: Mat::zeros(0, 0),
                alpha: Vec::new(),
                h: Mat::zeros(0, 0),
            },
        }
    }
}

fn ensure(m: &mut Mat<f64>, rows: usize, cols: usize) {
    if m.nrows() != rows || m.ncols() != cols {
        *m = Mat::zeros(rows, cols);
    }
}

/// What one chunk contributes to the gradient.
pub(crate) struct ChunkGrad {
    kernel: KernelGrad,
    z: Mat<f64>,
    /// ∂F/∂α = K_mx ∂mean.
    alpha: Vec<f64>,
    /// Lower half of H = ∂F/∂B = K_mx diag(∂var) K_mxᵀ.
    h: Mat<f64>,
}

/// What every chunk of one evaluation shares: the factorisation and the predictive factors.
pub(crate) struct Factors {
    /// KL(q(v) ‖ p(v)).
    pub(crate) kl: f64,
    l: Mat<f64>,
    kmm: Mat<f64>,
    s: Mat<f64>,
    /// α = L⁻ᵀ m.
    alpha: Vec<f64>,
    /// B = L⁻ᵀ (S Sᵀ − I) L⁻¹, symmetric.
    b: Mat<f64>,
}

/// Marginals at a set of inputs and what `backward` needs from the forward pass.
pub struct Marginals {
    /// Predictive mean per input.
    pub mean: Vec<f64>,
    /// Predictive variance per input.
    pub var: Vec<f64>,
    /// KL(q(v) ‖ p(v)).
    pub kl: f64,
    factors: Factors,
    ws: Workspace,
}

impl Marginals {
    /// Give the buffers back for the next call.
    pub fn into_workspace(self) -> Workspace {
        Workspace { mean: self.mean, var: self.var, ..self.ws }
    }
}

impl Svgp {
    /// Inducing points M.
    pub fn inducing(&self) -> usize {
        self.z.nrows()
    }

    /// Input dimensions D.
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
            if let Some(llt) = Cholesky::new(shifted.as_ref()) {
                return Ok((llt.l(), kmm));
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
        self.marginals_with(x, Workspace::default())
    }

    /// `marginals` reusing `ws`'s buffers.
    ///
    /// Returns an error if K_mm is not positive definite even with the largest jitter.
    pub fn marginals_with(&self, x: MatRef<'_, f64>, mut ws: Workspace) -> Result<Marginals, GpError> {
        let factors = self.factors()?;
        let n = x.nrows();
        let (mut mean, mut var) = (std::mem::take(&mut ws.mean), std::mem::take(&mut ws.var));
        // Every entry is written below.
        mean.resize(n, 0.0);
        var.resize(n, 0.0);
        let chunks = ws.chunks(n.div_ceil(CHUNK));
        // Chunks on rayon with the `parallel` feature, in order without: the same bits.
        #[cfg(feature = "parallel")]
        let chunked = chunks.par_iter_mut().zip(mean.par_chunks_mut(CHUNK).zip(var.par_chunks_mut(CHUNK)));
        #[cfg(not(feature = "parallel"))]
        let chunked = chunks.iter_mut().zip(mean.chunks_mut(CHUNK).zip(var.chunks_mut(CHUNK)));
        chunked.enumerate().for_each(|(c, (ch, (mean, var)))| {
            self.forward_chunk(&factors, chunk_rows(x, c), ch, mean, var);
        });
        Ok(Marginals { mean, var, kl: factors.kl, factors, ws })
    }

    /// L, K_mm, α, B and the KL term: what every chunk of one evaluation shares.
    ///
    /// Returns an error if K_mm is not positive definite even with the largest jitter.
    pub(crate) fn factors(&self) -> Result<Factors, GpError> {
        let (l, kmm) = self.cholesky()?;
        let s = lower(self.s.as_ref());
        let (alpha, b) = predictive_factors(l.as_ref(), s.as_ref(), &self.m);
        Ok(Factors { kl: self.kl(), l, kmm, s, alpha, b })
    }

    /// The marginals at the rows `xc` of one chunk, into `mean` and `var`; K_mx and B K_mx
    /// stay in `ch` for `backward_chunk`.
    pub(crate) fn forward_chunk(
        &self,
        f: &Factors,
        xc: MatRef<'_, f64>,
        ch: &mut Chunk,
        mean: &mut [f64],
        var: &mut [f64],
    ) {
        let (mm, nc) = (self.inducing(), xc.nrows());
        ensure(&mut ch.kmx, mm, nc);
        ensure(&mut ch.bk, mm, nc);
        self.kernel.cross_into(self.z.as_ref(), xc, &mut ch.kmx, Par::Seq);
        matmul(ch.bk.as_mut(), Accum::Replace, f.b.as_ref(), ch.kmx.as_ref(), 1.0, Par::Seq);
        pulp::Arch::new().dispatch(ColumnMoments {
            kmx: &ch.kmx,
            bk: &ch.bk,
            alpha: &f.alpha,
            mean0: self.mean0,
            variance: self.kernel.variance,
            mean,
            var,
        });
    }

    /// Add to `grad` the gradient of F = Σ_n (dmean_n · mean_n + dvar_n · var_n) + dkl · KL,
    /// i.e. back-propagate upstream derivatives through `marginals(x)`. Uses (and clobbers)
    /// the forward pass's buffers.
    ///
    /// Returns an error, and leaves `grad` as it was, if `x`, `dmean` and `dvar` do not all
    /// have as many rows as the marginals.
    pub fn backward(
        &self,
        x: MatRef<'_, f64>,
        fwd: &mut Marginals,
        dmean: &[f64],
        dvar: &[f64],
        dkl: f64,
        grad: &mut SvgpGrad,
    ) -> Result<(), GpError> {
        let n = fwd.mean.len();
        for (what, got) in [("x", x.nrows()), ("dmean", dmean.len()), ("dvar", dvar.len())] {
            if got != n {
                return Err(GpError::Length { what, expected: n, got });
            }
        }
        let factors = &fwd.factors;
        #[cfg(feature = "parallel")]
        let chunks = fwd.ws.chunks.par_iter_mut().zip(dmean.par_chunks(CHUNK).zip(dvar.par_chunks(CHUNK)));
        #[cfg(not(feature = "parallel"))]
        let chunks = fwd.ws.chunks.iter_mut().zip(dmean.chunks(CHUNK).zip(dvar.chunks(CHUNK)));
        chunks.enumerate().for_each(|(c, (ch, (dm, dv)))| {
            self.backward_chunk(factors, chunk_rows(x, c), ch, dm, dv);
        });
        self.backward_finish(factors, &fwd.ws.chunks, dmean, dvar, dkl, grad);
        Ok(())
    }

    /// One chunk's share of `backward`, left in `ch`: its rows `xc`, their upstream
    /// derivatives `dm` and `dv`, and the K_mx and B K_mx that `forward_chunk` left in `ch`
    /// (clobbered).
    pub(crate) fn backward_chunk(&self, f: &Factors, xc: MatRef<'_, f64>, ch: &mut Chunk, dm: &[f64], dv: &[f64]) {
        let (mm, nc, dim) = (self.inducing(), xc.nrows(), self.dim());
        let out = &mut ch.grad;
        out.kernel = KernelGrad::zeros(dim);
        ensure(&mut out.z, mm, dim);
        out.z.fill(0.0);
        out.alpha.clear();
        out.alpha.resize(mm, 0.0);
        ensure(&mut out.h, mm, mm);
        // ∂F/∂α = K_mx dmean;  tmp = K_mx diag(dvar), H = tmp K_mxᵀ (lower half).
        ensure(&mut ch.tmp, mm, nc);
        pulp::Arch::new().dispatch(ScaledColumns { kmx: &ch.kmx, dm, dv, abar: &mut out.alpha, tmp: &mut ch.tmp });
        matmul_tri(
            out.h.as_mut(),
            Lower,
            Accum::Replace,
            ch.tmp.as_ref(),
            Rect,
            ch.kmx.as_ref().transpose(),
            Rect,
            1.0,
            Par::Seq,
        );
        // K̄_mx = α dmeanᵀ + 2 B K_mx diag(dvar);  W = K̄_mx ∘ K_mx drives the kernel
        // parameters and Z (X held fixed).
        pulp::Arch::new().dispatch(KernelAdjoint { kmx: &ch.kmx, bk: &ch.bk, alpha: &f.alpha, dm, dv, w: &mut ch.tmp });
        self.kernel.backward_with(self.z.as_ref(), xc, ch.tmp.as_ref(), false, &mut out.kernel, &mut out.z, Par::Seq);
    }

    /// The rest of `backward` once every chunk's share is in `chunks` (in the order of the
    /// data's rows): the sums of `dmean` and `dvar` (every row's), the chunks' sums in chunk
    /// order, then the M × M algebra.
    pub(crate) fn backward_finish(
        &self,
        f: &Factors,
        chunks: &[Chunk],
        dmean: &[f64],
        dvar: &[f64],
        dkl: f64,
        grad: &mut SvgpGrad,
    ) {
        let (mm, dim) = (self.inducing(), self.dim());
        let (l, s) = (f.l.as_ref(), f.s.as_ref());
        let alpha = &f.alpha;
        grad.mean0 += dmean.iter().sum::<f64>();
        grad.kernel.variance += dvar.iter().sum::<f64>();
        let mut abar = vec![0.0; mm];
        let mut hsum = Mat::<f64>::zeros(mm, mm);
        for part in chunks.iter().map(|ch| &ch.grad) {
            for i in 0..mm {
                abar[i] += part.alpha[i];
            }
            // Only H's lower half is formed.
            for j in 0..mm {
                for i in j..mm {
                    hsum[(i, j)] += part.h[(i, j)];
                }
            }
            add_assign(grad.z.as_mut(), part.z.as_ref());
            grad.kernel.variance += part.kernel.variance;
            for d in 0..dim {
                grad.kernel.lengthscales[d] += part.kernel.lengthscales[d];
            }
        }
        let h = Mat::from_fn(mm, mm, |i, j| if i >= j { hsum[(i, j)] } else { hsum[(j, i)] });
        // α = L⁻ᵀ m:  ∂F/∂m = u = L⁻¹ ᾱ, and L̄ gets −α uᵀ.
        let mut u = Mat::from_fn(mm, 1, |i, _| abar[i]);
        solve_lower_triangular_in_place(l, u.as_mut(), Par::Seq);
        for i in 0..mm {
            grad.m[i] += u[(i, 0)];
        }
        // B = L⁻ᵀ C L⁻¹, C = S Sᵀ − I:  ∂F/∂C = L⁻¹ H L⁻ᵀ = L⁻¹ Yᵀ with Y = L⁻¹ H, so
        // ∂F/∂S = 2 (L⁻¹ Yᵀ) S;  L̄ gets −2 B H L⁻ᵀ = −2 B Yᵀ.
        let mut y = h;
        solve_lower_triangular_in_place(l, y.as_mut(), Par::Seq);
        let mut cbar = y.transpose().to_owned();
        solve_lower_triangular_in_place(l, cbar.as_mut(), Par::Seq);
        let mut ds = Mat::<f64>::zeros(mm, mm);
        matmul(ds.as_mut(), Accum::Replace, cbar.as_ref(), s, 2.0, Par::Seq);
        let mut lbar = Mat::<f64>::zeros(mm, mm);
        matmul(lbar.as_mut(), Accum::Replace, f.b.as_ref(), y.as_ref().transpose(), -2.0, Par::Seq);
        for j in 0..mm {
            for i in 0..mm {
                lbar[(i, j)] -= alpha[i] * u[(j, 0)];
            }
        }
        // Cholesky back-propagation (Murray 2016): P = Φ(Lᵀ L̄), K̄ = L⁻ᵀ P L⁻¹, symmetrised;
        // Φ keeps the lower triangle and halves the diagonal.
        let mut p = Mat::<f64>::zeros(mm, mm);
        matmul(p.as_mut(), Accum::Replace, l.transpose(), lower(lbar.as_ref()).as_ref(), 1.0, Par::Seq);
        for j in 0..mm {
            for i in 0..mm {
                if i < j {
                    p[(i, j)] = 0.0;
                } else if i == j {
                    p[(i, j)] *= 0.5;
                }
            }
        }
        solve_upper_triangular_in_place(l.transpose(), p.as_mut(), Par::Seq);
        let mut yt = p.transpose().to_owned();
        solve_upper_triangular_in_place(l.transpose(), yt.as_mut(), Par::Seq);
        let wm = Mat::from_fn(mm, mm, |i, j| 0.5 * (yt[(i, j)] + yt[(j, i)]) * f.kmm[(i, j)]);
        self.kernel.backward_with(
            self.z.as_ref(),
            self.z.as_ref(),
            wm.as_ref(),
            true,
            &mut grad.kernel,
            &mut grad.z,
            Par::Seq,
        );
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

// The elementwise passes over a chunk's M × n columns, as `pulp` operations: compiled for the
// CPU's widest SIMD (a closure would not be inlined into the SIMD-enabled function). Their
// arithmetic does not depend on the width, so neither do the bits.

/// mean_j = k_jᵀ α + μ0 and var_j = σ² + k_jᵀ (B K)_j, per column j.
struct ColumnMoments<'a> {
    kmx: &'a Mat<f64>,
    bk: &'a Mat<f64>,
    alpha: &'a [f64],
    mean0: f64,
    variance: f64,
    mean: &'a mut [f64],
    var: &'a mut [f64],
}

impl pulp::WithSimd for ColumnMoments<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for j in 0..self.mean.len() {
            let (kc, bc) = (self.kmx.col_as_slice(j), self.bk.col_as_slice(j));
            self.mean[j] = dot(kc, self.alpha) + self.mean0;
            self.var[j] = self.variance + dot(kc, bc);
        }
    }
}

/// ᾱ += K dmean and tmp = K diag(dvar).
struct ScaledColumns<'a> {
    kmx: &'a Mat<f64>,
    dm: &'a [f64],
    dv: &'a [f64],
    abar: &'a mut [f64],
    tmp: &'a mut Mat<f64>,
}

impl pulp::WithSimd for ScaledColumns<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for j in 0..self.dm.len() {
            let (d, e) = (self.dm[j], self.dv[j]);
            let kc = self.kmx.col_as_slice(j);
            for (g, k) in self.abar.iter_mut().zip(kc) {
                *g += k * d;
            }
            for (t, k) in self.tmp.col_as_slice_mut(j).iter_mut().zip(kc) {
                *t = k * e;
            }
        }
    }
}

/// W = K̄_mx ∘ K_mx with K̄_mx = α dmeanᵀ + 2 B K_mx diag(dvar).
struct KernelAdjoint<'a> {
    kmx: &'a Mat<f64>,
    bk: &'a Mat<f64>,
    alpha: &'a [f64],
    dm: &'a [f64],
    dv: &'a [f64],
    w: &'a mut Mat<f64>,
}

impl pulp::WithSimd for KernelAdjoint<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for j in 0..self.dm.len() {
            let (d, e) = (self.dm[j], 2.0 * self.dv[j]);
            let (kc, bc) = (self.kmx.col_as_slice(j), self.bk.col_as_slice(j));
            for (((t, k), bk), a) in self.w.col_as_slice_mut(j).iter_mut().zip(kc).zip(bc).zip(self.alpha) {
                *t = (a * d + bk * e) * k;
            }
        }
    }
}

/// α = L⁻ᵀ m and the symmetric B = L⁻ᵀ (S Sᵀ − I) L⁻¹ (S lower triangular).
pub(crate) fn predictive_factors(l: MatRef<'_, f64>, s: MatRef<'_, f64>, m: &[f64]) -> (Vec<f64>, Mat<f64>) {
    let mm = l.nrows();
    let mut alpha = Mat::from_fn(mm, 1, |i, _| m[i]);
    solve_upper_triangular_in_place(l.transpose(), alpha.as_mut(), Par::Seq);
    let mut c = Mat::<f64>::zeros(mm, mm);
    matmul(c.as_mut(), Accum::Replace, s, s.transpose(), 1.0, Par::Seq);
    for i in 0..mm {
        c[(i, i)] -= 1.0;
    }
    // C symmetric: B = L⁻ᵀ (L⁻ᵀ C)ᵀ, two solves.
    solve_upper_triangular_in_place(l.transpose(), c.as_mut(), Par::Seq);
    let mut bt = c.transpose().to_owned();
    solve_upper_triangular_in_place(l.transpose(), bt.as_mut(), Par::Seq);
    let b = Mat::from_fn(mm, mm, |i, j| 0.5 * (bt[(i, j)] + bt[(j, i)]));
    ((0..mm).map(|i| alpha[(i, 0)]).collect(), b)
}

/// The rows of `x` in chunk `c`.
pub(crate) fn chunk_rows(x: MatRef<'_, f64>, c: usize) -> MatRef<'_, f64> {
    let start = c * CHUNK;
    x.subrows(start, CHUNK.min(x.nrows() - start))
}

/// Dot product with four independent accumulators.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// The lower triangle of `x` (the upper part of S is not a parameter).
pub fn lower(x: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(x.nrows(), x.ncols(), |i, j| if i >= j { x[(i, j)] } else { 0.0 })
}
