//! Using a log with a saved model: the checks that it is the model's data, and its pairs.

use super::{Log, LogError, PairOptions, Positions, SmnrPairs, TwrExchanges, smnr_pairs, twr_exchanges};
use crate::model::TrainedModel;

/// Why a log cannot train a model or be used with one.
#[derive(Debug, thiserror::Error)]
pub enum WarmStartError {
    #[error(transparent)]
    /// The log or the positions cannot be used.
    Log(#[from] LogError),
    #[error("{file}: nodes have different antenna counts ({}); one model takes one antenna set", differing(counts))]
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
    #[cfg(feature = "train")]
    #[error("training: {0}")]
    /// Training failed.
    Train(#[from] crate::model::TrainError),
    #[error("{file}: {message}")]
    /// The log is not the data the model takes (PRF, antennas).
    Mismatch {
        /// The log.
        file: String,
        /// The model's refusal.
        message: String,
    },
}

/// Node 0's antenna count and the nodes whose count differs, bounded.
fn differing(counts: &[usize]) -> String {
    let first = counts.first().copied().unwrap_or(0);
    let others = counts.iter().enumerate().filter(|(_, a)| **a != first).map(|(n, a)| format!("node {n}: {a}"));
    format!("node 0: {first}; {}", crate::text::bounded_list(others))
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

/// The pairs of `log` for a saved model: its PRF and antennas must be the model's, and the
/// features are formed under the model's set (whatever `options.features` says).
///
/// Returns an error if nodes differ in antennas, the model takes other data, the pairs cannot
/// be formed (see [`smnr_pairs`]), or no pair has features on both ToAs.
pub fn model_pairs(
    model: &TrainedModel,
    log: &Log,
    positions: Option<&Positions>,
    options: &PairOptions,
) -> Result<SmnrPairs, WarmStartError> {
    check_model_data(model, log)?;
    let pairs = smnr_pairs(log, positions, &PairOptions { features: model.feature_set(), ..*options })?;
    if pairs.pairs.is_empty() {
        return Err(WarmStartError::NoPairs { file: log.source.clone(), report: format!("{:?}", pairs.report) });
    }
    Ok(pairs)
}

/// The log's PRF and antennas are the model's.
fn check_model_data(model: &TrainedModel, log: &Log) -> Result<(), WarmStartError> {
    let antennas = common_antennas(log)?;
    model
        .check_data(log.prf, antennas)
        .map_err(|e| WarmStartError::Mismatch { file: log.source.clone(), message: e.to_string() })
}

/// The two-way exchanges of `log` for a saved model, with the model's features (see
/// [`twr_exchanges`]).
///
/// Returns an error if nodes differ in antennas, the model takes other data, the exchanges
/// cannot be formed, or none is ranged.
pub fn model_exchanges(
    model: &TrainedModel,
    log: &Log,
    positions: Option<&Positions>,
) -> Result<TwrExchanges, WarmStartError> {
    check_model_data(model, log)?;
    let options = PairOptions { features: model.feature_set(), ..Default::default() };
    let found = twr_exchanges(log, positions, &options)?;
    if found.exchanges.is_empty() {
        return Err(WarmStartError::NoPairs { file: log.source.clone(), report: format!("{:?}", found.report) });
    }
    Ok(found)
}
