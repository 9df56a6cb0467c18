//! The oracle's view of the truth, which only the simulator has; calibration methods never
//! see it.
//! - `TestMeanTruth`, for static links: the mean error of each link over the test periods
//!   (antenna delays + that link's systematic detection bias), leaving only the noise.
//! - `SystematicTruth`, the equivalent for moving links (whose "mean over the test periods"
//!   mixes geometries): each frame's own systematic error from the truth the radio records —
//!   TX and RX antenna delay errors and the noise-free detection bias of both ToAs.

use calib::baselines::PairMeasurement;
use calib::baselines::oracle::OracleTruth;
use std::collections::BTreeMap;

/// A static link: the pair and its true range to the millimetre (one placement).
fn link(m: &PairMeasurement) -> (usize, usize, i64) {
    (m.i.min(m.j), m.i.max(m.j), (m.true_range_m * 1000.0).round() as i64)
}

/// The oracle's truth from the test pairs: each link's mean error over the test set.
pub struct TestMeanTruth {
    means: BTreeMap<(usize, usize, i64), f64>,
}

impl TestMeanTruth {
    /// From the test set itself (the oracle is allowed to look at it).
    pub fn from_test(test: &[PairMeasurement]) -> Self {
        let mut sums: BTreeMap<(usize, usize, i64), (f64, usize)> = BTreeMap::new();
        for m in test {
            let e = sums.entry(link(m)).or_insert((0.0, 0));
            e.0 += m.raw_range_m - m.true_range_m;
            e.1 += 1;
        }
        TestMeanTruth { means: sums.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect() }
    }
}

impl OracleTruth for TestMeanTruth {
    fn systematic_error_m(&self, m: &PairMeasurement) -> Option<f64> {
        self.means.get(&link(m)).copied()
    }
}

/// Per-frame systematic error of every sample (moving links).
pub struct SystematicTruth {
    by_sample: std::collections::HashMap<(usize, usize, u64), f64>,
}

fn sample_key(m: &PairMeasurement) -> (usize, usize, u64) {
    (m.i, m.j, m.raw_range_m.to_bits())
}

impl SystematicTruth {
    /// From a run's samples and its hardware: ToF error ≈ ½[e_rx(a) + e_rx(c) − e_tx(i) − e_tx(j)],
    /// e_rx the sum of the RX antenna delay error, noise-free detection bias, the antennas' pattern delay and
    /// the gain control's delay; e_tx = configured − true TX
    /// delay (the reference antenna).
    pub fn from_run(
        samples: &[crate::simulate::observe::RangeSample],
        hardware: &[radio_model::NodeHardware],
        world: &sim_core::World,
    ) -> Self {
        let c = radio_model::SPEED_OF_LIGHT_MPS;
        let tick = radio_model::TICK_S;
        let tx_error = |n: usize| {
            let hw = &hardware[n];
            let a = world.nodes[n].reference_antenna;
            hw.tx_delay_configured_ticks as f64 * tick - hw.tx_delay_s[a]
        };
        let mut by_sample = std::collections::HashMap::new();
        for s in samples {
            let (Some(d), Some(m)) = (&s.diagnostics, s.measurement()) else { continue };
            let rx = |t: &radio_model::RxTruth| {
                t.antenna_delay_error_s + t.detection_bias_s + t.pattern_delay_s + t.agc_delay_s
            };
            let e = 0.5 * (rx(&d.truth_a) + rx(&d.truth_c) - tx_error(s.i) - tx_error(s.j));
            if e.is_finite() {
                by_sample.insert(sample_key(&m), c * e);
            }
        }
        SystematicTruth { by_sample }
    }
}

impl OracleTruth for SystematicTruth {
    fn systematic_error_m(&self, m: &PairMeasurement) -> Option<f64> {
        self.by_sample.get(&sample_key(m)).copied()
    }
}
