//! `catoa eval`: the grouped cross-validation of `catoa dataset eval` on any catoa-log with
//! positions, grouped by one of its columns; writes OUT: summary.json, folds.csv,
//! predictions.csv and error-vs-level.png.

use super::real_data::{PooledScores, RealDataError, write_cv_dir};
use calib::dataset::cv::{CvData, CvMeasurement, CvResult, grouped_cv};
use calib::dataset::log_cv::LogCvReport;
use calib::features::FeatureSet;
use calib::log::{PairOptions, parse_log, parse_positions, read_group_column};
use serde::Serialize;
use std::path::Path;

/// What `catoa eval` evaluates.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct LogEval<'a> {
    /// The log.
    pub log: &'a Path,
    /// Its positions.
    pub positions: &'a Path,
    /// The column whose values are the groups.
    pub group_by: &'a str,
    /// Folds.
    pub folds: usize,
    /// catoa's features.
    pub features: FeatureSet,
}

impl<'a> LogEval<'a> {
    /// Five folds on the paper's features.
    pub fn new(log: &'a Path, positions: &'a Path, group_by: &'a str) -> Self {
        LogEval { log, positions, group_by, folds: 5, features: FeatureSet::Paper }
    }
}

/// summary.json of `catoa eval`.
#[derive(Clone, Debug, Serialize)]
pub struct LogEvalSummary {
    /// The log.
    pub log: String,
    /// Its positions.
    pub positions: String,
    /// catoa's feature set.
    pub features: FeatureSet,
    /// Folds.
    pub folds: usize,
    /// The column the folds group by.
    pub grouped_by: String,
    /// Distinct groups.
    pub groups: usize,
    /// Measurements scored.
    pub measurements: usize,
    /// What the log gave.
    pub report: LogCvReport,
    /// Each method's pooled scores.
    #[serde(flatten)]
    pub scores: PooledScores,
}

/// Evaluate a log into `out` (staged, renamed into place). Returns the summary.
///
/// Returns an error if the log or positions cannot be read (by file, line and column), the
/// group column is missing or inconsistent within an exchange or period, nothing has a
/// reference range, the cross-validation fails or a file cannot be written.
pub fn eval_log_to_dir(
    e: &LogEval<'_>,
    out: &Path,
    progress: impl FnMut(&str),
) -> Result<LogEvalSummary, RealDataError> {
    if out.exists() && !out.join("summary.json").is_file() {
        return Err(RealDataError::NotOurs(out.to_path_buf()));
    }
    let read = |p: &Path| {
        std::fs::read_to_string(p)
            .map_err(|source| RealDataError::Log(calib::log::LogError::Io { path: p.to_path_buf(), source }))
    };
    let (text, source) = (read(e.log)?, e.log.display().to_string());
    let log = parse_log(&text, &source)?;
    let by_line = read_group_column(&text, &source, e.group_by)?;
    let positions = parse_positions(&read(e.positions)?, &e.positions.display().to_string())?;
    let mut options = PairOptions::default();
    options.features = e.features;
    let (data, report) = CvData::from_log(&log, &positions, e.group_by, &by_line, &options)?;
    if data.samples.is_empty() {
        return Err(RealDataError::NoRows(e.log.to_path_buf(), format!("{report:?}")));
    }
    let cv = grouped_cv(&data, e.folds, &calib::dataset::cv::default_model_config(), progress)?;
    let summary = LogEvalSummary {
        log: source,
        positions: e.positions.display().to_string(),
        features: e.features,
        folds: e.folds,
        grouped_by: e.group_by.to_string(),
        groups: cv.folds.iter().map(|f| f.test_groups.len()).sum(),
        measurements: data.samples.len(),
        report,
        scores: PooledScores::of(&cv),
    };
    write_cv_dir(out, &summary, &data, &cv, predictions_csv(&data, &cv))?;
    Ok(summary)
}

fn predictions_csv(data: &CvData, cv: &CvResult) -> String {
    let mut s = String::from(
        "measurement,kind,group,fold,i,j,true_range_m,raw_range_m,rx_level_dbm,method,correction_m,sigma_m,error_m\n",
    );
    for p in &cv.predictions {
        let sample = &data.samples[p.row];
        let m = sample.measurement.pair();
        let kind = match &sample.measurement {
            CvMeasurement::Pair(_) => "smnr",
            CvMeasurement::Exchange(..) => "two_way",
            CvMeasurement::OneSided(_) => "one_sided",
        };
        s.push_str(&format!(
            "{},{kind},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.row,
            sample.group,
            p.fold,
            m.i,
            m.j,
            m.true_range_m,
            m.raw_range_m,
            m.rx_level_a_dbm,
            p.method,
            p.correction_m,
            p.sigma_m.map(|x| x.to_string()).unwrap_or_default(),
            p.error_m
        ));
    }
    s
}
