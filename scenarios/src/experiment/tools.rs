//! `catoa train` and `catoa calibrate` on scenarios: the warm-start experiment's model, and
//! a simulated scenario's new nodes through calib's cold start
//! ([`calib::pipeline::calibrate_pairs`], the one every front end calls).

use crate::experiment::{ExperimentError, run_experiment};
use crate::scenario::load::{Override, ScenarioError, load};
use crate::simulate::run::RunError;
use calib::cold_start::{AntennaDifference, ColdMeasurement};
use calib::model::{ModelError, TrainedModel};
use calib::pipeline::{AntennaData, CalibrateOptions, OffsetsFile, PipelineError, calibrate_pairs};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
/// Why `catoa train` or `catoa calibrate` cannot run on a scenario.
pub enum ToolError {
    #[error(transparent)]
    /// The scenario does not load.
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    /// The warm-start experiment failed.
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    /// The run failed.
    Run(#[from] RunError),
    #[error(transparent)]
    /// The model cannot be read or written.
    Model(#[from] ModelError),
    #[error(transparent)]
    /// The cold start failed.
    Pipeline(#[from] PipelineError),
    #[error("{0}")]
    /// A scenario the command cannot take.
    Usage(String),
}

/// Run a warm-start experiment scenario and return its CATOA model. `progress` is told each
/// step.
///
/// Returns an error if the scenario does not load, is not a warm start with catoa among its
/// methods, or the experiment fails.
pub fn train(
    scenario_file: &Path,
    overrides: &[Override],
    progress: impl FnMut(&str),
) -> Result<TrainedModel, ToolError> {
    let s = load(scenario_file, overrides)?;
    let is_warm = s.experiment.as_ref().is_some_and(|e| {
        e.kind == crate::scenario::schema::ExperimentKind::WarmStart
            && e.methods.contains(&crate::scenario::schema::Method::Catoa)
    });
    if !is_warm {
        return Err(ToolError::Usage(format!(
            "{}: `train` needs a warm-start experiment whose methods include \"catoa\"",
            scenario_file.display()
        )));
    }
    let base = scenario_file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let res = run_experiment(&s, base, progress)?;
    res.model.ok_or_else(|| ToolError::Usage("no model was trained".into()))
}

/// Simulate the scenario's (new) nodes and estimate their o and positions with a saved model.
///
/// Returns an error if the scenario does not load, is an experiment, does not use the DW1000
/// radio with SM-NR, has moving nodes, its run fails, or the cold start refuses its data.
pub fn calibrate(
    model: &TrainedModel,
    scenario_file: &Path,
    overrides: &[Override],
    options: &CalibrateOptions,
) -> Result<OffsetsFile, ToolError> {
    let s = load(scenario_file, overrides)?;
    if s.experiment.is_some() {
        return Err(ToolError::Usage(format!(
            "{}: `calibrate` takes a plain scenario (no [experiment])",
            scenario_file.display()
        )));
    }
    if s.radio.kind != crate::scenario::schema::RadioKind::Dw1000
        || s.protocol.kind != crate::scenario::schema::ProtocolKind::Smnr
    {
        return Err(ToolError::Usage(format!(
            "{}: `calibrate` needs the \"dw1000\" radio (its diagnostics are the model's features) and SM-NR",
            scenario_file.display()
        )));
    }
    if let Some(m) = s.nodes.motion.first() {
        return Err(ToolError::Usage(format!(
            "{}: node {} moves; the cold start (eq. 9) estimates fixed positions, so calibrate on the nodes standing still (e.g. `--set nodes.motion=[]`: same seed, same hardware) and run the moving scenario with the offsets",
            scenario_file.display(),
            m.node()
        )));
    }
    let (run, collector) = crate::simulate::run::run_collecting(&s, model.feature_set(), options.antennas_m.is_some())?;
    let data: Vec<ColdMeasurement> =
        run.samples.iter().filter_map(|smp| smp.measurement()).map(|m| ColdMeasurement::from(&m)).collect();
    let nodes = s.nodes.count as usize;
    let antennas_given = s.nodes.antennas_m.len();
    match (&options.antennas_m, &collector) {
        (Some(m), Some(c)) => {
            let differences: Vec<AntennaDifference> = c.differences.iter().map(|(_, d)| d.clone()).collect();
            let a = AntennaData {
                differences: &differences,
                missing: c.missing as usize,
                antennas_m: m,
                node_antennas: antennas_given,
                reference: s.nodes.reference_antenna,
            };
            Ok(calibrate_pairs(model, nodes, &data, Some(a), options)?)
        }
        _ => Ok(calibrate_pairs(model, nodes, &data, None, options)?),
    }
}
