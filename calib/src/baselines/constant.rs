//! One constant: the mean offset of the training pairs, with their residual variance.

use super::{Calibration, Corrected, Method, PairMeasurement, Skip};

/// One offset (and the residual variance) from the training rows.
pub struct Constant {
    /// The mean range error of the training pairs, m.
    pub offset_m: f64,
    /// Their variance about it, m².
    pub variance_m2: f64,
}

impl Constant {
    /// The mean offset and residual variance of `train`.
    pub fn fit(train: &[PairMeasurement]) -> Constant {
        let e: Vec<f64> = train.iter().map(|m| m.raw_range_m - m.true_range_m).collect();
        let n = e.len().max(1) as f64;
        let offset_m = e.iter().sum::<f64>() / n;
        let variance_m2 = e.iter().map(|x| (x - offset_m).powi(2)).sum::<f64>() / n;
        Constant { offset_m, variance_m2 }
    }
}

impl Calibration for Constant {
    fn method(&self) -> Method {
        Method::Constant
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        Ok(Corrected { range_m: m.raw_range_m - self.offset_m, variance_m2: Some(self.variance_m2) })
    }
    fn parameters(&self) -> usize {
        2
    }
}
