//! Warm start on a log (eq. 8): the log's SM-NR pairs with reference ranges from known
//! positions train ζ and every node's o.

use super::{Log, LogError, PairOptions, Positions, SmnrPairs, smnr_pairs};
use crate::baselines::PairMeasurement;
use crate::model::{DataDescription, Progress, TrainError, TrainSettings, TrainedModel, train_pairwise};

/// Why a log cannot train a model.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WarmStartError {
    #[error(transparent)]
    /// The log or the positions cannot be used.
    Log(#[from] LogError),
    #[error("{file}: nodes have different antenna counts ({counts:?}); one model takes one antenna set")]
    /// Nodes with different antenna counts.
    Antennas {
        /// The log.
        file: String,
        /// Antennas per node.
        counts: Vec<usize>,
    },
    #[error("{file}: no pair with features on both ToAs ({report})")]
    /// Nothing to train on.
    NoPairs {
        /// The log.
        file: String,
        /// What the pairs report says.
        report: String,
    },
    #[error("training: {0}")]
    /// Training failed.
    Train(#[from] TrainError),
    #[error("{file}: {message}")]
    /// The log is not the data the model takes (PRF, antennas).
    Mismatch {
        /// The log.
        file: String,
        /// The model's refusal.
        message: String,
    },
}

/// The antennas every node of `log` has.
///
/// Returns an error if nodes differ.
pub fn common_antennas(log: &Log) -> Result<usize, WarmStartError> {
    let first = log.antennas.first().copied().unwrap_or(0);
    if log.antennas.iter().any(|&a| a != first) {
        return Err(WarmStartError::Antennas { file: log.source.clone(), counts: log.antennas.clone() });
    }
    Ok(first)
}

/// The pairs of `log` for a saved model: its PRF and antennas must be the model's.
///
/// Returns an error if nodes differ in antennas, the model takes other data, the pairs cannot
/// be formed (see [`smnr_pairs`]), or no pair has features on both ToAs.
pub fn model_pairs(
    model: &TrainedModel,
    log: &Log,
    positions: Option<&Positions>,
    options: &PairOptions,
) -> Result<SmnrPairs, WarmStartError> {
    let antennas = common_antennas(log)?;
    model
        .check_data(log.prf, antennas)
        .map_err(|e| WarmStartError::Mismatch { file: log.source.clone(), message: e.to_string() })?;
    let pairs = smnr_pairs(log, positions, options)?;
    if pairs.pairs.is_empty() {
        return Err(WarmStartError::NoPairs { file: log.source.clone(), report: format!("{:?}", pairs.report) });
    }
    Ok(pairs)
}

/// Train on `log` with `positions`: the model (with its data description) and the pairs it
/// was trained on.
///
/// Returns an error if the log's pairs cannot be formed (see [`smnr_pairs`]), nodes differ in
/// antennas, no pair has features on both ToAs, or training fails.
pub fn train_warm(
    log: &Log,
    positions: &Positions,
    settings: &TrainSettings,
    options: &PairOptions,
    progress: impl FnMut(Progress),
) -> Result<(TrainedModel, SmnrPairs), WarmStartError> {
    let antennas = common_antennas(log)?;
    let pairs = smnr_pairs(log, Some(positions), options)?;
    if pairs.pairs.is_empty() {
        return Err(WarmStartError::NoPairs { file: log.source.clone(), report: format!("{:?}", pairs.report) });
    }
    let m: Vec<PairMeasurement> = pairs.pairs.iter().map(|p| p.measurement.clone()).collect();
    let mut model = train_pairwise(&settings.config(), &PairMeasurement::training_set(&m, log.nodes), progress)?;
    model.data = Some(DataDescription::dw1000(log.prf, antennas));
    Ok((model, pairs))
}
