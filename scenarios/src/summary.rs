//! summary.json: the stable result keys of a run.

use crate::observe::RangeSample;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    pub scenario: String,
    pub seed: u64,
    pub nodes: u32,
    pub periods: u64,
    pub protocol: &'static str,
    pub radio: &'static str,
    pub rng: &'static str,
    pub frames: u64,
    pub receptions: u64,
    /// Receptions lost on the receiver's reference antenna (the ones ranging uses).
    pub lost_receptions: u64,
    pub range_estimates: u64,
    /// Pair-periods without an estimate (a missing frame).
    pub missing_estimates: u64,
    /// Total 40-bit counter wraps over all nodes during the run.
    pub counter_wraps: u64,
    /// Per method: root-mean-square of (estimated − true) range, m.
    pub ranging_rmse_m: BTreeMap<String, f64>,
    pub ranging_mean_error_m: BTreeMap<String, f64>,
    pub ranging_max_abs_error_m: BTreeMap<String, f64>,
    /// File name of the trace in the output directory, if written.
    pub trace: Option<String>,
    /// Where localization ran (cold start): mean localization RMSE per method, m.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub localization_rmse_m: BTreeMap<String, f64>,
    /// With a model (`catoa run --model --offsets`): timestamp bytes each node broadcasts per
    /// SM-NR period, `{"catoa": calibrated stamps, "centralised": raw stamps + diagnostics}`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bytes_per_node_per_period: Option<BTreeMap<String, f64>>,
    /// Training-periods experiments: `{"training_periods": [...], "ranging_rmse_m": {"<method>": [...]}}`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curve: Option<crate::experiment::Curve>,
    /// Calibration experiments only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub experiment: Option<crate::experiment::ExperimentSummary>,
}

/// (rmse, mean, max |error|) of the samples' range errors; NaN for no samples.
pub fn error_stats(samples: &[RangeSample]) -> (f64, f64, f64) {
    if samples.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let n = samples.len() as f64;
    let (sum, sum_sq, max) = samples
        .iter()
        .map(RangeSample::error_m)
        .fold((0.0, 0.0, 0.0f64), |(s, q, m), e| (s + e, q + e * e, m.max(e.abs())));
    ((sum_sq / n).sqrt(), sum / n, max)
}
