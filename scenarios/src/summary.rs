//! summary.json: the stable result keys of a run and of an experiment. Plain data: this
//! module imports nothing from the rest of the crate, so runs and experiments both depend on
//! it and on nothing of each other's results.

use calib::metrics::{ErrorStats, UncertaintyStats};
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
    pub curve: Option<Curve>,
    /// Calibration experiments only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub experiment: Option<ExperimentSummary>,
}

/// summary.json's `curve`: ranging RMSE per method against the number of training periods.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    pub training_periods: Vec<u64>,
    pub ranging_rmse_m: std::collections::BTreeMap<String, Vec<f64>>,
}

/// What summary.json records of an experiment beside the per-method RMSE.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ExperimentSummary {
    pub kind: &'static str,
    pub topologies: usize,
    pub train_pairs: usize,
    pub test_pairs: usize,
    pub methods: Vec<MethodSummary>,
    /// catoa's RMSE over the oracle's, when both ran.
    pub catoa_over_oracle: Option<f64>,
    /// Cold start: mean localization RMSE per method over the test periods, m.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub localization_rmse_m: Vec<(String, f64)>,
    /// Cold start: test periods whose localization failed (no solution or no alignment), per
    /// method; the RMSE above is over the others.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub localization_failures: Vec<(String, usize)>,
    /// Cold start: per topology, each new node's o standard error from the eq. (9) fit, ns
    /// (how well the geometry pins it: nodes on the hull's corners are the weak ones).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub offsets_std_ns: Vec<Vec<f64>>,
    /// Cold start: ranging RMSE per method and topology, m.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub topology_rmse_m: std::collections::BTreeMap<String, Vec<f64>>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MethodSummary {
    pub name: String,
    pub stats: ErrorStats,
    pub uncertainty: Option<UncertaintyStats>,
    pub skipped: usize,
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub skipped_by_reason: std::collections::BTreeMap<&'static str, usize>,
    pub parameters: usize,
}
