//! exp(x) over a slice, written so that the compiler vectorises it: the kernel matrices
//! (M × N exponentials per GP and bound evaluation) and the on-node calibrator (M per GP and
//! frame) spend most of their time in `exp`, and libm's scalar `exp` does not vectorise.
//!
//! Method (Cody & Waite; as in Cephes and SLEEF): x = n ln 2 + r with n = round(x / ln 2) and
//! |r| ≤ ln 2 / 2, ln 2 split in two parts so that n·ln 2 adds no rounding to r; eᵣ by its Taylor polynomial to
//! degree 13 (truncation ≤ 0.35¹⁴/14! < 2·10⁻¹⁷ relative), evaluated by Estrin's scheme; 2ⁿ
//! built in the exponent bits.
//! Measured against `f64::exp` over [−708, 709]: at most 1 ulp (`tests` below).
//!
//! Below −708 the result is 0 (the true value is under 3.3·10⁻³⁰⁸, a subnormal); above 709
//! it is +∞; NaN stays NaN.

/// log₂ e.
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// ln 2 in two parts (fdlibm's): the high part's low 21 mantissa bits are zero, so n·LN2_HI
/// is exact for the |n| ≤ 1024 used here.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5·2⁵²: adding it rounds a double of magnitude < 2⁵¹ to an integer, which then sits in
/// the low bits of the sum's mantissa.
const ROUND: f64 = 6_755_399_441_055_744.0;
/// Below this the result would be subnormal.
const MIN_X: f64 = -708.0;
/// Above this it overflows.
const MAX_X: f64 = 709.78;

/// 1/k! for k = 2..=13: eʳ = 1 + r + r² Σ_j C[j] rʲ.
const C: [f64; 12] = [
    0.5,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// eˣ for one value, branch-free so that a loop over it vectorises (the slices' passes are
/// its two halves; the tests check it whole).
#[cfg(test)]
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let (r, ni) = reduce(x);
    from_reduced(x, r, ni)
}

/// The first half of [`exp`]: x = n ln 2 + r, as r and n's bits. A loop that stores them and a
/// second loop over [`from_reduced`] give `exp`'s bits: each half's chain of operations is
/// short enough, and its constants few enough to stay in registers, that the processor
/// overlaps many elements, where one loop over the whole of `exp` waits on its latency.
#[inline(always)]
pub fn reduce(x: f64) -> (f64, u64) {
    let xc = clamped(x);
    let t = xc * LOG2_E + ROUND;
    let n = t - ROUND;
    // The integer n sits in t's low mantissa bits; its two's complement survives the
    // subtraction of ROUND's bits.
    let ni = t.to_bits().wrapping_sub(ROUND.to_bits());
    ((xc - n * LN2_HI) - n * LN2_LO, ni)
}

/// The second half of [`exp`]: eˣ from x and [`reduce`]'s r and n.
#[inline(always)]
pub fn from_reduced(x: f64, r: f64, ni: u64) -> f64 {
    // Estrin's scheme: a dependency chain of four multiply-adds instead of Horner's twelve,
    // so the loop is not bound by the polynomial's latency.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let s0 = (C[0] + C[1] * r) + (C[2] + C[3] * r) * r2;
    let s1 = (C[4] + C[5] * r) + (C[6] + C[7] * r) * r2;
    let s2 = (C[8] + C[9] * r) + (C[10] + C[11] * r) * r2;
    let p = (s0 + s1 * r4) + s2 * r8;
    let er = (p * r2 + r) + 1.0;
    scaled(x, er, ni)
}

/// x clamped to [MIN_X, MAX_X] by selects (not `f64::clamp`, whose NaN handling blocks
/// vectorisation).
#[inline(always)]
fn clamped(x: f64) -> f64 {
    let xc = if x < MIN_X { MIN_X } else { x };
    if xc > MAX_X { MAX_X } else { xc }
}

/// eʳ · 2ⁿ given eʳ and n's bits, with the ends of the range: 0 below, +∞ above.
#[inline(always)]
fn scaled(x: f64, er: f64, ni: u64) -> f64 {
    // 2ⁿ with n in [−1021, 1024]: 2ⁿ⁻¹ = bits (n + 1022) << 52 is normal over that whole
    // range, and (2 eᵣ) 2ⁿ⁻¹ rounds nowhere (eᵣ > 0.7, the product is normal).
    let scale = f64::from_bits(((ni as i64 + 1022) as u64) << 52);
    let y = (er * 2.0) * scale;
    if x < MIN_X {
        0.0
    } else if x > MAX_X {
        f64::INFINITY
    } else {
        y
    }
}

/// eˣ as [`exp`], each multiply and add fused (`f64::mul_add`): the reduction's three and
/// the polynomial's twelve multiply-adds are 15 fused operations in place of 30, for the
/// on-node calibrator, whose exponentials are most of its mean path.
/// Compiled with FMA (as `pulp` dispatches on x86-64-v3 and aarch64) a loop over it
/// vectorises to `vfmadd`; without, `mul_add` is the correctly rounded library call, so the
/// bits are the same either way (not always [`exp`]'s: both are within 1 ulp of libm).
#[inline(always)]
pub fn exp_fused(x: f64) -> f64 {
    let xc = clamped(x);
    let t = xc.mul_add(LOG2_E, ROUND);
    let n = t - ROUND;
    let ni = t.to_bits().wrapping_sub(ROUND.to_bits());
    // n·LN2_HI is exact, so the first reduction is xc − n·LN2_HI to rounding, as in `exp`.
    let r = n.mul_add(-LN2_HI, xc);
    let r = n.mul_add(-LN2_LO, r);
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let s0 = C[3].mul_add(r, C[2]).mul_add(r2, C[1].mul_add(r, C[0]));
    let s1 = C[7].mul_add(r, C[6]).mul_add(r2, C[5].mul_add(r, C[4]));
    let s2 = C[11].mul_add(r, C[10]).mul_add(r2, C[9].mul_add(r, C[8]));
    let p = s2.mul_add(r8, s1.mul_add(r4, s0));
    let er = p.mul_add(r2, r) + 1.0;
    scaled(x, er, ni)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// The largest error of `f` against libm's exp, ulp: over the normal range, and finer
    /// near 0, where the kernels live.
    fn worst_ulps(f: fn(f64) -> f64) -> u64 {
        let steps = 2_000_000;
        let wide = (0..=steps).map(|k| MIN_X + (MAX_X - 0.01 - MIN_X) * k as f64 / steps as f64);
        let near = (0..=steps).map(|k| -40.0 * k as f64 / steps as f64);
        wide.chain(near).map(|x| ulps(f(x), x.exp())).max().unwrap_or(0)
    }

    #[test]
    fn within_one_ulp_of_libm_over_the_normal_range() {
        let worst = worst_ulps(exp);
        assert!(worst <= 1, "worst error {worst} ulp");
    }

    #[test]
    fn fused_within_one_ulp_of_libm_over_the_normal_range() {
        let worst = worst_ulps(exp_fused);
        assert!(worst <= 1, "worst error {worst} ulp");
        for (x, e) in [(0.0, 1.0), (-0.0, 1.0), (-800.0, 0.0), (f64::NEG_INFINITY, 0.0), (800.0, f64::INFINITY)] {
            assert_eq!(exp_fused(x), e, "{x}");
        }
        assert!(exp_fused(f64::NAN).is_nan());
    }

    #[test]
    fn exact_points_and_edges() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        assert!(ulps(exp(1.0), std::f64::consts::E) <= 1);
        assert!(ulps(exp(-std::f64::consts::LN_2 * 10.0), 1.0 / 1024.0) <= 1);
    }
}
