//! A calibration experiment's directory, and its summary.

use super::{OutputError, io, truth};
use crate::simulate::summary::Summary;
use std::fs;
use std::path::Path;

/// Run a calibration experiment into `dir`: summary.json, scenario.toml, errors.csv,
/// cdf.csv, model.json (when catoa ran), cdf.png and histogram.png (the paper's Fig. 7), and
/// with `catoa-online` online.png (o error against the periods used), and for tracking
/// tracks.csv and tracking.png (position error against time).
pub(super) fn write_experiment(
    scenario: &crate::Scenario,
    base: &Path,
    dir: &Path,
    progress: Option<&dyn Fn(&str)>,
) -> Result<Summary, OutputError> {
    let res = crate::experiment::run_experiment(scenario, base, |line| {
        if let Some(p) = progress {
            p(line)
        }
    })?;
    let summary = experiment_summary(scenario, &res)?;
    write_tables(scenario, &res, &summary, dir)?;
    write_figures(scenario, &res, dir)?;
    Ok(summary)
}

/// The experiment's text files: summary.json, scenario.toml, errors.csv, the hardware truth,
/// cdf.csv, model.json, tracks.csv, and a warm start's trace.csv with its positions.csv when
/// the scenario asks for a trace.
fn write_tables(
    scenario: &crate::Scenario,
    res: &crate::experiment::ExperimentResult,
    summary: &Summary,
    dir: &Path,
) -> Result<(), OutputError> {
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        fs::write(&path, text).map_err(io(&path))
    };
    super::write_summary_and_scenario(dir, summary, scenario)?;
    write("errors.csv", res.errors_csv())?;
    let (nodes, antennas) = truth::experiment_truth(scenario)?;
    write("nodes.csv", nodes)?;
    write("antennas.csv", antennas)?;
    write("cdf.csv", res.cdf_csv())?;
    if let Some(model) = &res.model {
        write("model.json", model.to_json())?;
    }
    let warm =
        scenario.experiment.as_ref().is_some_and(|e| e.kind == crate::scenario::schema::ExperimentKind::WarmStart);
    if scenario.output.trace && warm {
        let (trace, positions) = truth::experiment_log(scenario)?;
        write("trace.csv", trace)?;
        write("positions.csv", positions)?;
    }
    if !res.tracks.is_empty() {
        write("tracks.csv", crate::experiment::tracking::tracks_csv(&res.tracks))?;
    }
    Ok(())
}

/// cdf.png and histogram.png, and tracking.png and online.png when the experiment has them.
fn write_figures(
    scenario: &crate::Scenario,
    res: &crate::experiment::ExperimentResult,
    dir: &Path,
) -> Result<(), OutputError> {
    let name = &scenario.name;
    super::figures::cdf(&dir.join("cdf.png"), name, &res.methods)?;
    super::figures::histogram(&dir.join("histogram.png"), name, &res.methods)?;
    if !res.tracks.is_empty() {
        super::figures::tracking(&dir.join("tracking.png"), name, &res.tracks)?;
    }
    if let Some(online) = &res.online {
        super::figures::online(&dir.join("online.png"), name, online)?;
    }
    Ok(())
}

/// The summary.json of an experiment: the runs' counts summed over topologies, and each
/// method's error statistics.
pub(super) fn experiment_summary(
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
