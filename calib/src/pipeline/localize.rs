//! Localization of every period from its calibrated ranges: one fit per period, the ranges
//! weighted by their variances, in an arbitrary frame.

use crate::lm::LmConfig;
use crate::localization::{Localization, RangeObservation, localize};
use std::collections::BTreeMap;

/// Ranges grouped by period.
pub type PeriodRanges = BTreeMap<u64, Vec<RangeObservation>>;

/// Every period's positions, and the periods without one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PeriodFixes {
    /// Per period localized, in period order, the fit.
    pub fixes: Vec<(u64, Localization)>,
    /// Per period without a localization (too few nodes or ranges), why.
    pub failures: Vec<(u64, String)>,
}

/// Localize `nodes` nodes in `dim` dimensions in every period of `ranges`, with no anchors.
pub fn localize_periods(nodes: usize, dim: usize, ranges: &PeriodRanges) -> PeriodFixes {
    let mut out = PeriodFixes::default();
    for (&period, obs) in ranges {
        match localize(nodes, dim, obs, &[], &LmConfig::default()) {
            Ok(l) => out.fixes.push((period, l)),
            Err(e) => out.failures.push((period, e.to_string())),
        }
    }
    out
}
