//! faer's dense kernels, each followed by `vzeroupper`.
//!
//! faer's matrix kernels (the `gemm` crate, AVX-512 where available) can return with the
//! upper halves of the vector registers dirty. Every legacy-SSE instruction after that —
//! which is all scalar f64 code of a default x86-64 build, libm's `exp` included — pays a
//! false-dependency penalty: measured 30× slower exponentials in the kernel loop
//! (145 ns instead of 5 ns). Clearing the upper state after each faer call removes it.

use faer::{Accum, MatMut, MatRef, Par};

/// Clear the upper vector state (after any faer call outside these wrappers).
#[inline]
pub fn clear_upper_simd_state() {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: `vzeroupper` exists on every CPU with AVX (checked above); it only
            // zeroes the upper halves of ymm/zmm registers, which hold no live values
            // between our statements.
            unsafe { std::arch::asm!("vzeroupper", options(nomem, nostack, preserves_flags)) }
        }
    }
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
