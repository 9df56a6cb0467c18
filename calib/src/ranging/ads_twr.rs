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

/// Estimated errors of the three RX stamps of an exchange, s, each subtracted from its stamp
/// (its receiver's calibration: the responder's for the poll and the final, the initiator's
/// for the response).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RxCorrections {
    /// The poll's reception by the responder.
    pub poll_rx_s: f64,
    /// The response's reception by the initiator.
    pub response_rx_s: f64,
    /// The final's reception by the responder.
    pub final_rx_s: f64,
}

/// A ToF from corrected RX stamps, with the weight of each stamp's error in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectedTof {
    /// The ToF, s.
    pub tof_s: f64,
    /// ∂T̂/∂ε of the poll, response and final RX errors (they sum to 1; about ¼, ½, ¼,
    /// whatever the reply delays): a stamp variance σ² adds w²σ² to the ToF's.
    pub weights: [f64; 3],
}

/// The asymmetric DS-TWR ToF after subtracting `corrections` from the RX stamps, in f64
/// (the intervals themselves are exact integers of ticks before the corrections).
///
/// Returns `None` if a timestamp is missing or the corrected intervals are degenerate.
pub fn ads_twr_corrected_tof_s(t: &DsTwrTimestamps, corrections: &RxCorrections) -> Option<CorrectedTof> {
    let interval = |later: Option<u64>, earlier: Option<u64>| Some(wrapping_delta(later?, earlier?) as f64 * TICK_S);
    // A stamp's error ε enters every interval that ends (+) or starts (−) at it.
    let ra = interval(t.response_rx, t.poll_tx)? - corrections.response_rx_s;
    let db = interval(t.response_tx, t.poll_rx)? + corrections.poll_rx_s;
    let rb = interval(t.final_rx, t.response_tx)? - corrections.final_rx_s;
    let da = interval(t.final_tx, t.response_rx)? + corrections.response_rx_s;
    let sum = ra + rb + da + db;
    if sum.is_nan() || sum <= 0.0 {
        return None;
    }
    let tof_s = (ra * rb - da * db) / sum;
    // ∂T̂/∂R_a = (R_b − T̂)/S, ∂T̂/∂D_a = −(D_b + T̂)/S, and likewise for B's intervals; the
    // response's error is +ε in R_a and −ε in D_a, the poll's −ε in D_b, the final's +ε in R_b.
    let weights = [(da + tof_s) / sum, (rb + db) / sum, (ra - tof_s) / sum];
    tof_s.is_finite().then_some(CorrectedTof { tof_s, weights })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dw1000::COUNTER_MODULUS;

    /// Flight τ = 2¹⁴ ticks; replies R = 2²², D = 3·2²² (asymmetric).
    pub(crate) const TAU: u64 = 1 << 14;
    pub(crate) const REPLY_R: u64 = 1 << 22;
    pub(crate) const REPLY_D: u64 = 3 << 22;

    /// An exact exchange: A's counter reads t (k_A = 1); B's θ_B + t·(1 + 2⁻¹⁴) with t
    /// multiples of 2¹⁴, so every stamp is exact, and B's counter wraps during it.
    pub(crate) fn skewed_exchange() -> DsTwrTimestamps {
        let theta_b = COUNTER_MODULUS - (1 << 22);
        let b = |t: u64| (theta_b + t + (t >> 14)) % COUNTER_MODULUS;
        let poll = 1u64 << 20;
        let response = poll + TAU + REPLY_R;
        let fin = response + TAU + REPLY_D;
        DsTwrTimestamps {
            poll_tx: Some(poll),
            poll_rx: Some(b(poll + TAU)),
            response_tx: Some(b(response)),
            response_rx: Some(response + TAU),
            final_tx: Some(fin),
            final_rx: Some(b(fin + TAU)),
        }
    }

    #[test]
    fn hand_computed_exchange_with_skews_and_wrap() {
        let tau = TAU;
        let est = ads_twr_tof_s(&skewed_exchange()).unwrap();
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

    /// An exchange with integer-tick skews and wrap (as in the test above) whose three RX stamps
    /// carry known errors: corrections equal to the errors give back the clean estimate, the
    /// weights match finite differences, and no correction is the integer estimator.
    #[test]
    fn corrections_remove_injected_rx_errors() {
        let clean = skewed_exchange();
        let (e_poll, e_response, e_final) = (37u64, 81u64, 12u64);
        let dirty = DsTwrTimestamps {
            poll_rx: clean.poll_rx.map(|t| t + e_poll),
            response_rx: clean.response_rx.map(|t| t + e_response),
            final_rx: clean.final_rx.map(|t| t + e_final),
            ..clean
        };
        let expect = ads_twr_tof_s(&clean).unwrap();
        let none = ads_twr_corrected_tof_s(&dirty, &RxCorrections::default()).unwrap();
        assert!((none.tof_s - ads_twr_tof_s(&dirty).unwrap()).abs() < 1e-9 * TICK_S);
        let c = RxCorrections {
            poll_rx_s: e_poll as f64 * TICK_S,
            response_rx_s: e_response as f64 * TICK_S,
            final_rx_s: e_final as f64 * TICK_S,
        };
        let fixed = ads_twr_corrected_tof_s(&dirty, &c).unwrap();
        assert!((fixed.tof_s - expect).abs() < 1e-6 * TICK_S, "{} vs {expect}", fixed.tof_s);
        // The weights against central differences of the corrections, and their sum.
        let h = 1e-12;
        let at = |dp: f64, dr: f64, df: f64| {
            let c = RxCorrections { poll_rx_s: dp, response_rx_s: dr, final_rx_s: df };
            ads_twr_corrected_tof_s(&dirty, &c).unwrap().tof_s
        };
        let numeric = [
            (at(-h, 0.0, 0.0) - at(h, 0.0, 0.0)) / (2.0 * h),
            (at(0.0, -h, 0.0) - at(0.0, h, 0.0)) / (2.0 * h),
            (at(0.0, 0.0, -h) - at(0.0, 0.0, h)) / (2.0 * h),
        ];
        for (w, n) in none.weights.iter().zip(numeric) {
            assert!((w - n).abs() < 1e-6, "weights {:?} vs {numeric:?}", none.weights);
        }
        assert!((none.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Asymmetric replies (D_a ≈ 3 D_b) still give the initiator's stamp k/(1 + k) ≈ ½, k
        // the responder's clock rate (closed form as in the test above).
        let k = 1.0 + 2f64.powi(-14);
        let w = ads_twr_corrected_tof_s(&clean, &RxCorrections::default()).unwrap().weights;
        assert!((w[1] - k / (1.0 + k)).abs() < 1e-12, "{w:?}");
    }
}
