//! DW1000 timestamp constants (User Manual v2.12), needed to read real logs.
//!
//! The simulator's radio-model defines the same numbers for its clocks; calib keeps its own
//! copy so that it depends on nothing in the simulator (a workspace test checks they agree).

/// Timestamp counter frequency: 128 × 499.2 MHz.
pub const TICK_HZ: f64 = 128.0 * 499.2e6;
/// One tick, s (≈ 15.65 ps).
pub const TICK_S: f64 = 1.0 / TICK_HZ;
/// Timestamps in frames are the low 40 bits of the counter.
pub const COUNTER_MODULUS: u64 = 1 << 40;

/// `later − earlier` in ticks for two 40-bit timestamps, taking the representative in
/// (−2^39, 2^39]: exact whenever the true interval is shorter than ≈ 8.6 s.
pub fn wrapping_delta(later: u64, earlier: u64) -> i64 {
    let d = later.wrapping_sub(earlier) & (COUNTER_MODULUS - 1);
    if d > COUNTER_MODULUS / 2 { d as i64 - COUNTER_MODULUS as i64 } else { d as i64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwraps_across_the_40_bit_boundary() {
        assert_eq!(wrapping_delta(5, COUNTER_MODULUS - 5), 10);
        assert_eq!(wrapping_delta(COUNTER_MODULUS - 5, 5), -10);
        assert_eq!(wrapping_delta(1_000, 1_000), 0);
        // Inputs above 40 bits (an unwrapped counter) are reduced first.
        assert_eq!(wrapping_delta(COUNTER_MODULUS + 7, 2), 5);
    }
}
