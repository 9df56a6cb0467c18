//! Decawave APS011 range bias (measured − true, cm) against received signal level, channels
//! 2 and 5, for comparison with the bias that leading-edge detection produces.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
/// Pulse repetition frequency.
pub enum Prf {
    #[serde(rename = "16")]
    /// 16 MHz.
    Mhz16,
    #[serde(rename = "64")]
    /// 64 MHz.
    Mhz64,
}

impl Prf {
    /// The constant A of the RX-level formulas, dB.
    pub fn a_db(self) -> f64 {
        match self {
            Prf::Mhz16 => 113.77,
            Prf::Mhz64 => 121.74,
        }
    }
    /// Accumulator length, taps.
    pub fn taps(self) -> usize {
        match self {
            Prf::Mhz16 => 992,
            Prf::Mhz64 => 1016,
        }
    }
}

const RSL_DBM: [f64; 18] = [
    -61.0, -63.0, -65.0, -67.0, -69.0, -71.0, -73.0, -75.0, -77.0, -79.0, -81.0, -83.0, -85.0, -87.0, -89.0, -91.0,
    -93.0, -95.0,
];
const BIAS_16_CM: [f64; 18] =
    [-19.8, -18.7, -17.9, -16.3, -14.3, -12.7, -10.9, -8.4, -5.9, -3.1, 0.0, 3.6, 6.5, 8.4, 9.7, 10.6, 11.0, 11.2];
const BIAS_64_CM: [f64; 18] =
    [-11.0, -10.5, -10.0, -9.3, -8.2, -6.9, -5.1, -2.7, 0.0, 2.1, 3.5, 4.2, 4.9, 6.2, 7.1, 7.6, 8.1, 8.6];

/// The APS011 range bias at received level `rsl_dbm`, metres: linear between table rows,
/// held at the end values outside −95…−61 dBm.
pub fn range_bias_m(prf: Prf, rsl_dbm: f64) -> f64 {
    let table = match prf {
        Prf::Mhz16 => &BIAS_16_CM,
        Prf::Mhz64 => &BIAS_64_CM,
    };
    if rsl_dbm >= RSL_DBM[0] {
        return table[0] / 100.0;
    }
    if rsl_dbm <= RSL_DBM[17] {
        return table[17] / 100.0;
    }
    // Levels descend in the table.
    let i = RSL_DBM.iter().position(|&l| l < rsl_dbm).unwrap_or(17).max(1);
    let (l0, l1) = (RSL_DBM[i - 1], RSL_DBM[i]);
    let f = (rsl_dbm - l0) / (l1 - l0);
    (table[i - 1] + f * (table[i] - table[i - 1])) / 100.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_the_table_and_interpolates() {
        for (k, &l) in RSL_DBM.iter().enumerate() {
            assert!((range_bias_m(Prf::Mhz64, l) * 100.0 - BIAS_64_CM[k]).abs() < 1e-12);
            assert!((range_bias_m(Prf::Mhz16, l) * 100.0 - BIAS_16_CM[k]).abs() < 1e-12);
        }
        assert!((range_bias_m(Prf::Mhz64, -76.0) * 100.0 - (-1.35)).abs() < 1e-12);
        assert_eq!(range_bias_m(Prf::Mhz64, -40.0), -0.11);
        assert_eq!(range_bias_m(Prf::Mhz64, -120.0), 0.086);
    }
}
