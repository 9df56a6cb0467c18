//! Writing a run's directory: everything goes to a hidden sibling first and is renamed into
//! place at the end, so a failed run leaves no half-written output.

mod experiment;
mod figures;
mod on_nodes;
mod truth;

pub use truth::{ANTENNAS_HEADER, EXPERIMENT_NODES_HEADER, NODES_HEADER};

use crate::scenario::load::{Override, ScenarioError, load};
use crate::simulate::run::{RunError, RunOptions, run_scenario};
use crate::simulate::summary::Summary;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
/// Why a run's output directory cannot be written.
pub enum OutputError {
    #[error(transparent)]
    /// The experiment failed.
    Experiment(#[from] crate::experiment::ExperimentError),
    #[error(transparent)]
    /// A chart could not be drawn.
    Plot(#[from] crate::plot::PlotError),
    #[error(transparent)]
    /// The scenario does not load.
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    /// The run failed.
    Run(#[from] RunError),
    #[error("{path}")]
    /// A file could not be written.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error("on-node calibration needs protocol.kind = \"smnr\" and radio.kind = \"dw1000\"")]
    /// On-node calibration of another protocol or radio.
    CalibrationNeedsSmnrDw1000,
    #[error("the offsets file has {offsets} offsets, the scenario {nodes} nodes")]
    /// The offsets file and the scenario disagree on the node count.
    OffsetCount {
        /// Offsets in the file.
        offsets: usize,
        /// Nodes in the scenario.
        nodes: usize,
    },
    #[error("the model takes {model} features, this scenario's nodes give {scenario} ({antennas} antennas)")]
    /// The model and the scenario disagree on the features.
    FeatureCount {
        /// Features the model takes.
        model: usize,
        /// Features the scenario's nodes give.
        scenario: usize,
        /// Antennas per node.
        antennas: usize,
    },
    #[error("the model cannot run on a node")]
    /// The model cannot be turned into on-node calibrators.
    Calibrator(#[source] calib::model::ModelError),
    #[error("{0}: a calibration experiment cannot be watched (--rerun); watch a plain scenario")]
    /// Experiments cannot be watched.
    WatchExperiment(PathBuf),
    #[error("{0}: exists and is not a catoa output directory (no summary.json); refusing to replace it")]
    /// The output path holds something else.
    NotOurs(PathBuf),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

/// What `run_to_dir` adds to a plain run.
#[derive(Default)]
pub struct DirOptions<'a> {
    /// Run the distributed mode with on-node calibration: this saved CATOA model and the
    /// nodes' offsets (s); summary.json then gains the method "catoa".
    pub catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
    /// One more observer of the run (e.g. a viewer's logger). Experiments take none.
    pub observer: Option<&'a mut dyn sim_core::Observer<crate::simulate::observe::Diag>>,
    /// A CIR probe for the DW1000 radio. Experiments take none.
    pub cir_probe: Option<radio_model::CirProbe>,
    /// The scenario's world, when the caller has built it already (see `RunOptions::world`).
    pub world: Option<&'a sim_core::World>,
    /// Told what an experiment is doing (a line per step; a terminal's progress display).
    pub progress: Option<&'a dyn Fn(&str)>,
}

/// Load `scenario_file` with `overrides`, run it (or its experiment) and write `out` (default
/// results/<name>/): summary.json, scenario.toml (as run), nodes.csv, antennas.csv and,
/// unless switched off, trace.csv. Nothing is written unless everything succeeds.
///
/// Returns an error if the scenario does not load, an experiment is given an observer or a
/// probe, `out` exists and is not a catoa output directory, the run fails, or a file cannot
/// be written.
pub fn run_to_dir(
    scenario_file: &Path,
    overrides: &[Override],
    out: Option<&Path>,
    options: DirOptions<'_>,
) -> Result<(PathBuf, Summary), OutputError> {
    let DirOptions { catoa, observer: extra, cir_probe, world, progress } = options;
    let scenario = load(scenario_file, overrides)?;
    if scenario.experiment.is_some() && (extra.is_some() || cir_probe.is_some()) {
        return Err(OutputError::WatchExperiment(scenario_file.to_path_buf()));
    }
    let dir = out.map_or_else(|| Path::new("results").join(&scenario.name), Path::to_path_buf);
    if dir.exists() && !dir.join("summary.json").is_file() {
        return Err(OutputError::NotOurs(dir));
    }
    let base = scenario_file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let plain = Plain { catoa, given: on_nodes::Given { observer: extra, cir_probe, world } };
    let summary = crate::staged::write_dir(
        &dir,
        |staging| {
            if scenario.experiment.is_some() {
                experiment::write_experiment(&scenario, base, staging, progress)
            } else if scenario.output.dataset.is_some() {
                write_outdoor_dataset(&scenario, staging)
            } else {
                write_plain_run(&scenario, staging, plain)
            }
        },
        |path, source| OutputError::Io { path, source },
    )?;
    Ok((dir, summary))
}

/// What a plain run takes beside its scenario.
struct Plain<'a> {
    catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
    given: on_nodes::Given<'a>,
}

/// A plain run (or, with a model, the distributed mode) into `dir`: trace.csv unless switched
/// off, summary.json, scenario.toml, nodes.csv and antennas.csv.
fn write_plain_run(scenario: &crate::Scenario, dir: &Path, plain: Plain<'_>) -> Result<Summary, OutputError> {
    let trace_path = dir.join("trace.csv");
    let mut trace_file = match scenario.output.trace {
        true => Some(BufWriter::new(fs::File::create(&trace_path).map_err(io(&trace_path))?)),
        false => None,
    };
    let trace = trace_file.as_mut().map(|w| w as &mut dyn Write);
    let Plain { catoa, given } = plain;
    let output = match &catoa {
        None => run_scenario(
            scenario,
            RunOptions {
                trace,
                observer: given.observer,
                cir_probe: given.cir_probe,
                world: given.world,
                ..Default::default()
            },
        )?,
        Some((model, offsets_s)) => calibrated_run(scenario, trace, model, offsets_s, given)?,
    };
    if let Some(mut w) = trace_file {
        w.flush().map_err(io(&trace_path))?;
    }
    write_summary_and_scenario(dir, &output.summary, scenario)?;
    let nodes_path = dir.join("nodes.csv");
    let mut nodes = String::from(NODES_HEADER);
    nodes.push('\n');
    for (k, hw) in output.hardware.iter().enumerate() {
        nodes.push_str(&truth::node_row(k, hw, &output.world));
    }
    fs::write(&nodes_path, nodes).map_err(io(&nodes_path))?;
    let antennas_path = dir.join("antennas.csv");
    fs::write(&antennas_path, truth::antennas_csv(&output.hardware)).map_err(io(&antennas_path))?;
    Ok(output.summary)
}

/// The distributed mode's run, its summary gaining the method "catoa" (the nodes' own
/// estimates) and the bytes each node sends per period.
fn calibrated_run(
    scenario: &crate::Scenario,
    trace: Option<&mut dyn Write>,
    model: &calib::model::TrainedModel,
    offsets_s: &[f64],
    given: on_nodes::Given<'_>,
) -> Result<crate::RunOutput, OutputError> {
    let (mut output, errors) = on_nodes::run_calibrated_on_nodes(scenario, trace, model, offsets_s, given)?;
    let st = calib::metrics::error_stats(&errors);
    output.summary.ranging_rmse_m.insert("catoa".into(), st.rmse);
    output.summary.ranging_mean_error_m.insert("catoa".into(), st.mean);
    output.summary.ranging_max_abs_error_m.insert("catoa".into(), st.max_abs);
    let (cal, central) = crate::simulate::observe::calibrated::bytes_per_node_per_period(
        scenario.nodes.count as usize,
        scenario.nodes.antennas_m.len(),
    );
    output.summary.bytes_per_node_per_period =
        Some(std::collections::BTreeMap::from([("catoa".to_string(), cal), ("centralised".to_string(), central)]));
    Ok(output)
}

/// summary.json (pretty, with a final newline) and scenario.toml (the scenario as run).
fn write_summary_and_scenario(dir: &Path, summary: &Summary, scenario: &crate::Scenario) -> Result<(), OutputError> {
    let path = dir.join("summary.json");
    let mut json = serde_json::to_string_pretty(summary).map_err(|e| io(&path)(e.into()))?;
    json.push('\n');
    fs::write(&path, json).map_err(io(&path))?;
    let path = dir.join("scenario.toml");
    let text = toml::to_string(scenario).map_err(|e| io(&path)(std::io::Error::other(e)))?;
    fs::write(&path, text).map_err(io(&path))
}

/// An outdoor-layout run: `dataset/LOS/height_<cm>cm/<m>m.csv` per cell, summary.json and
/// scenario.toml.
fn write_outdoor_dataset(scenario: &crate::Scenario, dir: &Path) -> Result<Summary, OutputError> {
    let cells = crate::twin::outdoor_log::simulate_cells(scenario)?;
    for c in &cells {
        let path = dir.join("dataset").join(crate::twin::outdoor_log::cell_path(c.anchor_height_m, c.distance_m));
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io(parent))?;
        }
        fs::write(&path, &c.csv).map_err(io(&path))?;
    }
    let summary = crate::twin::outdoor_log::summary(scenario, &cells);
    write_summary_and_scenario(dir, &summary, scenario)?;
    Ok(summary)
}

/// The summary of a validated scenario's run, written nowhere: a calibration experiment when
/// it has one (paths resolved against `base`, its directory), else a plain run. What
/// `catoa sweep` records per run; the summary.json `catoa run` writes, but for `trace`
/// (no trace is written here).
pub fn run_summary(scenario: &crate::Scenario, base: &Path) -> Result<Summary, OutputError> {
    match scenario.experiment {
        Some(_) => {
            experiment::experiment_summary(scenario, &crate::experiment::run_experiment(scenario, base, |_| {})?)
        }
        None => Ok(run_scenario(scenario, RunOptions::default())?.summary),
    }
}
