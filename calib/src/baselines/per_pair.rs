//! A separate bias-plus-linear-in-power model per pair: bias_ij = a_ij + b_ij · P̄, with P̄ the
//! mean RX level of the two ToAs. 2 parameters per pair: O(N²), training data needed for
//! every pair, and nothing for a new node.

use super::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use std::collections::BTreeMap;

/// One line per pair (range error against the pair's mean level): the O(N²) family.
pub struct PerPair {
    /// (i, j) with i < j → (a, b).
    fits: BTreeMap<(usize, usize), (f64, f64)>,
}

fn key(m: &PairMeasurement) -> (usize, usize) {
    (m.i.min(m.j), m.i.max(m.j))
}

fn level(m: &PairMeasurement) -> f64 {
    0.5 * (m.rx_level_a_dbm + m.rx_level_c_dbm)
}

impl PerPair {
    /// A line per pair in `train`.
    ///
    /// Returns an error if `train` has no pair with a known range.
    pub fn fit(train: &[PairMeasurement]) -> Result<PerPair, FitError> {
        let mut groups: BTreeMap<(usize, usize), Vec<(f64, f64)>> = BTreeMap::new();
        for m in train {
            let bias = m.raw_range_m - m.true_range_m;
            if bias.is_finite() && level(m).is_finite() {
                groups.entry(key(m)).or_default().push((level(m), bias));
            }
        }
        if groups.is_empty() {
            return Err(FitError::Data {
                method: Method::PerPair,
                message: "no training pair with a known range".into(),
            });
        }
        let fits = groups
            .into_iter()
            .map(|(k, v)| {
                let n = v.len() as f64;
                let (mx, my) = v.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
                let sxx: f64 = v.iter().map(|(x, _)| (x - mx).powi(2)).sum();
                let sxy: f64 = v.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
                // A static pair sees one level: then the slope is 0 and the mean remains.
                let b = if sxx > 1e-9 * n { sxy / sxx } else { 0.0 };
                (k, (my - b * mx, b))
            })
            .collect();
        Ok(PerPair { fits })
    }
}

impl Calibration for PerPair {
    fn method(&self) -> Method {
        Method::PerPair
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        let (a, b) = self.fits.get(&key(m)).ok_or(Skip::UnseenPair(m.i, m.j))?;
        Ok(Corrected { range_m: m.raw_range_m - (a + b * level(m)), variance_m2: None })
    }
    fn parameters(&self) -> usize {
        2 * self.fits.len()
    }
}
