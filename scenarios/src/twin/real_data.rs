//! `catoa dataset eval`: import a directory of real single-link logs (calib::dataset), run
//! the grouped cross-validation and write OUT: summary.json, folds.csv, predictions.csv and
//! error-vs-level.png.

use crate::plot::{PlotError, Series, line_chart};
use calib::dataset::cv::{CvData, CvError, CvResult, METHODS, grouped_cv};
use calib::dataset::outdoor::{DatasetError, ImportReport, OutdoorRow, import_dir};
use calib::features::FeatureSet;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
/// Why a dataset evaluation cannot be written.
pub enum RealDataError {
    #[error(transparent)]
    /// The import failed.
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    /// The cross-validation failed.
    Cv(#[from] CvError),
    #[error(transparent)]
    /// A log or positions file cannot be used.
    Log(#[from] calib::log::LogError),
    #[error(transparent)]
    /// A chart could not be drawn.
    Plot(#[from] PlotError),
    #[error("{0}: no row could be imported (see the skipped counts: {1})")]
    /// Every row was skipped.
    NoRows(PathBuf, String),
    #[error("{path}")]
    /// A file could not be written.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error("{0}: exists and is not a catoa dataset-eval directory (no summary.json); refusing to replace it")]
    /// The output path holds something else.
    NotOurs(PathBuf),
}

/// summary.json of a dataset evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct DatasetSummary {
    /// The directory evaluated.
    pub dataset: String,
    /// catoa's feature set (absent: the paper's).
    #[serde(skip_serializing_if = "is_paper")]
    pub features: FeatureSet,
    /// Folds.
    pub folds: usize,
    /// What the folds group by.
    pub grouped_by: &'static str,
    /// Rows imported (used).
    pub rows: usize,
    /// Skipped rows by reason.
    pub skipped: BTreeMap<String, usize>,
    /// The import report.
    pub import: ImportReport,
    /// Each method's pooled scores.
    #[serde(flatten)]
    pub scores: PooledScores,
}

/// Each method's scores pooled over the folds, as summary.json records them.
#[derive(Clone, Debug, Serialize)]
pub struct PooledScores {
    /// Per method, m.
    pub ranging_rmse_m: BTreeMap<String, f64>,
    /// Per method, m.
    pub ranging_mean_error_m: BTreeMap<String, f64>,
    /// Methods with a variance only.
    pub nll: BTreeMap<String, f64>,
    /// Methods with a variance only.
    pub coverage_95: BTreeMap<String, f64>,
}

impl PooledScores {
    /// The pooled scores of `cv`.
    pub fn of(cv: &CvResult) -> Self {
        let pick = |f: &dyn Fn(&calib::dataset::cv::Score) -> Option<f64>| -> BTreeMap<String, f64> {
            cv.pooled.iter().filter_map(|s| f(s).map(|v| (s.method.to_string(), v))).collect()
        };
        PooledScores {
            ranging_rmse_m: pick(&|s| Some(s.rmse_m)),
            ranging_mean_error_m: pick(&|s| Some(s.mean_error_m)),
            nll: pick(&|s| s.nll),
            coverage_95: pick(&|s| s.coverage_95),
        }
    }
}

/// Write a cross-validation's directory `out` (staged): `summary`, folds.csv, `predictions`
/// as predictions.csv, and error-vs-level.png.
///
/// Returns an error if a file cannot be written or the chart drawn.
pub(crate) fn write_cv_dir<S: Serialize>(
    out: &Path,
    summary: &S,
    data: &CvData,
    cv: &CvResult,
    predictions: String,
) -> Result<(), RealDataError> {
    write_staged(out, summary, |staging, write| {
        write("folds.csv", folds_csv(cv))?;
        write("predictions.csv", predictions)?;
        plot_error_vs_level(&staging.join("error-vs-level.png"), data, cv)?;
        Ok(())
    })
}

/// The rows of `dir` for a result directory `out`.
///
/// Returns an error if `out` holds something other than our results, or no row imports.
fn import_for(dir: &Path, out: &Path) -> Result<(Vec<OutdoorRow>, ImportReport), RealDataError> {
    if out.exists() && !out.join("summary.json").is_file() {
        return Err(RealDataError::NotOurs(out.to_path_buf()));
    }
    let (rows, report) = import_dir(dir)?;
    if rows.is_empty() {
        return Err(RealDataError::NoRows(dir.to_path_buf(), format!("{:?}", report.skipped)));
    }
    Ok((rows, report))
}

fn is_paper(f: &FeatureSet) -> bool {
    *f == FeatureSet::Paper
}

/// One per [`METHODS`] entry: raw, constant, per-node, shalaby2023, catoa.
const COLORS: [(u8, u8, u8); 5] = [(127, 127, 127), (148, 103, 189), (44, 160, 44), (255, 127, 14), (31, 119, 180)];

/// Evaluate `dir` into `out` (staged, renamed into place) with catoa on the `features` set.
/// Returns the summary.
///
/// Returns an error if nothing imports, the cross-validation fails or a file cannot be
/// written.
pub fn eval_to_dir(
    dir: &Path,
    out: &Path,
    folds: usize,
    features: FeatureSet,
    progress: impl FnMut(&str),
) -> Result<DatasetSummary, RealDataError> {
    let (rows, report) = import_for(dir, out)?;
    let data = CvData::from_outdoor(&rows, features);
    let cv = grouped_cv(&data, folds, &calib::dataset::cv::default_model_config(), progress)?;
    let summary = DatasetSummary {
        dataset: dir.display().to_string(),
        features,
        folds,
        grouped_by: "anchor_height_m",
        rows: rows.len(),
        skipped: report.skipped.clone(),
        import: report,
        scores: PooledScores::of(&cv),
    };
    write_cv_dir(out, &summary, &data, &cv, predictions_csv(&rows, &cv))?;
    Ok(summary)
}

/// A text file writer into a staging directory, as `write_staged` hands it out.
pub type WriteFile<'a> = &'a dyn Fn(&str, String) -> Result<(), RealDataError>;

/// Write `out` through a hidden staging directory (renamed into place when all succeeded):
/// `summary.json` from `summary`, then whatever `rest` writes with the writer it is given.
///
/// Returns an error if a file cannot be written or `rest` fails.
pub fn write_staged<S: Serialize>(
    out: &Path,
    summary: &S,
    rest: impl FnOnce(&Path, WriteFile<'_>) -> Result<(), RealDataError>,
) -> Result<(), RealDataError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RealDataError::Io { path, source }
    };
    crate::staged::write_dir(
        out,
        |staging| {
            let write = |name: &str, text: String| {
                let path = staging.join(name);
                fs::write(&path, text).map_err(io(&path))
            };
            let json = serde_json::to_string_pretty(summary).map_err(|e| io(staging)(std::io::Error::other(e)))?;
            write("summary.json", json + "\n")?;
            rest(staging, &write)
        },
        |path, source| RealDataError::Io { path, source },
    )
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// folds.csv: per fold and method, its test groups and scores.
fn folds_csv(cv: &CvResult) -> String {
    let mut s = String::from("fold,test_heights_m,train_rows,test_rows,method,rmse_m,mean_error_m,nll,coverage_95\n");
    for f in &cv.folds {
        let heights = &f.test_groups;
        for sc in &f.scores {
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}\n",
                f.fold,
                heights.join(" "),
                f.train_rows,
                f.test_rows,
                sc.method,
                sc.rmse_m,
                sc.mean_error_m,
                opt(sc.nll),
                opt(sc.coverage_95)
            ));
        }
    }
    s
}

fn predictions_csv(rows: &[OutdoorRow], cv: &CvResult) -> String {
    let mut s = String::from(
        "file,line,fold,anchor_height_m,true_range_m,device_range_m,rx_level_dbm,fp_level_dbm,p_r_db,p_f_db,method,correction_m,sigma_m,error_m\n",
    );
    for p in &cv.predictions {
        let r = &rows[p.row];
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.file,
            r.line,
            p.fold,
            r.anchor_height_m,
            r.true_range_m,
            r.device_range_m,
            r.rx_level_dbm,
            r.fp_level_dbm,
            r.features[0],
            r.features[1],
            p.method,
            p.correction_m,
            opt(p.sigma_m),
            p.error_m
        ));
    }
    s
}

/// Raw error against the received level in 1 dB bins (mean per bin, markers), and each
/// method's fitted bias (the mean correction of the test measurements in the bin) with
/// ±1.96 σ; the level is the pair view's (its first ToA's).
fn plot_error_vs_level(path: &Path, data: &CvData, cv: &CvResult) -> Result<(), PlotError> {
    use plotters::style::RGBColor;
    let bin = |level: f64| level.floor() as i64;
    let level = |k: usize| data.samples[k].measurement.pair().rx_level_a_dbm;
    let mut raw: BTreeMap<i64, (f64, usize)> = BTreeMap::new();
    for (k, s) in data.samples.iter().enumerate() {
        let m = s.measurement.pair();
        let e = raw.entry(bin(level(k))).or_default();
        e.0 += m.raw_range_m - m.true_range_m;
        e.1 += 1;
    }
    // Bins with too few rows make noisy points; keep bins of 20 or more.
    let keep = |n: usize| n >= 20;
    let mut series = vec![Series {
        name: "raw error (bin mean)",
        points: raw.iter().filter(|(_, v)| keep(v.1)).map(|(b, v)| (*b as f64 + 0.5, v.0 / v.1 as f64)).collect(),
        band: Vec::new(),
        color: RGBColor(0, 0, 0),
        markers: true,
    }];
    for (k, &method) in METHODS.iter().enumerate().skip(1) {
        let mut acc: BTreeMap<i64, (f64, f64, usize)> = BTreeMap::new();
        for p in cv.predictions.iter().filter(|p| p.method == method.name()) {
            let e = acc.entry(bin(level(p.row))).or_default();
            e.0 += p.correction_m;
            e.1 += p.sigma_m.unwrap_or(0.0);
            e.2 += 1;
        }
        let pts: Vec<(f64, f64, f64)> = acc
            .iter()
            .filter(|(_, v)| keep(v.2))
            .map(|(b, v)| (*b as f64 + 0.5, v.0 / v.2 as f64, v.1 / v.2 as f64))
            .collect();
        let (r, g, b) = COLORS[k % COLORS.len()];
        series.push(Series {
            name: method.name(),
            points: pts.iter().map(|p| (p.0, p.1)).collect(),
            band: pts.iter().map(|p| (p.0, p.1 - 1.96 * p.2, p.1 + 1.96 * p.2)).collect(),
            color: RGBColor(r, g, b),
            markers: false,
        });
    }
    line_chart(
        path,
        "real DW1000 logs: ranging error and fitted bias against received level (grouped CV)",
        "received level (dBm)",
        "error / fitted bias (m), band ±1.96 σ",
        &series,
    )
}

/// One feature set's cross-validated catoa in a feature selection.
#[derive(Clone, Debug, Serialize)]
pub struct FeatureSetScore {
    /// The set.
    pub features: FeatureSet,
    /// Its features per antenna.
    pub columns: &'static [&'static str],
    /// catoa's pooled RMSE, m.
    pub rmse_m: f64,
    /// Its pooled 95 % coverage.
    pub coverage_95: f64,
    /// Its pooled NLL.
    pub nll: f64,
    /// Its RMSE per fold, m.
    pub fold_rmse_m: Vec<f64>,
}

/// summary.json of `catoa dataset features`.
#[derive(Clone, Debug, Serialize)]
pub struct FeatureSelection {
    /// The directory evaluated.
    pub dataset: String,
    /// Folds (grouped by anchor height).
    pub folds: usize,
    /// Rows imported.
    pub rows: usize,
    /// Every set tried, in `FeatureSet::ALL` order.
    pub sets: Vec<FeatureSetScore>,
    /// The other methods' pooled RMSE (they do not read features), m.
    pub baselines_rmse_m: BTreeMap<String, f64>,
    /// The set with the lowest RMSE whose coverage lies in `coverage_band`; none if no set's
    /// does.
    pub best: Option<FeatureSet>,
    /// The 95 % coverage a selected set must have.
    pub coverage_band: [f64; 2],
    /// catoa's inducing points of b and g and its Adam steps at most.
    pub model: [usize; 3],
}

/// The coverage a selected feature set must have (95 % intervals that cover 93–97 %).
pub const COVERAGE_BAND: [f64; 2] = [0.93, 0.97];

/// Cross-validate catoa (`model`) on every feature set over `dir` (the same folds for each) and write
/// `out`: summary.json and sets.csv (staged, renamed into place). Returns the summary.
///
/// Returns an error if nothing imports, a cross-validation fails or a file cannot be written.
pub fn select_features(
    dir: &Path,
    out: &Path,
    folds: usize,
    model: &calib::model::ModelConfig,
    mut progress: impl FnMut(&str),
) -> Result<FeatureSelection, RealDataError> {
    let (rows, _) = import_for(dir, out)?;
    let mut sets = Vec::new();
    let mut baselines_rmse_m = BTreeMap::new();
    for set in FeatureSet::ALL {
        let cv =
            grouped_cv(&CvData::from_outdoor(&rows, set), folds, model, |line| progress(&format!("{set}: {line}")))?;
        let catoa = |s: &&calib::dataset::cv::Score| s.method == "catoa";
        let Some(pooled) = cv.pooled.iter().find(catoa) else { continue };
        baselines_rmse_m =
            cv.pooled.iter().filter(|s| s.method != "catoa").map(|s| (s.method.to_string(), s.rmse_m)).collect();
        sets.push(FeatureSetScore {
            features: set,
            columns: set.columns(),
            rmse_m: pooled.rmse_m,
            coverage_95: pooled.coverage_95.unwrap_or(f64::NAN),
            nll: pooled.nll.unwrap_or(f64::NAN),
            fold_rmse_m: cv.folds.iter().filter_map(|f| f.scores.iter().find(catoa).map(|s| s.rmse_m)).collect(),
        });
    }
    let best = sets
        .iter()
        .filter(|s| (COVERAGE_BAND[0]..=COVERAGE_BAND[1]).contains(&s.coverage_95))
        .min_by(|a, b| a.rmse_m.total_cmp(&b.rmse_m))
        .map(|s| s.features);
    let summary = FeatureSelection {
        dataset: dir.display().to_string(),
        folds,
        rows: rows.len(),
        sets,
        baselines_rmse_m,
        best,
        coverage_band: COVERAGE_BAND,
        model: [model.inducing_b, model.inducing_g, model.adam.max_iterations],
    };
    write_staged(out, &summary, |_, write| {
        let mut csv = String::from("features,columns,rmse_m,coverage_95,nll,fold_rmse_m\n");
        for s in &summary.sets {
            let folds: Vec<String> = s.fold_rmse_m.iter().map(|r| r.to_string()).collect();
            csv.push_str(&format!(
                "{},{},{},{},{},{}\n",
                s.features,
                s.columns.join(" "),
                s.rmse_m,
                s.coverage_95,
                s.nll,
                folds.join(" ")
            ));
        }
        write("sets.csv", csv)
    })?;
    Ok(summary)
}
