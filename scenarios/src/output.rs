//! Writing a run's directory: everything goes to a hidden sibling first and is renamed into
//! place at the end, so a failed run leaves no half-written output.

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

/// antennas.csv: one row per (node, antenna) of the hardware truth.
fn antennas_csv(hardware: &[radio_model::NodeHardware]) -> String {
    let mut antennas = String::from(ANTENNAS_HEADER);
    antennas.push('\n');
    for (k, hw) in hardware.iter().enumerate() {
        for a in 0..hw.tx_delay_s.len() {
            antennas.push_str(&format!(
                "{k},{a},{},{},{},{},{},{}\n",
                hw.tx_delay_s[a],
                hw.rx_delay_s[a],
                hw.tx_delay_configured_ticks,
                hw.rx_delay_configured_ticks,
                hw.rx_gain_offset_db[a],
                hw.ntm_offset[a]
            ));
        }
    }
    antennas
}

/// One nodes.csv row: the node's clock truth and its reference antenna at t = 0.
fn node_row(k: usize, hw: &radio_model::NodeHardware, world: &sim_core::World) -> String {
    let p = world.reference_in_world(k, sim_core::SimTime::ZERO);
    format!("{k},{},{},{},{},{}\n", hw.initial_skew_ppm, hw.clock.offset_ticks(), p.x, p.y, p.z)
}

/// An experiment's nodes.csv: the same nodes in every topology, one row per (topology, node).
pub const EXPERIMENT_NODES_HEADER: &str = "topology,node,skew_ppm,offset_ticks,x_m,y_m,z_m";

/// nodes.csv and antennas.csv of an experiment's nodes (their hardware is drawn from the
/// scenario's seed whatever the topology).
fn experiment_truth(scenario: &crate::Scenario) -> Result<(String, String), OutputError> {
    let streams = sim_core::RngStreams::new(scenario.seed);
    let protocol =
        crate::scenario::build::protocol_of(&scenario.protocol).map_err(|e| OutputError::Run(RunError::Build(e)))?;
    let duration_s = protocol.period().as_secs_f64() * scenario.periods as f64;
    let radio = crate::scenario::build::radio(scenario, &streams, duration_s)
        .map_err(|e| OutputError::Run(RunError::Build(e)))?;
    let hardware = radio.hardware();
    let mut nodes = String::from(EXPERIMENT_NODES_HEADER);
    nodes.push('\n');
    let build = |e: crate::scenario::build::BuildError| OutputError::Run(RunError::Build(e));
    for t in 0..crate::scenario::build::topologies(scenario, &streams).len() {
        let Some(one) = crate::scenario::build::with_topology(scenario, &streams, t) else { break };
        let world = crate::scenario::build::world(&one, &streams).map_err(build)?;
        for (k, hw) in hardware.iter().enumerate() {
            nodes.push_str(&format!("{t},{}", node_row(k, hw, &world)));
        }
    }
    Ok((nodes, antennas_csv(hardware)))
}

/// A warm-start experiment as one catoa-log: every topology's run (the same runs the
/// experiment made) with the topologies' periods interleaved, topology t's period p as
/// p × topologies + t (so `--periods ..K` takes the first periods of every topology), and
/// positions.csv giving each period's reference-antenna positions.
fn experiment_log(scenario: &crate::Scenario) -> Result<(String, String), OutputError> {
    let streams = sim_core::RngStreams::new(scenario.seed);
    let mut trace = String::new();
    let mut positions = String::from("period,node,x_m,y_m,z_m\n");
    let build = |e: crate::scenario::build::BuildError| OutputError::Run(RunError::Build(e));
    let topologies = crate::scenario::build::topologies(scenario, &streams).len() as u64;
    let mut rows: Vec<(u64, u64, String)> = Vec::new();
    let mut places: Vec<(u64, String)> = Vec::new();
    for t in 0..topologies as usize {
        let Some(one) = crate::scenario::build::with_topology(scenario, &streams, t) else { break };
        let mut bytes = Vec::new();
        crate::simulate::run::run_scenario(&one, RunOptions { trace: Some(&mut bytes), ..Default::default() })?;
        let text = String::from_utf8(bytes)
            .map_err(|e| OutputError::Io { path: PathBuf::from("trace.csv"), source: std::io::Error::other(e) })?;
        // The comment and header once; then each row with its period renumbered.
        for (k, line) in text.lines().enumerate() {
            if k < 2 {
                if t == 0 {
                    trace.push_str(line);
                    trace.push('\n');
                }
                continue;
            }
            let (period, rest) = line.split_once(',').unwrap_or((line, ""));
            let period: u64 = period.parse().map_err(|_| OutputError::Io {
                path: PathBuf::from("trace.csv"),
                source: std::io::Error::other(format!("row {k} of topology {t}: no period")),
            })?;
            rows.push((period * topologies + t as u64, k as u64, rest.to_string()));
        }
        let world = crate::scenario::build::world(&one, &streams).map_err(build)?;
        for p in 0..scenario.periods {
            for k in 0..world.len() {
                let q = world.reference_in_world(k, sim_core::SimTime::ZERO);
                places.push((p * topologies + t as u64, format!("{k},{},{},{}", q.x, q.y, q.z)));
            }
        }
    }
    // Stable sorts: within a period, the run's own row order stays.
    rows.sort_by_key(|(period, k, _)| (*period, *k));
    for (period, _, rest) in rows {
        trace.push_str(&format!("{period},{rest}\n"));
    }
    places.sort_by_key(|(period, _)| *period);
    for (period, rest) in places {
        positions.push_str(&format!("{period},{rest}\n"));
    }
    Ok((trace, positions))
}

/// nodes.csv's header.
pub const NODES_HEADER: &str = "node,skew_ppm,offset_ticks,x_m,y_m,z_m";
/// Per-antenna hardware truth: true delays (s), the firmware's configured delays (ticks),
/// receiver gain error (dB), NTM error.
pub const ANTENNAS_HEADER: &str = "node,antenna,tx_delay_s,rx_delay_s,tx_delay_configured_ticks,rx_delay_configured_ticks,rx_gain_offset_db,ntm_offset";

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
    let DirOptions { catoa, observer: mut extra, cir_probe, world, progress } = options;
    let scenario = load(scenario_file, overrides)?;
    if scenario.experiment.is_some() && (extra.is_some() || cir_probe.is_some()) {
        return Err(OutputError::WatchExperiment(scenario_file.to_path_buf()));
    }
    let dir = out.map_or_else(|| Path::new("results").join(&scenario.name), Path::to_path_buf);
    if dir.exists() && !dir.join("summary.json").is_file() {
        return Err(OutputError::NotOurs(dir));
    }
    let summary = crate::staged::write_dir(
        &dir,
        |staging| {
            if scenario.experiment.is_some() {
                let base = scenario_file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
                return write_experiment(&scenario, base, staging, progress);
            }
            if scenario.output.dataset.is_some() {
                return write_outdoor_dataset(&scenario, staging);
            }
            let trace_path = staging.join("trace.csv");
            let mut trace_file = match scenario.output.trace {
                true => Some(BufWriter::new(fs::File::create(&trace_path).map_err(io(&trace_path))?)),
                false => None,
            };
            let trace = trace_file.as_mut().map(|w| w as &mut dyn Write);
            let output = match &catoa {
                None => crate::simulate::run::run_scenario(
                    &scenario,
                    RunOptions {
                        trace,
                        observer: extra.take(),
                        cir_probe: cir_probe.clone(),
                        world,
                        ..Default::default()
                    },
                )?,
                Some((model, offsets_s)) => {
                    let given = Given { observer: extra.take(), cir_probe: cir_probe.clone(), world };
                    let (output, errors) = run_calibrated_on_nodes(&scenario, trace, model, offsets_s, given)?;
                    let st = calib::metrics::error_stats(&errors);
                    let mut output = output;
                    output.summary.ranging_rmse_m.insert("catoa".into(), st.rmse);
                    output.summary.ranging_mean_error_m.insert("catoa".into(), st.mean);
                    output.summary.ranging_max_abs_error_m.insert("catoa".into(), st.max_abs);
                    let (cal, central) = crate::simulate::observe::calibrated::bytes_per_node_per_period(
                        scenario.nodes.count as usize,
                        scenario.nodes.antennas_m.len(),
                    );
                    output.summary.bytes_per_node_per_period = Some(std::collections::BTreeMap::from([
                        ("catoa".to_string(), cal),
                        ("centralised".to_string(), central),
                    ]));
                    output
                }
            };
            if let Some(mut w) = trace_file {
                w.flush().map_err(io(&trace_path))?;
            }
            let summary_path = staging.join("summary.json");
            let mut json = serde_json::to_string_pretty(&output.summary).map_err(|e| io(&summary_path)(e.into()))?;
            json.push('\n');
            fs::write(&summary_path, json).map_err(io(&summary_path))?;
            let scenario_path = staging.join("scenario.toml");
            let resolved = toml::to_string(&scenario).map_err(|e| io(&scenario_path)(std::io::Error::other(e)))?;
            fs::write(&scenario_path, resolved).map_err(io(&scenario_path))?;
            let nodes_path = staging.join("nodes.csv");
            let mut nodes = String::from(NODES_HEADER);
            nodes.push('\n');
            for (k, hw) in output.hardware.iter().enumerate() {
                nodes.push_str(&node_row(k, hw, &output.world));
            }
            fs::write(&nodes_path, nodes).map_err(io(&nodes_path))?;
            let antennas_path = staging.join("antennas.csv");
            let antennas = antennas_csv(&output.hardware);
            fs::write(&antennas_path, antennas).map_err(io(&antennas_path))?;
            Ok(output.summary)
        },
        |path, source| OutputError::Io { path, source },
    )?;
    Ok((dir, summary))
}

/// What a caller of `run_to_dir` hands on to the calibrated run.
struct Given<'a> {
    observer: Option<&'a mut dyn sim_core::Observer<crate::simulate::observe::Diag>>,
    cir_probe: Option<radio_model::CirProbe>,
    world: Option<&'a sim_core::World>,
}

/// Run `scenario` in the distributed mode with on-node calibration (the paper's Fig. 4): each
/// simulated node applies the on-node calibrator with its own offset to the frames it
/// receives, before sharing its stamps. Returns the run and the range errors (m) of every
/// node's own estimates, each scored against the pair's true range at that period.
fn run_calibrated_on_nodes(
    scenario: &crate::Scenario,
    trace: Option<&mut dyn Write>,
    model: &calib::model::TrainedModel,
    offsets_s: &[f64],
    given: Given<'_>,
) -> Result<(crate::RunOutput, Vec<f64>), OutputError> {
    let Given { observer: extra, cir_probe, world: given_world } = given;
    use crate::scenario::schema::{ProtocolKind, RadioKind};
    let nodes = scenario.nodes.count as usize;
    if scenario.protocol.kind != ProtocolKind::Smnr || scenario.radio.kind != RadioKind::Dw1000 {
        return Err(OutputError::CalibrationNeedsSmnrDw1000);
    }
    if offsets_s.len() != nodes {
        return Err(OutputError::OffsetCount { offsets: offsets_s.len(), nodes });
    }
    let features = model.feature_set().per_antenna() * scenario.nodes.antennas_m.len();
    if model.dim() != features {
        return Err(OutputError::FeatureCount {
            model: model.dim(),
            scenario: features,
            antennas: scenario.nodes.antennas_m.len(),
        });
    }
    let calibrators = offsets_s
        .iter()
        .map(|&o| calib::calibrator::OnNodeCalibrator::new(model, o))
        .collect::<Result<Vec<_>, _>>()
        .map_err(OutputError::Calibrator)?;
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
    let output = match extra {
        Some(x) => {
            let mut both = (&mut on_nodes, x);
            crate::simulate::run::run_scenario(
                scenario,
                RunOptions {
                    features: model.feature_set(),
                    trace,
                    observer: Some(&mut both),
                    cir_probe,
                    world: Some(world),
                    ..Default::default()
                },
            )?
        }
        None => crate::simulate::run::run_scenario(
            scenario,
            RunOptions {
                features: model.feature_set(),
                trace,
                observer: Some(&mut on_nodes),
                cir_probe,
                world: Some(world),
                ..Default::default()
            },
        )?,
    };
    let truth: std::collections::HashMap<(u64, usize, usize), f64> =
        output.samples.iter().map(|s| ((s.period, s.i, s.j), s.true_range_m)).collect();
    let errors = on_nodes
        .per_node
        .iter()
        .filter_map(|e| truth.get(&(e.period, e.i, e.j)).map(|t| e.tof_s * calib::SPEED_OF_LIGHT_MPS - t))
        .collect();
    Ok((output, errors))
}

const COLORS: [(u8, u8, u8); 5] = [(127, 127, 127), (214, 39, 40), (255, 127, 14), (31, 119, 180), (44, 160, 44)];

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
    let mut json = serde_json::to_string_pretty(&summary).map_err(|e| io(&dir.join("summary.json"))(e.into()))?;
    json.push('\n');
    let path = dir.join("summary.json");
    fs::write(&path, json).map_err(io(&path))?;
    let path = dir.join("scenario.toml");
    let text = toml::to_string(scenario).map_err(|e| io(&path)(std::io::Error::other(e)))?;
    fs::write(&path, text).map_err(io(&path))?;
    Ok(summary)
}

/// Run a calibration experiment into `dir`: summary.json, scenario.toml, errors.csv,
/// cdf.csv, model.json (when catoa ran), cdf.png and histogram.png (the paper's Fig. 7), and
/// with `catoa-online` online.png (o error against the periods used), and for tracking
/// tracks.csv and tracking.png (position error against time).
fn write_experiment(
    scenario: &crate::Scenario,
    base: &Path,
    dir: &Path,
    progress: Option<&dyn Fn(&str)>,
) -> Result<Summary, OutputError> {
    use crate::plot::{Series, line_chart};
    use plotters::style::RGBColor;
    let res = crate::experiment::run_experiment(scenario, base, |line| {
        if let Some(p) = progress {
            p(line)
        }
    })?;
    let summary = experiment_summary(scenario, &res)?;
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        fs::write(&path, text).map_err(io(&path))
    };
    let mut json = serde_json::to_string_pretty(&summary).map_err(|e| io(&dir.join("summary.json"))(e.into()))?;
    json.push('\n');
    write("summary.json", json)?;
    write(
        "scenario.toml",
        toml::to_string(scenario).map_err(|e| io(&dir.join("scenario.toml"))(std::io::Error::other(e)))?,
    )?;
    write("errors.csv", res.errors_csv())?;
    let (nodes, antennas) = experiment_truth(scenario)?;
    write("nodes.csv", nodes)?;
    write("antennas.csv", antennas)?;
    write("cdf.csv", res.cdf_csv())?;
    if let Some(model) = &res.model {
        write("model.json", model.to_json())?;
    }
    if scenario.output.trace
        && scenario.experiment.as_ref().is_some_and(|e| e.kind == crate::scenario::schema::ExperimentKind::WarmStart)
    {
        let (trace, positions) = experiment_log(scenario)?;
        write("trace.csv", trace)?;
        write("positions.csv", positions)?;
    }
    let color = |k: usize| {
        let (r, g, b) = COLORS[k % COLORS.len()];
        RGBColor(r, g, b)
    };
    let cdf: Vec<Series<'_>> = res
        .methods
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let mut abs: Vec<f64> = m.errors_m.iter().map(|e| e.abs()).collect();
            abs.sort_by(f64::total_cmp);
            let points = (0..=100)
                .map(|q| (calib::metrics::quantile_sorted(&abs, q as f64 / 100.0), q as f64 / 100.0))
                .collect();
            Series { name: &m.name, points, band: Vec::new(), color: color(k), markers: false }
        })
        .collect();
    line_chart(
        &dir.join("cdf.png"),
        &format!("{}: CDF of |ranging error|", scenario.name),
        "|error| (m)",
        "fraction of test pairs",
        &cdf,
    )?;
    // Histograms over the central 98 % of all errors, 60 bins, as densities.
    let mut all: Vec<f64> = res.methods.iter().flat_map(|m| m.errors_m.iter().copied()).collect();
    all.sort_by(f64::total_cmp);
    let (lo, hi) = (calib::metrics::quantile_sorted(&all, 0.01), calib::metrics::quantile_sorted(&all, 0.99));
    let bins = 60;
    let width = ((hi - lo) / bins as f64).max(1e-9);
    let hist: Vec<Series<'_>> = res
        .methods
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let mut counts = vec![0usize; bins];
            for e in &m.errors_m {
                let b = ((e - lo) / width).floor();
                if b >= 0.0 && (b as usize) < bins {
                    counts[b as usize] += 1;
                }
            }
            let n = m.errors_m.len().max(1) as f64;
            let points = counts
                .iter()
                .enumerate()
                .map(|(b, c)| (lo + (b as f64 + 0.5) * width, *c as f64 / n / width))
                .collect();
            Series { name: &m.name, points, band: Vec::new(), color: color(k), markers: false }
        })
        .collect();
    line_chart(
        &dir.join("histogram.png"),
        &format!("{}: ranging error", scenario.name),
        "error (m)",
        "density (1/m)",
        &hist,
    )?;
    if !res.tracks.is_empty() {
        write("tracks.csv", crate::experiment::tracking::tracks_csv(&res.tracks))?;
        let series: Vec<Series<'_>> = res
            .tracks
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let mut per: std::collections::BTreeMap<u64, (f64, f64)> = Default::default();
                for p in &t.points {
                    let e = per.entry(p.period).or_default();
                    e.0 += (p.position_m[0] - p.truth_m[0]).powi(2) + (p.position_m[1] - p.truth_m[1]).powi(2);
                    e.1 += 1.0;
                }
                let points = per.iter().map(|(p, (sq, n))| (*p as f64, (sq / n).sqrt())).collect();
                Series { name: &t.summary.name, points, band: Vec::new(), color: color(k), markers: false }
            })
            .collect();
        line_chart(
            &dir.join("tracking.png"),
            &format!("{}: position error of the tracked nodes (RMS over nodes)", scenario.name),
            "test period",
            "m",
            &series,
        )?;
    }
    if let Some(online) = &res.online {
        let at = |values: &[f64]| online.periods.iter().zip(values).map(|(p, v)| (*p as f64, *v)).collect();
        let series = [
            Series {
                name: "o error (RMS over nodes)",
                points: at(&online.offsets_error_ns),
                band: Vec::new(),
                color: color(3),
                markers: true,
            },
            Series {
                name: "its standard error (mean over nodes)",
                points: at(&online.offsets_std_ns),
                band: Vec::new(),
                color: color(0),
                markers: true,
            },
        ];
        line_chart(
            &dir.join("online.png"),
            &format!("{}: catoa-online, o against the o of the true positions", scenario.name),
            "periods used (training, then test)",
            "ns",
            &series,
        )?;
    }
    Ok(summary)
}

/// The summary of a validated scenario's run, written nowhere: a calibration experiment when
/// it has one (paths resolved against `base`, its directory), else a plain run. What
/// `catoa sweep` records per run; the summary.json `catoa run` writes, but for `trace`
/// (no trace is written here).
pub fn run_summary(scenario: &crate::Scenario, base: &Path) -> Result<Summary, OutputError> {
    match scenario.experiment {
        Some(_) => experiment_summary(scenario, &crate::experiment::run_experiment(scenario, base, |_| {})?),
        None => Ok(run_scenario(scenario, RunOptions::default())?.summary),
    }
}

fn experiment_summary(
    scenario: &crate::Scenario,
    res: &crate::experiment::ExperimentResult,
) -> Result<Summary, OutputError> {
    let sum = |f: &dyn Fn(&Summary) -> u64| res.runs.iter().map(f).sum::<u64>();
    let first = res.runs.first().ok_or(crate::experiment::ExperimentError::NoData)?;
    let per = |f: &dyn Fn(&calib::metrics::ErrorStats) -> f64| -> std::collections::BTreeMap<String, f64> {
        res.methods.iter().map(|m| (m.name.clone(), f(&m.stats))).collect()
    };
    Ok(Summary {
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        nodes: scenario.nodes.count,
        periods: scenario.periods,
        protocol: first.protocol,
        radio: first.radio,
        rng: first.rng,
        frames: sum(&|s| s.frames),
        receptions: sum(&|s| s.receptions),
        lost_receptions: sum(&|s| s.lost_receptions),
        range_estimates: sum(&|s| s.range_estimates),
        missing_estimates: sum(&|s| s.missing_estimates),
        counter_wraps: sum(&|s| s.counter_wraps),
        ranging_rmse_m: per(&|s| s.rmse),
        ranging_mean_error_m: per(&|s| s.mean),
        ranging_max_abs_error_m: per(&|s| s.max_abs),
        trace: None,
        localization_rmse_m: res.localization.iter().cloned().collect(),
        bytes_per_node_per_period: None,
        curve: res.curve.clone(),
        experiment: Some(res.summary()),
    })
}
