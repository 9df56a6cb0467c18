//! The distributed mode: a run whose nodes calibrate their own receptions (the paper's Fig. 4).

use super::OutputError;
use crate::simulate::run::{RunError, RunOptions};
use std::io::Write;

/// What a caller of `run_to_dir` hands on to the calibrated run.
pub(super) struct Given<'a> {
    pub(super) observer: Option<&'a mut dyn sim_core::Observer<crate::simulate::observe::Diag>>,
    pub(super) cir_probe: Option<radio_model::CirProbe>,
    pub(super) world: Option<&'a sim_core::World>,
}

/// Run `scenario` in the distributed mode with on-node calibration (the paper's Fig. 4): each
/// simulated node applies the on-node calibrator with its own offset to the frames it
/// receives, before sharing its stamps. Returns the run and the range errors (m) of every
/// node's own estimates, each scored against the pair's true range at that period.
pub(super) fn run_calibrated_on_nodes(
    scenario: &crate::Scenario,
    trace: Option<&mut dyn Write>,
    model: &calib::model::TrainedModel,
    offsets_s: &[f64],
    given: Given<'_>,
) -> Result<(crate::RunOutput, Vec<f64>), OutputError> {
    let Given { observer: extra, cir_probe, world: given_world } = given;
    let calibrators = calibrators(scenario, model, offsets_s)?;
    let built;
    let world = match given_world {
        Some(w) => w,
        None => {
            let streams = sim_core::RngStreams::new(scenario.seed);
            built =
                crate::scenario::build::world(scenario, &streams).map_err(|e| OutputError::Run(RunError::Build(e)))?;
            &built
        }
    };
    let prf = crate::scenario::build::prf(scenario);
    let mut on_nodes = crate::simulate::observe::calibrated::CalibratedSmnr::new(
        world,
        prf,
        crate::simulate::run::smnr_options(scenario),
        calibrators,
    );
    let mut both;
    let observer: &mut dyn sim_core::Observer<crate::simulate::observe::Diag> = match extra {
        Some(x) => {
            both = (&mut on_nodes, x);
            &mut both
        }
        None => &mut on_nodes,
    };
    let options = RunOptions {
        features: model.feature_set(),
        trace,
        observer: Some(observer),
        cir_probe,
        world: Some(world),
        ..Default::default()
    };
    let output = crate::simulate::run::run_scenario(scenario, options)?;
    let truth: std::collections::HashMap<(u64, usize, usize), f64> =
        output.samples.iter().map(|s| ((s.period, s.i, s.j), s.true_range_m)).collect();
    let errors = on_nodes
        .per_node
        .iter()
        .filter_map(|e| truth.get(&(e.period, e.i, e.j)).map(|t| e.tof_s * calib::SPEED_OF_LIGHT_MPS - t))
        .collect();
    Ok((output, errors))
}

/// One on-node calibrator per node, after checking that the scenario is an SM-NR DW1000 run
/// whose nodes give the model's features and that there is one offset per node.
fn calibrators(
    scenario: &crate::Scenario,
    model: &calib::model::TrainedModel,
    offsets_s: &[f64],
) -> Result<Vec<calib::calibrator::OnNodeCalibrator>, OutputError> {
    use crate::scenario::schema::{ProtocolKind, RadioKind};
    let nodes = scenario.nodes.count as usize;
    if scenario.protocol.kind != ProtocolKind::Smnr || scenario.radio.kind != RadioKind::Dw1000 {
        return Err(OutputError::CalibrationNeedsSmnrDw1000);
    }
    if offsets_s.len() != nodes {
        return Err(OutputError::OffsetCount { offsets: offsets_s.len(), nodes });
    }
    let antennas = scenario.nodes.antennas_m.len();
    let features = model.feature_set().per_antenna() * antennas;
    if model.dim() != features {
        return Err(OutputError::FeatureCount { model: model.dim(), scenario: features, antennas });
    }
    offsets_s
        .iter()
        .map(|&o| calib::calibrator::OnNodeCalibrator::new(model, o))
        .collect::<Result<Vec<_>, _>>()
        .map_err(OutputError::Calibrator)
}
