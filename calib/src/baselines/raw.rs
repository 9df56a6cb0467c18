//! No calibration: the raw range.

use super::{Calibration, Corrected, Method, PairMeasurement, Skip};

/// No calibration: the raw range.
pub struct Raw;

impl Calibration for Raw {
    fn method(&self) -> Method {
        Method::Raw
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        Ok(Corrected { range_m: m.raw_range_m, variance_m2: None })
    }
    fn parameters(&self) -> usize {
        0
    }
}
