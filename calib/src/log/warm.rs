//! Warm start on a log (eq. 8): the log's SM-NR pairs and two-way exchanges with reference
//! ranges from known positions train ζ and every node's o.

use super::{
    Log, PairOptions, Positions, SmnrPairs, TwrExchanges, WarmStartError, common_antennas, smnr_pairs, twr_exchanges,
};
use crate::baselines::PairMeasurement;
use crate::model::{
    Closure, ClosureConfig, DataDescription, PairSample, Progress, TrainSettings, TrainedModel, closure, train_pairwise,
};
use crate::ranging::Protocol;

/// What a warm start on a log trained on: its SM-NR pairs, and its two-way exchanges when it
/// has any.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainedOn {
    /// The SM-NR pairs (none in a log of two-way exchanges alone).
    pub pairs: SmnrPairs,
    /// The two-way exchanges; `None` when the log has no poll, response or final row.
    pub exchanges: Option<TwrExchanges>,
    /// The closure gate on the trained samples (`crate::model::closure`): whether per-node
    /// offsets explain every link.
    pub closure: Closure,
}

/// Train on `log` with `positions`: the model (with its data description, features under
/// `options.features`, and the protocols it was trained on) and what it was trained on.
/// SM-NR pairs enter as in eq. 8; SS-TWR and DS-TWR exchanges with their receptions'
/// weights (docs/physics.md §2a). An exchange a receiver logged no diagnostics for trains
/// nothing (counted in its report's `without_features`).
///
/// Returns an error if the log's pairs or exchanges cannot be formed (see [`smnr_pairs`] and
/// [`twr_exchanges`]), nodes differ in antennas, nothing has features on every reception,
/// or training fails.
pub fn train_warm(
    log: &Log,
    positions: &Positions,
    settings: &TrainSettings,
    options: &PairOptions,
    progress: impl FnMut(Progress),
) -> Result<(TrainedModel, TrainedOn), WarmStartError> {
    let antennas = common_antennas(log)?;
    let pairs = smnr_pairs(log, Some(positions), options)?;
    let exchanges = log.has_two_way().then(|| twr_exchanges(log, Some(positions), options)).transpose()?;
    let (samples, protocols) = samples(&pairs, exchanges.as_ref(), log.nodes);
    if samples.is_empty() {
        let twr = exchanges.as_ref().map(|e| format!("; exchanges {:?}", e.report)).unwrap_or_default();
        return Err(WarmStartError::NoPairs { file: log.source.clone(), report: format!("{:?}{twr}", pairs.report) });
    }
    let set = crate::model::PairSet { samples, nodes: log.nodes };
    let mut model = train_pairwise(&settings.config(), &set, progress)?;
    model.data = Some(DataDescription::dw1000(log.prf, antennas, options.features).trained_on(protocols));
    let closure = closure(&model, &set, &ClosureConfig::default()).map_err(crate::model::TrainError::from)?;
    Ok((model, TrainedOn { pairs, exchanges, closure }))
}

/// The training samples, pairs first and then exchanges in log order, and their protocols.
fn samples(pairs: &SmnrPairs, exchanges: Option<&TwrExchanges>, nodes: usize) -> (Vec<PairSample>, Vec<Protocol>) {
    let m: Vec<PairMeasurement> = pairs.pairs.iter().map(|p| p.measurement.clone()).collect();
    let mut samples = PairMeasurement::training_set(&m, nodes).samples;
    let mut protocols = if samples.is_empty() { Vec::new() } else { vec![Protocol::Smnr] };
    for x in exchanges.iter().flat_map(|e| &e.exchanges).filter_map(|e| e.measurement()) {
        if let Some(s) = x.training_sample() {
            protocols.push(x.protocol());
            samples.push(s);
        }
    }
    (samples, protocols)
}
