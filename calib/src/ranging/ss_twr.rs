//! Single-sided two-way ranging with the responder's clock offset taken from the initiator's
//! carrier integrator (docs/physics.md §2): T̂ = ½ [R_a − D_b (1 − r)], with R_a the
//! initiator's round time, D_b the responder's reply time and r the responder's clock rate
//! relative to the initiator's, less one. Uncorrected, an offset r leaves ½·r·D_b of error:
//! 1 ppm over a 1 ms reply is 0.5 ns, 15 cm.
//!
//! [`decawave_distance_m`] is the same estimate computed the way Decawave's `ss_twr_init`
//! example does it, which is how many deployed DW1000 devices log their `Distance`: 32-bit
//! stamp differences, the correction in single precision (whose 8-tick grain near 2²⁶ ticks
//! gives distances a 4-tick, 1.876 cm lattice), and the speed of light in air 299 702 547 m/s.

use crate::dw1000::{TICK_S, wrapping_delta};

/// The four timestamps of one exchange between initiator A and responder B (40-bit each).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SsTwrTimestamps {
    /// A's poll, sent.
    pub poll_tx: Option<u64>,
    /// A's poll, received by B.
    pub poll_rx: Option<u64>,
    /// B's response, sent.
    pub response_tx: Option<u64>,
    /// B's response, received by A.
    pub response_rx: Option<u64>,
}

/// The ToF in seconds, correcting B's reply time by `clock_offset_ratio` (B's clock rate over
/// A's, less one), or `None` if a timestamp is missing or the round is shorter than the reply.
pub fn ss_twr_tof_s(t: &SsTwrTimestamps, clock_offset_ratio: f64) -> Option<f64> {
    let ra = wrapping_delta(t.response_rx?, t.poll_tx?) as f64;
    let db = wrapping_delta(t.response_tx?, t.poll_rx?) as f64;
    if ra <= 0.0 || db <= 0.0 || ra < db * (1.0 - clock_offset_ratio) {
        return None;
    }
    Some(0.5 * (ra - db * (1.0 - clock_offset_ratio)) * TICK_S)
}

/// An SS-TWR ToF from corrected RX stamps, with the weight of each stamp's error in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectedSsTof {
    /// The ToF, s.
    pub tof_s: f64,
    /// ∂T̂/∂ε of the poll's and the response's RX errors: ½(1 − r) and ½ (docs/physics.md,
    /// "A two-way range's error"). A stamp variance σ² adds w²σ² to the ToF's.
    pub weights: [f64; 2],
}

/// The SS-TWR ToF after subtracting `poll_rx_s` from B's poll stamp and `response_rx_s` from
/// A's response stamp: T̂ = ½ [(R_a − ε_response) − (D_b + ε_poll)(1 − r)].
///
/// Returns `None` if a timestamp is missing or the corrected intervals are degenerate.
pub fn ss_twr_corrected_tof_s(
    t: &SsTwrTimestamps,
    clock_offset_ratio: f64,
    poll_rx_s: f64,
    response_rx_s: f64,
) -> Option<CorrectedSsTof> {
    let ra = wrapping_delta(t.response_rx?, t.poll_tx?) as f64 * TICK_S - response_rx_s;
    let db = wrapping_delta(t.response_tx?, t.poll_rx?) as f64 * TICK_S + poll_rx_s;
    let scale = 1.0 - clock_offset_ratio;
    if !(ra > 0.0 && db > 0.0 && ra >= db * scale) {
        return None;
    }
    let tof_s = 0.5 * (ra - db * scale);
    tof_s.is_finite().then_some(CorrectedSsTof { tof_s, weights: [0.5 * scale, 0.5] })
}

/// The speed of light Decawave's examples use (in air), m/s.
pub const DECAWAVE_SPEED_OF_LIGHT_MPS: f64 = 299_702_547.0;

/// The clock offset ratio from a DW1000 carrier integrator reading on a channel with centre
/// frequency `centre_hz`, as the API computes it: integrator × (998.4 MHz / 2 / 1024 / 131072) Hz
/// × (−1 / f_c), i.e. the remote clock's rate over the local one, less one.
pub fn clock_offset_ratio_from_integrator(integrator: i32, centre_hz: f64) -> f64 {
    let freq_offset_multiplier = 998.4e6 / 2.0 / 1024.0 / 131_072.0;
    let hertz_to_ppm = -1.0e6 / centre_hz;
    integrator as f64 * (freq_offset_multiplier * hertz_to_ppm / 1.0e6)
}

/// The integrator reading closest to a clock offset ratio (the inverse of
/// [`clock_offset_ratio_from_integrator`], rounded to the register's integer).
pub fn integrator_from_clock_offset_ratio(ratio: f64, centre_hz: f64) -> i32 {
    let unit = clock_offset_ratio_from_integrator(1, centre_hz);
    (ratio / unit).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
}

/// `Distance` as Decawave's `ss_twr_init` example computes it from the low 32 bits of the four
/// stamps: `rtd_init = resp_rx − poll_tx`, `rtd_resp = resp_tx − poll_rx` (32-bit), then
/// `((rtd_init − rtd_resp · (1 − r)) / 2.0) · DWT_TIME_UNITS · SPEED_OF_LIGHT` with `r` and
/// the products in `float`, as C evaluates that expression. Returns the distance in metres.
pub fn decawave_distance_m(rtd_init: u32, rtd_resp: u32, clock_offset_ratio: f32) -> f64 {
    // C: int32 rtd_resp * float (1 − r) → float; int32 rtd_init − float → float; / 2.0 → double.
    let rtd_init = rtd_init as i32 as f32;
    let rtd_resp = rtd_resp as i32 as f32;
    let corrected = rtd_init - rtd_resp * (1.0f32 - clock_offset_ratio);
    let tof_s = (corrected as f64 / 2.0) * TICK_S;
    tof_s * DECAWAVE_SPEED_OF_LIGHT_MPS
}

/// The 32-bit round and reply times of an exchange, as the device logs them
/// (`rtd_init`, `rtd_resp`), or `None` if a stamp is missing.
pub fn round_trip_ticks_u32(t: &SsTwrTimestamps) -> Option<(u32, u32)> {
    let low = |x: u64| x as u32;
    Some((low(t.response_rx?).wrapping_sub(low(t.poll_tx?)), low(t.response_tx?).wrapping_sub(low(t.poll_rx?))))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Injected RX errors removed by equal corrections; the weights against central
    /// differences of the corrections.
    #[test]
    fn corrections_remove_injected_rx_errors_and_the_weights_are_the_derivatives() {
        let r = 3.5e-6;
        let clean = SsTwrTimestamps {
            poll_tx: Some(1_000),
            poll_rx: Some(900_000),
            response_tx: Some(900_000 + 64_000_000),
            response_rx: Some(1_000 + 64_000_000 + 2_000),
        };
        let (e_poll, e_response) = (41u64, 17u64);
        let dirty = SsTwrTimestamps {
            poll_rx: clean.poll_rx.map(|t| t + e_poll),
            response_rx: clean.response_rx.map(|t| t + e_response),
            ..clean
        };
        let expect = ss_twr_tof_s(&clean, r).unwrap();
        let none = ss_twr_corrected_tof_s(&dirty, r, 0.0, 0.0).unwrap();
        assert!((none.tof_s - ss_twr_tof_s(&dirty, r).unwrap()).abs() < 1e-6 * TICK_S);
        let fixed = ss_twr_corrected_tof_s(&dirty, r, e_poll as f64 * TICK_S, e_response as f64 * TICK_S).unwrap();
        assert!((fixed.tof_s - expect).abs() < 1e-6 * TICK_S, "{} vs {expect}", fixed.tof_s);
        let h = 1e-12;
        let at = |dp: f64, dr: f64| ss_twr_corrected_tof_s(&dirty, r, dp, dr).unwrap().tof_s;
        let numeric = [(at(-h, 0.0) - at(h, 0.0)) / (2.0 * h), (at(0.0, -h) - at(0.0, h)) / (2.0 * h)];
        for (w, n) in none.weights.iter().zip(numeric) {
            assert!((w - n).abs() < 1e-6, "weights {:?} vs {numeric:?}", none.weights);
        }
    }

    #[test]
    fn ss_twr_recovers_a_hand_computed_exchange_with_offset() {
        // τ = 2^12 ticks, B's clock faster by r = 2^-16; B's reply 2^26 of its own ticks.
        let tau = 4096.0;
        let r = 1.0 / 65536.0;
        let reply_b = (1u64 << 26) as f64;
        let round_a = 2.0 * tau + reply_b / (1.0 + r);
        let t = SsTwrTimestamps {
            poll_tx: Some(1000),
            poll_rx: Some(5_000_000),
            response_tx: Some(5_000_000 + reply_b as u64),
            response_rx: Some(1000 + round_a.round() as u64),
        };
        // (1 − r) D_b equals D_b / (1 + r) to second order: r² D_b = 2^-6 ticks, plus rounding.
        let corrected = ss_twr_tof_s(&t, r).unwrap() / TICK_S;
        assert!((corrected - tau).abs() < 0.5, "{corrected}");
        // Uncorrected, B's faster clock stretches its reply: ½ r D_b = 512 ticks short.
        let uncorrected = ss_twr_tof_s(&t, 0.0).unwrap() / TICK_S;
        assert!((uncorrected - (tau - 0.5 * reply_b * r)).abs() < 0.5, "{uncorrected}");
        assert_eq!(ss_twr_tof_s(&SsTwrTimestamps { poll_tx: None, ..t }, r), None);
    }

    #[test]
    fn the_decawave_computation_reproduces_logged_distances() {
        // The first four rows of the outdoor dataset's height_50.0cm/58m.csv (rtd_init,
        // rtd_resp, Distance): one integrator reading reproduces all four logged distances to
        // their printed single-precision digits, which no double-precision formula does.
        let rows = [
            (72_130_698u32, 72_105_792u32, 58.25423f64),
            (72_130_638, 72_105_728, 58.272995),
            (72_130_624, 72_105_719, 58.25423),
            (72_130_903, 72_105_994, 58.272995),
        ];
        let unit = clock_offset_ratio_from_integrator(1, 6489.6e6);
        assert!((unit + 5.731e-10).abs() < 1e-13, "{unit}");
        let mut hits = 0;
        for integrator in -6000..=6000 {
            let r = clock_offset_ratio_from_integrator(integrator, 6489.6e6) as f32;
            if rows.iter().all(|&(i, d, want)| (decawave_distance_m(i, d, r) - want).abs() < 5e-6) {
                hits += 1;
            }
        }
        assert!(hits > 0, "no integrator reading reproduces the rows");
        // In double precision the same stamps give a distance off the logged lattice.
        let (i, d, want) = rows[0];
        let r = clock_offset_ratio_from_integrator(1353, 6489.6e6);
        let double = 0.5 * (i as f64 - d as f64 * (1.0 - r)) * TICK_S * DECAWAVE_SPEED_OF_LIGHT_MPS;
        assert!((double - want).abs() > 1e-3, "{double}");
        // The lattice: one float ulp of the difference is 8 ticks, halved.
        let r = 1e-6f32;
        let step = decawave_distance_m(72_130_706, 72_105_792, r) - decawave_distance_m(72_130_698, 72_105_792, r);
        assert!((step - 4.0 * TICK_S * DECAWAVE_SPEED_OF_LIGHT_MPS).abs() < 1e-9, "{step}");
        assert_eq!(
            integrator_from_clock_offset_ratio(clock_offset_ratio_from_integrator(-1234, 6489.6e6), 6489.6e6),
            -1234
        );
    }
}
