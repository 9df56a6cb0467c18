//! Warm start on a log (eq. 8): the log's SM-NR pairs with reference ranges from known
//! positions train ζ and every node's o.

use super::{Log, PairOptions, Positions, SmnrPairs, WarmStartError, common_antennas, smnr_pairs};
use crate::baselines::PairMeasurement;
use crate::model::{DataDescription, Progress, TrainSettings, TrainedModel, train_pairwise};

/// Train on `log` with `positions`: the model (with its data description, features under
/// `options.features`) and the pairs it was trained on.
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
    if pairs.report.periods == 0 && pairs.report.other_kinds > 0 {
        return Err(WarmStartError::OnlyTwoWay { file: log.source.clone(), rows: pairs.report.other_kinds });
    }
    if pairs.pairs.is_empty() {
        return Err(WarmStartError::NoPairs { file: log.source.clone(), report: format!("{:?}", pairs.report) });
    }
    let m: Vec<PairMeasurement> = pairs.pairs.iter().map(|p| p.measurement.clone()).collect();
    let mut model = train_pairwise(&settings.config(), &PairMeasurement::training_set(&m, log.nodes), progress)?;
    model.data = Some(DataDescription::dw1000(log.prf, antennas, options.features));
    Ok((model, pairs))
}
