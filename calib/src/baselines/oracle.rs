//! The practical floor: subtract each measurement's systematic error, leaving only the noise.
//! It reads truth through `OracleTruth`, which only the simulator implements (scenarios:
//! `TestMeanTruth` — each static link's mean error over the test periods — and
//! `SystematicTruth` for moving links — each frame's antenna-delay and noise-free detection
//! errors); the other methods cannot reach it.

use super::{Calibration, Corrected, Method, PairMeasurement, Skip};

/// What only the simulator knows: the systematic (non-noise) part of a measurement's range
/// error, m.
pub trait OracleTruth: Send + Sync {
    /// The systematic error of `m`, m; `None` where the truth does not cover it.
    fn systematic_error_m(&self, m: &PairMeasurement) -> Option<f64>;
}

/// Removes the simulator's systematic error, leaving only the noise: the floor.
pub struct Oracle<T: OracleTruth> {
    /// Where the truth comes from.
    pub truth: T,
}

impl<T: OracleTruth> Calibration for Oracle<T> {
    fn method(&self) -> Method {
        Method::Oracle
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        let e = self.truth.systematic_error_m(m).ok_or(Skip::NoTruth(m.i, m.j))?;
        Ok(Corrected { range_m: m.raw_range_m - e, variance_m2: None })
    }
    fn parameters(&self) -> usize {
        0
    }
}
