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
//! with knee L_k, slope s above it and softness w. The gain scales every accumulated ray, so
//! CIR_PWR, FP_AMPL1..3 and the reported RX and first-path levels compress together, as the
//! logs show. Logs also show STD_NOISE rising at strong inputs although the accumulator's
//! amplitude is held: a self-noise floor a fixed ratio below the input before the gain
//! control (its mechanism is not published; the ratio is fitted).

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
    /// Self-noise floor relative to the input before the gain control, dB (absent: none).
    pub self_noise_db: Option<f64>,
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
        let agc = Agc { knee_dbm: -85.0, slope: 0.2, softness_db: 2.0, self_noise_db: None };
        // Far below: reported = input to 1e-6 dB; far above: L_k + s (L − L_k).
        assert!((agc.reported_dbm(-120.0) + 120.0).abs() < 1e-6);
        assert!((agc.reported_dbm(-45.0) - (-85.0 + 0.2 * 40.0)).abs() < 1e-6);
        // At the knee: L_k − (1 − s) w ln 2.
        assert!((agc.reported_dbm(-85.0) - (-85.0 - 0.8 * 2.0 * 2f64.ln())).abs() < 1e-12);
        let t = agc.table(&[-100.0, -90.0, -80.0, -70.0]);
        assert!(t.windows(2).all(|w| w[1].1 > w[0].1), "monotone: {t:?}");
        assert!(!Agc { slope: 1.5, ..agc }.is_valid());
    }
}
