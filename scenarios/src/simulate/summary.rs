//! summary.json: the stable result keys of a run and of an experiment. Plain data: this
//! module imports nothing from the rest of the crate, so runs and experiments both depend on
//! it and on nothing of each other's results.

use calib::metrics::{ErrorStats, UncertaintyStats};
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Serialize, PartialEq)]
/// summary.json of a run or an experiment.
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// Its seed.
    pub seed: u64,
    /// Nodes.
    pub nodes: u32,
    /// Periods.
    pub periods: u64,
    /// "smnr" or "ds_twr".
    pub protocol: &'static str,
    /// "ideal" or "dw1000".
    pub radio: &'static str,
    /// The RNG contract (`catoa-rng-v1`).
    pub rng: &'static str,
    /// Frames emitted.
    pub frames: u64,
    /// Receptions (frames × receiving antennas).
    pub receptions: u64,
    /// Receptions lost on the receiver's reference antenna (the ones ranging uses).
    pub lost_receptions: u64,
    /// Range estimates.
    pub range_estimates: u64,
    /// Pair-periods without an estimate (a missing frame).
    pub missing_estimates: u64,
    /// Total 40-bit counter wraps over all nodes during the run.
    pub counter_wraps: u64,
    /// Per method: root-mean-square of (estimated − true) range, m.
    pub ranging_rmse_m: BTreeMap<String, f64>,
    /// Per method: mean (estimated − true) range, m.
    pub ranging_mean_error_m: BTreeMap<String, f64>,
    /// Per method: largest |estimated − true| range, m.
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

/// A method whose cold start failed on some topologies: it is scored on the others only, and
/// summary.json says so (a sweep's aggregate `n` counts the runs that scored it).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FitFailure {
    /// The method.
    pub method: String,
    /// Topologies on which it failed.
    pub topologies: usize,
    /// Why, on the first of them.
    pub error: String,
}

/// summary.json's `curve`: ranging RMSE per method against the number of training periods.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    /// The counts.
    pub training_periods: Vec<u64>,
    /// Per method, one RMSE per count, m.
    pub ranging_rmse_m: std::collections::BTreeMap<String, Vec<f64>>,
}

/// Which experiment a result is of, as summary.json names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ResultKind {
    /// `experiment.kind = "warm_start"`.
    WarmStart,
    /// `experiment.kind = "cold_start"`.
    ColdStart,
    /// A cold start over a list of `training_periods`: its curve.
    TrainingPeriods,
    /// `experiment.kind = "tracking"`.
    Tracking,
}

/// What summary.json records of an experiment beside the per-method RMSE.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ExperimentSummary {
    /// Which experiment ran.
    pub kind: ResultKind,
    /// Topologies simulated.
    pub topologies: usize,
    /// Training pairs.
    pub train_pairs: usize,
    /// Test pairs.
    pub test_pairs: usize,
    /// Per method.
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
    /// Cold start with `catoa-online`: the o error against the periods used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub online: Option<OnlineCurve>,
    /// Tracking: per method, the track's position RMSE and its consistency.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tracking: Vec<TrackSummary>,
    /// Cold start: methods whose fit failed on some topology, and why (absent when none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fit_failures: Vec<FitFailure>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
/// One method's scores in summary.json.
pub struct MethodSummary {
    /// The method.
    pub name: String,
    /// Its error statistics.
    pub stats: ErrorStats,
    /// Its variance's calibration (methods with one).
    pub uncertainty: Option<UncertaintyStats>,
    /// Test pairs it could not correct.
    pub skipped: usize,
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    /// Those by reason.
    pub skipped_by_reason: std::collections::BTreeMap<&'static str, usize>,
    /// Fitted parameters.
    pub parameters: usize,
}

/// The curve in summary.json (`online`): per checkpoint, the o error averaged over the
/// topologies.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct OnlineCurve {
    /// Periods used by the estimate (training periods first, then test periods).
    pub periods: Vec<u64>,
    /// RMS over nodes of o − reference o, ns, mean over topologies.
    pub offsets_error_ns: Vec<f64>,
    /// The estimate's own standard error, mean over nodes and topologies, ns.
    pub offsets_std_ns: Vec<f64>,
}

impl OnlineCurve {
    /// Per checkpoint (periods used), the mean over the topologies that reached it of their
    /// (periods used, o error s, o standard error s); `None` without any.
    pub fn of(topologies: &[Vec<(u64, f64, f64)>]) -> Option<OnlineCurve> {
        let mut at: BTreeMap<u64, (f64, f64, f64)> = BTreeMap::new();
        for &(periods, err, std) in topologies.iter().flatten() {
            let e = at.entry(periods).or_default();
            *e = (e.0 + err, e.1 + std, e.2 + 1.0);
        }
        (!at.is_empty()).then(|| OnlineCurve {
            periods: at.keys().copied().collect(),
            offsets_error_ns: at.values().map(|v| v.0 / v.2 * 1e9).collect(),
            offsets_std_ns: at.values().map(|v| v.1 / v.2 * 1e9).collect(),
        })
    }
}

/// One method's track of the run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TrackSummary {
    /// The method.
    pub name: String,
    /// RMS over tracked nodes and test periods of the position error, m.
    pub position_rmse_m: f64,
    /// NEES and NIS.
    pub consistency: calib::tracking::Consistency,
    /// Ranges the method could not correct (not given to the filter).
    pub skipped: usize,
}
