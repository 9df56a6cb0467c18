//! Leading-edge detection on CIR magnitudes, as the DW1000's LDE does it (the exact
//! algorithm is undocumented; this is the published outline, docs/physics.md §3):
//! threshold = max(NTM × STD_NOISE, PMULT × MAX_NOISE); the peak is the strongest tap; the
//! first path is the earliest tap above threshold within `search_back_taps` before the peak;
//! its index is refined by linear interpolation of the threshold crossing between that tap
//! and the one before.

use std::ops::Range;

#[derive(Clone, Copy, Debug, PartialEq)]
/// Leading-edge detection settings (docs/physics.md §3).
pub struct LdeParams {
    /// Noise threshold multiplier.
    pub ntm: f64,
    /// Peak (max-noise) multiplier.
    pub pmult: f64,
    /// How far back from the peak the first path is searched, taps.
    pub search_back_taps: usize,
}

impl Default for LdeParams {
    fn default() -> Self {
        LdeParams { ntm: 13.0, pmult: 1.5, search_back_taps: 32 }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
/// What the detector found.
pub struct Detection {
    /// First-path index in taps (interpolated, not yet fixed point).
    pub fp_index: f64,
    /// The peak's tap.
    pub peak_tap: usize,
    /// The threshold the first path was found against (what the chip reports in LDE_THRESH,
    /// which Decawave's driver returns as `maxNoise`).
    pub threshold: f64,
}

impl LdeParams {
    /// The detection threshold: max(NTM × STD_NOISE, PMULT × MAX_NOISE).
    pub fn threshold(&self, std_noise: f64, max_noise: f64) -> f64 {
        (self.ntm * std_noise).max(self.pmult * max_noise)
    }

    /// Detect the first path in `mag[search]` against `threshold`; `None` when nothing
    /// crosses it (the frame is lost).
    pub fn detect(&self, mag: &[f64], search: Range<usize>, threshold: f64) -> Option<Detection> {
        let search = search.start.min(mag.len())..search.end.min(mag.len());
        let (peak_tap, &peak) = mag[search.clone()].iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
        let peak_tap = peak_tap + search.start;
        // NaN magnitudes never detect.
        if peak.is_nan() || peak < threshold {
            return None;
        }
        let from = peak_tap.saturating_sub(self.search_back_taps).max(search.start);
        let k = (from..=peak_tap).find(|&k| mag[k] >= threshold)?;
        let fp_index = if k == 0 || k == from && mag[k - 1] >= threshold {
            k as f64
        } else {
            let (lo, hi) = (mag[k - 1], mag[k]);
            (k - 1) as f64 + ((threshold - lo) / (hi - lo)).clamp(0.0, 1.0)
        };
        Some(Detection { fp_index, peak_tap, threshold })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_leading_edge_not_the_peak() {
        // A weak first path at tap 10 and a strong later path at tap 14.
        let mut mag = vec![1.0; 40];
        mag[9] = 5.0;
        mag[10] = 30.0;
        mag[11] = 12.0;
        mag[14] = 100.0;
        let lde = LdeParams { ntm: 13.0, pmult: 1.5, search_back_taps: 32 };
        let d = lde.detect(&mag, 0..40, lde.threshold(1.0, 1.0)).unwrap();
        assert_eq!(d.peak_tap, 14);
        // Crossing 13 between tap 9 (5) and tap 10 (30): 9 + 8/25.
        assert!((d.fp_index - 9.32).abs() < 1e-12);
    }

    #[test]
    fn nothing_above_threshold_is_a_lost_frame() {
        let mag = vec![1.0; 40];
        let lde = LdeParams::default();
        assert_eq!(lde.detect(&mag, 0..40, lde.threshold(1.0, 1.0)), None);
    }

    #[test]
    fn max_noise_raises_the_threshold() {
        let lde = LdeParams::default();
        assert_eq!(lde.threshold(1.0, 5.0), 13.0);
        assert_eq!(lde.threshold(1.0, 10.0), 15.0);
    }

    #[test]
    fn search_back_is_bounded() {
        let mut mag = vec![0.0; 100];
        mag[10] = 20.0; // an early crossing too far before the peak
        mag[80] = 50.0;
        mag[79] = 20.0;
        let lde = LdeParams { ntm: 13.0, pmult: 0.0, search_back_taps: 32 };
        let d = lde.detect(&mag, 0..100, 13.0).unwrap();
        assert!(d.fp_index > 78.0 && d.fp_index < 79.0, "{}", d.fp_index);
    }
}
