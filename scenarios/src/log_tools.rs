//! `catoa train --log`, `catoa calibrate --log` and `catoa apply`: the three steps on a user's
//! own `catoa-log` (docs/catoa-log.md). Everything here is calib's; this module reads and
//! writes the files.

use crate::tools::{CalibrateOptions, OffsetsFile, ToolError, offsets_file, write_atomically, write_offsets};
use calib::baselines::Calibration;
use calib::baselines::catoa::Catoa;
use calib::cold_start::ColdMeasurement;
use calib::localization::{RangeObservation, localize};
use calib::log::{Log, PairOptions, PairReport, SmnrPairs, model_pairs, read_log, read_positions, train_warm};
use calib::model::{Progress, TrainSettings, TrainedModel};
use std::collections::BTreeMap;
use std::path::Path;

/// Which periods of a log a command takes: `start..end` (end excluded); all by default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PeriodRange {
    /// First period taken.
    pub start: Option<u64>,
    /// First period not taken.
    pub end: Option<u64>,
}

impl PeriodRange {
    /// Parse `A..B`, `A..` or `..B`.
    ///
    /// Returns an error naming the text if it is none of these or A ≥ B.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("`{text}`: expected A..B, A.. or ..B (period numbers, B excluded)");
        let (a, b) = text.split_once("..").ok_or_else(bad)?;
        let num = |v: &str| if v.is_empty() { Ok(None) } else { v.parse::<u64>().map(Some).map_err(|_| bad()) };
        let r = PeriodRange { start: num(a)?, end: num(b)? };
        match (r.start, r.end) {
            (Some(a), Some(b)) if a >= b => Err(bad()),
            _ => Ok(r),
        }
    }

    /// Whether `period` is taken.
    pub fn contains(&self, period: u64) -> bool {
        self.start.is_none_or(|a| period >= a) && self.end.is_none_or(|b| period < b)
    }
}

/// Read a log, keeping the rows of the periods `periods` takes.
fn read_periods(log_file: &Path, periods: PeriodRange) -> Result<Log, ToolError> {
    let mut log = read_log(log_file)?;
    log.rows.retain(|r| periods.contains(r.period));
    if log.rows.is_empty() {
        return Err(ToolError::Usage(format!("{}: no row in the periods {periods:?}", log_file.display())));
    }
    Ok(log)
}

/// What `train --log` did.
#[derive(Clone, Debug)]
pub struct TrainedOnLog {
    /// The model written.
    pub model: TrainedModel,
    /// The log as read.
    pub log_report: calib::log::LogReport,
    /// Its pairs.
    pub pairs: PairReport,
}

/// Warm start (eq. 8) on `log_file` with the reference positions in `positions_file`,
/// features under `features`; the model goes to `out`.
///
/// Returns an error if either file cannot be read or used, or training fails.
pub fn train_log(
    log_file: &Path,
    positions_file: &Path,
    settings: &TrainSettings,
    features: calib::features::FeatureSet,
    periods: PeriodRange,
    out: &Path,
    progress: impl FnMut(Progress),
) -> Result<TrainedOnLog, ToolError> {
    let log = read_periods(log_file, periods)?;
    let positions = read_positions(positions_file)?;
    let (model, pairs) =
        train_warm(&log, &positions, settings, &PairOptions { features, ..Default::default() }, progress)?;
    write_atomically(out, model.to_json().as_bytes())?;
    Ok(TrainedOnLog { model, log_report: log.report, pairs: pairs.report })
}

/// Read a log (the periods taken) and form its pairs for a saved model.
fn pairs_for(
    model: &TrainedModel,
    log_file: &Path,
    periods: PeriodRange,
    positions: Option<&calib::log::Positions>,
) -> Result<(Log, SmnrPairs), ToolError> {
    let log = read_periods(log_file, periods)?;
    let pairs = model_pairs(model, &log, positions, &PairOptions::default())?;
    Ok((log, pairs))
}

/// Cold start (eq. 9) of the nodes in `log_file` with a saved model; the offsets go to `out`.
///
/// Returns an error if the model or log cannot be read, the log's PRF or antennas are not the
/// model's, the cold start fails, or `options.strict` and the quality gate raises concerns
/// (nothing is written then).
pub fn calibrate_log(
    model_file: &Path,
    log_file: &Path,
    periods: PeriodRange,
    out: &Path,
    options: &CalibrateOptions,
) -> Result<(OffsetsFile, PairReport), ToolError> {
    let model = TrainedModel::load(model_file)?;
    let (log, pairs) = pairs_for(&model, log_file, periods, None)?;
    let data: Vec<ColdMeasurement> = pairs.pairs.iter().map(|p| ColdMeasurement::from(&p.measurement)).collect();
    let found = match &options.antennas_m {
        Some(m) => {
            let antennas = calib::log::common_antennas(&log)?;
            Some((
                calib::log::smnr_differences(&log, model.feature_set())?,
                crate::tools::antenna_layout(m, antennas, log.reference_antenna)?,
            ))
        }
        None => None,
    };
    let differences: Vec<_> = found.iter().flat_map(|(d, _)| d.differences.iter().map(|(_, d)| d.clone())).collect();
    let antennas =
        found.map(|(d, layout)| crate::tools::AntennaData { differences: &differences, missing: d.missing, layout });
    let file = offsets_file(&model, log.nodes, &data, antennas, options)?;
    write_offsets(&file, out)?;
    Ok((file, pairs.report))
}

/// Cold start of the same nodes from several logs, each of one layout (they moved between
/// the logs): one o per node from every log's pairs at once (`calib::cold_start::
/// cold_start_layouts`), node k of every log being the same node. One log is
/// [`calibrate_log`].
///
/// Returns an error as [`calibrate_log`] does, if there is no log, or if `--antennas-m` is
/// given with more than one log (the all-antenna cold start takes one layout).
pub fn calibrate_logs(
    model_file: &Path,
    log_files: &[std::path::PathBuf],
    periods: PeriodRange,
    out: &Path,
    options: &CalibrateOptions,
) -> Result<(OffsetsFile, Vec<PairReport>), ToolError> {
    match log_files {
        [] => Err(ToolError::Usage("calibrate needs a log".into())),
        [one] => calibrate_log(model_file, one, periods, out, options).map(|(file, report)| (file, vec![report])),
        _ if options.antennas_m.is_some() => {
            Err(ToolError::Usage("--antennas-m takes one log: the all-antenna cold start fits one layout".into()))
        }
        _ => {
            let model = TrainedModel::load(model_file)?;
            let (mut layouts, mut reports) = (Vec::new(), Vec::new());
            for file in log_files {
                let (log, pairs) = pairs_for(&model, file, periods, None)?;
                let data: Vec<ColdMeasurement> =
                    pairs.pairs.iter().map(|p| ColdMeasurement::from(&p.measurement)).collect();
                layouts.push((file.display().to_string(), log.nodes, data));
                reports.push(pairs.report);
            }
            let file = crate::tools::layouts_offsets_file(&model, &layouts, options)?;
            write_offsets(&file, out)?;
            Ok((file, reports))
        }
    }
}

/// What `apply` wrote.
#[derive(Clone, Debug, Default)]
pub struct Applied {
    /// Rows of ranges.csv.
    pub ranges: usize,
    /// Pairs the model could not correct, by reason.
    pub skipped: BTreeMap<&'static str, usize>,
    /// Periods localized.
    pub localized_periods: usize,
    /// Periods without a localization (too few nodes or ranges), by period.
    pub localization_failures: Vec<(u64, String)>,
    /// With positions: the raw and calibrated errors' statistics over the rows written.
    pub errors: Option<(calib::metrics::ErrorStats, calib::metrics::ErrorStats)>,
    /// The pairs report.
    pub pairs: PairReport,
}

/// How `apply` runs.
#[derive(Clone, Debug, Default)]
pub struct ApplyOptions<'a> {
    /// Offsets file from `catoa calibrate`; `None` takes the model's own (warm-start) nodes'.
    pub offsets: Option<&'a Path>,
    /// Reference positions: ranges.csv gains `true_range_m` and the errors are reported.
    pub positions: Option<&'a Path>,
    /// The periods to calibrate.
    pub periods: PeriodRange,
    /// Also localize every period.
    pub localize: bool,
}

/// ranges.csv's header.
pub const RANGES_HEADER: &str = "period,i,j,raw_range_m,calibrated_range_m,calibrated_sigma_m";
/// positions.csv's header (`--localize`).
pub const LOCALIZED_HEADER: &str = "period,node,x_m,y_m,z_m";

/// Calibrate every pair of `log_file` with the model and the nodes' offsets, writing
/// `out` (ranges.csv: per period and pair, the raw range, the calibrated one and its σ, and
/// with positions the reference range). With `localize`, also `<out stem>-positions.csv`:
/// per period, positions from the calibrated ranges weighted by their variances, in the
/// offsets file's dimension (2-D without one), in an arbitrary frame.
///
/// Returns an error if a file cannot be read or written, the log is not the model's data, or
/// there are fewer offsets than nodes in the log.
pub fn apply_log(
    model_file: &Path,
    log_file: &Path,
    out: &Path,
    options: &ApplyOptions<'_>,
) -> Result<Applied, ToolError> {
    let model = TrainedModel::load(model_file)?;
    // A cold start's offsets carry their standard errors into every range's σ; the model's
    // own warm-start offsets were trained with ζ and are taken as known.
    let (offsets_s, offsets_std_s, dim, source) = match options.offsets {
        Some(p) => {
            let o = OffsetsFile::load(p)?;
            (o.offsets_s, o.offsets_std_s, o.dim, p.display().to_string())
        }
        None => (model.node_offsets_s.clone(), None, 2, format!("{} (its warm-start nodes)", model_file.display())),
    };
    let positions = options.positions.map(read_positions).transpose()?;
    let (log, pairs) = pairs_for(&model, log_file, options.periods, positions.as_ref())?;
    if offsets_s.len() < log.nodes {
        return Err(ToolError::Usage(format!(
            "{source}: {} offsets, the log {} has {} nodes (calibrate the new ones with `catoa calibrate --log`)",
            offsets_s.len(),
            log_file.display(),
            log.nodes
        )));
    }
    let catoa = Catoa { model, offsets_s, offsets_std_s };
    let mut applied = Applied { pairs: pairs.report.clone(), ..Applied::default() };
    let with_truth = positions.is_some();
    let mut csv = format!("{RANGES_HEADER}{}\n", if with_truth { ",true_range_m" } else { "" });
    let mut by_period: BTreeMap<u64, Vec<RangeObservation>> = BTreeMap::new();
    let (mut raw_err, mut cal_err) = (Vec::new(), Vec::new());
    for p in &pairs.pairs {
        let m = &p.measurement;
        match catoa.correct(m) {
            Ok(c) => {
                let sigma = c.variance_m2.map_or(f64::NAN, f64::sqrt);
                csv.push_str(&format!("{},{},{},{},{},{}", p.period, m.i, m.j, m.raw_range_m, c.range_m, sigma));
                if with_truth {
                    csv.push_str(&format!(",{}", m.true_range_m));
                    raw_err.push(m.raw_range_m - m.true_range_m);
                    cal_err.push(c.range_m - m.true_range_m);
                }
                csv.push('\n');
                applied.ranges += 1;
                by_period.entry(p.period).or_default().push(RangeObservation {
                    i: m.i,
                    j: m.j,
                    range_m: c.range_m,
                    variance_m2: c.variance_m2,
                });
            }
            Err(skip) => *applied.skipped.entry(skip.reason()).or_default() += 1,
        }
    }
    if with_truth {
        applied.errors = Some((calib::metrics::error_stats(&raw_err), calib::metrics::error_stats(&cal_err)));
    }
    let mut positions_csv = None;
    if options.localize {
        let dim = if dim == 3 { 3 } else { 2 };
        let mut text = format!("{LOCALIZED_HEADER}\n");
        for (&period, obs) in &by_period {
            match localize(log.nodes, dim, obs, &[], &calib::lm::LmConfig::default()) {
                Ok(l) => {
                    applied.localized_periods += 1;
                    for (k, p) in l.positions_m.iter().enumerate() {
                        let z = if dim == 3 { p[2] } else { 0.0 };
                        text.push_str(&format!("{period},{k},{},{},{z}\n", p[0], p[1]));
                    }
                }
                Err(e) => applied.localization_failures.push((period, e.to_string())),
            }
        }
        positions_csv = Some(text);
    }
    write_atomically(out, csv.as_bytes())?;
    if let Some(text) = positions_csv {
        write_atomically(&localized_path(out), text.as_bytes())?;
    }
    Ok(applied)
}

/// Where `apply --localize` writes positions: beside `out`, `<stem>-positions.csv`.
pub fn localized_path(out: &Path) -> std::path::PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "ranges".into());
    out.with_file_name(format!("{stem}-positions.csv"))
}
