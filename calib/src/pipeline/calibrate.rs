//! The cold start a user runs: pairs and two-way exchanges (from one log, several logs, or a
//! simulation) → eq. (9) → the quality review → an [`OffsetsFile`].

use super::offsets::{AntennaOffsets, LayoutFit, OFFSETS_FORMAT, OFFSETS_VERSION};
use super::{OffsetsFile, PipelineError};
use crate::cold_start::{
    AntennaDifference, AntennaLayout, ColdMeasurement, ColdStartConfig, ColdStartError, Concern, LayoutMeasurements,
    LinkFit, ReviewConfig, cold_start, cold_start_antennas, cold_start_layouts, review, review_layouts,
};
use crate::log::{
    Log, PairOptions, PairReport, SmnrPairs, TwrExchange, TwrReport, common_antennas, model_exchanges, model_pairs,
    smnr_differences,
};
use crate::model::TrainedModel;

/// How a cold start fits and judges.
#[derive(Clone, Debug, Default, PartialEq)]
#[non_exhaustive]
pub struct CalibrateOptions {
    /// The estimator's settings (robust by default).
    pub cold_start: ColdStartConfig,
    /// The quality gate's thresholds.
    pub review: ReviewConfig,
    /// Refuse when the quality gate raises a concern ([`PipelineError::Concerns`]).
    pub strict: bool,
    /// Every antenna's body-frame x and y, m, in antenna order: the all-antenna cold start
    /// ([`cold_start_antennas`]) instead of the reference antennas' alone (one layout only).
    pub antennas_m: Option<Vec<[f64; 2]>>,
}

impl CalibrateOptions {
    /// The options with this estimator configuration.
    pub fn with_cold_start(cold_start: ColdStartConfig) -> Self {
        CalibrateOptions { cold_start, ..Default::default() }
    }
}

/// The all-antenna cold start's input beside the pairs.
#[derive(Clone, Copy, Debug)]
pub struct AntennaData<'a> {
    /// Every non-reference antenna's stamp difference against the reference antenna.
    pub differences: &'a [AntennaDifference],
    /// Non-reference antenna receptions that gave none.
    pub missing: usize,
    /// Every antenna's body-frame x and y, m, in antenna order.
    pub antennas_m: &'a [[f64; 2]],
    /// The antennas each node has (the log's or the scenario's): `antennas_m` must give
    /// as many.
    pub node_antennas: usize,
    /// The antenna whose stamps range.
    pub reference: usize,
}

/// One layout of a cold start over several: a name for messages and the offsets file, the
/// node standing at each of its places, and its measurements (indexing the places).
#[derive(Clone, Copy, Debug)]
pub struct NamedLayout<'a> {
    /// The layout's name (its log's path).
    pub name: &'a str,
    /// The node at each place.
    pub nodes: &'a [usize],
    /// Its measurements.
    pub data: &'a [ColdMeasurement],
}

/// The cold-start inputs of a log's pairs.
pub fn cold_measurements(pairs: &SmnrPairs) -> Vec<ColdMeasurement> {
    pairs.pairs.iter().map(|p| ColdMeasurement::from(&p.measurement)).collect()
}

/// A cold start on logs and what became of their pairs and exchanges.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibrated {
    /// The offsets file.
    pub offsets: OffsetsFile,
    /// Each log's SM-NR pairs report, in the logs' order (empty for a log without SM-NR).
    pub pairs: Vec<PairReport>,
    /// Each log's two-way exchanges report, for the logs that have exchanges.
    pub exchanges: Vec<Option<TwrReport>>,
}

/// A log's cold-start measurements: its SM-NR pairs, then its two-way exchanges with features
/// on every reception (an exchange without is counted in its report's `without_features`).
///
/// Returns an error if the log is not the model's data or gives neither pairs nor exchanges.
pub fn log_measurements(
    model: &TrainedModel,
    log: &Log,
) -> Result<(Vec<ColdMeasurement>, PairReport, Option<TwrReport>), PipelineError> {
    let mut data = Vec::new();
    let mut pairs = PairReport::default();
    if log.has_smnr() {
        let found = model_pairs(model, log, None, &PairOptions::default())?;
        data = cold_measurements(&found);
        pairs = found.report;
    }
    let exchanges = match log.has_two_way() {
        false => None,
        true => {
            let found = model_exchanges(model, log, None)?;
            data.extend(found.exchanges.iter().filter_map(|e| match e.measurement()? {
                TwrExchange::Single(m) => ColdMeasurement::from_ss_twr(&m),
                TwrExchange::Double(m) => ColdMeasurement::from_ds_twr(&m),
            }));
            Some(found.report)
        }
    };
    Ok((data, pairs, exchanges))
}

/// Cold start of the nodes in `logs` with a saved model: one log is [`calibrate_pairs`] on its
/// pairs (the all-antenna fit with `options.antennas_m`); several are the same nodes in
/// several layouts ([`calibrate_layouts`]), node k of every log being the same node.
///
/// Returns an error if there is no log, a log is not the model's data or gives no pair,
/// `antennas_m` is given with several logs or another antenna count than the nodes', the cold
/// start refuses the data, or `options.strict` and the quality gate raises concerns.
pub fn calibrate_logs(
    model: &TrainedModel,
    logs: &[Log],
    options: &CalibrateOptions,
) -> Result<Calibrated, PipelineError> {
    match logs {
        [] => Err(PipelineError::NoLog),
        [log] => {
            let (data, pairs, exchanges) = log_measurements(model, log)?;
            let offsets = match &options.antennas_m {
                None => calibrate_pairs(model, log.nodes, &data, None, options)?,
                Some(m) => {
                    let found = smnr_differences(log, model.feature_set())?;
                    let differences: Vec<AntennaDifference> = found.differences.into_iter().map(|(_, d)| d).collect();
                    let a = AntennaData {
                        differences: &differences,
                        missing: found.missing,
                        antennas_m: m,
                        node_antennas: common_antennas(log)?,
                        reference: log.reference_antenna,
                    };
                    calibrate_pairs(model, log.nodes, &data, Some(a), options)?
                }
            };
            Ok(Calibrated { offsets, pairs: vec![pairs], exchanges: vec![exchanges] })
        }
        _ if options.antennas_m.is_some() => Err(PipelineError::AntennasWithLayouts),
        _ => {
            let mut each = Vec::with_capacity(logs.len());
            for log in logs {
                let (data, pairs, exchanges) = log_measurements(model, log)?;
                each.push(((0..log.nodes).collect::<Vec<usize>>(), data, pairs, exchanges));
            }
            let layouts: Vec<NamedLayout> = logs
                .iter()
                .zip(&each)
                .map(|(log, (nodes, data, _, _))| NamedLayout { name: &log.source, nodes, data })
                .collect();
            let offsets = calibrate_layouts(model, &layouts, options)?;
            let (pairs, exchanges) = each.into_iter().map(|(_, _, p, x)| (p, x)).unzip();
            Ok(Calibrated { offsets, pairs, exchanges })
        }
    }
}

/// The cold start (eq. 9) of `nodes` nodes from their pair measurements, with `antennas` the
/// all-antenna one, judged by the quality gate.
///
/// Returns an error if the features are not the model's, `antennas` gives another antenna
/// count than the nodes have, the cold start refuses the data, or `options.strict` and the
/// gate raises concerns.
pub fn calibrate_pairs(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    antennas: Option<AntennaData>,
    options: &CalibrateOptions,
) -> Result<OffsetsFile, PipelineError> {
    check_features(model, data)?;
    let (r, antennas) = match antennas {
        None => (cold_start(model, nodes, data, &options.cold_start)?, None),
        Some(a) if a.antennas_m.len() != a.node_antennas => {
            return Err(PipelineError::AntennaCount { given: a.antennas_m.len(), nodes: a.node_antennas });
        }
        Some(a) => {
            let layout = AntennaLayout { antennas_m: a.antennas_m.to_vec(), reference: a.reference };
            let f = cold_start_antennas(model, nodes, data, a.differences, &layout, &options.cold_start)?;
            let extra = AntennaOffsets {
                antennas_m: layout.antennas_m,
                reference_antenna: layout.reference,
                headings_rad: f.headings_rad,
                headings_std_rad: f.headings_std_rad,
                offsets_s: f.antenna_offsets_s,
                offsets_std_s: f.antenna_offsets_std_s,
                difference_rows: f.difference_rows,
                difference_rows_screened: f.difference_rows_screened,
                receptions_missing: a.missing,
            };
            (f.fit, Some(extra))
        }
    };
    let concerns = gate(review(&r, model, &options.review), options)?;
    Ok(OffsetsFile {
        format: OFFSETS_FORMAT.into(),
        format_version: OFFSETS_VERSION,
        measurement_residual_rms_m: Some(rms(r.residuals_m.iter().copied())),
        link_residual_rms_m: rms(r.links.iter().map(|l| l.residual_m)),
        offsets_s: r.offsets_s,
        offsets_std_s: r.offsets_std_s,
        positions_m: r.positions_m,
        iterations: r.iterations,
        converged: r.converged,
        dim: r.dim,
        links: r.links,
        nlos_pairs: r.nlos_pairs,
        concerns,
        antennas,
        layouts: Vec::new(),
    })
}

/// One cold start over several layouts of the same nodes ([`cold_start_layouts`]), the
/// quality gate reviewing the offsets once and every layout's links ([`review_layouts`]).
///
/// Returns an error naming the layout if one is refused, if the features are not the model's,
/// or `options.strict` and the gate raises concerns.
pub fn calibrate_layouts(
    model: &TrainedModel,
    layouts: &[NamedLayout],
    options: &CalibrateOptions,
) -> Result<OffsetsFile, PipelineError> {
    for l in layouts {
        check_features(model, l.data)?;
    }
    let nodes = layouts.iter().flat_map(|l| l.nodes.iter().map(|n| n + 1)).max().unwrap_or(0);
    let each: Vec<LayoutMeasurements> =
        layouts.iter().map(|l| LayoutMeasurements { nodes: l.nodes, data: l.data }).collect();
    let f = cold_start_layouts(model, nodes, &each, &options.cold_start).map_err(|e| match e {
        ColdStartError::Layout { layout, source } => PipelineError::Layout {
            name: layouts.get(layout).map_or_else(|| format!("layout {layout}"), |l| l.name.to_string()),
            source: *source,
        },
        other => PipelineError::ColdStart(other),
    })?;
    let concerns = gate(review_layouts(&f, model, &options.review), options)?;
    let all: Vec<&LinkFit> = f.links.iter().flatten().collect();
    Ok(OffsetsFile {
        format: OFFSETS_FORMAT.into(),
        format_version: OFFSETS_VERSION,
        measurement_residual_rms_m: None,
        link_residual_rms_m: rms(all.iter().map(|l| l.residual_m)),
        offsets_s: f.offsets_s,
        offsets_std_s: f.offsets_std_s,
        positions_m: f.positions_m.first().cloned().unwrap_or_default(),
        iterations: f.iterations,
        converged: f.converged,
        dim: f.dim,
        links: f.links.first().cloned().unwrap_or_default(),
        nlos_pairs: f.nlos_pairs,
        concerns,
        antennas: None,
        layouts: layouts
            .iter()
            .zip(f.positions_m)
            .zip(f.links)
            .map(|((l, positions_m), links)| LayoutFit { log: l.name.to_string(), positions_m, links })
            .collect(),
    })
}

/// The concerns, or the refusal when `options.strict` and there are any.
fn gate(concerns: Vec<Concern>, options: &CalibrateOptions) -> Result<Vec<Concern>, PipelineError> {
    match options.strict && !concerns.is_empty() {
        true => Err(PipelineError::Concerns(concerns)),
        false => Ok(concerns),
    }
}

/// Returns an error if a measurement's features are not the model's count.
fn check_features(model: &TrainedModel, data: &[ColdMeasurement]) -> Result<(), PipelineError> {
    let widths = |d: &ColdMeasurement| {
        [d.features_a.len(), d.features_c.len(), d.second_c.as_ref().map_or(model.dim(), |(f, _)| f.len())]
    };
    match data.iter().map(widths).find(|w| w.iter().any(|&n| n != model.dim())) {
        Some(w) => Err(PipelineError::Features {
            model: model.dim(),
            data: w.into_iter().find(|&n| n != model.dim()).unwrap_or(0),
        }),
        None => Ok(()),
    }
}

/// Root mean square; 0 for none.
fn rms(values: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = values.len();
    (values.map(|v| v * v).sum::<f64>() / n.max(1) as f64).sqrt()
}
