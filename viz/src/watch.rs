//! `catoa run --rerun`: a scenario's run with the rerun logger beside it, or a tracking
//! experiment's tracks logged after it ran.

use crate::logger::{RerunLogger, Sink, VizError, log_tracks, parse_link, recording};
use scenarios::scenario::schema::ExperimentKind;
use std::path::{Path, PathBuf};

/// What a watched run takes beside its scenario.
#[non_exhaustive]
pub struct WatchOptions {
    /// Where the recording goes.
    pub sink: Sink,
    /// `--rerun-cir TX,RX`: the link whose CIR is logged at each reception.
    pub cir_link: Option<String>,
    /// A saved CATOA model and the nodes' offsets (s): the distributed mode, with the
    /// calibrated estimates logged beside the raw ones.
    pub catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
}

impl WatchOptions {
    /// Watch with `sink`, no CIR and no model.
    pub fn new(sink: Sink) -> Self {
        WatchOptions { sink, cir_link: None, catoa: None }
    }
}

/// Why a run cannot be watched.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    /// The logger or the recording failed.
    #[error(transparent)]
    Viz(#[from] VizError),
    /// The scenario does not load.
    #[error(transparent)]
    Scenario(#[from] scenarios::ScenarioError),
    /// The scenario cannot be built into a simulation.
    #[error(transparent)]
    Build(#[from] scenarios::scenario::build::BuildError),
    /// The run or its directory failed.
    #[error(transparent)]
    Output(#[from] scenarios::OutputError),
    /// A calibration experiment (other than tracking) has no run to watch.
    #[error("{}: a calibration experiment cannot be watched (--rerun); watch a plain scenario or a tracking experiment", .0.display())]
    Experiment(PathBuf),
    /// A tracking experiment logs its tracks, not a link's CIR.
    #[error("--rerun-cir: a tracking experiment logs its tracks, not a link's CIR")]
    TrackingCir,
    /// The scenario as run cannot be written as TOML for the recording.
    #[error("the scenario as TOML: {0}")]
    Toml(#[from] toml::ser::Error),
    /// The tracking experiment's tracks.csv cannot be read back.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Run `scenario_file` (with `overrides`) into `out` as `catoa run` does, logging it to the
/// sink as it runs: each period's truth, estimates and ranges, and the probed link's CIR. A
/// tracking experiment runs first and its tracks are logged after.
///
/// Returns an error if the scenario does not load or build, is a calibration experiment
/// other than tracking, names a CIR link that is not two nodes of it, or the recording, the
/// run or its directory fails. A calibration experiment is refused before the recording
/// (and its file) exists.
pub fn watch(
    scenario_file: &Path,
    overrides: &[scenarios::Override],
    out: Option<&Path>,
    options: WatchOptions,
) -> Result<(PathBuf, scenarios::Summary), WatchError> {
    let WatchOptions { sink, cir_link, catoa } = options;
    let s = scenarios::load(scenario_file, overrides)?;
    match s.experiment.as_ref().map(|e| e.kind) {
        Some(ExperimentKind::Tracking) if cir_link.is_some() => return Err(WatchError::TrackingCir),
        Some(ExperimentKind::Tracking) => return tracks(&s, scenario_file, overrides, out, &sink),
        Some(_) => return Err(WatchError::Experiment(scenario_file.to_path_buf())),
        None => {}
    }
    let streams = sim_core::RngStreams::new(s.seed);
    let world = scenarios::scenario::build::world(&s, &streams)?;
    let protocol = scenarios::scenario::build::protocol_of(&s.protocol)?;
    let probe = match cir_link {
        Some(link) => {
            let (tx, rx) = parse_link(&link, world.len())?;
            Some(radio_model::CirProbe::new(tx, rx, world.nodes[rx].reference_antenna))
        }
        None => None,
    };
    let central = scenarios::simulate::observe::central::CentralRanging::new(
        &world,
        &protocol,
        scenarios::simulate::run::smnr_options(&s),
        scenarios::scenario::build::prf(&s),
        catoa.as_ref().map_or(calib::features::FeatureSet::Paper, |(m, _)| m.feature_set()),
    );
    let method = catoa.as_ref().map(|(m, o)| calib::baselines::catoa::Catoa {
        model: m.clone(),
        offsets_s: o.clone(),
        offsets_std_s: None,
    });
    let rec = recording(&s.name, s.seed, &sink)?;
    let text = toml::to_string(&s)?;
    let mut logger = RerunLogger::new(rec, &world, &protocol, central, s.periods, &text, method, probe.clone())?;
    // The run simulates this same world (no second copy beside it).
    let options = scenarios::DirOptions {
        catoa,
        observer: Some(&mut logger),
        cir_probe: probe,
        world: Some(&world),
        progress: None,
    };
    let result = scenarios::run_to_dir(scenario_file, overrides, out, options)?;
    logger.finish()?;
    Ok(result)
}

/// A tracking experiment: run it into its directory, then log its tracks.csv (every method's
/// estimate beside the truth, per period).
fn tracks(
    s: &scenarios::Scenario,
    scenario_file: &Path,
    overrides: &[scenarios::Override],
    out: Option<&Path>,
    sink: &Sink,
) -> Result<(PathBuf, scenarios::Summary), WatchError> {
    let (dir, summary) = scenarios::run_to_dir(scenario_file, overrides, out, scenarios::DirOptions::default())?;
    let path = dir.join("tracks.csv");
    let text = std::fs::read_to_string(&path).map_err(|source| WatchError::Io { path: path.clone(), source })?;
    let rec = recording(&s.name, s.seed, sink)?;
    log_tracks(&rec, &text)?;
    Ok((dir, summary))
}
