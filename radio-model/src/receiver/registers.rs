//! DW1000 diagnostic registers and the levels derived from them (User Manual §4.7).

use serde::Serialize;

/// Register values as the chip reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Registers {
    /// First-path index, 10.6 fixed point (1/64 tap = one timestamp tick).
    pub fp_index: u16,
    /// Magnitudes at ⌊FP_INDEX⌋ + 3, + 2, + 1.
    pub fp_ampl1: u16,
    /// Magnitude at ⌊FP_INDEX⌋ + 2.
    pub fp_ampl2: u16,
    /// Magnitude at ⌊FP_INDEX⌋ + 1.
    pub fp_ampl3: u16,
    /// STD_NOISE.
    pub std_noise: u16,
    /// MAX_NOISE as Decawave's driver reports it (`dwt_rxdiag_t::maxNoise`): the LDE_THRESH
    /// register (0x2E:0000), the threshold the leading-edge detector found the first path
    /// against, so ⌊FP_INDEX⌋ + 1 (FP_AMPL3) is the first tap at or above it
    /// (docs/physics.md §3).
    pub max_noise: u16,
    /// Σ|CIR|² over the channel region, scaled by 2^-17 (16-bit, saturating).
    pub cir_pwr: u16,
    /// Preamble symbols accumulated.
    pub rxpacc: u16,
}

impl Registers {
    /// FP_INDEX in taps.
    pub fn fp_index_taps(&self) -> f64 {
        self.fp_index as f64 / 64.0
    }

    /// Estimated received level `10 log10(C · 2^17 / N²) − A`, dBm (eq. 4).
    pub fn rx_level_dbm(&self, a_db: f64) -> f64 {
        let n = self.rxpacc as f64;
        10.0 * (self.cir_pwr as f64 * 131_072.0 / (n * n)).log10() - a_db
    }

    /// First-path level `10 log10((F1² + F2² + F3²) / N²) − A`, dBm.
    pub fn fp_level_dbm(&self, a_db: f64) -> f64 {
        let n = self.rxpacc as f64;
        let f = [self.fp_ampl1, self.fp_ampl2, self.fp_ampl3].iter().map(|&x| (x as f64).powi(2)).sum::<f64>();
        10.0 * (f / (n * n)).log10() - a_db
    }

    /// First-path SNR `10 log10(F2² / σ²)` (eq. 5), dB.
    pub fn fp_snr_db(&self) -> f64 {
        20.0 * (self.fp_ampl2 as f64 / self.std_noise.max(1) as f64).log10()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_formulas_by_hand() {
        let r = Registers {
            cir_pwr: 10_000,
            rxpacc: 120,
            fp_ampl1: 3000,
            fp_ampl2: 4000,
            fp_ampl3: 0,
            std_noise: 40,
            ..Default::default()
        };
        // 10 log10(1e4 · 131072 / 14400) − 121.74 = 49.5915 − 121.74.
        assert!((r.rx_level_dbm(121.74) - (-72.1485)).abs() < 1e-3);
        // 10 log10(25e6 / 14400) − 121.74 = 32.3958 − 121.74.
        assert!((r.fp_level_dbm(121.74) - (-89.3442)).abs() < 1e-3);
        assert!((r.fp_snr_db() - 40.0).abs() < 1e-12);
    }
}
