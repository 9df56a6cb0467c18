//! Asymmetric double-sided two-way ranging (Neirynck et al. 2016):
//! `T̂ = (R_a R_b − D_a D_b) / (R_a + R_b + D_a + D_b)`, insensitive to both skews to first order
//! and to unequal reply delays.

use crate::dw1000::{TICK_S, wrapping_delta};

/// The six timestamps of one exchange between initiator A and responder B (40-bit each).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DsTwrTimestamps {
    /// A's poll, sent.
    pub poll_tx: Option<u64>,
    /// A's poll, received by B.
    pub poll_rx: Option<u64>,
    /// B's response, sent.
    pub response_tx: Option<u64>,
    /// B's response, received by A.
    pub response_rx: Option<u64>,
    /// A's final, sent.
    pub final_tx: Option<u64>,
    /// A's final, received by B.
    pub final_rx: Option<u64>,
}

/// The ToF in seconds, or `None` if a timestamp is missing or the intervals are degenerate.
pub fn ads_twr_tof_s(t: &DsTwrTimestamps) -> Option<f64> {
    let ra = wrapping_delta(t.response_rx?, t.poll_tx?) as i128; // A: round 1
    let db = wrapping_delta(t.response_tx?, t.poll_rx?) as i128; // B: reply 1
    let rb = wrapping_delta(t.final_rx?, t.response_tx?) as i128; // B: round 2
    let da = wrapping_delta(t.final_tx?, t.response_rx?) as i128; // A: reply 2
    let denominator = ra + rb + da + db;
    if denominator <= 0 {
        return None;
    }
    // Products in i128 are exact (each interval < 2^39 ticks).
    let numerator = ra * rb - da * db;
    Some(numerator as f64 / denominator as f64 * TICK_S)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dw1000::COUNTER_MODULUS;

    #[test]
    fn hand_computed_exchange_with_skews_and_wrap() {
        // A's counter: t (k_A = 1); B's: θ_B + t·(1 + 2^-14) with t multiples of 2^14, so all
        // exact. τ = 2^14 ticks; replies D_B ≈ 2^22, D_A ≈ 3·2^22 (asymmetric).
        let tau = 1u64 << 14;
        let theta_b = COUNTER_MODULUS - (1 << 22);
        let b = |t: u64| (theta_b + t + (t >> 14)) % COUNTER_MODULUS;
        let poll = 1u64 << 20;
        let response = poll + tau + (1 << 22);
        let fin = response + tau + 3 * (1 << 22);
        let ts = DsTwrTimestamps {
            poll_tx: Some(poll),
            poll_rx: Some(b(poll + tau)),
            response_tx: Some(b(response)),
            response_rx: Some(response + tau),
            final_tx: Some(fin),
            final_rx: Some(b(fin + tau)),
        };
        let est = ads_twr_tof_s(&ts).unwrap();
        // Closed form: with true replies R, D and k_A = 1, k_B = k,
        // R_a = 2τ + R, D_b = kR, R_b = k(2τ + D), D_a = D, so
        // R_aR_b − D_aD_b = 2kτ(2τ + R + D) and the sum is (1 + k)(2τ + R + D):
        // T̂ = τ · 2k / (1 + k), i.e. τ(1 + ε/2) to first order in ε = k − 1.
        let k = 1.0 + 2f64.powi(-14);
        let expect = tau as f64 * 2.0 * k / (1.0 + k) * TICK_S;
        assert!((est - expect).abs() < 1e-12 * expect, "{est} vs {expect}");
    }

    #[test]
    fn missing_timestamp_gives_no_estimate() {
        let ts = DsTwrTimestamps {
            poll_tx: Some(1),
            poll_rx: Some(2),
            response_tx: Some(3),
            response_rx: Some(4),
            final_tx: Some(5),
            final_rx: None,
        };
        assert_eq!(ads_twr_tof_s(&ts), None);
    }
}
