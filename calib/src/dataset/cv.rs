//! Grouped K-fold cross-validation of the calibration methods on single-link logs: the groups
//! are the anchor heights, so no height is in both a fold's training and test rows.
//!
//! Methods: `raw` (the device's range), `constant` (one offset: the training rows' mean
//! error, with their variance), `shalaby2023` (spline against the lifted first-path power,
//! rolling-std σ; `Shalaby2023::fit_single_link`), `catoa` (the heteroscedastic SVGP on
//! [P_R, P_F], trained with the per-ToA bound, eq. 12, [`SingleLinkCatoa`]).

use super::outdoor::OutdoorRow;
use crate::baselines::constant::Constant;
use crate::baselines::shalaby2023::Shalaby2023;
use crate::baselines::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use crate::features::FeatureSet;
use crate::metrics::{error_stats, uncertainty_stats};
use crate::model::{ModelConfig, ToaSet, TrainError, TrainedModel, train_toa};
use serde::Serialize;

/// CATOA on a single-link log with one side's diagnostics per row: each row is one
/// observation of ζ at its features, its ToF error the target (eq. 12 with one offset o,
/// which takes the constant part b's zero-mean prior leaves). The corrected range is
/// raw − c (μ_b + o) with variance c² (σ²_b + exp(μ_g + σ²_g/2)): exactly what
/// `catoa.train_toa` and `Model.predict` give in Python.
pub struct SingleLinkCatoa {
    /// ζ and the one offset.
    pub model: TrainedModel,
}

impl SingleLinkCatoa {
    /// Train on rows with reference ranges.
    ///
    /// Returns an error if training fails (no rows, non-finite features).
    pub fn fit(cfg: &ModelConfig, train: &[PairMeasurement]) -> Result<Self, TrainError> {
        let set = ToaSet {
            features: train.iter().map(|m| m.features_a.clone()).collect(),
            error_s: train.iter().map(|m| (m.raw_range_m - m.true_range_m) / crate::SPEED_OF_LIGHT_MPS).collect(),
            node: vec![0; train.len()],
            nodes: 1,
        };
        Ok(SingleLinkCatoa { model: train_toa(cfg, &set, |_| {})? })
    }
}

impl Calibration for SingleLinkCatoa {
    fn method(&self) -> Method {
        Method::Catoa
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        let z = self.model.predict(std::slice::from_ref(&m.features_a))?;
        let c = crate::SPEED_OF_LIGHT_MPS;
        let o = self.model.node_offsets_s.first().copied().unwrap_or(0.0);
        Ok(Corrected { range_m: m.raw_range_m - c * (z[0].mean_s + o), variance_m2: Some(c * c * z[0].var_s2) })
    }
    fn correct_exchange(&self, _: &crate::baselines::twr::TwrExchange) -> Result<Corrected, Skip> {
        // One link's one-sided model: it knows the tag's receptions only.
        Err(Skip::NotForTwr(Method::Catoa))
    }
    fn parameters(&self) -> usize {
        let gp = |g: &crate::gp::svgp::Svgp| {
            g.inducing() * (g.dim() + 1) + g.inducing() * (g.inducing() + 1) / 2 + g.dim() + 1
        };
        1 + gp(&self.model.gp.b) + gp(&self.model.gp.g) + 1
    }
}

/// The methods a cross-validation scores, in this order.
pub const METHODS: [Method; 4] = [Method::Raw, Method::Constant, Method::Shalaby2023, Method::Catoa];

#[derive(Debug, thiserror::Error)]
/// Why a cross-validation cannot be run.
pub enum CvError {
    #[error("{folds} folds need at least {folds} anchor heights; the data has {groups}")]
    /// Fewer anchor heights than folds.
    TooFewGroups {
        /// Folds asked for.
        folds: usize,
        /// Anchor heights in the data.
        groups: usize,
    },
    #[error("at least 2 folds, got {0}")]
    /// Fewer than two folds.
    Folds(usize),
    #[error("fold {fold}")]
    /// A baseline could not be fitted on a fold.
    Fit {
        /// The fold.
        fold: usize,
        /// The cause.
        source: FitError,
    },
    #[error("fold {fold}: training the CATOA model failed")]
    /// CATOA could not be trained on a fold.
    Train {
        /// The fold.
        fold: usize,
        /// The cause.
        source: TrainError,
    },
    #[error("fold {fold}: {method} could not correct test row {file}:{line}: {skip}")]
    /// A method could not correct a test row.
    Uncorrected {
        /// The fold.
        fold: usize,
        /// The method.
        method: &'static str,
        /// The file.
        file: String,
        /// Its 1-based line.
        line: usize,
        /// Why it was skipped.
        skip: Skip,
    },
}

/// One test row's result under one method.
#[derive(Clone, Debug, Serialize)]
pub struct Prediction {
    /// Index into the rows given to `grouped_cv`.
    pub row: usize,
    /// The fold the row was tested in.
    pub fold: usize,
    /// The method.
    pub method: &'static str,
    /// The correction subtracted from the device range, m (its fitted bias).
    pub correction_m: f64,
    /// Predicted σ of the corrected range, m (methods with a variance).
    pub sigma_m: Option<f64>,
    /// Corrected − true range, m.
    pub error_m: f64,
}

/// Per fold and method, or pooled over folds.
#[derive(Clone, Debug, Serialize)]
pub struct Score {
    /// The method.
    pub method: &'static str,
    /// Rows scored.
    pub rows: usize,
    /// RMSE of the corrected ranges, m.
    pub rmse_m: f64,
    /// Mean corrected − true range, m.
    pub mean_error_m: f64,
    /// Mean Gaussian negative log-likelihood (methods with a variance).
    pub nll: Option<f64>,
    /// Share of errors within ±1.96 σ (methods with a variance).
    pub coverage_95: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
/// One fold: its test heights and the scores.
pub struct Fold {
    /// Its index.
    pub fold: usize,
    /// The anchor heights held out, m.
    pub test_heights_m: Vec<f64>,
    /// Training rows.
    pub train_rows: usize,
    /// Test rows.
    pub test_rows: usize,
    /// One score per method.
    pub scores: Vec<Score>,
}

#[derive(Clone, Debug)]
/// A cross-validation's results.
pub struct CvResult {
    /// Per fold.
    pub folds: Vec<Fold>,
    /// Over every row (each is tested once).
    pub pooled: Vec<Score>,
    /// Every test row under every method.
    pub predictions: Vec<Prediction>,
}

/// The CATOA settings for two features and a few ten thousand rows.
pub fn default_model_config() -> ModelConfig {
    ModelConfig {
        inducing_b: 16,
        inducing_g: 8,
        adam: crate::model::AdamConfig { max_iterations: 800, learning_rate: 0.02, ..Default::default() },
        batch_size: Some(4096),
        ..ModelConfig::default()
    }
}

/// Fold of each distinct anchor height: heights sorted, the k-th to fold k mod `folds`.
pub fn fold_of_heights(rows: &[OutdoorRow], folds: usize) -> Result<Vec<(f64, usize)>, CvError> {
    if folds < 2 {
        return Err(CvError::Folds(folds));
    }
    let mut heights: Vec<f64> = rows.iter().map(|r| r.anchor_height_m).collect();
    heights.sort_by(f64::total_cmp);
    heights.dedup();
    if heights.len() < folds {
        return Err(CvError::TooFewGroups { folds, groups: heights.len() });
    }
    Ok(heights.into_iter().enumerate().map(|(k, h)| (h, k % folds)).collect())
}

fn score(method: &'static str, preds: &[&Prediction]) -> Score {
    let errors: Vec<f64> = preds.iter().map(|p| p.error_m).collect();
    let st = error_stats(&errors);
    let variances: Option<Vec<f64>> = preds.iter().map(|p| p.sigma_m.map(|s| s * s)).collect();
    let u = variances.filter(|v| !v.is_empty()).map(|v| uncertainty_stats(&errors, &v));
    Score {
        method,
        rows: errors.len(),
        rmse_m: st.rmse,
        mean_error_m: st.mean,
        nll: u.as_ref().map(|u| u.nll),
        coverage_95: u.as_ref().map(|u| u.coverage_95),
    }
}

/// Run the grouped cross-validation with catoa on the `features` set (the other methods
/// read levels, not features); `progress` gets a line per step.
pub fn grouped_cv(
    rows: &[OutdoorRow],
    folds: usize,
    model: &ModelConfig,
    features: FeatureSet,
    mut progress: impl FnMut(&str),
) -> Result<CvResult, CvError> {
    let assignment = fold_of_heights(rows, folds)?;
    let fold_of = |h: f64| assignment.iter().find(|(x, _)| *x == h).map_or(0, |a| a.1);
    let data: Vec<PairMeasurement> = rows.iter().map(|r| r.measurement(features)).collect();
    let mut out = CvResult { folds: Vec::new(), pooled: Vec::new(), predictions: Vec::new() };
    for fold in 0..folds {
        let (mut train, mut test) = (Vec::new(), Vec::new());
        for (k, r) in rows.iter().enumerate() {
            if fold_of(r.anchor_height_m) == fold { test.push(k) } else { train.push(k) }
        }
        let train_m: Vec<PairMeasurement> = train.iter().map(|&k| data[k].clone()).collect();
        progress(&format!("fold {}/{folds}: {} training rows, {} test rows", fold + 1, train.len(), test.len()));
        let mut methods: Vec<Box<dyn Calibration>> = Vec::new();
        for method in METHODS {
            methods.push(match method {
                Method::Raw => Box::new(crate::baselines::raw::Raw),
                Method::Constant => Box::new(Constant::fit(&train_m)),
                Method::Shalaby2023 => {
                    Box::new(Shalaby2023::fit_single_link(&train_m).map_err(|source| CvError::Fit { fold, source })?)
                }
                // Not in METHODS: one link has no per-pair test data of its own, and the oracle
                // needs the simulator's truth.
                // Neither are the cold-start variants of catoa (no new nodes here).
                Method::PerPair
                | Method::PerNode
                | Method::Oracle
                | Method::CatoaEq9
                | Method::CatoaOnline
                | Method::CatoaAntennas
                | Method::CatoaLayouts => {
                    continue;
                }
                Method::Catoa => {
                    progress(&format!("fold {}/{folds}: training catoa", fold + 1));
                    Box::new(SingleLinkCatoa::fit(model, &train_m).map_err(|source| CvError::Train { fold, source })?)
                }
            });
        }
        let start = out.predictions.len();
        for method in &methods {
            for &k in &test {
                let m = &data[k];
                let c = method.correct(m).map_err(|skip| CvError::Uncorrected {
                    fold,
                    method: method.name(),
                    file: rows[k].file.clone(),
                    line: rows[k].line,
                    skip,
                })?;
                out.predictions.push(Prediction {
                    row: k,
                    fold,
                    method: method.name(),
                    correction_m: m.raw_range_m - c.range_m,
                    sigma_m: c.variance_m2.map(f64::sqrt),
                    error_m: c.range_m - m.true_range_m,
                });
            }
        }
        let mine = &out.predictions[start..];
        let scores = METHODS
            .iter()
            .map(|m| score(m.name(), &mine.iter().filter(|p| p.method == m.name()).collect::<Vec<_>>()))
            .collect();
        let test_heights_m = assignment.iter().filter(|a| a.1 == fold).map(|a| a.0).collect();
        out.folds.push(Fold { fold, test_heights_m, train_rows: train.len(), test_rows: test.len(), scores });
    }
    out.pooled = METHODS
        .iter()
        .map(|m| score(m.name(), &out.predictions.iter().filter(|p| p.method == m.name()).collect::<Vec<_>>()))
        .collect();
    Ok(out)
}
