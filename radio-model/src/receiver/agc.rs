//! The receiver's gain control, and with it the received-level estimate as the chip reports
//! it (docs/physics.md §3b).
//!
//! The DW1000 reports its level from the accumulator (CIR_PWR, RXPACC), after its gain
//! control: above a knee the accumulator grows much more slowly than the input, so the
//! reported level compresses. The DW1000 User Manual (§4.7.2) shows the estimated level leaving
//! the diagonal at strong signals; its curve is not tabulated, so here the curve is a soft
//! knee whose three constants are fitted to logged levels (results/twin/), not read off the
//! manual:
//!
//! reported(L) = L − (1 − s) · w · ln(1 + e^{(L − L_k)/w})
//!
//! with knee L_k, slope s above it and softness w. The gain acts ahead of the accumulator on
//! signal and thermal noise alike: it keeps the accumulator in range, CIR_PWR, FP_AMPL1..3 and
//! the reported RX and first-path levels compress together, as the logs show, and the
//! detector's signal-to-noise ratio is left as it was — the logged range bias follows the
//! true level (as APS011's table does), not the compressed one. Logs also show STD_NOISE
//! rising at strong inputs although FP_AMPL is held: a self-noise, a fixed ratio below the
//! input per preamble symbol and accumulating like thermal noise, adds to the reported
//! STD_NOISE and MAX_NOISE (its mechanism is not published; the ratio is fitted).
//!
//! The logged range error follows the gain control's state rather than the accumulator's
//! signal-to-noise ratio (in the outdoor logs it rises by 30 cm from 2 to 40 m while the
//! first-path SNR from the registers stays within ±3 dB, and it levels off where the gain is
//! no longer reduced). The timestamp is therefore delayed by a constant per dB of gain, the
//! receive chain's group delay against its gain setting: one fitted constant, whose
//! mechanism is not published either.

use serde::{Deserialize, Serialize};

/// Gain control and level compression (scenario keys `[radio.agc]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Agc {
    /// Knee L_k: input level where compression sets in, dBm.
    pub knee_dbm: f64,
    /// Slope s of the reported level against the input above the knee (0 holds it flat,
    /// 1 is no compression).
    pub slope: f64,
    /// Softness w of the knee, dB.
    #[serde(default = "default_softness")]
    pub softness_db: f64,
    /// Self-noise per preamble symbol relative to the input, dB (absent: none); it adds to
    /// the reported STD_NOISE and MAX_NOISE.
    pub self_noise_db: Option<f64>,
    /// Timestamp delay per dB of gain, ps/dB: the receive chain's group delay follows the
    /// gain control's state, so a strong signal (less gain) stamps early (default 0).
    #[serde(default)]
    pub delay_ps_per_db: f64,
}

fn default_softness() -> f64 {
    3.0
}

impl Agc {
    /// Whether the constants are usable: finite, slope in [0, 1], softness positive.
    pub fn is_valid(&self) -> bool {
        self.knee_dbm.is_finite()
            && (0.0..=1.0).contains(&self.slope)
            && self.softness_db > 0.0
            && self.softness_db.is_finite()
            && self.self_noise_db.is_none_or(f64::is_finite)
            && self.delay_ps_per_db.is_finite()
    }

    /// The timestamp delay at input level `level_dbm` against a weak signal's, s (≤ 0 for
    /// a positive `delay_ps_per_db`: gain is taken away from strong signals).
    pub fn delay_s(&self, level_dbm: f64) -> f64 {
        self.delay_ps_per_db * 1e-12 * self.gain_db(level_dbm)
    }

    /// The gain applied to the accumulator at input level `level_dbm`, dB (≤ 0).
    pub fn gain_db(&self, level_dbm: f64) -> f64 {
        let x = (level_dbm - self.knee_dbm) / self.softness_db;
        // ln(1 + eˣ) without overflow for large x.
        let softplus = if x > 30.0 { x } else { x.exp().ln_1p() };
        -(1.0 - self.slope) * self.softness_db * softplus
    }

    /// The level the chip reports for input level `level_dbm`, dBm.
    pub fn reported_dbm(&self, level_dbm: f64) -> f64 {
        level_dbm + self.gain_db(level_dbm)
    }

    /// The curve at `levels_dbm`: (input, reported) pairs, for tables and plots.
    pub fn table(&self, levels_dbm: &[f64]) -> Vec<(f64, f64)> {
        levels_dbm.iter().map(|&l| (l, self.reported_dbm(l))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_is_linear_below_the_knee_and_has_slope_s_above() {
        let agc = Agc { knee_dbm: -85.0, slope: 0.2, softness_db: 2.0, self_noise_db: None, delay_ps_per_db: 10.0 };
        // Far below: reported = input to 1e-6 dB; far above: L_k + s (L − L_k).
        assert!((agc.reported_dbm(-120.0) + 120.0).abs() < 1e-6);
        assert!((agc.reported_dbm(-45.0) - (-85.0 + 0.2 * 40.0)).abs() < 1e-6);
        // At the knee: L_k − (1 − s) w ln 2.
        assert!((agc.reported_dbm(-85.0) - (-85.0 - 0.8 * 2.0 * 2f64.ln())).abs() < 1e-12);
        let t = agc.table(&[-100.0, -90.0, -80.0, -70.0]);
        assert!(t.windows(2).all(|w| w[1].1 > w[0].1), "monotone: {t:?}");
        assert!(!Agc { slope: 1.5, ..agc }.is_valid());
        // The delay follows the gain: none far below the knee, 10 ps per dB of gain above.
        assert!(agc.delay_s(-120.0).abs() < 1e-17);
        assert!((agc.delay_s(-45.0) - 10e-12 * (-0.8 * 40.0)).abs() < 1e-17);
    }
}
