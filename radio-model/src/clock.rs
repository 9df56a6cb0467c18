//! DW1000 device clocks: skew, boot offset, optional skew random walk, the 40-bit counter.
//!
//! The device counter runs at 128 × 499.2 MHz = 63.8976 GHz (one tick ≈ 15.65 ps). Node i's
//! counter at true time t is `D(t) = θ + (t + φ(t)) · f_tick` with `φ(t) = ∫₀ᵗ s(τ) dτ` and
//! `s` the skew (the paper's `k = 1 + s`). A timestamp is `⌊D(t)⌋`, seen in frames modulo
//! 2^40 (a wrap every ≈ 17.2 s).
//!
//! Exactness: `t` in ps times `f_tick` is the rational `4992 / 78125` ticks per ps, so the
//! integer part of `D` is computed in i128 without rounding and only the sub-tick fraction and
//! the skew term use f64. Timestamps stay exact to the tick over days.

use sim_core::SimTime;

/// Counter frequency, Hz.
pub const TICK_HZ: f64 = 128.0 * 499.2e6;
/// One tick in seconds (≈ 15.65 ps).
pub const TICK_S: f64 = 1.0 / TICK_HZ;
/// Ticks per picosecond as the exact ratio NUM / DEN (63.8976e9 / 1e12 = 4992 / 78125).
const TICKS_PER_PS_NUM: i128 = 4992;
const TICKS_PER_PS_DEN: i128 = 78125;
/// Counter width of timestamps in frames.
pub const COUNTER_BITS: u32 = 40;
/// The 40-bit counter's modulus.
pub const COUNTER_MODULUS: u64 = 1 << COUNTER_BITS;
/// Delayed TX ignores the low 9 bits of the programmed time (512 ticks ≈ 8.01 ns).
pub const DELAYED_TX_MASK: u64 = !0x1ff;

/// Whole ticks (rounded to nearest) in a duration of `ps` picoseconds.
pub fn ticks_from_ps(ps: i64) -> i64 {
    let x = ps as i128 * TICKS_PER_PS_NUM;
    ((x + TICKS_PER_PS_DEN / 2).div_euclid(TICKS_PER_PS_DEN)) as i64
}

/// Piecewise-constant skew of a random walk: segment k covers [k·step, (k+1)·step).
#[derive(Clone, Debug, PartialEq)]
struct SkewSegment {
    start_ps: i64,
    /// Fractional skew (1e-6 per ppm).
    skew: f64,
    /// φ at `start_ps`, ps.
    phi_start_ps: f64,
}

/// One node's clock. Cheap to query, immutable after construction.
#[derive(Clone, Debug, PartialEq)]
pub struct Clock {
    offset_ticks: u64,
    offset_frac: f64,
    segments: Vec<SkewSegment>,
}

/// A time given as whole picoseconds plus a sub-picosecond fraction (used for arrivals, whose
/// light travel time is not a whole number of ps).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FineTime {
    /// Whole picoseconds.
    pub t: SimTime,
    /// Extra picoseconds, may be negative or above 1.
    pub sub_ps: f64,
}

impl FineTime {
    /// `t` with no fraction.
    pub fn exact(t: SimTime) -> Self {
        FineTime { t, sub_ps: 0.0 }
    }
    /// `ps` later.
    pub fn plus_ps(self, ps: f64) -> Self {
        FineTime { t: self.t, sub_ps: self.sub_ps + ps }
    }
    /// Nearest whole-ps SimTime.
    pub fn rounded(self) -> SimTime {
        let whole = self.sub_ps.round();
        SimTime::from_ps(self.t.as_ps() + whole as i64)
    }
}

impl Clock {
    /// A clock with constant skew `skew_ppm` and boot offset `offset_ticks + offset_frac`.
    pub fn constant(skew_ppm: f64, offset_ticks: u64, offset_frac: f64) -> Self {
        Clock::piecewise(offset_ticks, offset_frac, &[skew_ppm], i64::MAX)
    }

    /// A clock whose skew is `skews_ppm[k]` during [k·step, (k+1)·step), the last value
    /// holding afterwards.
    pub fn piecewise(offset_ticks: u64, offset_frac: f64, skews_ppm: &[f64], step_ps: i64) -> Self {
        let mut segments = Vec::with_capacity(skews_ppm.len().max(1));
        let mut phi = 0.0;
        for (k, &ppm) in skews_ppm.iter().enumerate() {
            let skew = ppm * 1e-6;
            segments.push(SkewSegment { start_ps: step_ps.saturating_mul(k as i64), skew, phi_start_ps: phi });
            phi += skew * step_ps as f64;
        }
        if segments.is_empty() {
            segments.push(SkewSegment { start_ps: 0, skew: 0.0, phi_start_ps: 0.0 });
        }
        Clock { offset_ticks: offset_ticks % COUNTER_MODULUS, offset_frac, segments }
    }

    /// Skew at time `t`, ppm.
    pub fn skew_ppm_at(&self, t: SimTime) -> f64 {
        self.segment(t.as_ps()).skew * 1e6
    }

    /// The counter at t = 0 (the boot offset), ticks.
    pub fn offset_ticks(&self) -> u64 {
        self.offset_ticks
    }

    fn segment(&self, t_ps: i64) -> &SkewSegment {
        let k = self.segments.partition_point(|s| s.start_ps <= t_ps).saturating_sub(1);
        &self.segments[k]
    }

    /// φ(t) in ps: the time the clock has gained over true time.
    fn phi_ps(&self, t: FineTime) -> f64 {
        let seg = self.segment(t.t.as_ps());
        seg.phi_start_ps + seg.skew * ((t.t.as_ps() - seg.start_ps) as f64 + t.sub_ps)
    }

    /// The device counter at `t` as (whole ticks, fraction in [0, 1)), unwrapped.
    pub fn device_ticks(&self, t: FineTime) -> (u64, f64) {
        let x = t.t.as_ps() as i128 * TICKS_PER_PS_NUM;
        let whole = x.div_euclid(TICKS_PER_PS_DEN);
        let rem = x.rem_euclid(TICKS_PER_PS_DEN);
        let frac = rem as f64 / TICKS_PER_PS_DEN as f64
            + (t.sub_ps + self.phi_ps(t)) * (TICKS_PER_PS_NUM as f64 / TICKS_PER_PS_DEN as f64)
            + self.offset_frac;
        let carry = frac.floor();
        let total = self.offset_ticks as i128 + whole + carry as i128;
        (total.max(0) as u64, frac - carry)
    }

    /// The quantised timestamp: `D(t)` to the nearest tick (unwrapped).
    pub fn timestamp(&self, t: FineTime) -> u64 {
        let (whole, frac) = self.device_ticks(t);
        whole + u64::from(frac >= 0.5)
    }

    /// The true time at which the counter reads exactly `ticks` (unwrapped).
    pub fn time_of_ticks(&self, ticks: u64) -> FineTime {
        // Solve t + φ(t) = (ticks − θ) / f_tick by fixed-point iteration; φ' = skew ≲ 1e-4,
        // so each step gains four orders of magnitude.
        let y = (ticks as i128 - self.offset_ticks as i128) * TICKS_PER_PS_DEN;
        let base = y.div_euclid(TICKS_PER_PS_NUM);
        let rem = y.rem_euclid(TICKS_PER_PS_NUM);
        let u_frac = rem as f64 / TICKS_PER_PS_NUM as f64
            - self.offset_frac * (TICKS_PER_PS_DEN as f64 / TICKS_PER_PS_NUM as f64);
        let base_time = SimTime::from_ps(base as i64);
        let mut t = FineTime { t: base_time, sub_ps: u_frac };
        for _ in 0..4 {
            let phi = self.phi_ps(FineTime { t: base_time, sub_ps: t.sub_ps });
            t = FineTime { t: base_time, sub_ps: u_frac - phi };
        }
        // Move whole picoseconds out of the fraction.
        let whole = t.sub_ps.floor();
        FineTime { t: SimTime::from_ps(base_time.as_ps() + whole as i64), sub_ps: t.sub_ps - whole }
    }
}

/// Signed difference `later − earlier` of two 40-bit timestamps, in (−2^39, 2^39] ticks.
pub fn wrapping_delta(later: u64, earlier: u64) -> i64 {
    let d = later.wrapping_sub(earlier) & (COUNTER_MODULUS - 1);
    if d > COUNTER_MODULUS / 2 { d as i64 - COUNTER_MODULUS as i64 } else { d as i64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(ps: i64) -> FineTime {
        FineTime::exact(SimTime::from_ps(ps))
    }

    #[test]
    fn tick_is_15_65_ps() {
        assert!((TICK_S * 1e12 - 15.650_040_064).abs() < 1e-9);
        // 78125 ps is exactly 4992 ticks.
        assert_eq!(ticks_from_ps(78_125), 4992);
    }

    #[test]
    fn quantisation_is_to_the_nearest_tick() {
        let c = Clock::constant(0.0, 0, 0.0);
        // One tick is 15.650040064 ps, so half ticks fall at 7.825 ps and 23.475 ps.
        assert_eq!(c.timestamp(at(7)), 0);
        assert_eq!(c.timestamp(at(8)), 1);
        assert_eq!(c.timestamp(at(23)), 1);
        assert_eq!(c.timestamp(at(24)), 2);
        // One second is exactly 63_897_600_000 ticks.
        assert_eq!(c.timestamp(at(1_000_000_000_000)), 63_897_600_000);
    }

    #[test]
    fn skew_scales_elapsed_ticks() {
        let c = Clock::constant(20.0, 1000, 0.0);
        let ticks = c.timestamp(at(1_000_000_000_000)) - 1000;
        // 1 s at +20 ppm = 63_897_600_000 × (1 + 2e-5) = 63_898_877_952 ticks.
        assert_eq!(ticks, 63_898_877_952);
    }

    #[test]
    fn counter_wraps_at_40_bits_about_every_17_2_s() {
        let c = Clock::constant(0.0, COUNTER_MODULUS - 10, 0.0);
        let before = c.timestamp(at(0)) % COUNTER_MODULUS;
        let after = c.timestamp(at(1_000)) % COUNTER_MODULUS; // 1 ns later: 63.9 ticks
        assert_eq!(before, COUNTER_MODULUS - 10);
        assert_eq!(after, 54);
        assert_eq!(wrapping_delta(after, before), 64);
        assert_eq!(wrapping_delta(before, after), -64);
        let wrap_s = COUNTER_MODULUS as f64 * TICK_S;
        assert!((wrap_s - 17.207).abs() < 1e-3);
    }

    #[test]
    fn time_of_ticks_inverts_the_counter() {
        let c = Clock::constant(-17.3, 123_456_789, 0.37);
        for target in [200_000_000u64, 5_000_000_000_000, 63_897_600_000 * 3600 * 24] {
            let t = c.time_of_ticks(target);
            let (whole, frac) = c.device_ticks(t);
            let err = (whole as f64 - target as f64) + frac;
            let err = if err > 0.5 { err - 1.0 } else { err };
            assert!(err.abs() < 1e-4, "target {target}: error {err} ticks");
        }
    }

    #[test]
    fn random_walk_skew_is_continuous_in_phase() {
        let step = 1_000_000_000_000; // 1 s
        let c = Clock::piecewise(0, 0.0, &[10.0, -10.0], step);
        // φ(2 s) = 10 µs·... = 1e-5·1 s − 1e-5·1 s = 0: back to the unskewed count.
        assert_eq!(c.timestamp(at(2 * step)), 2 * 63_897_600_000);
        assert_eq!(c.skew_ppm_at(SimTime::from_ps(step + 1)), -10.0);
    }
}
