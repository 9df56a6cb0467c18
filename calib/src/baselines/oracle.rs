//! The practical floor. For each static link the oracle subtracts the mean of that link's
//! true error over the test periods (antenna delays + its systematic detection bias), so
//! only the noise is left. It reads truth through `OracleTruth`, which only the simulator
//! implements; the other methods cannot reach it. For moving links the "mean over the test
//! periods" is replaced by the truth's own systematic part per frame (antenna delay error +
//! noise-free detection bias), which is the same quantity for a static link.

use super::{Calibration, Corrected, PairMeasurement};

/// What only the simulator knows: the systematic (non-noise) part of a measurement's range
/// error, m.
pub trait OracleTruth: Send + Sync {
    fn systematic_error_m(&self, m: &PairMeasurement) -> Option<f64>;
}

pub struct Oracle<T: OracleTruth> {
    pub truth: T,
}

impl<T: OracleTruth> Calibration for Oracle<T> {
    fn name(&self) -> &'static str {
        "oracle"
    }
    fn correct(&self, m: &PairMeasurement) -> Option<Corrected> {
        let e = self.truth.systematic_error_m(m)?;
        Some(Corrected { range_m: m.raw_range_m - e, variance_m2: None })
    }
    fn parameters(&self) -> usize {
        0
    }
}
