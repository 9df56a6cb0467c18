//! faer's dense kernels, each followed by `vzeroupper`. The rest of the crate calls faer only
//! through these wrappers.
//!
//! faer's matrix kernels (the `gemm` crate, AVX-512 where available) can return with the
//! upper halves of the vector registers dirty. Every legacy-SSE instruction after that —
//! which is all scalar f64 code of a default x86-64 build, libm's `exp` included — pays a
//! false-dependency penalty: measured 30× slower exponentials in the kernel loop
//! (145 ns instead of 5 ns). Clearing the upper state after each faer call removes it.

use faer::{Accum, Mat, MatMut, MatRef, Par};

/// Clear the upper vector state. Every faer call in this crate goes through a wrapper in this
/// module, which calls this after it; nothing else needs to.
#[inline(never)]
#[allow(unsafe_code)] // the crate's only unsafe: measured, see the module docs
fn clear_upper_simd_state() {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: `vzeroupper` exists on every CPU with AVX (checked above). It zeroes the
            // upper halves of ymm0–15 (and zmm0–15); `clobber_abi("C")` tells the compiler that
            // every caller-saved vector register is overwritten, so no value it keeps in one
            // survives the instruction. The function is never inlined, so the clobber sits at a
            // call boundary where those registers are dead anyway. It touches no memory, stack
            // or flags.
            unsafe { std::arch::asm!("vzeroupper", clobber_abi("C"), options(nomem, nostack, preserves_flags)) }
        }
    }
}

/// Scratch memory for one faer call of these requirements.
fn scratch(req: faer::dyn_stack::StackReq) -> faer::dyn_stack::MemBuffer {
    faer::dyn_stack::MemBuffer::new(req)
}

/// The decompositions and the product below run on the calling thread, never at faer's
/// global parallelism (which follows the rayon pool's size). Run in parallel inside a busy
/// pool (a sweep's runs), faer's eigendecomposition and product gave bits that depended on
/// the scheduling: a 32-node cold start's standard errors differed in the 16th digit between
/// a 1- and a 2-thread sweep. Their matrices (a cold start's normal equations, a
/// localization's 2 × 2 or 3 × 3 SVD, Levenberg–Marquardt's damped systems) are small enough
/// not to need threads.
const SEQ: Par = Par::Seq;

/// A Cholesky factorisation `A = L Lᵀ`, whose solves clear the upper vector state.
pub struct Cholesky(Mat<f64>);

impl Cholesky {
    /// Factor a symmetric matrix (its lower triangle is read).
    ///
    /// Returns `None` if the matrix is not positive definite.
    pub fn new(a: MatRef<'_, f64>) -> Option<Cholesky> {
        use faer::linalg::cholesky::llt::factor;
        let n = a.nrows();
        let mut l = Mat::zeros(n, n);
        l.copy_from_triangular_lower(a);
        let mut mem = scratch(factor::cholesky_in_place_scratch::<f64>(n, SEQ, Default::default()));
        let stack = faer::dyn_stack::MemStack::new(&mut mem);
        let factored = factor::cholesky_in_place(l.as_mut(), Default::default(), SEQ, stack, Default::default());
        for j in 0..n {
            for i in 0..j {
                l[(i, j)] = 0.0;
            }
        }
        clear_upper_simd_state();
        factored.ok().map(|_| Cholesky(l))
    }

    /// The lower-triangular factor L.
    pub fn l(&self) -> Mat<f64> {
        self.0.clone()
    }

    /// A⁻¹ rhs.
    pub fn solve(&self, rhs: MatRef<'_, f64>) -> Mat<f64> {
        use faer::linalg::cholesky::llt::solve;
        let mut x = rhs.to_owned();
        let mut mem = scratch(solve::solve_in_place_scratch::<f64>(self.0.nrows(), x.ncols(), SEQ));
        let stack = faer::dyn_stack::MemStack::new(&mut mem);
        solve::solve_in_place_with_conj(self.0.as_ref(), faer::Conj::No, x.as_mut(), SEQ, stack);
        clear_upper_simd_state();
        x
    }
}

/// a · b, allocated.
pub fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut p = Mat::zeros(a.nrows(), b.ncols());
    faer::linalg::matmul::matmul(p.as_mut(), Accum::Replace, a, b, 1.0, SEQ);
    clear_upper_simd_state();
    p
}

/// Eigenvalues (ascending) and eigenvectors (columns) of a symmetric matrix (lower triangle
/// read).
///
/// Returns `None` if the decomposition does not converge.
pub fn symmetric_eigen(a: MatRef<'_, f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    use faer::linalg::evd;
    let n = a.nrows();
    let (mut u, mut s) = (Mat::zeros(n, n), faer::diag::Diag::zeros(n));
    let mut mem =
        scratch(evd::self_adjoint_evd_scratch::<f64>(n, evd::ComputeEigenvectors::Yes, SEQ, Default::default()));
    let stack = faer::dyn_stack::MemStack::new(&mut mem);
    let done = evd::self_adjoint_evd(a, s.as_mut(), Some(u.as_mut()), SEQ, stack, Default::default());
    clear_upper_simd_state();
    done.ok().map(|_| ((0..n).map(|k| s[k]).collect(), u))
}

/// The SVD a = U Σ Vᵀ (U and V square), as (U, V).
///
/// Returns `None` if the decomposition does not converge.
pub fn svd_uv(a: MatRef<'_, f64>) -> Option<(Mat<f64>, Mat<f64>)> {
    use faer::linalg::svd::{self, ComputeSvdVectors};
    let (m, n) = a.shape();
    let (mut u, mut v, mut s) = (Mat::zeros(m, m), Mat::zeros(n, n), faer::diag::Diag::zeros(m.min(n)));
    let full = ComputeSvdVectors::Full;
    let mut mem = scratch(svd::svd_scratch::<f64>(m, n, full, full, SEQ, Default::default()));
    let stack = faer::dyn_stack::MemStack::new(&mut mem);
    let done = svd::svd(a, s.as_mut(), Some(u.as_mut()), Some(v.as_mut()), SEQ, stack, Default::default());
    clear_upper_simd_state();
    done.ok().map(|_| (u, v))
}

/// dst ← src.
pub fn copy(mut dst: MatMut<'_, f64>, src: MatRef<'_, f64>) {
    dst.copy_from(src);
    clear_upper_simd_state();
}

/// dst ← dst + src.
pub fn add_assign(mut dst: MatMut<'_, f64>, src: MatRef<'_, f64>) {
    dst += src;
    clear_upper_simd_state();
}

/// dst = alpha · lhs · rhs (Replace) or dst += alpha · lhs · rhs (Add).
#[inline]
pub fn matmul(dst: MatMut<'_, f64>, accum: Accum, lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>, alpha: f64, par: Par) {
    faer::linalg::matmul::matmul(dst, accum, lhs, rhs, alpha, par);
    clear_upper_simd_state();
}

/// rhs ← L⁻¹ rhs for lower-triangular L.
#[inline]
pub fn solve_lower_triangular_in_place(l: MatRef<'_, f64>, rhs: MatMut<'_, f64>, par: Par) {
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, rhs, par);
    clear_upper_simd_state();
}

/// rhs ← U⁻¹ rhs for upper-triangular U.
#[inline]
pub fn solve_upper_triangular_in_place(u: MatRef<'_, f64>, rhs: MatMut<'_, f64>, par: Par) {
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(u, rhs, par);
    clear_upper_simd_state();
}

pub use faer::linalg::matmul::triangular::BlockStructure;

/// `matmul` where some operands are triangular (and only part of `dst` is wanted).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn matmul_tri(
    dst: MatMut<'_, f64>,
    dst_structure: BlockStructure,
    accum: Accum,
    lhs: MatRef<'_, f64>,
    lhs_structure: BlockStructure,
    rhs: MatRef<'_, f64>,
    rhs_structure: BlockStructure,
    alpha: f64,
    par: Par,
) {
    faer::linalg::matmul::triangular::matmul(
        dst,
        dst_structure,
        accum,
        lhs,
        lhs_structure,
        rhs,
        rhs_structure,
        alpha,
        par,
    );
    clear_upper_simd_state();
}
