//! The ARD squared-exponential kernel `k(x, x') = σ² exp(−½ Σ_d (x_d − x'_d)² / ℓ_d²)` and the
//! back-propagation of a gradient on a kernel matrix to σ², ℓ and the inputs.

use super::PAR;
use super::exp::{from_reduced, reduce};
use super::linalg::matmul;
use faer::{Accum, Mat, MatRef};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// The ARD squared-exponential kernel σ²·exp(−½ Σ_d (x_d − x'_d)²/ℓ_d²).
pub struct ArdRbf {
    /// σ².
    pub variance: f64,
    /// ℓ per dimension.
    pub lengthscales: Vec<f64>,
}

/// Gradient of a scalar with respect to the kernel's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelGrad {
    /// ∂/∂σ².
    pub variance: f64,
    /// ∂/∂ℓ_d.
    pub lengthscales: Vec<f64>,
}

impl KernelGrad {
    /// Zero gradients for `dim` dimensions.
    pub fn zeros(dim: usize) -> Self {
        KernelGrad { variance: 0.0, lengthscales: vec![0.0; dim] }
    }
}

/// k_ij ← σ² exp(−½ max(0, k_ij + na_i + nb_j)): the distances, made from the product, into
/// the kernel. A `pulp` operation (not a closure, which would not be inlined into the
/// SIMD-enabled function).
struct SquaredExponential<'a> {
    k: &'a mut Mat<f64>,
    na: &'a [f64],
    nb: &'a [f64],
    variance: f64,
}

impl pulp::WithSimd for SquaredExponential<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let k = self.k;
        // Blocks of a column in two passes: the exponent and its reduction, then the
        // polynomial (`exp::reduce`, `exp::from_reduced`: the same bits as one pass of `exp`).
        const BLOCK: usize = 64;
        let (mut xs, mut rs, mut ns) = ([0.0; BLOCK], [0.0; BLOCK], [0u64; BLOCK]);
        for j in 0..k.ncols() {
            let nbj = self.nb[j];
            // Plain slices: faer's element iterators do not inline into this loop.
            for (col, na) in k.col_as_slice_mut(j).chunks_mut(BLOCK).zip(self.na.chunks(BLOCK)) {
                let b = col.len();
                for (((x, r), n), (kv, nai)) in
                    xs[..b].iter_mut().zip(&mut rs[..b]).zip(&mut ns[..b]).zip(col.iter().zip(na))
                {
                    let d2 = *kv + nai + nbj;
                    let d2 = if d2 < 0.0 { 0.0 } else { d2 };
                    *x = -0.5 * d2;
                    (*r, *n) = reduce(*x);
                }
                for (kv, ((x, r), n)) in col.iter_mut().zip(xs[..b].iter().zip(&rs[..b]).zip(&ns[..b])) {
                    *kv = self.variance * from_reduced(*x, *r, *n);
                }
            }
        }
    }
}

/// Rows of `x` divided by the lengthscales.
fn scaled(x: MatRef<'_, f64>, ls: &[f64]) -> Mat<f64> {
    Mat::from_fn(x.nrows(), x.ncols(), |i, d| x[(i, d)] / ls[d])
}

/// The row sums and the column sums of `w`, each a sum in index order. Four columns at a
/// time: their four sums are independent chains (one chain at a time waits on the add's
/// latency), and each row's sum still takes the columns in order.
fn row_and_column_sums(w: MatRef<'_, f64>) -> (Vec<f64>, Vec<f64>) {
    // A view with strided columns is summed from a column-major copy: the same sums in the
    // same order.
    let owned;
    let w = if w.row_stride() == 1 {
        w
    } else {
        owned = w.to_owned();
        owned.as_ref()
    };
    let (n, ncols) = (w.nrows(), w.ncols());
    let mut rows = vec![0.0; n];
    let mut cols = vec![0.0; ncols];
    let col = |j: usize| w.col(j).try_as_col_major().map_or(&[][..], |c| c.as_slice());
    let mut j = 0;
    while j + 4 <= ncols {
        let (w0, w1, w2, w3) = (col(j), col(j + 1), col(j + 2), col(j + 3));
        let mut c = [0.0; 4];
        for i in 0..n {
            let x = [w0[i], w1[i], w2[i], w3[i]];
            rows[i] = (((rows[i] + x[0]) + x[1]) + x[2]) + x[3];
            for k in 0..4 {
                c[k] += x[k];
            }
        }
        cols[j..j + 4].copy_from_slice(&c);
        j += 4;
    }
    for (j, cj) in cols.iter_mut().enumerate().skip(j) {
        let wj = col(j);
        let mut c = 0.0;
        for i in 0..n {
            rows[i] += wj[i];
            c += wj[i];
        }
        *cj = c;
    }
    (rows, cols)
}

impl ArdRbf {
    /// Dimensions.
    pub fn dim(&self) -> usize {
        self.lengthscales.len()
    }

    /// K(a, b): rows of `a` (n × D) against rows of `b` (m × D).
    pub fn cross(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
        let mut k = Mat::<f64>::zeros(a.nrows(), b.nrows());
        self.cross_into(a, b, &mut k, PAR);
        k
    }

    /// K(a, b) written into `k` (n × m), with `par` for the product.
    pub fn cross_into(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>, k: &mut Mat<f64>, par: faer::Par) {
        let sa = scaled(a, &self.lengthscales);
        let sb = scaled(b, &self.lengthscales);
        let na: Vec<f64> = (0..sa.nrows()).map(|i| (0..sa.ncols()).map(|d| sa[(i, d)].powi(2)).sum()).collect();
        let nb: Vec<f64> = (0..sb.nrows()).map(|j| (0..sb.ncols()).map(|d| sb[(j, d)].powi(2)).sum()).collect();
        // ‖a − b‖² = ‖a‖² + ‖b‖² − 2 a·b: one matrix product instead of n·m·D differences.
        matmul(k.as_mut(), Accum::Replace, sa.as_ref(), sb.as_ref().transpose(), -2.0, par);
        // The exponentials dominate this pass: vectorised (gp::exp) and compiled for the
        // CPU's widest SIMD.
        pulp::Arch::new().dispatch(SquaredExponential { k, na: &na, nb: &nb, variance: self.variance });
    }

    /// Accumulate into `grad`, `grad_a` the gradient of F through K = k(a, b), given
    /// `w = ∂F/∂K ∘ K` (elementwise). `b` is held fixed (the data); with `symmetric`, b = a and
    /// `w` is symmetric, so a enters through both arguments.
    pub fn backward(
        &self,
        a: MatRef<'_, f64>,
        b: MatRef<'_, f64>,
        w: MatRef<'_, f64>,
        symmetric: bool,
        grad: &mut KernelGrad,
        grad_a: &mut Mat<f64>,
    ) {
        self.backward_with(a, b, w, symmetric, grad, grad_a, PAR)
    }

    /// `backward` with the parallelism of the product given.
    #[allow(clippy::too_many_arguments)]
    pub fn backward_with(
        &self,
        a: MatRef<'_, f64>,
        b: MatRef<'_, f64>,
        w: MatRef<'_, f64>,
        symmetric: bool,
        grad: &mut KernelGrad,
        grad_a: &mut Mat<f64>,
        par: faer::Par,
    ) {
        let (n, dim) = (a.nrows(), a.ncols());

        let (rows, cols) = row_and_column_sums(w);
        let mut wb = Mat::<f64>::zeros(n, dim);
        matmul(wb.as_mut(), Accum::Replace, w, b, 1.0, par);
        // ∂k/∂σ² = k/σ².
        grad.variance += cols.iter().sum::<f64>() / self.variance;
        let factor = if symmetric { 2.0 } else { 1.0 };
        for d in 0..dim {
            let l = self.lengthscales[d];
            // Σ_ij w_ij (a_id − b_jd)² = Σ_i a_id² r_i − 2 Σ_i a_id (wb)_id + Σ_j b_jd² c_j.
            let mut sq = 0.0;
            for i in 0..n {
                sq += a[(i, d)].powi(2) * rows[i] - 2.0 * a[(i, d)] * wb[(i, d)];
            }
            for (j, c) in cols.iter().enumerate() {
                sq += b[(j, d)].powi(2) * c;
            }
            // ∂k/∂ℓ_d = k (a_d − b_d)² / ℓ_d³.
            grad.lengthscales[d] += sq / l.powi(3);
            // ∂k/∂a_id = −k (a_id − b_jd) / ℓ_d².
            for i in 0..n {
                grad_a[(i, d)] -= factor * (a[(i, d)] * rows[i] - wb[(i, d)]) / (l * l);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_matches_the_definition() {
        let k = ArdRbf { variance: 0.7, lengthscales: vec![0.5, 2.0] };
        // 130 rows: two whole blocks of the exponentials' two passes and a part block.
        for (na, nb) in [(3, 4), (130, 5)] {
            let a = Mat::from_fn(na, 2, |i, d| (i as f64) * 0.03 - d as f64 * 0.2);
            let b = Mat::from_fn(nb, 2, |i, d| (i as f64) * -0.25 + d as f64 * 0.1);
            let got = k.cross(a.as_ref(), b.as_ref());
            for i in 0..na {
                for j in 0..nb {
                    let d2: f64 = (0..2).map(|d| ((a[(i, d)] - b[(j, d)]) / k.lengthscales[d]).powi(2)).sum();
                    assert!((got[(i, j)] - 0.7 * (-0.5 * d2).exp()).abs() < 1e-14, "({i}, {j}) of {na} × {nb}");
                }
            }
        }
    }

    #[test]
    fn row_and_column_sums_are_the_sums_in_index_order() {
        // Eleven columns: two blocks of four and three on their own; and a transposed view.
        let w = Mat::from_fn(7, 11, |i, j| ((i * 13 + j * 7) % 17) as f64 * 0.1 + 1e-3 * (i as f64).sin());
        for w in [w.as_ref(), w.as_ref().transpose()] {
            let (rows, cols) = row_and_column_sums(w);
            for (i, r) in rows.iter().enumerate() {
                let want = (0..w.ncols()).fold(0.0, |s, j| s + w[(i, j)]);
                assert_eq!(r.to_bits(), want.to_bits(), "row {i}");
            }
            for (j, c) in cols.iter().enumerate() {
                let want = (0..w.nrows()).fold(0.0, |s, i| s + w[(i, j)]);
                assert_eq!(c.to_bits(), want.to_bits(), "column {j}");
            }
        }
    }
}
