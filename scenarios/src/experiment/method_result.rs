//! What experiments share about a method: its scored result, the tally that makes it, a
//! calibration under another method's name, and what a warm start hands on.

use calib::baselines::catoa::Catoa;
use calib::baselines::shalaby2023::Shalaby2023;
use calib::baselines::twr::TwrExchange;
use calib::baselines::{Calibration, Corrected, Method, PairMeasurement, Skip};
use calib::metrics::{ErrorStats, UncertaintyStats, error_stats, uncertainty_stats};
use calib::model::TrainedModel;
use serde::Serialize;

/// One method's test errors and their statistics.
#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    /// The method.
    pub name: String,
    #[serde(skip)]
    /// Test errors (corrected − true), m.
    pub errors_m: Vec<f64>,
    /// Their statistics.
    pub stats: ErrorStats,
    /// For methods with a variance.
    pub uncertainty: Option<UncertaintyStats>,
    /// Test pairs the method could not correct.
    pub skipped: usize,
    /// Those skips by reason (`calib::baselines::Skip::reason`).
    pub skipped_by_reason: std::collections::BTreeMap<&'static str, usize>,
    /// Fitted parameters.
    pub parameters: usize,
}

/// One method's result from its corrections of the test pairs, each beside the pair's true
/// range, m.
pub(crate) fn tally(
    name: &str,
    parameters: usize,
    corrections: impl Iterator<Item = (f64, Result<Corrected, Skip>)>,
) -> MethodResult {
    let mut errors = Vec::new();
    let mut variances = Vec::new();
    let mut skipped = 0;
    let mut skipped_by_reason = std::collections::BTreeMap::new();
    for (true_range_m, corrected) in corrections {
        match corrected {
            Ok(c) => {
                errors.push(c.range_m - true_range_m);
                if let Some(v) = c.variance_m2 {
                    variances.push(v);
                }
            }
            Err(skip) => {
                skipped += 1;
                *skipped_by_reason.entry(skip.reason()).or_insert(0) += 1;
            }
        }
    }
    let uncertainty =
        (!variances.is_empty() && variances.len() == errors.len()).then(|| uncertainty_stats(&errors, &variances));
    MethodResult {
        name: name.to_string(),
        stats: error_stats(&errors),
        errors_m: errors,
        uncertainty,
        skipped,
        skipped_by_reason,
        parameters,
    }
}

/// A calibration under another method's name (catoa with o from another estimator).
pub(crate) struct Named(pub(crate) Method, pub(crate) Catoa);

impl Calibration for Named {
    fn method(&self) -> Method {
        self.0
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        self.1.correct(m)
    }
    fn correct_exchange(&self, m: &TwrExchange) -> Result<Corrected, Skip> {
        self.1.correct_exchange(m)
    }
    fn parameters(&self) -> usize {
        self.1.parameters()
    }
}

/// What a cold start inherits from its warm start: ζ and the shalaby2023 fit.
pub(crate) struct Inherited {
    pub(crate) model: TrainedModel,
    pub(crate) spline: Option<Shalaby2023>,
}
